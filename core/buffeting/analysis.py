"""The buffeting analysis: RMS and peak response of the deck, open and closed loop.

At each wind speed of ``buffeting.speeds``:

1. the open loop's stability is read off the stability analysis's own state
   matrix (`core.aero.state_matrix`): above the open-loop flutter speed its
   response does not exist (``null``);
2. with ``buffeting.closed_loop``, the robust controller of the control
   issue is designed at that speed (`core.control.design_at`: the section
   design on the section, ``buffeting.design`` on the bridge), and the loop's
   poles say whether it is stabilised;
3. a frequency grid is laid over ``buffeting.band_hz``: ``buffeting.frequencies``
   log-spaced points plus points packed around every pole of both loops
   (`frequency_grid`), so that a lightly damped resonance is resolved;
4. the generalised-force spectra (`core.buffeting.loads`) pass through the
   exact transfer matrices (`core.buffeting.frequency`) to the heave and
   pitch (mid-main-span and along the span for the bridge) and the flap
   angles; variances are trapezoidal integrals of the spectra over the grid;
5. peaks are Davenport's peak factor times the RMS over
   ``buffeting.peak_duration`` (`core.wind.davenport_peak_factor`).

`closed_loop_flaps` is step 4 for one given controller at one speed (the
operating envelope's flap criteria, `core.envelope`), on a `BuffetingModel`
shared between speeds; `run_buffeting`'s closed loop goes through the same
code (`FlapResponse`).

The method and its checks are in ``docs/method-buffeting.md``.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from core.aero import (
    aero_model,
    bridge_load_map,
    modal_basis,
    resolve_section,
    section_basis,
    section_load_map,
    state_matrix,
)
from core.buffeting.frequency import (
    closed_loop_transfer,
    coordinate_spectra,
    diagonal_spectra,
    open_loop_dynamic,
    output_spectra,
    solve_each,
)
from core.buffeting.loads import DistanceShapes, gust_spectra, load_spectra
from core.buffeting.results import BuffetingResult, LoopStatistics
from core.control import GivenController, closed_loop, design_at, design_cost, design_request
from core.errors import NumericalError
from core.jsonsafe import finite_or_none
from core.plant import actuator_response, plant_equations
from core.progress import Phases, Progress, check_cancel
from core.result import SESSION_HINT, check_type, named
from core.session import Session, check_key, speed_list
from core.simulation import FLAP_LIMIT_DEG
from core.simulation.deck import ModalDeck
from core.structure import deck_line
from core.wind import davenport_peak_factor, spectral_moments

#: Points packed around each pole of the grid (`frequency_grid`).
POLE_POINTS = 41
#: Half-width of the packed band, in half-power bandwidths of the pole.
POLE_SPAN = 30.0
#: Growth of the steps in a lightly damped peak's tail beyond the packed band:
#: the trapezoid on a 1/x^2 tail with steps growing by r errs by (r + 1/r)/2 - 1,
#: 3.5 % of the few per cent of the variance there.
TAIL_GROWTH = 1.3
#: Measured CPU cost (s) of one speed's frequency-domain solve (Great Belt
#: bridge, 24 modes, 54 nodes, ~1600 frequencies): open loop 0.15, closed 0.3.
SOLVE_COST = 0.3


def frequency_grid(band: tuple[float, float], count: int, poles: NDArray) -> NDArray:
    """Ascending frequencies (Hz) over ``band``: ``count`` log-spaced points and,
    for every pole ``lambda`` (1/s) with its damped frequency in the band,
    `POLE_POINTS` points within `POLE_SPAN` half-power half-widths
    (``|Re lambda| / 2 pi`` Hz) of it, denser towards the peak, then steps
    growing by `TAIL_GROWTH` out to three base steps, unless that half-width
    spans four base steps already (a well-damped pole)."""
    low, high = band
    grid = [np.geomspace(low, high, count)]
    ratio = (high / low) ** (1.0 / max(count - 1, 1)) - 1.0  # base spacing / f
    t = np.sinh(np.linspace(-3.0, 3.0, POLE_POINTS)) / math.sinh(3.0)
    poles = np.asarray(poles, dtype=complex)
    poles = poles[poles.imag > 0]
    # poles closer to each other than a tenth of their half-width (k copies of one
    # section controller, coupled) share one packing: it covers both peaks
    kept: list[complex] = []
    for lam in poles[np.argsort(poles.imag)]:
        if kept and abs(lam - kept[-1]) < 0.1 * min(abs(lam.real), abs(kept[-1].real)):
            continue
        kept.append(lam)
    poles = np.array(kept, dtype=complex)
    for lam in poles:
        f0 = abs(lam.imag) / (2 * math.pi)
        width = max(abs(lam.real) / (2 * math.pi), 1e-6 * max(f0, low))
        # a peak wider than a few base steps is resolved already
        if not (low <= f0 <= high and width < 4 * ratio * f0):
            continue
        grid.append(np.clip(f0 + POLE_SPAN * width * t, low, high))
        # the tail beyond the packing, out to where the base grid is fine enough:
        # geometric steps (TAIL_GROWTH), so no base step spans the steep 1/x^2 tail
        # (only where the packing is narrower than one base step: wider, the
        # base grid already follows the tail)
        inner, outer = POLE_SPAN * width, 3 * ratio * f0
        if inner < ratio * f0:
            count = math.ceil(math.log(outer / inner) / math.log(TAIL_GROWTH))
            offsets = np.geomspace(inner, outer, count + 1)[1:]
            grid.append(np.clip(np.concatenate([f0 - offsets, f0 + offsets]), low, high))
    f = np.unique(np.concatenate(grid))
    return f[(f >= low) & (f <= high)]


def _integral(f: NDArray, S: NDArray) -> NDArray:
    """Trapezoidal ``int S df`` along the first axis."""
    return np.trapezoid(S, f, axis=0)


class BuffetingModel:
    """The structure, its loads and its output rows, built once for every speed.

    ``model``: ``"fe"`` (the bridge in its ``analysis.aero_modes`` modes, with
    the mid-main-span and along-span output rows) or ``"section"``.  Shared by
    every speed of `run_buffeting` and by `closed_loop_flaps`'s callers.
    """

    def __init__(self, session: Session, model: str):
        self.session = session
        self.model = model
        if model == "section":
            props = resolve_section(session)
            self.basis = section_basis(props)
            self.half_chord = props.half_chord
            self.load_map = section_load_map()
            self.mid_rows = np.eye(2)
            self.span_x = None
            self.span_rows = None
            self.derived = props.derived
        else:
            self.basis = modal_basis(session, session.analysis.aero_modes)
            self.half_chord = deck_line(session).half_chord
            self.load_map = bridge_load_map(self.basis)
            deck = ModalDeck.of(self.basis)
            a, b = deck.main
            self.mid = 0.5 * (a + b)
            self.mid_rows = np.vstack(deck.rows_at(self.mid))
            self.span_x = deck.x
            rows = [deck.rows_at(x) for x in deck.x]
            self.span_rows = np.vstack([r[0] for r in rows] + [r[1] for r in rows])
            self.derived = ()
        self.aero = aero_model(session, half_chord=self.half_chord)
        self.shapes = DistanceShapes.of(self.load_map)
        self.width = 2 * self.half_chord

    def open_poles(self, speed: float) -> NDArray:
        return np.linalg.eigvals(state_matrix(self.basis, self.aero, speed))


def _statistics(f: NDArray, spectra: NDArray, duration: float) -> tuple[NDArray, NDArray]:
    """RMS and Davenport peak of each column of ``spectra`` (nf, r)."""
    rms = np.sqrt(np.maximum(_integral(f, spectra), 0.0))
    peak = np.empty_like(rms)
    for i in range(spectra.shape[1]):
        m0, m2 = spectral_moments(f, spectra[:, i])
        peak[i] = davenport_peak_factor(m0, m2, duration) * rms[i]
    return rms, peak


def _loop_statistics(
    m: BuffetingModel, f: NDArray, H: NDArray, S_F: NDArray, duration: float
) -> tuple[LoopStatistics, NDArray]:
    S_eta = coordinate_spectra(H, S_F)
    mid = output_spectra(m.mid_rows, S_eta)
    rms, peak = _statistics(f, mid, duration)
    span = None
    if m.span_rows is not None:
        # variances are linear in S_eta: integrate it once, then take the rows
        # (the same trapezoid sums, without a spectrum per point of the span)
        total = _integral(f, S_eta)
        span = np.sqrt(np.maximum(np.einsum("rm,mn,rn->r", m.span_rows, total, m.span_rows), 0))
    stats = LoopStatistics(
        rms_heave=float(rms[0]),
        rms_pitch=float(rms[1]),
        peak_heave=float(peak[0]),
        peak_pitch=float(peak[1]),
        span_rms_heave=None if span is None else span[: len(m.span_x)],
        span_rms_pitch=None if span is None else span[len(m.span_x) :],
    )
    return stats, mid


@dataclass(frozen=True, eq=False)
class FlapResponse:
    """The closed loop's response to the design turbulence at one speed.

    Per flap input (``2 k`` for the bridge: ``beta_t1, beta_l1, ...``; the
    angles after the servo and the delay): ``rms`` and ``peak`` (rad),
    ``rms_rate`` and ``peak_rate`` (rad/s), the peaks Davenport's over
    ``buffeting.peak_duration`` of the angle's and of the rate's spectrum
    (``flap_spectra`` and ``flap_spectra * omega^2``).  ``deck``: the deck's
    statistics in that loop (no flap fields); ``deck_spectra`` (nf, 2) the
    mid-span heave and pitch spectra; ``flap_spectra`` (nf, 2 k) in rad^2/Hz
    on ``frequency_hz`` (nf,); ``notes``: a peak past thin-aerofoil theory's
    range (`core.simulation.FLAP_LIMIT_DEG`).
    """

    frequency_hz: NDArray
    rms: NDArray
    peak: NDArray
    rms_rate: NDArray
    peak_rate: NDArray
    flap_spectra: NDArray
    deck: LoopStatistics
    deck_spectra: NDArray
    notes: tuple[str, ...] = ()


def _closed_response(
    m: BuffetingModel, eq, controller, f: NDArray, S_F: NDArray, speed: float
) -> FlapResponse:
    """The closed loop's `FlapResponse` on the grid ``f`` (Hz) with the load spectra ``S_F``."""
    session = m.session
    duration = session.buffeting.peak_duration
    omega = 2 * np.pi * f
    servo = actuator_response(omega, session.actuator)
    H, Hb = closed_loop_transfer(eq, controller, omega, servo)
    stats, spectra = _loop_statistics(m, f, H, S_F, duration)
    flaps = diagonal_spectra(Hb, S_F)
    rms, peak = _statistics(f, flaps, duration)
    rms_rate, peak_rate = _statistics(f, flaps * omega[:, None] ** 2, duration)
    notes = []
    peak_deg = math.degrees(float(np.max(peak)))
    if peak_deg > FLAP_LIMIT_DEG:
        notes.append(
            f"{speed:g} m/s: the peak flap angle {peak_deg:.1f} deg passes "
            f"{FLAP_LIMIT_DEG:g} deg, the range of thin-aerofoil theory (a linear "
            "analysis without saturation: the closed-loop result is optimistic there)"
        )
    return FlapResponse(f, rms, peak, rms_rate, peak_rate, flaps, stats, spectra, tuple(notes))


def closed_loop_flaps(
    model: BuffetingModel,
    controller,
    speed: float,
    *,
    flaps: Sequence[int],
    poles: NDArray,
    cancel: threading.Event | None = None,
) -> FlapResponse:
    """The flaps' (and the deck's) response to the design turbulence with a given controller.

    Parameters
    ----------
    model
        `BuffetingModel` of the session (``"fe"``), shared between speeds.
    controller : control.StateSpace or (Ak, Bk, Ck, Dk)
        From the pitch outputs of the flapped elements to their ``2 k`` flap
        commands, positive feedback ``u = K y``; it must stabilise the loop.
    speed
        Mean wind speed (m/s).
    flaps
        Mesh indices of the flapped elements (`core.plant.build_plant`).
    poles
        The closed loop's poles (1/s, e.g. of its state-space model): the
        frequency grid is packed around them (`frequency_grid`).
    cancel
        Checked between the steps.

    Returns
    -------
    FlapResponse
        On ``buffeting.band_hz`` with ``buffeting.frequencies`` base points,
        the servo and the exact delay of the ``actuator`` block in the loop.
    """
    session = model.session
    b = session.buffeting
    eq, _ = plant_equations(session, speed, model=model.model, flaps=list(flaps))
    f = frequency_grid(tuple(b.band_hz), b.frequencies, np.asarray(poles))
    check_cancel(cancel)
    S_F = load_spectra(session, model.load_map, f, speed, model.width, model.shapes)
    check_cancel(cancel)
    return _closed_response(model, eq, controller, f, S_F, speed)


def _flap_count(rows: list[dict[str, Any]]) -> int | None:
    """Flapped elements of the closed loop's plant (a coverage sets them, not the count)."""
    return next((row["flaps"] for row in rows if "flaps" in row), None)


def run_buffeting(
    session: Session,
    *,
    speeds: Sequence[float] | str | None = None,
    controller: GivenController | None = None,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> BuffetingResult:
    """Buffeting response of the section or the bridge over ``buffeting.speeds``.

    Everything comes from the session: ``wind``, ``aero`` (with
    ``aero.coefficients``), ``buffeting`` (model, speeds, closed loop, design,
    band, grid, peak duration), ``flaps`` and ``control`` (gamma factor,
    reduction order) for the closed loop.  ``speeds`` (m/s, a list or
    ``"start:stop:step"``) replaces ``buffeting.speeds``; its errors name ``speeds``.

    Returns
    -------
    BuffetingResult
        ``None`` entries where a loop is unstable at a speed (the open loop
        above its flutter speed; the closed loop where the controller does not
        stabilise it or no controller exists).

    Raises
    ------
    InputError
        A closed loop with a theory other than thin aerofoil (the flap loads
        exist only there), naming ``aero.theory``.
    Cancelled
        ``cancel`` was set (checked between speeds and inside each design).
    """
    b = check_type("session", session, Session, SESSION_HINT).buffeting
    with named("speeds", "buffeting.speeds"):
        given = b.speeds.values() if speeds is None else speeds
        speeds = speed_list("buffeting.speeds", given, name="speeds", positive=True)
    m = BuffetingModel(session, b.model)
    request = None
    if b.closed_loop:
        design = "section" if b.model == "section" else check_key("buffeting.design", b.design)
        request = design_request(session, design=design, controller=controller)
    each_design = design_cost(session, request.design) if request else 0.0
    phases = Phases(
        progress,
        [(f"speed {i}", each_design + SOLVE_COST) for i in range(len(speeds))],
    )
    notes: list[str] = []
    if m.derived:
        notes.append(f"section values from the bridge: {', '.join(m.derived)}")
    if request is not None and not session.flaps.integral:
        notes.append(
            "flaps.integral is false: the open loop is the deck without its flaps, the "
            "closed loop's aerofoil the deck with them (a longer chord), so part of the "
            "difference between the loops is passive"
        )
    rows: list[dict[str, Any]] = []
    for i, speed in enumerate(speeds):
        check_cancel(cancel)
        name = f"speed {i}"
        phases.report(name, 0, 1, f"U = {speed:g} m/s")
        rows.append(
            _one_speed(m, request, speed, notes, phases.part(name, f"U = {speed:g}: "), cancel)
        )
    phases.finish(f"buffeting at {len(speeds)} speeds")
    return BuffetingResult.from_rows(
        model=b.model,
        speeds=speeds,
        design=None if request is None else request.design,
        flaps=_flap_count(rows) if request is not None and b.model != "section" else None,
        band=tuple(b.band_hz),
        rows=rows,
        span_x=m.span_x,
        notes=notes,
        wind=session.wind.to_dict(),
        coefficients=session.aero.coefficients.to_dict(),
        peak_duration=b.peak_duration,
    )


def _one_speed(m: BuffetingModel, request, speed: float, notes: list[str], progress, cancel):
    session = m.session
    b = session.buffeting
    open_poles = m.open_poles(speed)
    open_stable = bool(np.max(open_poles.real) < 0)
    if not open_stable:
        notes.append(
            f"{speed:g} m/s: the open loop is unstable (above its flutter or divergence speed; "
            f"largest real part {np.max(open_poles.real):.3g} 1/s): no open-loop response"
        )
    poles = [open_poles]
    designed = eq = None
    closed_stable = False
    if request is not None:
        try:
            designed = design_at(session, request, speed, cancel=cancel, indices=False)
        except NumericalError as exc:
            notes.append(f"{speed:g} m/s: no controller ({exc})")
        if designed is not None:
            loop = closed_loop(designed.plant.to_statespace(), designed.active)
            loop_poles = np.linalg.eigvals(np.asarray(loop.A))
            closed_stable = bool(np.max(loop_poles.real) < 0)
            if closed_stable:
                poles.append(loop_poles)
                eq, _ = plant_equations(session, speed, model=request.model, flaps=request.flaps)
            else:
                notes.append(
                    f"{speed:g} m/s: the controller does not stabilise the loop "
                    f"(largest real part {np.max(loop_poles.real):.3g} 1/s)"
                )
    check_cancel(cancel)
    f = frequency_grid(tuple(b.band_hz), b.frequencies, np.concatenate(poles))
    omega = 2 * np.pi * f
    S_F = load_spectra(session, m.load_map, f, speed, m.width, m.shapes)
    row: dict[str, Any] = {"speed": speed, "frequency_hz": f, "open": None, "closed": None}
    row["wind_w"] = gust_spectra(session, f, speed)["w"]
    if open_stable:
        H = solve_each(open_loop_dynamic(m.basis, m.aero, speed, omega))
        row["open"], row["open_spectra"] = _loop_statistics(m, f, H, S_F, b.peak_duration)
    if designed is not None:
        row["gamma_design"] = finite_or_none(designed.gamma_design)
        row["flaps"] = len(designed.plant.flapped_elements)
    if closed_stable:
        flaps = _closed_response(m, eq, designed.active, f, S_F, speed)
        row["closed"] = dataclasses.replace(
            flaps.deck,
            flap_names=tuple(designed.plant.input_names),
            flap_x=tuple(e.x_mid for e in designed.plant.flapped_elements),
            rms_flap=flaps.rms,
            peak_flap=flaps.peak,
            rms_flap_rate=flaps.rms_rate,
        )
        row["closed_spectra"] = flaps.deck_spectra
        notes.extend(flaps.notes)
    if progress is not None:
        progress(1, 1, "done")
    return row


__all__ = [
    "BuffetingModel",
    "FlapResponse",
    "closed_loop_flaps",
    "frequency_grid",
    "run_buffeting",
]
