"""The achieved robustness index of the central controller, on n states instead of 2n.

The robustness index of a loop (`core.control.robustness.robustness_index`,
positive feedback ``u = K y``) is ``|| [K; I] (I - P K)^-1 [P I] ||_inf``,
the norm of a system with the plant's and the controller's states: 2n for
the central controller of an n-state plant, where SLICOT AB13DD costs about
0.37 s at n = 144.  For the central controller the same number comes from a
system of n states (0.06-0.08 s with its stability check), by two exact steps
(``docs/method-control.md`` section 4):

1. ``[P I] = M~^-1 [N~ M~]`` with the normalised left coprime factors,
   whose ``[N~ M~]`` is co-inner (``[N~ M~] [N~ M~]^* = I`` on the imaginary
   axis), and a co-inner factor on the right does not change the largest
   singular value at any frequency: the index is
   ``|| [K; I] (I - P K)^-1 M~^-1 ||_inf``.
2. In the loop's coordinates (the observer error ``eps`` and the
   controller's estimate ``xhat``) the combination ``xhat + T eps``, ``T =
   gamma^2 (I + Z X)^-1``, is not excited by the input of ``M~^-1``
   (``T (A + Hb C) - (A + B F) T = H R^-1 C`` and ``T (Hb - H) = H R^-1``,
   from the two Riccati equations), so it drops out of the transfer
   function; what is left has the n states of the observer error.

The loop's poles are those of ``A + B F`` and of ``A + Hb C`` (the separation
principle of the observer form, `core.control.observer`), checked before the
norm.  The test (``tests/core/test_central_index.py``) compares the number
with the 2n-state norm on random plants with ``D != 0`` and on the bridge and
section plants.
"""

from __future__ import annotations

import math
import threading

import numpy as np

from core.control.robustness import hinf_norm, stable_spectrum
from core.progress import check_cancel


def central_loop(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    X: np.ndarray,
    Z: np.ndarray,
    gamma: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """An n-state realisation of ``[K; I] (I - P K)^-1 M~^-1`` for the central controller.

    Parameters
    ----------
    A, B, C, D : ndarray
        The plant, shapes (n, n), (n, m), (p, n), (p, m).
    X, Z : ndarray, shape (n, n)
        The stabilising solutions of its two Riccati equations
        (`core.control.coprime.ncf_riccati`).
    gamma : float
        The controller's level, ``> gamma_min``.

    Returns
    -------
    (Ac, Bc, Cc, Dc)
        ``Ac = A + Hb C`` (n, n); p inputs, m + p outputs.
    """
    return _central(A, B, C, D, X, Z, gamma)[1]


def _central(A, B, C, D, X, Z, gamma) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """The state feedback ``F`` and `central_loop`'s system."""
    n, m = B.shape
    p = C.shape[0]
    eye = np.eye(n)
    R, S = np.eye(p) + D @ D.T, np.eye(m) + D.T @ D
    F = -np.linalg.solve(S, D.T @ C + B.T @ X)
    ZX, ZCt = Z @ X, Z @ C.T
    E = (1.0 - gamma**2) * eye + ZX  # L^T: invertible above gamma_min
    R_inv = np.linalg.inv(R)
    Hb = (gamma**2 * np.linalg.solve(E, ZCt) - B @ D.T) @ R_inv
    T = gamma**2 * np.linalg.inv(eye + ZX)
    w, V = np.linalg.eigh(R)
    R_half, R_minus_half = (V * np.sqrt(w)) @ V.T, (V / np.sqrt(w)) @ V.T
    DtR = D.T @ R_inv
    return F, (
        A + Hb @ C,
        np.linalg.solve(E, (eye + ZX) @ ZCt) @ R_inv @ R_half,
        np.vstack([-F @ T - DtR @ C, R_inv @ C - (C + D @ F) @ T]),
        np.vstack([-DtR @ R_half, R_minus_half]),
    )


def central_index(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    X: np.ndarray,
    Z: np.ndarray,
    gamma: float,
    cancel: threading.Event | None = None,
) -> float:
    """The achieved robustness index of the central controller at level ``gamma`` on
    its own plant (arguments as `central_loop`); ``math.inf`` when the loop is not
    stable (numerically)."""
    F, loop = _central(A, B, C, D, X, Z, gamma)
    poles = np.concatenate([np.linalg.eigvals(A + B @ F), np.linalg.eigvals(loop[0])])
    if not stable_spectrum(poles):
        return math.inf
    check_cancel(cancel)
    return hinf_norm(loop)


__all__ = ["central_index", "central_loop"]
