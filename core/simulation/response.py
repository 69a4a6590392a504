"""Open- and closed-loop time responses of the bridge from an initial twist (paper Figs 19-20),
or from rest under turbulent wind (``simulation.turbulence``).

At a wind speed ``U`` the bridge plant (`core.plant.build_plant`, model
``"fe"``) is released from a sinusoidal twist of the main span,
``theta(x) = theta0 sin(pi (x - x_a) / L_main)`` (``theta0 =
simulation.twist_deg`` at mid-span, zero at the towers and on the side
spans), at rest, with the aerodynamic lag states at zero:

* open loop: the flaps stay at zero;
* closed loop: the robust controller designed at that speed
  (`core.control.design_controller`, the reduced one when an order is given)
  is switched on at ``t = 0`` with positive feedback ``u = K y`` and its own
  states at zero.

The twist is projected on the plant's modal coordinates with the mass matrix
(``eta0 = Phi^T M theta``, the modes being mass-normalised).  The plant's
states are ``[q, dq, lag]`` with ``q = eta - G beta`` (docs/method-plant.md
section 3); with the flaps at rest before the switch-on ``q(0) = eta0``, and
because the proper form's states do not jump under a step of the input, the
same state holds just after the switch-on.  Physical displacements are
``eta = q + G beta``.

The response is marched exactly: ``x_{j+1} = e^{A dt} x_j`` with the matrix
exponential of the (closed-loop) state matrix at the output step, evaluated
in blocks of `_BLOCK` steps from precomputed ``R e^{A j dt}`` (``R`` the
output rows), so the only error is round-off.

The closed loop runs through the flap drives of the ``actuator`` block
(`core.simulation.actuator`): the servo is part of the plant; the limits on the
command and the servo's stops, the exact delay (the controller is designed with
its Padé approximation, the loop marched with the plant without it) and the
noise act between plant and controller.  While none acts (no delay, no noise,
and the linear loop within the limits at every internal step, `FreeCheck`, in
bounded memory: `_free_chunks`, `_forced_chunks`) the exact march above is the
result, else `core.simulation.actuator.deviation_march` (which equals it to
round-off when nothing nonlinear acts).

Outputs at mid-span and one-third of the main span: heave (m, positive down)
and pitch (rad, nose-up; also in degrees), the flap angles of three chosen
flapped elements (middle, leftmost, midway between them; degrees) and the
largest flap angle over all flaps at each step, with a warning where a flap
passes `FLAP_LIMIT_DEG` (possible only with ``actuator.max_angle_deg`` above
it).

With ``simulation.turbulence`` both loops start at rest (no twist) and are
driven by the gust forces of the turbulent wind field at the deck's nodes
(seed ``simulation.seed``); the method, the force input matrix and the exact
first-order-hold march are in `core.simulation.turbulence`.  The result then
also holds ``wind_w`` at mid-span and the RMS of every history
(`SimulationResult.turbulence`).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from core.control import (
    DesignedController,
    design_at,
    design_cost,
    design_request,
    size_scale,
)
from core.errors import InputError, NumericalError, Problem
from core.plant import Plant, build_plant, check_speed, plant_equations
from core.progress import Phases, Progress, check_cancel
from core.result import SESSION_HINT, check_type
from core.session import MAX_SIMULATION_STEPS, Session, check_key
from core.simulation.actuator import (
    DEVIATION_STEP_COST,
    LimitedLoop,
    Limits,
    check_internal_steps,
    deviation_march,
    loop_rows,
    refine,
    substeps,
)
from core.simulation.deck import ModalDeck, initial_modal_twist
from core.simulation.results import (
    FLAP_LIMIT_DEG,
    ClosedRun,
    FreeCheck,
    LimitTally,
    SimulationResult,
    simulation_result,
)
from core.simulation.turbulence import (
    GustForces,
    foh_discretise,
    force_history,
    force_input,
    forced_march,
    require_finite,
)

#: Output steps evaluated per block of the exact march.
_BLOCK = 64

#: Most values held by the check of the linear loop at the internal steps (8 MB,
#: `_free_chunks`), and its internal steps per chunk under turbulence (`_forced_chunks`).
_FINE_VALUES = 1 << 20
_FINE_STEPS = 1 << 15

#: Measured CPU cost (s) per output step of the turbulent case (wind field,
#: forces and the two forced marches), 2400 m bridge, 11 flaps, 288-state closed
#: loop, 72 000 steps: about 2.2 s in all; plus `FINE_CHECK_COST` per internal
#: step for the flap commands at the internal steps (0.45 s for 60 000).
TURBULENCE_STEP_COST = 3e-5
FINE_CHECK_COST = 7.5e-6

#: Measured CPU cost (s) of the response once the controller is designed, one
#: BLAS thread, Great Belt (144-state plant, 11 flaps): 0.2-0.3 s (the plant's
#: equations, the matrix exponentials and the eigenvalues; about as the square
#: of the state count), plus 2.5e-6 s per output step (0.03 s for 12 000
#: steps).  Next to a bridge design (1.4-1.7 s, `core.control.design_cost`) it
#: sizes the two phases of a simulation's progress (`simulation_cost`).
RESPONSE_COST = 0.3
STEP_COST = 2.5e-6


# --------------------------------------------------------------------------
# Inputs
# --------------------------------------------------------------------------


def _settings(
    session: Session,
    duration: float | None,
    time_step: float | None,
    twist_deg: float | None,
) -> tuple[float, float, float]:
    """Validated ``(duration s, time_step s, twist deg)``; defaults from ``simulation``.

    A value given here is checked with its session key's own limits
    (``simulation.duration``, ``simulation.time_step``, ``simulation.twist_deg``);
    the step must also fit the duration and give at most `MAX_SIMULATION_STEPS` steps,
    and with a delay or noise the actuator's march at most its internal steps.
    """
    sim = check_type("session", session, Session, SESSION_HINT).simulation
    d = sim.duration if duration is None else check_key("simulation.duration", duration)
    dt = sim.time_step if time_step is None else check_key("simulation.time_step", time_step)
    twist = sim.twist_deg if twist_deg is None else check_key("simulation.twist_deg", twist_deg)
    if dt > d:
        raise InputError(
            Problem("simulation.time_step", f"must be > 0 and <= the duration, got {dt:g}")
        )
    if d / dt > MAX_SIMULATION_STEPS:
        raise InputError(
            Problem(
                "simulation.time_step",
                f"gives more than {MAX_SIMULATION_STEPS:,} steps; use a larger step",
            )
        )
    if not Limits.of(session).linear_unless_limited:  # the nonlinear march, surely
        check_internal_steps(session.actuator, dt, max(1, round(d / dt)))
    return d, dt, twist


# --------------------------------------------------------------------------
# Loops and the exact march
# --------------------------------------------------------------------------


def simulation_cost(session: Session, design: str, steps: int) -> tuple[float, float]:
    """Estimated CPU cost (s) of one speed's ``(design, response)`` of `steps` output steps.

    With a delay, noise or a rate limit the closed loop takes the deviation march
    (`DEVIATION_STEP_COST` per internal step at ``simulation.time_step``); a
    saturation that the run may or may not reach is not foreseen.
    """
    scale = size_scale(session)
    a = session.actuator
    fine = steps * substeps(a, session.simulation.time_step)
    response = RESPONSE_COST * scale
    if session.simulation.turbulence:
        response += TURBULENCE_STEP_COST * steps + FINE_CHECK_COST * fine
    else:
        response += STEP_COST * steps
    if a.delay_s > 0 or a.sensor_noise_rad > 0 or a.max_rate_deg_s is not None:
        response += DEVIATION_STEP_COST * fine
    return design_cost(session, design), response


def _blocks(
    A: NDArray[np.float64],
    x0: NDArray[np.float64],
    rows: NDArray[np.float64],
    dt: float,
    steps: int,
    cancel: threading.Event | None,
    block: int = _BLOCK,
) -> Iterator[tuple[int, NDArray[np.float64]]]:
    """``(j, rows @ x(i dt) for i = j .. j + count - 1)`` of ``x' = A x``, block by block:
    values (count, r, c) for ``x0`` (N, c) (``c`` states marched at once), to ``steps``.

    Exact discretisation: ``R e^{A i dt}`` for ``i < block`` from one ``expm(A dt)``,
    then the block start advanced by ``expm(A block dt)``; ``cancel`` checked per block.
    """
    block = max(1, min(block, steps + 1))
    step = sla.expm(A * dt)
    powers = [rows]
    for _ in range(block - 1):
        powers.append(powers[-1] @ step)
    stacked = np.vstack(powers)
    jump = sla.expm(A * (dt * block))
    r = rows.shape[0]
    x = np.array(x0, dtype=float)
    j = 0
    while j <= steps:
        check_cancel(cancel)
        count = min(block, steps + 1 - j)
        yield j, (stacked[: count * r] @ x).reshape(count, r, *x.shape[1:])
        x = jump @ x
        j += count


def _march(
    A: NDArray[np.float64],
    x0: NDArray[np.float64],
    rows: NDArray[np.float64],
    dt: float,
    steps: int,
    what: str = "response",
    cancel: threading.Event | None = None,
) -> NDArray[np.float64]:
    """``rows @ x(j dt)`` for ``j = 0..steps`` of ``x' = A x``, shape (steps + 1, len(rows))
    (`_blocks`; ``x0`` of shape (N, c): shape (steps + 1, len(rows), c))."""
    out = np.concatenate([values for _, values in _blocks(A, x0, rows, dt, steps, cancel)])
    require_finite(out.reshape(steps + 1, -1), what, dt)
    return out


def _open_eta(plant: Plant, n: int) -> NDArray[np.float64]:
    """Open-loop rows of ``eta`` on the plant state: the flaps stay at zero, ``eta = q``."""
    eta = np.zeros((n, plant.order))
    eta[:, :n] = np.eye(n)
    return eta


def _closed_response(
    session: Session,
    plant: Plant,
    controller,
    x0: NDArray[np.float64],
    deck_rows: NDArray[np.float64],
    G: NDArray[np.float64],
    dt: float,
    steps: int,
    gust: GustForces | None,
    B_force: NDArray[np.float64] | None,
    cancel: threading.Event | None,
) -> ClosedRun:
    """The closed loop of ``plant`` (no Padé delay) and ``controller`` through the actuator.

    The exact linear march when nothing nonlinear acts (module docstring), else
    `core.simulation.actuator.deviation_march`; ``B_force`` (N, n) is where the
    gust forces enter the loop's states.
    """
    limits = Limits.of(session)
    N = substeps(session.actuator, dt)
    h = dt / N
    loop = LimitedLoop.of(plant.to_statespace(), controller)
    m = plant.B.shape[1]
    sig = loop_rows(plant, G.shape[0], G, loop.A.shape[0])
    if limits.linear_unless_limited:
        Cu = loop.C[:m]
        eta, beta = sig.linear(Cu)
        # watched at the internal steps: flap angles, commands (and a servo's rates)
        watch = [beta, Cu]
        if sig.servo is not None and sig.servo.rate is not None and limits.max_rate:
            watch.append(np.eye(loop.A.shape[0])[sig.servo.rate])
        rows = np.vstack([deck_rows @ eta, *watch])
        if gust is None:
            chunks = _free_chunks(loop.A, x0, rows, dt, N, steps, cancel)
        else:
            chunks = _forced_chunks(loop.A, B_force, gust.forces, rows, x0, dt, N, cancel)
        check = FreeCheck(limits.max_angle, limits.max_rate, h, m, sig.servo is not None)
        tally = LimitTally(limits.max_angle, h, steps * N)
        out = []
        for start, values in chunks:  # each chunk starts at an output step
            if not check.add(values[:, 4:]):
                break  # a limit acts: the deviation march
            tally.add(start, values[:, 4 : 4 + m])
            out.append(values[::N].copy())  # not a view: the chunk is freed
        else:
            out = np.concatenate(out)
            return ClosedRun(out[:, :4], out[:, 4 : 4 + m], tally.use(), False, h)
    check_internal_steps(session.actuator, dt, steps)
    out, beta, use = deviation_march(
        loop,
        x0,
        rows=(deck_rows @ sig.eta_x, deck_rows @ sig.eta_v),
        flap_rows=(sig.beta_x, sig.beta_v),
        time_step=dt,
        steps=steps,
        per_step=N,
        limits=limits,
        servo=sig.servo,
        forces=None if gust is None else gust.forces,
        force_input=B_force,
        cancel=cancel,
    )
    return ClosedRun(out, beta, use, True, h)


def _free_chunks(
    A: NDArray[np.float64],
    x0: NDArray[np.float64],
    rows: NDArray[np.float64],
    dt: float,
    N: int,
    steps: int,
    cancel: threading.Event | None,
) -> Iterator[tuple[int, NDArray[np.float64]]]:
    """``rows @ x`` of ``x' = A x`` at the internal steps ``j h`` (``h = dt / N``,
    ``j = 0 .. steps N``): ``(first j, values (J, r))`` in consecutive chunks.

    The states at ``0, h, .., (N - 1) h`` are marched together as columns (`_blocks`),
    so many output steps at a time that at most `_FINE_VALUES` values are held.
    """
    r = rows.shape[0]
    columns = [np.asarray(x0, dtype=float)]
    sub = sla.expm(A * (dt / N)) if N > 1 else None
    for _ in range(N - 1):
        columns.append(sub @ columns[-1])
    block = min(_BLOCK, _FINE_VALUES // (r * N))
    for k, values in _blocks(A, np.column_stack(columns), rows, dt, steps, cancel, block):
        count = values.shape[0]
        values = values.transpose(0, 2, 1).reshape(count * N, r)
        # the last output step ends the run: its first internal step only
        yield k * N, values[: (steps - k) * N + 1] if k + count > steps else values


def _forced_chunks(
    A: NDArray[np.float64],
    B_force: NDArray[np.float64],
    forces: NDArray[np.float64],
    rows: NDArray[np.float64],
    x0: NDArray[np.float64],
    dt: float,
    N: int,
    cancel: threading.Event | None,
) -> Iterator[tuple[int, NDArray[np.float64]]]:
    """`_free_chunks` under the gust forces (first-order hold at the output steps).

    Chunks of about `_FINE_STEPS` internal steps, each a `forced_march` at ``h`` of the
    forces refined to it (`refine`) from its first state, which the output-step march
    gives (``x_{k+16} = Ad^16 x_k + [Ad^15 .. I] [g_k; ..]``, ``g_k = B0 F_k + B1 F_{k+1}``).
    """
    steps, n = forces.shape[0] - 1, A.shape[0]
    fine = foh_discretise(A, B_force, dt / N)
    size = max(1, _FINE_STEPS // N)  # output steps per chunk
    if size < steps:
        Ad, B0, B1 = foh_discretise(A, B_force, dt)
        powers = [np.eye(n)]
        for _ in range(15):
            powers.append(Ad @ powers[-1])
        stacked, jump = np.hstack(powers[::-1]).T, Ad @ powers[-1]
    x = np.asarray(x0, dtype=float)
    for k0 in range(0, steps, size):
        k1 = min(steps, k0 + size)
        F = refine(forces[k0 : k1 + 1], N)
        values = forced_march(
            *fine, F, rows, x, block=16, what="closed-loop response", cancel=cancel
        )
        yield k0 * N, values if k1 == steps else values[:-1]
        if k1 < steps:
            check_cancel(cancel)
            g = forces[k0:k1] @ B0.T + forces[k0 + 1 : k1 + 1] @ B1.T
            full = size - size % 16
            for d in g[:full].reshape(-1, 16 * n) @ stacked:
                x = jump @ x + d
            for d in g[full:]:
                x = Ad @ x + d


def _simulation_plant(session: Session, designed: DesignedController) -> Plant:
    """The designed plant without its Padé delay (the simulation applies the exact one)."""
    plant = designed.plant
    if not plant.info.get("delay_states", 0):
        return plant
    indices = [e.index for e in plant.flapped_elements]
    bare = build_plant(session, plant.speed, model="fe", flaps=indices, delay=False)
    if bare.input_names != plant.input_names or bare.order != plant.order - plant.info.get(
        "delay_states", 0
    ):
        raise InputError(
            Problem("actuator", "the design's plant does not match this session's actuator")
        )
    return bare


# --------------------------------------------------------------------------
# The action
# --------------------------------------------------------------------------


def simulate(
    session: Session,
    speed: float,
    *,
    design: str | None = None,
    flaps: int | None = None,
    coverage: float | None = None,
    order: int | None = None,
    gamma_factor: float | None = None,
    duration: float | None = None,
    time_step: float | None = None,
    twist_deg: float | None = None,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> SimulationResult:
    """Open- and closed-loop response of the bridge from an initial twist or under turbulence.

    With ``session.simulation.turbulence`` the loops start at rest under the
    turbulent wind (`core.simulation.turbulence`; ``twist_deg`` is then unused).

    Parameters
    ----------
    session
        Validated session.
    speed
        Wind speed (m/s), > 0.
    design
        ``"fe"`` or ``"diagonal"``: how the controller is designed at
        ``speed`` (as `core.control.design_controller`); default
        ``simulation.design``.
    flaps, coverage
        Flapped-element count or main-span fraction; default the session's.
    order
        Reduced controller order; default ``control.order`` (null: the full controller).
    gamma_factor
        Default ``control.gamma_factor``.
    duration, time_step
        Simulated time and output step (s); default ``simulation.duration``
        and ``simulation.time_step``.
    twist_deg
        Twist at mid-span (deg); default ``simulation.twist_deg``.
    progress
        ``progress(done, total, text)`` after the design and at the end, in
        estimated CPU milliseconds (`simulation_cost`).
    cancel
        Checked inside the design (`core.control.design_at`) and at every
        block of the march.

    Returns
    -------
    SimulationResult

    Raises
    ------
    InputError
        A bad request, naming the key (``simulation.duration``, ...;
        ``simulation.design`` for a design that is not a bridge design).
    NumericalError
        No controller at this speed (synthesis failure).
    Cancelled
        ``cancel`` was set.
    """
    d, dt, twist = _settings(session, duration, time_step, twist_deg)  # checks `session` first
    design = (
        session.simulation.design if design is None else check_key("simulation.design", design)
    )
    start = time.perf_counter()
    request = design_request(
        session,
        design=design,
        flaps=flaps,
        coverage=coverage,
        gamma_factor=gamma_factor,
        order=order,
    )
    speed = check_speed(speed)
    design_est, response_est = simulation_cost(session, design, max(1, round(d / dt)))
    phases = Phases(progress, [("design", design_est), ("response", response_est)])
    phases.report("design", 0, 1, f"{design} design at {speed:g} m/s")
    designed = design_at(session, request, speed, cancel=cancel)
    design_s = time.perf_counter() - start
    phases.report("response", 0, 1, f"response at {speed:g} m/s")
    result = _simulate(
        session, designed, request.flaps, d, dt, math.radians(twist), design_s, cancel
    )
    phases.finish(f"simulated at {speed:g} m/s")
    return result


def simulate_designed(
    session: Session,
    designed: DesignedController,
    *,
    duration: float | None = None,
    time_step: float | None = None,
    twist_deg: float | None = None,
    cancel: threading.Event | None = None,
) -> SimulationResult:
    """`simulate` with a controller already designed (`core.control.design_controller`).

    ``designed`` must be a bridge design (``"fe"`` or ``"diagonal"``) of this session;
    its reduced controller is simulated when it has one, on the flaps of ``designed.plant``.
    """
    if designed.plant.model != "fe":
        raise InputError(
            Problem("designed", "a bridge simulation needs an 'fe' or 'diagonal' design")
        )
    d, dt, twist = _settings(session, duration, time_step, twist_deg)
    indices = [e.index for e in designed.plant.flapped_elements]
    return _simulate(session, designed, indices, d, dt, math.radians(twist), 0.0, cancel)


def _simulate(
    session: Session,
    designed: DesignedController,
    flaps_block,
    duration: float,
    dt: float,
    theta0: float,
    design_s: float,
    cancel: threading.Event | None = None,
) -> SimulationResult:
    clock = time.perf_counter()
    plant = _simulation_plant(session, designed)
    eq, meta = plant_equations(session, plant.speed, model="fe", flaps=flaps_block)
    n = eq.n
    G = -np.linalg.solve(eq.M, eq.Mb)
    if not plant.info.get("actuator_states", 0):
        mismatch = np.max(np.abs(eq.Cz @ G - plant.D), initial=0.0)
        if mismatch > 1e-9 * max(1.0, np.max(np.abs(plant.D), initial=0.0)):
            raise NumericalError(f"plant shift G does not reproduce D (error {mismatch:.2e})")
    deck = ModalDeck.of(meta["basis"])
    a, b = deck.main
    points = {"mid": 0.5 * (a + b), "third": a + (b - a) / 3.0}
    rows = {key: deck.rows_at(x) for key, x in points.items()}  # (heave, pitch) rows on eta
    deck_rows = np.vstack([rows["mid"][0], rows["mid"][1], rows["third"][0], rows["third"][1]])
    steps = max(1, round(duration / dt))
    notes = []
    if abs(steps * dt - duration) > 1e-9 * duration:
        notes.append(f"duration rounded to {steps * dt:g} s ({steps} steps of {dt:g} s)")
    gust: GustForces | None = None
    field_s = 0.0
    if session.simulation.turbulence:
        # from rest under the turbulent wind (module core.simulation.turbulence)
        field_clock = time.perf_counter()
        gust = force_history(session, meta["basis"], plant.speed, steps * dt, dt, points["mid"])
        field_s = time.perf_counter() - field_clock
        eta0 = np.zeros(n)
        initial = {"twist_deg": 0.0, "state": "rest (turbulent wind from t = 0)"}
        BF = force_input(eq.M, plant.order)
    else:
        BF = None
        eta0, initial = initial_modal_twist(deck, theta0)

    def march(A, x0, out_rows, what, B_force):
        if gust is None:
            return _march(A, x0, out_rows, dt, steps, what, cancel)
        Ad, B0, B1 = foh_discretise(A, B_force, dt)
        return forced_march(Ad, B0, B1, gust.forces, out_rows, x0, what=what, cancel=cancel)

    # open loop
    x0 = np.zeros(plant.order)
    x0[:n] = eta0
    out_open = march(plant.A, x0, deck_rows @ _open_eta(plant, n), "open-loop response", BF)

    # closed loop, u = K y, through the actuator; the force enters the plant's states only
    controller = designed.active
    xc = np.zeros(plant.order + controller.nstates)
    xc[:n] = eta0
    B_force = None if gust is None else np.vstack([BF, np.zeros((controller.nstates, n))])
    run = _closed_response(
        session, plant, controller, xc, deck_rows, G, dt, steps, gust, B_force, cancel
    )
    return simulation_result(
        session,
        designed,
        plant,
        run,
        out_open,
        dt,
        points=points,
        initial=initial,
        notes=notes,
        gust=gust,
        clocks=(design_s, clock, field_s),
    )


__all__ = [
    "FLAP_LIMIT_DEG",
    "simulate",
    "simulate_designed",
    "simulation_cost",
]
