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
from core.progress import Progress, check_cancel
from core.session import Session
from core.stability.pk import pk_flutter, static_divergence
from core.stability.tracking import REAL_TOL, dominant_mode, nearest_branch, sweep


@dataclass(frozen=True)
class CriticalSpeed:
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
class StabilityResult:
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
        Wind speeds (m/s); default ``analysis.speeds``.
    cross_check
        Also solve each critical speed by p-k with the exact ``C(k)`` (thin
        aerofoil) and, for the bridge, check the modal truncation against the
        full-order model.
    """
    model = model or session.analysis.model
    speeds = speeds or session.analysis.speeds.values()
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
        half_chord = session.bridge.girder.half_chord
    check_cancel(cancel)

    def state(U: float) -> np.ndarray:
        return state_matrix(basis, aero, U)

    spectra, branches, crossings = sweep(
        state,
        basis.size,
        speeds,
        basis.labels,
        omega,
        tol=session.analysis.refine_tol,
        progress=progress,
        cancel=cancel,
    )
    critical = []
    stiffness = np.diag(np.asarray(basis.K))  # strain-energy weights of the coordinates
    torsional = "torsion" if basis.kind == "modal" else "pitch"
    thin = isinstance(aero, ThinAerofoil)
    divergence_pk = (
        static_divergence(basis, half_chord=half_chord, rho=session.aero.rho)
        if cross_check and thin
        else []
    )
    for crossing in crossings:
        check_cancel(cancel)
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
        if cross_check and basis.kind == "modal":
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
    )
