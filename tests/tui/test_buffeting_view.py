"""The Buffeting view: the real job run from the app, results with nulls, another session.

The job runs for real on the Great Belt's 2-DOF section (a few seconds, in
the app's worker process) at speeds on both sides of the section's open-loop
flutter speed (about 75 m/s), so the open loop has ``null`` entries and the
closed loop has values there: the view must show both without crashing.
"""

from __future__ import annotations

import copy
import json
import math
import shutil
from pathlib import Path

import pytest
from pilot_steps import settle
from textual.widgets import DataTable, Static, TabbedContent

from core.jobs import run_job
from core.session import bundled_path, load_session
from flaptui import buffeting_plots, plots
from flaptui.app import FlaptuiApp
from flaptui.views import EMPTY_TEXT, ResultPlot

SIZE = (80, 24)
#: The section model, open and closed loop; 80 m/s is above the open loop's flutter speed.
SETTINGS = {
    "buffeting": {
        "model": "section",
        "speeds": {"start": 60.0, "stop": 80.0, "step": 10.0},
        "closed_loop": True,
    }
}
#: The plots of the view: (inner tab, plot, label of its x-axis).
PLOTS = (
    ("plot-buffeting-rms", "#buffeting-pitch-plot", "wind speed (m/s)"),
    ("plot-buffeting-rms", "#buffeting-heave-plot", "wind speed (m/s)"),
    ("plot-spectra", "#spectrum-pitch-plot", "frequency (Hz)"),
    ("plot-spectra", "#spectrum-heave-plot", "frequency (Hz)"),
    ("plot-flap-demand", "#flap-demand-plot", "wind speed (m/s)"),
    ("plot-span", "#span-plot", ""),
)


@pytest.fixture
def section_file(tmp_path) -> Path:
    target = tmp_path / "gb.json"
    data = json.loads(Path(bundled_path("great-belt")).read_text())
    data.update(copy.deepcopy(SETTINGS))
    target.write_text(json.dumps(data))
    return target


@pytest.fixture(scope="module")
def section_result() -> dict:
    """A real result of the section, open and closed loop, 60-80 m/s (in this process)."""
    sets = ["buffeting.model=section", "buffeting.speeds=60:80:10", "buffeting.closed_loop=true"]
    return run_job("buffeting", load_session(bundled_path("great-belt"), sets)[0]).to_dict()


def record(data: dict) -> dict:
    return {"computed": "2026-01-01T00:00:00+00:00", "fingerprint": "0" * 16, "data": data}


def text_of(app, selector: str) -> str:
    return str(app.base.query_one(selector, Static).render())


def plot_text(app, selector: str, size: tuple[int, int] = (100, 30)) -> str:
    figure = copy.deepcopy(app.base.query_one(selector, ResultPlot).plt)
    figure.plotsize(*size)
    return figure.uncolorize(figure.build())


async def show(app, pilot, inner: str) -> None:
    app.base.query_one("#main", TabbedContent).active = "buffeting"
    app.base.query_one("#buffeting-plots", TabbedContent).active = inner
    await pilot.pause()


async def test_the_job_runs_from_the_palette_and_fills_the_view(
    section_file, tmp_path, section_result
):
    app = FlaptuiApp(section_file)
    # The real job in this process (its engine already imported by `section_result`):
    # the worker process itself is tested in test_running.py.
    app.job_backend = "thread"
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        assert "No buffeting analysis yet" in text_of(app, "#buffeting-banner")
        app.action_run_buffeting()  # what the palette entry 'Run buffeting analysis' calls
        await settle(app, pilot)
        assert app.job is None, text_of(app, "#status")
        data = app.data["results"]["buffeting"]["data"]
        assert data["speeds"] == [60.0, 70.0, 80.0]
        assert data["open_loop"]["rms_pitch"][2] is None  # above the open-loop flutter speed
        assert app.base.query_one("#main", TabbedContent).active == "buffeting"
        assert "of the current parameters" in text_of(app, "#buffeting-banner")
        assert "section model: 3 speeds 60-80 m/s" in text_of(app, "#buffeting-summary")

        table = app.base.query_one("#buffeting-table", DataTable)
        assert table.row_count == 3
        row = [str(c) for c in table.get_row_at(2)]
        assert row[0] == "80" and row[1:4] == [buffeting_plots.NONE] * 3  # no open loop
        closed_pitch = math.degrees(data["closed_loop"]["rms_pitch"][2])
        assert float(row[5]) == pytest.approx(closed_pitch, rel=1e-3)  # shown in degrees
        assert "80 m/s: the open loop is unstable" in text_of(app, "#buffeting-notes")

        for _, selector, _ in PLOTS:
            assert app.base.query_one(selector, ResultPlot).drawing is not None, selector
            assert "cannot" not in plot_text(app, selector), selector
        assert "open loop (none at 80 m/s)" in plot_text(app, "#buffeting-pitch-plot")
        demand = plot_text(app, "#flap-demand-plot")
        assert f"limit {plots.FLAP_LIMIT_DEG:g} deg" in demand and "peak" in demand
        assert "the section model" in plot_text(app, "#span-plot")

        # The spectra: the highest open-loop speed first; [ and ] step the speed.
        await show(app, pilot, "plot-spectra")
        assert "Spectra at 70 m/s (2 of 3)" in text_of(app, "#buffeting-speed")
        await pilot.press("right_square_bracket")
        await pilot.pause()
        assert "Spectra at 80 m/s (3 of 3)" in text_of(app, "#buffeting-speed")
        spectrum = plot_text(app, "#spectrum-pitch-plot")
        assert "80 m/s; no open loop" in spectrum and "closed loop" in spectrum
        await pilot.press("right_square_bracket")  # stays at the last speed
        await pilot.press("left_square_bracket", "left_square_bracket")
        await pilot.pause()
        assert "Spectra at 60 m/s (1 of 3)" in text_of(app, "#buffeting-speed")
        assert "60 m/s" in plot_text(app, "#spectrum-heave-plot")
        app.base.query_one("#main", TabbedContent).active = "modes"
        await pilot.pause()
        await pilot.press("right_square_bracket")  # elsewhere the keys do nothing
        await pilot.pause()
        assert app.buffeting_speed == 60.0

        # Parameters it depends on changed: out of date, as the other views.
        app.data["wind"] = {**(app.data.get("wind") or {}), "intensity_w": 0.08}
        app.revalidate()
        app.show_results()
        await pilot.pause()
        banner = app.base.query_one("#buffeting-banner", Static)
        assert "OUT OF DATE" in text_of(app, "#buffeting-banner") and banner.has_class("-stale")

        # Another session: nothing of this one's buffeting is shown.
        other = tmp_path / "other.json"
        shutil.copy(bundled_path("great-belt"), other)
        assert await app.open_file(other, quiet=True)
        await pilot.pause()
        assert text_of(app, "#buffeting-banner") == EMPTY_TEXT["#buffeting-banner"]
        assert text_of(app, "#buffeting-summary") == ""
        assert table.row_count == 0
        assert all(app.base.query_one(s, ResultPlot).drawing is None for _, s, _ in PLOTS)
        assert app.buffeting_speed is None


def nulled(result: dict) -> dict:
    """The result with a speed where neither loop exists and no open-loop spectra at all."""
    data = copy.deepcopy(result)
    for block in (data["open_loop"], data["closed_loop"]):
        for values in block.values():
            values[1] = None
    data["spectra"]["open_loop"] = None
    data["spectra"]["closed_loop"]["pitch"][1] = None
    data["closed_loop"]["gamma_design"][0] = float("nan")  # never drawn, never shown as nan
    return data


async def test_results_with_nulls_draw_at_80x24_without_colour(section_result, monkeypatch):
    monkeypatch.setenv("NO_COLOR", "1")
    open_only = copy.deepcopy(section_result)
    open_only["closed_loop"] = None
    open_only["spectra"]["closed_loop"] = None
    nothing = copy.deepcopy(open_only)
    nothing["open_loop"] = {k: [None] * 3 for k in nothing["open_loop"]}
    nothing["spectra"]["open_loop"] = None
    app = FlaptuiApp(bundled_path("great-belt"))
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        assert app.no_color
        for data in (section_result, nulled(section_result), open_only, nothing):
            app.data["results"]["buffeting"] = record(data)
            app.show_results()
            await pilot.pause()
            assert app.is_running
            assert "OUT OF DATE" in text_of(app, "#buffeting-banner")  # its fingerprint
            assert "cannot be shown" not in text_of(app, "#buffeting-banner")
            if data is not section_result:  # the figures built, not each shown
                for _, selector, _ in PLOTS:
                    figure = plot_text(app, selector, (78, 12))
                    assert "cannot" not in figure and "nan" not in figure, (selector, figure)
                continue
            for inner, selector, xlabel in PLOTS:
                await show(app, pilot, inner)
                plot = app.base.query_one(selector, ResultPlot)
                if plot.region.bottom > app.screen.region.bottom - 2:  # the second of a tab
                    app.screen.scroll_to_widget(plot, animate=False)
                    await pilot.pause()
                assert plot.region.height >= 10, (selector, plot.region)
                rows = plot.render().plain.splitlines()
                figure = "\n".join(rows)
                assert "cannot" not in figure and "nan" not in figure, (selector, figure)
                if xlabel and "no data" not in figure:  # frame, tick labels, axis label
                    assert "└" in rows[-3] and rows[-2].strip(), (selector, figure)
                    assert xlabel in rows[-1], (selector, figure)
            cells = {str(c) for r in range(3) for c in app.base.query_one(
                "#buffeting-table", DataTable).get_row_at(r)}  # fmt: skip
            assert "nan" not in cells and "None" not in cells
        # Neither loop: the figures say "no data", the table dashes, the flaps "no closed loop".
        assert "no data" in plot_text(app, "#buffeting-pitch-plot")
        assert "no closed loop" in plot_text(app, "#flap-demand-plot")
        row = [str(c) for c in app.base.query_one("#buffeting-table", DataTable).get_row_at(0)]
        assert row[1:] == [buffeting_plots.NONE] * 10
        # Open and closed loop keep their markers in every figure without colour.
        app.data["results"]["buffeting"] = record(nulled(section_result))
        app.show_results()
        await pilot.pause()
        rms = plot_text(app, "#buffeting-pitch-plot")
        assert "•• open loop" in rms and "xx closed loop" in rms
        assert "none at 70 m/s" in rms  # the speed where neither loop exists
        spectrum = plot_text(app, "#spectrum-pitch-plot")
        assert "xx closed loop" in spectrum and "open loop" not in spectrum.split("\n", 1)[1]
        # A stored result the view cannot read: said in its banner, the app goes on.
        app.data["results"]["buffeting"] = record({"speeds": "garbage", "spectra": 3})
        app.show_results()
        await pilot.pause()
        assert "cannot be shown" in text_of(app, "#buffeting-banner") and app.is_running


def test_rows_and_figures_of_incomplete_results(section_result):
    broken = {"speeds": "garbage"}
    assert "no data" in plots.render(buffeting_plots.rms_vs_speed, broken, color=False)
    assert buffeting_plots.buffeting_rows({"speeds": [50.0], "open_loop": None}) == [
        ("50", *[buffeting_plots.NONE] * 10)
    ]
    # The table in degrees: an independent conversion of the result's radians.
    row = buffeting_plots.buffeting_rows(section_result)[0]
    pitch = section_result["open_loop"]["rms_pitch"][0] * 180 / math.pi
    assert float(row[2]) == pytest.approx(pitch, rel=1e-3)
