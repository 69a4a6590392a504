"""Jobs run in a worker process: the app stays live, F8 stops any job within 1 s (issue 12).

Real jobs are run in the worker on settings that take several seconds and
cancelled; fake engines (`fake_jobs`, run in the child like the real one)
hold the interpreter, report progress 10 000 times, or die.  Timings are
printed (``pytest -s``); the assertions keep the issue's limits, with the
margin a loaded 2-core machine needs.
"""

from __future__ import annotations

import asyncio
import json
import os
import time
from pathlib import Path

from textual.widgets import Input, ProgressBar

from core.session import bundled_path
from flaptui import app as app_module
from flaptui import worker
from flaptui.app import FlaptuiApp
from flaptui.running import JobDone, JobFailed, JobPartial, JobProgress, Throttle
from flaptui.screens import HelpScreen

SIZE = (80, 24)


def app_css(paths) -> list[Path] | None:
    """The app's stylesheet paths, absolute (a subclass elsewhere resolves them from its file)."""
    if paths is None:
        return None
    paths = [paths] if isinstance(paths, str | Path) else paths
    return [Path(app_module.__file__).parent / p for p in paths]


class Recording(FlaptuiApp):
    """The app, noting when each job message is handled."""

    CSS_PATH = app_css(getattr(FlaptuiApp, "CSS_PATH", None))

    def __init__(self, path: Path, runner: str | None = None) -> None:
        super().__init__(path)
        if runner is not None:
            self.job_runner = runner
        self.handled: list[tuple[float, object]] = []
        self.partials: list[dict] = []

    def note(self, message) -> None:
        self.handled.append((time.monotonic(), message))

    on_job_progress = on_job_done = on_job_failed = on_job_partial = note

    def show_partial(self, job: str, data: dict) -> None:
        self.partials.append(data)

    def of(self, kind: type) -> list:
        return [m for _, m in self.handled if isinstance(m, kind)]

    def outcome(self):
        ends = [(t, m) for t, m in self.handled if isinstance(m, JobDone | JobFailed)]
        return ends[-1] if ends else (None, None)


def session_file(tmp_path: Path, **keys) -> Path:
    """The Great Belt with `keys` ("bridge.element_length": 20, ...) set."""
    data = json.loads(bundled_path("great-belt").read_text())
    for key, value in keys.items():
        block = data
        *parents, last = key.split(".")
        for parent in parents:
            block = block.setdefault(parent, {})
        block[last] = value
    data["results"] = {}
    path = tmp_path / "gb.json"
    path.write_text(json.dumps(data))
    return path


async def wait_for(predicate, timeout: float, what: str) -> float:
    """Wait until `predicate()`; the time it took (s)."""
    started = time.monotonic()
    while not predicate():
        if time.monotonic() - started > timeout:
            raise AssertionError(f"no {what} within {timeout} s")
        await asyncio.sleep(0.005)
    return time.monotonic() - started


async def running(app, seconds: float = 0.5) -> None:
    """Wait until the job's child process has run for `seconds`."""

    def started() -> bool:
        assert app.outcome()[1] is None, app.outcome()[1].__dict__  # ended before it ran
        handle = app.job_handle
        at = getattr(handle, "started_at", None)
        return at is not None and time.monotonic() - at >= seconds

    await wait_for(started, 30, "job process")


async def cancel_time(app, pilot) -> float:
    """Press F8 on the running job; seconds until its JobFailed(cancelled) is handled."""
    pressed = time.monotonic()
    await pilot.press("f8")
    await wait_for(lambda: app.outcome()[1] is not None, 10, "outcome")
    at, message = app.outcome()
    assert isinstance(message, JobFailed) and message.cancelled, message
    assert app.job is None and "cancelled" in str(app.query_one("#status").render())
    return at - pressed


# ---- (a) F8 stops every job within 1 s, on the real engine in the worker

#: Settings that make each job take several seconds (the Great Belt's own otherwise).
SLOW = {"bridge.element_length": 5.0, "analysis.mode_count": 200, "control.design": "fe"}
JOBS = [
    "modes",
    "stability",
    "plant",
    "robust",
    "controller",
    "layout",
    "simulation",
    "margins",
    "faults",
    "study",
]


async def test_f8_stops_every_real_job_within_a_second(tmp_path):
    app = Recording(session_file(tmp_path, **SLOW))
    measured = {}
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        app.query_one("#study-workers", Input).value = "1"
        for job in JOBS:
            app.handled.clear()
            app.start(job)
            await running(app, 0.5)
            assert app.job == job and app.outcome()[1] is None, f"{job} ended too soon"
            measured[job] = await cancel_time(app, pilot)
    print("cancel times (s):", {k: round(v, 3) for k, v in measured.items()})
    assert all(t < 1.0 for t in measured.values()), measured


# ---- (b) a key is answered within 0.2 s while a Python-heavy job runs


async def f1_response(app, pilot) -> tuple[float, float]:
    """Seconds from pressing F1 to the help screen on the stack, and to it laid out."""
    pressed = time.monotonic()
    press = asyncio.create_task(pilot.press("f1"))  # returns once the screen is drawn
    answered = await wait_for(lambda: isinstance(app.screen, HelpScreen), 5, "help screen")
    help_screen = app.screen
    await wait_for(lambda: any(w.size.area for w in help_screen.children), 5, "help laid out")
    drawn = time.monotonic() - pressed
    await press
    await pilot.press("escape")
    await wait_for(lambda: not isinstance(app.screen, HelpScreen), 5, "help closed")
    return answered, drawn


async def test_f1_answers_within_a_fifth_of_a_second_while_a_job_runs(tmp_path):
    """Also (e): while idle the bar stands still and the elapsed counter's timer is off."""
    app = Recording(session_file(tmp_path))
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        bar = app.query_one("#progress", ProgressBar)
        assert bar.total is not None and app.elapsed_timer is None  # no bouncing bar
        # A fake that hogs the interpreter, then the real layout study.
        for runner in ("fake_jobs:hog", worker.DEFAULT_RUNNER):
            app.job_runner = runner
            app.handled.clear()
            app.start("layout")
            await running(app, 0.5)
            times = [await f1_response(app, pilot) for _ in range(3)]
            assert app.job == "layout", app.outcome()  # still running throughout
            print(
                f"F1 during {runner} (s), answered and laid out:",
                [(round(a, 3), round(d, 3)) for a, d in times],
            )
            assert max(answered for answered, _ in times) < 0.2, times
            assert bar.total is not None and app.elapsed_timer is not None
            assert str(app.query_one("#elapsed").render()).strip().endswith("s")
            await cancel_time(app, pilot)
            await pilot.pause()
            assert bar.total is not None and app.elapsed_timer is None
            assert str(app.query_one("#elapsed").render()) == ""


# ---- (c) progress is throttled


async def test_ten_thousand_progress_reports_make_a_few_messages(tmp_path):
    app = Recording(session_file(tmp_path), "fake_jobs:chatty")
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        app.start("modes")
        await wait_for(lambda: app.outcome()[1] is not None, 30, "outcome")
        progress, partials = app.of(JobProgress), app.of(JobPartial)
        print(f"{len(progress)} progress and {len(partials)} partial messages")
        assert 1 <= len(progress) <= 30 and 1 <= len(partials) <= 10
        assert len(app.partials) == len(partials)
        assert progress[-1].done == 10_000  # the latest is always shown
        assert app.outcome()[1].error == "RuntimeError: chatty engine done"


def test_the_throttle_forwards_the_latest_at_a_bounded_rate():
    now = [0.0]
    out: list = []
    throttle = Throttle(out.append, clock=lambda: now[0])
    for i in range(50):  # 50 reports in 0.05 s
        throttle.offer(worker.Progress(i, 50, ""))
        throttle.offer(worker.Partial({"i": i}))
        now[0] += 0.001
    assert [type(e) for e in out] == [worker.Progress, worker.Partial]
    assert 0.04 < throttle.due() <= 0.05
    now[0] += 0.05
    throttle.flush()
    assert out[-1] == worker.Progress(49, 50, "")  # the latest held back
    throttle.offer(worker.Failed("cancelled", cancelled=True))
    assert out[-2:] == [worker.Partial({"i": 49}), worker.Failed("cancelled", True)]
    assert throttle.due() is None


# ---- (d) a worker that dies is a failure, never a hang

DEATHS = {
    "fake_jobs:die": "the job's process ended (exit code 3) before it finished",
    "fake_jobs:segfault": "the job's process crashed (SIGSEGV, a fault in native code)",
    "fake_jobs:out_of_memory": "MemoryError: the model does not fit in this machine's memory",
    "fake_jobs:missing": "cannot load the engine fake_jobs:missing: AttributeError",
    # How the child runs: one BLAS thread, below the app's priority, its own group.
    "fake_jobs:describe": f"RuntimeError: blas 1, nice {min(os.nice(0) + 10, 19)}, own group True",
}


async def test_a_worker_that_dies_gives_a_failure(tmp_path):
    app = Recording(session_file(tmp_path))
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        for runner, words in DEATHS.items():
            app.job_runner = runner
            app.handled.clear()
            app.start("modes")
            await wait_for(lambda: app.outcome()[1] is not None, 30, "outcome")
            message = app.outcome()[1]
            assert isinstance(message, JobFailed) and not message.cancelled
            assert message.error.startswith(words), message.error
            assert app.job is None and words in str(app.query_one("#status").render())


def gone(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().split(")")[-1].split()[0] == "Z"  # a zombie has ended
    except (FileNotFoundError, ProcessLookupError):  # reaped between open and read: ESRCH
        return True


async def test_cancel_and_closing_the_app_leave_no_process_behind(tmp_path):
    app = Recording(session_file(tmp_path), "fake_jobs:with_grandchild")
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        app.start("modes")
        await wait_for(lambda: app.of(JobProgress), 30, "progress")
        grandchild = int(app.of(JobProgress)[0].text.split()[-1])
        child = app.job_handle.process.pid
        assert await cancel_time(app, pilot) < 1.0
        await wait_for(lambda: gone(child) and gone(grandchild), 2, "end of both")
        app.start("modes")  # closing the app while it runs
        await wait_for(lambda: len(app.of(JobProgress)) == 2, 30, "progress")
        child = app.job_handle.process.pid
        grandchild = int(app.of(JobProgress)[1].text.split()[-1])
    await wait_for(lambda: gone(child) and gone(grandchild), 2, "end of both")


# ---- the worker process itself


def first_event(handle: worker.JobProcess, timeout: float = 30) -> worker.Event:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        event = handle.next_event(0.05)
        if event is not None:
            return event
    raise AssertionError("no event")


def test_a_job_process_starts_fast_and_ends_when_the_app_has_gone():
    worker.warm_up()
    data = json.loads(bundled_path("great-belt").read_text())
    times = []
    for _ in range(3):
        handle = worker.JobProcess("modes", data, None, runner="fake_jobs:out_of_memory")
        started = time.monotonic()
        handle.start()
        assert isinstance(first_event(handle), worker.Failed)
        times.append(time.monotonic() - started)
        handle.reap()
    print(f"job start to first event, {worker.context().get_start_method()} (s):", times)
    assert min(times[1:]) < 1.0
    handle = worker.JobProcess("modes", data, None, runner="fake_jobs:hog")
    handle.start()
    assert isinstance(first_event(handle), worker.Progress)
    handle.control.close()  # what the child sees of an app that has crashed
    handle.process.join(2.0)
    assert handle.process.exitcode == 0  # it ended itself, unasked
    handle.reap()
