"""The deck on the bridge plant's modal coordinates, and the initial twist.

`ModalDeck` holds the modal shapes on the deck's vertical, rotation and twist
DOFs and reads heave and pitch at any point of the span as rows on the modal
coordinates (the elements' own interpolation).  `initial_modal_twist`
projects the sinusoidal main-span twist
``theta(x) = theta0 sin(pi (x - x_a) / L_main)`` on the modes with the mass
matrix (``eta0 = Phi^T M theta``, the modes being mass-normalised) and reports
what the projection keeps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from core.structure import DOFS_PER_NODE, RV, T, V, hermite_shapes, linear_shapes


@dataclass(frozen=True, eq=False)
class ModalDeck:
    """Modal shapes of the bridge plant and where its DOFs are."""

    shapes: NDArray[np.float64]  # (n_vt, n): modal values on the v/v'/theta DOFs
    mass: Any  # sparse (n_vt, n_vt)
    row: dict[int, int]  # global DOF -> row of `shapes`
    x: NDArray[np.float64]  # node positions (m)
    main: tuple[float, float]  # main-span ends (m)

    @classmethod
    def of(cls, basis) -> ModalDeck:
        dofs = basis.extra["dofs"]
        mesh = dofs.model.mesh
        glob = dofs.model.free[dofs.index]
        return cls(
            shapes=np.asarray(basis.shapes),
            mass=dofs.M,
            row={int(g): i for i, g in enumerate(glob)},
            x=np.asarray(mesh.x),
            main=tuple(mesh.span_bounds[mesh.main]),
        )

    def values(self, node: int, dof: int) -> NDArray[np.float64]:
        """Modal values of one nodal DOF (zero when it is constrained), shape (n,)."""
        i = self.row.get(DOFS_PER_NODE * node + dof)
        return np.zeros(self.shapes.shape[1]) if i is None else self.shapes[i]

    def rows_at(self, x: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Heave and pitch at ``x`` (m) as rows on the modal coordinates, shape (n,) each.

        The element's own interpolation: Hermitian cubics for the heave, linear
        for the twist.
        """
        e = int(np.clip(np.searchsorted(self.x, x, side="right") - 1, 0, len(self.x) - 2))
        length = self.x[e + 1] - self.x[e]
        xi = np.array([(x - self.x[e]) / length])
        nh = hermite_shapes(xi, length)[0]
        nt = linear_shapes(xi)[0]
        heave = sum(
            w * self.values(node, dof)
            for w, (node, dof) in zip(nh, ((e, V), (e, RV), (e + 1, V), (e + 1, RV)), strict=True)
        )
        pitch = nt[0] * self.values(e, T) + nt[1] * self.values(e + 1, T)
        return np.asarray(heave), np.asarray(pitch)

    def twist(self, theta0: float) -> NDArray[np.float64]:
        """The sinusoidal main-span twist on the v/v'/theta DOFs (rad)."""
        a, b = self.main
        field_ = np.zeros(self.shapes.shape[0])
        for g, i in self.row.items():
            node, dof = divmod(g, DOFS_PER_NODE)
            x = self.x[node]
            if dof == T and a <= x <= b:
                field_[i] = theta0 * math.sin(math.pi * (x - a) / (b - a))
        return field_


def initial_modal_twist(
    deck: ModalDeck, theta0: float
) -> tuple[NDArray[np.float64], dict[str, Any]]:
    """Mass projection ``eta0 = Phi^T M theta`` of the twist and what it keeps.

    Returns ``eta0`` (n,) and a JSON-ready description: the twist asked for
    and the modal reconstruction at mid-span (deg), and the fraction of the
    twist's kinetic-energy norm ``theta^T M theta`` the modes capture.
    """
    theta = deck.twist(theta0)
    m_theta = deck.mass @ theta
    eta0 = deck.shapes.T @ m_theta
    total = float(theta @ m_theta)
    mid = 0.5 * (deck.main[0] + deck.main[1])
    _, pitch_row = deck.rows_at(mid)
    return eta0, {
        "twist_deg": math.degrees(theta0),
        "shape": "theta0 sin(pi (x - x_a) / L_main) on the main span, zero elsewhere",
        "projected_twist_mid_deg": math.degrees(float(pitch_row @ eta0)),
        "captured_fraction": float(eta0 @ eta0 / total) if total > 0 else 1.0,
        "velocities": 0.0,
        "lag_states": 0.0,
    }


__all__ = [
    "ModalDeck",
    "initial_modal_twist",
]
