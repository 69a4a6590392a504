"""Independent designs in parallel processes: the cores of one machine.

A robust design at one speed is a few dense eigenvalue and Riccati problems of
100-300 states, too small for threads to help (`core.threads`) and heavy
enough (0.15-0.2 s at 144 states) that a process per core pays off.  `DesignPool`
runs module-level functions with picklable arguments in ``workers``
processes, each limited to one BLAS thread, or in this process when
``workers`` is 1 (the same function, so the same numbers).

On Linux the workers are forked: they start in milliseconds and inherit the
caches the parent already holds (the modal model of the open-loop sweep).
Elsewhere they are spawned (macOS and Windows cannot fork safely).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import os
import sys
import threading
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from core.errors import NumericalError
from core.progress import check_cancel
from core.threads import blas_threads

#: How often a wait for designs looks at the cancel event (s).
POLL_S = 0.05


#: Environment variable that caps the default number of design processes (a shared
#: machine, or a test suite that already runs in parallel).
WORKERS_ENV = "FLAPTUI_WORKERS"


class WorkerLost(NumericalError):
    """A design process ended without an answer (out of memory, killed): not a
    failed design, so a caller that goes on after a failed design must not."""

    def __init__(self) -> None:
        super().__init__(
            "a design process ended without an answer (out of memory or killed); run "
            "again with --workers 1 to design in this process"
        )


def default_workers() -> int:
    """The cores this process may use (its CPU affinity where the OS tells it), at most
    ``$FLAPTUI_WORKERS`` when that is a whole number >= 1."""
    try:
        cores = max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        cores = max(1, os.cpu_count() or 1)
    cap = os.environ.get(WORKERS_ENV, "").strip()
    return min(cores, int(cap)) if cap.isdigit() and int(cap) >= 1 else cores


def _start_worker() -> None:
    """Each worker: one BLAS thread (its whole life), ctrl-c left to the parent."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent cancels; a worker just ends
    blas_threads(1).__enter__()  # never left: the worker ends with the pool


@contextlib.contextmanager
def _children_allowed() -> Iterator[None]:
    """Let a daemonic process (the app's job process) start the pool's workers.

    multiprocessing refuses children to a daemonic process because it could
    be ended without ending them.  Here they cannot outlive it: the pool is
    shut down when its block ends, and the app ends a job by killing its
    whole process group, these workers included.
    """
    config = multiprocessing.current_process()._config  # no public setter
    daemonic = config.get("daemon", False)
    config["daemon"] = False
    try:
        yield
    finally:
        config["daemon"] = daemonic


class DesignPool:
    """Run independent designs in ``workers`` processes (1: here, one after another).

    Use as a context manager; `submit` returns a `concurrent.futures.Future`
    and `completed` waits for some of them, checking ``cancel``.  Leaving the
    block normally waits for what runs; leaving it on an exception
    (`Cancelled`) ends the workers at once.  No process is left behind.
    """

    def __init__(self, workers: int | None = None) -> None:
        self.workers = default_workers() if workers is None else max(1, int(workers))
        self._executor: cf.ProcessPoolExecutor | None = None

    def __enter__(self) -> DesignPool:
        if self.workers > 1:
            method = "fork" if sys.platform.startswith("linux") else "spawn"
            self._executor = cf.ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=multiprocessing.get_context(method),
                initializer=_start_worker,
            )
        return self

    def __exit__(self, kind: type[BaseException] | None, *exc: object) -> None:
        if self._executor is None:
            return
        if kind is not None:  # cancelled or failed: the designs running are not wanted
            for process in list(getattr(self._executor, "_processes", {}).values()):
                process.terminate()  # no public way; shutdown below reaps them
        self._executor.shutdown(wait=True, cancel_futures=True)
        self._executor = None

    def submit(self, function: Callable[..., Any], *args: Any) -> cf.Future:
        """``function(*args)`` in a worker, or here at once with one worker."""
        if self._executor is not None:
            with _children_allowed():  # the workers start on the first submit
                try:
                    return self._executor.submit(function, *args)
                except BrokenProcessPool as exc:  # a worker died since the last call
                    raise WorkerLost() from exc
        future: cf.Future = cf.Future()
        try:
            future.set_result(function(*args))
        except Exception as exc:  # the caller reads it from the future, as from a worker
            future.set_exception(exc)
        return future

    def submit_cancellable(
        self, function: Callable[..., Any], *args: Any, cancel: threading.Event | None = None
    ) -> cf.Future:
        """``function(*args, cancel)``: the event reaches a design run in this process
        only, since an Event does not pickle (a worker's design is ended by
        terminating it: `completed` raises `Cancelled` and the block's exit ends it)."""
        return self.submit(function, *args, cancel if self._executor is None else None)

    def in_order(
        self,
        function: Callable[..., Any],
        calls: Sequence[tuple[Any, ...]],
        cancel: threading.Event | None = None,
    ) -> Iterator[Any]:
        """The result of ``function(*args, cancel)`` for each ``args`` of ``calls``, in
        their order, as each is ready.

        The workers are kept busy (one call queued ahead of them); with one
        worker each call runs when the previous result has been taken, so a
        caller's progress follows the work.  A caller that stops taking
        results (a search that has its answer) leaves only the calls already
        running to finish.
        """
        waiting = iter(calls)
        queue: deque[cf.Future] = deque()
        ahead = 0 if self._executor is None else self.workers

        def fill() -> None:
            while len(queue) <= ahead:
                args = next(waiting, None)
                if args is None:
                    return
                queue.append(self.submit_cancellable(function, *args, cancel=cancel))

        try:
            fill()
            while queue:
                while not queue[0].done():
                    self.completed([queue[0]], cancel)
                yield _result(queue.popleft())
                fill()
        finally:  # the caller stopped early (or failed): the calls not started are not run
            for future in queue:
                future.cancel()

    def completed(
        self, futures: Iterable[cf.Future], cancel: threading.Event | None = None
    ) -> set[cf.Future]:
        """Wait until at least one of ``futures`` is done; those that are.

        Raises `Cancelled` when ``cancel`` is set while waiting, and
        `WorkerLost` (a `NumericalError`) when a worker process died.
        """
        pending = set(futures)
        while True:
            check_cancel(cancel)
            done, _ = cf.wait(pending, timeout=POLL_S, return_when=cf.FIRST_COMPLETED)
            if done:
                for future in done:
                    if isinstance(future.exception(), BrokenProcessPool):
                        raise WorkerLost()
                return done


def _result(future: cf.Future) -> Any:
    """A finished future's result; `WorkerLost` for a worker that died."""
    try:
        return future.result()
    except BrokenProcessPool as exc:
        raise WorkerLost() from exc


__all__ = ["WORKERS_ENV", "DesignPool", "WorkerLost", "default_workers"]
