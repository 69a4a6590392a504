"""The `modes` and `schema` commands, called as a user would."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from core.structure.analysis import run_modes
from flaptui.cli import app

runner = CliRunner()


def test_modes_json_great_belt(great_belt):
    result = runner.invoke(app, ["modes", "sessions/great-belt.json", "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert 300 <= data["dof"] <= 420
    modes = data["modes"]
    kinds = {m["kind"] for m in modes}
    assert kinds == {"vertical", "torsional", "lateral"}

    def first(kind):
        return next(
            m["frequency_hz"] for m in modes if m["kind"] == kind and m["symmetry"] == "symmetric"
        )

    assert 0.09 <= first("vertical") <= 0.11
    assert 0.24 <= first("torsional") <= 0.31
    # the command is a thin wrapper: same numbers as the action function
    direct = run_modes(great_belt)
    assert [m["frequency_hz"] for m in modes] == [m.frequency_hz for m in direct.modes]


def test_modes_table_and_plots_by_bundled_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # bundled names work from any folder
    result = runner.invoke(app, ["modes", "great-belt", "--count", "2"])
    assert result.exit_code == 0, result.output
    assert "natural modes" in result.stdout
    assert "Mode shapes" in result.stdout


def test_bad_override_exits_2_and_names_the_key():
    result = runner.invoke(
        app, ["modes", "sessions/great-belt.json", "--set", "bridge.cables.area=-1"]
    )
    assert result.exit_code == 2
    assert "bridge.cables.area" in result.stderr
    assert "Traceback" not in result.output


def test_bad_files_exit_2(tmp_path):
    broken = tmp_path / "broken.json"
    broken.write_text('{"format": "flaptui-session", "version": 1, "name": ')
    for target in (str(broken), str(tmp_path), str(tmp_path / "none.json")):
        result = runner.invoke(app, ["modes", target, "--json"])
        assert result.exit_code == 2, target
        assert result.stdout == ""
        assert len(result.stderr.strip().splitlines()) == 1


def test_schema_is_json():
    result = runner.invoke(app, ["schema"])
    assert result.exit_code == 0
    schema = json.loads(result.stdout)
    assert "bridge" in schema["properties"]


import pytest  # noqa: E402


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("bridge.element_length=0", "bridge.element_length"),
        ("bridge.element_length=600", "bridge.element_length"),
        ("bridge.girder.I_vertical=nan", "bridge.girder.I_vertical"),
        ("bridge.girder.E=-2", "bridge.girder.E"),
        ("bridge.sag=2000", "bridge.sag"),
        ("bridge.spans=-535,1624,535", "bridge.spans"),
        ("bridge.cables.stretch=rigid", "bridge.cables.stretch"),
        ("bridge.girder.colour=red", "bridge.girder.colour"),
        ("aero.rho=thick", "aero.rho"),
    ],
)
def test_bad_values_exit_2_with_one_line(override, key):
    result = runner.invoke(app, ["modes", "great-belt", "--json", "--set", override])
    assert result.exit_code == 2
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0]
    assert "Traceback" not in result.stderr
