"""The p-k method with the exact Theodorsen function: the independent check.

Unlike the state-space model, no rational approximation of ``C(k)`` is used:
at each trial frequency the exact loads (`core.aero.flap_loads.section_loads`)
are evaluated at ``k = omega b / U`` and split into a stiffness part
(real) and a damping part (imaginary / omega); the eigenvalue of the branch
is iterated until its frequency reproduces ``k``.  On the stability boundary
(zero damping) the p-k solution is exact, so its flutter speed differs from
the state-space one only by the error of the rational ``C``.  Divergence is
the static problem ``(K - F(0)) v = 0`` with the exact steady loads.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from core.aero import Basis, section_loads
from core.errors import NumericalError


def _aero_matrix(basis: Basis, k: float, *, half_chord: float, rho: float, U: float):
    loads = section_loads(k, half_chord=half_chord, rho=rho, speed=U)[:, :2]
    return np.asarray(basis.project(loads))


def pk_eigenvalue(
    basis: Basis,
    U: float,
    omega: float,
    *,
    half_chord: float,
    rho: float,
    tol: float = 1e-9,
    max_iter: int = 100,
) -> complex:
    """The converged p-k eigenvalue of the branch near frequency `omega` (rad/s)."""
    M, C, K = (np.asarray(x) for x in (basis.M, basis.C, basis.K))
    n = basis.size
    target = 1j * omega
    for _ in range(max_iter):
        F = _aero_matrix(basis, omega * half_chord / U, half_chord=half_chord, rho=rho, U=U)
        stiffness = K - F.real
        damping = C - F.imag / omega
        A = np.block(
            [
                [np.zeros((n, n)), np.eye(n)],
                [-np.linalg.solve(M, stiffness), -np.linalg.solve(M, damping)],
            ]
        )
        values = np.linalg.eigvals(A)
        values = values[values.imag > 1e-9]
        if len(values) == 0:
            raise NumericalError(f"p-k: the branch near {omega:.4g} rad/s has no frequency left")
        p = values[np.argmin(np.abs(values - target))]
        if abs(p.imag - omega) <= tol * omega:
            return complex(p)
        omega, target = float(p.imag), p
    raise NumericalError(f"p-k iteration did not converge at U = {U:g} m/s")


def pk_flutter(
    basis: Basis, speed: float, omega: float, *, half_chord: float, rho: float, tol: float = 1e-3
) -> tuple[float, float]:
    """Flutter speed (m/s) and frequency (Hz) of the branch crossing near (`speed`, `omega`)."""

    def damping(U: float) -> float:
        return pk_eigenvalue(basis, U, omega, half_chord=half_chord, rho=rho).real

    low, high = speed * 0.98, speed * 1.02
    for _ in range(20):
        if damping(low) < 0 < damping(high):
            break
        low, high = low * 0.97, high * 1.03
    else:
        raise NumericalError(f"p-k found no flutter crossing near {speed:.2f} m/s")
    U = brentq(damping, low, high, xtol=tol)
    p = pk_eigenvalue(basis, U, omega, half_chord=half_chord, rho=rho)
    return float(U), float(p.imag / (2 * np.pi))


def static_divergence(basis: Basis, *, half_chord: float, rho: float) -> list[float]:
    """Divergence speeds (m/s, ascending) from ``K v = U^2 F0 v`` with exact steady loads."""
    F0 = _aero_matrix(basis, 0.0, half_chord=half_chord, rho=rho, U=1.0).real
    values = np.linalg.eigvals(np.linalg.solve(np.asarray(basis.K), F0))
    positive = sorted(1 / v.real for v in values if v.real > 1e-12 and abs(v.imag) < 1e-9)
    return [float(np.sqrt(x)) for x in positive]
