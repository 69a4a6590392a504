"""Normalised coprime factor robust stabilisation (Glover-McFarlane): the two
Riccati equations, ``gamma_min``, the normalised coprime factors and the
controller synthesis `ncfsyn`.

Everything here uses the paper's **positive feedback** convention, ``u = K y``
(``docs/conventions.md``, "Feedback convention"; MATLAB's ``ncfsyn`` and
SLICOT ``SB10ID`` use it too).  A controller made here must be connected with
positive feedback; a negative-feedback tool needs ``-K``.

The smallest robustness index (`core.control.robustness.robustness_index`,
paper eq. 54) any controller can reach is ``gamma_min = sqrt(1 + lambda_max(X
Z))``, with ``X`` and ``Z`` the stabilising solutions of the two normalised
coprime factor Riccati equations (McFarlane & Glover 1992; the equations are
written out in `ncf_riccati` and ``docs/method-control.md`` section 3).

The method, the central controller and the treatment of the optimal
(descriptor) case are written down in ``docs/method-control.md`` sections
3-5.

Plants are ``control.StateSpace`` objects or raw ``(A, B, C, D)`` tuples
(`core.control.systems`): ``m`` inputs (flap angles, rad), ``p`` outputs (deck
pitch, rad), time in s.  Every algorithm is dense and O(n^3).
"""

from __future__ import annotations

import math
import numbers
import threading
import warnings
from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike
from slycot import sb02md

from core.control.systems import SystemLike, as_abcd, continuous_ss
from core.errors import InputError, NumericalError, Problem
from core.plant import Plant
from core.progress import check_cancel

_EPS = np.finfo(float).eps

#: Relative residual above which a Riccati solution is rejected.
_RICCATI_RTOL = 1e-6  # backward error; lightly controllable high modes of FE plants reach 1e-7

#: Relative size (to the largest) below which a singular value of the
#: descriptor matrix ``E_K = L^T`` counts as zero.
DEFAULT_RANK_TOL = 1e-9


# --------------------------------------------------------------------------
# The two Riccati equations and gamma_min
# --------------------------------------------------------------------------


def ncf_riccati(
    A: ArrayLike,
    B: ArrayLike,
    C: ArrayLike,
    D: ArrayLike,
    *,
    cancel: threading.Event | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Solve the normalised coprime factor Riccati equations (D may be non-zero).

    With ``R = I + D D^T``, ``S = I + D^T D`` and ``Abar = A - B S^-1 D^T C``::

        Abar^T X + X Abar - X B S^-1 B^T X + C^T R^-1 C = 0   (control)
        Abar Z + Z Abar^T - Z C^T R^-1 C Z + B S^-1 B^T = 0   (filter)

    Parameters
    ----------
    A, B, C, D : array_like
        Plant matrices, shapes (n, n), (n, m), (p, n), (p, m).
    cancel : threading.Event, optional
        Checked before each equation (`core.errors.Cancelled`).

    Returns
    -------
    X, Z : ndarray, shape (n, n)
        The symmetric positive semidefinite stabilising solutions:
        ``Abar - B S^-1 B^T X`` and ``Abar - Z C^T R^-1 C`` are stable.

    Raises
    ------
    NumericalError
        The plant is not stabilisable from its inputs or not detectable from
        its outputs (the message names the offending eigenvalues), or the
        solver failed (residual, symmetry, definiteness or stability check).
    """
    A, B, C, D = as_abcd((A, B, C, D))
    n, m = B.shape
    p = C.shape[0]
    if n == 0:
        return np.zeros((0, 0)), np.zeros((0, 0))
    R = np.eye(p) + D @ D.T
    S = np.eye(m) + D.T @ D
    Abar = A - B @ np.linalg.solve(S, D.T @ C)
    # The filter equation is the control equation of the dual plant.
    check_cancel(cancel)
    X = _solve_care(Abar, B, C.T @ np.linalg.solve(R, C), S, A, B, "control (X)", "B")
    check_cancel(cancel)
    Z = _solve_care(Abar.T, C.T, B @ np.linalg.solve(S, B.T), R, A.T, C.T, "filter (Z)", "C")
    return X, Z


def _solve_care(
    a: np.ndarray,
    b: np.ndarray,
    q: np.ndarray,
    r: np.ndarray,
    a_plant: np.ndarray,
    b_plant: np.ndarray,
    name: str,
    which: str,
) -> np.ndarray:
    """Solve ``a^T X + X a - X b r^-1 b^T X + q = 0`` and check the answer.

    SLICOT SB02MD (ordered real Schur form of the 2n x 2n Hamiltonian, on
    the balanced equation: `_care_sb02md`) is tried first: 4 times faster
    than scipy's extended-pencil QZ at n = 144 (36 against 157 ms).  scipy's
    balanced solver is the fallback when SB02MD fails or its answer does not
    pass the checks.  ``a_plant``/``b_plant`` are only
    used to explain a failure (a PBH test on the plant's ``(A, B)`` or
    ``(A^T, C^T)``).
    """
    G = b @ np.linalg.solve(r, b.T)
    G = 0.5 * (G + G.T)
    problem = ""
    try:
        X, closed = _care_sb02md(a, G, q)
        problem = _care_problem(a, G, q, X, closed)
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        problem = str(exc)
    if problem:
        try:
            X = sla.solve_continuous_are(a, b, q, r)
            problem = _care_problem(a, G, q, X, None)
        except (np.linalg.LinAlgError, ValueError) as exc:
            problem = str(exc)
    if problem:
        reason = _pbh_diagnosis(a_plant, b_plant, which)
        raise NumericalError(
            f"{name} Riccati equation has no valid stabilising solution: {reason or problem}"
        )
    return 0.5 * (X + X.T)


def _symplectic_scaling(a: np.ndarray, G: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Powers of 2 ``d`` for which ``diag(d, 1/d)`` balances the Hamiltonian of the equation.

    The recipe of scipy's ``solve_continuous_are`` (Benner 1997): balance
    ``|[[a, G], [q, a^T]]|`` without its diagonal, then keep the symplectic
    part of the scaling.  Powers of 2 scale exactly in floating point.
    """
    n = a.shape[0]
    M = np.abs(np.block([[a, G], [q, a.T]]))
    np.fill_diagonal(M, 0.0)
    _, (scale, _) = sla.matrix_balance(M, permute=False, separate=True)
    return 2.0 ** np.round((np.log2(scale[n:]) - np.log2(scale[:n])) / 2)


def _care_sb02md(a: np.ndarray, G: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """SLICOT SB02MD on the balanced equation; returns X and the closed-loop
    eigenvalues of ``a - G X``.

    The bridge plants' ``X`` (about 1e-8) and ``Z`` (about 1e10) are so far
    apart that SB02MD's answer on the raw equation failed the residual check
    on every bridge plant measured (relative residual 2e-4), so each equation
    was solved a second time by scipy.  On the equation in the coordinates
    ``x = d * x_s`` (``a_s = D a D^-1``, ``G_s = D G D``, ``q_s = D^-1 q
    D^-1``, ``X = D X_s D``, ``D = diag(d)``, `_symplectic_scaling`) it passes
    on all 66 equations of ``benchmarks/design_profile.py``, and its X is
    closer to the Newton-refined solution than scipy's (8e-9 against 4e-6
    relative).  The closed-loop eigenvalues are those of a similar matrix.
    """
    n = a.shape[0]
    d = _symplectic_scaling(a, G, q)
    a_s, G_s, q_s = d[:, None] * a / d, d[:, None] * G * d, q / d[:, None] / d
    with warnings.catch_warnings():
        # Its warnings (ill-conditioning) are judged by our own checks instead.
        warnings.simplefilter("ignore")
        X, _rcond, w, _S, _U, _A = sb02md(n, a_s, G_s, q_s, "C", scal="G")
    return d[:, None] * X * d, np.asarray(w[:n])


def _care_problem(
    a: np.ndarray, G: np.ndarray, q: np.ndarray, X: np.ndarray, closed: np.ndarray | None
) -> str:
    """Why ``X`` is not an acceptable stabilising solution, or "" if it is.

    Checks: finite, relative residual below ``_RICCATI_RTOL`` (backward-error
    style, scaled by the size of each term), symmetric positive semidefinite,
    and ``a - G X`` stable (``closed``: its eigenvalues, if already known).
    """
    if not np.all(np.isfinite(X)):
        return "solution is not finite"
    Xs = 0.5 * (X + X.T)
    residual = a.T @ Xs + Xs @ a - Xs @ G @ Xs + q
    nx = np.linalg.norm(Xs, 1)
    scale = 2 * np.linalg.norm(a, 1) * nx + nx**2 * np.linalg.norm(G, 1) + np.linalg.norm(q, 1)
    rel = np.linalg.norm(residual, 1) / max(scale, np.finfo(float).tiny)
    if rel > _RICCATI_RTOL:
        return f"relative residual {rel:.1e} > {_RICCATI_RTOL:.0e}"
    if np.linalg.norm(X - X.T, 1) > 1e-8 * max(nx, 1.0):
        return "solution is not symmetric"
    eig_x = np.linalg.eigvalsh(Xs)
    if eig_x[0] < -1e-8 * max(1.0, eig_x[-1]):
        return f"solution is not positive semidefinite (eigenvalue {eig_x[0]:.3e})"
    if closed is None:
        closed = np.linalg.eigvals(a - G @ Xs)
    worst = closed[np.argmax(closed.real)]
    if worst.real >= 0:
        return f"solution is not stabilising (closed-loop eigenvalue {worst:.4g})"
    return ""


def _pbh_diagnosis(A: np.ndarray, B: np.ndarray, which: str) -> str:
    """Explain an unstabilisable ``(A, B)`` by the PBH rank test, or return "".

    ``which`` is ``"B"`` (stabilisability from the inputs) or ``"C"``
    (detectability, ``A``/``B`` being the transposed plant ``A^T``/``C^T``).
    Only eigenvalues with ``Re >= 0`` are tested: one SVD each, used on the
    failure path only.
    """
    n = A.shape[0]
    scale = max(np.linalg.norm(A, 2), np.linalg.norm(B, 2), 1.0)
    bad = []
    for lam in np.linalg.eigvals(A):
        if lam.real < -1e-10 * scale:
            continue
        sv = np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)
        if sv[-1] < 1e-8 * scale:
            bad.append(lam)
    if not bad:
        return ""
    what = "stabilisable from its inputs" if which == "B" else "detectable from its outputs"
    lams = ", ".join(f"{lam:.4g}" for lam in bad[:6])
    return f"plant is not {what}: eigenvalue(s) {lams} with Re >= 0 fail the PBH rank test"


def _gamma_min_xz(X: np.ndarray, Z: np.ndarray) -> float:
    """``sqrt(1 + lambda_max(X Z))`` through a symmetric eigenproblem.

    ``X Z`` is similar to ``W^T X W`` with ``Z = W W^T``, which is symmetric,
    so its eigenvalues come out real and accurate (no complex round-off).
    """
    if X.size == 0:
        return 1.0
    d, V = np.linalg.eigh(Z)
    W = V * np.sqrt(np.clip(d, 0.0, None))
    lam = np.linalg.eigvalsh(W.T @ X @ W)
    return math.sqrt(1.0 + max(lam[-1], 0.0))


def gamma_min(plant: SystemLike, *, cancel: threading.Event | None = None) -> float:
    """Smallest robustness index any controller can achieve on ``plant``.

    Parameters
    ----------
    plant : control.StateSpace or (A, B, C, D)
        Continuous-time plant, stabilisable and detectable.

    Returns
    -------
    float
        ``gamma_min = sqrt(1 + lambda_max(X Z)) = (1 - ||[N M]||_H^2)^(-1/2) >= 1``.

    Raises
    ------
    NumericalError
        As :func:`ncf_riccati`.
    """
    X, Z = ncf_riccati(*as_abcd(plant), cancel=cancel)
    return _gamma_min_xz(X, Z)


def normalized_left_coprime(plant: SystemLike) -> tuple[ct.StateSpace, ct.StateSpace]:
    """Normalised left coprime factors ``P = M^-1 N`` (paper eq. 50-51).

    ``H = -(B D^T + Z C^T) R^-1``; both factors share ``A + H C`` (stable) and
    the output matrix ``R^-1/2 C``::

        N = (A + H C, B + H D, R^-1/2 C, R^-1/2 D)
        M = (A + H C, H,       R^-1/2 C, R^-1/2)

    so that ``M M~ + N N~ = I`` on the imaginary axis.

    Returns
    -------
    N : StateSpace, p outputs, m inputs
    M : StateSpace, p outputs, p inputs
    """
    A, B, C, D = as_abcd(plant)
    _, Z = ncf_riccati(A, B, C, D)
    p = C.shape[0]
    R = np.eye(p) + D @ D.T
    H = -np.linalg.solve(R, D @ B.T + C @ Z).T  # R is symmetric
    d, V = np.linalg.eigh(R)
    R_half_inv = (V / np.sqrt(d)) @ V.T
    AH = A + H @ C
    N = continuous_ss(AH, B + H @ D, R_half_inv @ C, R_half_inv @ D)
    M = continuous_ss(AH, H, R_half_inv @ C, R_half_inv)
    return N, M


# --------------------------------------------------------------------------
# Controller synthesis
# --------------------------------------------------------------------------


def ncfsyn(
    plant: SystemLike,
    factor: float = 1.1,
    *,
    rank_tol: float = DEFAULT_RANK_TOL,
    cancel: threading.Event | None = None,
) -> tuple[ct.StateSpace, float, float]:
    """Glover-McFarlane robust stabilising controller (positive feedback).

    Parameters
    ----------
    plant : control.StateSpace, core.plant.Plant or (A, B, C, D)
        Continuous-time plant with n states, m inputs, p outputs; ``D`` may
        be non-zero.  Must be stabilisable and detectable.
    factor : float, default 1.1
        ``gamma = factor * gamma_min``.  ``factor > 1``: the central
        sub-optimal controller, n states.  ``factor == 1``: the optimal
        controller, built in descriptor form and reduced to fewer than n
        states (see ``docs/method-control.md``).
    rank_tol : float, default 1e-9
        Singular values of the descriptor matrix ``E_K = L^T`` below
        ``rank_tol * sigma_max(E_K)`` are treated as zero.  At ``factor == 1``
        at least one is always removed.
    cancel : threading.Event, optional
        Checked between the steps (`core.errors.Cancelled`).

    Returns
    -------
    controller : control.StateSpace
        ``K`` with p inputs (measurements y) and m outputs (commands u), to
        be connected as ``u = K y`` (positive feedback, as MATLAB's
        ``ncfsyn``).  Its inputs carry the plant's output names and its
        outputs the plant's input names (python-control's ``y[i]``, ``u[i]``
        for raw matrices), its states ``xk1, xk2, ...``, so that
        ``control.feedback(P, K, sign=+1)`` or ``control.interconnect``
        connects it by name.
    gamma : float
        The level the controller is designed for, ``factor * gamma_min``: a
        guaranteed bound.  The achieved `core.control.robustness.robustness_index` is
        ``<= gamma`` and, like that of any central H-infinity controller,
        usually a little lower (0.5-3 % at ``factor = 1.1`` in the tests);
        at ``factor == 1`` it equals ``gamma_min``.
    gamma_min : float
        The optimal robustness index of the plant.

    Raises
    ------
    InputError
        Naming ``factor`` (not a number, ``< 1`` or not finite) or
        ``plant`` (another type than a system, or an invalid one).
    NumericalError
        Riccati failure (plant not stabilisable/detectable), or an optimal
        controller with impulsive (improper) modes.
    """
    found = ncf_synthesis(plant, factor, rank_tol=rank_tol, cancel=cancel)
    return found.controller, found.gamma, found.gamma_min


@dataclass(frozen=True)
class Synthesis:
    """`ncfsyn`'s controller and levels, with the Riccati solutions it came from.

    ``central``: the controller is the central one with the plant's n states
    (``factor > 1`` and nothing deflated), whose achieved index
    `core.control.central.central_index` computes from ``X`` and ``Z``.
    """

    controller: ct.StateSpace
    gamma: float
    gamma_min: float
    X: np.ndarray
    Z: np.ndarray
    central: bool


def ncf_synthesis(
    plant: SystemLike,
    factor: float = 1.1,
    *,
    rank_tol: float = DEFAULT_RANK_TOL,
    cancel: threading.Event | None = None,
) -> Synthesis:
    """`ncfsyn` (same arguments and errors), returning a `Synthesis`."""
    if isinstance(factor, bool) or not isinstance(factor, numbers.Real):
        raise InputError(Problem("factor", f"must be a number >= 1, got {factor!r}"))
    if not (math.isfinite(factor) and factor >= 1.0):
        raise InputError(Problem("factor", f"must be >= 1, got {factor}"))
    A, B, C, D = as_abcd(plant, "plant")
    inputs, outputs = _signal_names(plant, B.shape[1], C.shape[0])
    X, Z = ncf_riccati(A, B, C, D, cancel=cancel)
    g_min = _gamma_min_xz(X, Z)
    gamma = factor * g_min
    check_cancel(cancel)
    E, Ad, Bd, Ck, Dk = _descriptor_central(A, B, C, D, X, Z, gamma)
    check_cancel(cancel)
    Ar, Br, Cr, Dr = _deflate_descriptor(E, Ad, Bd, Ck, Dk, rank_tol, force=factor == 1.0)
    controller = ct.ss(
        Ar,
        Br,
        Cr,
        Dr,
        dt=0,
        inputs=outputs,
        outputs=inputs,
        states=[f"xk{i + 1}" for i in range(Ar.shape[0])],
    )
    central = factor > 1.0 and Ar.shape[0] == A.shape[0]
    return Synthesis(controller, gamma, g_min, X, Z, central)


def _signal_names(plant: SystemLike, m: int, p: int) -> tuple[list[str], list[str]]:
    """The plant's ``(input names, output names)``; python-control's defaults for raw matrices."""
    if isinstance(plant, Plant):
        return list(plant.input_names), list(plant.output_names)
    if isinstance(plant, ct.InputOutputSystem):
        return list(plant.input_labels), list(plant.output_labels)
    return [f"u[{i}]" for i in range(m)], [f"y[{i}]" for i in range(p)]


def state_feedback(B: np.ndarray, C: np.ndarray, D: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``F = -S^-1 (D^T C + B^T X)``, ``S = I + D^T D``: the central controller's state
    feedback (m, n), from the control Riccati solution ``X``."""
    S = np.eye(B.shape[1]) + D.T @ D
    return -np.linalg.solve(S, D.T @ C + B.T @ X)


def _descriptor_central(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    X: np.ndarray,
    Z: np.ndarray,
    gamma: float,
) -> tuple[np.ndarray, ...]:
    """Central controller in descriptor form ``E x' = Ad x + Bd y, u = Ck x + Dk y``.

    Multiplying the state equation of the central controller
    (``docs/method-control.md`` section 4) by ``L^T`` removes the inverse
    that does not exist at ``gamma_min``::

        E  = L^T = (1 - gamma^2) I + Z X
        Ad = L^T (A + B F) + gamma^2 Z C^T (C + D F)
        Bd = gamma^2 Z C^T,   Ck = B^T X,   Dk = -D^T
        F  = -S^-1 (D^T C + B^T X)
    """
    n = A.shape[0]
    F = state_feedback(B, C, D, X)
    E = (1.0 - gamma**2) * np.eye(n) + Z @ X
    ZCt = Z @ C.T
    Ad = E @ (A + B @ F) + gamma**2 * ZCt @ (C + D @ F)
    Bd = gamma**2 * ZCt
    return E, Ad, Bd, B.T @ X, -D.T.copy()


def _deflate_descriptor(
    E: np.ndarray,
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    rank_tol: float,
    force: bool,
) -> tuple[np.ndarray, ...]:
    """Turn ``E x' = A x + B y, u = C x + D y`` into a standard state space.

    With the SVD ``E = U diag(s1, 0) V^T`` and ``x = V [x1; x2]``, the rows
    ``U^T`` split the equations into ``s1 x1' = A11 x1 + A12 x2 + B1 y`` and
    the algebraic ``0 = A21 x1 + A22 x2 + B2 y``; eliminating ``x2`` (the
    non-dynamic part) leaves ``rank(E)`` states.  ``force`` removes at least
    the smallest singular value (E is singular in exact arithmetic at
    gamma_min, but round-off leaves a tiny non-zero value).
    """
    n = E.shape[0]
    if n == 0:
        return A, B, C, D
    U, s, Vt = np.linalg.svd(E)
    r = int(np.sum(s > rank_tol * s[0]))
    if force:
        r = min(r, n - 1)
    At = U.T @ A @ Vt.T
    Bt = U.T @ B
    Ct = C @ Vt.T
    if r < n:
        A22 = At[r:, r:]
        if np.linalg.cond(A22) > 1.0 / (1e3 * _EPS):
            raise NumericalError(
                "optimal controller is improper: the algebraic part of its descriptor "
                f"form is singular ({n - r} singular direction(s) of E_K); use factor > 1"
            )
        # Eliminate x2 = -A22^-1 (A21 x1 + B2 y) with one LU of A22.
        lu = sla.lu_factor(A22)
        elim = sla.lu_solve(lu, np.hstack([At[r:, :r], Bt[r:]]))
        Ared = At[:r, :r] - At[:r, r:] @ elim[:, :r]
        Bred = Bt[:r] - At[:r, r:] @ elim[:, r:]
        Cred = Ct[:, :r] - Ct[:, r:] @ elim[:, :r]
        Dred = D - Ct[:, r:] @ elim[:, r:]
    else:
        Ared, Bred, Cred, Dred = At, Bt, Ct, D
    # The remaining E is diag(s1): divide its rows out.
    s1 = s[:r, None]
    return Ared / s1, Bred / s1, Cred, Dred


__all__ = [
    "DEFAULT_RANK_TOL",
    "gamma_min",
    "ncf_riccati",
    "ncfsyn",
    "normalized_left_coprime",
]
