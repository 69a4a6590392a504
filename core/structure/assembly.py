"""Finite-element model of a suspension bridge (Abdel-Ghaffar's formulation).

The girder is a continuous beam over one or three spans, hung from two main
cables by inextensible vertical hangers, so the cables move with the girder in
the vertical and torsional motions.  Vertical, lateral and torsional vibration
are uncoupled (paper section 2):

* vertical: Hermitian cubic elements (``v``, ``v'`` per node); girder bending
  ``EI_v``; cable gravity stiffness from the horizontal tension ``H``
  (energy ``H/2 int v'^2``); cable elastic stiffness from the additional
  tension (energy ``(E_c A_c / L_E) (w/H)^2 (int v dx)^2 / 2`` per cable, a
  rank-one matrix per cable over every span it crosses);
* torsional: linear elements (``theta`` per node); St Venant ``GJ``; the cables
  at ``+-b_c`` add ``H b_c^2`` gravity stiffness and a rank-one elastic term;
* lateral: Hermitian elements for the girder (``l``, ``l'``), linear elements
  for the cables (``u``), joined by the hangers' pendulum stiffness
  ``m_g g / h(x)`` (``h`` the local hanger length); cable gravity stiffness
  ``H int u'^2``.

The additional cable tension is shared by all spans (``stretch = "shared"``:
saddles free, one ``L_E`` over the whole cable) or independent per span
(``"per-span"``: fixed saddles, rigid towers).

Degrees of freedom per node, in this order (`DOF_NAMES`, indices `V, RV, L,
RL, U, T`): ``v, v', l, l', u, theta``.  ``x`` is the span coordinate (m from
the left end of the first span) and the rotations are the slopes ``dv/dx``,
``dl/dx``.  ``v`` is positive down and ``theta`` nose-up: the aerodynamic
stage reads them as the heave ``h`` and pitch ``alpha`` of the deck loads.
``l`` (girder) and ``u`` (cable) are lateral, positive the same way; no load
acts on them.  Signs do not affect the frequencies.  Global index of a DOF:
``DOFS_PER_NODE * node + dof``.  See ``docs/conventions.md``, "Coordinates and
signs".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from core.session import GRAVITY, Bridge, main_span_index, span_elements

DOF_NAMES = ("v", "rv", "l", "rl", "u", "t")
V, RV, L, RL, U, T = range(6)
DOFS_PER_NODE = len(DOF_NAMES)

KIND_OF_DOF = {
    V: "vertical",
    RV: "vertical",
    L: "lateral",
    RL: "lateral",
    U: "lateral",
    T: "torsional",
}


# --------------------------------------------------------------------------
# Element matrices (closed forms of the Hermitian and linear elements)
# --------------------------------------------------------------------------


def hermite_stiffness(length: float) -> np.ndarray:
    """``int N'' N''^T dx`` of a Hermitian cubic element (4x4)."""
    h = length
    return (
        np.array(
            [
                [12, 6 * h, -12, 6 * h],
                [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                [-12, -6 * h, 12, -6 * h],
                [6 * h, 2 * h * h, -6 * h, 4 * h * h],
            ]
        )
        / h**3
    )


def hermite_geometric(length: float) -> np.ndarray:
    """``int N' N'^T dx`` of a Hermitian cubic element (4x4)."""
    h = length
    return np.array(
        [
            [36, 3 * h, -36, 3 * h],
            [3 * h, 4 * h * h, -3 * h, -h * h],
            [-36, -3 * h, 36, -3 * h],
            [3 * h, -h * h, -3 * h, 4 * h * h],
        ]
    ) / (30 * h)


def hermite_mass(length: float) -> np.ndarray:
    """``int N N^T dx`` of a Hermitian cubic element (4x4)."""
    h = length
    return (
        np.array(
            [
                [156, 22 * h, 54, -13 * h],
                [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                [54, 13 * h, 156, -22 * h],
                [-13 * h, -3 * h * h, -22 * h, 4 * h * h],
            ]
        )
        * h
        / 420
    )


def hermite_integral(length: float) -> np.ndarray:
    """``int N dx`` of a Hermitian cubic element (4,)."""
    h = length
    return np.array([h / 2, h * h / 12, h / 2, -h * h / 12])


def linear_stiffness(length: float) -> np.ndarray:
    """``int N' N'^T dx`` of a linear element (2x2)."""
    return np.array([[1.0, -1.0], [-1.0, 1.0]]) / length


def linear_mass(length: float) -> np.ndarray:
    """``int N N^T dx`` of a linear element (2x2)."""
    return np.array([[2.0, 1.0], [1.0, 2.0]]) * length / 6


def hermite_shapes(xi: np.ndarray, length: float) -> np.ndarray:
    """Hermitian shape functions at ``xi = x / L`` in [0, 1]; shape (len(xi), 4)."""
    return np.stack(
        [
            1 - 3 * xi**2 + 2 * xi**3,
            length * (xi - 2 * xi**2 + xi**3),
            3 * xi**2 - 2 * xi**3,
            length * (-(xi**2) + xi**3),
        ],
        axis=-1,
    )


def linear_shapes(xi: np.ndarray) -> np.ndarray:
    """Linear shape functions at ``xi`` in [0, 1]; shape (len(xi), 2)."""
    return np.stack([1 - xi, xi], axis=-1)


def hermite_linear_mass(length: float) -> np.ndarray:
    """``int N_hermite N_linear^T dx`` (4x2): couples a cubic and a linear field."""
    xi, wts = np.polynomial.legendre.leggauss(4)
    xi = (xi + 1) / 2
    wts = wts * length / 2
    return (hermite_shapes(xi, length) * wts[:, None]).T @ linear_shapes(xi)


# --------------------------------------------------------------------------
# Mesh and cable geometry
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Mesh:
    """Nodes and elements along the bridge.

    Attributes
    ----------
    x : ndarray, shape (n_nodes,)
        Node positions (m) from the left end of the first span.
    span_bounds : list of (float, float)
        Start and end of each span (m).
    element_span : ndarray of int, shape (n_elements,)
        The span each element belongs to.
    main : int
        Index of the main span.
    """

    x: np.ndarray
    span_bounds: list[tuple[float, float]]
    element_span: np.ndarray
    main: int

    @property
    def n_nodes(self) -> int:
        return len(self.x)

    @property
    def n_elements(self) -> int:
        return len(self.x) - 1

    @property
    def lengths(self) -> np.ndarray:
        return np.diff(self.x)

    @property
    def support_nodes(self) -> list[int]:
        """Nodes at the span ends (anchor piers and towers)."""
        ends = [b for b, _ in self.span_bounds] + [self.span_bounds[-1][1]]
        return [int(np.argmin(np.abs(self.x - e))) for e in ends]

    @property
    def centre(self) -> float:
        """Position of the main-span centre (m)."""
        a, b = self.span_bounds[self.main]
        return (a + b) / 2

    def main_elements(self) -> np.ndarray:
        return np.flatnonzero(self.element_span == self.main)


def build_mesh(bridge: Bridge) -> Mesh:
    """Divide each span evenly into elements no longer than ``element_length``.

    The number of elements of each span is `core.session.span_elements`, the
    count the session's own checks (model size, flaps) are made with.
    """
    xs = [0.0]
    spans = []
    element_span = []
    start = 0.0
    counts = span_elements(bridge.spans, bridge.element_length)
    for i, (length, n) in enumerate(zip(bridge.spans, counts, strict=True)):
        xs.extend(start + length * np.arange(1, n + 1) / n)
        element_span.extend([i] * n)
        spans.append((start, start + length))
        start += length
    return Mesh(
        x=np.array(xs),
        span_bounds=spans,
        element_span=np.array(element_span),
        main=main_span_index(bridge.spans),
    )


@dataclass(frozen=True)
class CableGeometry:
    """Dead-load geometry of one main cable.

    Attributes
    ----------
    curvature : float
        ``w / H = 8 f / L^2`` (1/m), the same in every span (equal horizontal
        tension and dead load per unit length on both sides of a saddle).
    tension : float
        Horizontal tension of one cable (N).
    virtual_lengths : list of float
        ``L_E = int (1 + y'^2)^(3/2) dx`` of each span (m).
    chord_slopes : list of float
        Slope of each span's chord, tower top to anchorage (0 in the main span).
    tension_from_dead_load : bool
        Whether ``tension`` was computed from the dead load.
    """

    curvature: float
    tension: float
    virtual_lengths: list[float]
    chord_slopes: list[float]
    tower_height: float
    anchor_height: float
    tension_from_dead_load: bool

    def irvine_lambda2(self, span: int, length: float, E: float, area: float) -> float:
        """Irvine's cable parameter ``lambda^2 = (wL/H)^2 L / (H L_E / (E A))`` of a span."""
        return (
            (self.curvature * length) ** 2
            * length
            * E
            * area
            / (self.tension * self.virtual_lengths[span])
        )

    def cable_height(self, bridge: Bridge, mesh: Mesh, x: np.ndarray) -> np.ndarray:
        """Height of the cable above the girder at positions ``x`` (m)."""
        heights = np.empty_like(x, dtype=float)
        for i, (a, b) in enumerate(mesh.span_bounds):
            inside = (x >= a - 1e-9) & (x <= b + 1e-9)
            s = x[inside] - a
            length = b - a
            sag = self.curvature * s * (length - s) / 2
            if len(mesh.span_bounds) == 1 or i == mesh.main:
                chord = np.full_like(s, self.tower_height)
            elif i < mesh.main:  # left side span: anchorage at s = 0
                chord = self.anchor_height + (self.tower_height - self.anchor_height) * s / length
            else:
                chord = self.tower_height - (self.tower_height - self.anchor_height) * s / length
            heights[inside] = chord - sag
        return heights


def cable_geometry(bridge: Bridge) -> CableGeometry:
    """Parabolic dead-load profile of the cables, tension and virtual lengths."""
    c = bridge.cables
    main_length = bridge.main_span
    curvature = 8 * bridge.sag / main_length**2
    weight_per_cable = (bridge.girder.mass / 2 + c.mass) * GRAVITY
    from_dead_load = c.horizontal_tension is None
    tension = weight_per_cable / curvature if from_dead_load else c.horizontal_tension
    tower = c.min_hanger + bridge.sag
    anchor = c.min_hanger if c.anchor_height is None else c.anchor_height
    xi, wts = np.polynomial.legendre.leggauss(64)
    lengths, slopes = [], []
    main = main_span_index(bridge.spans)
    for i, length in enumerate(bridge.spans):
        chord_slope = 0.0 if i == main else (tower - anchor) / length
        s = (xi + 1) / 2 * length
        slope = chord_slope + curvature * (length / 2 - s)
        lengths.append(float(np.sum(wts * length / 2 * (1 + slope**2) ** 1.5)))
        slopes.append(chord_slope)
    return CableGeometry(
        curvature=curvature,
        tension=float(tension),
        virtual_lengths=lengths,
        chord_slopes=slopes,
        tower_height=tower,
        anchor_height=anchor,
        tension_from_dead_load=from_dead_load,
    )


# --------------------------------------------------------------------------
# Assembly
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class StructuralModel:
    """Mass and stiffness of the bridge on its free degrees of freedom.

    Attributes
    ----------
    M, K : scipy.sparse.csr_matrix, shape (n, n)
        Consistent mass (kg, kg m, kg m^2) and stiffness (N/m, ...) matrices.
    free : ndarray of int, shape (n,)
        Global index ``DOFS_PER_NODE * node + dof`` of each free degree of freedom.
    """

    bridge: Bridge
    mesh: Mesh
    cable: CableGeometry
    M: sp.csr_matrix
    K: sp.csr_matrix
    free: np.ndarray

    @property
    def n_dof(self) -> int:
        return len(self.free)

    def dof_kind(self) -> np.ndarray:
        """``"vertical" | "lateral" | "torsional"`` of every free DOF."""
        return np.array([KIND_OF_DOF[int(g) % DOFS_PER_NODE] for g in self.free])

    def dofs_of(self, dof: int) -> tuple[np.ndarray, np.ndarray]:
        """Free indices and node numbers of one DOF type (e.g. ``V``)."""
        mask = self.free % DOFS_PER_NODE == dof
        return np.flatnonzero(mask), self.free[mask] // DOFS_PER_NODE

    def nodal_field(self, vector: np.ndarray, dof: int) -> np.ndarray:
        """Values of one DOF type at every node (zero at the constrained ones)."""
        out = np.zeros(self.mesh.n_nodes, dtype=np.result_type(vector, float))
        idx, nodes = self.dofs_of(dof)
        out[nodes] = vector[idx]
        return out


class _Assembler:
    """Accumulates element matrices into a global sparse matrix (COO triplets)."""

    def __init__(self, size: int):
        self.size = size
        self.rows: list[np.ndarray] = []
        self.cols: list[np.ndarray] = []
        self.vals: list[np.ndarray] = []

    def add(self, index: np.ndarray, matrix: np.ndarray, scale: float = 1.0) -> None:
        index = np.asarray(index)
        self.rows.append(np.repeat(index, len(index)))
        self.cols.append(np.tile(index, len(index)))
        self.vals.append((scale * matrix).ravel())

    def add_rank_one(self, vector: np.ndarray, scale: float) -> None:
        nz = np.flatnonzero(vector)
        self.add(nz, np.outer(vector[nz], vector[nz]), scale)

    def matrix(self) -> sp.csr_matrix:
        if not self.rows:
            return sp.csr_matrix((self.size, self.size))
        return sp.coo_matrix(
            (np.concatenate(self.vals), (np.concatenate(self.rows), np.concatenate(self.cols))),
            shape=(self.size, self.size),
        ).tocsr()


def _element_dofs(node: int, dofs: tuple[int, ...]) -> np.ndarray:
    return np.array([DOFS_PER_NODE * n + d for n in (node, node + 1) for d in dofs], dtype=int)


def assemble(bridge: Bridge) -> StructuralModel:
    """Assemble the sparse mass and stiffness matrices of a bridge.

    Returns
    -------
    StructuralModel
        Matrices on the free DOFs (supports removed), mesh and cable geometry.
    """
    mesh = build_mesh(bridge)
    cable = cable_geometry(bridge)
    g, c = bridge.girder, bridge.cables
    size = DOFS_PER_NODE * mesh.n_nodes
    K = _Assembler(size)
    M = _Assembler(size)
    H_total = 2 * cable.tension
    mass_vertical = g.mass + 2 * c.mass

    # Integrals of the vertical and torsional shape functions per span: the
    # load vectors of the additional cable tension.
    n_spans = len(bridge.spans)
    g_vertical = np.zeros((n_spans, size))
    g_torsion = np.zeros((n_spans, size))

    gauss_xi, gauss_w = np.polynomial.legendre.leggauss(6)
    gauss_xi = (gauss_xi + 1) / 2
    for e, length in enumerate(mesh.lengths):
        vert = _element_dofs(e, (V, RV))
        lat = _element_dofs(e, (L, RL))
        cab = _element_dofs(e, (U,))
        tor = _element_dofs(e, (T,))
        span = mesh.element_span[e]

        # vertical: girder bending + cable gravity stiffness; deck + cables mass
        K.add(vert, hermite_stiffness(length), g.E * g.I_vertical)
        K.add(vert, hermite_geometric(length), H_total)
        M.add(vert, hermite_mass(length), mass_vertical)
        g_vertical[span, vert] += hermite_integral(length)

        # torsion: St Venant + cable gravity stiffness at +-b_c
        K.add(tor, linear_stiffness(length), g.G * g.J + H_total * c.half_spacing**2)
        M.add(tor, linear_mass(length), g.mass_inertia)
        g_torsion[span, tor] += length / 2

        # lateral: girder bending, cable gravity stiffness, hanger pendulum
        K.add(lat, hermite_stiffness(length), g.E * g.I_lateral)
        K.add(cab, linear_stiffness(length), H_total)
        M.add(lat, hermite_mass(length), g.mass)
        M.add(cab, linear_mass(length), 2 * c.mass)
        x = mesh.x[e] + gauss_xi * length
        hanger = np.maximum(cable.cable_height(bridge, mesh, x), max(c.min_hanger, 1.0))
        k_pendulum = g.mass * GRAVITY / hanger * gauss_w * length / 2
        shapes = np.hstack([hermite_shapes(gauss_xi, length), -linear_shapes(gauss_xi)])
        K.add(np.concatenate([lat, cab]), (shapes * k_pendulum[:, None]).T @ shapes)

    # cable elastic stiffness: rank one per cable and per tension increment
    stiffness_factor = c.E * c.area * cable.curvature**2
    if c.stretch == "shared" or n_spans == 1:
        total_length = sum(cable.virtual_lengths)
        K.add_rank_one(g_vertical.sum(axis=0), 2 * stiffness_factor / total_length)
        K.add_rank_one(
            g_torsion.sum(axis=0), 2 * stiffness_factor * c.half_spacing**2 / total_length
        )
    else:
        for span in range(n_spans):
            length_e = cable.virtual_lengths[span]
            K.add_rank_one(g_vertical[span], 2 * stiffness_factor / length_e)
            K.add_rank_one(g_torsion[span], 2 * stiffness_factor * c.half_spacing**2 / length_e)

    free = _free_dofs(bridge, mesh)
    full_K, full_M = K.matrix(), M.matrix()
    model = StructuralModel(
        bridge=bridge,
        mesh=mesh,
        cable=cable,
        M=full_M[free][:, free].tocsr(),
        K=full_K[free][:, free].tocsr(),
        free=free,
    )
    return model


def _free_dofs(bridge: Bridge, mesh: Mesh) -> np.ndarray:
    """All DOFs except the supported ones.

    Anchor piers: girder vertical, lateral and torsion fixed, cable fixed.
    Towers: cable fixed at the saddle, so (through the hangers) the girder's
    vertical and torsional motion too; lateral bearing if `tower_lateral`.
    """
    supports = mesh.support_nodes
    ends = {supports[0], supports[-1]}
    at_towers = [V, L, T] if bridge.supports.tower_lateral else [V, T]
    fixed = set()
    for node in supports:
        fixed.add(DOFS_PER_NODE * node + U)
        fixed.update(DOFS_PER_NODE * node + d for d in ((V, L, T) if node in ends else at_towers))
    all_dofs = np.arange(DOFS_PER_NODE * mesh.n_nodes)
    return np.array([d for d in all_dofs if d not in fixed], dtype=int)
