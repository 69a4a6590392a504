"""Generalised coordinates of the aeroelastic models: `Basis`, and the bridge's
vertical and torsional DOFs with their load Gram matrices (`bridge_dofs`).

Shared by the built-in model's modal basis (`core.aero.aeroelastic`) and a
modal file's (`core.aero.modal_basis_file`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from core.structure import (
    DOFS_PER_NODE,
    RV,
    StructuralModel,
    T,
    V,
    hermite_linear_mass,
    hermite_mass,
    linear_mass,
)

PAIRS = ("hh", "ha", "ah", "aa")


# --------------------------------------------------------------------------
# Bases: the section and the (modal or full-order) bridge
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Basis:
    """Generalised coordinates with their structural matrices and load map.

    Attributes
    ----------
    M, C, K : ndarray or sparse, shape (n, n)
        Structural mass, damping and stiffness of the coordinates.
    gram : dict
        ``G_hh, G_ha, G_ah, G_aa`` projected on the coordinates (n, n).
    labels : list of str
        Name of each coordinate (``"h"``, ``"alpha"`` or the mode labels).
    """

    M: np.ndarray | sp.spmatrix
    C: np.ndarray | sp.spmatrix
    K: np.ndarray | sp.spmatrix
    gram: dict[str, np.ndarray | sp.spmatrix]
    labels: list[str]
    kind: str  # "section" | "modal" | "full"
    shapes: np.ndarray | None = None  # (n_free_vt, n) modal shapes for modal bases
    extra: dict = field(default_factory=dict)

    @property
    def size(self) -> int:
        return self.M.shape[0]

    def project(self, X: np.ndarray) -> np.ndarray | sp.spmatrix:
        """Generalised matrix of the local 2x2 load coefficients ``X``."""
        return (
            X[0, 0] * self.gram["hh"]
            + X[0, 1] * self.gram["ha"]
            + X[1, 0] * self.gram["ah"]
            + X[1, 1] * self.gram["aa"]
        )


@dataclass(frozen=True)
class BridgeDofs:
    """The vertical and torsional DOFs of a structure (lateral ones carry no load)."""

    model: StructuralModel
    index: np.ndarray  # free-DOF indices of v, v', theta
    M: sp.csr_matrix
    K: sp.csr_matrix
    gram: dict[str, sp.csr_matrix]


def bridge_dofs(model: StructuralModel) -> BridgeDofs:
    """Vertical/torsional sub-matrices and the load Gram matrices on them."""
    local = model.free % DOFS_PER_NODE
    index = np.flatnonzero(np.isin(local, (V, RV, T)))
    position = {int(g): i for i, g in enumerate(model.free[index])}
    n = len(index)
    blocks = {p: ([], [], []) for p in PAIRS}

    def add(pair, rows, cols, matrix):
        r, c, v = blocks[pair]
        for i, gi in enumerate(rows):
            for j, gj in enumerate(cols):
                if gi in position and gj in position:
                    r.append(position[gi])
                    c.append(position[gj])
                    v.append(matrix[i, j])

    for e, length in enumerate(model.mesh.lengths):
        heave = [DOFS_PER_NODE * n_ + d for n_ in (e, e + 1) for d in (V, RV)]
        pitch = [DOFS_PER_NODE * n_ + T for n_ in (e, e + 1)]
        coupling = hermite_linear_mass(length)
        add("hh", heave, heave, hermite_mass(length))
        add("ha", heave, pitch, coupling)
        add("ah", pitch, heave, coupling.T)
        add("aa", pitch, pitch, linear_mass(length))
    gram = {p: sp.csr_matrix((v, (r, c)), shape=(n, n)) for p, (r, c, v) in blocks.items()}
    return BridgeDofs(
        model=model,
        index=index,
        M=model.M[index][:, index].tocsr(),
        K=model.K[index][:, index].tocsr(),
        gram=gram,
    )


__all__ = ["PAIRS", "Basis", "BridgeDofs", "bridge_dofs"]
