"""The aeroelastic basis of a deck-line modal model (issue 16's import, its numerical core).

`basis_from_modal` turns a `core.structure.modal_file.ModalModel` (a bridge's
modes from any finite-element program, ``docs/modal-format.md``) into the
`core.aero.aeroelastic.Basis` every thin-aerofoil analysis takes: the deck
modes (every kind but ``"lateral"``, which carries no load), mass-normalised,
``M = I``, ``K = diag(omega^2)``, ``C = diag(2 zeta omega)`` and the load Gram
matrices integrated element by element exactly as the built-in model's
(`core.aero.aeroelastic.bridge_dofs`): Hermitian cubics for the heave (``v``
and its slope ``v'`` at each node), linear elements for the twist.

Without slopes in the file they are estimated by a cubic spline of the heave
through the nodes of each span (not-a-knot ends): reading the built-in Great
Belt back from its nodal heave alone this way gives its critical speeds to
1e-4 m/s, where linear heave between the nodes is 0.06 m/s off (research of
this issue; ``docs/modal-format.md``).

The integration is the built-in model's own: the file's deck becomes a
`core.structure.StructuralModel` with the built-in DOF numbering
(`core.structure.deck.deck_structure`), so ``basis.extra["dofs"]`` and
``basis.shapes`` are what the flap loads, the buffeting's nodal loads and the
simulation's deck read for the built-in model.  A session selects a file with
``bridge.model = "modal"``; `core.aero.modal_basis` then builds this basis.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from core.aero.basis import Basis, bridge_dofs
from core.errors import InputError, Problem
from core.structure.deck import deck_structure
from core.structure.modal_file import ModalMode, ModalModel, deck_modes


def spline_slopes(model: ModalModel, heave: NDArray[np.float64]) -> NDArray[np.float64]:
    """``dv/dx`` at the nodes of one heave shape (n_nodes,): a not-a-knot cubic spline
    through the nodes of each span (a tower may break the slope)."""
    slope = np.zeros_like(heave)
    x = model.x
    for a, b in model.span_bounds:
        inside = np.flatnonzero((x >= a - 1e-9) & (x <= b + 1e-9))
        if inside.size >= 4:
            slope[inside] = CubicSpline(x[inside], heave[inside])(x[inside], 1)
        elif inside.size >= 2:
            slope[inside] = np.gradient(heave[inside], x[inside])
    return slope


def select_modes(model: ModalModel, modes_per_kind: int | None) -> list[ModalMode]:
    """The deck modes used (`deck_modes`): the lowest `modes_per_kind` of each kind
    (``analysis.aero_modes``, as for the built-in model), all of them for None."""
    modes = sorted(deck_modes(model), key=lambda m: m.frequency_hz)
    if modes_per_kind is None:
        return modes
    taken: dict[str, int] = {}
    out = []
    for mode in modes:
        if taken.get(mode.kind, 0) < modes_per_kind:
            taken[mode.kind] = taken.get(mode.kind, 0) + 1
            out.append(mode)
    return out


def basis_from_modal(
    model: ModalModel,
    damping_ratio: float | None = None,
    modes_per_kind: int | None = None,
    mass: float | None = None,
    inertia: float | None = None,
) -> Basis:
    """The aeroelastic basis of the deck modes of ``model`` (module docstring).

    Parameters
    ----------
    model
        A checked modal model (`core.structure.modal_file.read_modal_file`).
    damping_ratio
        The ratio of the modes whose file gives none (the session's); required
        when one does not.
    modes_per_kind
        The lowest modes of each kind to keep (`select_modes`); None keeps all.
    mass, inertia
        The deck's mass (kg/m) and inertia (kg m^2/m) per length for its
        consistent mass (`core.structure.deck.deck_structure`), read by the
        initial twist of a simulation; default the file's, else 1 and 1 (the
        load matrices do not depend on them).

    Raises
    ------
    InputError
        No deck mode, or a mode without damping and no ``damping_ratio``.
    """
    modes = select_modes(model, modes_per_kind)
    if not modes:
        raise InputError(Problem("modes", "no vertical, torsional or coupled mode"))
    zeta = []
    for i, mode in enumerate(modes):
        value = mode.damping_ratio if mode.damping_ratio is not None else damping_ratio
        if value is None:
            raise InputError(Problem(f"modes[{i}].damping_ratio", "give it, or the session's"))
        zeta.append(value)
    omega = 2 * np.pi * np.array([m.frequency_hz for m in modes])
    structure = deck_structure(
        model,
        mass if mass is not None else (model.mass_per_length or 1.0),
        inertia if inertia is not None else (model.inertia_per_length or 1.0),
    )
    dofs = bridge_dofs(structure)
    # rows v, v', theta of every node (the structure's free-DOF order)
    shapes = np.zeros((dofs.index.size, len(modes)))
    for j, mode in enumerate(modes):
        scale = 1.0 if model.normalisation == "mass" else 1.0 / np.sqrt(mode.modal_mass)
        slope = mode.slope if mode.slope is not None else spline_slopes(model, mode.vertical)
        shapes[0::3, j] = mode.vertical * scale
        shapes[1::3, j] = slope * scale
        shapes[2::3, j] = mode.torsion * scale
    gram = {p: shapes.T @ (g @ shapes) for p, g in dofs.gram.items()}
    notes = []
    if any(m.slope is None for m in modes):
        notes.append("heave slopes estimated by a cubic spline per span (the file gives none)")
    return Basis(
        M=np.eye(len(modes)),
        C=np.diag(2 * np.asarray(zeta) * omega),
        K=np.diag(omega**2),
        gram=gram,
        labels=[m.label for m in modes],
        kind="modal",
        shapes=shapes,
        extra={
            "dofs": dofs,
            "modal": model,
            "omega": omega,
            "zeta": np.asarray(zeta),
            "notes": notes,
        },
    )


__all__ = ["basis_from_modal", "select_modes", "spline_slopes"]
