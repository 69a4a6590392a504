"""The storm: one controller from calm to the design storm, through gusts, with real
flap drives, beside the open loop (issue 15, ``docs/method-schedule.md``).

`run_storm` marches the bridge while the mean wind ramps linearly from
``storm.start_speed`` to ``storm.end_speed`` over ``storm.ramp_s`` seconds, then holds
(to ``storm.duration_s``):

* **The plant** follows the instantaneous mean wind ``U(t)``: the linear
  parameter-varying model of `core.plant.lpv` (the same modal matrices as every frozen
  analysis, exact at every speed), without the Padé delay (the delay is exact here).
* **The controller** is the scheduled observer form (`core.control.schedule`): gains
  interpolated at, and its model evaluated at, the estimated mean wind ``Uhat(t)``.
  With ``storm.scheduled`` false it is one observer-form design at the storm's highest
  mean wind, from ``t = 0`` (a time-invariant controller).
* **The wind estimate** ``Uhat`` is the first-order low-pass of the measured wind
  (time constant ``control.schedule.filter_s``, from ``Uhat(0) = U(0)``), discretised
  exactly for a measurement linear between the output steps (`mean_wind_estimate`).
  The measured wind is ``U(t) + (U(t) / U_ref) u'(t)``, ``u'`` the along-wind gust at
  mid-span, when the wind field gives it (`_gust_at_mid`).
* **Turbulence** (``simulation.turbulence``): the field of `core.simulation.turbulence`
  is generated once, at the storm's highest mean wind ``U_ref``, and its generalised
  forces at time ``t`` are scaled by ``(U(t) / U_ref)^2``: the gusts' intensity grows
  as ``U`` (fixed turbulence intensity) and the quasi-steady loads as ``U sigma``.  The
  spectral shape (the integral time scale ``L / U``, the coherence's ``f dx / U`` and
  the admittance's reduced frequency) is that of ``U_ref``: an approximation, exact at
  ``U_ref`` (the end of the ramp), whose gusts at lower speeds are too fast (their
  time scale ``L / U_ref`` is shorter than ``L / U``, by ``U / U_ref``: 0.6 at 40 m/s
  on the design storm); the 2400 m bridge's open-loop pitch RMS at 41 m/s comes out
  about 20 % above that of a field made at 41 m/s (heave 1-3 %).
* **The actuator** (``actuator``): servo, angle and rate limits, the servo's stops,
  the exact delay and the sensor noise, as in `core.simulation.actuator`.
* **The initial state**: under turbulence both loops start at rest; without it from
  the initial twist ``simulation.twist_deg`` (`core.simulation.deck.initial_modal_twist`),
  so that a slow ramp shows the decay or growth of the frozen-speed damping.

The march is `core.simulation.lpv_march` (classical RK4 with the matrices evaluated at
the midpoint of every internal step; method and errors there).  A loop *diverges*
when its pitch at mid-span passes ``storm.diverged_deg`` or a value leaves floating
point: its march stops there and its later samples are ``None`` in JSON.
"""

from __future__ import annotations

import inspect
import math
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.signal
from numpy.typing import NDArray

from core.control.costs import size_scale
from core.control.schedule import ScheduledController, design_schedule, observer_gains
from core.errors import InputError, Problem
from core.jsonsafe import finite_or_none
from core.plant import plant_equations, polynomial_plant
from core.progress import Phases, Progress
from core.result import Result
from core.session import MAX_SIMULATION_STEPS, Session, check_key
from core.session.checks import with_values
from core.simulation.actuator import MAX_INTERNAL_STEPS, Limits, loop_rows
from core.simulation.deck import ModalDeck, initial_modal_twist
from core.simulation.lpv_march import (
    OPEN_STEP_COST,
    STEP_COST,
    STEP_RHO,
    LPVLoop,
    LPVRun,
    MarchStep,
    ObserverSchedule,
    lpv_march,
    march_step,
)
from core.simulation.results import LimitUse, limit_notes
from core.simulation.turbulence import foh_discretise, force_history, force_input

#: Most samples of a stored series; a longer storm stores every k-th output step (the
#: statistics use them all).
MAX_STORED = 20_000

#: Measured CPU cost (s) of `design_schedule` with the default speeds, 2400 m bridge,
#: 11 flaps (144 states, one BLAS thread): 12 to 14.7 s (open loop 1.7, 8 designs 5.2,
#: checks 5.1), scaled with the square of the state count; of the wind field per output
#: step (0.1 to 0.26 s for 12 001 steps, 2400 m bridge).
SCHEDULE_COST = 12.0
FIELD_STEP_COST = 1.5e-5

#: Spectral radius (1/s) assumed by the progress estimate before the loop is known: the
#: 2400 m bridge's (6.4 1/s), a servo's, the Padé delay's fastest pole (206 1/s at order
#: 6 and 0.05 s: 1.72 order / delay).
RADIUS_GUESS = 6.5
PADE_RADIUS = 1.75


def _radius_guess(actuator) -> float:
    servo = 0.0 if actuator.bandwidth_hz is None else 2 * math.pi * actuator.bandwidth_hz
    pade = PADE_RADIUS * actuator.pade_order / actuator.delay_s if actuator.delay_s else 0.0
    return max(RADIUS_GUESS, servo, pade)


@dataclass(frozen=True, eq=False)
class StormLoop(Result):
    """One loop of the storm at the output steps (NaN after divergence).

    ``pitch_mid`` (rad, nose-up), ``heave_mid`` (m, positive down) at mid-span;
    ``flap_max_deg`` the largest flap angle per step (``None``: open loop); ``use`` how
    often the limits acted (internal steps marched); ``diverged_step`` the output step
    where it diverged (``None``: never); ``time_step`` (s).
    """

    pitch_mid: NDArray[np.float64]
    heave_mid: NDArray[np.float64]
    flap_max_deg: NDArray[np.float64] | None
    use: LimitUse
    diverged_step: int | None
    time_step: float

    @property
    def diverged(self) -> bool:
        return self.diverged_step is not None

    @property
    def diverged_time(self) -> float | None:
        """s; ``None`` when the loop did not diverge."""
        return None if self.diverged_step is None else self.diverged_step * self.time_step

    @property
    def max_pitch_deg(self) -> float:
        """Largest ``|pitch_mid|`` of the steps marched (deg; the divergence step's too)."""
        finite = np.abs(self.pitch_mid[np.isfinite(self.pitch_mid)])
        return math.degrees(float(finite.max())) if finite.size else math.inf

    def tables(self) -> dict[str, Any]:  # its series are `StormResult`'s tables
        return {}

    def to_dict(self, index: NDArray[np.intp]) -> dict[str, Any]:
        """JSON-ready, the series at the output steps ``index``."""
        return {
            "pitch_mid": _series(self.pitch_mid[index]),
            "heave_mid": _series(self.heave_mid[index]),
            "flap_max_deg": None
            if self.flap_max_deg is None
            else _series(self.flap_max_deg[index]),
            "saturated_fraction": float(self.use.saturated_fraction),
            "max_rate_deg_s": float(math.degrees(self.use.max_rate)),
            "diverged": self.diverged,
            "diverged_time": self.diverged_time,
            "max_pitch_deg": finite_or_none(self.max_pitch_deg),
        }


def _series(values: NDArray[np.float64]) -> list[float | None]:
    return [finite_or_none(v) for v in values.tolist()]


@dataclass(frozen=True, eq=False)
class StormResult(Result):
    """The storm's open and closed loops beside the mean wind and its estimate.

    ``time``, ``wind_mean`` (``U``, m/s), ``wind_estimate`` (``Uhat``, m/s) at every
    output step; ``settings`` the ``"storm"`` entry of `to_dict`; ``stored`` the output
    steps the JSON series hold (all, or every k-th of a long storm: `MAX_STORED`).
    """

    time: NDArray[np.float64]
    wind_mean: NDArray[np.float64]
    wind_estimate: NDArray[np.float64]
    settings: dict[str, Any]
    open_loop: StormLoop
    closed_loop: StormLoop
    stored: NDArray[np.intp]
    notes: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        index = self.stored
        return {
            "kind": "storm",
            "time": _series(self.time[index]),
            "wind_mean": _series(self.wind_mean[index]),
            "wind_estimate": _series(self.wind_estimate[index]),
            "storm": self.settings,
            "open": self.open_loop.to_dict(index),
            "closed": self.closed_loop.to_dict(index),
            "feedback": "positive: u = K y",
            "notes": list(self.notes),
            "timings": {k: round(v, 4) for k, v in self.timings.items()},
        }


def mean_wind(
    start: float, end: float, ramp_s: float, time_: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``U(t)`` (m/s): linear from ``start`` to ``end`` over ``ramp_s`` (s), then held
    (``ramp_s = 0``: ``end`` from ``t = 0``)."""
    if ramp_s <= 0:
        return np.full(time_.shape, float(end))
    return start + (end - start) * np.clip(time_ / ramp_s, 0.0, 1.0)


def mean_wind_estimate(
    measured: NDArray[np.float64], time_step: float, filter_s: float, start: float
) -> NDArray[np.float64]:
    """``Uhat' = (U_m - Uhat) / filter_s`` from ``Uhat(0) = start``, at the output steps.

    The measured wind ``U_m`` (m/s, one sample per output step ``time_step``) is taken
    linear between its samples, for which the first-order-hold discretisation
    (`core.simulation.turbulence.foh_discretise`) is exact:
    ``Uhat_{k+1} = a Uhat_k + b0 U_m,k + b1 U_m,k+1``.
    """
    Ad, B0, B1 = foh_discretise(
        np.array([[-1.0 / filter_s]]), np.array([[1.0 / filter_s]]), time_step
    )
    a, b0, b1 = float(Ad[0, 0]), float(B0[0, 0]), float(B1[0, 0])
    measured = np.asarray(measured, dtype=float)
    out = np.empty(measured.size)
    out[0] = start
    if measured.size > 1:
        drive = b0 * measured[:-1] + b1 * measured[1:]
        out[1:], _ = scipy.signal.lfilter([1.0], [1.0, -a], drive, zi=[a * start])
    return out


def _settings(session: Session, options: dict[str, Any]):
    """The storm's validated settings: defaults from the session, overrides as their keys."""
    unknown = set(options) - set(inspect.signature(run_storm).parameters)
    if unknown:
        raise TypeError(f"unknown storm options: {sorted(unknown)}")
    storm, sim = session.storm, session.simulation

    def value(name: str, key: str, default):
        given = options.get(name)
        return default if given is None else check_key(key, given)

    start = value("start_speed", "storm.start_speed", storm.start_speed)
    end = value("end_speed", "storm.end_speed", storm.end_speed)
    ramp = value("ramp_s", "storm.ramp_s", storm.ramp_s)
    length = value("duration", "storm.duration_s", storm.duration_s)
    if length is None:
        if ramp <= 0:
            raise InputError(Problem("storm.duration_s", "must be set when storm.ramp_s is 0"))
        length = ramp
    on = value("scheduled", "storm.scheduled", storm.scheduled)
    turb = value("turbulence", "simulation.turbulence", sim.turbulence)
    seed = value("seed", "simulation.seed", sim.seed)
    dt = sim.time_step
    if dt > length:
        raise InputError(
            Problem("simulation.time_step", f"must be <= the storm's duration {length:g} s")
        )
    steps = max(1, round(length / dt))
    if steps > MAX_SIMULATION_STEPS:
        raise InputError(
            Problem(
                "storm.duration_s",
                f"gives {steps:,} steps of simulation.time_step = {dt:g} s (at most "
                f"{MAX_SIMULATION_STEPS:,}); shorten it or lengthen the step",
            )
        )
    return start, end, ramp, steps, bool(on), bool(turb), int(seed), dt


@dataclass(frozen=True, eq=False)
class StormSetup:
    """What the storm's marches need (`prepare_storm`): the ``session`` (with the seed),
    the ``schedule``, the series at the output steps (``time``, ``wind_mean``,
    ``wind_estimate``, ``schedule_speed`` the controller's speed: the estimate, or the
    fixed design's), the gust ``forces`` (nt, n) or ``None``, the initial plant state
    ``x0``, the ``loops`` and their internal ``steps`` (keyed ``"open"``, ``"closed"``),
    the divergence ``watch`` of `lpv_march`, the ``phases`` of the progress, the
    ``settings`` (JSON ``"storm"``), ``notes`` and ``timings`` so far."""

    session: Session
    schedule: ScheduledController
    time: NDArray[np.float64]
    wind_mean: NDArray[np.float64]
    wind_estimate: NDArray[np.float64]
    schedule_speed: NDArray[np.float64]
    forces: NDArray[np.float64] | None
    x0: NDArray[np.float64]
    loops: dict[str, LPVLoop]
    steps: dict[str, MarchStep]
    watch: tuple[int, float]
    phases: Phases
    settings: dict[str, Any]
    notes: list[str]
    timings: dict[str, float]


def prepare_storm(session: Session, **options: Any) -> StormSetup:
    """The storm's schedule, wind, loops and internal steps; ``options``: the keyword
    arguments of `run_storm`."""
    start, end, ramp, steps, on, turb, seed, dt = _settings(session, options)
    schedule, flaps, cancel = options.get("schedule"), options.get("flaps"), options.get("cancel")
    if seed != session.simulation.seed:
        session = with_values(session, {"simulation.seed": seed})
    if schedule is not None and flaps is not None and flaps != len(schedule.flapped_elements):
        given = len(schedule.flapped_elements)
        raise InputError(Problem("flaps.count", f"the schedule given has {given} flaps"))
    scale = size_scale(session)

    def guess(radius: float) -> int:  # the internal steps, for the progress only
        return steps * max(1, math.ceil(dt * radius / STEP_RHO))

    phases = Phases(
        options.get("progress"),
        [
            ("schedule", 0.0 if schedule is not None else SCHEDULE_COST * scale),
            ("wind field", FIELD_STEP_COST * steps if turb else 0.0),
            ("open march", OPEN_STEP_COST * guess(RADIUS_GUESS)),
            ("closed march", STEP_COST * guess(_radius_guess(session.actuator))),
        ],
    )
    timings: dict[str, float] = {}
    notes: list[str] = []
    if schedule is None:
        clock = time.perf_counter()
        schedule = design_schedule(
            session,
            flaps=flaps,
            coverage=options.get("coverage"),
            gamma_factor=options.get("gamma_factor"),
            progress=phases.part("schedule", "schedule: "),
            cancel=cancel,
        )
        timings["schedule_s"] = time.perf_counter() - clock
    if end is None:
        end = schedule.speeds[-1]
    time_ = np.arange(steps + 1) * dt
    U = mean_wind(start, end, ramp, time_)
    U_ref = float(U.max())

    # the storm's plant (no Padé delay) and where the deck is read
    clock = time.perf_counter()
    indices = [e.index for e in schedule.flapped_elements]
    plant = schedule.model
    if plant.reference.info.get("delay_states", 0):
        low = float(U.min())
        plant = polynomial_plant(session, 0.8 * low, 1.2 * U_ref, flaps=indices, delay=False)
    eq, meta = plant_equations(session, U_ref, model="fe", flaps=indices)
    G = -np.linalg.solve(eq.M, eq.Mb)  # eta = q + G beta; M, Mb do not vary with U
    deck = ModalDeck.of(meta["basis"])
    mid = 0.5 * sum(deck.main)
    heave_row, pitch_row = deck.rows_at(mid)
    sig = loop_rows(plant.reference, eq.n, G, plant.order)
    deck_rows = np.vstack([pitch_row, heave_row])
    rows = (deck_rows @ sig.eta_x, deck_rows @ sig.eta_v)
    timings["setup_s"] = time.perf_counter() - clock

    # the wind: forces, measurement, estimate
    forces, measured, BF = None, U, None
    if turb:
        phases.report("wind field", 0, 1, f"wind field at {U_ref:g} m/s")
        clock = time.perf_counter()
        gust = force_history(session, meta["basis"], U_ref, steps * dt, dt, mid, cancel)
        forces = gust.forces * np.square(U / U_ref)[:, None]
        BF = force_input(eq.M, plant.order)
        u_mid = gust.wind_u_mid  # the anemometer's gust (core.simulation.turbulence)
        if u_mid is None:
            notes.append(
                "the wind field gives no along-wind gust at mid-span: the mean-wind "
                "estimate filters the mean wind alone (no gust in the measured wind)"
            )
        else:
            measured = U + (U / U_ref) * u_mid
        notes.append(
            f"turbulence: one field at the highest mean wind {U_ref:g} m/s (seed {seed}), "
            "its forces scaled by (U(t) / U_ref)^2; the spectral shape is U_ref's (an "
            "approximation below U_ref: gusts too fast there, the response somewhat high)"
        )
        timings["field_s"] = time.perf_counter() - clock
    estimate = mean_wind_estimate(measured, dt, schedule.filter_s, float(U[0]))
    x0 = np.zeros(plant.order)
    if not turb:
        x0[: eq.n], initial = initial_modal_twist(deck, math.radians(session.simulation.twist_deg))
        notes.append(
            f"both loops start from the twist {session.simulation.twist_deg:g} deg at mid-span "
            f"(projected {initial['projected_twist_mid_deg']:.4g} deg)"
        )

    # the controller
    if on:
        lo, hi = schedule.speeds[0], schedule.speeds[-1]
        # beyond the design speeds the end design as it is, model and gains: the
        # controller `ScheduledController.controller_at` gives (and the envelope judges)
        controller, fixed = ObserverSchedule.of(schedule), None
        schedule_speed = np.clip(estimate, lo, hi)
        if min(U.min(), estimate.min()) < lo or max(U_ref, estimate.max()) > hi:
            notes.append(
                f"the wind leaves the design speeds {lo:g} to {hi:g} m/s: the end designs "
                "are used as they are beyond them"
            )
    else:
        fixed = U_ref
        gains = observer_gains(*schedule.model.matrices(fixed), schedule.factor, fixed, cancel)
        controller = ObserverSchedule.fixed(schedule.model, gains)
        schedule_speed = np.full(U.shape, fixed)
        notes.append(
            f"one controller (storm.scheduled false): the observer-form design at {fixed:g} m/s "
            "from t = 0; the wind estimate is reported, not used"
        )
    limits = Limits.of(session)
    loops = {
        "open": LPVLoop(plant, None, limits, rows, force_input=BF),
        "closed": LPVLoop(
            plant, controller, limits, rows, (sig.beta_x, sig.beta_v), sig.servo, BF
        ),
    }
    clock = time.perf_counter()
    steps_of = {
        "open": march_step(loops["open"], U, None, dt),
        "closed": march_step(loops["closed"], U, schedule_speed, dt),
    }
    timings["step_s"] = time.perf_counter() - clock
    for step in steps_of.values():
        if steps * step.per_step > MAX_INTERNAL_STEPS:
            text = f"{steps * step.per_step:,} internal steps, at most {MAX_INTERNAL_STEPS:,}"
            why = f"sets the storm's internal step to {step.h:.3g} s ({step.bound}): {text}"
            raise InputError(Problem(step.key, why))
    notes[:0] = [
        f"{name} loop: classical RK4 at {step.h:.4g} s ({step.per_step} per output step: "
        f"{step.bound}; frozen spectral radius {step.radius:.4g} 1/s), the matrices at each "
        "internal step's midpoint speeds"
        for name, step in steps_of.items()
    ]
    settings = {
        "start_speed": float(start),
        "end_speed": float(end),
        "ramp_s": float(ramp),
        "duration": float(steps * dt),
        "time_step": float(dt),
        "internal_step": float(steps_of["closed"].h),
        "internal_step_open": float(steps_of["open"].h),
        "turbulence": turb,
        "seed": seed,
        "scheduled": on,
        "filter_s": float(schedule.filter_s),
        "design_speeds": [float(s) for s in schedule.speeds],
        "fixed_speed": fixed,
    }
    watch = (0, math.radians(session.storm.diverged_deg))
    return StormSetup(
        session,
        schedule,
        time_,
        U,
        estimate,
        schedule_speed,
        forces,
        x0,
        loops,
        steps_of,
        watch,
        phases,
        settings,
        notes,
        timings,
    )


def march_storm(
    setup: StormSetup,
    name: str,
    *,
    per_step: int | None = None,
    cancel: threading.Event | None = None,
) -> LPVRun:
    """March the storm's ``"open"`` or ``"closed"`` loop (`lpv_march`), at its own
    internal step unless ``per_step`` is given; progress on ``setup.phases``."""
    phase = f"{name} march"
    setup.phases.report(phase, 0, 1, f"{name} loop")
    return lpv_march(
        setup.loops[name],
        setup.x0,
        plant_speed=setup.wind_mean,
        schedule_speed=setup.schedule_speed if name == "closed" else None,
        time_step=setup.settings["time_step"],
        per_step=setup.steps[name].per_step if per_step is None else per_step,
        forces=setup.forces,
        watch=setup.watch,
        cancel=cancel,
        progress=setup.phases.part(phase, f"{name} loop: "),
    )


def run_storm(
    session: Session,
    *,
    start_speed: float | None = None,
    end_speed: float | None = None,
    ramp_s: float | None = None,
    duration: float | None = None,
    scheduled: bool | None = None,
    turbulence: bool | None = None,
    seed: int | None = None,
    flaps: int | None = None,
    coverage: float | None = None,
    gamma_factor: float | None = None,
    schedule: ScheduledController | None = None,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> StormResult:
    """The storm's open and closed loops (module docstring).

    Parameters
    ----------
    session
        Validated session (thin aerofoil).
    start_speed, end_speed, ramp_s, duration, scheduled
        Default the ``storm`` block's (``end_speed`` null: the schedule's highest
        design speed; ``duration`` null: ``ramp_s``), each checked as its key.
    turbulence, seed
        Default ``simulation.turbulence`` and ``simulation.seed``.
    flaps, coverage, gamma_factor
        The schedule's design (`core.control.schedule.design_schedule`); unused with
        ``schedule``.
    schedule
        A scheduled controller already designed for this session (reused).
    progress, cancel
        ``progress(done, total, text)`` over the phases (schedule, wind field, open
        march, closed march) in estimated CPU milliseconds; ``cancel`` checked inside
        each (at most `core.simulation.lpv_march.CHECK_EVERY` internal steps apart).

    Raises
    ------
    InputError
        A bad request, naming the key.
    NumericalError
        No schedule (synthesis failure), or the implicit flap command does not converge.
    Cancelled
        ``cancel`` was set.
    """
    options = dict(locals())  # the keyword arguments as given (the first statement)
    del options["session"]
    started = time.perf_counter()
    setup = prepare_storm(session, **options)
    timings, dt = setup.timings, setup.settings["time_step"]
    runs = {}
    for name in ("open", "closed"):
        clock = time.perf_counter()
        runs[name] = march_storm(setup, name, cancel=cancel)
        timings[f"{name}_march_s"] = time.perf_counter() - clock
    loops = {name: _loop(run, dt) for name, run in runs.items()}
    notes = list(setup.notes)
    for name, loop in loops.items():
        if loop.diverged:
            notes.append(
                f"the {name} loop diverged at t = {loop.diverged_time:.1f} s (mean wind "
                f"{setup.wind_mean[loop.diverged_step]:.4g} m/s): |pitch at mid-span| passed "
                f"storm.diverged_deg = {setup.session.storm.diverged_deg:g} deg or left "
                "floating point; its march stops"
            )
    notes.extend(limit_notes(setup.session, runs["closed"].use, dt))
    stored = np.arange(setup.time.size)
    if stored.size > MAX_STORED:
        stride = math.ceil(stored.size / MAX_STORED)
        stored = np.unique(np.append(stored[::stride], stored[-1]))  # the last sample too
        notes.append(
            f"the series hold every {stride}th output step ({stored.size} samples); the "
            "statistics use every step"
        )
    notes.extend(f"schedule: {text}" for text in setup.schedule.notes)
    timings["total_s"] = time.perf_counter() - started
    end = setup.settings["end_speed"]
    setup.phases.finish(f"storm {setup.settings['start_speed']:g} to {end:g} m/s")
    return StormResult(
        setup.time,
        setup.wind_mean,
        setup.wind_estimate,
        dict(setup.settings),
        loops["open"],
        loops["closed"],
        stored,
        notes,
        timings,
    )


def _loop(run: LPVRun, dt: float) -> StormLoop:
    flap_max = None if run.flaps is None else np.degrees(np.max(np.abs(run.flaps), axis=1))
    return StormLoop(run.out[:, 0], run.out[:, 1], flap_max, run.use, run.stopped, dt)


__all__ = [
    "MAX_STORED",
    "StormLoop",
    "StormResult",
    "StormSetup",
    "march_storm",
    "mean_wind",
    "mean_wind_estimate",
    "prepare_storm",
    "run_storm",
]
