"""The result views of the app: each stored result drawn into its tab.

`ResultViews` is the part of `flaptui.app.FlaptuiApp` that fills the Modes,
Stability, Plant, Control and Study tabs from ``data["results"]`` and empties
them again (`clear_results`) when another session is opened, so that no view
shows the results of a session that is not open.  The figures and table rows
come from the plotting layer shared with the CLI (`flaptui.plots`).
"""

from __future__ import annotations

from typing import Any

from textual.widgets import DataTable, ProgressBar, Static
from textual_plotext import PlotextPlot

from core.errors import InputError
from core.jobs import JOBS as REGISTRY
from core.session import fingerprint, validate
from flaptui import plots

#: The jobs the app runs, by name, with the words it shows (from the engine's registry).
JOBS = {name: job.title for name, job in REGISTRY.items() if job.stored}

#: The jobs whose results are shown on the Control tab.
CONTROL_JOBS = ("robust", "controller", "layout", "simulation")


#: What each text of the result views says before its job has run, and again
#: after another session is opened (no view keeps the previous session's results).
EMPTY_TEXT = {
    "#modes-banner": "No modal analysis yet: F5 runs it.",
    "#stability-banner": "No stability analysis yet: F6 runs it.",
    "#summary": "",
    "#plant-banner": "No plant yet: F7 builds it at control.plant_speed with the flaps form.",
    "#plant-summary": "",
    "#control-help": "F9 robust design, F10 simulation; the palette (ctrl+p) has the controller"
    " map and the flap-layout study.",
    **{f"#{job}-banner": "" for job in CONTROL_JOBS},
    "#study-banner": "",
}


class ResultViews:
    """Drawing the stored results (mixed into the app: `base`, `data`, `notify`)."""

    base: Any
    data: dict[str, Any]
    problems: dict[str, str]
    robust_history: list[dict]
    unshown: set[str]  # stored results that could not be drawn (said once per session)

    def current_fingerprint(self) -> str | None:
        if self.problems:
            return None
        try:
            return fingerprint(validate(self.data))
        except InputError:
            return None

    def clear_results(self) -> None:
        """Empty every result view: tables, plots, banners, the progress bar."""
        self.unshown = set()
        for widget_id, text in EMPTY_TEXT.items():
            widget = self.base.query_one(widget_id, Static)
            widget.update(text)
            widget.remove_class("-stale")
        for table in self.base.query(DataTable):
            table.clear(columns=True)
        for plot in self.base.query(PlotextPlot):
            plot.plt.clear_figure()
            plot.refresh()
        self.base.query_one("#progress", ProgressBar).update(total=1, progress=0)

    def show_results(self) -> None:
        current = self.current_fingerprint()
        results = self.data.get("results") or {}
        for job in JOBS:
            banner = self.base.query_one(f"#{job}-banner", Static)
            stored = results.get(job)
            if not isinstance(stored, dict) or "data" not in stored:
                continue
            stale = stored.get("fingerprint") != current
            when = stored.get("computed", "?")
            banner.update(
                f"OUT OF DATE: parameters changed since this {JOBS[job]} ({when}); re-run it."
                if stale
                else f"{JOBS[job].capitalize()} of the current parameters ({when}, "
                f"fingerprint {stored.get('fingerprint')})."
            )
            banner.set_class(stale, "-stale")
        for job, show in (
            ("modes", self.show_modes),
            ("stability", self.show_stability),
            ("plant", self.show_plant),
            ("study", self.show_study),
            ("robust", self.show_robust),
            ("controller", self.show_controller),
            ("layout", self.show_layout),
            ("simulation", self.show_simulation),
        ):
            stored = results.get(job)
            if not isinstance(stored, dict) or "data" not in stored:
                continue
            try:
                show(stored["data"])
            except Exception as exc:  # a stored result the views cannot read: say so, go on
                if job in self.unshown:
                    continue
                self.unshown.add(job)
                self.notify(
                    f"The stored {JOBS[job]} cannot be shown ({type(exc).__name__}: {exc}); "
                    "re-run it.",
                    severity="warning",
                )

    def show_robust(self, data: dict) -> None:
        done = [g for g in data["gamma"] if g is not None]
        self.base.query_one("#control-help", Static).update(
            f"{data['design']} design: gamma {min(done):.2f} to {max(done):.2f} over "
            f"{data['speeds'][0]:g}-{data['speeds'][-1]:g} m/s"
            + (
                f", no stabilising controller at {len(data['gamma']) - len(done)} speed(s)"
                if len(done) < len(data["gamma"])
                else ""
            )
            if done
            else f"{data['design']} design: no stabilising controller at any speed"
        )
        history = [*self.robust_history, data][-4:]
        labels = [
            f"{d['design']}" + (f" {d['flap_count']} flaps" if d["flap_count"] else "")
            for d in history
        ]
        self.redraw("#robust-plot", plots.robustness, history, labels)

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
        columns = (*varied, "flutter", "divergence", "target speed", "status")
        table = self.base.query_one("#study-table", DataTable)
        if [str(c.label) for c in table.columns.values()] != list(columns):
            table.clear(columns=True)
        self.fill_table("#study-table", columns, rows)
        self.base.query_one("#study-banner", Static).update(
            f"{data.get('done', 0)} of {data.get('total', len(rows))} points; results file "
            f"{data.get('results_file', '')}"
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

    def show_plant(self, data: dict) -> None:
        unstable = data["unstable"]
        self.base.query_one("#plant-summary", Static).update(
            f"{data['model']} plant at {data['speed']:g} m/s: order {data['order']}, "
            f"{len(data['inputs'])} inputs ({', '.join(data['inputs'][:4])}"
            f"{', ...' if len(data['inputs']) > 4 else ''}), {len(data['outputs'])} outputs, "
            + (f"{unstable} unstable pole(s)" if unstable else "stable")
        )
        self.redraw("#poles-plot", plots.plant_poles, data)
        self.redraw("#response-plot", plots.plant_response, data)

    def redraw(self, widget_id: str, draw, *args) -> None:
        """Draw a figure of the plotting layer into one of the app's plots."""
        plot = self.base.query_one(widget_id, PlotextPlot)
        plot.plt.clear_figure()
        draw(plot.plt, *args)
        plot.refresh()

    def fill_table(self, widget_id: str, columns: tuple[str, ...], rows) -> None:
        table = self.base.query_one(widget_id, DataTable)
        if not table.columns:
            table.add_columns(*columns)
        table.clear()
        for row in rows:
            table.add_row(*row)

    def show_modes(self, data: dict) -> None:
        self.fill_table("#modes-table", plots.MODE_COLUMNS, plots.mode_rows(data))
        self.draw_mode(data, 0)

    def draw_mode(self, data: dict, row: int) -> None:
        if data["modes"]:
            index = min(row, len(data["modes"]) - 1) + 1
            self.redraw("#modes-plot", plots.mode_shapes, data, [index])

    def show_stability(self, data: dict) -> None:
        critical = data["critical"]
        words = " | ".join(plots.critical_words(c) for c in critical)
        self.base.query_one("#summary", Static).update(
            words
            or f"No flutter or divergence between {data['speeds'][0]:g} and "
            f"{data['speeds'][-1]:g} m/s."
        )
        self.fill_table("#critical-table", plots.CRITICAL_COLUMNS, plots.critical_rows(data))
        self.redraw("#locus-plot", plots.root_locus, data)
        self.redraw("#frequency-plot", plots.frequency_vs_speed, data)
        self.redraw("#damping-plot", plots.damping_vs_speed, data)
        self.draw_crossing(data, 0)

    def draw_crossing(self, data: dict, row: int) -> None:
        if data["critical"]:
            index = min(row, len(data["critical"]) - 1)
            self.redraw("#shape-plot", plots.crossing_shape, data, index)
