"""One study point: the open-loop stability and the robust design of one session.

`run_point` is what a Dask worker runs: a pure function of plain data (the
session dictionary and the study settings) returning one record (a plain
dictionary, the line the results file stores).  It is top-level in this
module so that workers import it by name, ``core.study.point.run_point``.
"""

from __future__ import annotations

import os
import socket
import threading
import time
import traceback
from collections.abc import Mapping
from typing import Any

from core.errors import Cancelled, InputError, NumericalError
from core.jsonsafe import finite_or_none
from core.session import Session, validate
from core.study.provenance import engine_version, point_fingerprint, raw_fingerprint
from core.study.settings import design_problems, normalize_settings, resolve_settings
from core.threads import blas_threads, current_blas_threads

#: Failure kinds of a record: ``input`` and ``numerical`` come from the point
#: itself (the same parameters fail again), ``error`` is an unexpected
#: exception, ``worker`` is the infrastructure (a worker died, the scheduler
#: cancelled or lost the task).  `RETRY_KINDS` are run again by a resume.
FAILURE_KINDS = ("input", "numerical", "error", "worker")
RETRY_KINDS = ("worker",)


def blank_record(params: Mapping[str, Any] | None) -> dict[str, Any]:
    """A record of ``params`` with every field empty, ``"failed"`` until filled in."""
    return {
        "fingerprint": None,
        "params": dict(params or {}),
        "status": "failed",
        "error": None,
        "error_kind": None,
        "flutter": None,
        "divergence": None,
        "speeds": [],
        "gamma": [],
        "gamma_min": [],
        "evaluated": [],
        "target_gamma": None,
        "target_speed": None,
        "target_kind": None,
        "target_note": None,
        "speed_limit": None,
        "limited_by": None,
        "limited_by_text": None,
        "open_loop_limit": None,
        "settings": None,
        "timings": {},
        "worker": f"{socket.gethostname()}:{os.getpid()}",
        "blas_threads": None,
        "engine": engine_version(),
    }


def error_text(exc: BaseException) -> str:
    """The message of an engine error; other exceptions with their type."""
    text = str(exc).strip()
    if isinstance(exc, InputError | NumericalError) and text:
        return text
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def failure_kind(exc: BaseException) -> str:
    """The `FAILURE_KINDS` entry of an exception raised by a point."""
    if isinstance(exc, InputError):
        return "input"
    if isinstance(exc, NumericalError):
        return "numerical"
    return "error"


def run_point(
    data: Mapping[str, Any],
    settings: Mapping[str, Any] | None = None,
    *,
    params: Mapping[str, Any] | None = None,
    cancel: threading.Event | None = None,
) -> dict[str, Any]:
    """Run one grid point: open-loop stability and robust design of a session.

    A pure function of plain data, safe to ship to a Dask worker: it
    validates ``data``, limits BLAS to one thread (`blas_threads`), runs
    `core.stability.run_stability` (``settings["model"]``, default the bridge
    ``"fe"``; ``cross_check=False``) over ``stability_speeds`` (default
    ``analysis.speeds``) for the first flutter and divergence speeds, and
    the limit search of `core.control.LimitSearch` (``design``, ``speeds``,
    ``gamma_factor``, ``order``; defaults from ``control``): the speed up to
    which the robustness index stays at or below ``target_gamma``, designing
    only the speeds that answer needs.

    Parameters
    ----------
    data
        The session as plain data.
    settings
        Study settings (`normalize_settings`); ``None`` for the session's own.
    params
        The varied keys of this point, echoed in the record.
    cancel
        Passed to the computations (in-process runs only); when set, the
        `Cancelled` exception propagates instead of a record.

    Returns
    -------
    dict
        ``fingerprint`` (`point_fingerprint`), ``params``, ``status`` (``"ok"``
        or ``"failed"``), ``error`` (text or ``None``), ``error_kind`` (one of
        `FAILURE_KINDS` or ``None``), ``flutter``, ``divergence`` (m/s or
        ``None``: none found in the sweep), ``speeds`` (m/s), ``gamma`` (the
        implemented controller's index per speed, ``None``: no stabilising
        controller, or a speed not designed), ``evaluated`` (the speeds
        designed), ``gamma_min``, ``target_gamma``, ``target_speed`` (m/s or
        ``None``), ``target_kind``, ``target_note``; with the ``envelope``
        setting the operating envelope's ``speed_limit`` (m/s or ``None``),
        ``limited_by``, ``limited_by_text`` and ``open_loop_limit`` (m/s; all
        ``None`` without it); ``settings`` (resolved),
        ``timings`` (s), ``worker`` (host:pid), ``blas_threads``, ``engine``.
        Every exception but `Cancelled` becomes a failed record; a stage that
        fails does not stop the other (the stability values survive a failed
        design).
    """
    clock = time.perf_counter()
    record = blank_record(params)
    errors: list[tuple[str, BaseException]] = []
    with blas_threads(1):
        try:
            session = validate(data)
            resolved = resolve_settings(session, normalize_settings(settings))
            record["fingerprint"] = point_fingerprint(session, resolved)
            record["settings"] = {k: v for k, v in resolved.items() if "speeds" not in k}
            sweep = resolved["stability_speeds"]
            record["settings"]["stability_speeds"] = {
                "start": sweep[0],
                "stop": sweep[-1],
                "count": len(sweep),
            }
            record["target_gamma"] = resolved["target_gamma"]
            problems = design_problems(session, resolved)
        except Cancelled:
            raise
        except Exception as exc:
            record["fingerprint"] = record["fingerprint"] or raw_fingerprint(data, settings)
            errors.append(("", exc))
            session = None
        if session is not None:

            def design(record, session, resolved, cancel):
                if problems:
                    raise InputError(problems)
                _robust(record, session, resolved, cancel)

            stages = [("stability", _stability), ("design", design)]
            if resolved["envelope"]:
                stages.append(("envelope", _envelope))
            for name, run in stages:
                # a stage that fails does not stop the others (the stability values
                # survive a failed design)
                stage = time.perf_counter()
                try:
                    run(record, session, resolved, cancel)
                except Cancelled:
                    raise
                except Exception as exc:
                    errors.append((name, exc))
                record["timings"][f"{name}_s"] = round(time.perf_counter() - stage, 4)
        record["blas_threads"] = current_blas_threads()
    if errors:
        record["status"] = "failed"
        record["error_kind"] = failure_kind(errors[0][1])
        record["error"] = "; ".join(
            f"{stage}: {error_text(exc)}" if stage else error_text(exc) for stage, exc in errors
        )
        unexpected = [exc for _, exc in errors if failure_kind(exc) == "error"]
        if unexpected:
            trace = "".join(traceback.format_exception(unexpected[0]))
            record["traceback"] = trace[-2000:]
    else:
        record["status"] = "ok"
    record["timings"]["total_s"] = round(time.perf_counter() - clock, 4)
    return record


def _stability(
    record: dict[str, Any],
    session: Session,
    resolved: Mapping[str, Any],
    cancel: threading.Event | None,
) -> None:
    from core.stability import run_stability

    result = run_stability(
        session,
        model=resolved["model"],
        speeds=resolved["stability_speeds"],
        cancel=cancel,
        cross_check=False,
    )
    for kind in ("flutter", "divergence"):
        critical = result.first(kind)
        record[kind] = None if critical is None else finite_or_none(critical.speed)


def _robust(
    record: dict[str, Any],
    session: Session,
    resolved: Mapping[str, Any],
    cancel: threading.Event | None,
) -> None:
    """The point's target speed, searched (`core.control.limit_search`): the design
    speeds bracket the crossing of ``target_gamma`` and bisection resolves it.  Gamma
    is recorded at the design speeds computed (``evaluated``), ``None`` elsewhere."""
    import core.control as control  # looked up here, so a test can replace the search

    request = control.design_request(
        session,
        design=resolved["design"],
        gamma_factor=resolved["gamma_factor"],
        order=resolved["order"],  # None here: control.order is null too, no reduction
    )
    speeds = [float(u) for u in control.resolve_speeds(session, resolved["speeds"])]
    search = control.LimitSearch(speeds, resolved["target_gamma"])
    # one process: the study's points already run side by side on its workers
    control.search_limits(session, [request], [search], workers=1, cancel=cancel)
    measured = [search.grid_probes[i] for i in sorted(search.grid_probes)]
    record["speeds"] = speeds
    record["gamma"] = [finite_or_none(g) for g in search.gamma()]
    record["gamma_min"] = [finite_or_none(g) for g in search.gamma_min()]
    record["evaluated"] = search.evaluated()
    limit, kind, note = search.answer()
    record["target_speed"] = limit
    record["target_kind"] = kind
    record["target_note"] = note
    if measured and all(p.gamma is None for p in measured):
        raise NumericalError(
            "no stabilising controller at the design speeds tried "
            f"({', '.join(f'{p.speed:g}' for p in measured)} m/s)"
        )


def _envelope(
    record: dict[str, Any],
    session: Session,
    resolved: Mapping[str, Any],
    cancel: threading.Event | None,
) -> None:
    from core.envelope import run_envelope

    # one process: the study's points already run side by side on its workers
    result = run_envelope(
        session, gamma_factor=resolved["gamma_factor"], workers=1, cancel=cancel
    ).to_dict()
    for key in ("speed_limit", "limited_by", "limited_by_text", "open_loop_limit"):
        record[key] = result.get(key)
