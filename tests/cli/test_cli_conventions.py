"""The command line's conventions (docs/cli.md): version, completion, one name per
concept and the old spellings, speeds lists, --set everywhere, progress and
warnings on stderr, no app without a terminal, plain help."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

import flaptui.cli as cli
from core.jobs import RobustRequest
from core.session import bundled_path, key_spec
from core.version import __version__
from flaptui.cli import app
from flaptui.cli_options import RENAMED, renamed_args

runner = CliRunner()


def script() -> str:
    """The installed console script (beside the interpreter)."""
    beside = Path(sys.executable).parent / "flaptui"
    if not beside.exists():
        pytest.skip("the flaptui console script is not installed")
    return str(beside)


class Stop(Exception):
    """Raised by a fake job once it has seen its request."""


def capture(monkeypatch) -> dict:
    """Replace the job runner by one that keeps the job's name and request, then stops."""
    seen: dict = {}

    def fake(name, params, request, **kwargs):
        seen.update(name=name, request=request, params=params)
        raise Stop

    monkeypatch.setattr(cli, "run_job", fake)
    return seen


def commands() -> dict[str, object]:
    group = __import__("typer").main.get_command(app)
    return dict(group.commands)


# ---- version and shell completion


def test_version_is_the_engines():
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert result.stdout == f"flaptui {__version__}\n"


def test_show_completion_prints_a_script_without_a_terminal():
    done = subprocess.run(
        [script(), "--show-completion", "bash"],
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    assert "_flaptui_completion" in done.stdout and "complete " in done.stdout


def complete(words: str) -> list[str]:
    env = {**os.environ, "_FLAPTUI_COMPLETE": "complete_bash", "COMP_WORDS": words}
    env["COMP_CWORD"] = str(len(words.split(" ")) - 1)
    done = subprocess.run(
        [script()], env=env, capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL
    )
    return done.stdout.split()


def test_the_choices_complete_from_the_session_spec():
    assert complete("flaptui stability --model ") == list(key_spec("analysis.model").choices)
    assert complete("flaptui robust --design d") == ["diagonal"]
    assert complete("flaptui stability --aero ") == list(key_spec("aero.theory").choices)
    assert complete("flaptui simulate --feedback n") == ["negative"]


@pytest.mark.parametrize(
    ("command", "option", "key"),
    [
        ("stability", "--model", "analysis.model"),
        ("stability", "--aero", "aero.theory"),
        ("robust", "--design", "control.design"),
        ("layout", "--design", "control.layout_design"),
        ("simulate", "--design", "simulation.design"),
        ("buffeting", "--model", "buffeting.model"),
        ("buffeting", "--design", "buffeting.design"),
    ],
)
def test_help_shows_the_choices(command, option, key):
    result = runner.invoke(app, [command, "--help"])
    assert f"{option} {'|'.join(key_spec(key).choices)}" in result.stdout


def test_a_choice_reaches_the_engine_as_text_and_is_checked_by_its_key(monkeypatch):
    seen = capture(monkeypatch)
    runner.invoke(app, ["robust", "great-belt", "--design", "fe", "--no-plot"])
    assert seen["request"].design == "fe" and type(seen["request"].design) is str
    monkeypatch.undo()
    bad = runner.invoke(app, ["robust", "great-belt", "--design", "wing"])
    assert bad.exit_code == 2
    assert "--design (control.design)" in bad.stderr and "wing" in bad.stderr


# ---- one name per concept; the old spellings


def test_renamed_args_replaces_only_option_names():
    args, met = renamed_args(
        ["x", "--csv", "a.csv", "--csv=b.csv", "--csvx", "--", "--csv"], {"--csv": "--out"}
    )
    assert args == ["x", "--out", "a.csv", "--out=b.csv", "--csvx", "--", "--csv"]
    assert met == ["--csv", "--csv"]


@pytest.mark.parametrize(
    ("args", "old", "new", "field", "value"),
    [
        (["layout", "great-belt", "--counts", "5,11"], "--counts", "--flaps", "counts", "5,11"),
        (
            ["plant", "great-belt", "--input", "beta_t1"],
            "--input",
            "--input-signal",
            "input",
            "beta_t1",
        ),
        (["plant", "great-belt", "--output", "3"], "--output", "--output-signal", "output", "3"),
    ],
)
def test_an_old_spelling_still_works_with_one_warning(monkeypatch, args, old, new, field, value):
    seen = capture(monkeypatch)
    result = runner.invoke(app, [*args, "--no-plot"])
    assert getattr(seen["request"], field) == value
    assert result.stderr.splitlines()[0] == f"warning: {old} is deprecated; use {new}"


@pytest.mark.parametrize(
    ("command", "old"), [(c, old) for c, names in RENAMED.items() for old in names]
)
def test_every_old_spelling_names_the_new_one_in_its_errors(tmp_path, command, old):
    """The old spelling of an output refuses the session file under the new name."""
    if RENAMED[command][old] != "--out":
        pytest.skip("not an output file")
    session = tmp_path / "s.json"
    session.write_text(bundled_path("great-belt").read_text())
    result = runner.invoke(app, [command, str(session), old, str(session)])
    assert result.exit_code == 2
    assert f"warning: {old} is deprecated; use --out" in result.stderr
    assert "error: --out:" in result.stderr and "is the session file" in result.stderr


def test_layout_names_its_flap_counts_flaps(monkeypatch):
    result = runner.invoke(app, ["layout", "great-belt", "--flaps", "5,x"])
    assert result.exit_code == 2
    assert "--flaps (control.layout_counts)" in result.stderr


# ---- speeds: a:b:c or a list, on every command that has --speeds


def speeds_commands() -> list[str]:
    return sorted(
        name
        for name, command in commands().items()
        if any("--speeds" in p.opts for p in command.params)
    )


def test_the_speeds_commands_are_the_expected_ones():
    assert speeds_commands() == sorted(
        [
            "stability",
            "robust",
            "layout",
            "buffeting",
            "margins",
            "schedule",
            "envelope",
            "study",
        ]
    )


@pytest.mark.parametrize("command", speeds_commands())
def test_speeds_takes_a_list(monkeypatch, command):
    seen = capture(monkeypatch)
    args = [command, "great-belt", "--speeds", "60,65,70"]
    if command == "study":
        args += ["--vary", "flaps.count=5,7", "--out", "/tmp/never-written.jsonl"]
    result = runner.invoke(app, args)
    assert "request" in seen, result.output  # the list passed the CLI and the request's checks
    assert seen["request"].speeds == "60,65,70"
    help_text = runner.invoke(app, [command, "--help"]).stdout
    assert "a:b:c" in help_text and "60,65,70" in help_text


@pytest.mark.slow
def test_robust_with_a_speed_list_end_to_end():
    args = ["robust", "long-span-2400", "--design", "fe", "--flaps", "11", "--speeds", "60,65"]
    result = runner.invoke(app, [*args, "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["speeds"] == [60.0, 65.0]


# ---- --set on every command that reads a session


def test_every_command_with_a_session_takes_set():
    for name, command in commands().items():
        takes_session = any(p.name in ("session", "a") for p in command.params)
        if takes_session and name != "import-modes":  # it creates a session
            assert any("--set" in p.opts for p in command.params), name


def test_diff_applies_set_to_both_sessions(tmp_path):
    data = json.loads(bundled_path("great-belt").read_text())
    data.setdefault("flaps", {})["count"] = 7
    data.pop("results", None)
    other = tmp_path / "seven.json"
    other.write_text(json.dumps(data))
    plain = runner.invoke(app, ["diff", "great-belt", str(other), "--json"])
    assert plain.exit_code == 0, plain.output
    changed = [c["key"] for c in json.loads(plain.stdout)["parameters"]]
    assert "flaps.count" in changed
    both = runner.invoke(
        app, ["diff", "great-belt", str(other), "--set", "flaps.count=9", "--json"]
    )
    assert both.exit_code == 0, both.output
    assert "flaps.count" not in [c["key"] for c in json.loads(both.stdout)["parameters"]]
    bad = runner.invoke(app, ["diff", "great-belt", str(other), "--set", "flaps.count=-1"])
    assert bad.exit_code == 2 and "flaps.count" in bad.stderr


class FakeApp:
    made: list = []

    def __init__(self, path=None, overrides=()):
        FakeApp.made.append((path, tuple(overrides)))

    def run(self):
        pass


def test_tui_passes_set_to_the_app(monkeypatch):
    monkeypatch.setattr(cli, "need_terminal", lambda: None)
    monkeypatch.setattr("flaptui.app.FlaptuiApp", FakeApp)
    FakeApp.made.clear()
    result = runner.invoke(app, ["tui", "great-belt", "--set", "flaps.count=9"])
    assert result.exit_code == 0, result.output
    (path, overrides), *_ = FakeApp.made
    assert Path(path).name == "great-belt.json" and overrides == ("flaps.count=9",)
    bad = runner.invoke(app, ["tui", "great-belt", "--set", "flaps.count=-1"])
    assert bad.exit_code == 2 and "flaps.count" in bad.stderr and len(FakeApp.made) == 1


# ---- no app without a terminal


def test_no_command_and_no_terminal_exits_2():
    for args in ([], ["tui"], ["tui", "great-belt"]):
        result = runner.invoke(app, args)
        assert result.exit_code == 2, args
        assert result.stderr == "error: no terminal: use a subcommand (flaptui --help)\n"


def test_no_terminal_exits_at_once(tmp_path):
    """`flaptui < /dev/null > out.txt`: exit 2 after the imports, the app never loaded.

    (A started app would wait for keys: the timeout catches that.  The time
    itself is the imports', about 1 s on an idle machine.)
    """
    code = (
        "import atexit, sys\n"
        "atexit.register(lambda: sys.stderr.write('app loaded' if 'textual.app' in sys.modules "
        "else 'no app'))\n"
        "sys.argv = ['flaptui']\n"
        "from flaptui.cli import main\n"
        "main()\n"
    )
    with open(tmp_path / "out.txt", "w") as out, open(os.devnull) as nothing:
        done = subprocess.run(
            [sys.executable, "-c", code],
            stdin=nothing,
            stdout=out,
            stderr=subprocess.PIPE,
            text=True,
            timeout=60,
        )
    assert done.returncode == 2
    assert "error: no terminal: use a subcommand" in done.stderr
    assert done.stderr.endswith("no app")
    assert (tmp_path / "out.txt").read_text() == ""


# ---- progress and warnings on stderr


def fake_job(messages: list[str], data: dict):
    class Result:
        def to_dict(self):
            return data

    def run(name, params, request, progress=None, **kwargs):
        for i, text in enumerate(messages):
            if progress is not None:
                progress(i, len(messages), text)
        return Result()

    return run


STAGES = ["open loop: U = 40 m/s", "open loop: U = 41 m/s", "open loop: U = 42 m/s", "design"]


def test_progress_is_a_line_per_stage_without_a_terminal(monkeypatch):
    monkeypatch.setattr(cli, "run_job", fake_job(STAGES, {"speeds": []}))
    result = runner.invoke(app, ["robust", "great-belt", "--json"])
    assert result.exit_code == 0, result.output
    lines = result.stderr.splitlines()
    assert lines[:2] == ["robust: open loop: U = 40 m/s", "robust: design"]
    assert re.fullmatch(r"robust: done in \d+\.\d s", lines[2]) and len(lines) == 3
    assert json.loads(result.stdout) == {"speeds": []}  # stdout stays JSON only


def test_quiet_prints_no_progress(monkeypatch):
    monkeypatch.setattr(cli, "run_job", fake_job(STAGES, {"speeds": []}))
    for flag in ("--quiet", "-q"):
        result = runner.invoke(app, [flag, "robust", "great-belt", "--json"])
        assert result.exit_code == 0 and result.stderr == "", result.stderr
    result = runner.invoke(app, ["robust", "great-belt", "--json"])  # the next run: not quiet
    assert "robust: design" in result.stderr


def test_a_stage_repeated_after_a_pause_gets_a_line(monkeypatch):
    log = cli.StageLog("x")
    clock = iter([0.0, 1.0, 2.0, 100.0, 101.0])
    monkeypatch.setattr(cli.time, "monotonic", lambda: next(clock))
    log = cli.StageLog("x")  # start: 0.0
    printed: list[str] = []
    monkeypatch.setattr(cli, "say", lambda text, **_: printed.append(text))
    for text in ("U = 1 m/s", "U = 2 m/s", "U = 3 m/s", "U = 4 m/s"):
        log(0, 1, text)
    assert printed == ["x: U = 1 m/s", "x: U = 3 m/s"]  # the heartbeat after 100 s


def test_json_notes_and_warnings_also_go_to_stderr(monkeypatch):
    data = {
        "notes": ["a note"],
        "aero": {"warnings": ["an aero warning"]},
        "runs": [{"warnings": ["a run warning"]}, {"warnings": ["a run warning"]}],
        "speeds": [60.0],
    }
    monkeypatch.setattr(cli, "run_job", fake_job([], data))
    result = runner.invoke(app, ["robust", "great-belt", "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout) == data  # kept in the JSON
    assert result.stderr.splitlines() == [
        "note: a note",
        "warning: an aero warning",
        "warning: a run warning",  # once
    ]


# ---- help text


@pytest.mark.parametrize("command", sorted(commands()))
def test_help_is_plain(command):
    result = runner.invoke(app, [command, "--help"])
    assert result.exit_code == 0, result.output
    text = result.stdout
    assert "<bool>" not in text
    assert not re.search("[\U0001f300-\U0001faff\u2600-\u27bf]", text), command  # no emoji
    if "--speeds" in text:
        assert "a:b:c" in text
    options = text.split("Options:")[-1]
    assert not re.findall(r"<\w+>", options), command  # every option says what it takes


def test_top_help_is_plain():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    for option in ("--version", "--quiet", "--install-completion", "--show-completion"):
        assert option in result.stdout


# ---- a controller designed elsewhere


EVALUATING = ["robust", "simulate", "margins", "faults", "buffeting"]


@pytest.mark.parametrize("command", EVALUATING)
def test_controller_and_feedback_options(monkeypatch, tmp_path, command):
    file = tmp_path / "K.npz"
    file.write_bytes(b"")
    seen = capture(monkeypatch)
    result = runner.invoke(
        app, [command, "great-belt", "--controller", str(file), "--feedback", "negative"]
    )
    if "controller" in RobustRequest.fields():
        assert seen["request"].controller == str(file)
        assert seen["request"].feedback == "negative"
    else:  # the engine cannot evaluate one yet: said, not a traceback
        assert result.exit_code == 2 and "--controller: not available yet" in result.stderr


@pytest.mark.parametrize(
    ("command", "option"),
    [("simulate", "--out"), ("buffeting", "--out"), ("margins", "--figure")],
)
def test_no_output_replaces_the_controller_file(monkeypatch, tmp_path, command, option):
    file = tmp_path / "K.svg"
    file.write_bytes(b"controller")
    capture(monkeypatch)
    extra = ["--speed", "60"] if command == "simulate" else []
    result = runner.invoke(
        app, [command, "great-belt", *extra, "--controller", str(file), option, str(file)]
    )
    assert result.exit_code == 2, result.output
    assert f"{option}:" in result.stderr and "the --controller file" in result.stderr
    assert file.read_bytes() == b"controller"
