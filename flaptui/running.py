"""Running the engine's jobs from the app, and the messages their workers post.

`JobRunning` is the part of `flaptui.app.FlaptuiApp` that starts a job
(`core.jobs.run_job`, as the CLI does), shows its progress, cancels it and
stores its result.  Workers never touch widgets: they post typed messages
(`JobProgress`, `JobDone`, `JobFailed`, `StudyUpdate`) carrying the session
they were started for (`generation`), so a late result of a session no
longer open is dropped.
"""

from __future__ import annotations

import copy
import dataclasses
import threading
import time
from pathlib import Path

from textual import work
from textual.css.query import NoMatches
from textual.message import Message
from textual.widgets import (
    DataTable,
    Input,
    ProgressBar,
    Static,
    TabbedContent,
)

from core.errors import Cancelled, InputError, NumericalError
from core.jobs import Request, StudyRequest, run_job
from core.review import result_record
from core.session import (
    Session,
)
from flaptui import plots
from flaptui.screens import ChoiceScreen, plain
from flaptui.views import CONTROL_JOBS, JOBS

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


class JobRunning:
    """Starting, following and cancelling jobs (mixed into the app)."""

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

    def on_data_table_row_selected(self, event: DataTable.RowSelected) -> None:
        if event.data_table.id == "study-table":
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

    def on_job_progress(self, message: JobProgress) -> None:
        if self.stale(message):
            return
        self.base.query_one("#progress", ProgressBar).update(
            total=message.total, progress=message.done
        )
        self.set_status(f"{JOBS[message.job]}: {message.text}")

    def on_job_done(self, message: JobDone) -> None:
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

    def on_study_update(self, message: StudyUpdate) -> None:
        if not self.stale(message):
            self.show_study(message.data)

    def on_job_failed(self, message: JobFailed) -> None:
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
