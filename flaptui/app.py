"""The Textual design assistant.

The app edits a session's raw data in forms generated from the parameter
declarations (`core.session`), validates it as you type, runs the engine's
jobs (`core.jobs.run_job`, as the CLI does) in background threads, and draws their
results with the plotting layer shared with the CLI (`flaptui.plots`).  It
holds no numerics of its own.

Workers never touch widgets: they post typed messages (`JobProgress`,
`JobDone`, `JobFailed`) that the app handles on its own thread.  Each
message carries the session it was started for (`generation`): after
another session is opened, a late result is dropped, never shown.

The app never loses what the user has:

- stored results that are not valid are dropped on load with a notification
  naming each (`core.session.clean_results`); the parameters still load;
- a save that fails for any reason says why and keeps the edits (still
  unsaved); a save over a file another program changed since it was read or
  written asks Overwrite / Save as / Reload (`flaptui.files.FileStamp`);
- a recovery copy is written while editing (`flaptui.files`), and one newer
  than the file being opened is offered: Restore / Discard / Keep both; it is
  never written over before the user has chosen.

The dialogs are in `flaptui.screens`, the result views in `flaptui.views`.
"""

from __future__ import annotations

import copy
import threading
import uuid
from collections import deque
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from textual import on
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.command import DiscoveryHit, Hit, Hits, Provider
from textual.containers import Horizontal, VerticalScroll
from textual.css.query import NoMatches
from textual.widgets import (
    DataTable,
    Footer,
    Header,
    Label,
    ProgressBar,
    Static,
    TabbedContent,
    TabPane,
)

from core.errors import InputError
from core.jobs import JOBS as REGISTRY
from core.session import (
    Session,
    apply_overrides,
    clean_results,
    field_specs,
    get_path,
)
from flaptui.assessment_views import assessment_panes
from flaptui.files import (
    FileStamp,
    last_session,
    remember_session,
    untitled_copies,
)
from flaptui.forms import (
    FORM_GROUPS,
    FormEditing,
    ParamField,
    display_values,
    form_id,
    form_of,
)
from flaptui.operation_views import OPERATION_JOBS, OPERATION_PLOTS, operation_panes
from flaptui.running import JobDone, JobRunning
from flaptui.screens import HelpScreen, OrderedInput, plain
from flaptui.sessions import SessionFiles
from flaptui.views import CONTROL_JOBS, EMPTY_TEXT, JOBS, ResultPlot, ResultViews
from flaptui.zoom import MessagesScreen, ZoomScreen

#: How the Study tab is used (its help line; the whole text is the tooltip).
STUDY_HELP = (
    "Variations KEY=V1,V2,... or KEY=a:b:c, separated by ';'; design, speeds and target"
    " from the Control form. ctrl+p 'Run design study' runs it; enter on a row opens"
    " that point as a session."
)

#: Forms of the wind and buffeting blocks, unless `FORM_GROUPS` has them already.
#: Status texts and notifications kept for the messages screen (F12).
MESSAGES_KEPT = 200

KEYS = {
    "modes": " (F5)",
    "stability": " (F6)",
    "plant": " (F7)",
    "robust": " (F9)",
    "simulation": " (F10)",
}

# --------------------------------------------------------------------------
# The status line and the command palette
# --------------------------------------------------------------------------


class StatusLine(Static):
    """The one-line status; its recent texts are kept (F12, or a click, shows them)."""

    def update(self, content: Any = "", *, layout: bool = True) -> None:
        text = str(content)
        self.tooltip = text or None  # the whole text, also when the line cuts it
        record = getattr(self.app, "record_status", None)
        if record is not None:
            record(text)
        super().update(content, layout=layout)

    def on_click(self) -> None:
        self.app.run_action("messages")


class FlaptuiCommands(Provider):
    """Every app action under a name that starts with its verb."""

    COMMANDS = [
        *(
            (job.label, f"run_{name}", job.summary + KEYS.get(name, ""))
            for name, job in REGISTRY.items()
            if job.stored
        ),
        ("Open study point as session", "open_study_point", "The highlighted study row"),
        ("Cancel analysis", "cancel", "Stop the running analysis (F8)"),
        ("Save session", "save", "Write the session atomically (ctrl+s)"),
        ("Save session as", "save_as", "Choose a new file (F3)"),
        ("Open session", "open", "Open a session file (ctrl+o)"),
        ("New session", "new", "Start from the Great Belt template (ctrl+n)"),
        ("Show plot full screen", "zoom", "The figure shown, over the whole terminal (z, F11)"),
        ("Save figure", "save_figure", "The view's figures as SVG or PNG (ctrl+g)"),
        ("Show messages", "messages", "The status line's recent messages in full (F12)"),
        ("Show help", "help", "Keys and how the app works (F1)"),
    ]

    async def discover(self) -> Hits:
        for name, action, help_text in self.COMMANDS:
            yield DiscoveryHit(name, self._runner(action), help=help_text)

    async def search(self, query: str) -> Hits:
        matcher = self.matcher(query)
        for name, action, help_text in self.COMMANDS:
            score = matcher.match(name)
            if score > 0:
                yield Hit(score, matcher.highlight(name), self._runner(action), help=help_text)

    def _runner(self, action: str):
        return getattr(self.app, f"action_{action}")


# --------------------------------------------------------------------------
# The app
# --------------------------------------------------------------------------


class FlaptuiApp(FormEditing, SessionFiles, JobRunning, ResultViews, App):
    """flaptui: edit a session, run analyses in the background, read the results."""

    TITLE = "flaptui"
    COMMANDS = App.COMMANDS | {FlaptuiCommands}
    # The footer shows the keys in this order and cuts the rest at narrow widths:
    # help and save first, so that 80 columns show them; every key is in the help.
    BINDINGS = [
        Binding("f1", "help", "Help"),
        Binding("ctrl+s,f2", "save", "Save"),
        Binding("f5", "run_modes", "Modes"),
        Binding("f6", "run_stability", "Stability"),
        Binding("f9", "run_robust", "Robust"),
        Binding("f8", "cancel", "Cancel"),  # shown while a job runs
        Binding("z,f11", "zoom", "Zoom"),
        Binding("ctrl+g", "save_figure", "Figure"),
        Binding("f7", "run_plant", "Plant"),
        Binding("ctrl+o,f4", "open", "Open"),
        Binding("f3", "save_as", "Save as"),
        Binding("f12", "messages", "Messages"),
        Binding("f10", "run_simulation", "Simulate", show=False),
        # Every function key is taken: buffeting, margins, failures, schedule, storm and
        # envelope run from the palette.
        Binding("left_square_bracket", "buffeting_speed(-1)", "Slower", show=False),
        Binding("right_square_bracket", "buffeting_speed(1)", "Faster", show=False),
        Binding("ctrl+n", "new", "New", show=False),
        Binding("ctrl+q", "quit", "Quit", priority=True, show=False),
    ]
    CSS_PATH = "app.tcss"

    def __init__(self, path: Path | str | None = None, *, overrides: Sequence[str] = ()) -> None:
        """Open `path` (else the last session, else the Great Belt template) with the
        ``KEY=VALUE`` `overrides` applied (``flaptui tui SESSION --set ...``: unsaved)."""
        super().__init__()
        self.overrides = tuple(overrides)
        self.pending_forms: dict[str, list[str]] = {}  # form tab -> keys not built yet
        self.path: Path | None = None
        self.data: dict[str, Any] = {}
        self.dirty = False
        self.cancel_event = threading.Event()
        self._job: str | None = None
        self.job_started = 0.0
        self.problems: dict[str, str] = {}
        self.initial = Path(path) if path else None
        self.robust_history: list[dict] = []  # earlier robust designs, overlaid
        self._recovery_timer = None
        self.instance = uuid.uuid4().hex[:12]  # names this app's untitled recovery copy
        self.generation = 0  # counts the sessions loaded; a job's messages carry its own
        self.stamp: FileStamp | None = None  # the open file as last read or written
        self.recovery_held = False  # a recovery copy waits for the user's choice
        self.messages: deque[str] = deque(maxlen=MESSAGES_KEPT)  # status texts, notifications

    @property
    def job(self) -> str | None:
        """The job running, if any."""
        return self._job

    @job.setter
    def job(self, value: str | None) -> None:
        self._job = value
        self.refresh_bindings()  # the footer shows Cancel only while a job runs

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        # F8 and its footer key exist while a job runs (the palette entry always).
        if action == "buffeting_speed":  # [ and ]: only on the Buffeting tab
            try:
                return self.base.query_one("#main", TabbedContent).active == "buffeting"
            except NoMatches:
                return False
        return action != "cancel" or self._job is not None

    # ---- layout

    @property
    def base(self):
        """The main screen: widgets are found there even while a dialog is open."""
        return self.screen_stack[0]

    def banner(self, widget_id: str, classes: str = "banner") -> Static:
        return Static(EMPTY_TEXT[widget_id], id=widget_id[1:], classes=classes, markup=False)

    def compose(self) -> ComposeResult:
        # Each result tab scrolls (keyboard: tab to it, then the arrows and page
        # keys; the mouse wheel); its plots have a height that fits their axes.
        yield Header()
        with TabbedContent(id="main", initial="parameters"):
            with TabPane("Parameters", id="parameters"):
                yield Static("", id="validity", markup=False)
                yield TabbedContent(id="forms")
            with TabPane("Modes", id="modes"), VerticalScroll(classes="pane"):
                yield self.banner("#modes-banner")
                yield self.banner("#modes-summary")
                yield self.banner("#modes-notes", classes="notes")
                yield DataTable(id="modes-table", cursor_type="row")
                yield ResultPlot(id="modes-plot")
            with TabPane("Stability", id="stability"), VerticalScroll(classes="pane"):
                yield self.banner("#stability-banner")
                yield self.banner("#summary")
                yield DataTable(id="critical-table", cursor_type="row")
                with TabbedContent(id="stability-plots", classes="plots"):
                    with TabPane("Root locus", id="plot-locus"):
                        yield ResultPlot(id="locus-plot")
                    with TabPane("Frequency", id="plot-frequency"):
                        yield ResultPlot(id="frequency-plot")
                    with TabPane("Damping", id="plot-damping"):
                        yield ResultPlot(id="damping-plot")
                    with TabPane("Mode shape", id="plot-shape"):
                        yield ResultPlot(id="shape-plot")
            with TabPane("Plant", id="plant"), VerticalScroll(classes="pane"):
                yield self.banner("#plant-banner")
                yield self.banner("#plant-summary")
                with TabbedContent(id="plant-plots", classes="plots"):
                    with TabPane("Poles", id="plot-poles"):
                        yield ResultPlot(id="poles-plot")
                    with TabPane("Frequency response", id="plot-response"):
                        yield ResultPlot(id="response-plot")
            with TabPane("Control", id="control"), VerticalScroll(classes="pane"):
                yield self.banner("#control-help")
                # Each job's banner is on its own plot's tab: one line above each plot.
                with TabbedContent(id="control-plots", classes="plots"):
                    with TabPane("Robustness", id="plot-robust"):
                        yield self.banner("#robust-banner")
                        yield ResultPlot(id="robust-plot")
                    # Two plots, each tall enough for its axes: this tab scrolls.
                    with TabPane("Controller", id="plot-controller"), VerticalScroll():
                        yield self.banner("#controller-banner")
                        yield ResultPlot(id="map-plot", classes="half")
                        yield ResultPlot(id="entries-plot", classes="half")
                    with TabPane("Layout", id="plot-layout"):
                        yield self.banner("#layout-banner")
                        yield ResultPlot(id="layout-plot")
                    with TabPane("Simulation", id="plot-simulation"), VerticalScroll():
                        yield self.banner("#simulation-banner")
                        yield ResultPlot(id="pitch-plot", classes="half")
                        yield ResultPlot(id="flaps-plot", classes="half")
                    # What the design stands: margins over speed, failures (the palette).
                    yield from assessment_panes(self.banner, ResultPlot)
            with TabPane("Buffeting", id="buffeting"), VerticalScroll(classes="pane"):
                yield self.banner("#buffeting-banner")
                yield self.banner("#buffeting-summary")
                with TabbedContent(id="buffeting-plots", classes="plots"):
                    with TabPane("RMS", id="plot-buffeting-rms"), VerticalScroll():
                        yield ResultPlot(id="buffeting-pitch-plot", classes="half")
                        yield ResultPlot(id="buffeting-heave-plot", classes="half")
                    with TabPane("Spectra", id="plot-spectra"), VerticalScroll():
                        yield self.banner("#buffeting-speed")
                        yield ResultPlot(id="spectrum-pitch-plot", classes="half")
                        yield ResultPlot(id="spectrum-heave-plot", classes="half")
                    with TabPane("Flap demand", id="plot-flap-demand"):
                        yield ResultPlot(id="flap-demand-plot")
                    with TabPane("Along span", id="plot-span"):
                        yield ResultPlot(id="span-plot")
                    with TabPane("Table", id="plot-buffeting-table"), VerticalScroll():
                        yield DataTable(id="buffeting-table", cursor_type="row")
                        yield self.banner("#buffeting-notes", classes="notes")
            # The whole storm: schedule, storm simulation, envelope (the palette).
            with TabPane("Storm", id="storm"), VerticalScroll(classes="pane"):
                yield from operation_panes(self.banner, ResultPlot)
            with TabPane("Study", id="study"), VerticalScroll(classes="pane"):
                with Horizontal(classes="study-row"):
                    yield Label("vary", classes="study-label")
                    yield OrderedInput(
                        value="flaps.count=5,11,19",
                        placeholder="flaps.count=5,11,19; control.gamma_factor=1.1,1.3",
                        id="study-vary",
                        compact=True,
                        tooltip=STUDY_HELP,
                    )
                    yield Label("workers", classes="study-label")
                    yield OrderedInput(
                        value="2", placeholder="workers", id="study-workers", compact=True
                    )
                yield Static(STUDY_HELP, id="study-help", classes="banner", markup=False)
                yield self.banner("#study-banner")
                yield DataTable(id="study-table", cursor_type="row")
                yield ResultPlot(id="study-plot")
        with Horizontal(id="status-bar"):
            yield StatusLine("ready", id="status", markup=False)
            yield ProgressBar(id="progress", show_eta=False)
            yield Static("", id="elapsed")
        yield Footer()

    def notify(self, message: str, *, markup: bool = False, **options: Any) -> None:
        """A notification; its text (paths, names, messages) is shown as it is.

        It is kept with the status line's messages (F12 shows them): a
        notification goes after a few seconds.
        """
        self.messages.append(plain(message))
        super().notify(plain(message), markup=markup, **options)

    def record_status(self, text: str) -> None:
        """Keep a status text for the messages (F12); a job's progress replaces its last."""
        if not text:
            return
        last = self.messages[-1] if self.messages else ""
        prefix = text.split(": ", 1)[0]
        if prefix in JOBS.values() and last.split(": ", 1)[0] == prefix:
            self.messages[-1] = text
        else:
            self.messages.append(text)

    def action_messages(self) -> None:
        if not isinstance(self.screen, MessagesScreen):
            self.push_screen(MessagesScreen(self.messages))

    def shown_plot(self) -> ResultPlot | None:
        """The plot with focus, else the drawn plot with most of itself on screen."""
        focused = self.base.focused
        if isinstance(focused, ResultPlot) and focused.drawing is not None:
            return focused
        best, best_area = None, 0
        for plot in self.base.query(ResultPlot):
            region = plot.region  # empty while its tab is not shown
            for ancestor in plot.ancestors:
                if isinstance(ancestor, VerticalScroll):
                    region = region.intersection(ancestor.region)
                    break
            if plot.drawing is not None and region.area > best_area:
                best, best_area = plot, region.area
        return best

    def action_zoom(self) -> None:
        """Show the figure shown (or focused) over the whole terminal."""
        if self.screen is not self.base:
            return  # a dialog is open
        plot = self.shown_plot()
        if plot is None or plot.drawing is None:
            self.notify("No figure shown to zoom: the result tabs have them.")
            return
        draw, args = plot.drawing
        self.push_screen(ZoomScreen(draw, args, color=not self.no_color))

    async def on_mount(self) -> None:
        path = self.initial or last_session()
        opened = None if path is None else self.read_file(path)
        data = None if opened is None else self.overridden(opened.data)
        if opened is not None:
            await self.show_file(
                opened if data is None else replace(opened, data=data), quiet=True
            )
        else:
            # The bundled Great Belt opens as a template, never as a file to save
            # over: it may be the package's own copy (or the repository's).
            await self.open_template()
            data = self.overridden(self.data)
            if data is not None:
                await self.load_data(data, None, dirty=True)
        if data is not None:  # the session differs from its file: quitting asks
            self.dirty = True
            self.update_title()
            self.say_overrides()
        others = untitled_copies(self.recovery_path())
        if others:
            self.notify(
                f"{len(others)} recovery cop{'y' if len(others) == 1 else 'ies'} of untitled "
                f"sessions from earlier runs: {others[0].parent} (ctrl+o opens one as a new "
                "session).",
                timeout=10,
            )

    def overridden(self, data: dict) -> dict | None:
        """`data` with the start's `overrides` (None: none, or one unreadable: said, by key)."""
        try:
            return apply_overrides(data, self.overrides) if self.overrides else None
        except InputError as exc:
            self.notify(f"--set not applied:\n{exc}", severity="error", timeout=20)
            return None

    def say_overrides(self) -> None:
        """The overrides applied, and the problems of the keys they set (marked in the forms)."""
        keys = tuple(text.partition("=")[0].strip() for text in self.overrides)
        bad = "".join(f"\n{k}: {m}" for k, m in self.problems.items() if k.startswith(keys))
        words = f"--set applied (not saved yet): {', '.join(keys)}{bad}"
        self.notify(words, severity="warning" if bad else "information", timeout=15)

    async def load_data(
        self,
        data: dict,
        path: Path | None,
        *,
        stamp: FileStamp | None = None,
        dirty: bool = False,
        held: bool = False,
    ) -> None:
        """Show a session: rebuild the forms, show its stored results and nothing else.

        Invalid stored results are dropped with a notification naming each; a
        job still running for the previous session is cancelled and its
        results never reach this one.
        """
        if self._recovery_timer is not None:
            self._recovery_timer.stop()  # the previous session's pending copy
        self.recovery_held = held
        self.generation += 1
        if self.job is not None:
            self.cancel_event.set()
            self.notify(f"The {JOBS[self.job]} of the previous session was cancelled.")
        data, warnings = clean_results(copy.deepcopy(data))
        self.data = data
        if not isinstance(self.data.get("results"), dict):
            self.data["results"] = {}
        self.path, self.stamp, self.dirty = path, stamp, dirty
        self.robust_history = []
        forms = self.base.query_one("#forms", TabbedContent)
        await forms.clear_panes()
        specs = field_specs(Session)
        # Each form's fields are built when its tab is first shown (`build_form`):
        # all of them at once are ~540 widgets, 60 % of the app's start-up.
        self.pending_forms = {}
        for title, prefix, exclude in FORM_GROUPS:
            keys = [
                k
                for k in specs
                if k.startswith(prefix + ".") and not any(k.startswith(e) for e in exclude)
            ]
            self.pending_forms[form_id(title)] = keys
            await forms.add_pane(TabPane(title, VerticalScroll(classes="form"), id=form_id(title)))
        await self.build_form(forms.active or next(iter(self.pending_forms)))
        self.revalidate()
        self.clear_results()
        self.show_results()
        self.set_status(f"ready: {self.data.get('name', 'untitled')}")
        if path is not None:
            remember_session(path)
        if warnings:
            listed = "\n".join(f"- {w}" for w in warnings)
            self.notify(
                f"Dropped {len(warnings)} invalid stored result(s); the parameters are "
                f"loaded:\n{listed}",
                severity="warning",
                timeout=20,
            )

    # ---- the forms, built tab by tab

    async def build_form(self, pane: str) -> None:
        """Mount the fields of form tab `pane` if they are not built yet."""
        if not self.screen_stack:  # the app is closing
            return
        keys = self.pending_forms.pop(pane, None)
        if not keys:
            return
        specs = field_specs(Session)
        effective = display_values(self.data)  # defaults filled in for display
        if effective.get("section") is None:
            effective["section"] = {}
        fields = [ParamField(k, specs[k], get_path(effective, k)) for k in keys]
        try:
            body = self.base.query_one(f"#{pane} .form", VerticalScroll)
        except NoMatches:  # the session changed meanwhile: its forms are gone
            return
        await body.mount_all(fields)
        self.revalidate()

    @on(JobDone)
    def release_control_focus(self, message: JobDone) -> None:
        """Before `JobRunning.on_job_done` shows a Control (or Storm) job's pane, focus
        leaves the others.

        (Decorated handlers of this class run before the mixin's.)  Textual hands
        the focus of a widget on a pane being hidden to a neighbour there, and a
        pane with focus makes itself active again: the figure focused on the
        Margins pane would pull the Control tab back from the Failures just done.
        """
        if message.job in CONTROL_JOBS:
            plots = "control-plots"
        elif message.job in OPERATION_JOBS:
            plots = OPERATION_PLOTS
        else:
            return
        focused = self.base.focused if self.screen_stack else None
        if focused is None or not any(a.id == plots for a in focused.ancestors):
            return
        pane = next((a for a in focused.ancestors if isinstance(a, TabPane)), None)
        if pane is not None and pane.id != f"plot-{message.job}":
            self.base.set_focus(None)

    @on(TabbedContent.TabActivated, "#forms")
    async def form_shown(self, event: TabbedContent.TabActivated) -> None:
        if event.pane is not None and event.pane.id:
            await self.build_form(event.pane.id)

    async def show_field(self, key: str) -> ParamField:
        """The field of session key `key`, with its form tab shown (and built)."""
        pane = form_of(key)
        if pane is not None:
            self.base.query_one("#forms", TabbedContent).active = pane
            await self.build_form(pane)
        return self.base.query_one("#field-" + key.replace(".", "-"), ParamField)

    # ---- results (the views are `ResultViews`)

    @on(DataTable.RowHighlighted, "#modes-table")
    def mode_picked(self, event: DataTable.RowHighlighted) -> None:
        if not self.screen_stack:  # a highlight still queued while the app closes
            return
        stored = (self.data.get("results") or {}).get("modes")
        if isinstance(stored, dict) and "data" in stored:
            self.draw_mode(stored["data"], event.cursor_row)

    @on(DataTable.RowHighlighted, "#critical-table")
    def crossing_picked(self, event: DataTable.RowHighlighted) -> None:
        if not self.screen_stack:  # a highlight still queued while the app closes
            return
        stored = (self.data.get("results") or {}).get("stability")
        if isinstance(stored, dict) and "data" in stored:
            self.draw_crossing(stored["data"], event.cursor_row)

    def action_run_buffeting(self) -> None:
        self.start("buffeting")

    def action_run_margins(self) -> None:
        self.start("margins")

    def action_run_faults(self) -> None:
        self.start("faults")

    def action_run_schedule(self) -> None:
        self.start("schedule")

    def action_run_storm(self) -> None:
        self.start("storm")

    def action_run_envelope(self) -> None:
        self.start("envelope")

    def action_help(self) -> None:
        self.push_screen(HelpScreen())

    async def action_quit(self) -> None:
        self.confirm_discard(self.exit)
