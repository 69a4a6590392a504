"""The result views at 80x24: every figure readable, nothing a result holds can crash them.

The results drawn are real: the fast jobs run once for this module at coarse
settings (`core.jobs.run_job`, about 10 s on a loaded machine), and the
flap-layout study and the simulation (minutes even when coarse) come from
``data/coarse-results.json``, written by real runs (`regenerate` below, with
``python tests/tui/test_views.py``).
"""

from __future__ import annotations

import copy
import importlib.resources
import io
import json
import re
import tomllib
from fnmatch import fnmatch
from pathlib import Path

import pytest
from rich.console import Console
from textual import events
from textual.containers import VerticalScroll
from textual.widgets import DataTable, Static, TabbedContent

from core.jobs import StabilityRequest, run_job
from core.session import bundled_path, load_session
from flaptui import plots
from flaptui.app import FlaptuiApp
from flaptui.views import ResultPlot
from flaptui.zoom import MessagesScreen, ZoomScreen

SIZE = (80, 24)
ROOT = Path(__file__).parents[2]
STORED = Path(__file__).parent / "data" / "coarse-results.json"
LONG_SPAN = str(bundled_path("long-span-2400"))
#: Coarse settings of the jobs run here (results in seconds, not minutes).
COARSE = [
    "bridge.element_length=130",
    "analysis.aero_modes=6",
    "analysis.speeds=40:100:4",
    "flaps.count=3",
    "control.speeds=50:80:15",
]

#: Every plot of the main screen: its tabs (main tab, inner tab) and the label of its x-axis.
PLOTS = {
    "#modes-plot": ("modes", None, "position along the bridge (km)"),
    "#locus-plot": ("stability", "plot-locus", "real part (1/s)"),
    "#frequency-plot": ("stability", "plot-frequency", "wind speed (m/s)"),
    "#damping-plot": ("stability", "plot-damping", "wind speed (m/s)"),
    "#shape-plot": ("stability", "plot-shape", "position along the bridge (km)"),
    "#poles-plot": ("plant", "plot-poles", "real part (1/s)"),
    "#response-plot": ("plant", "plot-response", "frequency (Hz)"),
    "#robust-plot": ("control", "plot-robust", "wind speed (m/s)"),
    "#map-plot": ("control", "plot-controller", "input (deck pitch of flapped element)"),
    "#entries-plot": ("control", "plot-controller", "frequency (Hz)"),
    "#layout-plot": ("control", "plot-layout", "wind speed (m/s)"),
    "#pitch-plot": ("control", "plot-simulation", "time (s)"),
    "#flaps-plot": ("control", "plot-simulation", "time (s)"),
    "#study-plot": ("study", None, "control.gamma_factor"),
}
INNER = {"stability": "#stability-plots", "plant": "#plant-plots", "control": "#control-plots"}


def regenerate() -> None:
    """Write ``data/coarse-results.json``: the slow jobs, run for real at coarse settings."""
    base = ["bridge.element_length=130", "analysis.aero_modes=6", "flaps.count=3"]
    runs = {
        "layout": [
            "control.speeds=50:80:15",
            "control.layout_counts=[3,5]",
            "control.layout_design=diagonal",
            "control.target_gamma=30",
        ],
        "simulation": [
            "simulation.speeds=[61]",
            "simulation.duration=4",
            "simulation.time_step=0.1",
            "simulation.design=diagonal",
        ],
    }
    out = {}
    for job, sets in runs.items():
        session = load_session(LONG_SPAN, base + sets)[0]
        out[job] = run_job(job, session).to_dict()
    STORED.write_text(json.dumps(out, sort_keys=True, separators=(",", ":")))


def study_result() -> dict:
    """A design study of two points, as `core.study` returns it (one point still pending)."""
    return {
        "varied": ["control.gamma_factor"],
        "points": [
            {"index": 0, "params": {"control.gamma_factor": 1.1}, "status": "ok",
             "flutter": 54.41, "divergence": 67.44, "target_speed": 63.2},
            {"index": 1, "params": {"control.gamma_factor": 1.5}, "status": "ok",
             "flutter": 54.41, "divergence": 67.44, "target_speed": 61.7},
            {"index": 2, "params": {"control.gamma_factor": 2.0}, "status": None},
        ],
        "total": 3, "done": 2, "failed": 0, "complete": False,
        "settings": {"target_gamma": 6.0}, "results_file": "ls.study.jsonl",
    }  # fmt: skip


@pytest.fixture(scope="module")
def results() -> dict[str, dict]:
    """Every job's result data, from real runs at coarse settings."""
    session = load_session(LONG_SPAN, COARSE)[0]
    data = {
        "modes": run_job("modes", session).to_dict(),
        "stability": run_job("stability", session, StabilityRequest(cross_check=False)).to_dict(),
        "plant": run_job("plant", session).to_dict(),
        "robust": run_job("robust", session).to_dict(),
        "controller": run_job("controller", session).to_dict(),
        **json.loads(STORED.read_text()),
        "study": study_result(),
    }
    return data


def record(data: dict) -> dict:
    return {"computed": "2026-01-01T00:00:00+00:00", "fingerprint": "0" * 16, "data": data}


def screen_text(app) -> str:
    """The screen as the terminal shows it, one line per row."""
    width, height = app.size
    console = Console(
        width=width, height=height, file=io.StringIO(), record=True, force_terminal=True
    )
    console.print(
        app.screen._compositor.render_update(full=True, screen_stack=app._background_screens)
    )
    return console.export_text()


def text_of(app, selector: str) -> str:
    return str(app.base.query_one(selector, Static).render())


def plot_text(app, selector: str, size: tuple[int, int] = (100, 30)) -> str:
    # A copy: plotext's build changes the figure it builds (`ResultPlot`).
    figure = copy.deepcopy(app.base.query_one(selector, ResultPlot).plt)
    figure.plotsize(*size)
    return figure.uncolorize(figure.build())


async def shown(app, pilot, results: dict) -> None:
    """Put every result in the open session and draw them."""
    app.data["results"] = {job: record(copy.deepcopy(d)) for job, d in results.items()}
    app.show_results()
    await pilot.pause()


async def show_tab(app, pilot, main: str, inner: str | None) -> None:
    app.base.query_one("#main", TabbedContent).active = main
    if inner:
        app.base.query_one(INNER[main], TabbedContent).active = inner
    await pilot.pause()


def on_screen(app, widget) -> bool:
    """Whether all of `widget` is visible: inside the screen and every scrolling ancestor."""
    region = widget.region
    if not region.area or not app.screen.region.contains_region(region):
        return False
    return all(
        a.region.contains_region(region) for a in widget.ancestors if isinstance(a, VerticalScroll)
    )


async def test_every_plot_shows_its_axes_at_80x24(results, monkeypatch):
    monkeypatch.setenv("NO_COLOR", "1")  # and without colour, its series are told apart
    app = FlaptuiApp(bundled_path("long-span-2400"))
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        assert app.no_color
        footer = screen_text(app).splitlines()[-1]
        assert "Help" in footer and "Save" in footer and "Zoom" in footer
        await shown(app, pilot, results)
        tabs = sorted({(main, inner) for main, inner, _ in PLOTS.values()}, key=str)
        for main, inner in tabs:
            await show_tab(app, pilot, main, inner)
            for selector, (m, i, xlabel) in PLOTS.items():
                if (m, i) != (main, inner):
                    continue
                plot = app.base.query_one(selector, ResultPlot)
                if not on_screen(app, plot):  # the second plot of a tab: scroll to it
                    app.screen.scroll_to_widget(plot, animate=False)
                    await pilot.pause()
                assert plot.drawing is not None, selector
                assert plot.region.height >= 10, (selector, plot.region)
                assert on_screen(app, plot), (selector, plot.region)
                rows = plot.render().plain.splitlines()  # the figure at the size it has
                assert len(rows) == plot.region.height, selector
                # The frame's lower edge, the tick labels under it and the axis label.
                assert "└" in rows[-3], (selector, "\n".join(rows))
                assert rows[-2].strip(), (selector, "\n".join(rows))
                assert xlabel in rows[-1], (selector, "\n".join(rows))
        await show_tab(app, pilot, "stability", "plot-damping")
        screen = screen_text(app)
        assert "wind speed (m/s)" in screen  # the x-axis, without scrolling
        assert "flutter 54.4 m/s" in screen  # the critical speeds labelled in the figure
        table = app.base.query_one("#critical-table", DataTable)
        assert table.region.height <= 4 and table.row_count == 5  # short, and scrolls
        locus = plot_text(app, "#locus-plot")
        markers = {m.group(1) for m in re.finditer(r"(\S)\1 (V|T|L)\d", locus)}
        assert len(markers) >= 2, locus
        # At 120x40 the damping plot has its zero line and its speed axis on screen too.
        await pilot.resize_terminal(120, 40)
        await pilot.pause()
        damping = app.base.query_one("#damping-plot", ResultPlot)
        assert on_screen(app, damping) and damping.region.height >= 20
        rows = damping.render().plain.splitlines()
        assert any("├" in row for row in rows) and "wind speed (m/s)" in rows[-1]


async def test_a_result_a_view_cannot_draw_never_stops_the_app(results):
    robust = {
        "design": "section",
        "speeds": [50.0, 65.0, 80.0],
        "gamma": [None, None, None],
        "gamma_reduced": [],
        "flap_count": None,
        "open_loop": {"flutter": 55.7, "divergence": None},
    }
    assert "no data" in plots.render(plots.robustness, [robust], color=False)
    nan = dict(robust, gamma=[float("nan"), float("inf"), None])
    assert "no data" in plots.render(plots.robustness, [nan], width=60, height=12, color=False)

    def broken(plt, data):
        raise ValueError("a figure that fails")

    app = FlaptuiApp(bundled_path("long-span-2400"))
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        app.data["results"]["robust"] = record(robust)  # the crash of issue 12: c = [[]]
        app.data["results"]["stability"] = record({"critical": "garbage", "speeds": []})
        app.show_results()
        await show_tab(app, pilot, "control", "plot-robust")
        assert app.is_running
        assert "no data" in screen_text(app)
        assert "no stabilising controller at any speed" in text_of(app, "#control-help")
        assert "cannot be shown" in text_of(app, "#stability-banner")
        app.redraw("#locus-plot", broken, {})
        assert "cannot draw this figure: ValueError: a figure that fails" in plot_text(
            app, "#locus-plot"
        )
        # plotext itself failing while the widget renders: the reason, in its place.
        plot = app.base.query_one("#damping-plot", ResultPlot)
        plot.plt.plot([], [])  # what the views no longer pass to plotext
        plot.plt.yscale("log")
        assert "cannot be drawn" in str(plot.render())
        # A log axis builds again and again (plotext applies it in place when it builds).
        app.redraw("#response-plot", plots.plant_response, results["plant"])
        response = app.base.query_one("#response-plot", ResultPlot)
        assert [str(response.render()) for _ in range(2)][1] == str(response.render())
        assert "cannot" not in str(response.render())
        app.fill_table("#critical-table", ("kind",), [None])
        table = app.base.query_one("#critical-table", DataTable)
        assert "cannot show this table" in str(table.get_row_at(0)[0])
        app.data["results"]["stability"] = record(results["stability"])
        app.show_results()  # the table recovers its columns once the rows are good
        await pilot.pause()
        assert [str(c.label) for c in table.columns.values()] == list(plots.CRITICAL_COLUMNS)
        assert app.is_running


async def test_zoom_messages_and_notifications(results):
    app = FlaptuiApp(bundled_path("long-span-2400"))
    async with app.run_test(size=SIZE, notifications=True) as pilot:
        await pilot.pause()
        await shown(app, pilot, results)
        await show_tab(app, pilot, "stability", "plot-damping")
        app.base.query_one("#critical-table", DataTable).focus()
        await pilot.press("z")
        await pilot.pause()
        assert isinstance(app.screen, ZoomScreen)
        zoomed = app.screen.query_one("#zoom-plot", ResultPlot)
        assert zoomed.drawing[0] is plots.damping_vs_speed
        assert zoomed.region.height >= SIZE[1] - 1
        assert "escape closes" in screen_text(app)
        await pilot.press("escape")
        await pilot.pause()
        assert not isinstance(app.screen, ZoomScreen)
        await pilot.press("f11")  # the second key of the zoom
        await pilot.pause()
        assert isinstance(app.screen, ZoomScreen)
        await pilot.press("escape")
        await pilot.pause()
        # A status text longer than its line: kept in full, F12 shows it.
        long = "stability analysis done in 9.0 s: " + ", ".join(
            f"flutter {70 + i}.0 m/s" for i in range(8)
        )
        app.set_status(long)
        await pilot.pause()
        assert long not in screen_text(app)  # one line cannot hold it
        await pilot.press("f12")
        await pilot.pause()
        assert isinstance(app.screen, MessagesScreen)
        assert long in str(app.screen.query_one("#messages-text", Static).render())
        await pilot.press("escape")
        await pilot.pause()
        app.notify("a notification")
        await pilot.pause()
        rack = app.screen.query_one("#textual-toastrack")
        status = app.base.query_one("#status-bar")
        assert rack.region.bottom <= status.region.y  # toasts never cover the status line


def test_no_color_series_differ_by_marker(results):
    text = plots.render(plots.root_locus, results["stability"], color=False)
    legend = [m.group(1) for m in re.finditer(r"(\S)\1 (V|T|L)\d", text)]
    assert len(legend) >= 2 and len(set(legend)) == len(legend), legend
    assert all(marker in text for marker in set(legend))  # the points carry them too
    assert "flutter 65.1, 54.4 m/s" in text  # critical speeds in words, not only in red
    assert plots.CRITICAL_MARKER in text


async def test_partial_and_earlier_results_and_scrolling(results):
    layout = results["layout"]
    current = results["robust"]
    earlier = dict(copy.deepcopy(current), gamma_factor=1.3)
    app = FlaptuiApp(bundled_path("long-span-2400"))
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        app.data["control"] = {**(app.data.get("control") or {}), "layout_counts": [3, 5]}
        app.show_partial("layout", {**layout, "rows": layout["rows"][:1]})
        await pilot.pause()
        assert "1 of 2 flap counts" in text_of(app, "#layout-banner")
        assert "3 flaps" in plot_text(app, "#layout-plot")
        assert "5 flaps" not in plot_text(app, "#layout-plot")
        # While the layout study runs, a redraw of the stored results leaves its rows;
        # when it ends without a result, the rows of that run are no longer shown.
        app.job = "layout"
        app.show_results()
        assert "1 of 2 flap counts" in text_of(app, "#layout-banner")
        app.job = None
        app.drop_partial("layout")
        await pilot.pause()
        assert "No flap-layout study yet" in text_of(app, "#layout-banner")
        assert "3 flaps" not in plot_text(app, "#layout-plot")
        app.show_partial("study", results["study"])
        await pilot.pause()
        table = app.base.query_one("#study-table", DataTable)
        assert table.row_count == 3 and "2 of 3 points" in text_of(app, "#study-banner")
        labels = [str(c.label) for c in table.columns.values()]
        assert labels[1:4] == ["flutter (m/s)", "divergence (m/s)", "target speed (m/s)"]
        app.show_partial("layout", {"rows": "garbage"})  # shown as unreadable, no crash
        assert app.is_running
        # Earlier robust designs stay, marked, with what differed.
        app.robust_history = [earlier]
        app.show_robust(current)
        assert "earlier: section (factor 1.3)" in plot_text(app, "#robust-plot")
        _, args = app.base.query_one("#robust-plot", ResultPlot).drawing
        assert args[-1] == 1  # one earlier design, drawn with its own marker
        # A tab taller than the terminal scrolls with the keys and the mouse wheel.
        await shown(app, pilot, results)
        await show_tab(app, pilot, "control", "plot-simulation")
        pitch = app.base.query_one("#pitch-plot", ResultPlot)
        scroll = next(a for a in pitch.ancestors if isinstance(a, VerticalScroll))
        assert scroll.max_scroll_y > 0  # two plots, taller than the tab at 80x24
        scroll.focus()
        await pilot.press("pagedown")
        await pilot.pause()
        assert scroll.scroll_y > 0
        await pilot.press("home")
        await pilot.pause()
        assert scroll.scroll_y == 0
        await pilot._post_mouse_events([events.MouseScrollDown], widget=pitch)
        await pilot.pause()
        assert scroll.scroll_y > 0


def test_the_damping_plot_shows_zero_and_the_whole_speed_range(results):
    stable = copy.deepcopy(results["stability"])  # below the first flutter: all damped
    stable["critical"] = []
    stable["speeds"] = [s for s in stable["speeds"] if s <= 48.0]
    for branch in stable["branches"]:
        keep = [i for i, s in enumerate(branch["speeds"]) if s <= 48.0]
        for key in ("speeds", "frequency_hz", "damping_ratio", "real", "imag"):
            branch[key] = [branch[key][i] for i in keep]
    text = plots.render(plots.damping_vs_speed, stable, width=100, height=20, color=False)
    rows = text.splitlines()
    assert min(min(b["damping_ratio"]) for b in stable["branches"]) > 0
    assert any("├" in row for row in rows)  # the zero line, below every branch
    ticks = rows[-2].split()
    assert float(ticks[0]) == stable["speeds"][0] and float(ticks[-1]) == stable["speeds"][-1]


def test_layout_legend_says_when_the_target_held_to_the_end(results):
    from core.control import limit_speed

    layout = copy.deepcopy(results["layout"])
    layout["speeds"] = layout["speeds"][:2]
    for row in layout["rows"]:
        row["gamma"] = row["gamma"][:2]
        limit, kind, _ = limit_speed(layout["speeds"], row["gamma"], layout["target_gamma"])
        row["limit_speed"], row["limit_kind"] = limit, kind
    assert layout["rows"][0]["limit_kind"] == "whole-range"
    text = plots.render(plots.layout, layout, color=False)
    assert "3 flaps: ≥ 65 m/s (end of range)" in text
    assert "80.0 m/s" not in text
    assert plots.layout_label({"count": 5, "limit_speed": 64.24, "limit_kind": "interpolated"})
    assert "target not met" in plots.layout_label({"count": 5, "limit_speed": None})


def test_the_section_controller_map_has_a_value_scale(results):
    text = plots.render(plots.magnitude_map, results["controller"], color=False)
    magnitude = results["controller"]["map"]["magnitude"]
    top = max(max(row) for row in magnitude)
    assert "rad/rad" in text and f"{top:.3g}" in text
    assert "beta_t" in text and "alpha" in text  # rows and columns named


def test_the_stylesheet_is_installed_with_the_package():
    installed = importlib.resources.files("flaptui") / "app.tcss"
    assert installed.is_file()
    assert "ResultPlot" in installed.read_text()
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    patterns = config["tool"]["setuptools"]["package-data"]["flaptui"]
    assert any(fnmatch("app.tcss", p) for p in patterns)
    app = FlaptuiApp()
    assert [Path(p).resolve() for p in app.css_path] == [Path(str(installed)).resolve()]


if __name__ == "__main__":
    regenerate()
