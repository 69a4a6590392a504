"""The Textual app driven with Pilot: editing, analyses, cancelling, sessions."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from pilot_steps import settle
from textual.widgets import DataTable, Input, Static

from core.session.files import bundled_path
from flaptui.app import FlaptuiApp, FlaptuiCommands, ParamField

SIZE = (120, 40)


def text_of(app, selector: str) -> str:
    return str(app.query_one(selector, Static).render())


@pytest.fixture
def long_span_file(tmp_path) -> Path:
    target = tmp_path / "ls.json"
    shutil.copy(bundled_path("long-span-2400"), target)
    return target


async def edit(pilot, app, key: str, text: str) -> ParamField:
    field = await app.show_field(key)
    field.query_one(Input).value = text
    # the views follow once typing pauses (forms.RESULTS_DELAY_S); wait for that
    await pilot.pause(0.6)
    return field


async def test_opens_the_session(session_file):
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        assert "Great Belt East Bridge" in app.title
        assert "*" not in app.title
        assert "All parameters valid" in text_of(app, "#validity")


async def test_valid_and_invalid_edits(session_file):
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        field = await edit(pilot, app, "bridge.sag", "200")
        assert app.data["bridge"]["sag"] == 200.0
        assert "*" in app.title
        assert not field.has_class("-invalid")

        field = await edit(pilot, app, "bridge.cables.area", "-1")
        assert field.has_class("-invalid")
        error = str(field.query_one(".field-error", Static).render())
        assert "must be > 0" in error and "allowed" in error
        assert "bridge.cables.area" in text_of(app, "#validity")
        await pilot.press("f6")  # blocked while a field is invalid
        await pilot.pause()
        assert app.job is None
        assert "stability" not in (app.data.get("results") or {})

        field = await edit(pilot, app, "bridge.cables.area", "0.44")
        assert not field.has_class("-invalid")


async def test_run_modes_and_stability(session_file):
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await pilot.press("f5")
        await settle(app, pilot)
        assert app.query_one("#modes-table", DataTable).row_count >= 10
        await pilot.press("f6")
        await settle(app, pilot)
        summary = text_of(app, "#summary")
        assert "flutter 77." in summary and "divergence 81." in summary
        assert app.query_one("#critical-table", DataTable).row_count >= 2
        stored = app.data["results"]["stability"]
        assert {"fingerprint", "flaptui", "computed", "method", "data"} <= set(stored)
        assert "of the current parameters" in text_of(app, "#stability-banner")
        await edit(pilot, app, "aero.rho", "1.2")
        assert "OUT OF DATE" in text_of(app, "#stability-banner")


async def test_cancel_keeps_previous_results(session_file):
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await pilot.press("f6")
        await settle(app, pilot)
        before = json.dumps(app.data["results"]["stability"], sort_keys=True)
        await edit(pilot, app, "analysis.speeds.step", "0.25")
        await pilot.press("f6")
        await pilot.press("f8")
        await settle(app, pilot)
        assert app.job is None
        assert "cancelled" in text_of(app, "#status")
        assert json.dumps(app.data["results"]["stability"], sort_keys=True) == before


async def test_save_and_reopen_round_trip(session_file, tmp_path):
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await edit(pilot, app, "bridge.sag", "190")
        await pilot.press("f5")
        await settle(app, pilot)
        target = tmp_path / "saved.json"
        assert app.save_to(target)
        assert "*" not in app.title
        saved = json.loads(target.read_text())
        await app.open_path(target)
        await pilot.pause()
        assert app.data == saved
        assert app.data["bridge"]["sag"] == 190.0
        assert app.query_one("#modes-table", DataTable).row_count >= 10


async def test_invalid_session_is_not_saved(session_file, tmp_path):
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        original = session_file.read_text()
        await edit(pilot, app, "bridge.sag", "-3")
        assert not app.save_to(session_file)
        assert session_file.read_text() == original


async def test_corrupt_file_is_reported_and_nothing_changes(session_file, tmp_path):
    corrupt = tmp_path / "corrupt.json"
    corrupt.write_text('{"format": "flaptui-session", "version": 1, "name": "x", ')
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        before = json.dumps(app.data, sort_keys=True)
        await app.open_path(corrupt)
        await pilot.pause()
        assert app.path == session_file
        assert json.dumps(app.data, sort_keys=True) == before
        assert corrupt.read_text().endswith('"x", ')  # untouched


async def test_recovery_copy_written_while_editing(session_file):
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await edit(pilot, app, "bridge.sag", "185")
        app.write_recovery()
        recovery = json.loads(app.recovery_path().read_text())
        assert recovery["bridge"]["sag"] == 185.0


async def test_command_palette_runs_actions(session_file):
    names = [name for name, _, _ in FlaptuiCommands.COMMANDS]
    for expected in (
        "Run modal analysis",
        "Run stability analysis",
        "Save session",
        "Open session",
    ):
        assert expected in names
    verbs = {"Run", "Build", "Save", "Open", "New", "Cancel", "Show"}
    assert all(n.split()[0] in verbs for n in names)
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await pilot.press("ctrl+p")
        await pilot.pause()
        for key in "Run modal":
            await pilot.press(key if key != " " else "space")
        await pilot.pause(0.5)
        await pilot.press("enter")
        await settle(app, pilot)
        assert app.query_one("#modes-table", DataTable).row_count >= 10


async def test_help_screen(session_file):
    app = FlaptuiApp(session_file)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        await pilot.press("f1")
        await pilot.pause()
        assert app.screen.__class__.__name__ == "HelpScreen"
        await pilot.press("escape")
        await pilot.pause()
        assert app.screen.__class__.__name__ != "HelpScreen"


async def test_plant_view(session_file):
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await edit(pilot, app, "flaps.count", "5")
        await pilot.press("f7")
        await settle(app, pilot)
        summary = text_of(app, "#plant-summary")
        assert "10 inputs" in summary and "5 outputs" in summary
        assert app.data["results"]["plant"]["data"]["order"] > 0


async def test_failed_run_is_shown_and_the_app_stays(session_file):
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        # Too many flaps for the span: the form refuses it, nothing starts.
        field = await edit(pilot, app, "flaps.count", "400")
        assert field.has_class("-invalid")
        await pilot.press("f7")
        await settle(app, pilot)
        assert app.job is None and "plant" not in (app.data.get("results") or {})
        # A job that fails while it runs: said in the status line, the app stays.
        await edit(pilot, app, "flaps.count", "5")
        app.base.query_one("#study-vary", Input).value = "no.such.key=1,2"
        app.base.query_one("#study-workers", Input).value = "1"
        app.action_run_study()
        await settle(app, pilot)
        assert app.is_running and app.job is None
        assert "failed" in text_of(app, "#status") and "no.such.key" in text_of(app, "#status")
        assert "study" not in (app.data.get("results") or {})


async def test_control_views(long_span_file):
    app = FlaptuiApp(long_span_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await edit(pilot, app, "control.speeds.step", "10")
        await pilot.press("f9")
        await settle(app, pilot)
        robust = app.data["results"]["robust"]["data"]
        assert robust["design"] == "section" and all(g is not None for g in robust["gamma"])
        assert "section design: gamma" in text_of(app, "#control-help")
        await edit(pilot, app, "simulation.speeds", "61")
        await edit(pilot, app, "simulation.duration", "20")
        await pilot.press("f10")
        await settle(app, pilot)
        runs = app.data["results"]["simulation"]["data"]["runs"]
        assert len(runs) == 1 and runs[0]["speed"] == 61.0
        app.action_run_controller()
        await settle(app, pilot)
        assert app.data["results"]["controller"]["data"]["map"]["magnitude"]


async def test_study_view_and_open_point(long_span_file):
    app = FlaptuiApp(long_span_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await edit(pilot, app, "control.speeds.step", "15")
        app.base.query_one("#study-vary", Input).value = "control.gamma_factor=1.1,1.5"
        app.base.query_one("#study-workers", Input).value = "1"
        app.action_run_study()
        await settle(app, pilot)
        assert "2 of 2 points" in text_of(app, "#study-banner"), text_of(app, "#status")
        assert app.base.query_one("#study-table", DataTable).row_count == 2
        assert long_span_file.with_suffix(".study.jsonl").is_file()
        app.open_study_point(1)
        await pilot.pause()
        await pilot.click("#yes")  # the edited session has unsaved changes: discard them
        await settle(app, pilot)
        assert app.data["control"]["gamma_factor"] == 1.5
        assert "control.gamma_factor=1.5" in app.data["name"]
        assert app.path is None and "*" in app.title


async def test_layout_view(long_span_file):
    app = FlaptuiApp(long_span_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await edit(pilot, app, "control.speeds.step", "15")
        await edit(pilot, app, "control.layout_counts", "11")
        app.action_run_layout()
        await settle(app, pilot)
        rows = app.data["results"]["layout"]["data"]["rows"]
        assert [r["count"] for r in rows] == [11]
        assert app.base.query_one("#main").active == "control"
