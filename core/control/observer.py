"""The observer form of the Glover-McFarlane central controller: the form whose
gains can be interpolated along the wind speed (`core.control.schedule`).

At one plant ``(A, B, C, D)`` and level ``gamma = factor * gamma_min``
(``docs/method-schedule.md`` section 2; McFarlane & Glover 1990, Sefton &
Glover 1990)::

    xi' = (A + B F) xi + H nu,     u = F xi + D^T nu,     nu = (C + D F) xi - y
    F = -S^-1 (D^T C + B^T X),     H = gamma^2 (L^T)^-1 Z C^T,   L^T = (1 - gamma^2) I + Z X

with ``X``, ``Z`` the two Riccati solutions (`core.control.coprime.ncf_riccati`).
It equals the central controller exactly (tests), and on its own plant the
closed-loop poles are those of ``A + B F`` and of ``A + (H - B D^T) R^-1 C``
(``R = I + D D^T``): the separation principle (`separation_spectra`).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from core.control.coprime import _gamma_min_xz, ncf_riccati, state_feedback


@dataclass(frozen=True, eq=False)
class ObserverGains:
    """The observer form of the central controller at one design speed.

    ``F`` (m, n) state feedback, ``H`` (n, p) observer gain (module
    docstring); ``gamma_design = factor * gamma_min`` at that speed.
    """

    speed: float
    F: NDArray[np.float64]
    H: NDArray[np.float64]
    gamma_design: float
    gamma_min: float


def observer_gains(
    A: NDArray,
    B: NDArray,
    C: NDArray,
    D: NDArray,
    factor: float,
    speed: float = 0.0,
    cancel: threading.Event | None = None,
) -> ObserverGains:
    """`ObserverGains` of the central controller of ``(A, B, C, D)`` at ``factor * gamma_min``.

    Raises `NumericalError` when the Riccati equations have no stabilising
    solution (the plant is not stabilisable or not detectable).
    """
    X, Z = ncf_riccati(A, B, C, D, cancel=cancel)
    g_min = _gamma_min_xz(X, Z)
    gamma = factor * g_min
    F, H = central_gains(B, C, D, X, Z, gamma)
    return ObserverGains(float(speed), F, H, float(gamma), float(g_min))


def central_gains(
    B: NDArray, C: NDArray, D: NDArray, X: NDArray, Z: NDArray, gamma: float
) -> tuple[NDArray, NDArray]:
    """``(F, H)`` of the observer form at level ``gamma`` (> gamma_min) from the two
    Riccati solutions: ``F = -S^-1 (D^T C + B^T X)``, ``H = gamma^2 (L^T)^-1 Z C^T``."""
    Lt = (1.0 - gamma**2) * np.eye(X.shape[0]) + Z @ X
    return state_feedback(B, C, D, X), np.linalg.solve(Lt, gamma**2 * (Z @ C.T))


def observer_controller(
    A: NDArray, B: NDArray, C: NDArray, D: NDArray, F: NDArray, H: NDArray
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """``(Ak, Bk, Ck, Dk)`` of the observer-form controller (positive feedback ``u = K y``)."""
    CF = C + D @ F
    return A + B @ F + H @ CF, -H, F + D.T @ CF, -D.T.copy()


def separation_spectra(
    A: NDArray, B: NDArray, C: NDArray, D: NDArray, F: NDArray, H: NDArray
) -> NDArray[np.complex128]:
    """The closed-loop poles of the observer-form controller on its own model."""
    R = np.eye(C.shape[0]) + D @ D.T
    observer = A + (H - B @ D.T) @ np.linalg.solve(R, C)
    return np.concatenate([np.linalg.eigvals(A + B @ F), np.linalg.eigvals(observer)])


__all__ = [
    "ObserverGains",
    "central_gains",
    "observer_controller",
    "observer_gains",
    "separation_spectra",
]
