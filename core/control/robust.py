"""Robust flap-control designs along the wind speed (paper section 5, Figs 15-18).

Every controller here follows design.md's **positive feedback** convention,
``u = K y``: the flap angles ``u = [beta_t1, beta_l1, ..., beta_tk, beta_lk]``
(rad) are ``K`` applied to the deck pitches ``y = [alpha_1 .. alpha_k]``
(rad), and the robustness index is (paper eq. 54)::

    gamma = || [K; I] (I - P K)^-1 [P  I] ||_inf  >= 1.

The reported ``gamma`` is always the **achieved** index of the controller on
the plant it is closed around (`core.control.coprime.robustness_index`); the level the
synthesis was asked for, ``gamma_design = gamma_factor * gamma_min`` of the
synthesis plant, is reported next to it.  ``None`` means "no stabilising
controller" (synthesis failed, or the loop is unstable), never NaN.

Designs (`DESIGNS`):

``"section"``
    Glover-McFarlane (`core.control.coprime.ncfsyn`) on the 2-DOF section plant; the
    index is measured on that section plant.
``"diagonal"``
    The section controller of that speed applied to every flapped element of
    the bridge, ``K = diag(K_s, ..., K_s)`` mapping ``alpha_i`` to
    ``[beta_ti, beta_li]``; the index and ``gamma_min`` are the bridge
    plant's.
``"fe"``
    ``ncfsyn`` directly on the bridge plant (all flapped elements at once).

With ``order`` the controller is reduced by balanced truncation
(`core.control.reduction.balanced_truncation`; for ``"diagonal"`` the per-element
section compensator is reduced) and ``gamma_reduced`` is the achieved index of
the reduced controller on the same plant.

Method notes and measured numbers: ``docs/method-robust.md``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import os
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import control as ct
import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike, NDArray

from core.control.coprime import SystemLike, as_abcd, gamma_min, ncfsyn, robustness_index
from core.control.reduction import ReductionReport, balanced_truncation
from core.errors import InputError, NumericalError, Problem
from core.jsonsafe import finite_or_none as _finite
from core.plant import Plant, build_plant, flapped_elements
from core.progress import Progress
from core.progress import check_cancel as _check_cancel
from core.session import Flaps, Session, write_atomic_with
from core.stability import run_stability

DESIGNS = ("section", "diagonal", "fe")

#: Text stored with every exported controller.
FEEDBACK = "positive: u = K y"

#: Step (m/s) of the open-loop stability sweep behind the critical speeds.
OPEN_LOOP_STEP = 1.0


# --------------------------------------------------------------------------
# Small helpers
# --------------------------------------------------------------------------


def _zero_controller(plant: Plant) -> tuple[NDArray, ...]:
    """``K = 0`` (no states) for a plant: the open loop's robustness index."""
    m, p = plant.B.shape[1], plant.C.shape[0]
    return np.zeros((0, 0)), np.zeros((0, p)), np.zeros((m, 0)), np.zeros((m, p))


def _named(system: SystemLike, plant: Plant) -> ct.StateSpace:
    """``system`` as a controller of ``plant``: inputs the plant outputs, outputs its inputs."""
    A, B, C, D = as_abcd(system)
    return ct.ss(
        A,
        B,
        C,
        D,
        dt=0,
        inputs=list(plant.output_names),
        outputs=list(plant.input_names),
        states=[f"xk{i + 1}" for i in range(A.shape[0])],
    )


def _savez_atomic(path: Path, data: dict[str, Any]) -> Path:
    """``np.savez`` to ``path`` atomically (temporary file, fsync, rename)."""
    return write_atomic_with(path, lambda handle: np.savez(handle, **data))


# --------------------------------------------------------------------------
# Requests: defaults from the session, validation naming the key
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class DesignRequest:
    """A validated design request (what `design_controller` needs besides the speed).

    Attributes
    ----------
    design : str
        One of `DESIGNS`.
    flaps : Flaps
        The flaps block used for the bridge plant (count or coverage) and for
        the flap widths of the section plant.
    factor : float
        ``gamma_factor``: the synthesis level is ``factor * gamma_min`` (>= 1).
    order : int or None
        Reduced controller order (per-element compensator for ``"diagonal"``),
        ``None`` for no reduction.
    """

    design: str
    flaps: Flaps
    factor: float
    order: int | None

    @property
    def model(self) -> str:
        """The plant the index is measured on: ``"section"`` or ``"fe"``."""
        return "section" if self.design == "section" else "fe"

    def to_dict(self) -> dict[str, Any]:
        return {
            "design": self.design,
            "model": self.model,
            "gamma_factor": self.factor,
            "order": self.order,
            "flaps": {"count": self.flaps.count, "coverage": self.flaps.coverage},
        }


def _flaps_block(session: Session, flaps: int | None, coverage: float | None) -> Flaps:
    """The session's flaps block with an explicit count or coverage applied."""
    if flaps is not None and coverage is not None:
        raise InputError(Problem("flaps.coverage", "give a flap count or a coverage, not both"))
    spec = session.flaps
    if flaps is not None:
        if isinstance(flaps, bool) or not isinstance(flaps, numbers.Integral):
            raise InputError(Problem("flaps.count", f"must be an integer, got {flaps!r}"))
        return dataclasses.replace(spec, count=int(flaps), coverage=None)
    if coverage is not None:
        try:
            value = float(coverage)
        except (TypeError, ValueError):
            raise InputError(
                Problem("flaps.coverage", f"must be a number, got {coverage!r}")
            ) from None
        return dataclasses.replace(spec, coverage=value)
    return spec


def design_request(
    session: Session,
    *,
    design: str | None = None,
    flaps: int | None = None,
    coverage: float | None = None,
    gamma_factor: float | None = None,
    order: int | None = None,
) -> DesignRequest:
    """Resolve a design request against the session's ``control`` and ``flaps`` blocks.

    ``None`` takes the session's value (``control.design``,
    ``control.gamma_factor``, ``control.order``, ``flaps``); ``order=0``
    asks for the full controller even when ``control.order`` is set.

    Raises
    ------
    InputError
        Naming ``control.design``, ``control.gamma_factor``,
        ``control.order``, ``flaps.count`` or ``flaps.coverage``.
    """
    control = session.control
    design = control.design if design is None else design
    if design not in DESIGNS:
        raise InputError(
            Problem("control.design", f"must be one of {', '.join(DESIGNS)}, got {design!r}")
        )
    factor = control.gamma_factor if gamma_factor is None else gamma_factor
    try:
        factor = float(factor)
    except (TypeError, ValueError):
        raise InputError(
            Problem("control.gamma_factor", f"must be a number, got {factor!r}")
        ) from None
    if not (math.isfinite(factor) and factor >= 1.0):
        raise InputError(Problem("control.gamma_factor", f"must be >= 1, got {factor:g}"))
    order = control.order if order is None else order
    if order is not None:
        if isinstance(order, bool) or not isinstance(order, numbers.Integral) or order < 0:
            raise InputError(Problem("control.order", f"must be an integer >= 1, got {order!r}"))
        order = int(order) or None
    spec = _flaps_block(session, flaps, coverage)
    if design != "section":
        flapped_elements(session, spec)  # too many flaps: InputError naming flaps.count
    return DesignRequest(design=design, flaps=spec, factor=factor, order=order)


def resolve_speeds(session: Session, speeds: Sequence[float] | None) -> list[float]:
    """Wind speeds of a sweep (m/s), ascending without repeats.

    ``None`` gives ``control.speeds``.  Every speed must be finite and > 0
    (``InputError`` naming ``control.speeds``).
    """
    values = session.control.speeds.values() if speeds is None else list(speeds)
    if not values:
        raise InputError(Problem("control.speeds", "no wind speeds given"))
    out = []
    for value in values:
        try:
            u = float(value)
        except (TypeError, ValueError):
            raise InputError(
                Problem("control.speeds", f"must be numbers, got {value!r}")
            ) from None
        if not (math.isfinite(u) and u > 0):
            raise InputError(
                Problem("control.speeds", f"wind speeds must be > 0 for a design, got {u:g}")
            )
        out.append(u)
    return sorted(set(out))


# --------------------------------------------------------------------------
# One speed: the designed controller
# --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class DesignedController:
    """A robust controller designed at one wind speed, and how well it does.

    Attributes
    ----------
    speed : float
        Wind speed (m/s).
    design : str
        ``"section"``, ``"diagonal"`` or ``"fe"``.
    plant : Plant
        The plant the loop is closed around and the indices are measured on
        (the section plant for ``"section"``, the bridge plant otherwise).
    controller : control.StateSpace
        The full controller, ``u = K y`` (positive feedback): inputs
        ``plant.output_names`` (rad), outputs ``plant.input_names`` (rad).
        For ``"diagonal"``, ``k`` copies of the section controller.
    gamma : float or None
        Achieved robustness index of ``controller`` on ``plant``; ``None``
        when the loop is not stable.
    gamma_design : float
        The synthesis level ``factor * gamma_min`` of the synthesis plant (a
        guaranteed bound there; for ``"diagonal"`` it is the section's).
    gamma_min : float or None
        Optimal index of ``plant`` (``None`` if its Riccati equations fail).
    synthesis_gamma_min : float
        Optimal index of the plant the controller was synthesised on (the
        section for ``"section"`` and ``"diagonal"``).
    factor : float
        ``gamma_factor`` used.
    reduced : control.StateSpace or None
        The balanced-truncated controller (``order`` requested), else ``None``.
    gamma_reduced : float or None
        Achieved index of ``reduced`` on ``plant``.
    reduction : ReductionReport or None
        Hankel singular values and the error bound of the truncation (of the
        per-element compensator for ``"diagonal"``).
    gamma_open_loop : float or None
        Index with ``K = 0``: ``||[P I]||_inf`` for a stable plant, ``None``
        when it is unstable (paper Fig. 15, "no control").
    element_controller : control.StateSpace or None
        ``"diagonal"`` only: the per-element section compensator applied
        (reduced when ``order`` was given).
    notes : tuple of str
    timings : dict
        Seconds spent in ``plant``, ``synthesis``, ``index``, ``reduction``.
    """

    speed: float
    design: str
    plant: Plant
    controller: ct.StateSpace
    gamma: float | None
    gamma_design: float
    gamma_min: float | None
    synthesis_gamma_min: float
    factor: float
    reduced: ct.StateSpace | None = None
    gamma_reduced: float | None = None
    reduction: ReductionReport | None = None
    requested_order: int | None = None
    gamma_open_loop: float | None = None
    element_controller: ct.StateSpace | None = None
    notes: tuple[str, ...] = ()
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def controller_order(self) -> int:
        """States of the full controller."""
        return int(self.controller.nstates)

    @property
    def reduced_order(self) -> int | None:
        """States of the reduced controller, if any."""
        return None if self.reduced is None else int(self.reduced.nstates)

    @property
    def active(self) -> ct.StateSpace:
        """The controller to implement: the reduced one when it exists, else the full one."""
        return self.controller if self.reduced is None else self.reduced

    @property
    def active_gamma(self) -> float | None:
        """Achieved index of `active`."""
        return self.gamma if self.reduced is None else self.gamma_reduced

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no matrices)."""
        return {
            "speed": self.speed,
            "design": self.design,
            "model": self.plant.model,
            "feedback": FEEDBACK,
            "gamma": _finite(self.gamma),
            "gamma_design": _finite(self.gamma_design),
            "gamma_min": _finite(self.gamma_min),
            "synthesis_gamma_min": _finite(self.synthesis_gamma_min),
            "gamma_factor": self.factor,
            "gamma_open_loop": _finite(self.gamma_open_loop),
            "gamma_reduced": _finite(self.gamma_reduced),
            "plant_order": self.plant.order,
            "plant_unstable_poles": len(self.plant.unstable_poles()),
            "controller_order": self.controller_order,
            "requested_order": self.requested_order,
            "reduced_order": self.reduced_order,
            "reduction": _reduction_summary(self.reduction),
            "inputs": list(self.plant.output_names),
            "outputs": list(self.plant.input_names),
            "flapped_elements": [e.to_dict() for e in self.plant.flapped_elements],
            "notes": list(self.notes),
            "timings": {k: round(v, 4) for k, v in self.timings.items()},
        }

    def export(self, folder: str | os.PathLike[str]) -> list[Path]:
        """Write ``plant_U{speed:g}.npz``, ``controller_U{speed:g}.npz`` (and
        ``controller_reduced_U{speed:g}.npz`` with a reduction) into ``folder``.

        The folder is created if needed; every file is written atomically
        (temporary file in the same folder, then ``os.replace``).  Controller
        files hold ``A, B, C, D``, ``input_names`` (the pitches),
        ``output_names`` (the flaps), ``state_names``, ``speed``, ``design``,
        ``feedback = "positive: u = K y"`` and the gamma values that exist.
        """
        target = Path(folder)
        if target.exists() and not target.is_dir():
            raise InputError(Problem("export_dir", f"{target} exists and is not a folder"))
        target.mkdir(parents=True, exist_ok=True)
        tag = f"U{self.speed:g}"
        written = [self.plant.export(target / f"plant_{tag}.npz")]
        written.append(
            _savez_atomic(target / f"controller_{tag}.npz", self._arrays(self.controller, False))
        )
        if self.reduced is not None:
            written.append(
                _savez_atomic(
                    target / f"controller_reduced_{tag}.npz", self._arrays(self.reduced, True)
                )
            )
        return written

    def _arrays(self, system: ct.StateSpace, reduced: bool) -> dict[str, Any]:
        A, B, C, D = as_abcd(system)
        data: dict[str, Any] = {
            "A": A,
            "B": B,
            "C": C,
            "D": D,
            "state_names": np.array([f"xk{i + 1}" for i in range(A.shape[0])], dtype=str),
            "input_names": np.array(self.plant.output_names, dtype=str),
            "output_names": np.array(self.plant.input_names, dtype=str),
            "speed": np.array(self.speed),
            "design": np.array(self.design),
            "model": np.array(self.plant.model),
            "feedback": np.array(FEEDBACK),
            "gamma_factor": np.array(self.factor),
            "gamma_design": np.array(self.gamma_design),
        }
        values = {
            "gamma": self.gamma_reduced if reduced else self.gamma,
            "gamma_min": self.gamma_min,
        }
        for key, value in values.items():
            if _finite(value) is not None:
                data[key] = np.array(value)
        if reduced and self.reduction is not None:
            data["reduction_error_bound"] = np.array(self.reduction.error_bound)
        return data


def _reduction_summary(report: ReductionReport | None) -> dict[str, Any] | None:
    if report is None:
        return None
    discarded = report.discarded_hsv
    return {
        "original_order": report.original_order,
        "order": report.order,
        "n_unstable": report.n_unstable,
        "error_bound": float(report.error_bound),
        "largest_discarded_hsv": float(discarded[0]) if len(discarded) else 0.0,
        "largest_hsv": float(report.hankel_sv[0]) if len(report.hankel_sv) else 0.0,
    }


def _synthesise(plant: Plant, factor: float) -> tuple[ct.StateSpace, float, float]:
    """``ncfsyn`` on a plant, with the speed in the error message."""
    try:
        return ncfsyn(plant.to_statespace(), factor)
    except NumericalError as exc:
        raise NumericalError(
            f"{plant.model} plant at {plant.speed:g} m/s: synthesis failed: {exc}"
        ) from exc


def _index(plant: Plant, controller: SystemLike) -> float | None:
    """Achieved robustness index, ``None`` when the loop is unstable or ill-posed."""
    return _finite(robustness_index(plant.to_statespace(), controller))


def _diagonal(element: ct.StateSpace, count: int) -> tuple[NDArray, ...]:
    """``count`` copies of a 1-input, 2-output controller on the diagonal."""
    A, B, C, D = as_abcd(element)
    blocks = [sla.block_diag(*([M] * count)) for M in (A, B, C, D)]
    n = A.shape[0] * count
    # block_diag of empty (0, x) blocks keeps the right outer shape
    blocks[0] = blocks[0].reshape(n, n)
    blocks[1] = blocks[1].reshape(n, count)
    blocks[2] = blocks[2].reshape(2 * count, n)
    return tuple(blocks)


def _reduce(
    system: ct.StateSpace, order: int, notes: list[str], what: str
) -> tuple[ct.StateSpace | None, ReductionReport | None]:
    try:
        reduced, report = balanced_truncation(system, order)
    except NumericalError as exc:
        notes.append(f"{what}: reduction to {order} states failed: {exc}")
        return None, None
    if report.order < order:
        notes.append(
            f"{what}: reduced to {report.order} states (asked {order}): the rest are "
            "numerically non-minimal or the controller has fewer states"
        )
    return reduced, report


def _plants(session: Session, request: DesignRequest, speed: float) -> tuple[Plant, Plant]:
    """``(plant, synthesis_plant)``: the loop's plant and the one ``ncfsyn`` runs on."""
    if request.design == "section":
        section = build_plant(session, speed, model="section", flaps=request.flaps)
        return section, section
    bridge = build_plant(session, speed, model="fe", flaps=request.flaps)
    if request.design == "fe":
        return bridge, bridge
    return bridge, build_plant(session, speed, model="section", flaps=request.flaps)


@dataclass(frozen=True, eq=False)
class _Controllers:
    """The controllers made from one synthesis (see `DesignedController`)."""

    full: ct.StateSpace
    reduced: ct.StateSpace | None
    report: ReductionReport | None
    element: ct.StateSpace | None


def _controllers(
    raw: ct.StateSpace, plant: Plant, request: DesignRequest, notes: list[str]
) -> _Controllers:
    """Name, diagonalise (``"diagonal"``) and reduce (``order``) a synthesised controller."""
    if request.design != "diagonal":
        full = _named(raw, plant)
        if request.order is None:
            return _Controllers(full, None, None, None)
        small, report = _reduce(full, request.order, notes, "controller")
        return _Controllers(full, None if small is None else _named(small, plant), report, None)
    element = ct.ss(*as_abcd(raw), dt=0)
    k = len(plant.flapped_elements)
    full = _named(_diagonal(element, k), plant)
    if request.order is None:
        return _Controllers(full, None, None, element)
    small, report = _reduce(element, request.order, notes, "section compensator")
    if small is None:
        return _Controllers(full, None, report, element)
    return _Controllers(full, _named(_diagonal(small, k), plant), report, small)


def _plant_gamma_min(plant: Plant, notes: list[str]) -> float | None:
    try:
        return gamma_min(plant.to_statespace())
    except NumericalError as exc:
        notes.append(f"{plant.speed:g} m/s: gamma_min of the {plant.model} plant failed: {exc}")
        return None


def _design(session: Session, request: DesignRequest, speed: float) -> DesignedController:
    """Design at one speed (request already validated); raises NumericalError on failure."""
    notes: list[str] = []
    clock = time.perf_counter()
    plant, synthesis_plant = _plants(session, request, speed)
    timings = {"plant": time.perf_counter() - clock}

    clock = time.perf_counter()
    raw, gamma_design, synth_gmin = _synthesise(synthesis_plant, request.factor)
    timings["synthesis"] = time.perf_counter() - clock

    clock = time.perf_counter()
    made = _controllers(raw, plant, request, notes)
    timings["reduction"] = time.perf_counter() - clock

    clock = time.perf_counter()
    gamma = _index(plant, made.full)
    if gamma is None:
        notes.append(f"{speed:g} m/s: the controller does not stabilise the {plant.model} plant")
    gamma_reduced = None if made.reduced is None else _index(plant, made.reduced)
    if made.reduced is not None and gamma_reduced is None:
        notes.append(f"{speed:g} m/s: the reduced controller does not stabilise the plant")
    g_min = synth_gmin if plant is synthesis_plant else _plant_gamma_min(plant, notes)
    open_loop = _index(plant, _zero_controller(plant))
    timings["index"] = time.perf_counter() - clock
    return DesignedController(
        speed=float(speed),
        design=request.design,
        plant=plant,
        controller=made.full,
        gamma=gamma,
        gamma_design=float(gamma_design),
        gamma_min=_finite(g_min),
        synthesis_gamma_min=float(synth_gmin),
        factor=request.factor,
        reduced=made.reduced,
        gamma_reduced=gamma_reduced,
        reduction=made.report,
        requested_order=request.order,
        gamma_open_loop=open_loop,
        element_controller=made.element,
        notes=tuple(notes),
        timings=timings,
    )


def design_controller(
    session: Session,
    speed: float,
    *,
    design: str | None = None,
    flaps: int | None = None,
    coverage: float | None = None,
    gamma_factor: float | None = None,
    order: int | None = None,
) -> DesignedController:
    """Design the robust flap controller at one wind speed.

    Parameters
    ----------
    session
        Validated session (``aero.theory`` thin-aerofoil).
    speed
        Wind speed (m/s), > 0.
    design
        ``"section"``, ``"diagonal"`` or ``"fe"``; default ``control.design``.
    flaps, coverage
        Number of flapped elements, or the fraction of the main span fitted
        with flaps (not both); default the session's ``flaps`` block.
    gamma_factor
        Synthesis level over ``gamma_min`` (>= 1; 1 = optimal); default
        ``control.gamma_factor``.
    order
        Reduce the controller to this many states by balanced truncation
        (for ``"diagonal"``: the per-element compensator); default
        ``control.order``; ``0`` = no reduction.

    Returns
    -------
    DesignedController
        ``gamma`` is ``None`` when the controller does not stabilise the loop.

    Raises
    ------
    InputError
        A bad request (the message names the key).
    NumericalError
        The synthesis has no solution at this speed (Riccati failure).
    """
    request = design_request(
        session,
        design=design,
        flaps=flaps,
        coverage=coverage,
        gamma_factor=gamma_factor,
        order=order,
    )
    return _design(session, request, _speed(speed))


def _speed(speed: float) -> float:
    try:
        value = float(speed)
    except (TypeError, ValueError):
        raise InputError(Problem("speed", f"must be a number, got {speed!r}")) from None
    if not (math.isfinite(value) and value > 0):
        raise InputError(Problem("speed", f"must be > 0, got {value:g}"))
    return value


# --------------------------------------------------------------------------
# Open-loop critical speeds
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class OpenLoopCritical:
    """Open-loop critical speeds of one model (`core.stability.run_stability`).

    Attributes
    ----------
    model : str
        ``"section"`` or ``"fe"``.
    flutter, divergence : float or None
        The lowest flutter and divergence speeds (m/s) found up to ``stop``.
    critical : list of dict
        Every crossing: ``kind``, ``speed`` (m/s), ``frequency_hz``, ``branch``.
    stop : float
        The sweep ran over ``0..stop`` m/s in steps of ``step`` (crossings
        refined to ``analysis.refine_tol``).
    """

    model: str
    flutter: float | None
    divergence: float | None
    critical: list[dict[str, Any]]
    stop: float
    step: float
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "model": self.model,
            "flutter": self.flutter,
            "divergence": self.divergence,
            "critical": self.critical,
            "speeds": f"0:{self.stop:g}:{self.step:g}",
            "notes": list(self.notes),
        }


def open_loop_critical(
    session: Session,
    model: str,
    stop: float,
    *,
    flaps: Flaps | None = None,
    cancel: threading.Event | None = None,
) -> OpenLoopCritical:
    """Flutter and divergence speeds of the flaps-fixed model over ``0..stop`` m/s.

    One `run_stability` sweep (thin-aerofoil, ``cross_check=False``) in
    steps of `OPEN_LOOP_STEP`; about 0.1 s for the section and 1.2 s for the
    bridge up to 80 m/s.
    """

    steps = max(1, math.ceil(stop / OPEN_LOOP_STEP - 1e-9))
    speeds = [round(min(i * OPEN_LOOP_STEP, stop), 10) for i in range(steps + 1)]
    result = run_stability(
        session,
        model=model,
        theory="thin-aerofoil",
        speeds=speeds,
        cancel=cancel,
        cross_check=False,
    )
    flutter = result.first("flutter")
    divergence = result.first("divergence")
    notes = []
    spec = flaps or session.flaps
    if model == "fe" and not spec.integral:
        notes.append(
            "flaps.integral is false: these speeds are the plain deck's; with the flaps "
            "fixed the extended-chord plant has its own (docs/method-plant.md section 6)"
        )
    return OpenLoopCritical(
        model=model,
        flutter=None if flutter is None else float(flutter.speed),
        divergence=None if divergence is None else float(divergence.speed),
        critical=[
            {
                "kind": c.kind,
                "speed": float(c.speed),
                "frequency_hz": float(c.frequency_hz),
                "branch": c.branch,
            }
            for c in result.critical
        ],
        stop=float(stop),
        step=OPEN_LOOP_STEP,
        notes=tuple(notes),
    )


# --------------------------------------------------------------------------
# User compensator (paper Fig. 15)
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Compensator:
    """A user low-order compensator ``beta_t = K_t(s) alpha``, ``beta_l = K_l(s) alpha``.

    Coefficients are polynomial coefficients in ``s`` (1/s), highest power
    first; ``K`` is connected with positive feedback ``u = K y``.
    """

    trail_num: tuple[float, ...]
    trail_den: tuple[float, ...]
    lead_num: tuple[float, ...]
    lead_den: tuple[float, ...]

    def statespace(self) -> ct.StateSpace:
        """``[K_t; K_l]`` as one state space: input ``alpha``, outputs ``beta_t, beta_l``.

        Each transfer function in controllable canonical form (all its poles
        kept, no cancellation), stacked on the common input.
        """
        parts = [
            _canonical(self.trail_num, self.trail_den),
            _canonical(self.lead_num, self.lead_den),
        ]
        A = sla.block_diag(*[p[0] for p in parts])
        n = sum(p[0].shape[0] for p in parts)
        A = A.reshape(n, n)
        B = np.vstack([p[1] for p in parts]).reshape(n, 1)
        C = sla.block_diag(*[p[2] for p in parts]).reshape(2, n)
        D = np.vstack([p[3] for p in parts]).reshape(2, 1)
        return ct.ss(A, B, C, D, dt=0, inputs=["alpha"], outputs=["beta_t", "beta_l"])

    @property
    def order(self) -> int:
        return (len(self.trail_den) - 1) + (len(self.lead_den) - 1)

    def to_dict(self) -> dict[str, Any]:
        return {
            "trail": {"num": list(self.trail_num), "den": list(self.trail_den)},
            "lead": {"num": list(self.lead_num), "den": list(self.lead_den)},
            "order": self.order,
            "feedback": FEEDBACK,
        }


def _canonical(num: tuple[float, ...], den: tuple[float, ...]) -> tuple[NDArray, ...]:
    """Controllable canonical realisation of a proper SISO ``num/den``."""
    den_a = np.asarray(den, dtype=float)
    num_a = np.asarray(num, dtype=float)
    lead = den_a[0]
    den_a, num_a = den_a / lead, num_a / lead
    n = len(den_a) - 1
    b = np.concatenate([np.zeros(n + 1 - len(num_a)), num_a])
    A = np.zeros((n, n))
    if n:
        A[0] = -den_a[1:]
        A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    if n:
        B[0, 0] = 1.0
    C = (b[1:] - b[0] * den_a[1:]).reshape(1, n)
    return A, B, C, np.array([[b[0]]])


def _polynomial(key: str, raw: Sequence[float] | None, denominator: bool) -> tuple[float, ...]:
    if raw is None:
        raise InputError(
            Problem(
                key,
                "no user compensator: set control.trail_num, control.trail_den, "
                "control.lead_num and control.lead_den (highest power of s first)",
            )
        )
    try:
        values = [float(v) for v in raw]
    except (TypeError, ValueError):
        raise InputError(Problem(key, f"must be a list of numbers, got {raw!r}")) from None
    if not all(math.isfinite(v) for v in values):
        raise InputError(Problem(key, "must be finite numbers"))
    while len(values) > 1 and values[0] == 0.0:
        values.pop(0)  # leading zeros carry no degree
    if not values or (denominator and values[0] == 0.0):
        raise InputError(Problem(key, "must have a non-zero coefficient"))
    return tuple(values)


def resolve_compensator(
    session: Session,
    trail: tuple[Sequence[float], Sequence[float]] | None = None,
    lead: tuple[Sequence[float], Sequence[float]] | None = None,
) -> Compensator:
    """The user compensator: explicit ``(num, den)`` pairs or ``control.trail_num`` ...

    Raises
    ------
    InputError
        A missing polynomial (naming e.g. ``control.trail_num``), zero
        denominators, or an improper transfer function (numerator of higher
        degree than its denominator).
    """
    control = session.control
    trail = trail if trail is not None else (control.trail_num, control.trail_den)
    lead = lead if lead is not None else (control.lead_num, control.lead_den)
    polys = {}
    for name, (num, den) in (("trail", trail), ("lead", lead)):
        polys[f"{name}_num"] = _polynomial(f"control.{name}_num", num, False)
        polys[f"{name}_den"] = _polynomial(f"control.{name}_den", den, True)
        if len(polys[f"{name}_num"]) > len(polys[f"{name}_den"]):
            raise InputError(
                Problem(
                    f"control.{name}_num",
                    "the compensator must be proper (numerator degree <= denominator degree)",
                )
            )
    return Compensator(**polys)


def _has_compensator(session: Session) -> bool:
    c = session.control
    return any(v is not None for v in (c.trail_num, c.trail_den, c.lead_num, c.lead_den))


@dataclass(frozen=True)
class CompensatorResult:
    """Robustness index of a user compensator on the section plant along the speed.

    Attributes
    ----------
    speeds : list of float
        Wind speeds (m/s).
    gamma : list of float or None
        Achieved index on the section plant; ``None`` where the loop is unstable.
    gamma_open_loop : list of float or None
        Index with ``K = 0`` (``None`` above the open-loop flutter speed).
    compensator : Compensator
    notes : list of str
    timings : dict
    """

    speeds: list[float]
    gamma: list[float | None]
    gamma_open_loop: list[float | None]
    compensator: Compensator
    notes: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "model": "section",
            "speeds": self.speeds,
            "gamma": self.gamma,
            "gamma_open_loop": self.gamma_open_loop,
            "compensator": self.compensator.to_dict(),
            "notes": self.notes,
            "timings": self.timings,
        }


def compensator_sweep(
    session: Session,
    speeds: Sequence[float] | None = None,
    *,
    trail: tuple[Sequence[float], Sequence[float]] | None = None,
    lead: tuple[Sequence[float], Sequence[float]] | None = None,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> CompensatorResult:
    """Robustness index of a fixed low-order compensator on the section plant.

    Parameters
    ----------
    session
        Validated session.
    speeds
        Wind speeds (m/s); default ``control.speeds``.
    trail, lead
        ``(num, den)`` of ``K_t(s)`` and ``K_l(s)`` (highest power first,
        ``beta = K(s) alpha`` with positive feedback); default
        ``control.trail_num/trail_den`` and ``control.lead_num/lead_den``.
        Paper Fig. 15: a first-order leading and a second-order trailing
        compensator.

    Raises
    ------
    InputError
        A missing or improper compensator (naming ``control.trail_num`` etc.)
        or bad speeds.
    """
    compensator = resolve_compensator(session, trail, lead)
    values = resolve_speeds(session, speeds)
    system = compensator.statespace()
    gammas: list[float | None] = []
    open_loop: list[float | None] = []
    notes: list[str] = []
    start = time.perf_counter()
    for i, speed in enumerate(values):
        _check_cancel(cancel)
        plant = build_plant(session, speed, model="section")
        g = _index(plant, system)
        gammas.append(g)
        open_loop.append(_index(plant, _zero_controller(plant)))
        if g is None:
            notes.append(f"{speed:g} m/s: the compensator does not stabilise the section")
        if progress:
            progress(i + 1, len(values), f"compensator at {speed:g} m/s: gamma {_words(g)}")
    return CompensatorResult(
        speeds=values,
        gamma=gammas,
        gamma_open_loop=open_loop,
        compensator=compensator,
        notes=notes,
        timings={"total_s": round(time.perf_counter() - start, 4)},
    )


def _words(gamma: float | None) -> str:
    return "none (not stabilised)" if gamma is None else f"{gamma:.3g}"


# --------------------------------------------------------------------------
# The sweep
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class RobustResult:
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
        Balanced-truncation order; default ``control.order``; 0 = none.
    export_dir
        Folder (created) for ``plant_U{speed:g}.npz`` and
        ``controller_U{speed:g}.npz`` (+ ``controller_reduced_...``) per speed.
    progress
        ``progress(0, total, ...)`` before the open-loop stability sweep, then
        ``progress(done, total, text)`` after every speed.
    cancel
        Checked before and during the open-loop sweep and between speeds.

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
    )
    values = resolve_speeds(session, speeds)
    compensator = _has_compensator(session) and request.design == "section"
    if compensator:
        resolve_compensator(session)  # a half-given compensator fails before the long work
    _check_cancel(cancel)
    if progress:
        progress(0, len(values), f"open-loop stability of the {request.model} model")
    clock = time.perf_counter()
    critical = open_loop_critical(
        session, request.model, max(values), flaps=request.flaps, cancel=cancel
    )
    open_loop_s = time.perf_counter() - clock
    result = _sweep(session, request, values, critical, export_dir, progress, cancel)
    if request.design == "section" and (flaps is not None or coverage is not None):
        result.notes.insert(0, "flaps/coverage: not used by the section design (one flap pair)")
    timings = dict(result.timings, open_loop_s=round(open_loop_s, 4))
    timings["total_s"] = round(timings["total_s"] + open_loop_s, 4)
    if compensator:
        comp = compensator_sweep(session, values, cancel=cancel)
        timings["compensator_s"] = comp.timings["total_s"]
        return dataclasses.replace(
            result,
            gamma_compensator=comp.gamma,
            compensator=comp.compensator.to_dict(),
            notes=result.notes + comp.notes,
            timings=timings,
        )
    return dataclasses.replace(result, timings=timings)


@dataclass
class _Columns:
    """Per-speed values collected by `_sweep`."""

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
        self.reduction.append(_reduction_summary(d.reduction))
        self.unstable.append(len(d.plant.unstable_poles()))


def _sweep(
    session: Session,
    request: DesignRequest,
    speeds: list[float],
    critical: OpenLoopCritical | None,
    export_dir: str | os.PathLike[str] | None,
    progress: Progress | None,
    cancel: threading.Event | None,
) -> RobustResult:
    """The per-speed loop of `robust_sweep` (request and speeds validated)."""
    cols = _Columns()
    notes: list[str] = []
    exported: list[str] = []
    sums = {"synthesis_s": 0.0, "index_s": 0.0, "reduction_s": 0.0, "plant_s": 0.0}
    elements: list[dict[str, Any]] = []
    flap_count: int | None = None
    start = time.perf_counter()
    for i, speed in enumerate(speeds):
        _check_cancel(cancel)
        clock = time.perf_counter()
        try:
            d: DesignedController | None = _design(session, request, speed)
        except NumericalError as exc:
            d = None
            notes.append(f"{speed:g} m/s: no controller ({exc})")
        cols.add(d)
        if d is not None:
            notes.extend(d.notes)
            for key in ("synthesis", "index", "reduction", "plant"):
                sums[f"{key}_s"] += d.timings.get(key, 0.0)
            if request.model == "fe" and flap_count is None:
                elements = [e.to_dict() for e in d.plant.flapped_elements]
                flap_count = len(elements)
            if export_dir is not None:
                exported.extend(str(p) for p in d.export(export_dir))
        cols.per_speed.append(round(time.perf_counter() - clock, 4))
        if progress:
            g = None if d is None else d.active_gamma
            progress(
                i + 1, len(speeds), f"{request.design} design at {speed:g} m/s: gamma {_words(g)}"
            )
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
    )


# --------------------------------------------------------------------------
# Controller frequency responses (paper Figs 17-18)
# --------------------------------------------------------------------------


def _controller_system(controller: DesignedController | SystemLike) -> ct.StateSpace:
    if isinstance(controller, DesignedController):
        return controller.active
    if isinstance(controller, ct.StateSpace):
        return controller
    return ct.ss(*as_abcd(controller), dt=0)


def _omega(omega: ArrayLike) -> NDArray[np.float64]:
    values = np.atleast_1d(np.asarray(omega, dtype=float)).ravel()
    if values.size == 0 or not np.all(np.isfinite(values)) or np.any(values < 0):
        raise InputError(Problem("omega", "must be finite circular frequencies >= 0 (rad/s)"))
    return values


def _response(system: ct.StateSpace, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
    """``C (i w - A)^-1 B + D`` at every ``w``, shape (len(omega), outputs, inputs).

    The state matrix is brought to upper Hessenberg form once
    (``A = Q H Q^T``), so each frequency costs one Hessenberg-shaped solve.
    """
    A, B, C, D = as_abcd(system)
    n = A.shape[0]
    out = np.empty((len(omega), D.shape[0], D.shape[1]), dtype=complex)
    if n == 0:
        out[:] = D
        return out
    H, Q = sla.hessenberg(A, calc_q=True)
    Bq, Cq = Q.T @ B, C @ Q
    eye = np.eye(n)
    for start in range(0, len(omega), 64):
        w = omega[start : start + 64]
        pencil = 1j * w[:, None, None] * eye - H
        X = np.linalg.solve(pencil, np.broadcast_to(Bq, (len(w), *Bq.shape)))
        out[start : start + len(w)] = Cq @ X + D
    return out


def _channel(which: int | str, names: list[str], kind: str) -> int:
    if isinstance(which, str):
        if which not in names:
            raise InputError(Problem(kind, f"unknown {kind} {which!r}; one of {', '.join(names)}"))
        return names.index(which)
    index = int(which)
    if not 0 <= index < len(names):
        raise InputError(Problem(kind, f"index {index} out of range 0..{len(names) - 1}"))
    return index


def default_pairs(system: ct.StateSpace) -> list[tuple[str, str]]:
    """Paper Fig. 17's four entries: leftmost and middle element, leading and trailing flap.

    ``(output, input)`` pairs ``(beta_l1, alpha_1), (beta_t1, alpha_1),
    (beta_lm, alpha_m), (beta_tm, alpha_m)`` with ``m`` the middle element;
    for a section controller ``(beta_t, alpha), (beta_l, alpha)``.
    """
    inputs, outputs = list(system.input_labels), list(system.output_labels)
    if len(inputs) == 1:
        return [(outputs[0], inputs[0]), (outputs[-1], inputs[0])]
    mid = len(inputs) // 2
    pairs = []
    for i in (0, mid):
        pairs += [(outputs[2 * i + 1], inputs[i]), (outputs[2 * i], inputs[i])]
    return pairs


@dataclass(frozen=True)
class FrequencyResponse:
    """Selected entries of a controller's frequency response.

    Attributes
    ----------
    omega : list of float
        Circular frequencies (rad/s).
    pairs : list of (str, str)
        ``(output, input)``: flap angle from deck pitch.
    magnitude : list of list of float
        ``|K_ij(i omega)|`` (rad/rad), one list per pair.
    phase_deg : list of list of float
        Phase (degrees, unwrapped along omega), one list per pair.
    """

    omega: list[float]
    pairs: list[tuple[str, str]]
    magnitude: list[list[float]]
    phase_deg: list[list[float]]

    def to_dict(self) -> dict[str, Any]:
        return {
            "omega": self.omega,
            "frequency_hz": [w / (2 * math.pi) for w in self.omega],
            "feedback": FEEDBACK,
            "pairs": [
                {"output": o, "input": i, "magnitude": m, "phase_deg": p}
                for (o, i), m, p in zip(self.pairs, self.magnitude, self.phase_deg, strict=True)
            ],
        }


def controller_frequency_response(
    controller: DesignedController | SystemLike,
    omega: ArrayLike,
    pairs: Sequence[tuple[int | str, int | str]] | None = None,
) -> FrequencyResponse:
    """Frequency response of chosen controller entries (paper Fig. 17).

    Parameters
    ----------
    controller
        A `DesignedController` (its reduced controller when it has one, else
        the full one), a ``control.StateSpace`` or ``(A, B, C, D)``.
    omega
        Circular frequencies (rad/s), >= 0.
    pairs
        ``(output, input)`` by name (``"beta_t6"``, ``"alpha_6"``) or index;
        default `default_pairs`.
    """
    system = _controller_system(controller)
    w = _omega(omega)
    outputs, inputs = list(system.output_labels), list(system.input_labels)
    chosen = default_pairs(system) if pairs is None else list(pairs)
    index = [(_channel(o, outputs, "output"), _channel(i, inputs, "input")) for o, i in chosen]
    h = _response(system, w)
    mags, phases = [], []
    for o, i in index:
        values = h[:, o, i]
        mags.append([float(v) for v in np.abs(values)])
        phases.append([float(v) for v in np.degrees(np.unwrap(np.angle(values)))])
    return FrequencyResponse(
        omega=[float(v) for v in w],
        pairs=[(outputs[o], inputs[i]) for o, i in index],
        magnitude=mags,
        phase_deg=phases,
    )


@dataclass(frozen=True)
class MagnitudeMap:
    """Largest gain of every controller entry over a frequency grid (paper Fig. 18).

    Attributes
    ----------
    outputs : list of str
        Rows: the flaps ``beta_t1, beta_l1, ...`` (the plant's inputs, 2k).
    inputs : list of str
        Columns: the pitches ``alpha_1 .. alpha_k``.
    magnitude : list of list of float
        ``max_w |K_ij(i w)|`` (rad/rad), shape (2k, k).
    peak_omega : list of list of float
        Where each maximum is reached (rad/s).
    omega_range : (float, float)
        The grid's ends (rad/s); the maximum is the grid's, a lower bound of
        the true supremum.
    """

    outputs: list[str]
    inputs: list[str]
    magnitude: list[list[float]]
    peak_omega: list[list[float]]
    omega_range: tuple[float, float]

    @property
    def max_gain(self) -> float:
        """The largest entry (rad/rad): flap angle per unit deck pitch."""
        return max(max(row) for row in self.magnitude)

    def array(self) -> NDArray[np.float64]:
        return np.array(self.magnitude)

    def to_dict(self) -> dict[str, Any]:
        return {
            "outputs": self.outputs,
            "inputs": self.inputs,
            "magnitude": self.magnitude,
            "peak_omega": self.peak_omega,
            "omega_range": list(self.omega_range),
            "max_gain": self.max_gain,
        }


def magnitude_map(
    controller: DesignedController | SystemLike, omega: ArrayLike | None = None
) -> MagnitudeMap:
    """``max_w |K_ij(i w)|`` for every entry of a controller, shape (2k, k).

    ``omega`` defaults to 600 log-spaced points over 0.01-100 rad/s.  With a
    2 degree deck pitch, an entry of ``g`` means up to ``2 g`` degrees of flap
    (paper section 5: at most 15 degrees below 80 m/s).
    """
    system = _controller_system(controller)
    w = _omega(np.geomspace(1e-2, 1e2, 600) if omega is None else omega)
    h = np.abs(_response(system, w))
    peak = np.argmax(h, axis=0)
    return MagnitudeMap(
        outputs=list(system.output_labels),
        inputs=list(system.input_labels),
        magnitude=h.max(axis=0).tolist(),
        peak_omega=w[peak].tolist(),
        omega_range=(float(w.min()), float(w.max())),
    )


# --------------------------------------------------------------------------
# Layout study (paper Fig. 16c)
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class LayoutRow:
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
class LayoutResult:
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
    design: str = "fe",
    gamma_factor: float | None = None,
    order: int | None = None,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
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
        Robustness target (> 1); default ``control.target_gamma``.
    design
        ``"fe"`` (default) or ``"diagonal"``.
    gamma_factor, order
        As in `robust_sweep`; with ``order`` the reduced controller's index
        is the one judged.
    progress, cancel
        ``progress(done, total, text)`` after every design; ``cancel`` is
        checked between designs.
    """
    if design not in ("fe", "diagonal"):
        raise InputError(
            Problem("control.design", f"a layout study needs 'fe' or 'diagonal', got {design!r}")
        )
    target = session.control.target_gamma if target_gamma is None else float(target_gamma)
    if not (math.isfinite(target) and target > 1):
        raise InputError(Problem("control.target_gamma", f"must be > 1, got {target:g}"))
    if not counts:
        raise InputError(Problem("flaps.count", "no flap counts given"))
    requests = [
        design_request(session, design=design, flaps=c, gamma_factor=gamma_factor, order=order)
        for c in counts
    ]
    values = resolve_speeds(session, speeds)
    total = len(counts) * len(values)
    _check_cancel(cancel)
    if progress:
        progress(0, total, "open-loop stability of the fe model")
    start = time.perf_counter()
    critical = open_loop_critical(session, "fe", max(values), cancel=cancel)
    rows: list[LayoutRow] = []
    notes: list[str] = []
    for n, request in enumerate(requests):
        step = _shifted(progress, n * len(values), total, f"{request.flaps.count} flaps: ")
        result = _sweep(session, request, values, None, None, step, cancel)
        gamma = result.effective_gamma
        limit, kind, note = limit_speed(values, gamma, target)
        n_main = _main_elements(session)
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
    return LayoutResult(
        design=design,
        target_gamma=target,
        factor=requests[0].factor,
        order=requests[0].order,
        speeds=values,
        rows=rows,
        open_loop=critical,
        notes=notes,
        timings={"total_s": round(time.perf_counter() - start, 4)},
    )


def _shifted(progress: Progress | None, offset: int, total: int, prefix: str) -> Progress | None:
    """A progress callback for one part of a longer run: counts shifted by ``offset``."""
    if progress is None:
        return None

    def report(done: int, _total: int, text: str) -> None:
        progress(offset + done, total, prefix + text)

    return report


def _main_elements(session: Session) -> int:
    from core.structure import build_mesh

    return len(build_mesh(session.bridge).main_elements())


__all__ = [
    "DESIGNS",
    "FEEDBACK",
    "Compensator",
    "CompensatorResult",
    "DesignRequest",
    "DesignedController",
    "FrequencyResponse",
    "LayoutResult",
    "LayoutRow",
    "MagnitudeMap",
    "OpenLoopCritical",
    "RobustResult",
    "compensator_sweep",
    "controller_frequency_response",
    "default_pairs",
    "design_controller",
    "design_request",
    "layout_study",
    "limit_speed",
    "magnitude_map",
    "open_loop_critical",
    "resolve_compensator",
    "resolve_speeds",
    "robust_sweep",
]
