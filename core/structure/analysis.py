"""Modal analysis of the bridge: the result the modes view and `flaptui modes` show."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from core.progress import Phases, Progress, check_cancel
from core.result import SESSION_HINT, Result, check_type
from core.session import Session, check_field, key_spec
from core.structure.assembly import assemble
from core.structure.deck import modal_mesh, session_modal_model
from core.structure.modes import (
    block_cost,
    displacement_field,
    natural_modes,
    rayleigh_damping,
)

#: Measured CPU cost (s) per mode of the symmetry test and the result's shape
#: (0.9 s for 1200 modes of a 3224-DOF model, one BLAS thread): sizes the last
#: phase of the progress next to the eigenproblems' (`block_cost`).
SHAPE_COST = 7.5e-4


@dataclass(frozen=True)
class ModeInfo(Result):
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
class ModesResult(Result):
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
    #: Where the modes come from: ``""`` for the built-in model, else the modal file.
    source: str = ""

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
            "source": self.source,
        }


def unit_shape(shape: np.ndarray) -> np.ndarray:
    """`shape` scaled to a largest magnitude of 1, that largest excursion positive
    (so plots and JSON are reproducible)."""
    peak = np.max(np.abs(shape))
    shape = shape / (peak if peak > 0 else 1.0)
    return -shape if shape[np.argmax(np.abs(shape))] < 0 else shape


def run_modes(
    session: Session,
    count: int | None = None,
    *,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> ModesResult:
    """Assemble the structure and compute its lowest natural modes.

    Parameters
    ----------
    session
        A validated session; its ``bridge`` block is used.
    count
        Number of modes; default ``analysis.mode_count``.
    progress
        ``progress(done, total, text)`` after the assembly and after each kind
        of mode; the phases are sized by the assembly's measured time and the
        eigenproblems' estimated cost (`core.structure.modes.block_cost`).
    cancel
        Checked after the assembly, before each kind of mode and at each
        Lanczos step of a large one.
    """
    check_type("session", session, Session, SESSION_HINT)
    spec = key_spec("analysis.mode_count")
    count = session.analysis.mode_count if count is None else check_field("count", spec, count)
    check_cancel(cancel)
    if session.bridge.model == "modal":
        return _file_modes(session, count)
    clock = time.process_time()
    model = assemble(session.bridge)
    assembly_s = time.process_time() - clock
    check_cancel(cancel)
    kinds = model.dof_kind()
    eigen_s = sum(block_cost(int(np.sum(kinds == kind))) for kind in set(kinds))
    shapes_s = SHAPE_COST * count * len(set(kinds))
    phases = Phases(progress, [("assembly", assembly_s), ("modes", eigen_s), ("shapes", shapes_s)])
    phases.report("assembly", 1, 1, f"assembled {model.n_dof} DOFs")
    modes = natural_modes(model, count, progress=phases.part("modes"), cancel=cancel)
    damping = rayleigh_damping(modes, session.bridge.damping_ratio)
    infos = []
    for i, omega in enumerate(modes.omega):
        check_cancel(cancel)
        shape = unit_shape(displacement_field(model, modes.shapes[:, i], modes.kinds[i]))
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
        if i % 64 == 63:
            phases.report("shapes", i + 1, len(modes.omega), f"shape of mode {i + 1}")
    phases.finish(f"{len(infos)} modes")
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


def _file_modes(session: Session, count: int) -> ModesResult:
    """The modes of a modal bridge's file (`core.structure.deck`), as `run_modes` shows them.

    The lowest `count` of each kind; each mode's ``shape`` is its own
    component (vertical, torsion or lateral; a coupled mode's larger of the
    heave over the half chord and the twist), scaled to a largest magnitude of
    1.  There is no cable or Rayleigh damping to report: the damping is the
    file's per mode, else ``bridge.damping_ratio``.
    """
    model = session_modal_model(session)
    taken: dict[str, int] = {}
    infos = []
    for mode in sorted(model.modes, key=lambda m: m.frequency_hz):
        if taken.get(mode.kind, 0) >= count:
            continue
        taken[mode.kind] = taken.get(mode.kind, 0) + 1
        shape = unit_shape(_own_component(mode, model.half_chord))
        infos.append(
            ModeInfo(
                index=len(infos) + 1,
                frequency_hz=float(mode.frequency_hz),
                period_s=float(1.0 / mode.frequency_hz),
                kind=mode.kind,
                symmetry=mode.symmetry or "not stated",
                label=mode.label,
                shape=[round(float(v), 6) for v in shape],
            )
        )
    given = [m.damping_ratio for m in model.modes if m.damping_ratio is not None]
    damping = (
        "damping ratios from the file"
        if len(given) == len(model.modes)
        else f"damping ratio {session.bridge.damping_ratio:.2%} where the file gives none"
    )
    mesh = modal_mesh(model)
    return ModesResult(
        dof=0,
        modes=infos,
        nodes_x=[float(x) for x in mesh.x],
        span_bounds=mesh.span_bounds,
        rayleigh={},
        cable={},
        elements=mesh.n_elements,
        notes=[*model.warnings, damping],
        source=f"{session.bridge.modal_file}" + (f" ({model.source})" if model.source else ""),
    )


def _own_component(mode, half_chord: float) -> np.ndarray:
    if mode.kind == "vertical":
        return np.asarray(mode.vertical, dtype=float)
    if mode.kind == "torsional":
        return np.asarray(mode.torsion, dtype=float)
    if mode.kind == "lateral":
        lateral = mode.lateral if mode.lateral is not None else np.zeros_like(mode.vertical)
        return np.asarray(lateral, dtype=float)
    heave = np.asarray(mode.vertical, dtype=float) / half_chord
    twist = np.asarray(mode.torsion, dtype=float)
    return heave if np.max(np.abs(heave)) >= np.max(np.abs(twist)) else twist
