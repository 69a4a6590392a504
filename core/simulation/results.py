"""Results of a time simulation: `LoopHistory` (the deck response of one loop)
and `SimulationResult` (open and closed loop at one wind speed), with their
JSON-ready form; and what a result says: how often the flap limits acted, on the
actual flap angles (`LimitUse`, counted by `LimitTally`; `FreeCheck`: whether they act
on the linear loop at all; `limit_notes`), the warning beyond the thin-aerofoil range
(`flap_warnings`, `FLAP_LIMIT_DEG`), the envelope rates and the turbulence
statistics (`turbulence_summary`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from core.control import DesignedController, closed_loop
from core.plant import Plant
from core.result import Result
from core.session import Session
from core.simulation.turbulence import GustForces, require_finite, rms_statistics, rms_window

#: Flap angle (deg) beyond which thin-aerofoil theory is no longer trusted (the
#: default of ``actuator.max_angle_deg``, the limit the simulation applies).
FLAP_LIMIT_DEG = 15.0

#: A flap is at its angle limit within this fraction of it (0.1 %): a servo whose
#: command is held at the limit approaches it exponentially (a 3 Hz first-order servo
#: is within 0.1 % after 0.37 s); at a stop, or with ideal drives, it is exactly there.
SATURATION_BAND = 1e-3


@dataclass(frozen=True, eq=False)
class LoopHistory(Result):
    """Deck response of one loop at mid-span and one-third span.

    Attributes
    ----------
    time : ndarray, shape (N,)
        s, from 0 in steps of ``time_step``.
    heave_mid, heave_third : ndarray, shape (N,)
        Vertical displacement (m, positive down).
    pitch_mid, pitch_third : ndarray, shape (N,)
        Pitch (rad, nose-up).
    flaps : dict of str to ndarray
        Closed loop only: chosen flap angles (deg), keyed by input name.
    flap_max_deg : ndarray or None
        Closed loop only: ``max_i |beta_i|`` over all flaps (deg) per step.
    """

    time: NDArray[np.float64]
    heave_mid: NDArray[np.float64]
    pitch_mid: NDArray[np.float64]
    heave_third: NDArray[np.float64]
    pitch_third: NDArray[np.float64]
    flaps: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    flap_max_deg: NDArray[np.float64] | None = None

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "time": _list(self.time),
            "pitch_mid": _list(self.pitch_mid),
            "heave_mid": _list(self.heave_mid),
            "pitch_third": _list(self.pitch_third),
            "heave_third": _list(self.heave_third),
            "pitch_mid_deg": _list(np.degrees(self.pitch_mid)),
            "pitch_third_deg": _list(np.degrees(self.pitch_third)),
        }
        if self.flap_max_deg is not None:
            out["flap_max_deg"] = _list(self.flap_max_deg)
            out["flaps"] = {name: _list(v) for name, v in self.flaps.items()}
        return out


def _list(values: NDArray[np.float64]) -> list[float]:
    return [float(v) for v in values]


@dataclass(frozen=True, eq=False)
class SimulationResult(Result):
    """Open- and closed-loop histories at one wind speed.

    Attributes
    ----------
    speed : float
        Wind speed (m/s).
    design : str
        ``"fe"`` or ``"diagonal"``.
    controller_order : int
        States of the controller simulated (the reduced one with ``order``).
    gamma : float or None
        Its achieved robustness index on the plant (``None``: not stabilising).
    open_loop, closed_loop : LoopHistory
    warnings : list of str
        Flap angles beyond `FLAP_LIMIT_DEG` (only with ``actuator.max_angle_deg``
        above it), an unstable closed loop.
    points : dict
        ``{"mid": x, "third": x}``: where the deck is read (m from the left end).
    flap_positions : dict
        ``x_mid`` (m) of the element of each reported flap.
    rates : dict
        Largest real part of the open- and closed-loop eigenvalues (1/s) and
        the mid-span pitch envelope rate of each history (1/s; see docs).
    initial : dict
        The twist asked for and what the modal projection keeps of it
        (under turbulence: ``{"twist_deg": 0, "state": "rest ..."}``).
    duration, time_step : float
        Simulated time and output step (s).
    notes : list of str
        Among them what the actuator did: the angle limit applied and how often
        it was reached (share of the time, first time), the rate limit, the
        delay and the noise when they are set.
    timings : dict
        ``design_s``, ``march_s`` (the loops' discretisation, march and
        outputs) and, under turbulence, ``field_s`` (the wind field and its
        forces), CPU seconds.
    turbulence : dict or None
        ``None`` for the initial-twist simulation.  Under turbulence
        (`core.simulation.turbulence`; both loops start at rest)::

            {"seed": int, "f_max_hz": float (highest frequency synthesised),
             "wind_w_mid": ndarray (nt,) (m/s, positive up, the physical gust
                 at mid-main-span, not the admittance-filtered load field),
             "rms_wind_w_mid": float (m/s, whole record),
             "rms": {"open_loop": {...} or None, "closed_loop": {...} or None}}

        Each loop's statistics (``None`` when the loop is unstable: no
        stationary response) are RMS about zero over ``t >= window_start_s``
        (the start-up transient left out, `core.simulation.turbulence.rms_window`):
        ``window_start_s`` (s), ``rms_heave_mid``, ``rms_heave_third`` (m),
        ``rms_pitch_mid``, ``rms_pitch_third`` (rad); the closed loop also
        ``rms_flaps_deg`` (the reported flaps, deg), ``rms_flap_deg_max`` (the
        largest over all flaps, deg) and ``rms_flap_rate_deg_s_max`` (deg/s).
    saturated_fraction : float
        Closed loop: the share of the time (internal steps) with any flap at its
        angle limit ``actuator.max_angle_deg``, measured on the actual flap angles
        (ideal drives: the limited command; a servo: its angle state, held by the
        stops), within `SATURATION_BAND` of the limit; 0 to 1.
    saturated_first_s : float or None
        When that happened first (s); ``None``: never.
    rate_limited_fraction : float
        Closed loop: the share of the time the rate limit held any flap back (the
        command's rate limiter, or a servo's stop on its rate).
    max_rate_deg_s : float
        Closed loop: the largest rate of the actual flap angles (deg/s),
        ``|beta_{j+1} - beta_j| / h`` over the internal steps ``h``
        (`core.simulation.actuator.internal_step`).
    actuator : dict
        The settings used: ``servo`` (``"ideal"``, ``"first-order"``,
        ``"second-order"``), ``bandwidth_hz``, ``damping``, ``delay_s``,
        ``max_angle_deg``, ``max_rate_deg_s``, ``sensor_noise_rad``,
        ``internal_step_s`` (the step of the nonlinear march and of the limit
        checks) and ``march``: ``"linear"`` (nothing nonlinear acted: the exact
        linear march) or ``"nonlinear"`` (`core.simulation.actuator.deviation_march`).
    """

    speed: float
    design: str
    controller_order: int
    gamma: float | None
    open_loop: LoopHistory
    closed_loop: LoopHistory
    warnings: list[str]
    points: dict[str, float]
    flap_positions: dict[str, float]
    rates: dict[str, float | None]
    initial: dict[str, Any]
    duration: float
    time_step: float
    notes: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    turbulence: dict[str, Any] | None = None
    saturated_fraction: float = 0.0
    saturated_first_s: float | None = None
    rate_limited_fraction: float = 0.0
    max_rate_deg_s: float = 0.0
    actuator: dict[str, Any] = field(default_factory=dict)

    @property
    def flap_max(self) -> float:
        """Largest flap angle of the whole closed-loop run (deg)."""
        assert self.closed_loop.flap_max_deg is not None
        return float(np.max(self.closed_loop.flap_max_deg))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form; ``"turbulence"`` is present only under turbulence."""
        out = {
            "speed": self.speed,
            "design": self.design,
            "controller_order": self.controller_order,
            "gamma": self.gamma,
            "feedback": "positive: u = K y",
            "duration": self.duration,
            "time_step": self.time_step,
            "points": self.points,
            "flap_positions": self.flap_positions,
            "initial": self.initial,
            "rates": self.rates,
            "flap_max_deg_overall": self.flap_max,
            "saturated_fraction": self.saturated_fraction,
            "saturated_first_s": self.saturated_first_s,
            "rate_limited_fraction": self.rate_limited_fraction,
            "max_rate_deg_s": self.max_rate_deg_s,
            "actuator": self.actuator,
            "open_loop": self.open_loop.to_dict(),
            "closed_loop": self.closed_loop.to_dict(),
            "warnings": self.warnings,
            "notes": self.notes,
            "timings": self.timings,
        }
        if self.turbulence is not None:
            out["turbulence"] = {
                **self.turbulence,
                "wind_w_mid": _list(self.turbulence["wind_w_mid"]),
            }
        return out


# --------------------------------------------------------------------------
# What the result says
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class LimitUse:
    """How often the limits acted (closed loop), measured on the actual flap angles:
    the share of the internal steps with any flap at its angle limit (within
    `SATURATION_BAND`), and with the rate limit holding any flap back; when a flap was
    first at the limit (s); the largest flap rate ``max |beta_{j+1} - beta_j| / h``
    (rad/s) over the internal steps from ``t = 0`` (an ideal drive's jump at the
    switch-on, from rest to its first command, is not a rate)."""

    saturated_fraction: float = 0.0
    rate_limited_fraction: float = 0.0
    first_saturated_s: float | None = None
    max_rate: float = 0.0


class LimitTally:
    """`LimitUse` counted over consecutive chunks of internal steps (vectorised).

    ``max_angle`` (rad), ``h`` the internal step (s), ``total`` the internal steps of
    the run (the last, at ``t = total h``, is not held over and not counted).
    """

    def __init__(self, max_angle: float, h: float, total: int):
        self.max_angle, self.h, self.total = max_angle, h, total
        self.saturated = self.rate_limited = 0
        self.first: float | None = None
        self.max_step = 0.0
        self.last: NDArray[np.float64] | None = None  # the flaps before the next chunk

    def add(self, start: int, beta: NDArray[np.float64], held=None) -> None:
        """The flap angles (rad), (J, m), at the internal steps ``start .. start + J - 1``;
        ``held`` (J,) bool: whether the rate limit held a flap back there."""
        if not beta.shape[0]:
            return
        counted = max(0, min(beta.shape[0], self.total - start))
        at = np.any(np.abs(beta[:counted]) >= self.max_angle * (1 - SATURATION_BAND), axis=1)
        if self.first is None and at.any():
            self.first = (start + int(np.argmax(at))) * self.h
        self.saturated += int(np.count_nonzero(at))
        if held is not None:
            self.rate_limited += int(np.count_nonzero(held[:counted]))
        series = beta if self.last is None else np.vstack([self.last, beta])
        if series.shape[0] > 1:
            self.max_step = max(self.max_step, float(np.max(np.abs(np.diff(series, axis=0)))))
        self.last = beta[-1:].copy()

    def use(self) -> LimitUse:
        return LimitUse(
            saturated_fraction=self.saturated / self.total,
            rate_limited_fraction=self.rate_limited / self.total,
            first_saturated_s=self.first,
            max_rate=self.max_step / self.h,
        )


class FreeCheck:
    """Whether no limit acts on the linear loop, fed its values at the internal steps.

    Rows, in consecutive chunks from ``t = 0``: flap angles ``beta`` (m), commands ``u``
    (m) and, with a second-order servo, flap rates ``beta'`` (m).  The conditions of the
    limiter and the stops of `core.simulation.actuator.deviation_march` (then its
    deviations stay zero and it is the linear march): ``|u| <= max_angle``; with a rate
    limit ``u_0 = 0`` (the flaps rest before ``t = 0``) and ``|u_{j+1} - u_j| <=
    max_rate h``; with a servo also ``|beta| < max_angle`` and, with a rate limit,
    ``|beta_{j+1} - beta_j| <= max_rate h`` and ``|beta'| <= max_rate``.
    """

    def __init__(self, max_angle: float, max_rate: float | None, h: float, m: int, servo: bool):
        self.max_angle, self.max_rate, self.h, self.m = max_angle, max_rate, h, m
        self.servo = servo
        self.free = True
        self._last: NDArray[np.float64] | None = None

    def add(self, values: NDArray[np.float64]) -> bool:
        """Check the next internal steps (J, 2m or 3m); returns `free`."""
        if not self.free or not values.shape[0]:
            return self.free
        require_finite(values, "closed-loop response")
        m, a, rate = self.m, self.max_angle, self.max_rate
        ok = bool(np.all(np.abs(values[:, m : 2 * m]) <= a))
        if self.servo:
            ok = ok and bool(np.all(np.abs(values[:, :m]) < a))
        if ok and rate is not None:
            series = values[:, : 2 * m]
            if self._last is None:
                ok = bool(np.all(series[0, m:] == 0))
            else:
                series = np.vstack([self._last, series])
            ok = ok and bool(np.all(np.abs(np.diff(series, axis=0)) <= rate * self.h))
            ok = ok and bool(np.all(np.abs(values[:, 2 * m :]) <= rate))
        self._last = values[-1:, : 2 * m]
        self.free = ok
        return ok


def chosen_flaps(plant: Plant) -> list[int]:
    """Element positions (0-based) of the middle, leftmost and midway flapped elements."""
    k = len(plant.flapped_elements)
    mid = k // 2
    return list(dict.fromkeys([mid, 0, mid // 2]))


def envelope_rate(time_: NDArray[np.float64], signal: NDArray[np.float64]) -> float | None:
    """Growth (> 0) or decay (< 0) rate of a history's envelope (1/s).

    ``ln(peak of the last quarter / peak of the first quarter)`` over the
    distance between the two quarters' centres (three quarters of the run).
    """
    q = len(signal) // 4
    if q < 1:
        return None
    first, last = np.max(np.abs(signal[:q])), np.max(np.abs(signal[-q:]))
    span = 0.75 * (time_[-1] - time_[0])
    if first <= 0 or last <= 0 or span <= 0:
        return None
    return float(math.log(last / first) / span)


def flap_warnings(
    time_: NDArray[np.float64], angles_deg: NDArray[np.float64], names: list[str]
) -> list[str]:
    """One warning when any flap passes `FLAP_LIMIT_DEG` (first time, duration, peak).

    Only an angle limit ``actuator.max_angle_deg`` above `FLAP_LIMIT_DEG` lets a
    flap get there.
    """
    peak = np.max(np.abs(angles_deg), axis=1)
    over = peak > FLAP_LIMIT_DEG
    if not np.any(over):
        return []
    dt = time_[1] - time_[0] if len(time_) > 1 else 0.0
    j, i = np.unravel_index(np.argmax(np.abs(angles_deg)), angles_deg.shape)
    first = time_[np.argmax(over)]
    return [
        f"flap angles exceed {FLAP_LIMIT_DEG:g} deg (the range of thin-aerofoil theory) "
        f"from t = {first:.2f} s, for {np.count_nonzero(over) * dt:.2f} s in all; the "
        f"largest is {abs(angles_deg[j, i]):.1f} deg ({names[i]} at t = {time_[j]:.2f} s)"
    ]


def limit_notes(session: Session, use: LimitUse, time_step: float) -> list[str]:
    """The notes on the actuator: the angle limit applied and how often it was reached
    (share of the time, first time), the rate limit, the delay and the noise when set.

    ``time_step`` is the output step (s) each noise sample is held over.
    """
    a = session.actuator
    # with a servo the limits are also the flap's physical stops (core.simulation.actuator)
    on = "the command" if a.bandwidth_hz is None else "the command and as the flap's stops"
    applied = (
        f"flap angle limit +-{a.max_angle_deg:g} deg applied to {on} (actuator.max_angle_deg)"
    )
    if use.saturated_fraction > 0:
        notes = [
            f"{applied}: the flaps reached it {100 * use.saturated_fraction:.3g} % of the "
            f"time, first at t = {use.first_saturated_s:.2f} s"
        ]
    else:
        notes = [f"{applied}, never reached"]
    if a.max_rate_deg_s is not None:
        held = use.rate_limited_fraction
        notes.append(
            f"flap rate limit {a.max_rate_deg_s:g} deg/s applied (actuator.max_rate_deg_s): "
            + (f"reached {100 * held:.3g} % of the time" if held > 0 else "never reached")
        )
    if a.delay_s > 0:
        notes.append(
            f"delay {a.delay_s:g} s applied exactly to the measured pitch (the linear "
            f"analyses use its Padé approximation of order {a.pade_order})"
        )
    if a.sensor_noise_rad > 0:
        notes.append(
            f"pitch-sensor noise {a.sensor_noise_rad:g} rad RMS, white, held over each "
            f"{time_step:g} s simulation step (seed {session.simulation.seed})"
        )
    return notes


def actuator_entry(session: Session, plant: Plant, internal_step: float, nonlinear: bool) -> dict:
    """The ``actuator`` entry of `SimulationResult` (the settings used).

    The servo is the simulated plant's (``plant.info["actuator"]``), the limits, delay
    and noise the session's.
    """
    a = session.actuator
    drives = plant.info.get("actuator", {})
    return {
        "servo": drives.get("servo", a.servo),
        "bandwidth_hz": drives.get("bandwidth_hz", a.bandwidth_hz),
        "damping": drives.get("damping", a.damping),
        "delay_s": a.delay_s,
        "max_angle_deg": a.max_angle_deg,
        "max_rate_deg_s": a.max_rate_deg_s,
        "sensor_noise_rad": a.sensor_noise_rad,
        "internal_step_s": internal_step,
        "march": "nonlinear" if nonlinear else "linear",
    }


def turbulence_summary(
    gust: GustForces,
    time_: NDArray[np.float64],
    open_: LoopHistory,
    closed: LoopHistory,
    beta_deg: NDArray[np.float64],
    poles_open: NDArray[np.complex128],
    poles_closed: NDArray[np.complex128],
) -> dict:
    """The ``turbulence`` entry of `SimulationResult` (documented there).

    An unstable loop has no stationary response: its statistics are ``None``.
    """
    duration = float(time_[-1])
    deck = ("heave_mid", "pitch_mid", "heave_third", "pitch_third")
    open_stats = None
    if np.max(poles_open.real) < 0:
        open_stats = rms_statistics(
            time_, rms_window(poles_open, duration), {k: getattr(open_, k) for k in deck}
        )
    closed_stats = None
    if np.max(poles_closed.real) < 0:
        start = rms_window(poles_closed, duration)
        closed_stats = rms_statistics(time_, start, {k: getattr(closed, k) for k in deck})
        keep = time_ >= start - 1e-9
        closed_stats["rms_flaps_deg"] = {
            name: float(np.sqrt(np.mean(np.square(v[keep])))) for name, v in closed.flaps.items()
        }
        closed_stats["rms_flap_deg_max"] = float(
            np.max(np.sqrt(np.mean(np.square(beta_deg[keep]), axis=0)))
        )
        # rate by central differences of the exactly sampled angles (second-order accurate)
        rate = np.gradient(beta_deg[keep], time_[1] - time_[0], axis=0)
        closed_stats["rms_flap_rate_deg_s_max"] = float(
            np.max(np.sqrt(np.mean(np.square(rate), axis=0)))
        )
    return {
        "seed": gust.field.seed,
        "f_max_hz": gust.field.f_max,
        "wind_w_mid": gust.wind_w_mid,
        "rms_wind_w_mid": float(np.sqrt(np.mean(np.square(gust.wind_w_mid)))),
        "rms": {"open_loop": open_stats, "closed_loop": closed_stats},
    }


@dataclass(frozen=True, eq=False)
class ClosedRun:
    """The closed loop's response through the actuator (`core.simulation.response`)."""

    out: NDArray[np.float64]  # (steps + 1, 4): deck rows
    beta: NDArray[np.float64]  # (steps + 1, 2k): flap angles (rad)
    use: LimitUse
    nonlinear: bool  # the deviation march was needed
    internal_step: float  # s


def simulation_result(
    session: Session,
    designed: DesignedController,
    plant: Plant,
    run: ClosedRun,
    out_open: NDArray[np.float64],
    dt: float,
    *,
    points: dict[str, float],
    initial: dict[str, Any],
    notes: list[str],
    gust: GustForces | None,
    clocks: tuple[float, float, float],
) -> SimulationResult:
    """The `SimulationResult` of a run of ``designed`` on ``plant`` (its loop without the
    Padé delay): open-loop deck rows ``out_open`` (steps + 1, 4), the closed ``run``, at
    output steps ``dt`` (s); ``clocks``: the design's CPU seconds, the march's start
    (``time.perf_counter``) and the wind field's seconds (under turbulence)."""
    controller = designed.active
    time_ = np.arange(out_open.shape[0]) * dt
    steps = out_open.shape[0] - 1
    beta_deg = np.degrees(run.beta)

    names = list(plant.input_names)
    chosen = chosen_flaps(plant)
    flap_index = {names[2 * i + j]: i for i in chosen for j in (0, 1)}
    flap_names = list(flap_index)
    warnings = flap_warnings(time_, beta_deg, names)
    notes = [*notes, *limit_notes(session, run.use, dt)]
    # the linear loop the controller was designed on (with the Padé delay, if any)
    design_loop = closed_loop(designed.plant.to_statespace(), controller)
    poles_open = np.linalg.eigvals(plant.A)
    poles_closed = np.linalg.eigvals(np.asarray(design_loop.A))
    rate_open, rate_closed = float(np.max(poles_open.real)), float(np.max(poles_closed.real))
    if designed.active_gamma is None or rate_closed >= 0:
        warnings.append(
            f"the closed loop is unstable at {plant.speed:g} m/s (largest real part "
            f"{rate_closed:.3g} 1/s): the controller does not stabilise the bridge"
        )
    histories = [
        LoopHistory(
            time=time_,
            heave_mid=out[:, 0],
            pitch_mid=out[:, 1],
            heave_third=out[:, 2],
            pitch_third=out[:, 3],
        )
        for out in (out_open, run.out)
    ]
    closed = LoopHistory(
        **{
            k: getattr(histories[1], k)
            for k in ("time", "heave_mid", "pitch_mid", "heave_third", "pitch_third")
        },
        flaps={name: beta_deg[:, names.index(name)] for name in flap_names},
        flap_max_deg=np.max(np.abs(beta_deg), axis=1),
    )
    turbulence = None
    if gust is not None:
        turbulence = turbulence_summary(
            gust, time_, histories[0], closed, beta_deg, poles_open, poles_closed
        )
    design_s, clock, field_s = clocks
    timings = {
        "design_s": round(design_s, 4),
        "march_s": round(time.perf_counter() - clock - field_s, 4),
    }
    if gust is not None:
        timings["field_s"] = round(field_s, 4)
    return SimulationResult(
        speed=float(plant.speed),
        design=designed.design,
        controller_order=int(controller.nstates),
        gamma=designed.active_gamma,
        open_loop=histories[0],
        closed_loop=closed,
        warnings=warnings,
        points=points,
        flap_positions={name: plant.flapped_elements[i].x_mid for name, i in flap_index.items()},
        rates={
            "open_loop_max_real_per_s": rate_open,
            "closed_loop_max_real_per_s": rate_closed,
            "open_loop_pitch_envelope_per_s": envelope_rate(time_, histories[0].pitch_mid),
            "closed_loop_pitch_envelope_per_s": envelope_rate(time_, histories[1].pitch_mid),
        },
        initial=initial,
        duration=float(steps * dt),
        time_step=dt,
        notes=notes + list(designed.notes),
        timings=timings,
        turbulence=turbulence,
        saturated_fraction=run.use.saturated_fraction,
        saturated_first_s=run.use.first_saturated_s,
        rate_limited_fraction=run.use.rate_limited_fraction,
        max_rate_deg_s=math.degrees(run.use.max_rate),
        actuator=actuator_entry(session, plant, run.internal_step, run.nonlinear),
    )


__all__ = [
    "FLAP_LIMIT_DEG",
    "SATURATION_BAND",
    "ClosedRun",
    "FreeCheck",
    "LimitTally",
    "LimitUse",
    "LoopHistory",
    "SimulationResult",
    "actuator_entry",
    "chosen_flaps",
    "envelope_rate",
    "flap_warnings",
    "limit_notes",
    "simulation_result",
    "turbulence_summary",
]
