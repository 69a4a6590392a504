"""`robust`, `layout` and `simulate` commands (issue 6)."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from core.control.coprime import gamma_min, robustness_index
from flaptui.cli import app

runner = CliRunner()


def test_robust_section_export_matches_independent_index(tmp_path):
    result = runner.invoke(
        app,
        [
            "robust",
            "long-span-2400",
            "--design",
            "section",
            "--speeds",
            "47.4:65.4:9",
            "--json",
            "--export",
            str(tmp_path),
        ],
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["speeds"] == [47.4, 56.4, 65.4]
    assert all(g is not None and g < 10 for g in data["gamma"])
    for u, g, gm in zip(data["speeds"], data["gamma"], data["gamma_min"], strict=True):
        p = np.load(tmp_path / f"plant_U{u:g}.npz")
        k = np.load(tmp_path / f"controller_U{u:g}.npz")
        plant = tuple(p[x] for x in "ABCD")
        controller = tuple(k[x] for x in "ABCD")
        assert robustness_index(plant, controller) == __import__("pytest").approx(g, rel=0.02)
        assert gamma_min(plant) == __import__("pytest").approx(gm, rel=0.02)


def test_robust_table_and_bad_input():
    result = runner.invoke(
        app, ["robust", "long-span-2400", "--design", "section", "--speeds", "50:60:10"]
    )
    assert result.exit_code == 0, result.output
    assert "section design" in result.stdout and "positive feedback" in result.stdout
    bad = runner.invoke(app, ["robust", "long-span-2400", "--design", "wing"])
    assert bad.exit_code == 2 and "control.design" in bad.stderr
    bad = runner.invoke(app, ["robust", "long-span-2400", "--speeds", "60:50:1"])
    assert bad.exit_code == 2


def test_layout_and_simulate():
    result = runner.invoke(
        app,
        [
            "layout",
            "long-span-2400",
            "--counts",
            "5,11",
            "--speeds",
            "60:66:6",
            "--target-gamma",
            "6",
            "--json",
        ],
    )
    assert result.exit_code == 0, result.output
    rows = json.loads(result.stdout)["rows"]
    assert [r["count"] for r in rows] == [5, 11]
    result = runner.invoke(
        app,
        [
            "simulate",
            "long-span-2400",
            "--speed",
            "61",
            "--flaps",
            "11",
            "--duration",
            "60",
            "--json",
        ],
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    open_pitch = np.abs(data["open_loop"]["pitch_mid"])
    closed_pitch = np.abs(data["closed_loop"]["pitch_mid"])
    assert open_pitch[-200:].max() > open_pitch[:200].max()  # grows
    assert closed_pitch[-200:].max() < 0.5 * closed_pitch[:200].max()  # decays
    assert max(data["closed_loop"]["flap_max_deg"]) < 15
