"""The closed loop of a plant with a controller and its robustness index.

With positive feedback ``u = K y`` (``docs/conventions.md``, "Feedback
convention") the robustness index is (paper eq. 54)::

    gamma = || [K; I] (I - P K)^-1 [P  I] ||_inf  >= 1,

``math.inf`` when the loop is unstable; the normalised coprime stability
margin is ``epsilon = 1 / gamma``.  Norms are SLICOT AB13DD's (no frequency
grid).  The closed-loop formulas and the four blocks are in
``docs/method-control.md`` section 2; the generalised plant of the
``hinfsyn`` cross-check in section 8.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.linalg as sla
from slycot import ab13dd

from core.control.systems import SystemLike, as_abcd, continuous_ss
from core.errors import InputError, NumericalError
from core.progress import check_cancel
from core.result import Result

_EPS = np.finfo(float).eps

#: Condition number of ``I - D_P D_K`` above which the loop is ill-posed.
_ILL_POSED_COND = 1e12


def closed_loop(plant: SystemLike, controller: SystemLike) -> ct.StateSpace:
    """State space of ``[K; I] (I - P K)^-1 [P  I]`` (positive feedback).

    Inputs ``w = [w1; w2]``: a disturbance added to the plant input (m) and
    one added to the plant output (p).  Outputs ``[u; y]``: the controller's
    command (m) and the measured plant output (p).  With ``Phi = (I - D Dk)^-1``::

        y  = Phi [C, D Ck] xi + Phi [D, I] w           =: Cy xi + Dy w
        u  = [0, Ck] xi + Dk y                         =: Cu xi + Du w
        xi' = diag(A, Ak) xi + [B; 0] (u + w1) + [0; Bk] y

    The blocks of the transfer function are ``[[K S P, K S], [S P, S]]``
    with ``S = (I - P K)^-1``.

    Parameters
    ----------
    plant : control.StateSpace or (A, B, C, D)
        n states, m inputs, p outputs.
    controller : control.StateSpace or (Ak, Bk, Ck, Dk)
        nk states, p inputs, m outputs.

    Returns
    -------
    control.StateSpace
        n + nk states (plant first), m + p inputs, m + p outputs.

    Raises
    ------
    NumericalError
        ``I - D Dk`` singular (an ill-posed loop).
    InputError
        Controller dimensions that do not fit the plant.
    """
    return continuous_ss(*_closed_loop_abcd(plant, controller))


def _closed_loop_abcd(plant: SystemLike, controller: SystemLike) -> tuple[np.ndarray, ...]:
    A, B, C, D = as_abcd(plant)
    Ak, Bk, Ck, Dk = as_abcd(controller)
    n, m = B.shape
    p = C.shape[0]
    nk = Ak.shape[0]
    if Dk.shape != (m, p):
        raise InputError(
            f"controller: must have {p} inputs and {m} outputs for this plant, "
            f"got {Dk.shape[1]} inputs and {Dk.shape[0]} outputs"
        )
    loop = np.eye(p) - D @ Dk
    if np.linalg.cond(loop) > _ILL_POSED_COND:
        raise NumericalError("closed loop is ill-posed: I - D_P D_K is singular")
    Cy = np.linalg.solve(loop, np.hstack([C, D @ Ck]))
    Dy = np.linalg.solve(loop, np.hstack([D, np.eye(p)]))
    Cu = np.hstack([np.zeros((m, n)), Ck]) + Dk @ Cy
    Du = Dk @ Dy
    Bu = np.vstack([B, np.zeros((nk, m))])  # where u (and w1) enter
    By = np.vstack([np.zeros((n, p)), Bk])  # where y enters the controller
    Acl = sla.block_diag(A, Ak) + Bu @ Cu + By @ Cy
    Bcl = np.hstack([Bu, np.zeros((n + nk, p))]) + Bu @ Du + By @ Dy
    Ccl = np.vstack([Cu, Cy])
    Dcl = np.vstack([Du, Dy])
    return Acl, Bcl, Ccl, Dcl


def _is_stable(A: np.ndarray) -> bool:
    """All eigenvalues strictly in the open left half-plane."""
    if A.size == 0:
        return True
    return stable_spectrum(np.linalg.eigvals(A))


def stable_spectrum(lam: np.ndarray) -> bool:
    """Every eigenvalue in ``lam`` strictly in the open left half-plane (the loop test).

    A pole within round-off of the axis is not stable: its norm is unbounded.
    """
    if lam.size == 0:
        return True
    return bool(np.max(lam.real) < -100 * _EPS * max(1.0, np.max(np.abs(lam))))


def hinf_norm(system: SystemLike, *, tol: float = 1e-10) -> float:
    """H-infinity norm of a stable system by SLICOT AB13DD.

    AB13DD is the Bruinsma-Steinbuch level-set iteration (eigenvalues of a
    Hamiltonian pencil, quadratic convergence), so no frequency grid is
    involved.  Stability is not checked here: for an unstable system this is
    the L-infinity norm.

    Parameters
    ----------
    system : control.StateSpace or (A, B, C, D)
    tol : float
        Relative accuracy of the norm.

    Returns
    -------
    float
        ``sup_w sigma_max(G(jw))``; ``inf`` for a pole on the imaginary axis.
    """
    A, B, C, D = as_abcd(system)
    n, m = B.shape
    p = C.shape[0]
    if m == 0 or p == 0:
        return 0.0
    if n == 0:
        return float(np.linalg.norm(D, 2))
    try:
        gpeak, _ = ab13dd("C", "I", "S", "D", n, m, p, A, np.eye(n), B, C, D, tol)
    except Exception as exc:  # slycot raises its own error classes
        raise NumericalError(f"H-infinity norm computation (AB13DD) failed: {exc}") from exc
    return float(gpeak)


def robustness_index(
    plant: SystemLike, controller: SystemLike, *, cancel: threading.Event | None = None
) -> float:
    """Coprime robustness index ``gamma`` of a plant with a controller (eq. 54).

    ``|| [K; I] (I - P K)^-1 [P  I] ||_inf`` with positive feedback ``u = K y``.

    Parameters
    ----------
    plant : control.StateSpace or (A, B, C, D)
    controller : control.StateSpace or (Ak, Bk, Ck, Dk)
        p inputs, m outputs.
    cancel : threading.Event, optional
        Checked before the stability test and before the norm.

    Returns
    -------
    float
        ``gamma >= 1``; ``math.inf`` when the closed loop is unstable (by its
        eigenvalues) or ill-posed (``I - D_P D_K`` singular).
    """
    check_cancel(cancel)
    try:
        Acl, Bcl, Ccl, Dcl = _closed_loop_abcd(plant, controller)
    except NumericalError:
        return math.inf
    if not _is_stable(Acl):
        return math.inf
    # one SLICOT call from here (AB13DD holds the interpreter): the last check
    check_cancel(cancel)
    return hinf_norm((Acl, Bcl, Ccl, Dcl))


@dataclass(frozen=True)
class RobustnessBlocks(Result):
    """Infinity norms of the four blocks of ``[K; I] S [P  I]``, ``S = (I - P K)^-1``.

    All are ``inf`` when the loop is unstable or ill-posed.

    Attributes
    ----------
    ks : float
        ``||K S||``: robustness to additive perturbation of the plant.
    s : float
        ``||S||``: additive perturbation of the loop transfer ``P K``.
    ksp : float
        ``||K S P||``: multiplicative perturbation of the controller.
    sp : float
        ``||S P||``: additive perturbation of the controller.
    """

    ks: float
    s: float
    ksp: float
    sp: float

    def to_dict(self) -> dict[str, float]:
        """The four norms keyed ``KS``, ``S``, ``KSP``, ``SP``."""
        return {"KS": self.ks, "S": self.s, "KSP": self.ksp, "SP": self.sp}


def robustness_blocks(plant: SystemLike, controller: SystemLike) -> RobustnessBlocks:
    """Infinity norms of ``KS``, ``S``, ``KSP`` and ``SP`` (paper, after eq. 54).

    The blocks are sub-systems of :func:`closed_loop`: outputs ``u`` (first m)
    or ``y`` (last p), inputs ``w1`` (first m) or ``w2`` (last p).
    """
    try:
        Acl, Bcl, Ccl, Dcl = _closed_loop_abcd(plant, controller)
    except NumericalError:
        return RobustnessBlocks(math.inf, math.inf, math.inf, math.inf)
    if not _is_stable(Acl):
        return RobustnessBlocks(math.inf, math.inf, math.inf, math.inf)
    m = as_abcd(plant)[1].shape[1]
    u_rows, y_rows = slice(0, m), slice(m, None)
    w1_cols, w2_cols = slice(0, m), slice(m, None)

    def block(rows: slice, cols: slice) -> float:
        return hinf_norm((Acl, Bcl[:, cols], Ccl[rows], Dcl[rows, cols]))

    return RobustnessBlocks(
        ks=block(u_rows, w2_cols),
        s=block(y_rows, w2_cols),
        ksp=block(u_rows, w1_cols),
        sp=block(y_rows, w1_cols),
    )


def generalised_plant(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray):
    """Generalised plant whose lower LFT with u = K y is [K; I](I - P K)^-1 [P I].

    Inputs [w1 (m), w2 (p), u (m)], outputs [z1 = u (m), z2 = y (p), y (p)],
    with y = P (u + w1) + w2::

        x'  = A x + B w1          + B u
        z1  =                        u
        z2  = C x + D w1 + w2     + D u
        y   = C x + D w1 + w2     + D u      (D22 = D)

    python-control's ``hinfsyn`` (SLICOT SB10AD) closes it with the lower LFT
    ``u = K y``: positive feedback, the same convention as ncfsyn, so its
    controller is used without a sign change.
    """
    n, m = B.shape
    p = C.shape[0]
    Bg = np.hstack([B, np.zeros((n, p)), B])
    Cg = np.vstack([np.zeros((m, n)), C, C])
    Dg = np.block(
        [
            [np.zeros((m, m)), np.zeros((m, p)), np.eye(m)],
            [D, np.eye(p), D],
            [D, np.eye(p), D],
        ]
    )
    return ct.ss(A, Bg, Cg, Dg)


__all__ = [
    "RobustnessBlocks",
    "closed_loop",
    "generalised_plant",
    "hinf_norm",
    "robustness_blocks",
    "robustness_index",
]
