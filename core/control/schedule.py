"""One controller for every wind speed: the scheduled observer-form controller.

At each design speed ``U_i`` the Glover-McFarlane central controller of the
bridge plant (design ``"fe"``) is written in its observer form
(`core.control.observer`: state feedback ``F``, observer gain ``H``; on its
own plant the loop's poles are those of ``A + B F`` and of the observer, the
separation principle).

Scheduled on a speed ``U`` (the estimated mean wind), the controller keeps this
form with the **plant model at U** (`core.plant.lpv`, exact at every speed)
and the gains ``F`` and ``H`` interpolated linearly between the neighbouring
design speeds (Hyde & Glover 1993 scheduled the observer form of
loop-shaping controllers the same way).  Frozen at a speed, the loop's poles
are then those of ``A(U) + B(U) F(U)`` and ``A(U) + (H(U) - B(U) D^T) R^-1 C``,
two matrices that vary continuously with ``U``: the interpolated controller
stabilises between two stabilising designs whenever the gains change little
between them, which the frozen-speed checks verify (`FrozenCheck`) and the
schedule enforces by adding a design speed where a check fails
(``control.schedule.max_designs``).  Below the first and above the last design
speed the end design is used as it is.

The schedule is full order (the design plant's states): a reduced controller
has no common state coordinates along the speed to interpolate in, so
``control.order`` does not apply to it.
"""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.control.costs import size_scale
from core.control.nominal import loop_index
from core.control.observer import (
    ObserverGains,
    observer_controller,
    observer_gains,
    separation_spectra,
)
from core.control.open_loop import OpenLoopCritical, open_loop_critical
from core.control.pool import DesignPool, WorkerLost
from core.control.request import design_request
from core.control.robustness import stable_spectrum
from core.errors import InputError, NumericalError, Problem
from core.jsonsafe import finite_or_none
from core.plant import PolynomialPlant, polynomial_plant
from core.progress import Phases, Progress, check_cancel
from core.result import Result
from core.session import Session, with_values

#: Fraction of the open-loop flutter (or divergence) speed below which the
#: default design speeds start.
START_FRACTION = 0.75

#: Smallest ``control.gamma_factor`` above 1 a schedule takes: at ``gamma_min`` itself
#: ``L^T = (1 - gamma^2) I + Z X`` is singular and the observer gain ``H`` does not exist
#: (`ncfsyn` builds the optimal controller in descriptor form instead).
MIN_FACTOR = 1.0 + 1e-6

#: Smallest interval (m/s) the refinement splits.
MIN_INTERVAL = 0.25

#: Measured CPU cost (s) of the steps at 144 plant states (2400 m bridge, 11
#: flaps, one BLAS thread), scaled with the square of the state count: one
#: design speed's Riccati pair, one frozen check (model, gains, two spectra,
#: one index), the open-loop sweep.  Since issue 18 (the balanced Riccati solver) a
#: design speed costs 0.094 s (0.45 s before): 8 designs 0.75 s, 21 checks and 8
#: end indices 4.1-4.6 s, the open loop 1.1 s.
GAINS_COST = 0.1
CHECK_COST = 0.2
OPEN_LOOP_COST = 1.2


@dataclass(frozen=True)
class FrozenCheck(Result):
    """The scheduled controller frozen at one speed, on the plant at that speed.

    ``stable``: the loop's poles (the two separation spectra); ``max_real``
    (1/s) their largest real part; ``gamma``: the achieved robustness index
    (``None`` unstable); ``between``: the neighbouring design speeds;
    ``gamma_pointwise``: the achieved index of the central controller designed
    at this very speed (``None`` when not computed or not stabilising).
    """

    speed: float
    stable: bool
    max_real: float
    gamma: float | None
    between: tuple[float, float]
    gamma_pointwise: float | None = None

    @property
    def cost(self) -> float | None:
        """``gamma / gamma_pointwise``: what scheduling costs in robustness here."""
        if self.gamma is None or self.gamma_pointwise is None:
            return None
        return self.gamma / self.gamma_pointwise

    def to_dict(self) -> dict[str, Any]:
        return {
            "speed": self.speed,
            "stable": self.stable,
            "max_real_per_s": finite_or_none(self.max_real),
            "gamma": finite_or_none(self.gamma),
            "gamma_pointwise": finite_or_none(self.gamma_pointwise),
            "between": list(self.between),
        }


def speed_segments(
    speeds: Sequence[float], at: ArrayLike
) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
    """``(i, w)`` for each speed of ``at`` (m/s) among the ascending design ``speeds``:
    its gains are ``(1 - w) G_i + w G_{i+1}``, linear between the neighbouring designs,
    the end design's beyond them (``at`` clipped to the design speeds); with one design
    speed ``i = w = 0``."""
    s = np.asarray(speeds, dtype=float)
    at = np.asarray(at, dtype=float)
    if s.size == 1:
        return np.zeros(at.shape, dtype=np.intp), np.zeros(at.shape)
    u = np.clip(at, s[0], s[-1])
    i = np.minimum(np.searchsorted(s, u, side="right") - 1, s.size - 2)
    return i, (u - s[i]) / (s[i + 1] - s[i])


@dataclass(frozen=True, eq=False)
class ScheduledController(Result):
    """The observer-form designs along the speed and their interpolation.

    Attributes
    ----------
    model : PolynomialPlant
        The design plant at any speed (with the servo and the Padé delay).
    gains : tuple of ObserverGains
        One per design speed, ascending.
    factor : float
        ``control.gamma_factor``.
    filter_s : float
        Time constant (s) of the mean-wind estimate (``control.schedule.filter_s``).
    checks : tuple of FrozenCheck
        The frozen-speed checks between the design speeds.
    critical : OpenLoopCritical or None
        The open-loop flutter and divergence speeds of the model.
    notes : tuple of str
    timings : dict
    """

    model: PolynomialPlant
    gains: tuple[ObserverGains, ...]
    factor: float
    filter_s: float
    checks: tuple[FrozenCheck, ...] = ()
    critical: OpenLoopCritical | None = None
    notes: tuple[str, ...] = ()
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def speeds(self) -> list[float]:
        """The design speeds (m/s)."""
        return [g.speed for g in self.gains]

    @property
    def flapped_elements(self):
        return self.model.reference.flapped_elements

    def clipped(self, speed: float) -> float:
        """``speed`` (m/s) within the design speeds: beyond them the end design is used."""
        return min(max(float(speed), self.gains[0].speed), self.gains[-1].speed)

    def interpolated_gains(self, speed: float) -> tuple[NDArray, NDArray]:
        """``(F, H)`` at ``speed``: linear between the neighbouring design speeds,
        the end design's beyond them."""
        (i,), (w,) = speed_segments(self.speeds, [speed])
        lo, hi = self.gains[i], self.gains[min(i + 1, len(self.gains) - 1)]
        return (1 - w) * lo.F + w * hi.F, (1 - w) * lo.H + w * hi.H

    def controller_at(self, speed: float) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """The controller frozen at ``speed`` (m/s): ``(Ak, Bk, Ck, Dk)``, ``u = K y``."""
        u = self.clipped(speed)
        F, H = self.interpolated_gains(u)
        return observer_controller(*self.model.matrices(u), F, H)

    def frozen(self, speed: float, pointwise: bool = False) -> FrozenCheck:
        """`FrozenCheck` at ``speed`` (m/s; beyond the design speeds, at the end one:
        the controller is the end design there, `controller_at`)."""
        return _frozen(self, float(speed), pointwise)

    def to_dict(self) -> dict[str, Any]:
        return {
            "design": "fe",
            "form": "observer (central Glover-McFarlane controller), gains interpolated",
            "speeds": self.speeds,
            "gamma_design": [g.gamma_design for g in self.gains],
            "gamma_min": [g.gamma_min for g in self.gains],
            "gamma_factor": self.factor,
            "filter_s": self.filter_s,
            "controller_order": self.model.order,
            "flaps": len(self.flapped_elements),
            "checks": [c.to_dict() for c in self.checks],
            "open_loop": None if self.critical is None else self.critical.to_dict(),
            "notes": list(self.notes),
            "timings": {k: round(v, 4) for k, v in self.timings.items()},
        }


def _frozen(schedule: ScheduledController, speed: float, pointwise: bool) -> FrozenCheck:
    speed = schedule.clipped(speed)  # the controller `controller_at` gives
    A, B, C, D = schedule.model.matrices(speed)
    F, H = schedule.interpolated_gains(speed)
    (i,), _ = speed_segments(schedule.speeds, [speed])
    between = (schedule.gains[i].speed, schedule.gains[i + 1].speed)
    lam = separation_spectra(A, B, C, D, F, H)
    max_real = float(lam.real.max())
    stable = stable_spectrum(lam)  # the loop test of every other verdict
    gamma = None
    if stable:
        gamma = loop_index((A, B, C, D), observer_controller(A, B, C, D, F, H)).gamma
        stable = gamma is not None
    own = None
    if pointwise:
        try:
            g = observer_gains(A, B, C, D, schedule.factor, speed)
        except NumericalError:
            g = None
        if g is not None:
            own = loop_index((A, B, C, D), observer_controller(A, B, C, D, g.F, g.H)).gamma
    return FrozenCheck(speed, stable, max_real, finite_or_none(gamma), between, own)


def check_design_choice(design: str | None) -> None:
    """A schedule is the bridge's own (``"fe"``) design: refuse any other."""
    if design is not None and design != "fe":
        raise InputError(
            Problem(
                "design",
                f"the scheduled controller is the bridge's observer-form design: use 'fe', "
                f"got {design!r}",
            )
        )


def _default_speeds(
    session: Session, critical: OpenLoopCritical, gains_along, notes: list[str]
) -> list[ObserverGains]:
    """Design speeds every ``spacing`` from below the open-loop critical speed while
    ``gamma_min <= control.schedule.max_gamma``.

    ``gains_along(speeds)`` yields the designs in order; the pool designs a
    few speeds ahead, so the ones past the end are the only work wasted."""
    sched = session.control.schedule
    step = sched.spacing
    first = critical.flutter or critical.divergence
    if first is None:
        start = session.control.speeds.start
        notes.append(
            f"no open-loop flutter or divergence up to {critical.stop:g} m/s: the design "
            f"speeds start at control.speeds.start ({start:g} m/s)"
        )
    else:
        start = max(step, step * np.floor(START_FRACTION * first / step))
    speeds = [float(start)]
    while len(speeds) < sched.max_designs:
        speeds.append(round(speeds[-1] + step, 10))
    found: list[ObserverGains] = []
    designs = gains_along(speeds)
    for speed in speeds:
        try:
            g = next(designs)
        except WorkerLost:
            raise  # not a failed design: the run cannot go on
        except NumericalError as exc:
            notes.append(f"{speed:g} m/s: no design ({exc}): the schedule ends below")
            break
        if g.gamma_min > sched.max_gamma:
            notes.append(
                f"{speed:g} m/s: gamma_min {g.gamma_min:.3g} passes "
                f"control.schedule.max_gamma ({sched.max_gamma:g}): the schedule ends below"
            )
            break
        found.append(g)
    else:
        notes.append(
            f"the default design speeds stop at control.schedule.max_designs "
            f"({sched.max_designs}) designs, at {found[-1].speed:g} m/s, before gamma_min "
            f"passes control.schedule.max_gamma: raise max_designs or the spacing, or give "
            "control.schedule.speeds (no design is left to refine the schedule)"
        )
    if len(found) < 2:
        raise NumericalError(
            f"fewer than two design speeds from {start:g} m/s in steps of {step:g} m/s have "
            f"gamma_min <= control.schedule.max_gamma ({sched.max_gamma:g}): no schedule; "
            "give control.schedule.speeds or raise control.schedule.max_gamma"
        )
    return found


def design_schedule(
    session: Session,
    *,
    design: str | None = None,
    flaps: int | None = None,
    coverage: float | None = None,
    gamma_factor: float | None = None,
    speeds: list[float] | None = None,
    pointwise: bool = False,
    workers: int | None = None,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> ScheduledController:
    """The scheduled controller of the session, checked and refined at frozen speeds.

    Parameters
    ----------
    session
        Validated session (thin aerofoil).
    design
        Only ``"fe"`` (default): the bridge's observer-form design.
    flaps, coverage, gamma_factor
        As `core.control.design_controller`; default the session's.
    speeds
        Design speeds (m/s, ascending, at least two); default
        ``control.schedule.speeds``, else the default grid (module
        `_default_speeds`).
    pointwise
        Also compute, at every check speed, the index of the controller
        designed at that speed (`FrozenCheck.gamma_pointwise`; one more
        Riccati pair per check).
    workers
        Processes designing and checking in parallel
        (`core.control.pool.DesignPool`; default one per core, at most
        ``$FLAPTUI_WORKERS``; 1: in this process).  The schedule does not
        depend on it.
    progress, cancel
        ``progress(done, total, text)`` in estimated CPU milliseconds;
        ``cancel`` checked between the steps.

    Raises
    ------
    InputError
        A bad request (naming the key).
    NumericalError
        No design at a given speed, or fewer than two default design speeds.
    """
    check_design_choice(design)
    request = design_request(
        session, design="fe", flaps=flaps, coverage=coverage, gamma_factor=gamma_factor
    )
    if request.factor <= MIN_FACTOR:
        raise InputError(
            Problem(
                "control.gamma_factor",
                f"must be > {MIN_FACTOR:g} for a schedule, got {request.factor:g}: the observer "
                "form of the optimal controller (factor 1) does not exist (L^T is singular)",
            )
        )
    sched = session.control.schedule
    if speeds is not None:
        # the schedule block's own rules (values and order), naming the key
        session = with_values(session, {"control.schedule.speeds": [float(u) for u in speeds]})
        speeds = list(session.control.schedule.speeds)
    elif sched.speeds is not None:
        speeds = list(sched.speeds)
    started = time.perf_counter()
    notes: list[str] = []
    if session.control.order is not None:
        notes.append(
            "control.order does not apply: the scheduled controller is full order (the "
            "design plant's states), the form whose gains can be interpolated"
        )
    scale = size_scale(session)
    guess = len(speeds) if speeds else 8
    checks_total = (guess - 1) * sched.checks
    phases = Phases(
        progress,
        [
            ("open loop", OPEN_LOOP_COST * scale),
            ("designs", GAINS_COST * scale * guess),
            ("checks", (CHECK_COST + (GAINS_COST if pointwise else 0.0)) * scale * checks_total),
        ],
    )
    phases.report("open loop", 0, 1, "open-loop flutter and divergence speeds")
    top = max(speeds) if speeds else session.control.speeds.stop
    critical = open_loop_critical(session, "fe", 1.25 * top, flaps=request.flaps, cancel=cancel)
    timings = {"open_loop": time.perf_counter() - started}

    clock = time.perf_counter()
    low = min(speeds) if speeds else 0.5 * START_FRACTION * (critical.flutter or top)
    high = max(top, 2.0 * (critical.divergence or critical.flutter or top))
    model = polynomial_plant(session, max(low, 1.0), high, flaps=request.flaps)
    factor = request.factor
    done = [0]
    with DesignPool(workers) as pool:

        def gains_along(at: Sequence[float]) -> Iterator[ObserverGains]:
            calls = [(model, factor, float(u)) for u in at]
            for g in pool.in_order(_design_gains, calls, cancel):
                done[0] += 1  # past the guess (a refinement): the bar stays full
                phases.report("designs", min(done[0], guess), guess, f"design at {g.speed:g} m/s")
                yield g

        if speeds is None:
            gains = _default_speeds(session, critical, gains_along, notes)
        else:
            if len(speeds) < 2:
                raise InputError(Problem("control.schedule.speeds", "give at least two speeds"))
            gains = list(gains_along(speeds))
        timings["designs"] = time.perf_counter() - clock

        clock = time.perf_counter()
        schedule = ScheduledController(model, tuple(gains), factor, sched.filter_s)
        tasks = _Tasks(pool, phases, cancel)
        schedule, checks = _refine(schedule, sched, gains_along, pointwise, tasks, notes)
    timings["checks"] = time.perf_counter() - clock
    timings["total"] = time.perf_counter() - started
    phases.finish(f"schedule of {len(schedule.gains)} designs")
    return ScheduledController(
        model,
        schedule.gains,
        factor,
        sched.filter_s,
        tuple(checks),
        critical,
        tuple(notes),
        timings,
    )


def _check_speeds(lo: float, hi: float, count: int) -> list[float]:
    return [lo + (hi - lo) * (j + 1) / (count + 1) for j in range(count)]


def _passes(
    check: FrozenCheck, lo: float, hi: float, ends: list[float | None], factor: float
) -> bool:
    """A frozen check passes when the loop is stable and its index is at most ``factor``
    times the index interpolated between the two end designs' indices, geometrically
    (the index grows about exponentially with the speed near the top of a schedule: a
    linear chord to a large end index would pass a poor interpolation near the other end)."""
    if not check.stable or check.gamma is None:
        return False
    if ends[0] is None or ends[1] is None:
        return True  # an end design that does not stabilise is noted by `_refine`
    w = (check.speed - lo) / (hi - lo)
    return check.gamma <= factor * ends[0] ** (1 - w) * ends[1] ** w


def _achieved(model: PolynomialPlant, g: ObserverGains) -> float | None:
    """Achieved index of the design at its own speed."""
    A, B, C, D = model.matrices(g.speed)
    return loop_index((A, B, C, D), observer_controller(A, B, C, D, g.F, g.H)).gamma


def _design_gains(
    model: PolynomialPlant, factor: float, speed: float, cancel: threading.Event | None
) -> ObserverGains:
    """The observer gains at ``speed`` (in a design process); `NumericalError` says where."""
    try:
        return observer_gains(*model.matrices(speed), factor, speed, cancel)
    except NumericalError as exc:
        raise NumericalError(f"fe plant at {speed:g} m/s: synthesis failed: {exc}") from exc


def _call(function: Any, *args: Any) -> Any:
    """``function(*args)`` in a design process: one `DesignPool.in_order` for the
    refinement's two kinds of work (the cancel event comes last in ``args``)."""
    return function(*args)


def _end_index(model: PolynomialPlant, g: ObserverGains, cancel) -> float | None:
    check_cancel(cancel)
    return _achieved(model, g)


def _frozen_check(schedule: ScheduledController, speed: float, pointwise: bool, cancel):
    check_cancel(cancel)
    return _frozen(schedule, speed, pointwise)


class _Tasks:
    """The refinement's checks and end indices, many at once in the pool, with progress."""

    def __init__(self, pool: DesignPool, phases: Phases, cancel: threading.Event | None):
        self.pool, self.phases, self.cancel = pool, phases, cancel
        self.count = 0
        self.total = 1

    def run(self, calls: list[tuple[Any, ...]]) -> list[Any]:
        out = []
        done = self.pool.in_order(_call, calls, self.cancel)
        for call, result in zip(calls, done, strict=True):
            if call[0] is _frozen_check:
                self.count += 1
                at = min(self.count, self.total - 1)
                self.phases.report("checks", at, self.total, f"frozen check at {call[2]:.4g} m/s")
            out.append(result)
        return out


def _refine(schedule, sched, gains_along, pointwise, tasks: _Tasks, notes):
    """Check every interval at ``sched.checks`` speeds; split an interval whose check
    fails (`_passes`) at its middle, while designs remain (``max_designs``) and it is
    wider than `MIN_INTERVAL`; the checks of the final intervals are returned.

    The first intervals' checks and their end designs' indices are computed
    together, in parallel (`_Tasks`); a split's two halves together again."""
    gains = list(schedule.gains)
    model, factor, filter_s = schedule.model, schedule.factor, schedule.filter_s
    ends: dict[float, float | None] = {}
    found_in: dict[tuple[float, float], list[FrozenCheck]] = {}
    tasks.total = max(1, (len(gains) - 1) * sched.checks)

    def prepare(pairs: list[tuple[ObserverGains, ObserverGains]]) -> None:
        """The checks of the intervals ``pairs`` and the indices of their ends."""
        new_ends = sorted(
            {g.speed: g for pair in pairs for g in pair if g.speed not in ends}.items()
        )
        calls: list[tuple[Any, ...]] = [(_end_index, model, g) for _, g in new_ends]
        for lo, hi in pairs:
            current = ScheduledController(model, (lo, hi), factor, filter_s)
            calls += [
                (_frozen_check, current, u, pointwise)
                for u in _check_speeds(lo.speed, hi.speed, sched.checks)
            ]
        results = tasks.run(calls)
        for (u, _), value in zip(new_ends, results, strict=False):
            ends[u] = value
        rest = iter(results[len(new_ends) :])
        for lo, hi in pairs:
            found_in[lo.speed, hi.speed] = [next(rest) for _ in range(sched.checks)]

    prepare(list(itertools.pairwise(gains)))
    checks: list[FrozenCheck] = []
    noted: set[float] = set()
    i = 0
    while i < len(gains) - 1:
        lo, hi = gains[i], gains[i + 1]
        for g in (lo, hi):
            if ends[g.speed] is None and g.speed not in noted:
                noted.add(g.speed)
                notes.append(
                    f"{g.speed:g} m/s: the central controller does not stabilise its own "
                    "plant (numerically): the checks beside it are judged on stability alone"
                )
        pair = [ends[lo.speed], ends[hi.speed]]
        found = found_in[lo.speed, hi.speed]
        bad = next(
            (c for c in found if not _passes(c, lo.speed, hi.speed, pair, sched.refine_gamma)),
            None,
        )
        stopped = ""
        if bad is not None:
            middle = round(0.5 * (lo.speed + hi.speed), 6)
            if len(gains) >= sched.max_designs:
                stopped = f"control.schedule.max_designs ({sched.max_designs}) designs are used"
            elif hi.speed - lo.speed < 2 * MIN_INTERVAL:
                stopped = f"the interval is already {hi.speed - lo.speed:g} m/s wide"
            else:
                try:
                    (mid,) = gains_along([middle])
                    gains.insert(i + 1, mid)
                    tasks.total += sched.checks
                    prepare([(lo, mid), (mid, hi)])
                    continue  # check the two halves
                except WorkerLost:
                    raise
                except NumericalError as exc:
                    stopped = f"there is no design at {middle:g} m/s ({exc})"
            why = "unstable" if bad.gamma is None else f"index {bad.gamma:.3g}"
            notes.append(
                f"{bad.speed:.4g} m/s: the scheduled controller fails its frozen check ({why}) "
                f"between {lo.speed:g} and {hi.speed:g} m/s, and the schedule cannot be "
                f"refined further: {stopped}"
            )
        checks.extend(found)
        i += 1
    refined = ScheduledController(model, tuple(gains), factor, filter_s)
    return refined, checks


__all__ = [
    "FrozenCheck",
    "ObserverGains",
    "ScheduledController",
    "check_design_choice",
    "design_schedule",
    "observer_controller",
    "observer_gains",
    "separation_spectra",
    "speed_segments",
]
