"""Balanced truncation of possibly unstable systems (controller and plant reduction).

The system is split additively, ``G = G_s + G_u``, into a stable part and an
"unstable" part that holds every pole with ``Re(p) >= -alpha`` (unstable,
marginal, and stable poles too close to the imaginary axis to be balanced
reliably).  ``G_u`` is kept whole, so those poles are preserved exactly;
``G_s`` is balanced and truncated by the square-root method, which gives the
a-priori bound (Glover 1984; Enns 1984)::

    || G - G_r ||_inf = || G_s - G_sr ||_inf <= 2 * (sum of discarded Hankel SVs)

(each distinct value counted once gives the tight form; summing every
discarded value, as done here, is a valid and slightly looser bound).

Method, shapes and conventions: ``docs/method-control.md``.  Everything is
dense and O(n^3): one ordered real Schur form, one triangular Sylvester
equation, two Hammarling Lyapunov solves on the already triangular stable
block, one SVD.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import control as ct
import numpy as np
import scipy.linalg as sla
from scipy.linalg import lapack
from slycot import sb03od

from core.control.robustness import hinf_norm
from core.control.systems import SystemLike, as_abcd, as_statespace
from core.errors import InputError, NumericalError
from core.result import Result

_EPS = np.finfo(float).eps

#: Default width of the band ``-alpha <= Re(p) < 0`` kept whole, relative to
#: ``max(1, ||A||_1)`` (a pole there has gramians of size ~1/|Re p| that
#: cannot be computed to useful accuracy, see the docs).
DEFAULT_ALPHA_REL = 1e-8

#: Hankel singular values below ``hsv_tol * sigma_1`` belong to states that
#: are uncontrollable or unobservable to working precision; they are always
#: removed (keeping them would divide by ~0 in the balancing transformation).
DEFAULT_HSV_TOL = 1e-12


@dataclass(frozen=True)
class ReductionReport(Result):
    """What a balanced truncation kept and what it cost.

    Attributes
    ----------
    original_order : int
        States of the system before reduction.
    order : int
        States of the reduced system (stable part kept + unstable part).
    n_unstable : int
        Poles kept exactly, ``Re(p) >= -alpha`` (unstable and near-axis).
    n_near_axis : int
        Of those, the stable ones in ``-alpha <= Re(p) < 0``.
    alpha : float
        Stability margin used for the split (1/s).
    hankel_sv : ndarray, shape (n - n_unstable,)
        Hankel singular values of the stable part, descending.
    discarded_hsv : ndarray
        The Hankel singular values that were truncated.
    error_bound : float
        ``2 * sum(discarded_hsv)``: a-priori bound on ``||G - G_r||_inf``
        (same units as the system's gain).
    error : float or None
        The actual ``||G - G_r||_inf`` when requested (``compute_error``).
    """

    original_order: int
    order: int
    n_unstable: int
    n_near_axis: int
    alpha: float
    hankel_sv: np.ndarray = field(repr=False)
    discarded_hsv: np.ndarray = field(repr=False)
    error_bound: float
    error: float | None = None

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dictionary (arrays as lists)."""
        return {
            "original_order": self.original_order,
            "order": self.order,
            "n_unstable": self.n_unstable,
            "n_near_axis": self.n_near_axis,
            "alpha": self.alpha,
            "hankel_sv": self.hankel_sv.tolist(),
            "discarded_hsv": self.discarded_hsv.tolist(),
            "error_bound": self.error_bound,
            "error": self.error,
        }


def balanced_truncation(
    sys: SystemLike,
    order: int,
    *,
    alpha: float | None = None,
    hsv_tol: float = DEFAULT_HSV_TOL,
    compute_error: bool = False,
) -> tuple[ct.StateSpace, ReductionReport]:
    """Reduce a (possibly unstable) system to ``order`` states.

    Parameters
    ----------
    sys : control.StateSpace or (A, B, C, D)
        Continuous-time system, n states, m inputs, p outputs.
    order : int
        Wanted number of states, ``n_unstable <= order``.  ``order >= n``
        keeps every (numerically minimal) state: a balanced realisation of
        the same transfer function, error 0.
    alpha : float, optional
        Poles with ``Re(p) >= -alpha`` (1/s) are kept whole.  Default
        ``1e-8 * max(1, ||A||_1)``: only poles within round-off reach of the
        axis, so lightly damped structural modes are still balanced.
    hsv_tol : float, default 1e-12
        Relative threshold under which Hankel singular values count as zero;
        such states are removed even if that leaves fewer than ``order``.
    compute_error : bool, default False
        Also compute the actual H-infinity error (one extra AB13DD run on a
        system of ``n_s + r_s`` states).

    Returns
    -------
    reduced : control.StateSpace
        ``order`` states or fewer: the truncated stable part first, then the
        unstable part unchanged.  Same ``D``.
    report : ReductionReport
        Hankel singular values, the discarded ones and the bound
        ``2 * sum(discarded)``.

    Raises
    ------
    NumericalError
        ``order`` smaller than the number of poles that must be kept, or a
        failing Schur/Sylvester/Lyapunov step.
    InputError
        ``order < 0`` or an invalid system.
    """
    if int(order) != order or order < 0:
        raise InputError(f"order: must be an integer >= 0, got {order}")
    order = int(order)
    A, B, C, D = as_abcd(sys)
    n = A.shape[0]
    if alpha is None:
        alpha = DEFAULT_ALPHA_REL * max(1.0, np.linalg.norm(A, 1))
    if not (math.isfinite(alpha) and alpha >= 0):
        raise InputError(f"alpha: must be >= 0, got {alpha}")

    split = _additive_split(A, B, C, alpha)
    n_u = split.Au.shape[0]
    if order < n_u:
        raise NumericalError(
            f"cannot reduce to {order} states: {n_u} poles must be kept "
            f"({split.n_near_axis} of them stable but within {alpha:.2g} 1/s of the "
            "imaginary axis)"
        )
    k = split.As.shape[0]
    hsv, Tl, Tr = _balance_stable(split.As, split.Bs, split.Cs, order - n_u, hsv_tol)
    r = Tl.shape[0]
    Ar, Br, Cr = Tl @ split.As @ Tr, Tl @ split.Bs, split.Cs @ Tr
    reduced = as_statespace(
        (sla.block_diag(Ar, split.Au), np.vstack([Br, split.Bu]), np.hstack([Cr, split.Cu]), D)
    )
    discarded = hsv[r:]
    error = None
    if compute_error and k > 0:
        # G - G_r = G_s - G_sr exactly (the unstable part is identical).
        error = hinf_norm(
            (
                sla.block_diag(split.As, Ar),
                np.vstack([split.Bs, Br]),
                np.hstack([split.Cs, -Cr]),
                np.zeros_like(D),
            )
        )
    elif compute_error:
        error = 0.0
    report = ReductionReport(
        original_order=n,
        order=r + n_u,
        n_unstable=n_u,
        n_near_axis=split.n_near_axis,
        alpha=float(alpha),
        hankel_sv=hsv,
        discarded_hsv=discarded,
        error_bound=float(2.0 * np.sum(discarded)),
        error=error,
    )
    return reduced, report


def hankel_singular_values(sys: SystemLike, *, alpha: float | None = None) -> np.ndarray:
    """Hankel singular values of the stable part of ``sys``, descending.

    Same split as :func:`balanced_truncation` (poles with ``Re >= -alpha``
    excluded).
    """
    A, B, C, _ = as_abcd(sys)
    if alpha is None:
        alpha = DEFAULT_ALPHA_REL * max(1.0, np.linalg.norm(A, 1))
    split = _additive_split(A, B, C, alpha)
    hsv, _, _ = _balance_stable(split.As, split.Bs, split.Cs, 0, DEFAULT_HSV_TOL)
    return hsv


# --------------------------------------------------------------------------
# Steps
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class _Split:
    """``G = (As, Bs, Cs, 0) + (Au, Bu, Cu, D)``; As upper quasi-triangular."""

    As: np.ndarray
    Bs: np.ndarray
    Cs: np.ndarray
    Au: np.ndarray
    Bu: np.ndarray
    Cu: np.ndarray
    n_near_axis: int


def _additive_split(A: np.ndarray, B: np.ndarray, C: np.ndarray, alpha: float) -> _Split:
    """Stable/anti-stable additive decomposition.

    Ordered real Schur form ``Q^T A Q = [[T11, T12], [0, T22]]`` with the
    poles ``Re < -alpha`` in ``T11``; then ``T11 Y - Y T22 = -T12`` (LAPACK
    DTRSYL on the triangular blocks) gives the block-diagonalising
    ``W = [[I, Y], [0, I]]``, so ``x = Q W [xs; xu]`` and::

        As = T11,  Bs = B1 - Y B2,  Cs = C1
        Au = T22,  Bu = B2,         Cu = C1 Y + C2

    with ``[B1; B2] = Q^T B``, ``[C1, C2] = C Q``.  The Sylvester equation is
    well conditioned when the two spectra are well separated; a pole close to
    ``-alpha`` on either side makes it less so (its scale factor is checked).
    """
    n = A.shape[0]
    if n == 0:
        z = np.zeros((0, 0))
        return _Split(z, B, C, z, B, C, 0)
    T, Q, k = sla.schur(A, output="real", sort=lambda re, im: re < -alpha)
    eig_u = np.linalg.eigvals(T[k:, k:]) if k < n else np.zeros(0)
    n_near = int(np.sum(eig_u.real < 0))
    QtB = Q.T @ B
    CQ = C @ Q
    if k in (0, n):
        Y = np.zeros((k, n - k))
    else:
        Y, scale, info = lapack.dtrsyl(T[:k, :k], T[k:, k:], -T[:k, k:], isgn=-1)
        if info < 0 or scale <= 0:
            raise NumericalError(
                "stable/unstable split failed: Sylvester equation (DTRSYL) "
                f"returned info={info}, scale={scale}"
            )
        Y = Y / scale
    return _Split(
        As=T[:k, :k],
        Bs=QtB[:k] - Y @ QtB[k:],
        Cs=CQ[:, :k],
        Au=T[k:, k:],
        Bu=QtB[k:],
        Cu=CQ[:, :k] @ Y + CQ[:, k:],
        n_near_axis=n_near,
    )


def _balance_stable(
    As: np.ndarray, Bs: np.ndarray, Cs: np.ndarray, r_wanted: int, hsv_tol: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Square-root balanced truncation of a stable, triangular ``(As, Bs, Cs)``.

    Gramians ``P = Lc Lc^T`` (``As P + P As^T + Bs Bs^T = 0``) and
    ``Q = Lo Lo^T`` (``As^T Q + Q As + Cs^T Cs = 0``) come as Cholesky factors
    from Hammarling's method (SLICOT SB03OD, fed the Schur form we already
    have).  With the SVD ``Lo^T Lc = U diag(sigma) V^T`` the projections
    ``Tl = S^-1/2 U1^T Lo^T`` and ``Tr = Lc V1 S^-1/2`` (``Tl Tr = I``) give
    the balanced truncated system ``(Tl As Tr, Tl Bs, Cs Tr)``.

    Returns the Hankel singular values ``sigma`` and ``Tl`` (r, k), ``Tr`` (k, r).
    """
    k = As.shape[0]
    if k == 0:
        return np.zeros(0), np.zeros((0, 0)), np.zeros((0, 0))
    Lc = _gramian_factor(As, Bs, controllability=True)
    Lo = _gramian_factor(As, Cs.T, controllability=False)
    U, hsv, Vt = np.linalg.svd(Lo.T @ Lc)
    nonzero = int(np.sum(hsv > hsv_tol * hsv[0])) if hsv[0] > 0 else 0
    r = max(0, min(r_wanted, nonzero))
    s_half_inv = 1.0 / np.sqrt(hsv[:r])
    Tl = s_half_inv[:, None] * (U[:, :r].T @ Lo.T)
    Tr = (Lc @ Vt[:r].T) * s_half_inv[None, :]
    return hsv, Tl, Tr


def _gramian_factor(T: np.ndarray, F: np.ndarray, controllability: bool) -> np.ndarray:
    """Cholesky factor ``L`` of a gramian of the quasi-triangular stable ``T``.

    ``controllability``: ``T P + P T^T + F F^T = 0``; otherwise
    ``T^T Q + Q T + F F^T = 0`` (``F = C^T``).  Returns ``L`` (k, k) with
    gramian ``L L^T``.
    """
    k = T.shape[0]
    width = F.shape[1]
    if width == 0 or not np.any(F):
        return np.zeros((k, k))
    if width > k:
        # Only F F^T matters: replace F by a k x k factor with the same product.
        F = np.linalg.qr(F.T, mode="r").T
        width = k
    # SB03OD wants a k x k work array holding the factor (zero-padded).
    pad = np.zeros((k, k))
    if controllability:
        pad[:, :width] = F
        trans = "T"  # op(T) = T^T in SLICOT's form: T X + X T^T = -F F^T
    else:
        pad[:width, :] = F.T
        trans = "N"  # T^T X + X T = -F F^T, X = U^T U
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a near-singular equation is an error here
        try:
            Ufac, scale, _ = sb03od(k, width, T.copy(), np.eye(k), pad, "C", fact="F", trans=trans)
        except Exception as exc:  # slycot's own error and warning classes
            which = "controllability" if controllability else "observability"
            raise NumericalError(
                f"Lyapunov equation for the {which} gramian failed (SB03OD): {exc}"
            ) from exc
    Ufac = np.triu(Ufac) / scale
    return Ufac if controllability else Ufac.T
