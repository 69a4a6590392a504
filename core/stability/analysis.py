"""Stability analysis: eigenvalues along a wind-speed sweep and the critical speeds.

`run_stability` builds the aeroelastic model of the 2-DOF section or of the
bridge in its lowest vertical and torsional modes (`core.aero`), sweeps the
wind speed (`core.stability.tracking`) and returns a `StabilityResult`: the
critical speeds (m/s) with their frequency (Hz), the zero-wind mode that
dominates the crossing, the p-k check with the exact ``C(k)``
(`core.stability.pk`), the complex mode shape along the span and, for the
bridge, the modal-truncation check; and the tracked branches (frequency in
Hz and damping ratio against speed) for the plots.  The method is in
``docs/method-stability.md``.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from core.aero import (
    ThinAerofoil,
    aero_model,
    complex_shape,
    modal_basis,
    resolve_section,
    section_basis,
    state_matrix,
    truncation_check,
)
from core.progress import Phases, Progress, check_cancel
from core.result import SESSION_HINT, Result, check_type, flat_row, named
from core.session import Session, Spec, check_field, key_spec, speed_list
from core.stability.pk import pk_flutter, static_divergence
from core.stability.tracking import REAL_TOL, dominant_mode, nearest_branch, sweep
from core.structure import deck_line

#: Measured CPU cost (s) of the steps of a stability analysis, one BLAS thread,
#: Great Belt session: one speed of the sweep (eigenvalues and tracking: 13 ms
#: for the 144-state bridge model, 6.6 ms at 96 states, 2.2 ms at 48, 1.2 ms
#: for the 12-state section: `speed_cost`), the bridge model's set-up
#: (assembly and modes: 0.08 s), and the cross-check of one crossing (p-k
#: 0.055 s on the bridge, 0.02 s on the section; the bridge's modal-truncation
#: check 0.135 s).  They size the phases of the progress bar.
SPEED_COST_144 = 11.8e-3
SPEED_COST_MIN = 1.2e-3
SETUP_COST = {"section": 0.0, "modal": 0.08}
PK_COST = {"section": 0.02, "modal": 0.055}
TRUNCATION_COST = 0.135

#: Crossings the cross-check phase is sized for before the sweep finds them.
EXPECTED_CROSSINGS = 2

#: The ``model`` argument of `run_stability`: the choices of ``analysis.model``.
_MODEL = key_spec("analysis.model")


def speed_cost(states: int) -> float:
    """Estimated CPU cost (s) of one speed of the sweep of a model with `states` states."""
    return SPEED_COST_MIN + SPEED_COST_144 * (states / 144) ** 2


def sweep_cost(kind: str, states: int, speeds: int) -> float:
    """Estimated CPU cost (s) of `run_stability` without cross-checks.

    `kind` is the basis kind (``"section"`` or ``"modal"``), `states` the
    model's state count and `speeds` the number of speeds swept.
    """
    return SETUP_COST[kind] + speeds * speed_cost(states)


@dataclass(frozen=True)
class CriticalSpeed(Result):
    """One critical speed: where a complex pair (flutter) or a real eigenvalue
    (divergence) crosses into the right half plane; ``eigenvalue`` in 1/s as
    ``(real, imag)``."""

    kind: str  # "flutter" | "divergence"
    speed: float  # m/s
    frequency_hz: float
    branch: str  # the torsional zero-wind mode with most strain energy in the crossing mode
    eigenvalue: tuple[float, float]
    tracked_branch: str = ""  # the branch that reaches it by eigenvalue continuity
    pk_speed: float | None = None  # the exact-C(k) cross-check
    pk_frequency_hz: float | None = None
    shape: dict[str, list[float]] | None = None  # complex mode shape along the span
    truncation: dict[str, float] | None = None

    def words(self) -> str:
        return f"{self.kind} {self.speed:.1f} m/s"


@dataclass(frozen=True)
class StabilityResult(Result):
    """Stability along a wind-speed sweep (`flaptui stability`)."""

    model: str
    aero: dict[str, Any]
    states: int
    speeds: list[float]
    critical: list[CriticalSpeed]
    branches: list[dict[str, Any]]
    lag_eigenvalues: dict[str, Any]
    section: dict[str, Any] | None = None
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "model": self.model,
            "aero": self.aero,
            "states": self.states,
            "speeds": self.speeds,
            "critical": [c.__dict__ | {"eigenvalue": list(c.eigenvalue)} for c in self.critical],
            "branches": self.branches,
            "lag_eigenvalues": self.lag_eigenvalues,
            "section": self.section,
            "notes": self.notes,
        }

    def first(self, kind: str) -> CriticalSpeed | None:
        return next((c for c in self.critical if c.kind == kind), None)

    def summary(self) -> dict[str, Any]:
        """The ``repr``: model, states, speeds and the critical speeds in words."""
        return {
            "model": self.model,
            "states": self.states,
            "speeds": self.speeds,
            "critical": [c.words() for c in self.critical],
            "branches": self.branches,
            "notes": self.notes,
        }

    def tables(self) -> dict[str, list[dict[str, Any]]]:
        """``critical``: one row per critical speed; ``branches``: one row per branch
        and speed (``label, speed, frequency_hz, damping_ratio, real, imag``)."""
        columns = ("frequency_hz", "damping_ratio", "real", "imag")
        return {
            "critical": [flat_row(c) for c in self.to_dict()["critical"]],
            "branches": [
                {"label": b["label"], "speed": u} | {k: b[k][i] for k in columns}
                for b in self.branches
                for i, u in enumerate(b["speeds"])
            ],
        }


def run_stability(
    session: Session,
    *,
    model: str | None = None,
    theory: str | None = None,
    speeds: list[float] | None = None,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
    cross_check: bool = True,
) -> StabilityResult:
    """Eigenvalues along a wind-speed sweep and the critical speeds.

    Parameters
    ----------
    session
        Validated session.
    model
        ``"section"`` (2-DOF) or ``"fe"`` (the bridge in its lowest
        ``analysis.aero_modes`` vertical and torsional modes); default
        ``analysis.model``.
    theory
        ``"thin-aerofoil"`` or ``"flutter-derivatives"``; default ``aero.theory``.
    speeds
        Wind speeds (m/s): a list or array, or ``"start:stop:step"``; default
        ``analysis.speeds``.  Swept in ascending order.
    cross_check
        Also solve each critical speed by p-k with the exact ``C(k)`` (thin
        aerofoil) and, for the bridge, check the modal truncation against the
        full-order model.
    progress
        ``progress(done, total, text)`` after the set-up, each speed and each
        cross-check; ``total`` in estimated CPU milliseconds (the cross-check
        phase is sized for `EXPECTED_CROSSINGS` and shared by those found).
    cancel
        Checked at every eigen-solve of the sweep and its refinements and
        before each cross-check (`core.errors.Cancelled`).

    Raises
    ------
    InputError
        Naming the argument: ``session`` not a `Session`; ``model``, ``theory``,
        ``speeds`` (checked as ``analysis.speeds``) or ``cross_check`` of the
        wrong type or value.
    """
    check_type("session", session, Session, SESSION_HINT)
    model = session.analysis.model if model is None else check_field("model", _MODEL, model)
    theory = None if theory is None else check_field("theory", key_spec("aero.theory"), theory)
    with named("speeds", "analysis.speeds"):
        given = session.analysis.speeds.values() if speeds is None else speeds
        speeds = speed_list("analysis.speeds", given, name="speeds")
    cross_check = check_field("cross_check", Spec(kind="bool"), cross_check)
    check_cancel(cancel)
    aero = aero_model(session, theory)
    section_info = None
    if model == "section":
        props = resolve_section(session)
        basis = section_basis(props)
        omega = 2 * np.pi * np.array([props.f_heave, props.f_pitch])
        section_info = props.__dict__ | {"derived": list(props.derived)}
        half_chord = props.half_chord
        aero = aero_model(session, theory, half_chord=half_chord)
    else:
        basis = modal_basis(session, session.analysis.aero_modes)
        omega = basis.extra["omega"]
        half_chord = deck_line(session).half_chord
    notes = list(basis.extra.get("notes", ()))
    from_file = session.bridge.model == "modal"
    if from_file and model != "section":
        notes.append(
            f"modes from the modal file {session.bridge.modal_file} ({basis.size} deck modes); "
            "the modal truncation is not checked: the file has no full-order model"
        )
    check_cancel(cancel)

    def state(U: float) -> np.ndarray:
        return state_matrix(basis, aero, U)

    thin = isinstance(aero, ThinAerofoil)
    states = state(speeds[0]).shape[0]
    phases = _phases(progress, basis.kind, states, len(speeds), cross_check, thin)
    phases.report("setup", 1, 1, f"{model} model built")
    spectra, branches, crossings = sweep(
        state,
        basis.size,
        speeds,
        basis.labels,
        omega,
        tol=session.analysis.refine_tol,
        progress=phases.part("sweep"),
        cancel=cancel,
    )
    critical = []
    stiffness = np.diag(np.asarray(basis.K))  # strain-energy weights of the coordinates
    torsional = "torsion" if basis.kind == "modal" else "pitch"
    divergence_pk = (
        static_divergence(basis, half_chord=half_chord, rho=session.aero.rho)
        if cross_check and thin
        else []
    )
    for n, crossing in enumerate(crossings):
        check_cancel(cancel)
        if cross_check:
            text = f"cross-check of the {crossing.kind} at {crossing.speed:.1f} m/s"
            phases.report("checks", n, len(crossings), text)
        pk_speed = pk_freq = None
        if cross_check and thin and crossing.kind == "flutter":
            pk_speed, pk_freq = pk_flutter(
                basis,
                crossing.speed,
                abs(crossing.eigenvalue.imag),
                half_chord=half_chord,
                rho=session.aero.rho,
            )
        elif divergence_pk:
            pk_speed = min(divergence_pk, key=lambda u: abs(u - crossing.speed))
            pk_freq = 0.0
        truncation = None
        if cross_check and basis.kind == "modal" and not from_file:
            check_cancel(cancel)
            truncation = truncation_check(session, basis, aero, crossing, state)
        critical.append(
            CriticalSpeed(
                kind=crossing.kind,
                speed=round(float(crossing.speed), 4),
                frequency_hz=float(crossing.frequency_hz),
                branch=dominant_mode(crossing, basis.labels, np.sqrt(stiffness), among=torsional),
                tracked_branch=nearest_branch(branches, crossing),
                eigenvalue=(float(crossing.eigenvalue.real), float(crossing.eigenvalue.imag)),
                pk_speed=pk_speed,
                pk_frequency_hz=pk_freq,
                shape=complex_shape(basis, crossing.vector, half_chord),
                truncation=truncation,
            )
        )
    phases.finish(f"{len(critical)} critical speed(s) found")
    real_tol = REAL_TOL
    lag_max = max(
        float(np.max(s.values.real[np.abs(s.values.imag) <= real_tol], initial=-np.inf))
        for s in spectra
    )
    return StabilityResult(
        model=model,
        aero=aero.describe(),
        states=len(spectra[0].values),
        speeds=[float(u) for u in speeds],
        critical=critical,
        branches=[
            {
                "label": b.label,
                "speeds": [float(u) for u in b.speeds],
                "frequency_hz": b.frequency_hz(),
                "damping_ratio": b.damping_ratio(),
                "real": [v.real for v in b.values],
                "imag": [v.imag for v in b.values],
            }
            for b in branches
        ],
        lag_eigenvalues={
            "per_speed": int(len(spectra[0].values) - 2 * len(branches)),
            "note": "aerodynamic lag and real eigenvalues, apart from the structural branches",
            "max_real_part_of_real_eigenvalues": lag_max,
        },
        section=section_info,
        notes=notes,
    )


def _phases(
    progress: Progress | None,
    kind: str,
    states: int,
    speeds: int,
    cross_check: bool,
    thin: bool,
) -> Phases:
    """The phases of a stability analysis, sized by their measured costs (`speed_cost`)."""
    check = 0.0
    if cross_check:
        check = (PK_COST[kind] if thin else 0.0) + (TRUNCATION_COST if kind == "modal" else 0.0)
    return Phases(
        progress,
        [
            ("setup", SETUP_COST[kind]),
            ("sweep", speeds * speed_cost(states)),
            ("checks", EXPECTED_CROSSINGS * check),
        ],
    )
