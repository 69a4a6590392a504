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

from core.control.observer import central_gains, separation_spectra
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
    return _central(A, B, C, D, X, Z, gamma)[2]


def _central(A, B, C, D, X, Z, gamma) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
    """The observer form's ``F`` and ``H`` (`central_gains`) and `central_loop`'s system."""
    n = A.shape[0]
    eye = np.eye(n)
    F, H = central_gains(B, C, D, X, Z, gamma)
    R = np.eye(C.shape[0]) + D @ D.T
    R_inv = np.linalg.inv(R)
    Hb = (H - B @ D.T) @ R_inv
    ZX = Z @ X
    T = gamma**2 * np.linalg.inv(eye + ZX)
    w, V = np.linalg.eigh(R)
    R_half, R_minus_half = (V * np.sqrt(w)) @ V.T, (V / np.sqrt(w)) @ V.T
    DtR = D.T @ R_inv
    loop = (
        A + Hb @ C,
        # (L^T)^-1 (I + Z X) Z C^T R^-1 R^1/2, as L^T and I + Z X commute
        (eye + ZX) @ H @ R_inv @ R_half / gamma**2,
        np.vstack([-F @ T - DtR @ C, R_inv @ C - (C + D @ F) @ T]),
        np.vstack([-DtR @ R_half, R_minus_half]),
    )
    return F, H, loop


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
    F, H, loop = _central(A, B, C, D, X, Z, gamma)
    if not stable_spectrum(separation_spectra(A, B, C, D, F, H)):
        return math.inf
    check_cancel(cancel)
    return hinf_norm(loop)


__all__ = ["central_index", "central_loop"]
