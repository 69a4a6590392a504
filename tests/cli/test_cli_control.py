"""`robust`, `layout` and `simulate` commands (issue 6)."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from core.control import gamma_min, robustness_index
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
            "--flaps",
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


def test_flags_accept_what_their_session_key_accepts():
    """A flag's error names the flag and the key, with the schema's own message."""
    for args, flag, key in (
        (["--gamma-factor", "0.5"], "--gamma-factor", "control.gamma_factor"),
        (["--order", "-2"], "--order", "control.order"),
        (["--order", "two"], "--order", "control.order"),
        (["--flaps", "0"], "--flaps", "flaps.count"),
        (["--coverage", "2"], "--coverage", "flaps.coverage"),
        (["--speeds", "a:b:c"], "--speeds", "control.speeds"),
    ):
        bad = runner.invoke(app, ["robust", "long-span-2400", *args, "--json"])
        assert bad.exit_code == 2, (args, bad.output)
        assert f"{flag} ({key}" in bad.stderr, bad.stderr
        assert "Traceback" not in bad.output
    same = runner.invoke(
        app, ["robust", "long-span-2400", "--set", "control.gamma_factor=0.5", "--json"]
    )
    assert same.exit_code == 2 and "control.gamma_factor: must be >= 1" in same.stderr
    both = runner.invoke(app, ["robust", "long-span-2400", "--flaps", "5", "--coverage", "0.5"])
    assert both.exit_code == 2 and "--coverage" in both.stderr


def test_order_none_and_the_deprecated_zero():
    base = ["robust", "long-span-2400", "--design", "section", "--speeds", "50:50:1", "--json"]
    reduced = ["--set", "control.order=4"]
    full = json.loads(runner.invoke(app, base).stdout)
    none = runner.invoke(app, [*base, *reduced, "--order", "none"])
    zero = runner.invoke(app, [*base, *reduced, "--order", "0"])
    assert none.exit_code == 0 and zero.exit_code == 0, zero.output
    assert "deprecated" in zero.stderr and "--order none" in zero.stderr
    for result in (none, zero):
        data = json.loads(result.stdout)
        assert data["order"] is None and data["gamma"] == full["gamma"]
    four = json.loads(runner.invoke(app, [*base, *reduced]).stdout)
    assert four["order"] == 4


def test_controller_command():
    result = runner.invoke(
        app, ["controller", "long-span-2400", "--speed", "56", "--design", "section", "--json"]
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["speed"] == 56 and data["design"]["design"] == "section"
    assert data["map"] and data["response"]
    text = runner.invoke(
        app, ["controller", "long-span-2400", "--speed", "56", "--design", "section", "--no-plot"]
    )
    assert text.exit_code == 0 and "positive feedback" in text.stdout


def test_a_key_set_otherwise_is_not_blamed_on_a_flag():
    bad = runner.invoke(
        app, ["robust", "long-span-2400", "--set", "control.speeds.start=0", "--design", "fe"]
    )
    assert bad.exit_code == 2
    assert "control.speeds" in bad.stderr and "--speeds" not in bad.stderr
    assert "--design" not in bad.stderr


def test_simulate_names_its_own_option():
    bad = runner.invoke(app, ["simulate", "long-span-2400", "--speed", "-5", "--json"])
    assert bad.exit_code == 2 and "--speed (simulation.speeds)" in bad.stderr


def test_an_error_in_a_log_is_one_line():
    """No progress bar outside a terminal, so nothing precedes the error line."""
    bad = runner.invoke(app, ["robust", "long-span-2400", "--gamma-factor", "0.5"])
    assert bad.exit_code == 2
    assert bad.stderr.splitlines() == [
        "error: --gamma-factor (control.gamma_factor): must be >= 1, got 0.5 "
        "(allowed: >= 1 and <= 100)"
    ]
