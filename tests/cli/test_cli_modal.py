"""Modal bridges from the command line: `import-modes`, `modes --export` and the
analyses of a session whose bridge is a modal file (issue 16's acceptance)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from typer.testing import CliRunner

from core.session import bundled_folder
from flaptui.cli import app

runner = CliRunner()
IABSE = bundled_folder() / "modal" / "great-belt-iabse.modal.json"


def stability(args: list[str]) -> dict:
    result = runner.invoke(app, ["stability", *args, "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    return data.get("result", data)


def speeds(data: dict) -> list[tuple[str, float]]:
    return [(c["kind"], c["speed"]) for c in data["critical"]]


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> Path:
    """The bundled Great Belt's modes, exported by the CLI, and a session around them."""
    folder = tmp_path_factory.mktemp("gb-modal")
    modes = folder / "gb-modes.json"
    result = runner.invoke(app, ["modes", "great-belt", "--export", str(modes), "--json"])
    assert result.exit_code == 0, result.output
    result = runner.invoke(
        app, ["import-modes", str(modes), "--session", str(folder / "gb-modal.json"), "--json"]
    )
    assert result.exit_code == 0, result.output
    return folder


def test_acceptance_export_then_a_session_gives_the_built_in_critical_speeds(exported):
    session = json.loads((exported / "gb-modal.json").read_text())
    assert session["bridge"]["model"] == "modal"
    assert session["bridge"]["modal_file"] == "gb-modes.json"  # relative to the session
    ours = stability([str(exported / "gb-modal.json")])
    built_in = stability(["great-belt"])
    assert [k for k, _ in speeds(ours)] == [k for k, _ in speeds(built_in)]
    for (_, a), (_, b) in zip(speeds(ours), speeds(built_in), strict=True):
        assert abs(a - b) <= 0.01
    assert any("modal file" in note for note in ours["notes"])


def test_acceptance_the_bundled_iabse_session():
    data = stability(["great-belt-iabse"])
    flutter = next(c for c in data["critical"] if c["kind"] == "flutter")
    divergence = next(c for c in data["critical"] if c["kind"] == "divergence")
    # docs/validation.md section 9: 82.13 m/s at 0.179 Hz (paper 82) and 90.64 (paper 90)
    assert flutter["speed"] == pytest.approx(82.13, abs=0.02)
    assert flutter["frequency_hz"] == pytest.approx(0.179, abs=0.001)
    assert divergence["speed"] == pytest.approx(90.64, abs=0.02)
    # the closed form of the first symmetric torsion mode alone, with the quartic
    # circulation function's C(0) = 0.995: 2 pi f sqrt(I / (pi rho b^2 C(0)))
    closed = 2 * math.pi * 0.2784 * math.sqrt(2.47e6 / (math.pi * 1.225 * 15.5**2 * 0.995))
    assert divergence["speed"] == pytest.approx(closed, rel=2e-3)


def test_import_refuses_an_existing_session_and_names_the_option(tmp_path):
    target = tmp_path / "s.json"
    target.write_text("{}")
    result = runner.invoke(app, ["import-modes", str(IABSE), "--session", str(target)])
    assert result.exit_code == 2
    assert "--session" in result.stderr and "--force" in result.stderr
    assert target.read_text() == "{}"  # untouched
    result = runner.invoke(app, ["import-modes", str(IABSE), "--session", str(target), "--force"])
    assert result.exit_code == 0, result.output
    assert json.loads(target.read_text())["bridge"]["model"] == "modal"


def test_import_without_masses_needs_them_explicitly(tmp_path):
    data = json.loads(IABSE.read_text())
    data["mass_per_length"] = data["inertia_per_length"] = None
    modes = tmp_path / "m.json"
    modes.write_text(json.dumps(data))
    target = tmp_path / "s.json"
    result = runner.invoke(app, ["import-modes", str(modes), "--session", str(target)])
    assert result.exit_code == 2
    assert "section.mass" in result.stderr and "section.inertia" in result.stderr
    assert not target.exists()
    masses = ["--mass", "22740", "--inertia", "2.47e6"]
    result = runner.invoke(app, ["import-modes", str(modes), "--session", str(target), *masses])
    assert result.exit_code == 0, result.output
    assert json.loads(target.read_text())["section"]["mass"] == 22740


def broken(data: dict, case: str) -> dict:
    data = json.loads(json.dumps(data))
    if case == "short shape":
        data["modes"][0]["vertical"] = data["modes"][0]["vertical"][:5]
    elif case == "NaN":
        data["modes"][8]["torsion"][3] = "NaN"  # JSON has no NaN literal: a string
    elif case == "x decreasing":
        data["x"][2], data["x"][3] = data["x"][3], data["x"][2]
    elif case == "zero frequency":
        data["modes"][1]["frequency_hz"] = 0
    elif case == "no torsion":
        del data["modes"][8]["torsion"]
    return data


FIELDS = {
    "short shape": "modes[0].vertical",
    "NaN": "modes[8].torsion",
    "x decreasing": "x",
    "zero frequency": "modes[1].frequency_hz",
    "no torsion": "modes[8].torsion",
}


@pytest.mark.parametrize("case", sorted(FIELDS))
def test_a_malformed_file_exits_2_naming_the_field(tmp_path, case):
    modes = tmp_path / "m.json"
    text = json.dumps(broken(json.loads(IABSE.read_text()), case))
    modes.write_text(text.replace('"NaN"', "NaN"))  # a real NaN, as Python's json writes it
    result = runner.invoke(
        app, ["import-modes", str(modes), "--session", str(tmp_path / "s.json")]
    )
    assert result.exit_code == 2, result.output
    assert FIELDS[case] in result.stderr
    assert "Traceback" not in result.output
    assert not (tmp_path / "s.json").exists()
    # the same file behind a session: every analysis names it too
    modal_session(tmp_path / "b.json", {"model": "modal", "modal_file": "m.json"})
    result = runner.invoke(app, ["stability", str(tmp_path / "b.json"), "--json"])
    assert result.exit_code == 2, result.output
    assert f"bridge.modal_file: {FIELDS[case]}" in result.stderr
    assert result.stdout == ""


def modal_session(path: Path, bridge: dict) -> None:
    """A session file with this bridge block and every other block at its default."""
    session = {"format": "flaptui-session", "version": 2, "name": path.stem, "bridge": bridge}
    path.write_text(json.dumps(session))


def test_a_modal_session_without_its_file_exits_2(tmp_path):
    modal_session(tmp_path / "s.json", {"model": "modal", "modal_file": "gone.json"})
    result = runner.invoke(app, ["stability", str(tmp_path / "s.json")])
    assert result.exit_code == 2
    assert "bridge.modal_file" in result.stderr and "not found" in result.stderr
    modal_session(tmp_path / "s.json", {"model": "modal"})
    result = runner.invoke(app, ["stability", str(tmp_path / "s.json")])
    assert result.exit_code == 2
    assert "bridge.modal_file: missing" in result.stderr


def test_the_modes_of_a_modal_session_and_its_export(exported, tmp_path):
    result = runner.invoke(app, ["modes", "great-belt-iabse", "--no-plot"])
    assert result.exit_code == 0, result.output
    assert "from modal/great-belt-iabse.modal.json" in " ".join(result.stdout.split())
    again = tmp_path / "again.json"
    result = runner.invoke(
        app, ["modes", str(exported / "gb-modal.json"), "--export", str(again), "--json"]
    )
    assert result.exit_code == 0, result.output
    # a modal session's export is its file, as the analyses read it
    assert json.loads(again.read_text()) == json.loads((exported / "gb-modes.json").read_text())
    # the modal file is an input of the session: never an output
    result = runner.invoke(
        app,
        ["modes", str(exported / "gb-modal.json"), "--export", str(exported / "gb-modes.json")],
    )
    assert result.exit_code == 2
    assert "--export" in result.stderr


def test_the_full_order_model_is_refused_naming_the_key():
    result = runner.invoke(app, ["stability", "great-belt-iabse", "--set", "analysis.model=full"])
    assert result.exit_code == 2
    assert "analysis.model" in result.stderr


def test_a_study_of_a_modal_session_finds_its_file_from_any_folder(tmp_path, monkeypatch):
    """The points are validated again on a worker: the modal file's path goes absolute."""
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "st.jsonl"
    grid = ["--vary", "aero.rho=1.225", "--workers", "1", "--out", str(out)]
    result = runner.invoke(app, ["study", "great-belt-iabse", *grid, "--json"])
    assert result.exit_code == 0, result.output
    (point,) = json.loads(result.stdout)["points"]
    assert point["status"] == "ok", point["error"]
    assert point["flutter"] == pytest.approx(82.13, abs=0.02)
