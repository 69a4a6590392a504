"""The result views of the app: each stored result drawn into its tab.

`ResultViews` is the part of `flaptui.app.FlaptuiApp` that fills the Modes,
Stability, Plant, Control (with the margins and failures of
`flaptui.assessment_views`), Buffeting, Storm (the schedule, storm and
envelope of `flaptui.operation_views`) and Study tabs from ``data["results"]`` and empties
them again (`clear_results`) when another session is opened, so that no view
shows the results of a session that is not open.  The figures and table rows
come from the plotting layer shared with the CLI (`flaptui.plots`,
`flaptui.buffeting_plots`).

A view never takes the app down: a figure that cannot be drawn shows why in
its place (`ResultPlot`, `draw_figure`), a table that cannot be filled shows
the error as its one row, and a stored result a view cannot read says so in
its banner.  Partial results of a running job (`show_partial`) are drawn
with the same views.

Each `ResultPlot` keeps what it drew last (``drawing``: the draw function and
its arguments), so the zoom draws it again and "save figure" (ctrl+g,
`ResultViews.action_save_figure`) writes the figures of the view shown as an
SVG or PNG file with `flaptui.figures`: the same figures, as a report takes them.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from rich.text import Text
from textual.widgets import DataTable, ProgressBar, Static, TabPane
from textual_plotext import PlotextPlot

from core.errors import InputError, Problem
from core.jobs import JOBS as REGISTRY
from core.jobs import result_is_current
from core.session import Session, check_output, set_origin, validate
from flaptui import buffeting_plots, figures, plots
from flaptui.assessment_views import ASSESSMENT_KEYS, ASSESSMENT_TEXT, AssessmentViews
from flaptui.operation_views import OPERATION_KEYS, OPERATION_TEXT, OperationViews
from flaptui.screens import FigureScreen
from flaptui.text import one_line

#: The jobs the app runs, by name, with the words it shows (from the engine's registry).
JOBS = {name: job.title for name, job in REGISTRY.items() if job.stored}

#: The jobs whose results are shown on the Control tab.
CONTROL_JOBS = ("robust", "controller", "layout", "simulation", "margins", "faults")

#: The keys that run each job, named in the banners.
RUN_KEYS = {
    "modes": "F5",
    "stability": "F6",
    "plant": "F7",
    "robust": "F9",
    "simulation": "F10",
    **ASSESSMENT_KEYS,  # the palette: every function key is taken
    **OPERATION_KEYS,
}

#: The jobs whose views show rows as they arrive (`ResultViews.show_partial`).
PARTIAL_JOBS = ("layout", "study")


#: What each text of the result views says before its job has run, and again
#: after another session is opened (no view keeps the previous session's results).
EMPTY_TEXT = {
    "#modes-banner": "No modal analysis yet: F5 runs it.",
    "#modes-summary": "",
    "#modes-notes": "",
    "#stability-banner": "No stability analysis yet: F6 runs it.",
    "#summary": "",
    "#plant-banner": "No plant yet: F7 builds it at control.plant_speed with the flaps form.",
    "#plant-summary": "",
    "#control-help": "F9 design, F10 simulation; ctrl+p: controller map, layout, margins, "
    "failures.",
    "#robust-banner": "No robust design yet: F9 runs it.",
    "#controller-banner": f"No controller map yet: ctrl+p '{REGISTRY['controller'].label}'.",
    "#layout-banner": f"No flap-layout study yet: ctrl+p '{REGISTRY['layout'].label}'.",
    "#simulation-banner": "No simulation yet: F10 runs it.",
    "#study-banner": f"No study yet: ctrl+p '{REGISTRY['study'].label}'. Enter on a row opens it.",
    "#buffeting-banner": f"No buffeting analysis yet: ctrl+p '{REGISTRY['buffeting'].label}' "
    "(the Wind and Buffeting forms set it up).",
    "#buffeting-summary": "",
    "#buffeting-speed": "[ and ] step the wind speed of the spectra and of the span plot.",
    "#buffeting-notes": "",
    **ASSESSMENT_TEXT,
    **OPERATION_TEXT,
}

#: The columns of the study table after the varied keys, with their units.
STUDY_COLUMNS = ("flutter (m/s)", "divergence (m/s)", "target speed (m/s)", "status")


class ResultPlot(PlotextPlot):
    """A plot that builds a copy of its figure, and says why it cannot instead of raising.

    plotext builds the figure when the widget renders, and its build
    changes the figure: a log axis is applied to the data in place, so a
    second build (any redraw: a resize, a tab shown again) takes the log of
    the log and fails.  Each render builds a copy.  A figure plotext cannot
    build at all would otherwise end the app from inside the compositor.
    `drawing` is the plotting function and arguments drawn last (the zoom
    draws them again).
    """

    ALLOW_MAXIMIZE = False
    can_focus = True  # tab reaches a plot: the page keys then scroll its pane, z zooms it
    drawing: tuple[Callable[..., None], tuple[Any, ...]] | None = None

    def render(self):
        figure = self._plot
        self._plot = copy.deepcopy(figure)
        try:
            return super().render()
        except Exception as exc:  # a figure plotext cannot build: say so in its place
            return Text(f"This figure cannot be drawn ({type(exc).__name__}: {one_line(exc)}).")
        finally:
            self._plot = figure


def draw_figure(plot: PlotextPlot, draw: Callable[..., None], args: tuple, color: bool) -> None:
    """Draw ``draw(plt, *args)`` into `plot`; an error is shown as the figure's title."""
    plot.plt.clear_figure()
    try:
        plots.figure(plot.plt, draw, *args, color=color)
    except Exception as exc:  # a result this figure cannot read: say so, keep the app
        plot.plt.clear_figure()
        plot.plt.title(f"cannot draw this figure: {one_line(type(exc).__name__)}: {one_line(exc)}")
    if isinstance(plot, ResultPlot):
        plot.drawing = (draw, args)
    plot.refresh()


def stamp(stored: dict) -> str:
    """When a stored result was computed, to the minute (``2026-12-17 02:50``)."""
    return str(stored.get("computed", "?"))[:16].replace("T", " ")


def view_name(text: str) -> str:
    """A name fit for a file: ``"Great Belt East"`` -> ``"great-belt-east"``."""
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "untitled"


class ResultViews(AssessmentViews, OperationViews):
    """Drawing the stored results (mixed into the app: `base`, `data`, `notify`)."""

    base: Any
    data: dict[str, Any]
    path: Path | None
    problems: dict[str, str]
    robust_history: list[dict]
    no_color: bool
    unshown: set[str]  # stored results that could not be drawn (said once per session)
    buffeting_speed: float | None = None  # the speed of the buffeting spectra (m/s), if chosen

    def current_session(self) -> Session | None:
        """The open session validated, reading its files from its own folder (None: invalid).

        The folder matters to whether a result is current: the fingerprint of a
        modal bridge's result holds its modal file's content (a derivative
        table's too), read from where the session is, not from the working folder.
        """
        if self.problems:
            return None
        try:
            session = validate(self.data)
        except InputError:
            return None
        if self.path is not None:
            set_origin(session, self.path.parent)
        return session

    def clear_results(self) -> None:
        """Empty every result view: tables, plots, banners, the progress bar."""
        self.unshown = set()
        self.buffeting_speed = None
        for widget_id, text in EMPTY_TEXT.items():
            self.set_banner(widget_id, text)
            self.base.query_one(widget_id, Static).remove_class("-stale")
        for table in self.base.query(DataTable):
            table.clear(columns=True)
        for plot in self.base.query(PlotextPlot):
            plot.plt.clear_figure()
            if isinstance(plot, ResultPlot):
                plot.drawing = None
            plot.refresh()
        self.base.query_one("#progress", ProgressBar).update(total=1, progress=0)

    def set_banner(self, widget_id: str, text: str) -> None:
        """One line of a view; the whole text is its tooltip (a line may be cut).

        Notes (class ``notes``: a line each) take no room when there are none.
        """
        widget = self.base.query_one(widget_id, Static)
        widget.update(text)
        widget.tooltip = text or None
        if widget.has_class("notes"):
            widget.display = bool(text)

    def show_results(self) -> None:
        current = self.current_session()
        results = self.data.get("results") or {}
        for job in JOBS:
            stored = results.get(job)
            if not isinstance(stored, dict) or "data" not in stored:
                continue
            stale = current is None or not result_is_current(job, stored, current)
            when = stamp(stored)
            again = RUN_KEYS.get(job, "the palette")
            self.set_banner(
                f"#{job}-banner",
                # How to re-run it first: an 80-column line cuts the rest (the tooltip has it).
                f"OUT OF DATE: {again} re-runs it (parameters changed since this {JOBS[job]}, "
                f"{when})."
                if stale
                else f"{JOBS[job].capitalize()} of the current parameters ({when}, "
                f"fingerprint {stored.get('fingerprint')}).",
            )
            self.base.query_one(f"#{job}-banner", Static).set_class(stale, "-stale")
        for job, show in self.views().items():
            stored = results.get(job)
            if not isinstance(stored, dict) or "data" not in stored:
                continue
            if job == getattr(self, "job", None) and job in PARTIAL_JOBS:
                continue  # its view shows the running job's rows so far (`show_partial`)
            try:
                show(stored["data"])
            except Exception as exc:  # a stored result the views cannot read: say so, go on
                self.view_failed(job, exc)

    def views(self) -> dict[str, Callable[[dict], None]]:
        """The view of each job's result."""
        return {
            "modes": self.show_modes,
            "stability": self.show_stability,
            "plant": self.show_plant,
            "study": self.show_study,
            "robust": self.show_robust,
            "controller": self.show_controller,
            "layout": self.show_layout,
            "simulation": self.show_simulation,
            "buffeting": self.show_buffeting,
            "margins": self.show_margins,
            "faults": self.show_faults,
            "schedule": self.show_schedule,
            "storm": self.show_storm,
            "envelope": self.show_envelope,
        }

    def view_failed(self, job: str, exc: Exception) -> None:
        """A result its view cannot show: said in its banner, and once as a notification."""
        words = f"{type(exc).__name__}: {one_line(exc)}"
        self.set_banner(f"#{job}-banner", f"The {JOBS[job]} cannot be shown ({words}).")
        if job in self.unshown:
            return
        self.unshown.add(job)
        self.notify(
            f"The stored {JOBS[job]} cannot be shown ({words}); re-run it.", severity="warning"
        )

    def show_partial(self, job: str, data: dict) -> None:
        """Results of a running job so far (layout: flap counts done; study: points done)."""
        try:
            if job == "layout":
                done = len(data.get("rows") or ())
                total = self.layout_total(data)
                self.set_banner(
                    "#layout-banner",
                    f"Flap-layout study running: {done} of {total} flap counts done.",
                )
                self.show_layout(data)
            elif job == "study":
                self.show_study(data)
        except Exception as exc:  # a partial result is never worth a crash
            self.view_failed(job, exc)

    def drop_partial(self, job: str) -> None:
        """A job that showed rows as they arrived ended without a result: show what is stored.

        The layout view goes back to the stored study, or to empty; a study's
        finished points stay in the table (they are in its results file, and
        a resume keeps them), and its banner says so.
        """
        if job not in PARTIAL_JOBS:
            return
        stored = (self.data.get("results") or {}).get(job)
        if job == "layout" and not (isinstance(stored, dict) and "data" in stored):
            self.set_banner("#layout-banner", EMPTY_TEXT["#layout-banner"])
            plot = self.base.query_one("#layout-plot", PlotextPlot)
            plot.plt.clear_figure()
            if isinstance(plot, ResultPlot):
                plot.drawing = None
            plot.refresh()
        self.show_results()
        if job == "study":
            self.set_banner(
                "#study-banner",
                "The study ended without a result; the points shown are kept in its results "
                "file, and running it again offers to resume.",
            )

    def layout_total(self, data: dict) -> int | str:
        """The flap counts of the running layout study (from the result, else the session)."""
        counts = data.get("counts")
        if isinstance(counts, list | tuple):
            return len(counts)
        try:
            return len(validate(self.data).control.layout_counts)
        except InputError:
            return "?"

    def show_robust(self, data: dict) -> None:
        done = [g for g in data["gamma"] if g is not None]
        self.set_banner(
            "#control-help",
            f"{data['design']} design: gamma {min(done):.2f} to {max(done):.2f} over "
            f"{data['speeds'][0]:g}-{data['speeds'][-1]:g} m/s"
            + (
                f", no stabilising controller at {len(data['gamma']) - len(done)} speed(s)"
                if len(done) < len(data["gamma"])
                else ""
            )
            if done
            else f"{data['design']} design: no stabilising controller at any speed",
        )
        # Earlier designs of this session stay on the plot, marked as earlier ones
        # with what differed: they may have been made with other parameters.
        history = [*self.robust_history, data][-4:]
        labels = plots.robust_labels(history)
        self.redraw("#robust-plot", plots.robustness, history, labels, len(history) - 1)

    def show_study(self, data: dict) -> None:
        varied = data["varied"]
        rows = []
        for point in data["points"]:
            speed = point.get("target_speed")
            rows.append(
                (
                    *(str(point["params"].get(k)) for k in varied),
                    "" if point.get("flutter") is None else f"{point['flutter']:.2f}",
                    "" if point.get("divergence") is None else f"{point['divergence']:.2f}",
                    "" if speed is None else f"{speed:.2f}",
                    point.get("status") or "pending",
                )
            )
        columns = (*varied, *STUDY_COLUMNS)
        table = self.base.query_one("#study-table", DataTable)
        if [str(c.label) for c in table.columns.values()] != list(columns):
            table.clear(columns=True)
        self.fill_table("#study-table", columns, rows)
        self.set_banner(
            "#study-banner",
            f"{data.get('done', 0)} of {data.get('total', len(rows))} points; results file "
            f"{data.get('results_file', '')}",
        )
        self.redraw("#study-plot", plots.study_targets, data)

    def show_controller(self, data: dict) -> None:
        self.redraw("#map-plot", plots.magnitude_map, data)
        self.redraw("#entries-plot", plots.controller_entries, data)

    def show_layout(self, data: dict) -> None:
        self.redraw("#layout-plot", plots.layout, data)

    def show_simulation(self, data: dict) -> None:
        run = data["runs"][0] if data.get("runs") else None
        if run is not None:
            self.redraw("#pitch-plot", plots.time_histories, run, "pitch_mid_deg")
            self.redraw("#flaps-plot", plots.flap_histories, run)

    def show_buffeting(self, data: dict) -> None:
        """RMS against speed, flap demand, the table and notes; spectra at the chosen speed."""
        self.set_banner("#buffeting-summary", buffeting_plots.buffeting_summary(data))
        self.redraw("#buffeting-pitch-plot", buffeting_plots.rms_vs_speed, data, "pitch")
        self.redraw("#buffeting-heave-plot", buffeting_plots.rms_vs_speed, data, "heave")
        self.redraw("#flap-demand-plot", buffeting_plots.flap_demand, data)
        self.fill_table(
            "#buffeting-table",
            buffeting_plots.BUFFETING_COLUMNS,
            buffeting_plots.buffeting_rows(data),
        )
        self.set_banner("#buffeting-notes", buffeting_plots.buffeting_notes(data))
        self.show_buffeting_speed(data)

    def show_buffeting_speed(self, data: dict) -> None:
        """The spectra and the RMS along the span at the chosen speed (else the default)."""
        index = buffeting_plots.spectrum_speed_index(data, self.buffeting_speed)
        speeds = (data.get("spectra") or {}).get("speeds") or []
        if not speeds:
            return
        self.set_banner(
            "#buffeting-speed",
            f"Spectra at {speeds[index]:g} m/s ({index + 1} of {len(speeds)}): [ and ] step "
            "the speed (also of the span plot).",
        )
        self.redraw("#spectrum-pitch-plot", buffeting_plots.response_spectra, data, index, "pitch")
        self.redraw("#spectrum-heave-plot", buffeting_plots.response_spectra, data, index, "heave")
        self.redraw("#span-plot", buffeting_plots.rms_along_span, data, index)

    def action_buffeting_speed(self, step: int) -> None:
        """Step the speed of the buffeting spectra and span plot (the Buffeting tab's [ and ])."""
        stored = (self.data.get("results") or {}).get("buffeting")
        if not isinstance(stored, dict) or "data" not in stored:
            self.notify(EMPTY_TEXT["#buffeting-banner"])
            return
        data = stored["data"]
        try:
            speeds = data["spectra"]["speeds"]
            index = buffeting_plots.spectrum_speed_index(data, self.buffeting_speed)
            self.buffeting_speed = speeds[max(0, min(len(speeds) - 1, index + step))]
            self.show_buffeting_speed(data)
        except Exception as exc:  # a stored result the view cannot read: say so, go on
            self.view_failed("buffeting", exc)

    def show_plant(self, data: dict) -> None:
        unstable = data["unstable"]
        self.set_banner(
            "#plant-summary",
            f"{data['model']} plant at {data['speed']:g} m/s: order {data['order']}, "
            f"{len(data['inputs'])} inputs ({', '.join(data['inputs'][:4])}"
            f"{', ...' if len(data['inputs']) > 4 else ''}), {len(data['outputs'])} outputs, "
            + (f"{unstable} unstable pole(s)" if unstable else "stable"),
        )
        self.redraw("#poles-plot", plots.plant_poles, data)
        self.redraw("#response-plot", plots.plant_response, data)

    def redraw(self, widget_id: str, draw, *args) -> None:
        """Draw a figure of the plotting layer into one of the app's plots."""
        if not self.screen_stack:  # the app is closing: its plots are gone
            return
        plot = self.base.query_one(widget_id, PlotextPlot)
        draw_figure(plot, draw, args, color=not getattr(self, "no_color", False))

    def fill_table(self, widget_id: str, columns: tuple[str, ...], rows) -> int:
        """Fill a table and keep its selected row; returns that row.

        Rows it cannot take leave it showing the error instead (row 0).
        """
        table = self.base.query_one(widget_id, DataTable)
        kept = table.cursor_row if table.row_count else 0
        try:
            if [str(c.label) for c in table.columns.values()] == ["error"]:
                table.clear(columns=True)
            if not table.columns:
                table.add_columns(*columns)
            table.clear()
            for row in rows:
                table.add_row(*row)
            kept = max(0, min(kept, table.row_count - 1))
            if table.row_count:
                table.move_cursor(row=kept, animate=False)
            return kept
        except Exception as exc:  # a row the table cannot take: show why, keep the app
            table.clear(columns=True)
            table.add_column("error")
            table.add_row(f"cannot show this table: {type(exc).__name__}: {one_line(exc)}")
            return 0

    def show_modes(self, data: dict) -> None:
        """Where the modes come from (a modal file or the built-in model), the table, a shape."""
        self.set_banner("#modes-summary", plots.modes_summary(data))
        self.set_banner("#modes-notes", plots.modes_notes(data))
        row = self.fill_table("#modes-table", plots.MODE_COLUMNS, plots.mode_rows(data))
        self.draw_mode(data, row)

    def draw_mode(self, data: dict, row: int) -> None:
        if data["modes"]:
            index = min(row, len(data["modes"]) - 1) + 1
            self.redraw("#modes-plot", plots.mode_shapes, data, [index])

    def show_stability(self, data: dict) -> None:
        critical = data["critical"]
        words = " | ".join(plots.critical_words(c) for c in critical)
        self.set_banner(
            "#summary",
            words
            or f"No flutter or divergence between {data['speeds'][0]:g} and "
            f"{data['speeds'][-1]:g} m/s.",
        )
        row = self.fill_table("#critical-table", plots.CRITICAL_COLUMNS, plots.critical_rows(data))
        self.redraw("#locus-plot", plots.root_locus, data)
        self.redraw("#frequency-plot", plots.frequency_vs_speed, data)
        self.redraw("#damping-plot", plots.damping_vs_speed, data)
        self.draw_crossing(data, row)

    def draw_crossing(self, data: dict, row: int) -> None:
        if data["critical"]:
            index = min(row, len(data["critical"]) - 1)
            self.redraw("#shape-plot", plots.crossing_shape, data, index)

    # ---- save figure (ctrl+g)

    def view_figures(self) -> tuple[list[figures.Panel], str]:
        """The figures of the view shown and its name (``"damping"``, ``"controller"``).

        The view is the tab of the plot shown (`shown_plot`): every drawn plot on
        it, top to bottom (the Controller tab's map and entries are one view).
        """
        plot = self.shown_plot()
        if plot is None or plot.drawing is None:
            return [], ""
        pane = next((a for a in plot.ancestors if isinstance(a, TabPane)), None)
        shown = [p for p in pane.query(ResultPlot) if p.drawing] if pane else [plot]
        name = (pane.id or "") if pane else (plot.id or "")
        return [p.drawing for p in shown], view_name(name.removeprefix("plot-"))

    def figure_inputs(self) -> dict[Path, str]:
        """The files the open session reads (itself too): no figure is written over one."""
        inputs = {path: words for words, path in self.other_inputs().items()}
        if self.path is not None:
            inputs[self.path] = "the session file"
        return inputs

    def check_figure(self, path: Path) -> None:
        """Refuse a figure file that cannot or must not be written (`InputError`)."""
        figures.check_figure_path(path)
        check_output(path, self.figure_inputs(), "figure")
        if not path.parent.expanduser().is_dir():
            raise InputError(Problem("figure", f"no such folder: {path.parent}"))

    def action_save_figure(self) -> None:
        """Ask for a file and write the figures of the view shown to it (in a thread)."""
        if self.screen is not self.base:
            return  # a dialog is open
        panels, view = self.view_figures()
        if not panels:
            self.notify("No figure shown to save: the result tabs have them.")
            return
        name = str(self.data.get("name") or "untitled")
        folder = self.path.parent if self.path is not None else Path.cwd()
        default = str(folder / f"{view_name(name)}-{view}.svg")

        def chosen(path: Path | None) -> None:
            if path is not None:
                self.run_worker(
                    lambda: self.write_figure(path, panels, name), thread=True, group="figure"
                )

        self.push_screen(FigureScreen(default, self.check_figure, view), chosen)

    def write_figure(self, path: Path, panels: Sequence[figures.Panel], title: str) -> None:
        """Write a figure (in a worker thread); the status line says where, or why not."""
        try:
            figures.save_figure(path, panels, title=title)
        except Exception as exc:  # a write refused, a figure that cannot be drawn: said
            words = (
                one_line(exc)
                if isinstance(exc, OSError | InputError)
                else (f"{type(exc).__name__}: {one_line(exc)}")
            )
            self.call_from_thread(
                self.notify, f"Figure not saved to {path}: {words}", severity="error"
            )
            return
        self.call_from_thread(self.set_status, f"saved figure to {path}")
