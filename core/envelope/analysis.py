"""The operating envelope: every criterion along the mean wind speed, with the
scheduled controller, and the speed up to which the design is safe.

At each assessed speed ``U`` the scheduled controller is frozen once
(`ScheduledController.controller_at`) and closed around the design plant at
``U`` (`ScheduledController.model`: the plant with its servo and Padé delay,
exact at every speed), and every criterion of `core.envelope.criteria` is read
off that one loop:

* ``stable``: the eigenvalues of the closed loop's state matrix
  (`core.control.closed_loop`), judged by `stable_spectrum`;
* ``gamma`` and ``single_failure``: `core.control.faults.fault_cases` (the
  nominal index and every single flap-pair or sensor failure from one shared
  modal frequency response), or `loop_index` alone without
  ``envelope.failures``;
* ``delay_margin``: `core.control.loop_margins`, with the actuator's delay
  applied exactly on the plant built without its Padé (as
  `core.control.assessment` does): the delay the loop stands on top of
  ``actuator.delay_s``;
* ``flap_angle`` and ``flap_rate``: the largest Davenport peak over the flaps
  of the angle and of the rate under the design turbulence
  (`core.buffeting.analysis.closed_loop_flaps`: the exact ``C(k)``, the servo
  and the exact delay; one `BuffetingModel` shared by all speeds).

Without a stable loop the index, the margins and the buffeting response do
not exist: those criteria fail there as not evaluated, as does any criterion
whose computation fails numerically.  The verdict is
`core.envelope.criteria.envelope_limit`, read on the speeds assessed.

The speeds are searched, not swept (`core.control.limit_search.LimitSearch`,
the flap layout's search): the grid brackets the first speed where a
criterion fails, bisection resolves it to ``resolution``; a criterion's
margin that rises between assessed grid speeds (`MARGIN_RISE`) makes the
search assess every grid speed.  ``docs/method-schedule.md`` section 6.

Speed (2400 m bridge, 11 flaps, 144 states, 15 speeds, one BLAS thread): 35 s
of CPU, of which the schedule 10-12 s and, per speed, the index with the 22
failures 1.2 s, the margins 0.26 s and the buffeting response 0.22 s
(``benchmarks/envelope.py``; the target is 2 minutes).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from core.buffeting import BuffetingModel, closed_loop_flaps
from core.control import closed_loop, size_scale
from core.control.assessment import exact_delay_margins, pade_note
from core.control.faults import fault_cases
from core.control.limit_search import RESOLUTION, LimitSearch, Probe, expected_designs
from core.control.nominal import loop_index
from core.control.robustness import stable_spectrum
from core.control.schedule import (
    CHECK_COST,
    GAINS_COST,
    OPEN_LOOP_COST,
    ScheduledController,
    check_design_choice,
    design_schedule,
)
from core.envelope.criteria import (
    CRITERIA,
    Criterion,
    EnvelopeResult,
    Limit,
    Reading,
    envelope_limit,
    limits,
    margin,
    not_evaluated,
)
from core.errors import InputError, NumericalError, Problem
from core.plant import Plant
from core.progress import Phases, Progress, check_cancel
from core.result import SESSION_HINT, check_type
from core.session import Envelope, Session, check_key

#: Speeds assessed when neither the call nor ``envelope.speeds`` gives them.
DEFAULT_COUNT = 15

#: The search assesses every grid speed after a criterion's normalised margin rises
#: by more than this between two assessed grid speeds (the margins of the 2400 m and
#: Great Belt examples rise by at most 0.001 where they are flat).
MARGIN_RISE = 0.01

#: Measured CPU cost (s) of one speed's steps at 144 plant states (2400 m
#: bridge, 11 flaps, one BLAS thread; the mean over its 15 default speeds),
#: scaled with the square of the state count: the frozen loop and its poles,
#: the nominal index alone (`loop_index`), the nominal loop and its 22 single
#: failures (`fault_cases`), the margins, the buffeting response (~900
#: frequencies).
LOOP_COST = 0.02
INDEX_COST = 0.2
FAILURES_COST = 1.2
MARGINS_COST = 0.26
BUFFETING_COST = 0.22

#: Design speeds the schedule's cost estimate assumes when it chooses them.
SCHEDULE_GUESS = 8

T = TypeVar("T")


def _speed_steps(failures: bool) -> np.ndarray:
    """Where each step of one speed starts in its estimated cost (s at 144 states),
    then the speed's total: the loop, the index (and failures), margins, buffeting."""
    index = FAILURES_COST if failures else INDEX_COST
    return np.cumsum([0.0, LOOP_COST, index, MARGINS_COST, BUFFETING_COST])


def _abcd(plant: Plant) -> tuple[np.ndarray, ...]:
    return plant.A, plant.B, plant.C, plant.D


@dataclass(frozen=True)
class _Loop:
    """The scheduled loop frozen at one speed: the plant, the controller, the poles."""

    speed: float
    plant: Plant  # the design model at the speed
    controller: tuple[np.ndarray, ...]
    poles: np.ndarray | None  # None: an ill-posed loop (no state space)


class _Shared:
    """What every speed shares: the schedule, the limits, the buffeting model."""

    def __init__(self, session: Session, schedule: ScheduledController):
        self.session = session
        self.schedule = schedule
        self.limits = limits(session)
        self.flaps = [e.index for e in schedule.flapped_elements]
        self.buffeting = BuffetingModel(session, "fe")
        self.clock = dict.fromkeys(("loop", "failures", "margins", "buffeting"), 0.0)
        self.steps = _speed_steps("single_failure" in self.limits)

    def loop(self, speed: float) -> _Loop:
        A, B, C, D = self.schedule.model.matrices(speed)
        plant = dataclasses.replace(self.schedule.model.reference, A=A, B=B, speed=float(speed))
        controller = self.schedule.controller_at(speed)
        try:
            poles = np.linalg.eigvals(np.asarray(closed_loop((A, B, C, D), controller).A))
        except NumericalError:  # I - D Dk singular
            poles = None
        return _Loop(float(speed), plant, controller, poles)

    def timed(self, step: str, fn: Callable[[], T]) -> T:
        start = time.perf_counter()
        try:
            return fn()
        finally:
            self.clock[step] += time.perf_counter() - start


def _stable(limit: Limit, loop: _Loop) -> Reading:
    if loop.poles is None:
        return Reading(None, False, "the loop is ill-posed (I - D Dk singular)", False)
    value = float(loop.poles.real.max())
    if stable_spectrum(loop.poles):
        return Reading(value, True)
    return Reading(value, False, f"unstable: {limit.label} {limit.show(value)} >= 0")


def _index_and_failures(sh: _Shared, loop: _Loop, cancel) -> dict[str, Reading]:
    """``gamma`` (and ``single_failure``) from one shared frequency response."""
    lim = sh.limits
    failures = "single_failure" in lim
    try:
        if failures:
            found = fault_cases(loop.plant, loop.controller, cancel=cancel)
            nominal = found.nominal
        else:
            nominal = loop_index(_abcd(loop.plant), loop.controller)
    except NumericalError as exc:
        why = f"numerical failure ({exc})"
        out = {"gamma": not_evaluated(lim["gamma"], why)}
        if failures:
            out["single_failure"] = not_evaluated(lim["single_failure"], why)
        return out
    if nominal.gamma is not None:
        out = {"gamma": lim["gamma"].judge(float(nominal.gamma))}
    else:
        out = {"gamma": not_evaluated(lim["gamma"], "the closed loop is unstable")}
    if failures:
        unstable = found.unstable()
        worst = found.worst
        if worst is None or worst.max_real_per_s is None:
            shown = "" if worst is None else f"; the worst, {worst.failed}, is ill-posed"
        elif worst.stable:
            shown = f"; the worst, {worst.failed}, has index {worst.gamma:.4g}"
        else:
            shown = (
                f"; the worst, {worst.failed}, has largest real part "
                f"{worst.max_real_per_s:.3g} 1/s"
            )
        reason = f"{len(unstable)} of {len(found.cases)} single failures unstable{shown}"
        out["single_failure"] = Reading(float(len(unstable)), not unstable, reason)
    return out


def _delay_margin(sh: _Shared, loop: _Loop, notes: list[str]) -> tuple[Reading, float | None]:
    """The ``delay_margin`` reading and the margin (s) for the buffeting's check."""
    limit = sh.limits["delay_margin"]
    delay = sh.session.actuator.delay_s
    try:
        found = exact_delay_margins(sh.session, loop.plant, loop.controller, sh.flaps, stable=True)
    except NumericalError as exc:
        return not_evaluated(limit, f"numerical failure ({exc})"), None
    margin = found.delay.delay_s
    note = pade_note(sh.session, loop.speed, found.delay.omega)
    if note is not None:
        notes.append(note)
    if margin is None:
        return not_evaluated(limit, "the loop is not stable"), None
    if math.isinf(margin):
        reading = Reading(margin, True, "no loop eigenvalue reaches the unit circle: any delay")
        return reading, margin
    reading = limit.judge(float(margin))
    if reading.ok and delay > 0:
        reading = Reading(reading.value, True, f"on top of actuator.delay_s {delay:g} s")
    return reading, float(margin)


def _flaps(sh: _Shared, loop: _Loop, notes: list[str], cancel) -> dict[str, Reading]:
    """``flap_angle`` and ``flap_rate``: the largest Davenport peaks over the flaps."""
    lim = sh.limits
    try:
        response = closed_loop_flaps(
            sh.buffeting,
            loop.controller,
            loop.speed,
            flaps=sh.flaps,
            poles=loop.poles,
            cancel=cancel,
        )
    except NumericalError as exc:
        why = f"numerical failure ({exc})"
        return {n: not_evaluated(lim[n], why) for n in ("flap_angle", "flap_rate")}
    notes.extend(response.notes)
    angle = math.degrees(float(np.max(response.peak)))
    rate = math.degrees(float(np.max(response.peak_rate)))
    rate_limit = lim["flap_rate"]
    if rate_limit.limit is None:
        rated = Reading(rate, True, "no rate limit (actuator.max_rate_deg_s is null)")
    else:
        rated = rate_limit.judge(rate)
    return {"flap_angle": lim["flap_angle"].judge(angle), "flap_rate": rated}


def _assess(sh: _Shared, speed: float, notes: list[str], report, cancel) -> dict[str, Reading]:
    """Every criterion's `Reading` at ``speed`` (m/s), from one frozen loop."""
    lim = sh.limits
    report(sh.steps[0], "frozen loop")
    loop = sh.timed("loop", lambda: sh.loop(speed))
    out = {"stable": _stable(lim["stable"], loop)}
    stable = out["stable"].ok
    check_cancel(cancel)
    report(sh.steps[1], "robustness index and failures")
    if loop.poles is not None:
        # an unstable nominal loop has no index; its failed loops still have poles
        out.update(sh.timed("failures", lambda: _index_and_failures(sh, loop, cancel)))
    else:
        ill = ("gamma", "single_failure")
        out.update({n: not_evaluated(lim[n], "the loop is ill-posed") for n in ill if n in lim})
    check_cancel(cancel)
    report(sh.steps[2], "delay margin")
    margin = None
    if stable:
        out["delay_margin"], margin = sh.timed("margins", lambda: _delay_margin(sh, loop, notes))
    else:
        out["delay_margin"] = not_evaluated(lim["delay_margin"], "the closed loop is unstable")
    check_cancel(cancel)
    report(sh.steps[3], "flaps under buffeting")
    why = None
    if not stable:
        why = "the closed loop is unstable"
    elif margin is not None and margin <= 0:
        why = "the loop with the exact delay is not stable (delay margin 0)"
    if why is None:
        out.update(sh.timed("buffeting", lambda: _flaps(sh, loop, notes, cancel)))
    else:
        out.update({n: not_evaluated(lim[n], why) for n in ("flap_angle", "flap_rate")})
    return {name: out[name] for name in CRITERIA if name in lim}


def _check_speeds(speeds: Sequence[float] | None) -> list[float] | None:
    """Given speeds checked as ``envelope.speeds`` (> 0, strictly ascending)."""
    if speeds is None:
        return None
    if isinstance(speeds, str) or not isinstance(speeds, Sequence | np.ndarray):
        raise InputError(
            Problem("envelope.speeds", f"must be a list of speeds (m/s), got {speeds!r:.60}")
        )
    values = check_key("envelope.speeds", list(speeds))
    problems = Envelope(speeds=tuple(values)).cross_checks()
    if problems:
        raise InputError(problems)
    return [float(v) for v in values]


def _check_schedule(
    session: Session,
    schedule: ScheduledController,
    flaps: int | None,
    coverage: float | None,
    gamma_factor: float | None,
) -> None:
    """A given schedule must be of this session's actuator and of the design asked."""
    built = schedule.model.reference.info.get("actuator", {})
    act = session.actuator
    for key in ("delay_s", "pade_order", "bandwidth_hz", "damping"):
        theirs = built.get(key)
        ours = getattr(act, key)
        if key == "pade_order" and not act.delay_s:
            continue  # no delay: the order is not in the model
        if theirs != ours:
            raise InputError(
                Problem(
                    "schedule",
                    f"designed with actuator.{key} = {theirs}, the session has {ours}: "
                    "design the schedule with this session",
                )
            )
    count = len(schedule.flapped_elements)
    if flaps is not None and int(flaps) != count:
        raise InputError(Problem("flaps", f"the given schedule has {count} flaps, got {flaps}"))
    if gamma_factor is not None and not math.isclose(float(gamma_factor), schedule.factor):
        raise InputError(
            Problem(
                "control.gamma_factor",
                f"the given schedule has gamma_factor {schedule.factor:g}, got {gamma_factor:g}",
            )
        )
    if coverage is not None:
        raise InputError(
            Problem("flaps.coverage", "the given schedule fixes its flaps: give no coverage")
        )


def _open_loop(schedule: ScheduledController) -> tuple[float | None, str | None]:
    """The lower of the model's open-loop flutter and divergence speeds, and which."""
    found = schedule.critical
    if found is None:
        return None, None
    pairs = [(u, k) for u, k in ((found.flutter, "flutter"), (found.divergence, "divergence"))]
    pairs = [(u, k) for u, k in pairs if u is not None]
    return min(pairs) if pairs else (None, None)


def run_envelope(
    session: Session,
    *,
    design: str | None = None,
    flaps: int | None = None,
    coverage: float | None = None,
    gamma_factor: float | None = None,
    speeds: Sequence[float] | None = None,
    schedule: ScheduledController | None = None,
    resolution: float = RESOLUTION,
    full_grid: bool = False,
    workers: int | None = None,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> EnvelopeResult:
    """Every criterion of the scheduled design along the mean wind speed, and its envelope.

    Parameters
    ----------
    session
        Validated session (thin aerofoil): the ``envelope`` and ``actuator``
        limits, ``buffeting`` (band, grid, peak duration) and the wind.
    design
        Only ``"fe"`` (default): the scheduled controller's.
    flaps, coverage, gamma_factor
        The schedule's design (`core.control.schedule.design_schedule`);
        default the session's.
    speeds
        Mean wind speeds (m/s, > 0, strictly ascending); default
        ``envelope.speeds``, else `DEFAULT_COUNT` speeds evenly from the
        schedule's lowest design speed to its highest.
    schedule
        A scheduled controller designed with this session (its actuator
        checked), instead of designing one.
    resolution
        The limit is searched, not swept: the lowest grid speed first, then
        the grid of ``speeds`` brackets the first speed where a criterion
        fails (about ``log2(n)`` speeds assessed) and bisection resolves it
        to ``resolution`` m/s (at least 0.001).  Where a criterion's margin
        rises between assessed grid speeds (`MARGIN_RISE`), every grid speed
        is assessed (a note says so).
    full_grid
        Assess every grid speed and nothing between (the limit on the grid).
    workers
        Processes designing the schedule (`design_schedule`); default one
        per core.
    progress, cancel
        ``progress(done, total, text)`` in estimated CPU milliseconds (the
        schedule, then each speed); ``cancel`` checked between the criteria.

    Returns
    -------
    EnvelopeResult

    Raises
    ------
    InputError
        A bad request, naming its key (``design``, ``envelope.speeds``,
        ``flaps``, ``schedule``...).
    NumericalError
        No schedule (`design_schedule`).
    Cancelled
        ``cancel`` was set.
    """
    started = time.perf_counter()
    check_type("session", session, Session, SESSION_HINT)
    check_design_choice(design)
    given = _check_speeds(speeds)
    if given is None and session.envelope.speeds is not None:
        given = list(session.envelope.speeds)
    if schedule is not None:
        _check_schedule(session, schedule, flaps, coverage, gamma_factor)
    scale = size_scale(session)
    per_speed = float(_speed_steps(session.envelope.failures)[-1])
    sched = session.control.schedule
    guess = len(sched.speeds) if sched.speeds else SCHEDULE_GUESS
    schedule_cost = OPEN_LOOP_COST + guess * GAINS_COST + (guess - 1) * sched.checks * CHECK_COST
    count = len(given) if given is not None else DEFAULT_COUNT
    expected = _expected(expected_designs(count, full_grid), full_grid)
    phases = Phases(
        progress,
        [
            ("schedule", 0.0 if schedule is not None else schedule_cost * scale),
            ("speeds", expected * per_speed * scale),
        ],
    )
    timings = {"schedule": 0.0}
    if schedule is None:
        schedule = design_schedule(
            session,
            flaps=flaps,
            coverage=coverage,
            gamma_factor=gamma_factor,
            workers=workers,
            progress=phases.part("schedule", "schedule: "),
            cancel=cancel,
        )
        timings["schedule"] = time.perf_counter() - started
    values = given
    if values is None:
        first, last = schedule.speeds[0], schedule.speeds[-1]
        values = [round(float(u), 6) for u in np.linspace(first, last, DEFAULT_COUNT)]
    shared = _Shared(session, schedule)
    search = LimitSearch(values, math.nan, resolution, full_grid)  # the criteria decide
    said: list[str] = []
    rows = _assess_speeds(shared, search, phases, said, cancel)
    assessed = sorted(rows)
    notes = _range_notes(schedule, assessed) + said
    if full_grid and resolution != RESOLUTION:
        notes.append(f"resolution {resolution:g} m/s: not used with full_grid (no bisection)")
    criteria = {
        name: Criterion(limit, tuple(rows[u][name] for u in assessed))
        for name, limit in shared.limits.items()
    }
    verdict = envelope_limit(assessed, criteria)
    low, kind = _open_loop(schedule)
    timings.update(shared.clock)
    timings["total"] = time.perf_counter() - started
    phases.finish(
        f"envelope over {len(assessed)} speeds ({len(values)} in the grid): {verdict.limited_by}"
    )
    return EnvelopeResult(
        speeds=assessed,
        criteria=criteria,
        verdict=verdict,
        open_loop_limit=low,
        open_loop_kind=kind,
        design="fe",
        flaps=len(schedule.flapped_elements),
        schedule=schedule,
        notes=notes,
        timings=timings,
        grid=values,
        method="full-grid" if full_grid else "bisection",
        resolution=None if full_grid else float(resolution),
    )


def _assess_speeds(
    sh: _Shared,
    search: LimitSearch,
    phases: Phases,
    notes: list[str],
    cancel: threading.Event | None,
) -> dict[float, dict[str, Reading]]:
    """Every criterion at the speeds the search asks for (`core.control.limit_search`):
    the lowest grid speed first, then the grid's first failing speed bracketed and
    bisected; ``{speed: readings}``.  The speeds' notes join ``notes`` in speed order.
    A failure at the lowest speed (the end design used below the schedule's speeds)
    is the answer whatever the speeds above do; it also anchors the margin check.
    """
    rows: dict[float, dict[str, Reading]] = {}
    said: dict[float, list[str]] = {}
    per_speed = float(sh.steps[-1])
    total = per_speed * _expected(search.expected(), search.full_grid)

    def assess(speed: float) -> None:
        check_cancel(cancel)
        base = per_speed * len(rows)

        def report(done: float, text: str) -> None:
            # more speeds than expected (a fallback): the bar waits just below full
            step = min(base + done, 0.99 * total)
            phases.report("speeds", step, total, f"{speed:g} m/s: {text}")

        said[speed] = []
        rows[speed] = _assess(sh, speed, said[speed], report, cancel)
        holds = all(r.ok for r in rows[speed].values())
        searched = not (search.fallback or search.full_grid)
        search.record(Probe(speed, holds, None, None, None, by="criteria"))
        if speed in search.grid and searched:
            # the search's own check sees a pass above a failure; the margins say more
            why = _rising_margin(sh, search.grid, rows)
            if why is None and search.fallback:
                why = "every criterion holds at a speed above one where one fails"
            if why is not None:
                search.fall_back(why)
                said[speed].append(f"{why}: every grid speed assessed")

    assess(search.grid[0])
    while not search.done:
        for speed, _ in search.wanted():
            assess(speed)
    for speed in sorted(said):
        notes.extend(n for n in said[speed] if n not in notes)
    return rows


def _rising_margin(
    sh: _Shared, grid: list[float], rows: dict[float, dict[str, Reading]]
) -> str | None:
    """Why the search cannot be trusted, if it cannot: a criterion's margin that rises
    by more than `MARGIN_RISE` from one assessed grid speed to the next (a failure
    could hide between speeds the search skips), else ``None``."""
    at = sorted(u for u in rows if u in grid)
    for name, limit in sh.limits.items():
        seen = [(u, margin(limit, rows[u][name])) for u in at]
        seen = [(u, m) for u, m in seen if m is not None]
        for (u0, m0), (u1, m1) in itertools.pairwise(seen):
            if m1 > m0 + MARGIN_RISE:
                return (
                    f"{name}: its margin rises from {m0:.3g} at {u0:g} m/s to {m1:.3g} at "
                    f"{u1:g} m/s, so a failure could lie between the speeds searched"
                )
    return None


def _expected(designs: int, full_grid: bool) -> int:
    """Speeds assessed: the search's `expected_designs`, and the lowest speed first
    (a grid of one speed is only that one)."""
    return designs if full_grid or designs < 2 else designs + 1


def _range_notes(schedule: ScheduledController, speeds: list[float]) -> list[str]:
    """What the user should know about the speeds and the method."""
    notes = [
        "flap_angle, flap_rate: Davenport peaks of the linear closed loop under the design "
        "turbulence (buffeting.peak_duration), without saturation or rate limit",
    ]
    first, last = schedule.speeds[0], schedule.speeds[-1]
    outside = [u for u in speeds if u < first or u > last]
    if outside:
        shown = ", ".join(f"{u:g}" for u in outside)
        notes.append(
            f"{shown} m/s: outside the design speeds ({first:g}-{last:g} m/s): the end "
            "design is used as it is"
        )
    return notes


__all__ = ["DEFAULT_COUNT", "run_envelope"]
