"""The `study` command: a small grid on local workers, and bad grids."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from flaptui.cli import app

runner = CliRunner()


def test_study_json_and_resume(tmp_path):
    out = tmp_path / "s.jsonl"
    args = [
        "study",
        "long-span-2400",
        "--vary",
        "control.gamma_factor=1.1,1.5",
        "--design",
        "section",
        "--speeds",
        "50:62:6",
        "--target-gamma",
        "3",
        "--workers",
        "2",
        "--out",
        str(out),
        "--json",
    ]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["varied"] == ["control.gamma_factor"]
    points = data["points"]
    assert [p["params"]["control.gamma_factor"] for p in points] == [1.1, 1.5]
    assert all(p["status"] == "ok" and p["speeds"] == [50.0, 56.0, 62.0] for p in points)
    assert points[0]["target_speed"] >= points[1]["target_speed"]  # larger factor, larger gamma
    lines = out.read_text().splitlines()
    assert len(lines) == 2
    again = runner.invoke(app, [*args, "--resume"])
    assert again.exit_code == 0, again.output
    assert json.loads(again.stdout)["points"] == points
    assert len(out.read_text().splitlines()) == 2  # nothing recomputed


def test_study_bad_grid_exits_2_before_running(tmp_path):
    result = runner.invoke(
        app,
        [
            "study",
            "great-belt",
            "--vary",
            "bridge.sag=100,3000",
            "--out",
            str(tmp_path / "x.jsonl"),
        ],
    )
    assert result.exit_code == 2
    assert "bridge.sag" in result.stderr and "3000" in result.stderr
    assert not (tmp_path / "x.jsonl").exists()
    result = runner.invoke(app, ["study", "great-belt", "--vary", "bridge.colour=1,2"])
    assert result.exit_code == 2 and "bridge.colour" in result.stderr


def test_a_base_made_valid_by_the_variations_is_a_study(tmp_path):
    """The base need not be valid alone: --vary may supply the value that makes it so."""
    out = tmp_path / "m.jsonl"
    args = ["study", "great-belt", "--set", "analysis.mode_count=0", "--out", str(out)]
    args += ["--vary", "analysis.mode_count=4,6", "--design", "section", "--speeds", "70:70:1"]
    result = runner.invoke(app, [*args, "--workers", "1", "--json"])
    assert result.exit_code == 0, result.output
    points = json.loads(result.stdout)["points"]
    assert [p["status"] for p in points] == ["ok", "ok"]


def test_study_settings_are_checked_by_their_keys(tmp_path):
    base = ["study", "great-belt", "--vary", "flaps.count=5,7", "--out", str(tmp_path / "b")]
    for args, words in (
        (["--design", "wing"], "--design (control.design)"),
        (["--target-gamma", "0.5"], "--target-gamma (control.target_gamma)"),
        (["--speeds", "9:1:1"], "--speeds (control.speeds"),
        (["--workers", "0"], "--workers"),
    ):
        result = runner.invoke(app, [*base, *args])
        assert result.exit_code == 2, (args, result.output)
        assert words in result.stderr, result.stderr
    result = runner.invoke(app, ["study", "great-belt", "--out", str(tmp_path / "c")])
    assert result.exit_code == 2 and "--vary" in result.stderr


def test_finished_points_are_never_wiped_without_asking(tmp_path):
    out = tmp_path / "r.jsonl"
    args = ["study", "great-belt", "--vary", "flaps.trail_width=2,3", "--design", "section"]
    args += ["--speeds", "70:70:1", "--workers", "1", "--out", str(out), "--json"]
    first = runner.invoke(app, args)
    assert first.exit_code == 0, first.output
    before = out.read_bytes()
    again = runner.invoke(app, args)
    assert again.exit_code == 2 and "--out" in again.stderr
    assert "--resume" in again.stderr and "--overwrite" in again.stderr
    assert out.read_bytes() == before
    fresh = runner.invoke(app, [*args, "--overwrite"])
    assert fresh.exit_code == 0, fresh.output
    backups = list(tmp_path.glob("r.jsonl.*.bak"))
    assert len(backups) == 1 and backups[0].read_bytes() == before
    assert "backup" in fresh.stderr or "kept" in fresh.stderr


def test_bad_study_inputs_exit_2_fast(tmp_path):
    import time

    base = ["study", "great-belt", "--out", str(tmp_path / "x.jsonl")]
    for extra, words in (
        (["--vary", "flaps.lead_width=nan,1"], "flaps.lead_width"),
        (["--vary", "flaps.count=5,7", "--scheduler", "not a url"], "--scheduler"),
    ):
        clock = time.perf_counter()
        result = runner.invoke(app, [*base, *extra])
        assert result.exit_code == 2, (extra, result.output)
        assert words in result.stderr and "Traceback" not in result.output
        assert time.perf_counter() - clock < 8  # not a speed target: no wait for a timeout
