"""The `plant` command (issue 5 acceptance)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from core.session.files import load_session
from core.stability.analysis import run_stability
from flaptui.cli import app

runner = CliRunner()


@pytest.fixture(scope="module")
def flutter_speed() -> float:
    session, _ = load_session("long-span-2400")
    return run_stability(session, speeds=list(np.arange(40.0, 70.0, 1.0))).first("flutter").speed


def test_plant_above_and_below_flutter(tmp_path, flutter_speed):
    above = tmp_path / "p.npz"
    result = runner.invoke(
        app,
        [
            "plant",
            "long-span-2400",
            "--speed",
            f"{flutter_speed + 3:.2f}",
            "--set",
            "flaps.count=11",
            "--export",
            str(above),
            "--json",
        ],
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert len(data["inputs"]) == 22 and len(data["outputs"]) == 11
    assert data["unstable"] > 0
    arrays = np.load(above)
    eig = np.linalg.eigvals(arrays["A"])
    assert np.all(np.isfinite(eig)) and np.max(eig.real) > 0
    assert arrays["B"].shape == (arrays["A"].shape[0], 22)

    result = runner.invoke(
        app,
        [
            "plant",
            "long-span-2400",
            "--speed",
            f"{flutter_speed - 17:.2f}",
            "--set",
            "flaps.count=11",
            "--json",
        ],
    )
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["unstable"] == 0


def test_plant_mat_export_and_table(tmp_path):
    target = tmp_path / "p.mat"
    result = runner.invoke(
        app,
        ["plant", "great-belt", "--speed", "60", "--model", "section", "--export", str(target)],
    )
    assert result.exit_code == 0, result.output
    assert "section plant at 60 m/s" in result.stdout
    import scipy.io

    mat = scipy.io.loadmat(target)
    assert mat["B"].shape[1] == 2 and mat["C"].shape[0] == 1


def test_plant_bad_requests_exit_2():
    result = runner.invoke(
        app, ["plant", "long-span-2400", "--speed", "60", "--set", "flaps.count=400"]
    )
    assert result.exit_code == 2
    assert "flaps.count" in result.stderr
    result = runner.invoke(app, ["plant", "great-belt", "--speed", "60", "--model", "wing"])
    assert result.exit_code == 2
    result = runner.invoke(
        app, ["plant", "great-belt", "--speed", "60", "--input-signal", "beta_x"]
    )
    assert result.exit_code == 2
    assert "--input-signal" in result.stderr
