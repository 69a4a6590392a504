"""Natural modes of the bridge: frequencies, shapes, kind, symmetry, damping.

Vertical, lateral and torsional motions are uncoupled in the structural model,
so each kind is solved as its own symmetric-definite eigenproblem
``K phi = omega^2 M phi`` (dense for the sizes of a normal mesh, shift-invert
Lanczos beyond), and the modes are then merged in frequency order.

Each mode is labelled by its kind and its rank within that kind, ``V1, V2, ...``
(vertical), ``T1, ...`` (torsional), ``L1, ...`` (lateral), followed by its
symmetry about the main-span centre and its kind, e.g. ``"V1 antisymmetric
vertical"``, ``"T1 symmetric torsion"``.  Mode shapes are mass-normalised.
Rayleigh damping is fitted on the first vertical and first torsional modes.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
import scipy.linalg as la
import scipy.sparse.linalg as sla

from core.errors import NumericalError
from core.progress import Progress, check_cancel
from core.structure.assembly import L, StructuralModel, T, V

KIND_LETTER = {"vertical": "V", "torsional": "T", "lateral": "L"}
KIND_NOUN = {"vertical": "vertical", "torsional": "torsion", "lateral": "lateral"}
DISPLACEMENT_OF_KIND = {"vertical": V, "torsional": T, "lateral": L}

#: Above this block size the eigenproblem is solved by shift-invert Lanczos.
DENSE_LIMIT = 1500


@dataclass(frozen=True)
class Modes:
    """Natural modes on the free DOFs of a `StructuralModel`.

    Attributes
    ----------
    omega : ndarray, shape (m,)
        Circular frequencies (rad/s), ascending.
    shapes : ndarray, shape (n_dof, m)
        Mass-normalised mode shapes (``shapes.T @ M @ shapes = I``).
    kinds : list of str
        ``"vertical" | "torsional" | "lateral"`` per mode.
    symmetry : list of str
        ``"symmetric" | "antisymmetric"`` about the main-span centre.
    labels : list of str
        E.g. ``"T1 symmetric torsion"``: the n-th mode of its kind.
    """

    omega: np.ndarray
    shapes: np.ndarray
    kinds: list[str]
    symmetry: list[str]
    labels: list[str]

    @property
    def frequency_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)

    def first(self, kind: str, symmetry: str | None = None) -> int:
        """Index of the lowest mode of a kind (and symmetry)."""
        for i, (k, s) in enumerate(zip(self.kinds, self.symmetry, strict=True)):
            if k == kind and (symmetry is None or s == symmetry):
                return i
        wanted = f"{symmetry} {kind}" if symmetry else kind
        raise NumericalError(f"no {wanted} mode among the {len(self.kinds)} computed")


#: Measured CPU cost (s) of one block's eigenproblem, one BLAS thread: dense
#: ``eigh`` about ``5e-10 n^3`` (0.1 s at n = 540, 0.86 s at 1346); shift-invert
#: Lanczos about ``1e-6 n^2`` (2 s at n = 2694), though it varies widely with
#: the spectrum.  They size the phases of the progress bar (`block_cost`).
DENSE_COST = 5e-10
SPARSE_COST = 1e-6


def block_cost(n: int) -> float:
    """Estimated CPU cost (s) of the eigenproblem of a block of `n` DOFs."""
    return DENSE_COST * n**3 if n <= DENSE_LIMIT else SPARSE_COST * n**2


def _inverse(K, cancel: threading.Event | None) -> sla.LinearOperator | None:
    """``K^-1`` for shift-invert Lanczos at ``sigma = 0`` that checks `cancel`.

    The same factorisation and solve as eigsh's own operator (``splu`` of the
    CSC matrix), so the modes do not change; applied once per Lanczos step, it
    lets a long solve stop on the cancel event.  ``None`` without an event
    (eigsh then builds its own).
    """
    if cancel is None:
        return None
    lu = sla.splu(K)

    def solve(x: np.ndarray) -> np.ndarray:
        check_cancel(cancel)
        return lu.solve(np.asarray(x).astype(K.dtype))

    return sla.LinearOperator(K.shape, matvec=solve, dtype=K.dtype)


def _solve_block(
    K, M, count: int, cancel: threading.Event | None = None
) -> tuple[np.ndarray, np.ndarray]:
    n = K.shape[0]
    count = min(count, n)
    check_cancel(cancel)
    if n <= DENSE_LIMIT:
        w, v = la.eigh(K.toarray(), M.toarray(), subset_by_index=[0, count - 1])
    else:
        K = K.tocsc()
        w, v = sla.eigsh(K, k=count, M=M.tocsc(), sigma=0.0, which="LM", OPinv=_inverse(K, cancel))
        order = np.argsort(w)
        w, v = w[order], v[:, order]
    if np.any(w <= 0):
        raise NumericalError(
            "the structure is not stable under its dead load (a non-positive eigenvalue "
            "of K); check the supports and stiffness values"
        )
    return np.sqrt(w), v


def natural_modes(
    model: StructuralModel,
    count: int,
    *,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> Modes:
    """The lowest `count` modes of each kind, merged in ascending frequency.

    Parameters
    ----------
    model
        The assembled structure.
    count
        Number of modes of each kind (vertical, torsional, lateral); fewer
        where a kind has fewer degrees of freedom.
    progress
        ``progress(done, total, text)`` after each kind, ``done`` and
        ``total`` in estimated CPU milliseconds (`block_cost`).
    cancel
        Checked before each kind and at each Lanczos step of a large one.
    """
    kinds = model.dof_kind()
    blocks = [(kind, np.flatnonzero(kinds == kind)) for kind in KIND_LETTER]
    blocks = [(kind, idx) for kind, idx in blocks if len(idx)]
    costs = [round(1000 * block_cost(len(idx))) + 1 for _, idx in blocks]
    total = sum(costs)
    omegas, shapes, mode_kinds = [], [], []
    for kind, idx in blocks:
        K = model.K[idx][:, idx]
        M = model.M[idx][:, idx]
        w, v = _solve_block(K, M, count, cancel)
        full = np.zeros((model.n_dof, len(w)))
        full[idx] = v
        omegas.append(w)
        shapes.append(full)
        mode_kinds += [kind] * len(w)
        if progress is not None:
            done = sum(costs[: len(omegas)])
            progress(done, total, f"{len(w)} {KIND_NOUN[kind]} modes of {len(idx)} DOFs")
    omega = np.concatenate(omegas)
    order = np.argsort(omega, kind="stable")
    shape_matrix = np.hstack(shapes)[:, order]
    mode_kinds = [mode_kinds[i] for i in order]
    symmetry = []
    for j, kind in enumerate(mode_kinds):
        check_cancel(cancel)
        symmetry.append(classify_symmetry(model, shape_matrix[:, j], kind))
    labels, seen = [], dict.fromkeys(KIND_LETTER, 0)
    for kind, sym in zip(mode_kinds, symmetry, strict=True):
        seen[kind] += 1
        labels.append(f"{KIND_LETTER[kind]}{seen[kind]} {sym} {KIND_NOUN[kind]}")
    return Modes(omega[order], shape_matrix, mode_kinds, symmetry, labels)


def classify_symmetry(model: StructuralModel, shape: np.ndarray, kind: str) -> str:
    """Symmetric or antisymmetric about the main-span centre.

    The displacement field of the mode's kind is mirrored about the centre of
    the main span (interpolated on the nodes inside the main span) and
    correlated with itself: +1 symmetric, -1 antisymmetric.
    """
    mesh = model.mesh
    field = model.nodal_field(shape, DISPLACEMENT_OF_KIND[kind])
    a, b = mesh.span_bounds[mesh.main]
    inside = (mesh.x >= a - 1e-9) & (mesh.x <= b + 1e-9)
    x = mesh.x[inside]
    values = field[inside]
    mirrored = np.interp(a + b - x, x, values)
    norm = float(values @ values)
    if norm < 1e-30 * max(float(field @ field), 1e-300):
        # no main-span motion: judge on the whole bridge
        x, values = mesh.x, field
        mirrored = np.interp(2 * mesh.centre - x, x, values, left=0.0, right=0.0)
    return "symmetric" if float(values @ mirrored) >= 0 else "antisymmetric"


@dataclass(frozen=True)
class RayleighDamping:
    """``C = alpha M + beta K`` giving `ratio` at two circular frequencies."""

    alpha: float
    beta: float
    ratio: float
    omega1: float
    omega2: float

    def ratio_at(self, omega: np.ndarray) -> np.ndarray:
        return self.alpha / (2 * omega) + self.beta * omega / 2


def rayleigh_damping(modes: Modes, ratio: float) -> RayleighDamping:
    """Rayleigh coefficients fitted on the first vertical and first torsional modes."""
    w1 = float(modes.omega[modes.first("vertical")])
    w2 = float(modes.omega[modes.first("torsional")])
    alpha = 2 * ratio * w1 * w2 / (w1 + w2)
    beta = 2 * ratio / (w1 + w2)
    return RayleighDamping(alpha, beta, ratio, w1, w2)


def displacement_field(model: StructuralModel, shape: np.ndarray, kind: str) -> np.ndarray:
    """Nodal values of the displacement of a mode's kind (v, theta or l)."""
    return model.nodal_field(shape, DISPLACEMENT_OF_KIND[kind])


__all__ = [
    "Modes",
    "RayleighDamping",
    "classify_symmetry",
    "displacement_field",
    "natural_modes",
    "rayleigh_damping",
]
