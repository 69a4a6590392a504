"""Robust designs along the wind speed (paper Figs 15a and 16): one design per
speed, the open-loop critical speeds of the same model and, for the section
design, the session's user compensator.

The reported ``gamma`` is the achieved index of each controller on the plant
it is closed around; ``None`` marks "no stabilising controller"
(`core.control.design`).  Method notes and measured numbers:
``docs/method-robust.md``.
"""

from __future__ import annotations

import dataclasses
import os
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from core.control.compensators import compensator_sweep, has_compensator, resolve_compensator
from core.control.controller_file import GivenController
from core.control.costs import design_cost, open_loop_cost
from core.control.design import (
    FEEDBACK,
    DesignedController,
    design_at,
    gamma_text,
    reduction_summary,
)
from core.control.open_loop import OpenLoopCritical, open_loop_critical, open_loop_speeds
from core.control.request import DesignRequest, design_request, resolve_speeds
from core.errors import NumericalError
from core.progress import Phases, Progress
from core.progress import check_cancel as _check_cancel
from core.result import Result
from core.session import Session


@dataclass(frozen=True)
class RobustResult(Result):
    """Robust designs along the wind speed (paper Figs 15a and 16).

    Per-speed lists share the order of ``speeds``; ``None`` marks "no
    stabilising controller" (or a value that could not be computed).

    Attributes
    ----------
    design, model : str
        The design and the plant the indices are measured on.
    factor : float
        ``gamma_factor``.
    order : int or None
        Requested reduced order (per-element compensator for ``"diagonal"``).
    speeds : list of float
        Wind speeds (m/s), ascending.
    gamma : list of float or None
        Achieved index of the full controller.
    gamma_design : list of float or None
        Synthesis level ``factor * gamma_min`` of the synthesis plant.
    gamma_min : list of float or None
        Optimal index of the plant measured on.
    gamma_reduced : list or None
        Achieved index of the reduced controller (``None`` without ``order``).
    gamma_open_loop : list of float or None
        Index with ``K = 0`` (``None`` where the open loop is unstable).
    gamma_compensator : list or None
        The session's user compensator on the section plant (``"section"``
        design with ``control.trail_num ...`` set), else ``None``.
    controller_order, reduced_order : list of int or None
        States of the full and reduced controllers applied to the plant.
    reduction : list of dict or None
        Per speed: original and kept order, error bound ``2 sum(discarded
        Hankel SVs)`` (rad/rad), largest discarded Hankel SV.
    open_loop_unstable : list of int
        Unstable poles of the open-loop plant at each speed.
    flap_count : int or None
        Flapped elements of the bridge plant (``None`` for the section).
    flapped_elements : list of dict
        ``index, x_start, x_end, x_mid`` (m) of each flapped element.
    open_loop : OpenLoopCritical or None
        Open-loop critical speeds of the same model.
    notes : list of str
    timings : dict
        ``total_s``, ``open_loop_s``, ``per_speed_s`` (list) and the sums of
        ``synthesis_s``, ``index_s``, ``reduction_s``.
    exported : list of str
        Files written to ``export_dir``.
    controller_file : str or None
        The file of a controller evaluated instead of the design
        (``robust_sweep(controller=...)``); ``gamma_design`` is then ``None``.
    """

    design: str
    model: str
    factor: float
    order: int | None
    speeds: list[float]
    gamma: list[float | None]
    gamma_design: list[float | None]
    gamma_min: list[float | None]
    gamma_reduced: list[float | None] | None
    gamma_open_loop: list[float | None]
    gamma_compensator: list[float | None] | None
    controller_order: list[int | None]
    reduced_order: list[int | None] | None
    reduction: list[dict[str, Any] | None] | None
    open_loop_unstable: list[int | None]
    flap_count: int | None
    flapped_elements: list[dict[str, Any]]
    open_loop: OpenLoopCritical | None
    notes: list[str] = field(default_factory=list)
    timings: dict[str, Any] = field(default_factory=dict)
    exported: list[str] = field(default_factory=list)
    compensator: dict[str, Any] | None = None
    controller_file: str | None = None

    @property
    def effective_gamma(self) -> list[float | None]:
        """The implemented controller's index: ``gamma_reduced`` if reduced, else ``gamma``."""
        return self.gamma if self.gamma_reduced is None else self.gamma_reduced

    def to_dict(self) -> dict[str, Any]:
        return {
            "design": self.design,
            "model": self.model,
            "feedback": FEEDBACK,
            "gamma_factor": self.factor,
            "order": self.order,
            "speeds": self.speeds,
            "gamma": self.gamma,
            "gamma_design": self.gamma_design,
            "gamma_min": self.gamma_min,
            "gamma_reduced": self.gamma_reduced,
            "gamma_open_loop": self.gamma_open_loop,
            "gamma_compensator": self.gamma_compensator,
            "compensator": self.compensator,
            "controller_order": self.controller_order,
            "reduced_order": self.reduced_order,
            "reduction": self.reduction,
            "open_loop_unstable": self.open_loop_unstable,
            "flap_count": self.flap_count,
            "flapped_elements": self.flapped_elements,
            "open_loop": None if self.open_loop is None else self.open_loop.to_dict(),
            "notes": self.notes,
            "timings": self.timings,
            "exported": self.exported,
            "controller_file": self.controller_file,
        }


def robust_sweep(
    session: Session,
    *,
    design: str | None = None,
    speeds: Sequence[float] | None = None,
    flaps: int | None = None,
    coverage: float | None = None,
    gamma_factor: float | None = None,
    order: int | None = None,
    export_dir: str | os.PathLike[str] | None = None,
    controller: GivenController | None = None,
    workers: int | None = None,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> RobustResult:
    """Design a robust controller at every wind speed and report its robustness.

    Parameters
    ----------
    session
        Validated session (``aero.theory`` thin-aerofoil).
    design
        ``"section"``, ``"diagonal"`` or ``"fe"`` (see the module notes);
        default ``control.design``.
    speeds
        Wind speeds (m/s, > 0); default ``control.speeds``.  Sorted.
    flaps, coverage
        Flapped-element count or main-span fraction (not both); default the
        session's ``flaps`` block.  Ignored by the ``"section"`` design
        except for the flap widths.
    gamma_factor
        ``gamma_design = factor * gamma_min``; default ``control.gamma_factor``.
    order
        Balanced-truncation order (>= 1); default ``control.order``.
    export_dir
        Folder (created) for ``plant_U{speed:g}.npz`` and
        ``controller_U{speed:g}.npz`` (+ ``controller_reduced_...``) per
        speed, each also as ``.mat``.
    controller
        A controller from a file (`core.control.controller_file`) evaluated
        at every speed instead of the design: its achieved index on each
        speed's plant (``None`` where it does not stabilise the loop).
    workers
        Processes designing in parallel (`core.control.pool.DesignPool`);
        default one per core (at most ``$FLAPTUI_WORKERS``), 1 designs in
        this process.  The result does not depend on it.
    progress
        ``progress(done, total, text)`` through the open-loop stability sweep,
        after every design and through the compensator's sweep; ``total`` is
        the whole job's in estimated CPU milliseconds (`core.control.costs`).
    cancel
        Checked through the open-loop sweep and inside every design
        (`core.control.design.design_at`).

    Returns
    -------
    RobustResult

    Raises
    ------
    InputError
        A bad request (naming the key).
    Cancelled
        ``cancel`` was set.
    """
    request = design_request(
        session,
        design=design,
        flaps=flaps,
        coverage=coverage,
        gamma_factor=gamma_factor,
        order=order,
        controller=controller,
    )
    values = resolve_speeds(session, speeds)
    compensator = has_compensator(session) and request.design == "section"
    if compensator:
        resolve_compensator(session)  # a half-given compensator fails before the long work
    _check_cancel(cancel)
    stop = max(values)
    phases = Phases(
        progress,
        [
            ("open loop", open_loop_cost(session, request.model, len(open_loop_speeds(stop)))),
            ("designs", len(values) * design_cost(session, request.design, request.flaps.count)),
            ("compensator", len(values) * design_cost(session, "section") if compensator else 0),
        ],
    )
    phases.report("open loop", 0, 1, f"open-loop stability of the {request.model} model")
    clock = time.perf_counter()
    critical = open_loop_critical(
        session,
        request.model,
        stop,
        flaps=request.flaps,
        progress=phases.part("open loop", "open loop: "),
        cancel=cancel,
    )
    open_loop_s = time.perf_counter() - clock
    designs = phases.part("designs")
    result = sweep_designs(
        session, request, values, critical, export_dir, designs, cancel, workers
    )
    if request.design == "section" and (flaps is not None or coverage is not None):
        result.notes.insert(0, "flaps/coverage: not used by the section design (one flap pair)")
    timings = dict(result.timings, open_loop_s=round(open_loop_s, 4))
    timings["total_s"] = round(timings["total_s"] + open_loop_s, 4)
    if compensator:
        comp = compensator_sweep(
            session, values, progress=phases.part("compensator"), cancel=cancel
        )
        timings["compensator_s"] = comp.timings["total_s"]
        phases.finish(f"{request.design} designs at {len(values)} speeds")
        return dataclasses.replace(
            result,
            gamma_compensator=comp.gamma,
            compensator=comp.compensator.to_dict(),
            notes=result.notes + comp.notes,
            timings=timings,
        )
    phases.finish(f"{request.design} designs at {len(values)} speeds")
    return dataclasses.replace(result, timings=timings)


@dataclass
class _Columns:
    """Per-speed values collected by `sweep_designs`."""

    gamma: list = field(default_factory=list)
    gamma_design: list = field(default_factory=list)
    gamma_min: list = field(default_factory=list)
    gamma_reduced: list = field(default_factory=list)
    gamma_open_loop: list = field(default_factory=list)
    controller_order: list = field(default_factory=list)
    reduced_order: list = field(default_factory=list)
    reduction: list = field(default_factory=list)
    unstable: list = field(default_factory=list)
    per_speed: list = field(default_factory=list)

    def add(self, d: DesignedController | None) -> None:
        if d is None:
            for column in (
                self.gamma,
                self.gamma_design,
                self.gamma_min,
                self.gamma_reduced,
                self.gamma_open_loop,
                self.controller_order,
                self.reduced_order,
                self.reduction,
                self.unstable,
            ):
                column.append(None)
            return
        self.gamma.append(d.gamma)
        self.gamma_design.append(d.gamma_design)
        self.gamma_min.append(d.gamma_min)
        self.gamma_reduced.append(d.gamma_reduced)
        self.gamma_open_loop.append(d.gamma_open_loop)
        self.controller_order.append(d.controller_order)
        self.reduced_order.append(d.reduced_order)
        self.reduction.append(reduction_summary(d.reduction))
        self.unstable.append(len(d.plant.unstable_poles()))


def _design_or_note(
    session: Session, request: DesignRequest, speed: float, cancel: threading.Event | None
) -> tuple[DesignedController | str, float]:
    """The design at ``speed``, or why there is none; and its seconds (in a worker)."""
    clock = time.perf_counter()
    try:
        designed: DesignedController | str = design_at(session, request, speed, cancel=cancel)
    except NumericalError as exc:  # reported as a note: the other speeds go on
        designed = str(exc)
    return designed, time.perf_counter() - clock


def sweep_designs(
    session: Session,
    request: DesignRequest,
    speeds: list[float],
    critical: OpenLoopCritical | None,
    export_dir: str | os.PathLike[str] | None,
    progress: Progress | None,
    cancel: threading.Event | None,
    workers: int | None = 1,
) -> RobustResult:
    """The per-speed loop of `robust_sweep`: a design at every speed.

    ``request`` and ``speeds`` are already validated (`design_request`,
    `resolve_speeds`); ``critical`` is stored as the result's ``open_loop``.
    A speed whose synthesis fails gives ``None`` values and a note.  The
    designs run in ``workers`` processes (`core.control.pool.DesignPool`;
    ``None``: one per core) and are taken in the order of ``speeds``, so the
    result, the notes, the exported files and the progress do not depend on
    the workers.
    """
    from core.control.pool import DesignPool

    cols = _Columns()
    notes: list[str] = []
    exported: list[str] = []
    sums = {"synthesis_s": 0.0, "index_s": 0.0, "reduction_s": 0.0, "plant_s": 0.0}
    elements: list[dict[str, Any]] = []
    flap_count: int | None = None
    start = time.perf_counter()
    _check_cancel(cancel)
    calls = [(session, request, speed) for speed in speeds]
    with DesignPool(workers) as pool:
        designs = pool.in_order(_design_or_note, calls, cancel)
        for i, (speed, (d, seconds)) in enumerate(zip(speeds, designs, strict=True)):
            cols.add(d if isinstance(d, DesignedController) else None)
            cols.per_speed.append(round(seconds, 4))
            if not isinstance(d, DesignedController):
                notes.append(f"{speed:g} m/s: no controller ({d})")
            else:
                notes.extend(d.notes)
                for key in ("synthesis", "index", "reduction", "plant"):
                    sums[f"{key}_s"] += d.timings.get(key, 0.0)
                if request.model == "fe" and flap_count is None:
                    elements = [e.to_dict() for e in d.plant.flapped_elements]
                    flap_count = len(elements)
                if export_dir is not None:
                    exported.extend(str(p) for p in d.export(export_dir))
            if progress:
                g = d.active_gamma if isinstance(d, DesignedController) else None
                text = f"{request.title} at {speed:g} m/s: gamma {gamma_text(g)}"
                progress(i + 1, len(speeds), text)
    reduced = request.order is not None
    return RobustResult(
        design=request.design,
        model=request.model,
        factor=request.factor,
        order=request.order,
        speeds=list(speeds),
        gamma=cols.gamma,
        gamma_design=cols.gamma_design,
        gamma_min=cols.gamma_min,
        gamma_reduced=cols.gamma_reduced if reduced else None,
        gamma_open_loop=cols.gamma_open_loop,
        gamma_compensator=None,
        controller_order=cols.controller_order,
        reduced_order=cols.reduced_order if reduced else None,
        reduction=cols.reduction if reduced else None,
        open_loop_unstable=cols.unstable,
        flap_count=flap_count,
        flapped_elements=elements,
        open_loop=critical,
        notes=notes,
        timings={
            "total_s": round(time.perf_counter() - start, 4),
            "per_speed_s": cols.per_speed,
            **{k: round(v, 4) for k, v in sums.items()},
        },
        exported=exported,
        controller_file=None if request.controller is None else request.controller.path,
    )


__all__ = ["RobustResult", "robust_sweep", "sweep_designs"]
