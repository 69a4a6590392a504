"""Theodorsen's circulation function C(k), exact.

Theodorsen's function ``C`` is the lag between the motion of a thin aerofoil
and the circulatory part of its lift (paper section 3.1, eq. 5). It is a ratio
of Bessel functions, so it has no finite state-space form; the aeroelastic
state space (`core.aero.aeroelastic`) therefore uses a *rational*
approximation in the normalised Laplace variable ``s_hat = s b / U``
(`core.aero.rational_c`, `core.aero.circulation_models`).

What this module offers:

- :func:`theodorsen` -- the exact function on the imaginary axis, ``C(k)``.
- :func:`theodorsen_s` -- its analytic continuation ``C(s_hat)`` (modified
  Bessel functions), the function the rational forms approximate.

``docs/method-theodorsen.md`` explains the methods and what was checked in
the paper's printed eq. 11.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.special import hankel2, kve

__all__ = [
    "theodorsen",
    "theodorsen_s",
]


def theodorsen(k: ArrayLike) -> np.ndarray:
    """Exact Theodorsen function ``C(k) = H1(k) / (H1(k) + i H0(k))``.

    ``H0``, ``H1`` are the Hankel functions of the second kind (the Bessel form
    of the paper's eq. 5 is the same function).

    Parameters
    ----------
    k : array_like
        Reduced frequency ``omega b / U`` (dimensionless), any shape.
        ``k = 0`` returns the steady limit 1; ``k < 0`` returns
        ``conj(C(|k|))`` (the response to negative frequencies of a real
        system), so the function can be used on a full frequency axis.

    Returns
    -------
    ndarray of complex, same shape as ``k``
        ``C(k)``; ``C -> 1`` as ``k -> 0`` and ``C -> 1/2`` as ``k -> inf``.
    """
    k = np.asarray(k, dtype=float)
    kabs = np.abs(k)
    # hankel2 is singular at 0; the limit C(0) = 1 is inserted explicitly.
    safe = np.where(kabs > 0.0, kabs, 1.0)
    h1 = hankel2(1, safe)
    h0 = hankel2(0, safe)
    c = h1 / (h1 + 1j * h0)
    c = np.where(kabs > 0.0, c, 1.0 + 0.0j)
    return np.where(k < 0.0, np.conj(c), c)


def theodorsen_s(s_hat: ArrayLike) -> np.ndarray:
    """Analytic continuation ``C(s_hat) = K1(s_hat) / (K0(s_hat) + K1(s_hat))``.

    ``K0``, ``K1`` are the modified Bessel functions of the second kind. On the
    imaginary axis ``K_n(i k) = (pi/2) (-i)^(n+1) H_n(k)`` (Hankel, second
    kind), so ``theodorsen_s(1j * k) == theodorsen(k)`` for ``k > 0``.

    Parameters
    ----------
    s_hat : array_like of complex
        Normalised Laplace variable ``s b / U`` (dimensionless), any shape.
        The physical region is ``Re(s_hat) >= 0`` (the Laplace transform of
        Wagner's indicial response and its boundary, the frequency axis).
        Elsewhere the principal branch of ``K_n`` is returned: the function
        has a branch cut on the negative real axis, where no rational
        approximation can follow it. ``s_hat = 0`` returns the limit 1.

    Returns
    -------
    ndarray of complex, same shape as ``s_hat``
    """
    s = np.asarray(s_hat, dtype=complex)
    nonzero = s != 0.0
    safe = np.where(nonzero, s, 1.0)
    # The exponentially scaled kve avoids the underflow of K_n ~ exp(-s) for
    # large |s|; the common factor exp(s) cancels in the ratio.
    k0 = kve(0, safe)
    k1 = kve(1, safe)
    return np.where(nonzero, k1 / (k0 + k1), 1.0 + 0.0j)
