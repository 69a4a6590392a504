"""The robust flap controller designed at one wind speed (paper section 5).

Every controller here follows the **positive feedback** convention ``u = K y``
(``docs/conventions.md``, "Feedback convention"): the flap angles
``u = [beta_t1, beta_l1, ..., beta_tk, beta_lk]`` (rad) are ``K`` applied to
the deck pitches ``y = [alpha_1 .. alpha_k]`` (rad), and the robustness index
is (paper eq. 54)::

    gamma = || [K; I] (I - P K)^-1 [P  I] ||_inf  >= 1.

The reported ``gamma`` is always the **achieved** index of the controller on
the plant it is closed around (`core.control.robustness.robustness_index`);
the level the synthesis was asked for, ``gamma_design = gamma_factor *
gamma_min`` of the synthesis plant, is reported next to it.  ``None`` means
"no stabilising controller" (synthesis failed, or the loop is unstable), never
NaN.

Designs (`core.control.request.DESIGNS`):

``"section"``
    Glover-McFarlane (`core.control.coprime.ncfsyn`) on the 2-DOF section
    plant; the index is measured on that section plant.
``"diagonal"``
    The section controller of that speed applied to every flapped element of
    the bridge, ``K = diag(K_s, ..., K_s)`` mapping ``alpha_i`` to
    ``[beta_ti, beta_li]``; the index and ``gamma_min`` are the bridge
    plant's.
``"fe"``
    ``ncfsyn`` directly on the bridge plant (all flapped elements at once).

With ``order`` the controller is reduced by balanced truncation
(`core.control.reduction.balanced_truncation`; for ``"diagonal"`` the
per-element section compensator is reduced) and ``gamma_reduced`` is the achieved index of
the reduced controller on the same plant.

Method notes and measured numbers: ``docs/method-robust.md``.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import control as ct
import scipy.linalg as sla
from numpy.typing import NDArray

from core.control.controller_file import (
    EXPORT_KINDS,
    EXPORT_SUFFIXES,
    controller_arrays,
    export_name,
)
from core.control.coprime import Synthesis, gamma_min, ncf_synthesis
from core.control.indices import (
    central_synthesis,
    index_of,
    open_loop_index,
    plant_index,
)
from core.control.reduction import ReductionReport, balanced_truncation
from core.control.request import DesignRequest, design_request
from core.control.systems import SystemData, SystemLike, as_abcd
from core.errors import InputError, NumericalError, Problem
from core.jsonsafe import finite_or_none as _finite
from core.plant import Plant, build_plant, check_speed
from core.plant.statespace import write_state_space
from core.progress import check_cancel
from core.result import SESSION_HINT, Result, check_type
from core.session import Session

#: Text stored with every exported controller.
FEEDBACK = "positive: u = K y"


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


@dataclass(frozen=True, eq=False)
class DesignedController(Result):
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
    gamma_design : float or None
        The synthesis level ``factor * gamma_min`` of the synthesis plant (a
        guaranteed bound there; for ``"diagonal"`` it is the section's);
        ``None`` for a controller from a file (nothing was synthesised).
    gamma_min : float or None
        Optimal index of ``plant`` (``None`` if its Riccati equations fail).
    synthesis_gamma_min : float or None
        Optimal index of the plant the controller was synthesised on (the
        section for ``"section"`` and ``"diagonal"``); ``None`` for a
        controller from a file.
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
    controller_file : str or None
        The file the controller was read from instead of being designed
        (`core.control.controller_file.GivenController`), else ``None``.
    central : Synthesis or None
        The synthesis (with X and Z) when ``controller`` is the central
        controller of ``plant`` itself, for `achieved_index`; not pickled.
    """

    speed: float
    design: str
    plant: Plant
    controller: ct.StateSpace
    gamma: float | None
    gamma_design: float | None
    gamma_min: float | None
    synthesis_gamma_min: float | None
    factor: float
    reduced: ct.StateSpace | None = None
    gamma_reduced: float | None = None
    reduction: ReductionReport | None = None
    requested_order: int | None = None
    gamma_open_loop: float | None = None
    element_controller: ct.StateSpace | None = None
    notes: tuple[str, ...] = ()
    timings: dict[str, float] = field(default_factory=dict)
    controller_file: str | None = None
    central: Synthesis | None = field(default=None, repr=False, compare=False)

    @property
    def controller_order(self) -> int:
        """States of the full controller."""
        return int(self.controller.nstates)

    def __reduce__(self) -> tuple[Any, tuple[dict[str, Any]]]:
        """Pickled with its systems as `SystemData` (a design process sends it back)."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        values["central"] = None  # X and Z stay in the process that designed
        for key, value in values.items():
            if isinstance(value, ct.StateSpace):
                values[key] = SystemData.of(value)
        return _unpickle_design, (values,)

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
            "reduction": reduction_summary(self.reduction),
            "inputs": list(self.plant.output_names),
            "outputs": list(self.plant.input_names),
            "flapped_elements": [e.to_dict() for e in self.plant.flapped_elements],
            "notes": list(self.notes),
            "timings": {k: round(v, 4) for k, v in self.timings.items()},
            "controller_file": self.controller_file,
        }

    @staticmethod
    def export_name(kind: str, speed: float, suffix: str = ".npz") -> str:
        """The file `export` writes for ``kind`` (one of `EXPORT_KINDS`) at ``speed`` (m/s)."""
        return export_name(kind, speed, suffix)

    def export(self, folder: str | os.PathLike[str]) -> list[Path]:
        """Write ``plant_U{speed:g}``, ``controller_U{speed:g}`` (and
        ``controller_reduced_U{speed:g}`` with a reduction) into ``folder``,
        each as ``.npz`` and ``.mat`` (`core.control.controller_file`).

        The folder is created if needed; every file is written atomically
        (temporary file in the same folder, then ``os.replace``).  Controller
        files hold ``A, B, C, D``, ``input_names`` (the pitches),
        ``output_names`` (the flaps), ``state_names`` (in ``.mat`` also as
        MATLAB's ``InputName``, ``OutputName``, ``StateName``), ``speed``
        (m/s), ``design``, ``model``, ``feedback = "positive"`` with
        ``feedback_law = "u = K y"`` and the gamma values that exist
        (``gamma``, ``gamma_min``, ``gamma_design``, ``gamma_factor``).
        """
        target = Path(folder)
        if target.exists() and not target.is_dir():
            raise InputError(Problem("export_dir", f"{target} exists and is not a folder"))
        target.mkdir(parents=True, exist_ok=True)
        common = {
            "speed": self.speed,
            "design": self.design,
            "gamma_min": self.gamma_min,
            "gamma_factor": self.factor,
            "gamma_design": self.gamma_design,
            "source": self.controller_file,  # left out when None, as every missing value
        }
        files = {
            "plant": self.plant.arrays(),
            "controller": controller_arrays(
                self.controller, self.plant, common | {"gamma": self.gamma}
            ),
        }
        if self.reduced is not None:
            bound = None if self.reduction is None else self.reduction.error_bound
            extra = {"gamma": self.gamma_reduced, "reduction_error_bound": bound}
            reduced = controller_arrays(self.reduced, self.plant, common | extra)
            files["controller_reduced"] = reduced
        return [
            write_state_space(target / export_name(kind, self.speed, suffix), data)
            for kind, data in files.items()
            for suffix in EXPORT_SUFFIXES
        ]


def _unpickle_design(values: dict[str, Any]) -> DesignedController:
    systems = {k: v.system() for k, v in values.items() if isinstance(v, SystemData)}
    return DesignedController(**(values | systems))


def reduction_summary(report: ReductionReport | None) -> dict[str, Any] | None:
    """JSON-ready summary of a truncation: orders, error bound, largest Hankel SVs."""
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


def _synthesise(plant: Plant, factor: float, cancel: threading.Event | None = None) -> Synthesis:
    """``ncfsyn`` on a plant, with the speed in the error message."""
    try:
        return ncf_synthesis(plant.to_statespace(), factor, cancel=cancel)
    except NumericalError as exc:
        raise NumericalError(
            f"{plant.model} plant at {plant.speed:g} m/s: synthesis failed: {exc}"
        ) from exc


def achieved_index(
    designed: DesignedController, cancel: threading.Event | None = None
) -> float | None:
    """The full controller's achieved index on its plant (``None``: not stabilised),
    also for a design made with ``indices=False``: on n states when its synthesis is
    kept (`DesignedController.central`; `core.control.central`, the same number to
    about 1e-11, 5 times faster), else by `plant_index` on the loop's 2n states."""
    return index_of(designed.plant, designed.central, designed.controller, cancel)


def gamma_text(gamma: float | None) -> str:
    """An index for a progress line: ``"none (not stabilised)"`` or 3 digits."""
    return "none (not stabilised)" if gamma is None else f"{gamma:.3g}"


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
    if request.design == "fe" or request.controller is not None:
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


def _given(plant: Plant, request: DesignRequest, notes: list[str]) -> _Controllers:
    """The request's controller from a file, matched to ``plant`` (`GivenController.for_plant`)."""
    given = request.controller
    assert given is not None
    full, found = given.for_plant(plant)
    notes.append(
        f"controller from {given.name} ({given.feedback} feedback) instead of the "
        f"{request.design} design"
    )
    notes.extend(found)
    if request.order is not None:
        notes.append(f"control.order: not applied to the controller from {given.name}")
    return _Controllers(full, None, None, None)


def _plant_gamma_min(
    plant: Plant, notes: list[str], cancel: threading.Event | None = None
) -> float | None:
    try:
        return gamma_min(plant.to_statespace(), cancel=cancel)
    except NumericalError as exc:
        notes.append(f"{plant.speed:g} m/s: gamma_min of the {plant.model} plant failed: {exc}")
        return None


def design_at(
    session: Session,
    request: DesignRequest,
    speed: float,
    *,
    cancel: threading.Event | None = None,
    indices: bool = True,
) -> DesignedController:
    """The design of a validated request at one checked speed (m/s).

    ``indices=False`` skips the robustness indices on the plant (``gamma``,
    ``gamma_reduced``, ``gamma_min`` of the bridge and the open-loop index
    stay ``None``; most of a bridge design's cost): for callers that only
    need the controller and check the loop themselves (the buffeting
    analysis).

    With ``request.controller`` (a controller from a file) nothing is
    synthesised: the file's controller, matched to the plant of the
    request's design, is the design's (``gamma_design`` and
    ``synthesis_gamma_min`` ``None``, no reduction).

    As `design_controller` without the validation; raises `NumericalError`
    when the synthesis has no solution at this speed.  ``cancel`` is checked
    between the steps (plant, each Riccati equation, reduction, each index):
    the longest step without a check is one H-infinity norm (SLICOT AB13DD,
    0.5-1.1 s of CPU for the Great Belt bridge design).
    """
    notes: list[str] = []
    check_cancel(cancel)
    clock = time.perf_counter()
    plant, synthesis_plant = _plants(session, request, speed)
    timings = {"plant": time.perf_counter() - clock}

    clock = time.perf_counter()
    gamma_design: float | None
    synth_gmin: float | None
    synthesis: Synthesis | None = None
    if request.controller is None:
        synthesis = _synthesise(synthesis_plant, request.factor, cancel)
        gamma_design, synth_gmin = synthesis.gamma, synthesis.gamma_min
        timings["synthesis"] = time.perf_counter() - clock
        check_cancel(cancel)
        clock = time.perf_counter()
        made = _controllers(synthesis.controller, plant, request, notes)
        timings["reduction"] = time.perf_counter() - clock
    else:
        made, gamma_design, synth_gmin = _given(plant, request, notes), None, None
        timings["synthesis"] = time.perf_counter() - clock

    clock = time.perf_counter()
    gamma = gamma_reduced = open_loop = None
    g_min = synth_gmin if plant is synthesis_plant else None
    central = central_synthesis(synthesis, plant, synthesis_plant, request.design)
    if not indices:
        notes.append(f"{speed:g} m/s: robustness indices not computed")
    else:
        gamma = index_of(plant, central, made.full, cancel)
        if gamma is None:
            notes.append(
                f"{speed:g} m/s: the controller does not stabilise the {plant.model} plant"
            )
        if made.reduced is not None:
            gamma_reduced = plant_index(plant, made.reduced, cancel)
            if gamma_reduced is None:
                notes.append(f"{speed:g} m/s: the reduced controller does not stabilise the plant")
        if g_min is None:
            g_min = _plant_gamma_min(plant, notes, cancel)
        open_loop = open_loop_index(plant, cancel)
    timings["index"] = time.perf_counter() - clock
    return DesignedController(
        speed=float(speed),
        design=request.design,
        plant=plant,
        controller=made.full,
        gamma=gamma,
        gamma_design=_finite(gamma_design),
        gamma_min=_finite(g_min),
        synthesis_gamma_min=_finite(synth_gmin),
        factor=request.factor,
        reduced=made.reduced,
        gamma_reduced=gamma_reduced,
        reduction=made.report,
        requested_order=request.order,
        gamma_open_loop=open_loop,
        element_controller=made.element,
        notes=tuple(notes),
        timings=timings,
        controller_file=None if request.controller is None else request.controller.path,
        central=central,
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
    cancel: threading.Event | None = None,
) -> DesignedController:
    """Design the robust flap controller at one wind speed.

    Parameters
    ----------
    session
        Validated session (``aero.theory`` thin-aerofoil).
    speed
        Wind speed (m/s), > 0 (`core.plant.check_speed`: the error names
        ``speed``).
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
        ``control.order`` (an integer >= 1; no reduction when both are
        ``None``).
    cancel
        Checked between the steps of the design (`design_at`).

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
    check_type("session", session, Session, SESSION_HINT)
    request = design_request(
        session,
        design=design,
        flaps=flaps,
        coverage=coverage,
        gamma_factor=gamma_factor,
        order=order,
    )
    return design_at(session, request, check_speed(speed), cancel=cancel)


__all__ = [
    "EXPORT_KINDS",
    "FEEDBACK",
    "DesignedController",
    "design_at",
    "design_controller",
    "gamma_text",
    "open_loop_index",
    "plant_index",
    "reduction_summary",
]
