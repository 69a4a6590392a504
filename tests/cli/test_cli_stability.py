"""The `stability` command."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from flaptui.cli import app

runner = CliRunner()


def test_stability_json_section(tmp_path):
    csv = tmp_path / "branches.csv"
    result = runner.invoke(
        app,
        [
            "stability",
            "great-belt",
            "--model",
            "section",
            "--speeds",
            "60:90:2",
            "--json",
            "--out",
            str(csv),
        ],
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    kinds = [c["kind"] for c in data["critical"]]
    assert kinds[0] == "flutter"
    assert {"speed", "frequency_hz", "branch"} <= set(data["critical"][0])
    assert data["branches"][0]["speeds"][-1] == 90.0  # stop included
    assert csv.read_text().startswith("branch,speed_m_s")


def test_stability_section_overrides_without_section_block():
    result = runner.invoke(
        app,
        [
            "stability",
            "long-span-2400",
            "--model",
            "section",
            "--speeds",
            "40:80:2",
            "--set",
            "section.mass=30000",
            "--json",
            "--no-plot",
        ],
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["section"]["mass"] == 30000.0
    assert "f_pitch" in data["section"]["derived"]


def test_stability_bad_speeds_exit_2():
    result = runner.invoke(app, ["stability", "great-belt", "--speeds", "fast"])
    assert result.exit_code == 2
    result = runner.invoke(app, ["stability", "great-belt", "--speeds", "80:10:1"])
    assert result.exit_code == 2
    assert "analysis.speeds.stop" in result.stderr


def test_stability_table_words():
    result = runner.invoke(app, ["stability", "great-belt", "--speeds", "70:90:1", "--no-plot"])
    assert result.exit_code == 0, result.output
    assert "flutter 77." in result.stdout
