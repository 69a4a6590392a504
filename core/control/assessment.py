"""What a designed controller can stand: its margins along the wind speed
(`run_margins`) and its failures at one speed (`run_faults`).

Both design the controller as the robust design does (`design_at`: the
session's design, flaps, ``gamma_factor`` and ``order``; the reduced
controller when an order is given) on the plant with the session's
``actuator`` block, and assess that loop:

* `run_margins`: at every speed, the delay margin and the disk margin of
  the loop (`core.control.margins.loop_margins`) next to the robustness
  index.  The controller is designed on the plant with the actuator's delay
  ``actuator.delay_s`` as its Padé approximation; the margins apply that
  delay exactly (the plant without the Padé, times ``exp(-i w tau)``), so
  ``delay_margin_s`` is the delay the loop can take *on top of it*.  The
  design model's Padé phase error at the critical frequency is reported
  (``pade_phase_error_deg``, with a note above `PADE_NOTE_DEG`).
* `run_faults`: every single failure of a flap pair or a pitch sensor (or
  every pair of them) at one speed (`core.control.faults.fault_cases`).

Method and checks: ``docs/method-actuator.md``.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from core.control.controller_file import GivenController
from core.control.costs import design_cost, size_scale
from core.control.design import DesignedController, design_at
from core.control.faults import FaultResult, check_case_count, fault_cases
from core.control.margins import LoopMargins, loop_margins
from core.control.pool import DesignPool
from core.control.request import design_request, resolve_speeds
from core.control.systems import SystemLike
from core.errors import NumericalError
from core.jsonsafe import finite_or_none
from core.plant import Plant, build_plant, check_speed, pade_coefficients
from core.progress import Phases, Progress, check_cancel
from core.result import Result
from core.session import Session

#: Measured CPU cost (s) of the margins of one loop with a 144-state plant and
#: controller (the 2400 m bridge, 11 flaps, fe design), one BLAS thread; it
#: grows about as the square of the plant's states.
MARGINS_COST = 0.3

#: Measured CPU cost (s) of one failure case with a 144-state plant and
#: controller (the eigenvalues of the 288-state loop and its index).
FAULT_CASE_COST = 0.08


#: Phase error (deg) of the design model's Padé delay at the critical
#: frequency above which the margins say so.
PADE_NOTE_DEG = 1.0


def _scaled(session: Session, cost: float) -> float:
    return cost * size_scale(session)


def _flap_count(designed: DesignedController) -> int:
    return max(1, len(designed.plant.flapped_elements))


def pade_phase_error_deg(delay: float, order: int, omega: float | None) -> float | None:
    """``|arg Pade(i w) + w tau|`` (deg) of the plant's delay model at ``omega`` (rad/s).

    ``None`` without a delay or a frequency.
    """
    if delay <= 0 or omega is None or not math.isfinite(omega):
        return None
    num, den = pade_coefficients(delay, order)
    value = np.polyval(num, 1j * omega) / np.polyval(den, 1j * omega)
    error = np.angle(value * np.exp(1j * omega * delay))
    return float(abs(math.degrees(error)))


@dataclass(frozen=True)
class MarginsResult(Result):
    """The margins of the designed loop at every wind speed.

    Per-speed lists share the order of ``speeds``; ``None`` marks a loop that
    is not stabilised (or a margin that does not exist: see
    ``delay_unbounded``).

    Attributes
    ----------
    speeds : list of float
        Wind speeds (m/s).
    design : str
    flaps : int
        Flapped elements of the loop (1 for the section).
    gamma : list of float or None
        Robustness index of the controller applied (reduced when asked).
    margins : list of LoopMargins or None
        ``None`` where no controller was designed or the loop is unstable.
    nominal_delay_s : float
        ``actuator.delay_s``, modelled in the plant; the delay margins are
        on top of it.
    pade_order : int
    servo : str
        ``ideal``, ``first-order`` or ``second-order``.
    notes : list of str
    timings : dict
        Seconds: ``design_s``, ``margins_s``, ``total_s``.
    """

    speeds: list[float]
    design: str
    flaps: int
    gamma: list[float | None]
    margins: list[LoopMargins | None]
    nominal_delay_s: float
    pade_order: int
    servo: str
    notes: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)

    def _column(self, part: str, key: str) -> list[Any]:
        return [None if m is None else getattr(m, part).to_dict()[key] for m in self.margins]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (``None`` where the loop is not stabilised, never NaN or inf)."""
        delay_freq = [None if m is None else finite_or_none(m.delay.omega) for m in self.margins]
        return {
            "speeds": self.speeds,
            "design": self.design,
            "flaps": self.flaps,
            "gamma": [finite_or_none(g) for g in self.gamma],
            "stable": [m is not None for m in self.margins],
            "delay_margin_s": self._column("delay", "delay_margin_s"),
            "delay_unbounded": [m is not None and m.delay.unbounded for m in self.margins],
            "delay_frequency_hz": self._column("delay", "frequency_hz"),
            "pade_phase_error_deg": [
                pade_phase_error_deg(self.nominal_delay_s, self.pade_order, w) for w in delay_freq
            ],
            "disk_margin": self._column("disk", "disk_margin"),
            "disk_margin_unstructured": self._column("disk", "disk_margin_unstructured"),
            "gain_margin_db": self._column("disk", "gain_margin_db"),
            "phase_margin_deg": self._column("disk", "phase_margin_deg"),
            "disk_frequency_hz": self._column("disk", "frequency_hz"),
            "disk_at": "input",
            "nominal_delay_s": self.nominal_delay_s,
            "pade_order": self.pade_order,
            "servo": self.servo,
            "notes": list(self.notes),
            "timings": {k: round(v, 4) for k, v in self.timings.items()},
        }


def _design(session, request, speed, notes, cancel) -> DesignedController | None:
    try:
        return design_at(session, request, speed, cancel=cancel)
    except NumericalError as exc:
        notes.append(f"{speed:g} m/s: no controller: {exc}")
        return None


def exact_delay_margins(
    session: Session,
    plant: Plant,
    controller: SystemLike,
    flaps,
    *,
    stable: bool | None = None,
) -> LoopMargins:
    """The margins of ``plant`` (a design plant, with the Padé delay) and ``controller``,
    with the actuator's delay exact.

    The controller was designed on the plant with the Padé delay; with a delay
    its nominal stability is that model's (the caller judged it), and the
    margins' frequency responses use the plant built again without the Padé
    (``flaps`` as `build_plant` takes them) and the exact ``exp(-i w tau)``, so
    a poor Padé (a long delay, a low order) does not make them optimistic.
    ``stable``: without a delay, the verdict already known (default: the
    eigenvalues of the loop).
    """
    delay = session.actuator.delay_s
    if delay <= 0:
        return loop_margins((plant.A, plant.B, plant.C, plant.D), controller, stable=stable)
    bare = build_plant(session, plant.speed, model=plant.model, flaps=flaps, delay=False)
    return loop_margins(bare.to_statespace(), controller, delay=delay, stable=True)


def pade_note(session: Session, speed: float, omega: float | None) -> str | None:
    """The note when the design model's Padé delay is more than `PADE_NOTE_DEG` off the
    exact delay at a loop's critical frequency ``omega`` (rad/s), else ``None``."""
    actuator = session.actuator
    error = pade_phase_error_deg(actuator.delay_s, actuator.pade_order, omega)
    if error is None or error <= PADE_NOTE_DEG:
        return None
    return (
        f"{speed:g} m/s: the design model's Padé delay (order {actuator.pade_order}) is "
        f"{error:.2g} deg off the exact delay at the critical frequency: the controller was "
        "designed on an inaccurate delay; raise actuator.pade_order"
    )


@dataclass(frozen=True)
class _AtSpeed:
    """One speed of `run_margins`, as a design process sends it back: the implemented
    controller's index (``None``: no stable loop), the flaps, the margins and the notes."""

    gamma: float | None
    flaps: int | None
    found: LoopMargins | None
    design_notes: tuple[str, ...]
    notes: tuple[str, ...]
    design_s: float
    margins_s: float


def _at_speed(session: Session, request, speed: float, cancel) -> _AtSpeed:
    """The design at ``speed`` and the margins of its loop (in a design process)."""
    notes: list[str] = []
    clock = time.perf_counter()
    designed = _design(session, request, speed, notes, cancel)
    design_s = time.perf_counter() - clock
    if designed is None or designed.active_gamma is None:
        if designed is not None:
            notes.append(f"{speed:g} m/s: the loop is not stabilised: no margins")
        return _AtSpeed(None, None, None, (), tuple(notes), design_s, 0.0)
    given = designed.notes if request.controller is not None else ()
    check_cancel(cancel)
    clock = time.perf_counter()
    found = _margins(session, request, designed)
    margins_s = time.perf_counter() - clock
    note = pade_note(session, speed, found.delay.omega)
    if note is not None:
        notes.append(note)
    notes.extend(f"{speed:g} m/s: {note}" for note in (*found.delay.notes, *found.disk.notes))
    flaps = _flap_count(designed)
    return _AtSpeed(
        designed.active_gamma, flaps, found, tuple(given), tuple(notes), design_s, margins_s
    )


def _margins(session: Session, request, designed: DesignedController) -> LoopMargins:
    """The margins of a stabilised design (`exact_delay_margins`)."""
    plant = designed.plant
    flaps = (
        request.flaps if plant.model == "section" else [e.index for e in plant.flapped_elements]
    )
    return exact_delay_margins(session, plant, designed.active, flaps)


def run_margins(
    session: Session,
    *,
    design: str | None = None,
    speeds: Sequence[float] | None = None,
    flaps: int | None = None,
    coverage: float | None = None,
    gamma_factor: float | None = None,
    order: int | None = None,
    controller: GivenController | None = None,
    workers: int | None = None,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> MarginsResult:
    """Delay and disk margins of the designed loop at every wind speed.

    Parameters
    ----------
    session
        Validated session (thin aerofoil; the ``actuator`` block in the plant).
    design, flaps, coverage, gamma_factor, order
        As `core.control.design_controller`; default the session's.
    speeds
        Wind speeds (m/s, > 0); default ``control.speeds``.
    controller
        A controller from a file (`core.control.controller_file`) assessed
        instead of the design at every speed.
    workers
        Processes designing and assessing the speeds in parallel
        (`core.control.pool.DesignPool`; default one per core, at most
        ``$FLAPTUI_WORKERS``; 1: in this process).  The result does not
        depend on it.
    progress
        ``progress(done, total, text)`` after each speed (estimated CPU
        milliseconds).
    cancel
        Checked inside every design and between the steps.

    Returns
    -------
    MarginsResult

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
    each = design_cost(session, request.design, request.flaps.count)
    margin_cost = _scaled(session, MARGINS_COST)
    phases = Phases(
        progress,
        [(f"speed {i}", each + margin_cost) for i in range(len(values))],
    )
    notes: list[str] = []
    gammas: list[float | None] = []
    margins: list[LoopMargins | None] = []
    flap_count = 1 if request.design == "section" else request.flaps.count
    design_s = margins_s = 0.0
    check_cancel(cancel)
    phases.report("speed 0", 0, 1, f"{request.title} at {values[0]:g} m/s")
    calls = [(session, request, speed) for speed in values]
    with DesignPool(workers) as pool:
        found = pool.in_order(_at_speed, calls, cancel)
        for i, (speed, at) in enumerate(zip(values, found, strict=True)):
            phases.report(f"speed {i}", 1, 1, f"margins at {speed:g} m/s")
            design_s += at.design_s
            margins_s += at.margins_s
            # a controller file's notes (its matching, its speed) once, not per speed
            notes.extend(n for n in at.design_notes if n not in notes)
            notes.extend(at.notes)
            gammas.append(at.gamma)
            margins.append(at.found if at.found is not None and at.found.stable else None)
            if at.flaps is not None:
                flap_count = at.flaps
    phases.finish(f"margins at {len(values)} speeds")
    actuator = session.actuator
    return MarginsResult(
        speeds=values,
        design=request.design,
        flaps=flap_count,
        gamma=gammas,
        margins=margins,
        nominal_delay_s=actuator.delay_s,
        pade_order=actuator.pade_order,
        servo=actuator.servo,
        notes=notes,
        timings={"design_s": design_s, "margins_s": margins_s, "total_s": design_s + margins_s},
    )


@dataclass(frozen=True)
class FaultsResult(Result):
    """The failure cases of the designed loop at one speed, with the design they are of.

    ``result`` is `core.control.faults.FaultResult`; ``flap_x`` the mid-points
    of the flapped elements (m, left to right) for the plots along the span.
    """

    design: str
    gamma_design: float | None
    result: FaultResult
    flap_x: list[float]
    notes: list[str] = field(default_factory=list)
    design_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        data = self.result.to_dict()
        data["notes"] = [*self.notes, *data["notes"]]
        data["timings"] = {**data["timings"], "design_s": round(self.design_s, 4)}
        return {
            **data,
            "design": self.design,
            "gamma_design": finite_or_none(self.gamma_design),
            "flap_x": self.flap_x,
        }


def run_faults(
    session: Session,
    speed: float,
    *,
    design: str | None = None,
    flaps: int | None = None,
    coverage: float | None = None,
    gamma_factor: float | None = None,
    order: int | None = None,
    double: bool = False,
    controller: GivenController | None = None,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> FaultsResult:
    """Every single (or, with ``double``, every double) failure of the loop designed at ``speed``.

    Parameters as `run_margins` (``controller``: a controller from a file
    instead of the design); ``speed`` in m/s (> 0).  The case count is
    checked before the design (`core.control.faults.check_case_count`).

    Raises
    ------
    InputError
        A bad request, or ``double`` with too many cases (naming ``double``).
    NumericalError
        No controller at this speed (synthesis failure).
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
    speed = check_speed(speed)
    count = check_case_count(1 if request.design == "section" else request.flaps.count, double)
    cost = design_cost(session, request.design, request.flaps.count)
    cases_cost = (count + 1) * _scaled(session, FAULT_CASE_COST)
    phases = Phases(progress, [("design", cost), ("cases", cases_cost)])
    phases.report("design", 0, 1, f"{request.title} at {speed:g} m/s")
    clock = time.perf_counter()
    designed = design_at(session, request, speed, cancel=cancel, indices=False)
    design_s = time.perf_counter() - clock
    found = fault_cases(
        designed.plant,
        designed.active,
        double=double,
        progress=phases.part("cases", f"{speed:g} m/s: "),
        cancel=cancel,
    )
    phases.finish(f"{len(found.cases)} failure cases at {speed:g} m/s")
    return FaultsResult(
        design=request.design,
        gamma_design=designed.gamma_design,
        result=found,
        flap_x=[e.x_mid for e in designed.plant.flapped_elements],
        notes=[n for n in designed.notes if "indices not computed" not in n],
        design_s=design_s,
    )


__all__ = [
    "FaultsResult",
    "MarginsResult",
    "exact_delay_margins",
    "pade_note",
    "pade_phase_error_deg",
    "run_faults",
    "run_margins",
]
