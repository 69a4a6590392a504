"""The CLI and the app run the same job layer: same design, same numbers.

For both bundled sessions (made small enough to run quickly, through the
session itself so that neither face is given a flag the other lacks), each
control action runs once through ``flaptui ... --json`` and once as the
app's job, and the two results must agree in everything but timings.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from typer.testing import CliRunner

from core.session import bundled_path
from flaptui.app import FlaptuiApp
from flaptui.cli import app as cli

SIZE = (120, 40)

#: Small runs of each session's own kind (values are session keys).
SMALL = {
    "great-belt": {
        "control": {
            "design": "section",
            "speeds": {"start": 70, "stop": 76, "step": 3},
            "layout_counts": [5, 9],
            "target_gamma": 6,
        },
        "flaps": {"count": 5},
        "simulation": {"speeds": [72], "duration": 6, "design": "diagonal"},
        "analysis": {"aero_modes": 4},
    },
    "long-span-2400": {
        "control": {
            "design": "fe",
            "speeds": {"start": 56, "stop": 60, "step": 2},
            "layout_counts": [5, 11],
            "target_gamma": 6,
        },
        "simulation": {"speeds": [58], "duration": 6},
        "analysis": {"aero_modes": 4},
    },
}

#: Keys that measure time or the machine, not the result.
VOLATILE = {"timings", "seconds", "worker", "started", "finished", "elapsed", "time_s"}


def comparable(value):
    """Drop timings; round floats to 9 significant digits (JSON round trip)."""
    if isinstance(value, dict):
        return {
            k: comparable(v)
            for k, v in value.items()
            if k not in VOLATILE and not (k.endswith("_s") and isinstance(v, float))
        }
    if isinstance(value, list):
        return [comparable(v) for v in value]
    if isinstance(value, float) and math.isfinite(value):
        return float(f"{value:.9g}")
    return value


def small_session(tmp_path: Path, name: str) -> Path:
    data = json.loads(bundled_path(name).read_text())
    for block, values in SMALL[name].items():
        data.setdefault(block, {}).update(values)
    data["results"] = {}
    target = tmp_path / f"{name}.json"
    target.write_text(json.dumps(data))
    return target


def run_cli(*args: str) -> dict:
    result = CliRunner().invoke(cli, [*args, "--json", "--no-plot"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


async def run_app_job(path: Path, job: str, before=None) -> dict:
    app = FlaptuiApp(path)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        if before is not None:
            await before(app, pilot)
        app.start(job)
        await app.workers.wait_for_complete()
        await pilot.pause()
        await pilot.pause()
        record = (app.data.get("results") or {}).get(job)
        assert record is not None, f"the app's {job} job stored no result: {app.sub_title}"
        return record["data"]


@pytest.fixture(params=sorted(SMALL))
def session(request, tmp_path) -> Path:
    return small_session(tmp_path, request.param)


async def test_robust(session):
    assert comparable(run_cli("robust", str(session))) == comparable(
        await run_app_job(session, "robust")
    )


async def test_layout(session):
    assert comparable(run_cli("layout", str(session))) == comparable(
        await run_app_job(session, "layout")
    )


async def test_simulate(session):
    from_cli = run_cli("simulate", str(session))
    from_app = await run_app_job(session, "simulation")
    assert from_cli["speeds"] == from_app["speeds"] == SMALL[session.stem]["simulation"]["speeds"]
    assert comparable(from_cli) == comparable(from_app)


@pytest.mark.slow
async def test_study(session, tmp_path):
    from textual.widgets import Input

    vary = "flaps.trail_width=2,3"
    out = tmp_path / "cli.study.jsonl"
    from_cli = run_cli("study", str(session), "--vary", vary, "--workers", "1", "--out", str(out))

    async def fill(app, pilot):
        app.query_one("#study-vary", Input).value = vary
        app.query_one("#study-workers", Input).value = "1"
        await pilot.pause()

    from_app = await run_app_job(session, "study", fill)
    assert from_cli["settings"] == from_app["settings"]
    points = [comparable(p) for p in from_cli["points"]]
    assert points == [comparable(p) for p in from_app["points"]]
    assert all(p["status"] == "ok" for p in from_cli["points"])
