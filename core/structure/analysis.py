"""Modal analysis of the bridge: the result the modes view and `flaptui modes` show."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from core.session import Session
from core.structure.assembly import assemble
from core.structure.modes import displacement_field, natural_modes, rayleigh_damping


@dataclass(frozen=True)
class ModeInfo:
    """One natural mode: 1-based ``index``, frequency (Hz), period (s), kind,
    symmetry, label (e.g. ``"T1 symmetric torsion"``) and nodal ``shape``."""

    index: int
    frequency_hz: float
    period_s: float
    kind: str
    symmetry: str
    label: str
    shape: list[float]


@dataclass(frozen=True)
class ModesResult:
    """Natural modes of a bridge (`flaptui modes`).

    ``nodes_x`` are node positions (m); each mode's ``shape`` holds the nodal
    values of its own displacement (vertical, torsional or lateral girder
    motion), scaled to a largest magnitude of 1.
    """

    dof: int
    modes: list[ModeInfo]
    nodes_x: list[float]
    span_bounds: list[tuple[float, float]]
    rayleigh: dict[str, float]
    cable: dict[str, Any]
    elements: int = 0
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "dof": self.dof,
            "elements": self.elements,
            "modes": [m.__dict__ for m in self.modes],
            "nodes_x": self.nodes_x,
            "span_bounds": [list(b) for b in self.span_bounds],
            "rayleigh": self.rayleigh,
            "cable": self.cable,
            "notes": self.notes,
        }


def run_modes(session: Session, count: int | None = None) -> ModesResult:
    """Assemble the structure and compute its lowest natural modes.

    Parameters
    ----------
    session
        A validated session; its ``bridge`` block is used.
    count
        Number of modes; default ``analysis.mode_count``.
    """
    count = count or session.analysis.mode_count
    model = assemble(session.bridge)
    modes = natural_modes(model, count)
    damping = rayleigh_damping(modes, session.bridge.damping_ratio)
    infos = []
    for i, omega in enumerate(modes.omega):
        shape = displacement_field(model, modes.shapes[:, i], modes.kinds[i])
        peak = np.max(np.abs(shape))
        shape = shape / (peak if peak > 0 else 1.0)
        # sign: largest excursion positive, so plots and JSON are reproducible
        if shape[np.argmax(np.abs(shape))] < 0:
            shape = -shape
        infos.append(
            ModeInfo(
                index=i + 1,
                frequency_hz=float(omega / (2 * np.pi)),
                period_s=float(2 * np.pi / omega),
                kind=modes.kinds[i],
                symmetry=modes.symmetry[i],
                label=modes.labels[i],
                shape=[round(float(v), 6) for v in shape],
            )
        )
    cable = model.cable
    bridge = session.bridge
    cable_info = {
        "horizontal_tension_N": cable.tension,
        "tension_from_dead_load": cable.tension_from_dead_load,
        "curvature_per_m": cable.curvature,
        "virtual_lengths_m": cable.virtual_lengths,
        "stretch": bridge.cables.stretch,
        "irvine_lambda2": [
            cable.irvine_lambda2(i, length, bridge.cables.E, bridge.cables.area)
            for i, length in enumerate(bridge.spans)
        ],
    }
    return ModesResult(
        dof=model.n_dof,
        modes=infos,
        nodes_x=[float(x) for x in model.mesh.x],
        span_bounds=model.mesh.span_bounds,
        rayleigh={
            "alpha_per_s": damping.alpha,
            "beta_s": damping.beta,
            "ratio": damping.ratio,
            "fitted_on_hz": [damping.omega1 / (2 * np.pi), damping.omega2 / (2 * np.pi)],
        },
        cable=cable_info,
        elements=model.mesh.n_elements,
    )
