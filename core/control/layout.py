"""The flap-layout study (paper Fig. 16c): the robustness index against wind
speed for several flap counts, and the speed up to which each layout meets a
robustness target (the reading rule of `limit_speed`).
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from core.control.costs import design_cost, open_loop_cost
from core.control.open_loop import OpenLoopCritical, open_loop_critical, open_loop_speeds
from core.control.request import design_request, resolve_speeds
from core.control.sweep import sweep_designs
from core.errors import InputError, Problem
from core.progress import Phases, Progress
from core.progress import check_cancel as _check_cancel
from core.result import Result
from core.session import Session, check_key
from core.structure import deck_line


@dataclass(frozen=True)
class LayoutRow(Result):
    """One flap layout of a layout study.

    Attributes
    ----------
    count : int
        Flapped elements.
    coverage : float
        Fraction of the main-span elements flapped.
    gamma : list of float or None
        The implemented controller's index at each speed (reduced one when
        ``order`` is set).
    gamma_min : list of float or None
    limit_speed : float or None
        Highest wind speed (m/s) up to which ``gamma <= target`` (reading
        rule in `limit_speed`); ``None`` when the lowest speed already fails.
    limit_kind : str
        ``"interpolated"``, ``"last-speed"`` (next speed has no stabilising
        controller), ``"whole-range"`` (target met at every speed: the limit
        is at least the last speed) or ``"none"``.
    """

    count: int
    coverage: float
    elements: list[dict[str, Any]]
    gamma: list[float | None]
    gamma_min: list[float | None]
    limit_speed: float | None
    limit_kind: str
    note: str

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def limit_speed(
    speeds: Sequence[float], gamma: Sequence[float | None], target: float
) -> tuple[float | None, str, str]:
    """Highest speed up to which ``gamma`` stays at or below ``target``.

    Read from the lowest speed upward: the last speed before ``gamma`` first
    exceeds ``target`` or becomes ``None``.  When the next value is a
    number above the target, the crossing is interpolated linearly between
    the two speeds; when it is ``None`` (no stabilising controller) the
    last good speed is returned as it is.

    Returns
    -------
    (speed, kind, note)
        ``kind`` as in `LayoutRow.limit_kind`; ``speed`` is ``None`` for ``"none"``.
    """
    for j, g in enumerate(gamma):
        if g is not None and g <= target:
            continue
        if j == 0:
            return None, "none", f"gamma above {target:g} already at {speeds[0]:g} m/s"
        u0, u1, g0 = speeds[j - 1], speeds[j], gamma[j - 1]
        if g is None:
            return (
                float(u0),
                "last-speed",
                f"no stabilising controller at {u1:g} m/s; limit is the last good speed",
            )
        u = u0 + (target - g0) / (g - g0) * (u1 - u0)
        return (
            round(float(u), 4),
            "interpolated",
            f"gamma crosses {target:g} between {u0:g} and {u1:g} m/s (linear interpolation)",
        )
    return (
        float(speeds[-1]),
        "whole-range",
        f"gamma <= {target:g} at every speed up to {speeds[-1]:g} m/s",
    )


@dataclass(frozen=True)
class LayoutResult(Result):
    """Robustness against wind speed for several flap layouts (paper Fig. 16c).

    Attributes
    ----------
    design : str
        ``"fe"`` or ``"diagonal"``.
    target_gamma : float
    speeds : list of float
    rows : list of LayoutRow
        One per flap count, in the order given.
    open_loop : OpenLoopCritical or None
        The bridge's open-loop critical speeds (the same for every layout of
        integral flaps).
    """

    design: str
    target_gamma: float
    factor: float
    order: int | None
    speeds: list[float]
    rows: list[LayoutRow]
    open_loop: OpenLoopCritical | None
    notes: list[str] = field(default_factory=list)
    timings: dict[str, Any] = field(default_factory=dict)

    def smallest(self, required_speed: float) -> LayoutRow | None:
        """The layout with fewest flaps whose limit speed is at least ``required_speed``."""
        good = [
            r for r in self.rows if r.limit_speed is not None and r.limit_speed >= required_speed
        ]
        return min(good, key=lambda r: r.count) if good else None

    def to_dict(self) -> dict[str, Any]:
        return {
            "design": self.design,
            "target_gamma": self.target_gamma,
            "gamma_factor": self.factor,
            "order": self.order,
            "speeds": self.speeds,
            "rows": [r.to_dict() for r in self.rows],
            "open_loop": None if self.open_loop is None else self.open_loop.to_dict(),
            "reading_rule": (
                "from the lowest speed upward, the last speed before gamma first exceeds "
                "the target or has no stabilising controller; a crossing to a finite gamma "
                "is interpolated linearly"
            ),
            "notes": self.notes,
            "timings": self.timings,
        }


def layout_study(
    session: Session,
    counts: Sequence[int],
    *,
    speeds: Sequence[float] | None = None,
    target_gamma: float | None = None,
    design: str | None = None,
    gamma_factor: float | None = None,
    order: int | None = None,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
    partial: Callable[[dict[str, Any]], None] | None = None,
) -> LayoutResult:
    """Robustness index against speed for each flap count, and its limit speed.

    Parameters
    ----------
    session
        Validated session.
    counts
        Flapped-element counts (each <= the main-span elements).
    speeds
        Wind speeds (m/s); default ``control.speeds``.
    target_gamma
        Robustness target (> 1, checked as ``control.target_gamma``); default
        ``control.target_gamma``.
    design
        ``"fe"`` or ``"diagonal"``, checked as ``control.layout_design``;
        default ``control.layout_design``.
    gamma_factor, order
        As in `robust_sweep`; with ``order`` the reduced controller's index
        is the one judged.
    progress, cancel
        ``progress(done, total, text)`` through the open-loop sweep and after
        every design (``total`` in estimated CPU milliseconds,
        `core.control.costs`: every count and speed alike); ``cancel`` is
        checked through the open-loop sweep and inside every design.
    partial
        ``partial(data)`` after each flap count: ``data`` has the shape of
        the final ``to_dict()`` with the rows done so far, and ``pending``,
        the counts still to come (the final result has no ``pending``).
    """
    design = (
        session.control.layout_design
        if design is None
        else check_key("control.layout_design", design)
    )
    target = (
        session.control.target_gamma
        if target_gamma is None
        else check_key("control.target_gamma", target_gamma)
    )
    if not counts:
        raise InputError(Problem("control.layout_counts", "no flap counts given"))
    requests = [
        design_request(session, design=design, flaps=c, gamma_factor=gamma_factor, order=order)
        for c in counts
    ]
    values = resolve_speeds(session, speeds)
    _check_cancel(cancel)
    stop = max(values)
    phases = Phases(
        progress,
        [("open loop", open_loop_cost(session, "fe", len(open_loop_speeds(stop))))]
        + [
            (f"count {n}", len(values) * design_cost(session, design, r.flaps.count))
            for n, r in enumerate(requests)
        ],
    )
    phases.report("open loop", 0, 1, "open-loop stability of the fe model")
    start = time.perf_counter()
    critical = open_loop_critical(
        session, "fe", stop, progress=phases.part("open loop", "open loop: "), cancel=cancel
    )
    rows: list[LayoutRow] = []
    notes: list[str] = []
    n_main = _main_elements(session)

    def result_so_far() -> LayoutResult:
        return LayoutResult(
            design=design,
            target_gamma=target,
            factor=requests[0].factor,
            order=requests[0].order,
            speeds=values,
            rows=list(rows),
            open_loop=critical,
            notes=list(notes),
            timings={"total_s": round(time.perf_counter() - start, 4)},
        )

    for n, request in enumerate(requests):
        step = phases.part(f"count {n}", f"{request.flaps.count} flaps: ")
        result = sweep_designs(session, request, values, None, None, step, cancel)
        gamma = result.effective_gamma
        limit, kind, note = limit_speed(values, gamma, target)
        rows.append(
            LayoutRow(
                count=request.flaps.count,
                coverage=round(request.flaps.count / n_main, 4),
                elements=result.flapped_elements,
                gamma=gamma,
                gamma_min=result.gamma_min,
                limit_speed=limit,
                limit_kind=kind,
                note=note,
            )
        )
        notes.extend(f"{request.flaps.count} flaps: {t}" for t in result.notes)
        if partial is not None:
            pending = [r.flaps.count for r in requests[n + 1 :]]
            partial(result_so_far().to_dict() | {"pending": pending})
    phases.finish(f"{len(rows)} flap counts at {len(values)} speeds")
    return result_so_far()


def _main_elements(session: Session) -> int:
    return len(deck_line(session).mesh.main_elements())


__all__ = ["LayoutResult", "LayoutRow", "layout_study", "limit_speed"]
