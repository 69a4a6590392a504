"""Running one engine job outside the app's interpreter, and the events it sends.

The app stays responsive only if the engine's Python-heavy loops do not
share its interpreter (they hold the GIL), and a job stops within a second
only if it can be killed.  So a job runs in a child process
(`JobProcess`): ``core.jobs.run_job`` there, with the job's progress,
partial results and outcome sent back as typed events (`Progress`,
`Partial`, `Done`, `Failed`).

- Start: the ``forkserver`` method, whose server has already imported the
  engine's heavy modules (`PRELOAD`), so a job starts in tens of
  milliseconds; ``spawn`` where there is no forkserver.  The app's own
  process is never forked (it has threads).
- Cancel: `JobProcess.cancel` asks the job to stop (the engine checks its
  cancel event between steps); a child still running `GRACE` s later is
  terminated, then killed, with its process group (a study's workers).
- A child that dies (killed, a fault in native code, exit) gives a `Failed`
  naming what happened; a child whose app has gone ends itself.
- BLAS runs on one thread in the child: at this project's matrix sizes one
  thread is as fast (``benchmarks/README.md``), and the app keeps a core.

`JobThread` runs the same events in a thread of this process, for tests
that inject a fake engine into the app's module.
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import inspect
import multiprocessing
import os
import queue
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any

from core.errors import Cancelled, InputError, NumericalError

#: The engine's entry point the child calls ("module:function").
DEFAULT_RUNNER = "core.jobs:run_job"

#: Modules the forkserver imports once, so that a job's process starts in
#: tens of milliseconds, not seconds (python-control alone takes 1.5-3 s).
#: Only the forkserver imports them: this face still reaches the engine
#: through ``core.jobs`` alone, whose runners import their stages lazily.
PRELOAD = (
    "flaptui.cli",  # the console script's module: multiprocessing re-runs it in each child
    "flaptui.worker",
    "core.jobs",
    "core.review",
    "core.study",
    "numpy",
    "scipy.linalg",
    "scipy.sparse",
    "scipy.signal",
    "control",
    "slycot",
    "distributed",  # the study's local cluster
    # The stages the job runners import when they run (about 0.5 s more).
    "core.structure",
    "core.aero",
    "core.stability",
    "core.plant",
    "core.control",
    "core.simulation",
)

#: Seconds a cancelled job may take to stop on its own before it is terminated.
GRACE = 0.3
#: Seconds between terminating a child and killing it.
KILL_AFTER = 0.2
#: The child sends progress at most this often (s); the app sees less (`Throttle`).
SEND_EVERY = 0.05

# Events of a job
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Progress:
    """``done`` of ``total`` steps of the whole job finished."""

    done: int
    total: int
    text: str


@dataclass(frozen=True)
class Partial:
    """The rows finished so far, in the shape of the final ``result.to_dict()``."""

    data: dict


@dataclass(frozen=True)
class Done:
    """The job finished: its `core.review.result_record` (plain JSON data)."""

    record: dict


@dataclass(frozen=True)
class Failed:
    """The job ended without a result: the message shown, and whether it was cancelled."""

    error: str
    cancelled: bool = False


Event = Progress | Partial | Done | Failed


def failure_text(exc: BaseException) -> str:
    """The words a failed job shows: the engine's message, else ``TypeName: message``."""
    if isinstance(exc, InputError | NumericalError):
        return str(exc)
    if isinstance(exc, MemoryError):
        return "MemoryError: the model does not fit in this machine's memory"
    return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__


def execute(
    job: str,
    session: Any,
    request: Any,
    runner: Callable[..., Any],
    send: Callable[[Event], None],
    cancel: threading.Event,
) -> None:
    """Run one job through `runner` and `send` its events, the last one `Done` or `Failed`."""
    from core.review import result_record

    started = time.monotonic()
    options: dict[str, Any] = {
        "progress": lambda done, total, text: send(Progress(int(done), int(total), str(text))),
        "cancel": cancel,
    }
    if _takes_partial(runner):
        options["partial"] = lambda data: send(Partial(data))
    try:
        result = runner(job, session, request, **options)
        if getattr(result, "cancelled", False):  # a study stopped between points
            raise Cancelled("study cancelled")
        record = result_record(session, job, result.to_dict(), time.monotonic() - started)
    except Cancelled:
        send(Failed("cancelled", cancelled=True))
    except Exception as exc:
        send(Failed(failure_text(exc)))
    else:
        try:
            send(Done(record))
        except Exception as exc:  # e.g. a value that cannot be pickled
            send(Failed(f"cannot pass the result to the app: {failure_text(exc)}"))


def _takes_partial(runner: Callable[..., Any]) -> bool:
    """Whether `runner` takes ``partial=`` (``core.jobs.run_job`` does; a test's fake may not)."""
    try:
        parameters = inspect.signature(runner).parameters.values()
    except (TypeError, ValueError):
        return True
    return any(p.name == "partial" or p.kind is p.VAR_KEYWORD for p in parameters)


def resolve(runner: str) -> Callable[..., Any]:
    """The function named ``"module:function"``."""
    module, _, name = runner.partition(":")
    return getattr(importlib.import_module(module), name)


# The child
# --------------------------------------------------------------------------


class _Sender:
    """The child's end of the events pipe: one writer at a time, progress coalesced.

    Progress is sent at most every `SEND_EVERY` s; the latest one held back is
    sent by `flush` (called by the child's control thread), so a job that
    reports 10 000 steps costs the app a few messages, never 10 000.
    """

    def __init__(self, conn: Connection) -> None:
        self.conn = conn
        self.lock = threading.Lock()
        self.pending: Progress | None = None
        self.last = 0.0

    def send(self, event: Event) -> None:
        with self.lock:
            if isinstance(event, Progress):
                if time.monotonic() - self.last < SEND_EVERY:
                    self.pending = event
                    return
                self.last = time.monotonic()
                self.pending = None
            elif isinstance(event, Done | Failed):
                self.pending = None  # the outcome makes held progress moot
            self.conn.send(event)

    def flush(self) -> None:
        with self.lock:
            if self.pending is not None:
                self.conn.send(self.pending)
                self.pending, self.last = None, time.monotonic()


def _watch(control: Connection, cancel: threading.Event, sender: _Sender) -> None:
    """The child's control thread: cancel on request, end when the app has gone."""
    while True:
        try:
            if control.poll(0.1):
                control.recv()  # the only request is "cancel"
                cancel.set()
            sender.flush()
        except (EOFError, OSError):
            # The app closed its end: it has ended (or crashed), and nobody
            # reads this job's result any more.
            os._exit(0)


def _child(
    job: str,
    session: Any,
    request: Any,
    runner: str,
    events: Connection,
    control: Connection,
) -> None:
    """The child process's main: run the job, send its events, end."""
    with contextlib.suppress(OSError, AttributeError):  # (POSIX only)
        os.setpgid(0, 0)  # its own group, so a cancel ends a study's workers with it
    with contextlib.suppress(OSError, AttributeError):
        os.nice(10)  # a background job: the app's screen comes first when the cores are busy
    # The app's terminal is its screen: nothing the engine prints may reach it.
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    os.close(devnull)
    from core.threads import blas_threads

    cancel = threading.Event()
    sender = _Sender(events)
    threading.Thread(target=_watch, args=(control, cancel, sender), daemon=True).start()
    try:
        function = resolve(runner)
    except Exception as exc:
        sender.send(Failed(f"cannot load the engine {runner}: {failure_text(exc)}"))
        return
    with blas_threads(1):
        execute(job, session, request, function, sender.send, cancel)


def context(method: str | None = None) -> Any:
    """The multiprocessing context of job processes: forkserver, else spawn.

    `method` forces one (measurements, tests).  The forkserver imports
    `PRELOAD` once, when first used (`warm_up`).
    """
    if method is None:
        methods = multiprocessing.get_all_start_methods()
        method = "forkserver" if "forkserver" in methods else "spawn"
    return _context(method)


@functools.cache
def _context(method: str) -> Any:
    ctx = multiprocessing.get_context(method)
    if method == "forkserver":
        ctx.set_forkserver_preload(list(PRELOAD))
    return ctx


_helpers_lock = threading.Lock()


def start_helpers(method: str | None = None) -> None:
    """Start multiprocessing's helper processes (resource tracker, forkserver).

    A running Textual app replaces ``sys.stderr`` with a capture whose
    ``fileno()`` is -1, which the resource tracker cannot hand to its
    process; then, for the moment of the start, the real stderr stands in.
    """
    from multiprocessing import forkserver, resource_tracker

    def ensure() -> None:
        resource_tracker.ensure_running()
        if context(method).get_start_method() == "forkserver":
            forkserver.ensure_running()

    with _helpers_lock:
        try:
            ensure()  # a no-op once they run
        except ValueError:  # "bad value(s) in fds_to_keep": stderr's fileno is -1
            captured, sys.stderr = sys.stderr, sys.__stderr__
            try:
                ensure()
            finally:
                sys.stderr = captured


def warm_up() -> None:
    """Start the forkserver now: it imports `PRELOAD` in the background."""
    start_helpers()


# The app's handle on a job
# --------------------------------------------------------------------------


def _death(exitcode: int | None) -> str:
    """What ended a child that sent no outcome, in words."""
    if exitcode is None:
        return "the job's process stopped answering"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        if name == "SIGKILL":
            return f"the job's process was killed ({name}; the system may be out of memory)"
        if name in ("SIGSEGV", "SIGBUS", "SIGABRT", "SIGILL", "SIGFPE"):
            return f"the job's process crashed ({name}, a fault in native code)"
        return f"the job's process was ended by {name}"
    return f"the job's process ended (exit code {exitcode}) before it finished"


class JobProcess:
    """One job in a child process; the app's reader calls `next_event` until an outcome.

    `start` returns at once: the child is started by a thread of its own,
    since a forkserver that is still importing `PRELOAD` makes the first
    start wait, and a cancel must not.

    Parameters
    ----------
    job, session, request
        As for ``core.jobs.run_job``.
    runner
        The child's entry point, ``"module:function"`` with ``run_job``'s
        signature (a test's fake engine).
    method
        Start method (default: `context`'s choice).
    """

    def __init__(
        self,
        job: str,
        session: Any,
        request: Any,
        *,
        runner: str = DEFAULT_RUNNER,
        method: str | None = None,
    ) -> None:
        self.job = job
        self.args = (job, session, request, runner)
        self.method = method
        self.process: Any = None
        self.events: Connection | None = None
        self.control: Connection | None = None
        self.cancelled_at: float | None = None
        self.terminated_at: float | None = None
        self.finished = False  # the outcome has been returned; nothing more comes
        self.abandoned = False  # nobody waits for the child: end it once it runs
        self.ending_at: float | None = None  # `end` was called (monotonic s)
        self.start_error: BaseException | None = None
        self.ready = threading.Event()  # the child has started (or could not)
        self.lock = threading.Lock()
        self.started_at: float | None = None  # when the child was running

    def start(self) -> None:
        """Start the child in the background (see the class)."""
        threading.Thread(target=self._start, name=f"start-{self.job}", daemon=True).start()

    def _start(self) -> None:
        try:
            ctx = context(self.method)
            start_helpers(self.method)
            events_out, events_in = ctx.Pipe(duplex=False)
            control_out, control_in = ctx.Pipe(duplex=False)
            process = ctx.Process(
                target=_child,
                args=(*self.args, events_in, control_out),
                name=f"flaptui-{self.job}",
                daemon=True,  # ended by multiprocessing at exit, whatever else happens
            )
            process.start()
            events_in.close()  # only the child writes: its death is our EOF
            control_out.close()
        except BaseException as exc:
            self.start_error = exc
            self.ready.set()
            return
        with self.lock:
            self.process, self.events, self.control = process, events_out, control_in
            self.started_at = time.monotonic()
            abandoned = self.abandoned
        self.ready.set()
        if abandoned:  # cancelled (and reported) while it was starting, or the app closed
            self._signal(kill=True)
            process.join(1.0)
            self._close()
        elif self.cancelled_at is not None:
            self._ask_cancel()

    def cancel(self) -> None:
        """Ask the job to stop; `next_event` ends it if it has not within `GRACE` s."""
        if self.cancelled_at is None:
            self.cancelled_at = time.monotonic()
            if self.ready.is_set():
                self._ask_cancel()

    def _ask_cancel(self) -> None:
        with contextlib.suppress(OSError, ValueError, AttributeError):
            self.control.send("cancel")

    def _signal(self, kill: bool = False) -> None:
        """Terminate (or `kill`) the child's process group; the child alone before it has one."""
        pid = self.process.pid
        if not hasattr(os, "killpg"):  # no process groups (Windows)
            with contextlib.suppress(OSError):
                self.process.kill() if kill else self.process.terminate()
            return
        sig = signal.SIGKILL if kill else signal.SIGTERM
        try:
            os.killpg(pid, sig)
        except (ProcessLookupError, PermissionError):
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, sig)

    def _escalate(self) -> None:
        if self.cancelled_at is None or self.process is None or self.finished:
            return
        if self.ending_at is not None:
            if time.monotonic() - self.ending_at >= KILL_AFTER and self.process.is_alive():
                self._signal(kill=True)
            return
        now = time.monotonic()
        if self.terminated_at is None:
            if now - self.cancelled_at >= GRACE and self.process.is_alive():
                self._signal()
                self.terminated_at = now
        elif now - self.terminated_at >= KILL_AFTER and self.process.is_alive():
            self._signal(kill=True)

    def next_event(self, timeout: float) -> Event | None:
        """The child's next event, waiting up to `timeout` s (None: none yet).

        The last event is always `Done` or `Failed`: a child that ends without
        one gives `Failed` (cancelled if it was asked to stop).
        """
        if self.finished:
            raise RuntimeError("the job has ended")
        if not self.ready.is_set():
            with self.lock:
                if self.cancelled_at is not None and self.process is None:
                    self.finished = self.abandoned = True  # `_start` ends the child
                    return Failed("cancelled", cancelled=True)
            if not self.ready.wait(min(timeout, 0.05)):
                return None
        if self.start_error is not None:
            self.finished = True
            return Failed(f"cannot start the job's process: {failure_text(self.start_error)}")
        self._escalate()
        if self.cancelled_at is not None:  # wake in time to terminate
            timeout = min(timeout, 0.05)
        if not wait([self.events, self.process.sentinel], timeout):
            return None
        try:
            if self.events.poll():
                event = self.events.recv()
                self.finished = isinstance(event, Done | Failed)
                return event
        except (EOFError, OSError):
            pass  # the child has gone: fall through
        self.finished = True
        if self.cancelled_at is not None:
            return Failed("cancelled", cancelled=True)
        self.process.join(1.0)  # its exit status (a forkserver child's comes a moment later)
        return Failed(_death(self.process.exitcode))

    def reap(self) -> None:
        """After the outcome: let the child end on its own, briefly, else end it.

        Called by the reader once it has passed the outcome on.  Closing the
        control pipe first ends a child held up by lingering threads (`_watch`).
        """
        if self.process is None:
            return
        with contextlib.suppress(OSError):
            self.control.close()
        self.process.join(0.5)
        if self.process.is_alive():
            self._signal()
            self.process.join(KILL_AFTER)
        if self.process.is_alive():
            self._signal(kill=True)
            self.process.join(1.0)
        self._close()

    def _close(self) -> None:
        for conn in (self.events, self.control):
            if conn is not None:
                conn.close()

    def end(self) -> None:
        """End the child now, from any thread (the app closes).

        Terminates it at once; `next_event` (the reader) kills it if it is
        still there `KILL_AFTER` s later and reports the job cancelled.
        """
        with self.lock:
            self.abandoned = True
            process = self.process
        if self.cancelled_at is None:
            self.cancelled_at = time.monotonic()
        self.ending_at = time.monotonic()
        if process is not None:
            self._signal()


class JobThread:
    """One job in a thread of this process: `JobProcess`'s interface, for tests.

    `runner` is a callable with ``run_job``'s signature, looked up by the
    caller (so a test can replace the app's engine).  It cannot be killed:
    cancel relies on the runner checking its event.
    """

    def __init__(self, job: str, session: Any, request: Any, runner: Callable[..., Any]) -> None:
        self.job = job
        self.args = (job, session, request, runner)
        self.queue: queue.Queue[Event] = queue.Queue()
        self.cancel_event = threading.Event()
        self.finished = False

    def start(self) -> None:
        threading.Thread(
            target=execute,
            args=(*self.args, self.queue.put, self.cancel_event),
            name=f"flaptui-{self.job}",
            daemon=True,
        ).start()

    def cancel(self) -> None:
        self.cancel_event.set()

    def next_event(self, timeout: float) -> Event | None:
        try:
            event = self.queue.get(timeout=timeout)
        except queue.Empty:
            return None
        self.finished = isinstance(event, Done | Failed)
        return event

    def end(self) -> None:
        self.cancel_event.set()

    def reap(self) -> None:
        """Nothing to end: the thread ends with its runner."""
