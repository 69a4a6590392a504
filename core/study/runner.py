"""Running a study: every point of the plan on Dask workers, or in a plain loop.

`run_study` plans the study (`plan_study`: nothing runs unless every point is
valid), keeps the records a resume may reuse, runs the other points and
appends each record to the results file as it arrives.  Points run on a local
Dask cluster (`local_cluster`) by default, on an existing scheduler, on a
given client, or one after another in this process (``direct=True``).

Dask (``distributed``) is imported inside the functions that use it:
importing `core.study` pulls in neither Dask nor ``click``.  Cluster use and
measured costs: ``docs/studies.md``, "Execution on Dask".
"""

from __future__ import annotations

import contextlib
import functools
import logging
import os
import socket
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from core.errors import Cancelled, InputError, Problem
from core.study.blas import BLAS_ENV
from core.study.grid import Point
from core.study.plan import plan_study
from core.study.point import blank_record, error_text, run_point
from core.study.provenance import engine_version
from core.study.store import (
    ResultsFile,
    StudyResult,
    is_final,
    latest_records,
    placed,
    read_records,
)

#: How long to try to reach a scheduler, and to wait for its first worker (s).
CONNECT_TIMEOUT = 10.0
WORKER_WAIT = 60.0

#: ``progress(done, running, failed, total)``: ``done`` counts every point with
#: a record (ok or failed, resumed ones included), ``failed`` those that failed,
#: ``running`` the points in flight (at most one per worker thread).
StudyProgress = Callable[[int, int, int, int], None]


def local_cluster(workers: int, *, processes: bool = True) -> Any:
    """A Dask LocalCluster on loopback: `workers` single-threaded workers, BLAS limited.

    ``processes=False`` gives thread workers in this process (for a caller that
    cannot fork, like the Textual app; LAPACK releases the GIL).
    """
    from distributed import LocalCluster

    if not processes:  # in-process workers talk over inproc://, no network at all
        return LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=False, dashboard_address=None
        )
    return LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=logging.CRITICAL,
        env=dict(BLAS_ENV),
    )


def _worker_failure(point: Point, fingerprint: str, reason: str) -> dict[str, Any]:
    """The record of a point lost to the infrastructure (``error_kind`` ``worker``)."""
    record = blank_record(point.params)
    record.update(
        fingerprint=fingerprint,
        status="failed",
        error=reason,
        error_kind="worker",
        worker=None,
    )
    return record


def run_study(
    base_data: Mapping[str, Any],
    varies: Iterable[str | tuple[str, Sequence[Any]]],
    settings: Mapping[str, Any] | None = None,
    *,
    out_path: str | os.PathLike[str],
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    retry_failed: bool = False,
    direct: bool = False,
    client: Any = None,
    progress: StudyProgress | None = None,
    cancel: threading.Event | None = None,
    task: Callable[..., dict[str, Any]] | None = None,
) -> StudyResult:
    """Run every point of a study and append its record to ``out_path``.

    Parameters
    ----------
    base_data
        The base session as plain data (stored results are ignored).
    varies
        Variation texts (``KEY=V1,V2,...``, ``KEY=a:b:c``) or ``(key, values)``
        pairs (`parse_vary`).
    settings
        Study settings (`normalize_settings`): ``design``, ``speeds``,
        ``target_gamma``, ``gamma_factor``, ``order``, ``model``,
        ``stability_speeds``.
    out_path
        The results file (`default_results_path` gives the usual one): one JSON
        record per line, appended and fsynced as each point finishes.
        Without ``resume`` it is emptied first.
    workers
        Worker processes of the local Dask cluster (one thread each, BLAS
        limited to one thread); default ``os.cpu_count()``.
    scheduler
        Address of an existing Dask scheduler (``tcp://host:8786``); default
        ``$DASK_SCHEDULER_ADDRESS``; when neither is given a local cluster is
        started (and closed at the end).  Not together with ``workers``.
    resume
        Keep the records already in ``out_path`` whose fingerprint matches a
        point (ok, or failed for a reason of the point itself) and run only
        the others.  Points whose worker died are run again.
    retry_failed
        With ``resume``, also run again the points that failed.
    direct
        Run the points one after another in this process, no Dask (the
        reference of the tests and the benchmark baseline).
    client
        An existing ``distributed.Client`` to use (left open).
    progress
        ``progress(done, running, failed, total)`` whenever a count changes.
    cancel
        When set (ctrl-c), pending points are cancelled, the cluster is
        closed and the records done so far are returned (``cancelled=True``).
    task
        The function run per point, ``task(data, settings, params=...)``;
        default `run_point` (given ``cancel`` too in a direct run; tests
        substitute one that kills its worker).

    Returns
    -------
    StudyResult

    Raises
    ------
    InputError
        Bad variations or settings, every invalid point listed (nothing has
        run), an unreachable scheduler, workers that cannot import flaptui's
        engine, or a results file in use by another study.
    """
    clock = time.perf_counter()
    if workers is not None and (scheduler is not None or client is not None):
        raise InputError(
            Problem(
                "workers", "not together with scheduler or client (workers start a local cluster)"
            )
        )
    if workers is not None and (isinstance(workers, bool) or int(workers) < 1):
        raise InputError(Problem("workers", f"must be >= 1, got {workers!r}"))
    plan = plan_study(base_data, varies, settings)
    total = len(plan.points)
    result = StudyResult(
        points=[],
        varied=plan.varied,
        fingerprint=plan.fingerprint,
        total=total,
        settings=plan.settings,
        results_file=str(out_path),
        mode="direct" if direct else "dask",
    )
    by_index: dict[int, dict[str, Any]] = {}
    with ResultsFile(out_path, fresh=not resume) as results:
        todo: list[tuple[Point, str]] = []
        known = latest_records(read_records(out_path)) if resume else {}
        for point, fp in zip(plan.points, plan.fingerprints, strict=True):
            record = known.get(fp)
            if record is not None and is_final(record, retry_failed=retry_failed):
                by_index[point.index] = placed(record, point)
            else:
                todo.append((point, fp))
        result.reused = len(by_index)
        counts = _Counts(total, progress)
        counts.done = len(by_index)
        counts.failed = sum(1 for r in by_index.values() if r.get("status") != "ok")
        counts.report()

        def accept(point: Point, record: dict[str, Any], fp: str) -> None:
            if record.get("fingerprint") != fp:  # a worker with other code: key by the request
                record = {**record, "worker_fingerprint": record.get("fingerprint")}
                record["fingerprint"] = fp
            kept = placed(record, point)
            results.append(kept)
            by_index[point.index] = kept
            result.computed += 1
            counts.done += 1
            counts.failed += kept.get("status") != "ok"

        if todo and direct:
            results.begin()
            # in this process a point can stop on the cancel event; a Dask task cannot
            local_task = task or functools.partial(run_point, cancel=cancel)
            _run_direct(todo, plan.settings, accept, counts, cancel, local_task)
        elif todo:
            _run_dask(
                todo,
                plan.settings,
                accept,
                results.begin,
                counts,
                cancel,
                task or run_point,
                result,
                workers=workers,
                scheduler=scheduler,
                client=client,
            )
    result.points = [by_index[i] for i in sorted(by_index)]
    result.pending = [dict(p.params) for p in plan.points if p.index not in by_index]
    result.cancelled = bool(result.pending) and cancel is not None and cancel.is_set()
    result.elapsed_s = time.perf_counter() - clock
    return result


class _Counts:
    """The progress counts, reported when they change."""

    def __init__(self, total: int, progress: StudyProgress | None):
        self.total = total
        self.progress = progress
        self.done = 0
        self.failed = 0
        self.running = 0
        self._last: tuple[int, int, int, int] | None = None

    def report(self) -> None:
        now = (self.done, self.running, self.failed, self.total)
        if self.progress is not None and now != self._last:
            self._last = now
            self.progress(*now)


def _run_direct(
    todo: list[tuple[Point, str]],
    settings: dict[str, Any],
    accept: Callable[[Point, dict[str, Any], str], None],
    counts: _Counts,
    cancel: threading.Event | None,
    task: Callable[..., dict[str, Any]],
) -> None:
    """Run the points one after another in this process, ``task(data, settings, params=...)``."""
    for point, fp in todo:
        if cancel is not None and cancel.is_set():
            return
        counts.running = 1
        counts.report()
        try:
            record = task(point.data, settings, params=point.params)
        except Cancelled:
            counts.running = 0
            counts.report()
            return
        counts.running = 0
        accept(point, record, fp)
        counts.report()


def _call(
    task: Callable[..., dict[str, Any]],
    data: dict[str, Any],
    settings: dict[str, Any],
    params: dict[str, Any],
) -> dict[str, Any]:
    """What a Dask task runs: ``task(data, settings, params=params)``."""
    return task(data, settings, params=params)


def _ignore_sigint() -> None:
    """In a local worker: ctrl-c at the terminal is the study's to handle, not the worker's."""
    import signal

    with contextlib.suppress(ValueError):  # not the main thread
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def worker_info() -> dict[str, Any]:
    """What a worker reports before a study: engine version, BLAS settings, process."""
    return {
        "engine": engine_version(),
        "blas_env": {name: os.environ.get(name) for name in BLAS_ENV},
        "host": socket.gethostname(),
        "pid": os.getpid(),
    }


def _connect(
    workers: int | None, scheduler: str | None, client: Any, result: StudyResult
) -> tuple[Any, contextlib.ExitStack]:
    """A Dask client (and what to close): given, remote or a new local cluster."""
    import dask
    from distributed import Client

    stack = contextlib.ExitStack()
    if client is not None:
        result.scheduler = getattr(client.scheduler, "address", None)
        return client, stack
    address = (
        scheduler
        or os.environ.get("DASK_SCHEDULER_ADDRESS")
        or dask.config.get("scheduler-address", None)
    )
    if address and workers is None:
        try:
            remote = Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise InputError(Problem("scheduler", f"cannot connect to {address}: {exc}")) from None
        stack.callback(remote.close)
        result.scheduler = address
        return remote, stack
    n = int(workers or os.cpu_count() or 1)
    try:
        cluster = local_cluster(n)
        stack.callback(cluster.close)
        local = Client(cluster, set_as_default=False)
        stack.callback(local.close)
    except BaseException:
        stack.close()
        raise
    with contextlib.suppress(Exception):
        local.run(_ignore_sigint)
    result.scheduler = cluster.scheduler_address
    return local, stack


def _wait_for_workers(client: Any, cancel: threading.Event | None) -> None:
    """Wait up to `WORKER_WAIT` seconds for a scheduler to have a worker."""
    deadline = time.monotonic() + WORKER_WAIT
    while not client.nthreads():
        if cancel is not None and cancel.is_set():
            return
        if time.monotonic() > deadline:
            raise InputError(
                Problem(
                    "scheduler",
                    f"{client.scheduler.address} has no workers (waited {WORKER_WAIT:g} s); "
                    "start some with `dask worker ADDRESS --nthreads 1`",
                )
            )
        time.sleep(0.2)


def _check_workers(client: Any, result: StudyResult) -> None:
    """Workers must import this engine; different versions are noted."""
    try:
        info = client.run(worker_info)
    except Exception as exc:
        raise InputError(
            Problem(
                "scheduler",
                "the workers cannot run flaptui's engine (install flaptui, the same "
                f"version, on every worker): {error_text(exc)}",
            )
        ) from None
    result.workers = sum(client.nthreads().values()) if info else 0
    mine = engine_version()
    other = sorted({w["engine"] for w in info.values() if w.get("engine") != mine})
    if other:
        result.notes.append(
            f"workers run another engine version ({', '.join(other)}; here {mine}): "
            "install the same flaptui everywhere"
        )
    threaded = sorted(
        addr for addr, w in info.items() if w["blas_env"].get("OPENBLAS_NUM_THREADS") != "1"
    )
    if threaded:
        result.notes.append(
            f"{len(threaded)} worker(s) without OPENBLAS_NUM_THREADS=1; run_point limits "
            "OpenBLAS itself, but start workers with it set (docs/studies.md)"
        )


def _run_dask(
    todo: list[tuple[Point, str]],
    settings: dict[str, Any],
    accept: Callable[[Point, dict[str, Any], str], None],
    begin: Callable[[], None],
    counts: _Counts,
    cancel: threading.Event | None,
    task: Callable[..., dict[str, Any]],
    result: StudyResult,
    *,
    workers: int | None,
    scheduler: str | None,
    client: Any,
) -> None:
    from concurrent.futures import CancelledError

    from distributed import KilledWorker, as_completed

    if cancel is not None and cancel.is_set():
        return
    dask_client, stack = _connect(workers, scheduler, client, result)
    with stack:
        _wait_for_workers(dask_client, cancel)
        if cancel is not None and cancel.is_set():
            return
        _check_workers(dask_client, result)
        begin()
        token = os.urandom(4).hex()
        futures = dask_client.map(
            _call,
            [task] * len(todo),
            [point.data for point, _ in todo],
            [settings] * len(todo),
            [point.params for point, _ in todo],
            key=[f"flaptui-point-{point.index}-{fp}-{token}" for point, fp in todo],
        )
        pending: dict[Any, tuple[Point, str]] = dict(zip(futures, todo, strict=True))
        threads_at = 0.0
        threads = max(result.workers, 1)
        waiting = as_completed(list(pending), loop=dask_client.loop)
        try:
            while pending:
                if cancel is not None and cancel.is_set():
                    break
                batch = waiting.next_batch(block=False)
                if not batch:
                    now = time.monotonic()
                    if now - threads_at > 1.0:
                        threads_at = now
                        with contextlib.suppress(Exception):
                            threads = max(sum(dask_client.nthreads().values()), 1)
                    counts.running = min(len(pending), threads)
                    counts.report()
                    time.sleep(0.05)
                    continue
                for future in batch:
                    point, fp = pending.pop(future)
                    if cancel is not None and cancel.is_set() and future.status != "finished":
                        continue  # stopped by us: not a failure of the point
                    try:
                        record = future.result()
                    except KilledWorker as exc:
                        record = _worker_failure(point, fp, f"worker died: {exc}")
                    except CancelledError as exc:
                        reason = f"cancelled by the scheduler (worker or scheduler lost): {exc}"
                        record = _worker_failure(point, fp, reason)
                    except Exception as exc:
                        record = _worker_failure(point, fp, error_text(exc))
                        record["error_kind"] = "error"
                    if not isinstance(record, dict):
                        record = _worker_failure(point, fp, f"task returned {type(record)}")
                        record["error_kind"] = "error"
                    counts.running = min(len(pending), threads)
                    accept(point, record, fp)
                    counts.report()
        finally:
            if pending:
                with contextlib.suppress(Exception):
                    dask_client.cancel(list(pending), force=True)
            counts.running = 0
            counts.report()
