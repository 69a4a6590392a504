"""Running a study: every point of the plan on Dask workers, or in a plain loop.

`run_study` plans the study (`plan_study`: nothing runs unless every point is
valid), refuses to start afresh over finished records unless told to
(``resume`` keeps them, ``overwrite`` keeps the old file as a dated backup),
keeps the records a resume may reuse (same fingerprint, same engine version),
runs the other points and appends each record to the results file as it
arrives.  Points run on a local Dask cluster (`local_cluster`) by default, on
an existing scheduler (its address checked first, `scheduler_problem`), on a
given client, or one after another in this process (``direct=True``).  A
study whose workers all die stops after `WORKER_WAIT` seconds with what is
done (``workers_lost``).

Dask (``distributed``) is imported inside the functions that use it:
importing `core.study` pulls in neither Dask nor ``click``.  Cluster use and
measured costs: ``docs/studies.md``, "Execution on Dask".
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import os
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from core.errors import Cancelled, InputError, Problem
from core.study import cluster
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
    survey,
)

#: ``progress(done, running, failed, total)``: ``done`` counts every point with
#: a record (ok or failed, resumed ones included), ``failed`` those that failed,
#: ``running`` the points in flight (at most one per worker thread).
StudyProgress = Callable[[int, int, int, int], None]


def _plural(count: int, word: str) -> str:
    return f"{count} {word}" if count == 1 else f"{count} {word}s"


def _check_results_file(path: Any, *, resume: bool, overwrite: bool) -> Any:
    """The `ResultsFile` check: refuse to wipe finished records, or to write into another file."""

    def check(locked: Any) -> None:
        found = survey(locked)
        again = "resume to keep them and run the rest, or overwrite to start afresh"
        backup = "(the old file is kept as a dated backup)"
        if not resume and not overwrite and found.finished:
            points = _plural(found.finished, "finished point")
            raise InputError(Problem("out_path", f"{path} holds {points}: {again} {backup}"))
        # lines that are no records: another file; a resume may append to a results
        # file with a stray line, never to a file without a single record
        if found.foreign and not overwrite and (not resume or not found.records):
            lines = _plural(found.foreign, "line")
            raise InputError(
                Problem(
                    "out_path",
                    f"{path} is not a study results file ({lines} that are not study records): "
                    f"choose another out_path, or overwrite to start afresh {backup}",
                )
            )

    return check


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
    overwrite: bool = False,
    retry_failed: bool = False,
    direct: bool = False,
    client: Any = None,
    progress: StudyProgress | None = None,
    cancel: threading.Event | None = None,
    task: Callable[..., dict[str, Any]] | None = None,
    partial: Callable[[dict[str, Any]], None] | None = None,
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
        Without ``resume`` it starts afresh, but only when it holds no
        finished point (else `InputError`, before anything runs, the file
        untouched: give ``resume`` or ``overwrite``) and nothing that is not
        a study record.
    workers
        Worker processes of the local Dask cluster (one thread each, BLAS
        limited to one thread); default ``os.cpu_count()``.
    scheduler
        Address of an existing Dask scheduler (``tcp://host:8786``); default
        ``$DASK_SCHEDULER_ADDRESS``; when neither is given a local cluster is
        started (and closed at the end).  Not together with ``workers``.
    resume
        Keep the records already in ``out_path`` whose fingerprint matches a
        point (ok, or failed for a reason of the point itself) and that this
        engine version made, and run only the others.  Points whose worker
        died are run again; records of another engine version are run again
        and records of other parameters left aside, each with a note.
    overwrite
        Start afresh even over finished points: just before the first point
        runs, the old file is copied to ``<name>.<UTC time>.bak`` next to it
        (never over an existing file) and a note names the backup.  Not
        together with ``resume``.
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
    partial
        ``partial(data)`` after each point (and once before the first when
        a resume reuses records): ``data`` is ``StudyResult.to_dict()`` of
        the records so far, the other points ``pending``, in this process
        (no need to read the results file back).

    Returns
    -------
    StudyResult

    Raises
    ------
    InputError
        Bad variations or settings, every invalid point listed (nothing has
        run), a malformed scheduler address (checked at once) or an
        unreachable one, workers that cannot import flaptui's engine, or a
        results file in use by another study, holding finished points (without
        ``resume`` or ``overwrite``) or holding something else than records.

    A study whose workers all die (no worker alive for `cluster.WORKER_WAIT` s) stops
    and returns what is done with ``workers_lost=True`` and a note; its other
    points are ``pending`` and ``resume`` continues.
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
    if resume and overwrite:
        raise InputError(
            Problem(
                "overwrite",
                "not together with resume: resume keeps the finished points, "
                "overwrite starts afresh",
            )
        )
    if scheduler is not None:
        problem = cluster.scheduler_problem(scheduler)
        if problem:
            raise InputError(Problem("scheduler", problem))
    elif not direct and client is None and workers is None:
        cluster._check_configured_address(os.environ.get("DASK_SCHEDULER_ADDRESS"))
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
    check = _check_results_file(out_path, resume=resume, overwrite=overwrite)
    with ResultsFile(out_path, fresh=not resume, backup=overwrite, check=check) as results:
        todo: list[tuple[Point, str]] = []
        known = latest_records(read_records(out_path)) if resume else {}
        mine = engine_version()
        other_engine: list[str] = []
        for point, fp in zip(plan.points, plan.fingerprints, strict=True):
            record = known.get(fp)
            if record is not None and is_final(record, retry_failed=retry_failed):
                if record.get("engine") == mine:
                    by_index[point.index] = placed(record, point)
                    continue
                other_engine.append(str(record.get("engine") or "unknown"))
            todo.append((point, fp))
        if other_engine:
            versions = ", ".join(sorted(set(other_engine)))
            result.notes.append(
                f"{_plural(len(other_engine), 'record')} set aside: engine version differs "
                f"({versions}; here {mine}); their points run again"
            )
        other_params = len(set(known) - set(plan.fingerprints))
        if other_params:
            result.notes.append(
                f"{_plural(other_params, 'record')} set aside: parameters differ (no point of "
                f"this study has their fingerprint); they stay in {out_path}"
            )
        result.reused = len(by_index)
        counts = _Counts(total, progress)
        counts.done = len(by_index)
        counts.failed = sum(1 for r in by_index.values() if r.get("status") != "ok")
        counts.report()

        def show_partial() -> None:
            if partial is not None:
                partial(_so_far(result, plan.points, by_index, clock).to_dict())

        if by_index:
            show_partial()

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
            show_partial()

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
                task,
                result,
                workers=workers,
                scheduler=scheduler,
                client=client,
            )
        if results.backup_file is not None:
            kept = _plural(survey(results.backup_file).finished, "finished point")
            result.notes.append(
                f"the previous {out_path} ({kept}) is kept as {results.backup_file}; "
                "the study started afresh"
            )
    result.points, result.pending = _split(plan.points, by_index)
    result.cancelled = bool(result.pending) and cancel is not None and cancel.is_set()
    if result.workers_lost and result.pending:
        result.notes.append(
            f"all workers died; {_plural(len(result.pending), 'point')} not run (resume continues)"
        )
    result.elapsed_s = time.perf_counter() - clock
    return result


def _split(
    points: Sequence[Point], by_index: Mapping[int, dict[str, Any]]
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """``(records in grid order, params of the points without one)``."""
    done = [by_index[i] for i in sorted(by_index)]
    return done, [dict(p.params) for p in points if p.index not in by_index]


def _so_far(
    result: StudyResult,
    points: Sequence[Point],
    by_index: Mapping[int, dict[str, Any]],
    clock: float,
) -> StudyResult:
    """The study as it stands: the records so far, the rest pending."""
    done, pending = _split(points, by_index)
    elapsed = time.perf_counter() - clock
    return dataclasses.replace(
        result, points=done, pending=pending, elapsed_s=elapsed, notes=list(result.notes)
    )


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


#: The cancel events of the studies running in this process, by run token.  A
#: point on a worker thread of this process (a threads cluster) stops on its
#: study's event; a point in a worker process finds none and runs to its end
#: (cancelling the study kills its own local worker processes instead).
_CANCEL_EVENTS: dict[str, threading.Event] = {}


def _point_here(
    token: str, data: dict[str, Any], settings: dict[str, Any], *, params: dict[str, Any]
) -> dict[str, Any]:
    """`run_point` with the cancel event of study `token`, if it runs in this process."""
    return run_point(data, settings, params=params, cancel=_CANCEL_EVENTS.get(token))


def _call(
    task: Callable[..., dict[str, Any]],
    data: dict[str, Any],
    settings: dict[str, Any],
    params: dict[str, Any],
) -> dict[str, Any]:
    """What a Dask task runs: ``task(data, settings, params=params)``."""
    return task(data, settings, params=params)


def _run_dask(
    todo: list[tuple[Point, str]],
    settings: dict[str, Any],
    accept: Callable[[Point, dict[str, Any], str], None],
    begin: Callable[[], None],
    counts: _Counts,
    cancel: threading.Event | None,
    task: Callable[..., dict[str, Any]] | None,
    result: StudyResult,
    *,
    workers: int | None,
    scheduler: str | None,
    client: Any,
) -> None:
    """Run the points on Dask; `run_point` (no `task`) stops on `cancel` in this process."""
    token = os.urandom(4).hex()
    if cancel is not None:
        _CANCEL_EVENTS[token] = cancel
    try:
        _run_dask_points(
            todo,
            settings,
            accept,
            begin,
            counts,
            cancel,
            task or functools.partial(_point_here, token),
            result,
            token,
            workers=workers,
            scheduler=scheduler,
            client=client,
        )
    finally:
        _CANCEL_EVENTS.pop(token, None)


def _run_dask_points(
    todo: list[tuple[Point, str]],
    settings: dict[str, Any],
    accept: Callable[[Point, dict[str, Any], str], None],
    begin: Callable[[], None],
    counts: _Counts,
    cancel: threading.Event | None,
    task: Callable[..., dict[str, Any]],
    result: StudyResult,
    token: str,
    *,
    workers: int | None,
    scheduler: str | None,
    client: Any,
) -> None:
    from concurrent.futures import CancelledError

    from distributed import KilledWorker, as_completed

    if cancel is not None and cancel.is_set():
        return
    dask_client, stack = cluster._connect(workers, scheduler, client, result, cancel)
    with stack:
        cluster._wait_for_workers(dask_client, cancel)
        if cancel is not None and cancel.is_set():
            return
        cluster._check_workers(dask_client, result)
        begin()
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
        poll = min(1.0, cluster.WORKER_WAIT / 4)
        alive_at = time.monotonic()  # the last time the scheduler had a worker
        waiting = as_completed(list(pending), loop=dask_client.loop)
        try:
            while pending:
                if cancel is not None and cancel.is_set():
                    break
                batch = waiting.next_batch(block=False)
                if not batch:
                    now = time.monotonic()
                    if now - threads_at > poll:
                        threads_at = now
                        alive = cluster.alive_threads(dask_client)
                        if alive:
                            threads, alive_at = alive, now
                        elif now - alive_at > cluster.WORKER_WAIT:
                            # every worker died (or the scheduler is gone): the
                            # pending tasks would wait for ever; stop, keep what is done
                            result.workers_lost = True
                            break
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
