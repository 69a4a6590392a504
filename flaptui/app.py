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
import dataclasses
import json
import threading
import time
import uuid
from pathlib import Path
from typing import Any

from textual import on, work
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.command import DiscoveryHit, Hit, Hits, Provider
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.css.query import NoMatches
from textual.message import Message
from textual.widgets import (
    Checkbox,
    DataTable,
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
    clean_results,
    field_specs,
    get_path,
    read_session_data,
    resolve_session_path,
    save_session,
    set_origin,
    set_path,
    validate,
    write_atomic,
)
from flaptui import plots
from flaptui.files import (
    FileStamp,
    full_path,
    is_recovery_copy,
    keep_copy,
    last_session,
    recovery_path,
    remember_session,
    same_file,
    target_problem,
    untitled_copies,
    write_kept,
)
from flaptui.screens import ChoiceScreen, ConfirmScreen, HelpScreen, PathScreen, plain
from flaptui.views import CONTROL_JOBS, EMPTY_TEXT, JOBS, ResultViews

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

#: Function keys of the jobs that have one (shown in the palette).
KEYS = {
    "modes": " (F5)",
    "stability": " (F6)",
    "plant": " (F7)",
    "robust": " (F9)",
    "simulation": " (F10)",
}

# --------------------------------------------------------------------------
# Messages from the workers
# --------------------------------------------------------------------------


class JobMessage(Message):
    """A message of a job's worker; `generation` is the session it ran for."""

    generation = 0


class JobProgress(JobMessage):
    def __init__(self, job: str, done: int, total: int, text: str) -> None:
        super().__init__()
        self.job, self.done, self.total, self.text = job, done, total, text


class JobDone(JobMessage):
    def __init__(self, job: str, record: dict) -> None:
        super().__init__()
        self.job, self.record = job, record
        self.result = record["data"]


class StudyUpdate(JobMessage):
    def __init__(self, data: dict) -> None:
        super().__init__()
        self.data = data


class JobFailed(JobMessage):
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


def display_values(data: dict[str, Any]) -> dict[str, Any]:
    """The values the forms show: defaults filled in, invalid values as they are.

    Invalid data (a restored recovery copy with a half-typed value) is shown
    too: the invalid keys keep their raw values and are marked by `revalidate`.
    """
    try:
        return validate(data).to_dict()
    except InputError as exc:
        bad = [p.path for p in exc.problems if p.path]
    trimmed = copy.deepcopy(data)
    for key in bad:
        *parents, leaf = key.split(".")
        node = get_path(trimmed, ".".join(parents)) if parents else trimmed
        if isinstance(node, dict):
            node.pop(leaf, None)
    try:
        shown = validate(trimmed).to_dict()
    except InputError:
        shown = copy.deepcopy(data)
    missing = object()
    for key in bad:
        value = get_path(data, key, missing)
        if value is not missing:
            set_path(shown, key, value)
    return shown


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


class FlaptuiApp(ResultViews, App):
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
        self.instance = uuid.uuid4().hex[:12]  # names this app's untitled recovery copy
        self.generation = 0  # counts the sessions loaded; a job's messages carry its own
        self.stamp: FileStamp | None = None  # the open file as last read or written
        self.recovery_held = False  # a recovery copy waits for the user's choice

    # ---- layout

    @property
    def base(self):
        """The main screen: widgets are found there even while a dialog is open."""
        return self.screen_stack[0]

    def banner(self, widget_id: str, classes: str = "banner") -> Static:
        return Static(EMPTY_TEXT[widget_id], id=widget_id[1:], classes=classes, markup=False)

    def compose(self) -> ComposeResult:
        yield Header()
        with TabbedContent(id="main", initial="parameters"):
            with TabPane("Parameters", id="parameters"):
                yield Static("", id="validity", classes="banner", markup=False)
                yield TabbedContent(id="forms")
            with TabPane("Modes", id="modes"):
                yield self.banner("#modes-banner")
                yield DataTable(id="modes-table", cursor_type="row")
                yield PlotextPlot(id="modes-plot")
            with TabPane("Stability", id="stability"):
                yield self.banner("#stability-banner")
                yield self.banner("#summary", classes="")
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
                yield self.banner("#plant-banner")
                yield self.banner("#plant-summary")
                with TabbedContent(id="plant-plots"):
                    with TabPane("Poles", id="plot-poles"):
                        yield PlotextPlot(id="poles-plot")
                    with TabPane("Frequency response", id="plot-response"):
                        yield PlotextPlot(id="response-plot")
            with TabPane("Control", id="control"):
                yield self.banner("#control-help")
                for job in CONTROL_JOBS:
                    yield self.banner(f"#{job}-banner")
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
                yield self.banner("#study-banner")
                yield DataTable(id="study-table", cursor_type="row")
                yield PlotextPlot(id="study-plot")
        with Horizontal(id="status-bar"):
            yield Static("ready", id="status", markup=False)
            yield ProgressBar(id="progress", show_eta=False)
            yield Static("", id="elapsed")
        yield Footer()

    def notify(self, message: str, *, markup: bool = False, **options: Any) -> None:
        """A notification; its text (paths, names, messages) is shown as it is."""
        super().notify(plain(message), markup=markup, **options)

    async def on_mount(self) -> None:
        path = self.initial or last_session()
        if path is None or not await self.open_file(path, quiet=True):
            # The bundled Great Belt opens as a template, never as a file to save
            # over: it may be the package's own copy (or the repository's).
            await self.open_template()
        self.set_interval(0.25, self.tick)
        others = untitled_copies(self.recovery_path())
        if others:
            self.notify(
                f"{len(others)} recovery cop{'y' if len(others) == 1 else 'ies'} of untitled "
                f"sessions from earlier runs: {others[0].parent} (ctrl+o opens one as a new "
                "session).",
                timeout=10,
            )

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
        effective = display_values(self.data)  # defaults filled in for display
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
        name = plain(self.data.get("name", "untitled"))
        self.title = f"flaptui - {name}{' *' if self.dirty else ''}"
        self.sub_title = plain(self.path) if self.path else "not saved yet"

    # ---- recovery copy while editing

    def recovery_path(self) -> Path:
        return recovery_path(self.path, self.instance)

    def schedule_recovery(self) -> None:
        if self._recovery_timer is not None:
            self._recovery_timer.stop()
        self._recovery_timer = self.set_timer(1.0, self.write_recovery)

    def write_recovery(self) -> None:
        """Write the recovery copy, unless one from before waits for the user's choice."""
        if self.recovery_held:
            return
        target = self.recovery_path()
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(target, json.dumps(self.data, indent=2) + "\n")
        except Exception as exc:
            self.notify(f"could not write the recovery copy: {exc}", severity="warning")

    def drop_recovery(self, target: Path | None = None) -> None:
        """Remove a recovery copy whose content is saved or was discarded by the user."""
        if self._recovery_timer is not None:
            self._recovery_timer.stop()
        try:
            (target or self.recovery_path()).unlink(missing_ok=True)
        except OSError as exc:
            self.notify(f"could not remove the recovery copy: {exc}", severity="warning")

    def offer_recovery(self, recovery: Path, on_disk: dict) -> None:
        """Ask what to do with a recovery copy newer than the file just opened.

        Until the user answers, the copy is never written (`recovery_held`).
        Restore loads it as an unsaved session, Discard deletes it, Keep both
        (also escape) renames it to a kept name and leaves the file's session open.
        """
        try:
            recovered = json.loads(recovery.read_text(encoding="utf-8"))
            if not isinstance(recovered, dict):
                raise ValueError("not a JSON object")
        except Exception as exc:  # unreadable, not JSON, nested too deep: keep it as it is
            self.keep_recovery(recovery, f"it cannot be read ({exc})")
            return
        if recovered == on_disk:  # nothing in it that the file lacks
            self.recovery_held = False
            self.drop_recovery(recovery)
            return
        when = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(recovery.stat().st_mtime))
        generation = self.generation

        async def chosen(answer: str | None) -> None:
            if generation != self.generation:
                return  # another session was opened meanwhile (cannot happen under a dialog)
            if answer == "restore":
                try:
                    await self.load_data(recovered, self.path, stamp=self.stamp, dirty=True)
                except Exception as exc:
                    self.recovery_held = True  # (load_data may have lifted it)
                    self.keep_recovery(recovery, f"it cannot be restored ({exc!r})")
                    return
                self.notify(f"Restored the recovery copy of {when}; not saved yet.")
            elif answer == "discard":
                self.recovery_held = False
                self.drop_recovery(recovery)
                self.notify("Recovery copy discarded.")
            else:
                self.keep_recovery(recovery, "you chose to keep both")

        self.push_screen(
            ChoiceScreen(
                f"A recovery copy of this session ({when}) is newer than the file "
                f"{self.path}: it holds unsaved edits.\n\nRestore: open the recovery copy "
                "(unsaved). Discard: delete it. Keep both: open the file and keep the copy "
                "under its own name.",
                [
                    ("restore", "Restore", "primary"),
                    ("discard", "Discard", "error"),
                    ("keep", "Keep both", "default"),
                ],
                escape="keep",
                focus="restore",
            ),
            chosen,
        )

    def keep_recovery(self, recovery: Path, why: str) -> None:
        """Rename a recovery copy out of the way; recovery stays held if that fails."""
        try:
            kept = keep_copy(recovery)
        except OSError as exc:
            self.recovery_held = True
            self.notify(
                f"The recovery copy {recovery} could not be renamed ({exc}); no recovery "
                "copy is written for this session, so it stays as it is.",
                severity="error",
                timeout=20,
            )
            return
        self.recovery_held = False
        self.notify(
            f"The recovery copy is kept as {kept} ({why}); ctrl+o opens it as a new session.",
            timeout=15,
        )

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
            await self.load_data(data, None, dirty=True)
            self.notify(f"Opened study point {row + 1} ({label}) as a new, unsaved session")

        self.confirm_discard(lambda: self.run_worker(load()))

    def start(self, job: str, study_mode: str | None = None) -> None:
        """Run a job on the valid session; a study over finished records asks first.

        `study_mode` is the answer to that question: ``"resume"`` keeps the
        records of the results file, ``"overwrite"`` starts afresh (the
        engine keeps the old file as a dated backup).
        """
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
        request: Request | None = None
        if job == "study":
            request = self.study_request()
            if study_mode is None and self.ask_study_mode(request):
                return
            if study_mode in ("resume", "overwrite"):
                request = dataclasses.replace(request, **{study_mode: True})
        self.job = job
        self.job_started = time.monotonic()
        self.cancel_event = threading.Event()
        self.base.query_one("#progress", ProgressBar).update(total=None, progress=0)
        self.set_status(f"running the {JOBS[job]}...")
        self.run_job(job, session, request, self.cancel_event, self.generation)

    def ask_study_mode(self, request: StudyRequest) -> bool:
        """Ask Resume / Overwrite / Cancel when the results file holds records (True: asked)."""
        from core.study import read_records

        path = Path(str(request.out_path))
        try:
            if not path.exists() or not path.read_bytes().strip():
                return False
            records = read_records(path)
        except OSError as exc:
            self.notify(f"Cannot read the results file {path}: {exc}", severity="error")
            return True
        done = sum(1 for r in records if r.get("status") == "ok")
        generation = self.generation

        def chosen(answer: str | None) -> None:
            if answer in ("resume", "overwrite") and generation == self.generation:
                self.start("study", study_mode=answer)

        self.push_screen(
            ChoiceScreen(
                f"The results file {path} already holds {len(records)} record(s), {done} ok"
                f"{'' if records else ' (it is not empty: it may be another file)'}."
                "\n\nResume: keep them and run only the missing points. Overwrite: start "
                "afresh (the old file is kept as a dated backup). Cancel: run nothing.",
                [
                    ("resume", "Resume", "primary"),
                    ("overwrite", "Overwrite", "warning"),
                    ("cancel", "Cancel", "default"),
                ],
                escape="cancel",
                focus="resume",
            ),
            chosen,
        )
        return True

    @work(thread=True, exclusive=True, exit_on_error=False, group="analysis")
    def run_job(
        self,
        job: str,
        session: Session,
        request: Request | None,
        cancel: threading.Event,
        generation: int,
    ) -> None:
        def post(message: JobMessage) -> None:
            message.generation = generation
            self.post_message(message)

        def progress(done: int, total: int, text: str) -> None:
            post(JobProgress(job, done, total, text))

        started = time.monotonic()
        try:
            if isinstance(request, StudyRequest):
                progress = self.study_progress(session, request, progress, post)
            result = run_job(job, session, request, progress=progress, cancel=cancel)
            if getattr(result, "cancelled", False):
                raise Cancelled("study cancelled")
            record = result_record(session, job, result.to_dict(), time.monotonic() - started)
        except Cancelled:
            post(JobFailed(job, "cancelled", cancelled=True))
            return
        except (InputError, NumericalError) as exc:
            post(JobFailed(job, str(exc)))
            return
        except Exception as exc:
            post(JobFailed(job, f"{type(exc).__name__}: {exc}"))
            return
        post(JobDone(job, record))

    def study_progress(self, session: Session, request: StudyRequest, progress, post):
        """Progress that also shows the finished points in the table as they arrive."""
        from core.study import load_study

        base = session.to_dict()

        def study_progress(done: int, total: int, text: str) -> None:
            progress(done, total, text)
            try:
                partial = load_study(base, request.varies, {}, out_path=request.out_path)
            except (InputError, OSError):
                return
            post(StudyUpdate(partial.to_dict()))

        return study_progress

    def action_cancel(self) -> None:
        if self.job is None:
            self.notify("Nothing is running.")
            return
        self.cancel_event.set()
        self.set_status(f"cancelling the {JOBS[self.job]}...")

    def stale(self, message: JobMessage) -> bool:
        """Whether a job's message is of a session no longer open (then it is dropped)."""
        if message.generation == self.generation:
            return False
        if isinstance(message, JobDone | JobFailed):
            self.job = None  # that job has ended; its results belong to no open session
            self.base.query_one("#progress", ProgressBar).update(total=1, progress=0)
        return True

    @on(JobProgress)
    def job_progress(self, message: JobProgress) -> None:
        if self.stale(message):
            return
        self.base.query_one("#progress", ProgressBar).update(
            total=message.total, progress=message.done
        )
        self.set_status(f"{JOBS[message.job]}: {message.text}")

    @on(JobDone)
    def job_done(self, message: JobDone) -> None:
        if self.stale(message):
            return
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
            for note in message.result.get("notes") or ():
                self.notify(str(note), timeout=15)  # e.g. where the overwritten file is kept
        elif message.job in CONTROL_JOBS:
            self.base.query_one("#main", TabbedContent).active = "control"
            self.base.query_one("#control-plots", TabbedContent).active = f"plot-{message.job}"
        else:
            self.base.query_one("#main", TabbedContent).active = message.job
        self.set_status(text)
        self.schedule_recovery()

    @on(StudyUpdate)
    def study_update(self, message: StudyUpdate) -> None:
        if not self.stale(message):
            self.show_study(message.data)

    @on(JobFailed)
    def job_failed(self, message: JobFailed) -> None:
        if self.stale(message):
            return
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
        self.base.query_one("#status", Static).update(plain(text).replace("\n", " "))

    def tick(self) -> None:
        try:
            elapsed = self.base.query_one("#elapsed", Static)
        except NoMatches:  # the app is shutting down
            return
        elapsed.update(f"{time.monotonic() - self.job_started:6.1f} s" if self.job else "")

    # ---- results (the views are `ResultViews`)

    @on(DataTable.RowHighlighted, "#modes-table")
    def mode_picked(self, event: DataTable.RowHighlighted) -> None:
        stored = (self.data.get("results") or {}).get("modes")
        if isinstance(stored, dict) and "data" in stored:
            self.draw_mode(stored["data"], event.cursor_row)

    @on(DataTable.RowHighlighted, "#critical-table")
    def crossing_picked(self, event: DataTable.RowHighlighted) -> None:
        stored = (self.data.get("results") or {}).get("stability")
        if isinstance(stored, dict) and "data" in stored:
            self.draw_crossing(stored["data"], event.cursor_row)

    # ---- sessions

    def sessions_folder(self) -> Path:
        local = Path("sessions")
        return local if local.is_dir() else bundled_folder()

    def other_inputs(self) -> dict[str, Path]:
        """The files the open session reads besides itself, by what they are."""
        inputs = {"the study results file": self.study_file()}
        table = get_path(self.data, "aero.derivatives_table")
        if isinstance(table, str) and table.strip():
            folder = self.path.parent if self.path is not None else Path.cwd()
            inputs["the derivatives table (aero.derivatives_table)"] = folder / table
        return inputs

    def is_open_file(self, path: Path) -> bool:
        return self.path is not None and same_file(path, self.path)

    def action_save(self) -> None:
        if self.path is None or full_path(self.path).parent == full_path(bundled_folder()):
            self.action_save_as()
            return
        self.save_to(self.path)

    def save_to(self, path: Path, *, overwrite: bool = False) -> bool:
        """Write the session to `path`; on any failure say why and keep the edits.

        Over the open file that another program changed since it was read or
        written, nothing is written unless `overwrite`: the user is asked.
        """
        problem = target_problem(path, self.other_inputs())
        if problem:
            self.notify(f"Not saved: {problem}", severity="error", timeout=15)
            return False
        try:
            session = validate(self.data)
        except InputError as exc:
            self.notify(
                f"Not saved: the session has invalid fields:\n{exc}", severity="error", timeout=15
            )
            return False
        if not overwrite and self.stamp is not None and self.is_open_file(path):
            now = self.stamp.changed(path)
            if now is not None:
                self.ask_conflict(path, now)
                return False
        try:
            save_session(session, path)
        except Exception as exc:
            reason = str(exc) if isinstance(exc, OSError | InputError) else f"{exc!r}"
            self.notify(
                f"Not saved to {path}: {reason}\nYour changes are kept in the app.",
                severity="error",
                timeout=20,
            )
            return False
        written = self.recovery_path()
        self.path, self.dirty = path, False
        try:
            self.stamp = FileStamp.of(path)
        except OSError:
            self.stamp = None
        self.drop_recovery(written)
        other = self.recovery_path()  # the file saved over may have had a copy of its own
        if other != written and other.exists():
            self.keep_recovery(other, "it was the recovery copy of the file saved over")
        remember_session(path)
        self.update_title()
        self.notify(f"Saved {path}")
        return True

    def ask_conflict(self, path: Path, now: FileStamp) -> None:
        """The open file changed on disk: Overwrite / Save as / Reload (escape: nothing)."""
        when = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(now.mtime_ns / 1e9))

        async def chosen(answer: str | None) -> None:
            if answer == "overwrite":
                self.save_to(path, overwrite=True)
            elif answer == "save-as":
                self.action_save_as()
            elif answer == "reload":
                await self.reload(path)

        self.push_screen(
            ChoiceScreen(
                f"{path} was changed by another program ({when}) since this session read or "
                "wrote it. Nothing is saved yet.\n\nOverwrite: replace that version with "
                "yours. Save as: write yours to another file. Reload: open that version (yours "
                "is kept as a recovery copy).",
                [
                    ("overwrite", "Overwrite", "error"),
                    ("save-as", "Save as", "primary"),
                    ("reload", "Reload", "warning"),
                    ("cancel", "Cancel", "default"),
                ],
                escape="cancel",
                focus="save-as",
            ),
            chosen,
        )

    async def reload(self, path: Path) -> None:
        """Open `path` again; the edits in memory go to a kept recovery copy first."""
        try:
            kept = write_kept(self.recovery_path(), json.dumps(self.data, indent=2) + "\n")
        except Exception as exc:
            self.notify(f"Not reloaded: your changes could not be kept ({exc}).", severity="error")
            return
        self.drop_recovery()
        if await self.open_file(path):
            self.notify(f"Your changes are kept in {kept} (ctrl+o opens it).", timeout=15)

    def action_save_as(self) -> None:
        name = str(self.data.get("name", "session")).lower().replace(" ", "-")
        default = str(self.sessions_folder() / f"{name}.json")

        def chosen(path: Path | None) -> None:
            if path is None:
                return
            problem = target_problem(path, self.other_inputs())
            if problem:
                self.notify(f"Not saved: {problem}", severity="error", timeout=15)
                return
            if path.exists() and not self.is_open_file(path):

                def overwrite(ok: bool | None) -> None:
                    if ok:
                        self.save_to(path)

                self.push_screen(
                    ConfirmScreen(f"{path} exists. Overwrite it?", yes="Overwrite"), overwrite
                )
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
                if not self.recovery_held:
                    self.drop_recovery()  # the user discarded what it holds
                then()

        self.push_screen(ConfirmScreen("The session has unsaved changes. Discard them?"), answered)

    def action_open(self) -> None:
        def chosen(path: Path | None) -> None:
            if path is not None:
                self.confirm_discard(lambda: self.run_worker(self.open_file(path)))

        self.push_screen(PathScreen("Open session", self.sessions_folder()), chosen)

    async def open_path(self, path: Path) -> bool:
        return await self.open_file(path)

    async def open_file(self, path: Path, *, quiet: bool = False) -> bool:
        """Open a session file; nothing changes when it cannot be read (False).

        A recovery copy newer than the file is offered (`offer_recovery`);
        a recovery copy opened itself becomes a new, unsaved session.
        """
        try:
            # stamped before it is read: a change in between is seen as one at save time
            source = resolve_session_path(path)
            stamp = FileStamp.of(source) if source.is_file() else None
            data, resolved = read_session_data(source)
            checked, _ = clean_results(copy.deepcopy(data))
            validate(checked)
        except InputError as exc:
            self.notify(f"Cannot open {path}:\n{exc}", severity="error", timeout=20)
            return False
        except Exception as exc:
            self.notify(f"Cannot open {path}: {exc!r}", severity="error", timeout=20)
            return False
        if is_recovery_copy(resolved):
            await self.load_data(data, None, dirty=True)
            self.notify(f"Opened the recovery copy {resolved} as a new, unsaved session.")
            return True
        recovery = recovery_path(resolved, self.instance)
        try:
            newer = stamp is not None and recovery.stat().st_mtime_ns > stamp.mtime_ns
        except OSError:
            newer = False
        await self.load_data(data, resolved, stamp=stamp, held=newer)
        if not quiet:
            self.notify(f"Opened {resolved}")
        if newer:
            self.offer_recovery(recovery, data)
        return True

    async def open_template(self, name: str | None = None, *, dirty: bool = False) -> None:
        """The bundled Great Belt as an untitled session (ctrl+s asks where to save it)."""
        data, _ = read_session_data(bundled_path("great-belt"))
        if name is not None:
            data["name"] = name
        data["results"] = {}
        await self.load_data(data, None, dirty=dirty)

    def action_new(self) -> None:
        self.confirm_discard(lambda: self.run_worker(self.open_template("untitled", dirty=True)))

    def action_help(self) -> None:
        self.push_screen(HelpScreen())

    async def action_quit(self) -> None:
        self.confirm_discard(self.exit)
