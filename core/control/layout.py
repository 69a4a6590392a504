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
from core.control.limit_search import RESOLUTION, LimitSearch, Probe, limit_speed, search_limits
from core.control.open_loop import OpenLoopCritical, open_loop_critical, open_loop_speeds
from core.control.request import DesignRequest, design_request, resolve_speeds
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
        The implemented controller's index at each grid speed (reduced one
        when ``order`` is set); ``None`` where it does not stabilise or where
        the search did not need that speed (`evaluated`).
    gamma_min : list of float or None
    limit_speed : float or None
        Highest wind speed (m/s) up to which ``gamma <= target`` (reading
        rule in `limit_speed`); ``None`` when the lowest speed already fails.
    limit_kind : str
        ``"bisection"`` (the search: the highest speed shown to meet the
        target, the crossing within the resolution above it),
        ``"interpolated"`` or ``"last-speed"`` (``full_grid``: linear between
        grid speeds, or the next speed has no stabilising controller),
        ``"whole-range"`` (target met at every speed: the limit is at least
        the last speed) or ``"none"``.
    evaluated : list of float
        The grid speeds designed (all of them with ``full_grid``).
    probes : list of dict
        The bisection designs: speed, passes, gamma (when measured),
        gamma_min, gamma_design, ``by`` ("index" or "bound").
    """

    count: int
    coverage: float
    elements: list[dict[str, Any]]
    gamma: list[float | None]
    gamma_min: list[float | None]
    limit_speed: float | None
    limit_kind: str
    note: str
    evaluated: list[float] = field(default_factory=list)
    probes: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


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
    resolution: float = RESOLUTION,
    full_grid: bool = False,
    workers: int | None = None,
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
    resolution
        Bisection resolution of each limit speed (m/s; `core.control.limit_search`):
        the grid brackets the crossing, bisection resolves it.
    full_grid
        Design at every grid speed and read the limit by linear interpolation
        (the method before the search; same answers within the grid's bracket).
    workers
        Processes designing in parallel (`core.control.pool`); default one per
        core, 1 designs in this process.  The results do not depend on it.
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
    searches = [LimitSearch(values, target, resolution, full_grid) for _ in requests]
    per_design = [design_cost(session, design, r.flaps.count) for r in requests]
    budget = sum(s.expected() * c for s, c in zip(searches, per_design, strict=True))
    phases = Phases(
        progress,
        [
            ("open loop", open_loop_cost(session, "fe", len(open_loop_speeds(stop)))),
            ("designs", budget),
        ],
    )
    phases.report("open loop", 0, 1, "open-loop stability of the fe model")
    start = time.perf_counter()
    critical = open_loop_critical(
        session, "fe", stop, progress=phases.part("open loop", "open loop: "), cancel=cancel
    )
    rows: dict[int, LayoutRow] = {}
    notes: list[str] = []
    n_main = _main_elements(session)

    def result_so_far() -> LayoutResult:
        return LayoutResult(
            design=design,
            target_gamma=target,
            factor=requests[0].factor,
            order=requests[0].order,
            speeds=values,
            rows=[rows[n] for n in sorted(rows)],
            open_loop=critical,
            notes=list(notes),
            timings={
                "total_s": round(time.perf_counter() - start, 4),
                "designs": sum(s.designs for s in searches),
            },
        )

    def finish(n: int) -> None:
        search, request = searches[n], requests[n]
        limit, kind, note = search.answer()
        probes = [*search.grid_probes.values(), *search.probes]
        elements = next((list(p.elements) for p in probes if p.elements), [])
        rows[n] = LayoutRow(
            count=request.flaps.count,
            coverage=round(request.flaps.count / n_main, 4),
            elements=elements,
            gamma=search.gamma(),
            gamma_min=search.gamma_min(),
            limit_speed=limit,
            limit_kind=kind,
            note=note,
            evaluated=search.evaluated(),
            probes=[p.to_dict() for p in sorted(search.probes, key=lambda p: p.speed)],
        )
        notes.extend(f"{request.flaps.count} flaps: {t}" for t in search.notes)
        notes.extend(
            f"{request.flaps.count} flaps: {p.speed:g} m/s: {p.note}" for p in probes if p.note
        )
        if partial is not None:
            pending = [r.flaps.count for k, r in enumerate(requests) if k not in rows]
            partial(result_so_far().to_dict() | {"pending": pending})

    spent = 0.0

    def designed(n: int, probe: Probe) -> None:
        nonlocal spent
        spent += per_design[n]  # a design with more flaps costs more
        phases.report("designs", min(spent, budget), budget, _probe_words(requests[n], probe))

    designs = search_limits(
        session,
        requests,
        searches,
        workers=workers,
        cancel=cancel,
        on_probe=designed,
        on_done=finish,
    )
    phases.finish(f"{len(rows)} flap counts, {designs} designs")
    return result_so_far()


def _probe_words(request: DesignRequest, probe: Probe) -> str:
    """``"11 flaps: fe design at 64.5 m/s: gamma 2.34"`` (or what decided it)."""
    head = f"{request.flaps.count} flaps: {request.title} at {probe.speed:g} m/s"
    if probe.gamma is not None:
        return f"{head}: gamma {probe.gamma:.3g}"
    if probe.by == "bound":
        return f"{head}: " + ("meets" if probe.passes else "misses") + " the target (bounds)"
    return f"{head}: no stabilising controller"


def _main_elements(session: Session) -> int:
    return len(deck_line(session).mesh.main_elements())


__all__ = ["LayoutResult", "LayoutRow", "layout_study", "limit_speed"]
