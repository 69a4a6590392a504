"""The Textual design assistant.

The app edits a session's raw data in forms generated from the parameter
declarations (`core.session`), validates it as you type, runs the engine's
jobs (`core.jobs.run_job`, as the CLI does) in background threads, and draws their
results with the plotting layer shared with the CLI (`flaptui.plots`).  It
holds no numerics of its own.

Workers never touch widgets: they post typed messages (`JobProgress`,
`JobDone`, `JobFailed`) that the app handles on its own thread.
"""

from __future__ import annotations

import copy
import json
import os
import threading
import time
from pathlib import Path
from typing import Any

from textual import on, work
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.command import DiscoveryHit, Hit, Hits, Provider
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.css.query import NoMatches
from textual.message import Message
from textual.screen import ModalScreen
from textual.widgets import (
    Button,
    Checkbox,
    DataTable,
    DirectoryTree,
    Footer,
    Header,
    Input,
    Label,
    ProgressBar,
    Select,
    Static,
    TabbedContent,
    TabPane,
)
from textual_plotext import PlotextPlot

from core.errors import Cancelled, InputError, NumericalError
from core.jobs import JOBS as REGISTRY
from core.jobs import Request, StudyRequest, run_job
from core.review import result_record
from core.session import (
    Session,
    Spec,
    bundled_folder,
    bundled_path,
    field_specs,
    fingerprint,
    get_path,
    read_session_data,
    save_session,
    set_origin,
    set_path,
    validate,
    write_atomic,
)
from flaptui import plots

#: Form tabs: title and the key prefixes they hold.
FORM_GROUPS = [
    ("Bridge", "bridge", ("bridge.girder.", "bridge.cables.")),
    ("Girder", "bridge.girder", ()),
    ("Cables", "bridge.cables", ()),
    ("Section", "section", ()),
    ("Aero", "aero", ()),
    ("Flaps", "flaps", ()),
    ("Analysis", "analysis", ()),
    ("Control", "control", ()),
    ("Simulation", "simulation", ()),
]

#: The jobs the app runs, by name, with the words it shows (from the engine's registry).
JOBS = {name: job.title for name, job in REGISTRY.items() if job.stored}

#: Function keys of the jobs that have one (shown in the palette).
KEYS = {
    "modes": " (F5)",
    "stability": " (F6)",
    "plant": " (F7)",
    "robust": " (F9)",
    "simulation": " (F10)",
}

#: The jobs whose results are shown on the Control tab.
CONTROL_JOBS = ("robust", "controller", "layout", "simulation")


def state_file() -> Path:
    root = Path(os.environ.get("XDG_CONFIG_HOME", Path.home() / ".config"))
    return root / "flaptui" / "state.json"


def recovery_folder() -> Path:
    root = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return root / "flaptui" / "recovery"


def last_session() -> Path | None:
    """The session the app had open last time, if it still exists."""
    try:
        path = Path(json.loads(state_file().read_text())["last_session"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return path if path.is_file() else None


def remember_session(path: Path) -> None:
    target = state_file()
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(target, json.dumps({"last_session": str(path.resolve())}) + "\n")
    except (OSError, InputError):
        pass  # remembering is a convenience, never a reason to fail


# --------------------------------------------------------------------------
# Messages from the workers
# --------------------------------------------------------------------------


class JobProgress(Message):
    def __init__(self, job: str, done: int, total: int, text: str) -> None:
        super().__init__()
        self.job, self.done, self.total, self.text = job, done, total, text


class JobDone(Message):
    def __init__(self, job: str, record: dict) -> None:
        super().__init__()
        self.job, self.record = job, record
        self.result = record["data"]


class StudyUpdate(Message):
    def __init__(self, data: dict) -> None:
        super().__init__()
        self.data = data


class JobFailed(Message):
    def __init__(self, job: str, error: str, cancelled: bool = False) -> None:
        super().__init__()
        self.job, self.error, self.cancelled = job, error, cancelled


# --------------------------------------------------------------------------
# Form fields
# --------------------------------------------------------------------------


def value_text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, list | tuple):
        return ", ".join(f"{v:g}" for v in value)
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


class ParamField(Vertical):
    """One parameter: label with unit, an editor and its inline error."""

    DEFAULT_CSS = """
    ParamField { height: auto; margin: 0 0 0 0; }
    ParamField > Horizontal { height: auto; }
    ParamField .field-label { width: 2fr; color: $text-muted; }
    ParamField .field-editor { width: 1fr; }
    ParamField .field-error { color: $error; height: auto; }
    ParamField.-invalid Input { background: $error 40%; }
    """

    def __init__(self, key: str, spec: Spec, value: Any) -> None:
        super().__init__(id="field-" + key.replace(".", "-"))
        self.key, self.spec, self.value = key, spec, value

    def compose(self) -> ComposeResult:
        name = self.key.split(".")[-1]
        unit = f" ({self.spec.unit})" if self.spec.unit else ""
        with Horizontal():
            yield Label(f"{name}{unit}: {self.spec.doc}", classes="field-label", markup=False)
            yield self.editor()
        yield Static("", classes="field-error", markup=False)

    def editor(self) -> Input | Select | Checkbox:
        if self.spec.kind == "choice":
            return Select(
                [(c, c) for c in self.spec.choices],
                value=self.value if self.value in self.spec.choices else self.spec.choices[0],
                allow_blank=False,
                compact=True,
                classes="field-editor",
            )
        if self.spec.kind == "bool":
            return Checkbox("", value=bool(self.value), compact=True, classes="field-editor")
        hint = self.spec.range_text()
        if self.spec.nullable and self.spec.null_means:
            hint = f"empty: {self.spec.null_means}"
        return Input(
            value=value_text(self.value), placeholder=hint, compact=True, classes="field-editor"
        )

    def show_error(self, message: str) -> None:
        self.set_class(bool(message), "-invalid")
        text = f"{message} (allowed: {self.spec.range_text()})" if message else ""
        error = self.query_one(".field-error", Static)
        error.update(text)
        error.display = bool(message)


# --------------------------------------------------------------------------
# Screens: help, confirmation, open, save as
# --------------------------------------------------------------------------


class HelpScreen(ModalScreen[None]):
    BINDINGS = [Binding("escape,f1,q", "dismiss", "Close")]
    DEFAULT_CSS = """
    HelpScreen { align: center middle; }
    HelpScreen > VerticalScroll { width: 76; height: 22; border: thick $primary; padding: 0 1; }
    """

    def compose(self) -> ComposeResult:
        rows = "\n".join(
            f"  {key:<10} {text}"
            for key, text in (
                ("F5", "Run modal analysis"),
                ("F6", "Run stability analysis"),
                ("F7", "Build the control plant (flaps in, deck pitch out)"),
                ("F9", "Run robust design (control.design over control.speeds)"),
                ("F10", "Run time simulation at simulation.speeds"),
                ("F8", "Cancel the running analysis"),
                ("ctrl+s F2", "Save session"),
                ("F3", "Save session as"),
                ("ctrl+o F4", "Open session"),
                ("ctrl+n", "New session (from the Great Belt template)"),
                ("ctrl+p", "Command palette: every action by name"),
                ("F1", "This help"),
                ("ctrl+q", "Quit"),
                ("tab", "Next field; arrows move in tables and tabs"),
            )
        )
        yield VerticalScroll(
            Static(
                "[b]flaptui keys[/b]\n\n" + rows + "\n\nEdit a field: invalid values are marked"
                " with the reason and the allowed range; analyses start only when every"
                " field is valid. Results show OUT OF DATE after a parameter changes.\n\n"
                "escape closes this help."
            )
        )


class ConfirmScreen(ModalScreen[bool]):
    BINDINGS = [Binding("escape", "cancel", "No")]
    DEFAULT_CSS = """
    ConfirmScreen { align: center middle; }
    ConfirmScreen > Vertical { width: 60; height: auto; border: thick $warning; padding: 1; }
    ConfirmScreen Horizontal { height: auto; }
    """

    def __init__(self, question: str) -> None:
        super().__init__()
        self.question = question

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Static(self.question)
            with Horizontal():
                yield Button("Yes, discard", variant="error", id="yes")
                yield Button("No", variant="primary", id="no")

    def on_mount(self) -> None:
        self.query_one("#no", Button).focus()

    @on(Button.Pressed)
    def answer(self, event: Button.Pressed) -> None:
        self.dismiss(event.button.id == "yes")

    def action_cancel(self) -> None:
        self.dismiss(False)


class PathScreen(ModalScreen[Path | None]):
    """Pick a file (open) or type a path (save as), starting in `sessions/`."""

    BINDINGS = [Binding("escape", "cancel", "Cancel")]
    DEFAULT_CSS = """
    PathScreen { align: center middle; }
    PathScreen > Vertical { width: 90%; height: 80%; border: thick $primary; padding: 0 1; }
    PathScreen DirectoryTree { height: 1fr; }
    PathScreen Horizontal { height: auto; }
    """

    def __init__(self, title: str, start: Path, default: str = "") -> None:
        super().__init__()
        self.title_text, self.start, self.default = title, start, default

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Static(f"[b]{self.title_text}[/b]  (type a path or pick a file; escape cancels)")
            yield DirectoryTree(self.start)
            yield Input(value=self.default, placeholder="path/to/session.json", id="path")
            with Horizontal():
                yield Button("OK", variant="primary", id="ok")
                yield Button("Cancel", id="cancel")

    def on_mount(self) -> None:
        self.query_one("#path", Input).focus()

    @on(DirectoryTree.FileSelected)
    def picked(self, event: DirectoryTree.FileSelected) -> None:
        self.query_one("#path", Input).value = str(event.path)

    @on(Input.Submitted, "#path")
    @on(Button.Pressed, "#ok")
    def accept(self) -> None:
        text = self.query_one("#path", Input).value.strip()
        self.dismiss(Path(text) if text else None)

    @on(Button.Pressed, "#cancel")
    def action_cancel(self) -> None:
        self.dismiss(None)


# --------------------------------------------------------------------------
# Command palette
# --------------------------------------------------------------------------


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


class FlaptuiApp(App):
    """flaptui: edit a session, run analyses in the background, read the results."""

    TITLE = "flaptui"
    COMMANDS = App.COMMANDS | {FlaptuiCommands}
    BINDINGS = [
        Binding("f5", "run_modes", "Modes"),
        Binding("f6", "run_stability", "Stability"),
        Binding("f7", "run_plant", "Plant"),
        Binding("f9", "run_robust", "Robust"),
        Binding("f10", "run_simulation", "Simulate", show=False),
        Binding("f8", "cancel", "Cancel"),
        Binding("ctrl+s,f2", "save", "Save"),
        Binding("f3", "save_as", "Save as"),
        Binding("ctrl+o,f4", "open", "Open"),
        Binding("ctrl+n", "new", "New", show=False),
        Binding("f1", "help", "Help"),
        Binding("ctrl+q", "quit", "Quit", priority=True),
    ]
    CSS = """
    #main { height: 1fr; }
    .study-row { height: auto; }
    #study-vary { width: 4fr; }
    #study-workers { width: 1fr; }
    #status-bar { height: 1; background: $panel; }
    #status { width: 1fr; }
    #progress { width: 20; }
    #elapsed { width: 10; }
    .banner { height: auto; padding: 0 1; }
    .banner.-stale { background: $warning 30%; }
    #summary { text-style: bold; padding: 0 1; height: auto; }
    .results-row { height: 1fr; }
    DataTable { height: auto; max-height: 12; }
    PlotextPlot { height: 1fr; min-height: 12; }
    .form { padding: 0 1; }
    """

    def __init__(self, path: Path | str | None = None) -> None:
        super().__init__()
        self.path: Path | None = None
        self.data: dict[str, Any] = {}
        self.dirty = False
        self.cancel_event = threading.Event()
        self.job: str | None = None
        self.job_started = 0.0
        self.problems: dict[str, str] = {}
        self.initial = Path(path) if path else None
        self.robust_history: list[dict] = []  # earlier robust designs, overlaid
        self._recovery_timer = None

    # ---- layout

    @property
    def base(self):
        """The main screen: widgets are found there even while a dialog is open."""
        return self.screen_stack[0]

    def compose(self) -> ComposeResult:
        yield Header()
        with TabbedContent(id="main", initial="parameters"):
            with TabPane("Parameters", id="parameters"):
                yield Static("", id="validity", classes="banner")
                yield TabbedContent(id="forms")
            with TabPane("Modes", id="modes"):
                yield Static(
                    "No modal analysis yet: F5 runs it.", id="modes-banner", classes="banner"
                )
                yield DataTable(id="modes-table", cursor_type="row")
                yield PlotextPlot(id="modes-plot")
            with TabPane("Stability", id="stability"):
                yield Static(
                    "No stability analysis yet: F6 runs it.",
                    id="stability-banner",
                    classes="banner",
                )
                yield Static("", id="summary")
                yield DataTable(id="critical-table", cursor_type="row")
                with TabbedContent(id="stability-plots"):
                    with TabPane("Root locus", id="plot-locus"):
                        yield PlotextPlot(id="locus-plot")
                    with TabPane("Frequency", id="plot-frequency"):
                        yield PlotextPlot(id="frequency-plot")
                    with TabPane("Damping", id="plot-damping"):
                        yield PlotextPlot(id="damping-plot")
                    with TabPane("Mode shape", id="plot-shape"):
                        yield PlotextPlot(id="shape-plot")
            with TabPane("Plant", id="plant"):
                yield Static(
                    "No plant yet: F7 builds it at control.plant_speed with the flaps form.",
                    id="plant-banner",
                    classes="banner",
                )
                yield Static("", id="plant-summary", classes="banner")
                with TabbedContent(id="plant-plots"):
                    with TabPane("Poles", id="plot-poles"):
                        yield PlotextPlot(id="poles-plot")
                    with TabPane("Frequency response", id="plot-response"):
                        yield PlotextPlot(id="response-plot")
            with TabPane("Control", id="control"):
                yield Static(
                    "F9 robust design, F10 simulation; the palette (ctrl+p) has the controller"
                    " map and the flap-layout study.",
                    id="control-help",
                    classes="banner",
                )
                for job in ("robust", "controller", "layout", "simulation"):
                    yield Static("", id=f"{job}-banner", classes="banner")
                with TabbedContent(id="control-plots"):
                    with TabPane("Robustness", id="plot-robust"):
                        yield PlotextPlot(id="robust-plot")
                    with TabPane("Controller", id="plot-controller"):
                        yield PlotextPlot(id="map-plot")
                        yield PlotextPlot(id="entries-plot")
                    with TabPane("Layout", id="plot-layout"):
                        yield PlotextPlot(id="layout-plot")
                    with TabPane("Simulation", id="plot-simulation"):
                        yield PlotextPlot(id="pitch-plot")
                        yield PlotextPlot(id="flaps-plot")
            with TabPane("Study", id="study"):
                yield Static(
                    "Variations, separated by ';' (KEY=V1,V2,... or KEY=a:b:c); the design,"
                    " speeds and target come from the Control form. ctrl+p 'Run design study'"
                    " runs it; enter on a row opens that point as a session.",
                    id="study-help",
                    classes="banner",
                )
                with Horizontal(classes="study-row"):
                    yield Input(
                        value="flaps.count=5,11,19",
                        placeholder="flaps.count=5,11,19; control.gamma_factor=1.1,1.3",
                        id="study-vary",
                    )
                    yield Input(value="2", placeholder="workers", id="study-workers")
                yield Static("", id="study-banner", classes="banner")
                yield DataTable(id="study-table", cursor_type="row")
                yield PlotextPlot(id="study-plot")
        with Horizontal(id="status-bar"):
            yield Static("ready", id="status")
            yield ProgressBar(id="progress", show_eta=False)
            yield Static("", id="elapsed")
        yield Footer()

    async def on_mount(self) -> None:
        path = self.initial or last_session() or bundled_path("great-belt")
        try:
            data, resolved = read_session_data(path)
            validate(data)
        except InputError as exc:
            self.notify(f"{path}: {exc}", severity="error", timeout=15)
            data, resolved = read_session_data(bundled_path("great-belt"))
        await self.load_data(data, resolved)
        self.set_interval(0.25, self.tick)

    async def load_data(self, data: dict, path: Path | None) -> None:
        """Show a session: rebuild the forms, show stored results."""
        self.data = copy.deepcopy(data)
        self.data.setdefault("results", {})
        self.path = path
        self.dirty = False
        forms = self.base.query_one("#forms", TabbedContent)
        await forms.clear_panes()
        specs = field_specs(Session)
        effective = validate(self.data).to_dict()  # defaults filled in for display
        if effective.get("section") is None:
            effective["section"] = {}
        for title, prefix, exclude in FORM_GROUPS:
            keys = [
                k
                for k in specs
                if k.startswith(prefix + ".") and not any(k.startswith(e) for e in exclude)
            ]
            fields = [ParamField(k, specs[k], get_path(effective, k)) for k in keys]
            await forms.add_pane(
                TabPane(title, VerticalScroll(*fields, classes="form"), id=f"form-{title.lower()}")
            )
        self.revalidate()
        self.show_results()
        if path is not None:
            remember_session(path)
            recovery = self.recovery_path()
            if recovery.exists() and recovery.stat().st_mtime > path.stat().st_mtime:
                self.notify(
                    f"A newer recovery copy of this session exists: {recovery}",
                    severity="warning",
                    timeout=15,
                )

    # ---- editing and validation

    @on(Input.Changed)
    @on(Select.Changed)
    @on(Checkbox.Changed)
    def edited(self, event: Input.Changed | Select.Changed | Checkbox.Changed) -> None:
        field = next((a for a in event.control.ancestors if isinstance(a, ParamField)), None)
        if field is None:
            return
        raw = event.value
        value = (
            field.spec.parse_text(raw)
            if isinstance(raw, str)
            and field.spec.kind
            not in (
                "choice",
                "str",
            )
            else raw
        )
        if field.spec.kind == "str" and field.spec.nullable and not str(raw).strip():
            value = None
        shown = list(field.value) if isinstance(field.value, tuple) else field.value
        if value == shown:
            return  # the editor announcing its own initial value, not an edit
        field.value = value
        if field.key.startswith("section.") and not isinstance(self.data.get("section"), dict):
            self.data["section"] = {}
        set_path(self.data, field.key, value)
        self.dirty = True
        self.revalidate()
        self.show_results()
        self.schedule_recovery()

    def revalidate(self) -> Session | None:
        """Validate the whole session and mark every field with its problem."""
        try:
            session = validate(self.data)
            if self.path is not None:
                set_origin(session, self.path.parent)
            self.problems = {}
        except InputError as exc:
            session = None
            self.problems = {p.path: p.message for p in exc.problems}
        for field in self.base.query(ParamField):
            field.show_error(self.problems.get(field.key, ""))
        banner = self.base.query_one("#validity", Static)
        if self.problems:
            listed = "; ".join(f"{k}: {m}" for k, m in list(self.problems.items())[:3])
            banner.update(f"{len(self.problems)} invalid field(s), analyses blocked: {listed}")
            banner.add_class("-stale")
        else:
            banner.update("All parameters valid.")
            banner.remove_class("-stale")
        self.update_title()
        return session

    def update_title(self) -> None:
        name = self.data.get("name", "untitled")
        self.title = f"flaptui - {name}{' *' if self.dirty else ''}"
        self.sub_title = str(self.path) if self.path else "not saved yet"

    # ---- recovery copy while editing

    def recovery_path(self) -> Path:
        stem = str((self.path or Path("untitled.json")).resolve()).strip("/").replace("/", "_")
        return recovery_folder() / f"{stem}.json"

    def schedule_recovery(self) -> None:
        if self._recovery_timer is not None:
            self._recovery_timer.stop()
        self._recovery_timer = self.set_timer(1.0, self.write_recovery)

    def write_recovery(self) -> None:
        target = self.recovery_path()
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(target, json.dumps(self.data, indent=2) + "\n")
        except (OSError, InputError, TypeError, ValueError) as exc:
            self.notify(f"could not write the recovery copy: {exc}", severity="warning")

    # ---- analyses

    def action_run_modes(self) -> None:
        self.start("modes")

    def action_run_stability(self) -> None:
        self.start("stability")

    def action_run_plant(self) -> None:
        self.start("plant")

    def action_run_robust(self) -> None:
        self.start("robust")

    def action_run_controller(self) -> None:
        self.start("controller")

    def action_run_layout(self) -> None:
        self.start("layout")

    def action_run_simulation(self) -> None:
        self.start("simulation")

    def action_run_study(self) -> None:
        self.start("study")

    def study_request(self) -> StudyRequest:
        """The Study tab's variations and workers; every setting else from the session.

        The same request as ``flaptui study SESSION --vary ...``: design,
        design speeds and target come from each point's own session.
        """
        text = self.base.query_one("#study-vary", Input).value
        varies = tuple(v.strip() for v in text.split(";") if v.strip())
        workers = self.base.query_one("#study-workers", Input).value.strip()
        return StudyRequest(
            varies=varies,
            out_path=str(self.study_file()),
            workers=workers or None,
            threads=True,
        )

    def study_file(self) -> Path:
        from core.study import default_results_path

        return default_results_path(self.path or Path("untitled.json"))

    def action_open_study_point(self) -> None:
        table = self.base.query_one("#study-table", DataTable)
        self.open_study_point(table.cursor_row)

    @on(DataTable.RowSelected, "#study-table")
    def study_row_selected(self, event: DataTable.RowSelected) -> None:
        self.open_study_point(event.cursor_row)

    def open_study_point(self, row: int) -> None:
        from core.study import expand_grid

        varies = self.study_request().varies
        try:
            points = expand_grid(self.data, varies)
        except InputError as exc:
            self.notify(f"Cannot read the variations: {exc}", severity="error")
            return
        if not 0 <= row < len(points):
            return
        point = points[row]
        data = copy.deepcopy(point.data)
        label = ", ".join(f"{k}={v}" for k, v in point.params.items())
        data["name"] = f"{data.get('name', 'session')} ({label})"
        data["results"] = {}

        async def load() -> None:
            await self.load_data(data, None)
            self.dirty = True
            self.update_title()
            self.notify(f"Opened study point {row + 1} ({label}) as a new, unsaved session")

        self.confirm_discard(lambda: self.run_worker(load()))

    def start(self, job: str) -> None:
        session = self.revalidate()
        if session is None:
            first = next(iter(self.problems.items()))
            self.notify(
                f"Cannot run the {JOBS[job]}: {len(self.problems)} invalid field(s), "
                f"first {first[0]}: {first[1]}",
                severity="error",
            )
            return
        if self.job is not None:
            self.notify(f"The {JOBS[self.job]} is still running (F8 cancels it).")
            return
        self.job = job
        self.job_started = time.monotonic()
        self.cancel_event = threading.Event()
        self.base.query_one("#progress", ProgressBar).update(total=None, progress=0)
        self.set_status(f"running the {JOBS[job]}...")
        self.run_job(job, session, self.cancel_event)

    @work(thread=True, exclusive=True, exit_on_error=False, group="analysis")
    def run_job(self, job: str, session: Session, cancel: threading.Event) -> None:
        def progress(done: int, total: int, text: str) -> None:
            self.post_message(JobProgress(job, done, total, text))

        started = time.monotonic()
        request: Request | None = None
        try:
            if job == "study":
                request = self.call_from_thread(self.study_request)
                progress = self.study_progress(session, request, progress)
            result = run_job(job, session, request, progress=progress, cancel=cancel)
            if getattr(result, "cancelled", False):
                raise Cancelled("study cancelled")
        except Cancelled:
            self.post_message(JobFailed(job, "cancelled", cancelled=True))
            return
        except (InputError, NumericalError) as exc:
            self.post_message(JobFailed(job, str(exc)))
            return
        except Exception as exc:
            self.post_message(JobFailed(job, f"{type(exc).__name__}: {exc}"))
            return
        record = result_record(session, job, result.to_dict(), time.monotonic() - started)
        self.post_message(JobDone(job, record))

    def study_progress(self, session: Session, request: StudyRequest, progress):
        """Progress that also shows the finished points in the table as they arrive."""
        from core.study import load_study

        base = session.to_dict()

        def study_progress(done: int, total: int, text: str) -> None:
            progress(done, total, text)
            try:
                partial = load_study(base, request.varies, {}, out_path=request.out_path)
            except (InputError, OSError):
                return
            self.post_message(StudyUpdate(partial.to_dict()))

        return study_progress

    def action_cancel(self) -> None:
        if self.job is None:
            self.notify("Nothing is running.")
            return
        self.cancel_event.set()
        self.set_status(f"cancelling the {JOBS[self.job]}...")

    @on(JobProgress)
    def job_progress(self, message: JobProgress) -> None:
        self.base.query_one("#progress", ProgressBar).update(
            total=message.total, progress=message.done
        )
        self.set_status(f"{JOBS[message.job]}: {message.text}")

    @on(JobDone)
    def job_done(self, message: JobDone) -> None:
        self.job = None
        previous = (self.data.get("results") or {}).get("robust")
        if message.job == "robust" and isinstance(previous, dict) and "data" in previous:
            self.robust_history = [*self.robust_history, previous["data"]][-3:]
        self.data.setdefault("results", {})[message.job] = message.record
        self.dirty = True
        self.update_title()
        self.show_results()
        self.base.query_one("#progress", ProgressBar).update(total=1, progress=1)
        text = f"{JOBS[message.job]} done in {message.record['seconds']:.1f} s"
        if message.job == "stability":
            critical = message.result["critical"]
            words = ", ".join(plots.critical_words(c) for c in critical) or "no crossing"
            text += f": {words}"
            self.base.query_one("#main", TabbedContent).active = "stability"
        elif message.job == "study":
            self.base.query_one("#main", TabbedContent).active = "study"
        elif message.job in CONTROL_JOBS:
            self.base.query_one("#main", TabbedContent).active = "control"
            self.base.query_one("#control-plots", TabbedContent).active = f"plot-{message.job}"
        else:
            self.base.query_one("#main", TabbedContent).active = message.job
        self.set_status(text)
        self.schedule_recovery()

    @on(StudyUpdate)
    def study_update(self, message: StudyUpdate) -> None:
        self.show_study(message.data)

    @on(JobFailed)
    def job_failed(self, message: JobFailed) -> None:
        self.job = None
        self.base.query_one("#progress", ProgressBar).update(total=1, progress=0)
        if message.cancelled:
            self.set_status(f"{JOBS[message.job]} cancelled; previous results kept")
            self.notify(f"The {JOBS[message.job]} was cancelled.")
        else:
            self.set_status(f"{JOBS[message.job]} failed: {message.error}")
            self.notify(
                f"The {JOBS[message.job]} failed: {message.error}", severity="error", timeout=15
            )

    def set_status(self, text: str) -> None:
        self.base.query_one("#status", Static).update(text)

    def tick(self) -> None:
        try:
            elapsed = self.base.query_one("#elapsed", Static)
        except NoMatches:  # the app is shutting down
            return
        elapsed.update(f"{time.monotonic() - self.job_started:6.1f} s" if self.job else "")

    # ---- results

    def current_fingerprint(self) -> str | None:
        if self.problems:
            return None
        try:
            return fingerprint(validate(self.data))
        except InputError:
            return None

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
        if isinstance(results.get("modes"), dict) and "data" in results["modes"]:
            self.show_modes(results["modes"]["data"])
        if isinstance(results.get("stability"), dict) and "data" in results["stability"]:
            self.show_stability(results["stability"]["data"])
        if isinstance(results.get("plant"), dict) and "data" in results["plant"]:
            self.show_plant(results["plant"]["data"])
        for job, show in (
            ("study", self.show_study),
            ("robust", self.show_robust),
            ("controller", self.show_controller),
            ("layout", self.show_layout),
            ("simulation", self.show_simulation),
        ):
            if isinstance(results.get(job), dict) and "data" in results[job]:
                show(results[job]["data"])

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

    @on(DataTable.RowHighlighted, "#modes-table")
    def mode_picked(self, event: DataTable.RowHighlighted) -> None:
        stored = (self.data.get("results") or {}).get("modes")
        if isinstance(stored, dict) and "data" in stored:
            self.draw_mode(stored["data"], event.cursor_row)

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

    @on(DataTable.RowHighlighted, "#critical-table")
    def crossing_picked(self, event: DataTable.RowHighlighted) -> None:
        stored = (self.data.get("results") or {}).get("stability")
        if isinstance(stored, dict) and "data" in stored:
            self.draw_crossing(stored["data"], event.cursor_row)

    # ---- sessions

    def sessions_folder(self) -> Path:
        local = Path("sessions")
        return local if local.is_dir() else bundled_folder()

    def action_save(self) -> None:
        if self.path is None or self.path.parent == bundled_folder():
            self.action_save_as()
            return
        self.save_to(self.path)

    def save_to(self, path: Path) -> bool:
        try:
            session = validate(self.data)
        except InputError as exc:
            self.notify(
                f"Not saved: the session has invalid fields:\n{exc}", severity="error", timeout=15
            )
            return False
        try:
            save_session(session, path)
        except (OSError, InputError) as exc:
            self.notify(f"Not saved: {exc}", severity="error", timeout=15)
            return False
        self.path = path
        self.dirty = False
        self.recovery_path().unlink(missing_ok=True)
        remember_session(path)
        self.update_title()
        self.notify(f"Saved {path}")
        return True

    def action_save_as(self) -> None:
        name = str(self.data.get("name", "session")).lower().replace(" ", "-")
        default = str(self.sessions_folder() / f"{name}.json")

        def chosen(path: Path | None) -> None:
            if path is None:
                return
            if path.exists() and path != self.path:

                def overwrite(ok: bool | None) -> None:
                    if ok:
                        self.save_to(path)

                self.push_screen(ConfirmScreen(f"{path} exists. Overwrite it?"), overwrite)
                return
            self.save_to(path)

        self.push_screen(PathScreen("Save session as", self.sessions_folder(), default), chosen)

    def confirm_discard(self, then) -> None:
        """Run `then()` now, or after the user agrees to lose unsaved changes."""
        if not self.dirty:
            then()
            return

        def answered(ok: bool | None) -> None:
            if ok:
                then()

        self.push_screen(ConfirmScreen("The session has unsaved changes. Discard them?"), answered)

    def action_open(self) -> None:
        def chosen(path: Path | None) -> None:
            if path is not None:
                self.confirm_discard(lambda: self.run_worker(self.open_path(path)))

        self.push_screen(PathScreen("Open session", self.sessions_folder()), chosen)

    async def open_path(self, path: Path) -> None:
        try:
            data, resolved = read_session_data(path)
            validate(data)
        except InputError as exc:
            self.notify(f"Cannot open {path}:\n{exc}", severity="error", timeout=20)
            return
        await self.load_data(data, resolved)
        self.notify(f"Opened {resolved}")

    def action_new(self) -> None:
        async def fresh() -> None:
            data, _ = read_session_data(bundled_path("great-belt"))
            data["name"] = "untitled"
            data["results"] = {}
            await self.load_data(data, None)
            self.dirty = True
            self.update_title()

        self.confirm_discard(lambda: self.run_worker(fresh()))

    def action_help(self) -> None:
        self.push_screen(HelpScreen())

    async def action_quit(self) -> None:
        self.confirm_discard(self.exit)
