"""Quasi-steady buffeting loads of the deck and how they reach the coordinates.

Quasi-steady theory (Davenport 1962; Scanlan 1978) linearises the static
loads in the gusts.  With the mean wind ``U``, an along-wind gust ``u``
(positive downwind) and a vertical gust ``w`` (positive **up**), the angle of
attack changes by ``w / U`` (nose-up sense) and the dynamic pressure by
``2 u / U``, so per unit length::

    lift (up)      L = 1/2 rho U B   [2 C_L u + (C_L' + C_D D / B) w]
    moment (n-up)  M = 1/2 rho U B^2 [2 C_M u + C_M' w]

with the static coefficients of ``aero.coefficients`` (drag on the depth
``D``, lift on the width ``B``, moment on ``B^2`` about mid-chord; slopes per
radian).  In flaptui's load convention (``docs/conventions.md``) the force is
positive **down**, ``P = -L``.  Drag itself acts along the wind, on the
lateral motion that the aeroelastic model does not carry; it enters only
through the lift's ``C_D D / B`` term.  The aerodynamic admittance (a factor on
the load amplitude at each frequency) is applied by the callers
(`core.wind.admittance`), the same for lift and moment.

For the bridge, a gust history given at the deck's nodes and linear along each
element (the time domain, `core.simulation`) has the generalised forces
``Phi^T int N^T N_lin dx`` (Hermitian heave, linear twist), the same
interpolation as the self-excited loads (`core.aero.aeroelastic`).  The
spectra of a continuous, partially coherent gust field need the mode shapes
themselves on each element (`NodalLoadMap.elements`, used by
`core.buffeting.coherence`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from core.aero.basis import Basis
from core.session import Coefficients
from core.structure import (
    DOFS_PER_NODE,
    RV,
    T,
    V,
    hermite_linear_mass,
    hermite_shapes,
    linear_mass,
    linear_shapes,
)


def gust_load_matrix(
    coefficients: Coefficients, *, rho: float, speed: float, width: float
) -> NDArray[np.float64]:
    """Loads per unit length per unit gust, shape (2, 2).

    ``[P, M] = matrix @ [u, w]``: rows ``P`` (N/m, positive down) and ``M``
    (N m/m, nose-up about mid-chord), columns ``u`` and ``w`` (m/s).

    Parameters
    ----------
    coefficients
        The ``aero.coefficients`` block.
    rho
        Air density (kg/m^3).
    speed
        Mean wind speed ``U`` (m/s).
    width
        Deck width ``B = 2 b`` (m).
    """
    c = coefficients
    q = 0.5 * rho * speed * width
    lift_u = 2 * c.lift
    lift_w = c.lift_slope + c.drag * c.depth / width
    return np.array(
        [
            [-q * lift_u, -q * lift_w],
            [q * width * 2 * c.moment, q * width * c.moment_slope],
        ]
    )


@dataclass(frozen=True, eq=False)
class NodalLoadMap:
    """Generalised forces of nodal load intensities.

    ``F = heave @ P_nodes + pitch @ M_nodes`` with ``P_nodes`` (N/m) and
    ``M_nodes`` (N m/m) at the deck's nodes, linear along each element.

    Attributes
    ----------
    x : ndarray, shape (N,)
        Node positions along the deck (m).
    heave, pitch : ndarray, shape (n, N)
        Maps of the force and moment intensities on the ``n`` coordinates.
    elements : ndarray, shape (N - 1, 6, n), optional
        The modes on each element: ``(v_e, h v'_e, v_e+1, h v'_e+1, theta_e,
        theta_e+1)`` (the mode shapes' units; ``h`` the
        element length, ``v'`` the slope), the Hermitian heave and linear twist
        of `core.buffeting.coherence`.  ``None`` when only the nodal maps are
        known (the section, hand-made maps).
    """

    x: NDArray[np.float64]
    heave: NDArray[np.float64]
    pitch: NDArray[np.float64]
    elements: NDArray[np.float64] | None = None

    def gust_maps(self, loads: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        """``(G_u, G_w)``, shape (n, N) each: generalised force per nodal gust (m/s).

        ``loads`` is `gust_load_matrix` (the same at every node).
        """
        return tuple(self.heave * loads[0, j] + self.pitch * loads[1, j] for j in (0, 1))


def _element_polynomials(t: NDArray[np.float64]) -> NDArray[np.float64]:
    """The six shapes of `NodalLoadMap.elements` at ``t`` in [0, 1], shape (len(t), 6):
    the element's Hermitian heave shapes (slopes already times ``h``, so length 1),
    then its linear twist shapes."""
    return np.hstack([hermite_shapes(t, 1.0), linear_shapes(t)])


def subdivided(load_map: NodalLoadMap, parts: int) -> NodalLoadMap:
    """The map of a load given at ``parts`` points per element (linear between them).

    The modes keep their own element interpolation (`NodalLoadMap.elements`);
    only the load is sampled more finely, so a field generated at the new
    points carries its spanwise coherence within each element (at the nodes
    alone it is exact only while ``c f h / U`` is small; docs/method-buffeting.md).
    ``parts = 1`` gives the nodal map back.
    """
    if load_map.elements is None or parts == 1:
        return load_map
    x = load_map.x
    h = np.diff(x)
    n = load_map.elements.shape[2]
    points = np.concatenate([x[e] + h[e] * np.arange(parts) / parts for e in range(len(h))])
    points = np.append(points, x[-1])
    heave = np.zeros((n, len(points)))
    pitch = np.zeros((n, len(points)))
    gauss, weights = np.polynomial.legendre.leggauss(4)
    for e in range(len(h)):
        for k in range(parts):
            a, b = k / parts, (k + 1) / parts
            t = a + (b - a) * (gauss + 1) / 2  # element coordinate of the Gauss points
            w = weights * (b - a) / 2 * h[e]  # dx = h dt
            values = _element_polynomials(t)  # (4, 6)
            hats = np.stack([(b - t) / (b - a), (t - a) / (b - a)], axis=1)  # (4, 2)
            i = e * parts + k
            # int phi(x) P(x) dx with P linear between the sub-element's two points
            heave[:, i : i + 2] += ((values[:, :4] @ load_map.elements[e, :4]).T * w) @ hats
            pitch[:, i : i + 2] += ((values[:, 4:] @ load_map.elements[e, 4:]).T * w) @ hats
    return NodalLoadMap(x=points, heave=heave, pitch=pitch, elements=None)


def section_load_map() -> NodalLoadMap:
    """The 2-DOF section: one point, the loads are the generalised forces."""
    return NodalLoadMap(
        x=np.zeros(1), heave=np.array([[1.0], [0.0]]), pitch=np.array([[0.0], [1.0]])
    )


def bridge_load_map(basis: Basis) -> NodalLoadMap:
    """Consistent nodal-load map on a modal bridge basis (`core.aero.modal_basis`)."""
    if basis.kind != "modal":
        raise ValueError("bridge_load_map needs a modal basis")
    dofs = basis.extra["dofs"]
    model = dofs.model
    row = {int(g): i for i, g in enumerate(model.free[dofs.index])}
    lengths = model.mesh.lengths
    nodes = len(lengths) + 1
    rows_h, cols_h, vals_h = [], [], []
    rows_t, cols_t, vals_t = [], [], []
    shapes = np.asarray(basis.shapes)
    elements = np.zeros((len(lengths), 6, shapes.shape[1]))
    for e, length in enumerate(lengths):
        coupling = hermite_linear_mass(length)  # heave DOFs x the two nodes' linear load
        twist = linear_mass(length)
        heave_dofs = [DOFS_PER_NODE * n_ + d for n_ in (e, e + 1) for d in (V, RV)]
        for i, g in enumerate(heave_dofs):
            if g in row:  # constrained DOFs stay 0
                elements[e, i] = shapes[row[g]] * (length if i % 2 else 1.0)
                for j in (0, 1):
                    rows_h.append(row[g])
                    cols_h.append(e + j)
                    vals_h.append(coupling[i, j])
        for i, node in enumerate((e, e + 1)):
            g = DOFS_PER_NODE * node + T
            if g in row:
                elements[e, 4 + i] = shapes[row[g]]
                for j in (0, 1):
                    rows_t.append(row[g])
                    cols_t.append(e + j)
                    vals_t.append(twist[i, j])
    size = (len(row), nodes)
    Ph = sp.csr_matrix((vals_h, (rows_h, cols_h)), shape=size)
    Pt = sp.csr_matrix((vals_t, (rows_t, cols_t)), shape=size)
    return NodalLoadMap(
        x=np.asarray(model.mesh.x, dtype=float),
        heave=np.asarray((Ph.T @ shapes).T),
        pitch=np.asarray((Pt.T @ shapes).T),
        elements=elements,
    )


__all__ = [
    "NodalLoadMap",
    "bridge_load_map",
    "gust_load_matrix",
    "section_load_map",
    "subdivided",
]
