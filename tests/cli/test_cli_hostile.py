"""Hostile input and output paths: exit 2 with one clear line, never a traceback.

Every case of issue 11 that the command line meets: files that are not sessions
(or not files), numbers out of every range, stored results that are garbage,
text that would be read as markup or reach the terminal as escape sequences,
outputs that would overwrite an input, and the one top-level guard of every
command (InputError -> 2, anything unexpected -> 1 with one line, ``--debug``
for the traceback, cancelled -> 130).
"""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from core.errors import Cancelled
from core.session import bundled_path
from flaptui import cli
from flaptui.cli import app

runner = CliRunner()
ROOT = Path(__file__).parents[2]


@pytest.fixture(scope="module")
def base() -> dict:
    return json.loads(bundled_path("great-belt").read_text())


def write(folder: Path, name: str, data) -> Path:
    path = folder / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def changed(base: dict, key: str, value) -> dict:
    data = copy.deepcopy(base)
    node = data
    *parents, last = key.split(".")
    for part in parents:
        node = node.setdefault(part, {})
    node[last] = value
    return data


def boom(*_args, **_kwargs):
    raise RuntimeError("boom\nsecond line")


def no_traceback(result) -> None:
    assert "Traceback" not in result.output
    exc = result.exception
    assert exc is None or isinstance(exc, SystemExit), repr(exc)


# --------------------------------------------------------------------------
# Session files and values that must be refused with exit 2
# --------------------------------------------------------------------------


def huge_int_text(base: dict) -> str:
    return json.dumps(base).replace('"sag": 180.0', '"sag": ' + "1" * 5000)


def nested_text(depth: int) -> str:
    return '{"format": "flaptui-session", "version": 1, "name": "x", "bridge": ' + (
        "[" * depth + "]" * depth + "}"
    )


def without(base: dict, key: str) -> dict:
    data = copy.deepcopy(base)
    del data[key]
    return data


REFUSED = [
    # (case, session data or text, extra args, words expected in stderr)
    ("5000-digit integer", huge_int_text, [], ["digits"]),
    (
        "4000-digit integer in a float key",
        lambda b: changed(b, "bridge.sag", 10**4000),
        [],
        ["bridge.sag", "finite"],
    ),
    (
        "4000-digit integer in an int key",
        lambda b: changed(b, "analysis.mode_count", 10**4000),
        [],
        ["analysis.mode_count", "digits"],
    ),
    ("JSON nested 100000 deep", lambda b: nested_text(100_000), [], ["nested"]),
    ("JSON nested 900 deep", lambda b: nested_text(900), [], ["nested"]),
    (
        "girder.E = 1e308",
        lambda b: changed(b, "bridge.girder.E", 1e308),
        [],
        ["bridge.girder.E", "<="],
    ),
    (
        "cables.horizontal_tension = 1e300",
        lambda b: changed(b, "bridge.cables.horizontal_tension", 1e300),
        [],
        ["bridge.cables.horizontal_tension"],
    ),
    (
        "a lone surrogate in the name",
        lambda b: changed(b, "name", "Great \ud800 Belt"),
        [],
        ["name", "surrogate"],
    ),
    ("no format", lambda b: without(b, "format"), [], ["format", "missing"]),
    ("no version", lambda b: without(b, "version"), [], ["version", "missing"]),
    ("--set girder.E=1e308", lambda b: b, ["--set", "bridge.girder.E=1e308"], ["bridge.girder.E"]),
    ("--set markup", lambda b: b, ["--set", "bridge.sag=[/x]"], ["bridge.sag", "[/x]"]),
    (
        "--set a block nested 50000 deep",
        lambda b: b,
        ["--set", "bridge=" + "[" * 50_000],
        ["bridge"],
    ),
    (
        "--set a 5000-digit integer",
        lambda b: b,
        ["--set", "analysis.mode_count=" + "9" * 5000],
        ["analysis.mode_count"],
    ),
]


@pytest.mark.parametrize(("case", "make", "extra", "words"), REFUSED, ids=[c[0] for c in REFUSED])
def test_hostile_session_exits_2_with_one_clear_line(tmp_path, base, case, make, extra, words):
    path = write(tmp_path, "s.json", make(base))
    result = runner.invoke(app, ["modes", str(path), "--no-plot", *extra])
    assert result.exit_code == 2, (case, result.output, result.exception)
    no_traceback(result)
    for word in words:
        assert word in result.stderr, (case, result.stderr)
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert len(result.stderr) < 400, result.stderr


def test_every_float_parameter_has_a_finite_upper_bound():
    from core.session import Session, field_specs

    unbounded = [
        key
        for key, spec in field_specs(Session).items()
        if spec.kind in ("float", "floats") and spec.le is None and spec.lt is None
    ]
    assert unbounded == []


def test_the_bounds_leave_the_bundled_sessions_valid():
    for name in ("great-belt", "long-span-2400"):
        result = runner.invoke(app, ["modes", name, "--json"])
        assert result.exit_code == 0, result.output


@pytest.mark.parametrize("speeds", ["nan:80:2", "0:1000:0.01", "inf:80:2", "80:50:2"])
def test_robust_speeds_out_of_range_exit_2(speeds):
    result = runner.invoke(app, ["robust", "great-belt", "--speeds", speeds, "--no-plot"])
    assert result.exit_code == 2, result.output
    no_traceback(result)
    assert "--speeds" in result.stderr


def test_a_directory_is_not_a_session(tmp_path):
    result = runner.invoke(app, ["modes", str(tmp_path), "--no-plot"])
    assert result.exit_code == 2
    assert str(tmp_path) in result.stderr and "directory" in result.stderr


def test_a_fifo_is_refused_without_opening_it(tmp_path):
    fifo = tmp_path / "s.json"
    os.mkfifo(fifo)
    # opening a FIFO for reading blocks until a writer comes: run in a child with a timeout
    done = subprocess.run(
        [sys.executable, "-m", "flaptui", "modes", str(fifo), "--no-plot"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert done.returncode == 2, done.stderr
    assert str(fifo) in done.stderr and "not a regular file" in done.stderr
    assert "Traceback" not in done.stderr


def test_a_device_is_refused():
    result = runner.invoke(app, ["modes", "/dev/null", "--no-plot"])
    assert result.exit_code == 2, result.output
    assert "/dev/null" in result.stderr and "not a regular file" in result.stderr


def test_a_session_in_an_unreadable_folder(tmp_path, base, monkeypatch):
    """PermissionError from stat (root can read anything: the refusal is simulated)."""
    folder = tmp_path / "locked"
    folder.mkdir()
    path = write(folder, "s.json", base)
    real_stat = os.stat

    def stat(target, *args, **kwargs):
        if str(target).startswith(str(folder)):
            raise PermissionError(13, "Permission denied", str(target))
        return real_stat(target, *args, **kwargs)

    monkeypatch.setattr(os, "stat", stat)
    result = runner.invoke(app, ["modes", str(path), "--no-plot"])
    assert result.exit_code == 2, (result.output, result.exception)
    no_traceback(result)
    assert str(path) in result.stderr and "Permission denied" in result.stderr


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads every folder")
def test_a_session_in_an_unreadable_folder_for_real(tmp_path, base):
    folder = tmp_path / "locked"
    folder.mkdir()
    path = write(folder, "s.json", base)
    folder.chmod(0)
    try:
        result = runner.invoke(app, ["modes", str(path), "--no-plot"])
    finally:
        folder.chmod(0o755)
    assert result.exit_code == 2 and str(path) in result.stderr


# --------------------------------------------------------------------------
# Stored results: invalid ones are dropped with a warning, the rest loads
# --------------------------------------------------------------------------


def with_results(base: dict, results) -> dict:
    return {**copy.deepcopy(base), "results": results}


GARBAGE = {
    "stability": {"data": 5},
    "modes": 3,
    "plant": {"fingerprint": "x", "data": {"order": float("nan"), "unstable": 0}},
    "robust": {"data": {"speeds": [60.0], "gamma": [float("inf")]}},
}


def test_report_of_garbage_results_warns_and_reports(tmp_path, base):
    path = write(tmp_path, "s.json", with_results(base, GARBAGE))
    result = runner.invoke(app, ["report", str(path)])
    assert result.exit_code == 0, (result.output, result.exception)
    assert "# Design review" in result.stdout
    for kind in GARBAGE:
        assert f"results.{kind}" in result.stderr, result.stderr
    assert "dropped" in result.stderr


def test_diff_of_garbage_results(tmp_path, base):
    path = write(tmp_path, "s.json", with_results(base, GARBAGE))
    result = runner.invoke(app, ["diff", str(path), "great-belt"])
    assert result.exit_code == 0, (result.output, result.exception)
    assert "results.modes" in result.stderr
    as_json = runner.invoke(app, ["diff", str(path), "great-belt", "--json"])
    assert as_json.exit_code == 0, (as_json.output, as_json.exception)
    json.loads(as_json.stdout)  # no NaN: valid JSON


def test_results_that_are_not_an_object(tmp_path, base):
    path = write(tmp_path, "s.json", with_results(base, [1, 2]))
    result = runner.invoke(app, ["modes", str(path), "--json"])
    assert result.exit_code == 0, (result.output, result.exception)
    assert "results" in result.stderr and "dropped" in result.stderr


def test_deeper_garbage_in_a_result_is_reported_not_raised(tmp_path, base):
    results = {
        "stability": {"data": {"critical": [{"kind": 5}], "states": "x"}},
        "modes": {"data": {"modes": [{"label": 3}], "dof": None}},
        "robust": {"data": {"speeds": "abc"}, "method": [1]},
        "plant": {"data": {"order": [], "unstable": {}}},
    }
    path = write(tmp_path, "s.json", with_results(base, results))
    result = runner.invoke(app, ["report", str(path)])
    assert result.exit_code == 0, (result.output, result.exception)
    assert "cannot be shown" in result.stdout
    other = runner.invoke(app, ["diff", str(path), "great-belt", "--json"])
    assert other.exit_code == 0, (other.output, other.exception)


# --------------------------------------------------------------------------
# Markup and terminal escapes from a session
# --------------------------------------------------------------------------

ESC_NAME = "Evil \x1b[2J\x1b]0;owned\x07 bridge\x9b31m"


def assert_no_control(text: str) -> None:
    bad = [c for c in text if (ord(c) < 32 and c not in "\n\t") or 0x7F <= ord(c) <= 0x9F]
    assert bad == [], repr(bad)


def test_escape_sequences_in_the_name_never_reach_the_terminal(tmp_path, base):
    path = write(tmp_path, "s.json", changed(base, "name", ESC_NAME))
    modes = runner.invoke(app, ["modes", str(path), "--no-plot"])
    assert modes.exit_code == 0, modes.output
    assert_no_control(modes.stdout)
    assert "\\x1b[2J" in modes.stdout
    report = runner.invoke(app, ["report", str(path)])
    assert report.exit_code == 0
    assert_no_control(report.stdout)
    assert "\\x1b[2J" in report.stdout
    diff = runner.invoke(app, ["diff", str(path), "great-belt"])
    assert diff.exit_code == 0
    assert_no_control(diff.stdout)
    assert "\\x1b" in diff.stdout


def test_escape_sequences_in_messages_and_paths(tmp_path, base):
    data = changed(base, "bridge.sag\x1b[31m", 1.0)
    path = write(tmp_path, "s\x1b[1m.json", data)
    result = runner.invoke(app, ["modes", str(path), "--no-plot"])
    assert result.exit_code == 2
    assert_no_control(result.stderr)
    missing = runner.invoke(app, ["modes", str(tmp_path / "no\x1bsuch.json")])
    assert missing.exit_code == 2
    assert_no_control(missing.stderr)


def test_html_in_the_name_is_escaped_in_the_report(tmp_path, base):
    path = write(tmp_path, "s.json", changed(base, "name", "<script>alert(1)</script>"))
    for out in ("r.md", "r.html"):
        result = runner.invoke(app, ["report", str(path), "-o", str(tmp_path / out)])
        assert result.exit_code == 0, result.output
        text = (tmp_path / out).read_text()
        assert "<script>" not in text and "&lt;script&gt;" in text


MARKUP = ["[/x]", "[bold red]loud[/]", "a:smile:b", "[link=file:///etc]x[/link]"]


@pytest.mark.parametrize("name", MARKUP)
def test_markup_in_values_is_printed_as_it_is(name):
    for command in (["modes", "--no-plot"], ["plant", "--no-plot"]):
        result = runner.invoke(
            app, [command[0], "great-belt", "--set", f"name={name}", *command[1:]]
        )
        assert result.exit_code == 0, (result.output, result.exception)
        assert name in result.stdout


def test_markup_in_paths_is_printed_as_it_is(tmp_path):
    folder = tmp_path / "[red]["
    folder.mkdir()
    target = folder / "x].md"  # the path reads ".../[red][/x].md"
    result = runner.invoke(app, ["report", "great-belt", "-o", str(target)])
    assert result.exit_code == 0, (result.output, result.exception)
    assert str(target) in result.stderr.replace("\n", "")
    missing = runner.invoke(app, ["modes", str(folder / "x].json")])
    assert missing.exit_code == 2 and "[red][/x].json" in missing.stderr.replace("\n", "")


@pytest.mark.parametrize("command", ["study", "robust", "stability"])
def test_help_text_is_not_read_as_emoji_or_markup(command):
    result = runner.invoke(app, [command, "--help"], env={"COLUMNS": "200"})
    assert result.exit_code == 0
    assert "🅱" not in result.stdout
    if command == "study":
        assert "KEY=a:b:c" in result.stdout


# --------------------------------------------------------------------------
# Outputs never overwrite an input
# --------------------------------------------------------------------------


def session_file(tmp_path: Path, base: dict, name: str = "s.json", **keys) -> Path:
    data = copy.deepcopy(base)
    for key, value in keys.items():
        data = changed(data, key.replace("__", "."), value)
    return write(tmp_path, name, data)


def same_via_dots(path: Path) -> str:
    (path.parent / "x").mkdir(exist_ok=True)
    return str(path.parent / "x" / ".." / path.name)


def symlink_to(path: Path) -> str:
    link = path.parent / "link.out"
    link.symlink_to(path)
    return str(link)


OUTPUTS = [
    # (case, session file name, args after the session, flag named, how the output is given)
    ("report -o", "s.json", ["report"], ["-o"], "--out"),
    ("stability --out", "s.json", ["stability", "--no-plot"], ["--out"], "--out"),
    ("simulate --out", "s.json", ["simulate", "--speed", "60", "--no-plot"], ["--out"], "--out"),
    ("stability --figure", "s.svg", ["stability", "--no-plot"], ["--figure"], "--figure"),
    ("plant --export", "s.npz", ["plant", "--no-plot"], ["--export"], "--export"),
    ("study --out", "s.json", ["study", "--vary", "analysis.mode_count=4,6"], ["--out"], "--out"),
    (
        "study --out --resume",
        "s.json",
        ["study", "--vary", "analysis.mode_count=4,6", "--resume"],
        ["--out"],
        "--out",
    ),
]


@pytest.mark.parametrize("how", ["same", "dots", "symlink"])
@pytest.mark.parametrize(
    ("case", "name", "args", "option", "flag"), OUTPUTS, ids=[o[0] for o in OUTPUTS]
)
def test_an_output_is_never_the_session_file(
    tmp_path, base, case, name, args, option, flag, how, monkeypatch
):
    def no_work(*_args, **_kwargs):
        raise AssertionError("the job ran before the output path was checked")

    monkeypatch.setattr(cli, "run_job", no_work)
    path = session_file(tmp_path, base, name)
    before = path.read_bytes()
    target = {"same": str(path), "dots": same_via_dots(path), "symlink": symlink_to(path)}[how]
    result = runner.invoke(app, [args[0], str(path), *args[1:], *option, target])
    assert result.exit_code == 2, (case, result.output, result.exception)
    no_traceback(result)
    assert "is the session file" in result.stderr and flag in result.stderr, result.stderr
    assert path.read_bytes() == before


def test_robust_export_never_replaces_the_session(tmp_path, base, monkeypatch):
    monkeypatch.setattr(cli, "run_job", boom)
    path = session_file(tmp_path, base, "controller_U70.npz")
    before = path.read_bytes()
    args = ["robust", str(path), "--speeds", "70:70:1", "--export", str(tmp_path), "--no-plot"]
    result = runner.invoke(app, args)
    assert result.exit_code == 2, (result.output, result.exception)
    assert "--export" in result.stderr and "is the session file" in result.stderr
    assert path.read_bytes() == before
    elsewhere = runner.invoke(app, [*args[:5], str(tmp_path / "sub"), "--no-plot"])
    assert "RuntimeError: boom" in elsewhere.stderr  # checked, then the job ran


def test_an_output_is_never_the_derivatives_table(tmp_path, base, monkeypatch):
    monkeypatch.setattr(cli, "run_job", boom)
    table = tmp_path / "derivatives.csv"
    table.write_text("K,H1\n")
    path = session_file(tmp_path, base, aero__derivatives_table="derivatives.csv")
    result = runner.invoke(app, ["stability", str(path), "--out", str(table), "--no-plot"])
    assert result.exit_code == 2, (result.output, result.exception)
    assert "aero.derivatives_table" in result.stderr and "--out" in result.stderr
    assert table.read_text() == "K,H1\n"


def test_an_output_beside_the_session_is_fine(tmp_path, base):
    path = session_file(tmp_path, base)
    out = tmp_path / "r.md"
    result = runner.invoke(app, ["report", str(path), "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert out.read_text().startswith("# Design review")


# --------------------------------------------------------------------------
# The top-level guard of every command
# --------------------------------------------------------------------------


def test_every_command_is_guarded():
    unguarded = [
        c.name or c.callback.__name__
        for c in app.registered_commands
        if not getattr(c.callback, "guarded", False)
    ]
    assert unguarded == []
    assert getattr(app.registered_callback.callback, "guarded", False)


@pytest.mark.parametrize(
    "args",
    [
        ["modes", "great-belt", "--no-plot"],
        ["stability", "great-belt", "--no-plot"],
        ["report", "great-belt"],
        ["robust", "great-belt", "--no-plot"],
    ],
)
def test_an_unexpected_error_is_one_line_with_exit_1(args, monkeypatch):
    monkeypatch.setattr(cli, "run_job", boom)
    result = runner.invoke(app, args)
    assert result.exit_code == 1, (result.output, result.exception)
    no_traceback(result)
    lines = result.stderr.strip().splitlines()
    assert lines == [
        "error: RuntimeError: boom second line (run with --debug for the traceback)"
    ], lines


def test_unexpected_errors_outside_the_job_are_guarded_too(monkeypatch):
    monkeypatch.setattr(cli, "json_schema", boom)
    result = runner.invoke(app, ["schema"])
    assert result.exit_code == 1
    assert result.stderr.startswith("error: RuntimeError: boom")
    monkeypatch.setattr(cli, "load_session", boom)
    result = runner.invoke(app, ["diff", "great-belt", "great-belt"])
    assert result.exit_code == 1 and "--debug" in result.stderr


def test_debug_shows_the_traceback(monkeypatch):
    monkeypatch.setattr(cli, "run_job", boom)
    result = runner.invoke(app, ["--debug", "modes", "great-belt", "--no-plot"])
    assert result.exit_code == 1
    assert isinstance(result.exception, RuntimeError)
    again = runner.invoke(app, ["modes", "great-belt", "--no-plot"])
    assert again.exit_code == 1 and not isinstance(again.exception, RuntimeError)


@pytest.mark.parametrize("error", [Cancelled("stop"), KeyboardInterrupt()])
def test_cancelled_exits_130(error, monkeypatch):
    def stop(*_args, **_kwargs):
        raise error

    monkeypatch.setattr(cli, "run_job", stop)
    result = runner.invoke(app, ["modes", "great-belt", "--no-plot"])
    assert result.exit_code == 130, (result.output, result.exception)
    assert "cancelled" in result.stderr


def fake_study(cancelled: bool, notes: list[str]):
    from core.study import StudyResult

    point = {
        "index": 0,
        "params": {"analysis.mode_count": 4},
        "status": "ok",
        "flutter": 70.0,
        "divergence": None,
        "target_speed": 60.0,
    }
    return StudyResult(
        points=[point],
        varied=["analysis.mode_count"],
        fingerprint="f",
        total=2,
        settings={"target_gamma": 6.0},
        pending=[{"analysis.mode_count": 6}] if cancelled else [],
        cancelled=cancelled,
        notes=notes,
    )


@pytest.mark.parametrize("json_out", [False, True])
def test_a_cancelled_study_exits_130_after_printing_what_was_kept(tmp_path, monkeypatch, json_out):
    monkeypatch.setattr(cli, "run_job", lambda *a, **k: fake_study(True, []))
    args = [
        "study",
        "great-belt",
        "--vary",
        "analysis.mode_count=4,6",
        "--no-plot",
        "--out",
        str(tmp_path / "r.jsonl"),
    ]
    result = runner.invoke(app, [*args, "--json"] if json_out else args)
    assert result.exit_code == 130, (result.output, result.exception)
    if json_out:
        assert json.loads(result.stdout)["cancelled"] is True
    else:
        assert "1 of 2 points" in result.stdout and "--resume" in result.stderr


def test_study_overwrite_is_passed_and_notes_are_printed(tmp_path, monkeypatch):
    seen = {}

    def run(name, base, request, **kwargs):
        seen["request"] = request
        return fake_study(False, ["kept the old results as r.jsonl.2026 (backup)"])

    monkeypatch.setattr(cli, "run_job", run)
    args = [
        "study",
        "great-belt",
        "--vary",
        "analysis.mode_count=4,6",
        "--no-plot",
        "--out",
        str(tmp_path / "r.jsonl"),
    ]
    result = runner.invoke(app, [*args, "--overwrite"])
    assert result.exit_code == 0, (result.output, result.exception)
    assert seen["request"].overwrite is True
    assert "note: kept the old results" in result.stderr
    runner.invoke(app, args)
    assert not seen["request"].overwrite


def test_printable_escapes_every_control_character():
    from flaptui.text import one_line, printable

    assert printable("a\x1b[2Jb") == "a\\x1b[2Jb"
    assert printable("\x9b31m\x07\x00\x7f") == "\\x9b31m\\x07\\x00\\x7f"
    assert printable("abc\u202edcba") == "abc\\u202edcba"  # a right-to-left override
    assert printable("x\udc80y") == "x\\udc80y"
    assert printable("two\nlines\tand tabs") == "two\\x0alines\\x09and tabs"
    assert printable("two\nlines\tand tabs\x1b", lines=True) == "two\nlines\tand tabs\\x1b"
    assert printable("Øresund bridge, 大桥 [/x] :smile:") == "Øresund bridge, 大桥 [/x] :smile:"
    assert one_line(RuntimeError("first\n\n  second\x1b")) == "first second\\x1b"
    assert printable(10**5000) == "(a int too long to show)"


def test_a_file_that_cannot_be_written_exits_1_with_one_line(tmp_path, monkeypatch):
    """Disk full or read-only: exit 1, the path and the cause, the old file intact."""
    from core.errors import WriteFailed

    target = tmp_path / "review.md"
    target.write_text("old review\n")

    def full(path, text):
        raise WriteFailed(str(path), "No space left on device")

    # Every name the writer may be bound to (flaptui.report binds it at import).
    monkeypatch.setattr("core.session.write_atomic", full)
    monkeypatch.setattr("core.atomic.write_atomic", full)
    monkeypatch.setattr("flaptui.report.write_atomic", full)
    result = runner.invoke(app, ["report", "great-belt", "-o", str(target)])
    assert result.exit_code == 1, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "No space left on device" in lines[0] and str(target) in lines[0]
    assert "Traceback" not in result.output
    assert target.read_text() == "old review\n"
