"""The rational approximations of Theodorsen's C(k), and their look-up by name.

- :func:`jones`, :func:`quartic`, :func:`fit` -- the three approximations
  (R. T. Jones' two-lag form, the paper's eq. 11, flaptui's own fit), each a
  :class:`~core.aero.rational_c.RationalC` with its ``max_error`` over
  ``K_MIN <= k <= K_MAX``;
- :func:`approximation` and :func:`circulation` -- look-up by model name (the
  session key ``aero.circulation`` chooses one).

``docs/method-theodorsen.md`` explains the methods and what was checked in the
paper's printed eq. 11.
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.polynomial import polynomial as npoly
from numpy.typing import ArrayLike
from scipy.optimize import least_squares

from core.aero.rational_c import K_MAX, K_MIN, RationalC
from core.aero.theodorsen import theodorsen

__all__ = [
    "APPROXIMATIONS",
    "MAX_FIT_ORDER",
    "MODELS",
    "approximation",
    "circulation",
    "fit",
    "jones",
    "quartic",
]

#: Points of the log-spaced grid used by the least-squares fit (100 per decade).
FIT_GRID_POINTS = 401

#: Highest order accepted by :func:`fit`.
MAX_FIT_ORDER = 8

#: Model names accepted by :func:`approximation` and :func:`circulation`.
APPROXIMATIONS = ("jones", "quartic", "fit")
MODELS = ("exact", *APPROXIMATIONS)


# ---------------------------------------------------------------------------
# The approximations
# ---------------------------------------------------------------------------


def _from_lags(name: str, a: ArrayLike, lam: ArrayLike) -> RationalC:
    """Build ``C(s) = 1 - sum_i a_i s / (s + lam_i)`` as a :class:`RationalC`.

    This is the Laplace transform of an indicial (Wagner-type) response
    ``phi(tau) = 1 - sum_i a_i exp(-lam_i tau)``, ``tau = U t / b``; it gives
    ``C(0) = 1`` by construction and ``C(inf) = 1 - sum(a)``.
    """
    a = np.asarray(a, dtype=float)
    lam = np.asarray(lam, dtype=float)
    den = npoly.polyfromroots(-lam)
    num = den.copy()
    for i in range(len(lam)):
        others = npoly.polyfromroots(-np.delete(lam, i))
        # a_i s prod_{j != i} (s + lam_j): polymulx multiplies by s.
        term = a[i] * npoly.polymulx(others)
        num = npoly.polysub(num, term)
    return RationalC(name, tuple(num), tuple(den))


@functools.lru_cache(maxsize=1)
def jones() -> RationalC:
    """R. T. Jones' two-lag approximation ``1 - 0.165 s/(s+0.0455) - 0.335 s/(s+0.3)``.

    It is the Laplace transform of Jones' fit of Wagner's indicial function,
    ``phi(tau) = 1 - 0.165 exp(-0.0455 tau) - 0.335 exp(-0.3 tau)`` with
    ``tau = U t / b`` (R. T. Jones, "The unsteady lift of a wing of finite
    aspect ratio", NACA Report 681, 1940; also in Bisplinghoff, Ashley &
    Halfman, *Aeroelasticity*, 1955, ch. 5). ``C(0) = 1`` and
    ``C(inf) = 1/2`` hold exactly; max error about 0.015 near ``k = 0.4``.

    Returns
    -------
    RationalC
        Order 2, poles ``-0.0455`` and ``-0.3``.
    """
    return _from_lags("jones", (0.165, 0.335), (0.0455, 0.3))


#: The paper's eq. 11 exactly as printed (lowest power first).
_QUARTIC_PRINTED_NUM = (0.995, 57.018, 23.788, 1895.463, 1523.247)
_QUARTIC_DEN = (1.0, 62.304, 807.784, 3060.678, 3033.763)
#: The one correction: the (ik)^2 numerator coefficient 23.788 -> 623.788
#: (a dropped leading digit); see :func:`quartic`.
_QUARTIC_NUM = (0.995, 57.018, 623.788, 1895.463, 1523.247)


@functools.lru_cache(maxsize=2)
def quartic(printed: bool = False) -> RationalC:
    """The paper's quartic approximation (eq. 11), corrected unless ``printed``.

    Printed eq. 11::

              0.995 + 57.018 s + 23.788 s^2 + 1895.463 s^3 + 1523.247 s^4
        C  =  ------------------------------------------------------------
              1 + 62.304 s + 807.784 s^2 + 3060.678 s^3 + 3033.763 s^4

    As printed its error is 0.86 (at k = 0.15): not an approximation of ``C``
    at all, and its numerator has two zeros in the right half plane.
    Correction: the ``s^2`` numerator coefficient is read as **623.788**
    (a dropped leading "6"). Evidence, all reproduced in the tests:

    1. Of every single-digit change, deletion or insertion in any of the nine
       printed coefficients, only 623.788 gives a good fit (max error 0.0041);
       the next best (723.788, 523.788) give 0.14.
    2. With the other eight coefficients as printed, the least-squares best
       value of that coefficient is 623.67, within 0.02 % of 623.788.
    3. The ratios ``num[i] / den[i]`` then run 0.995, 0.915, 0.772, 0.619,
       0.502, falling smoothly from ``C(0)`` to ``C(inf)`` (23.788 gives 0.029).
    4. The corrected zeros are real, negative and interlace the real negative
       poles, as for any good rational fit of a function with a branch cut
       on the negative real axis.

    ``C(0) = 0.995`` and ``C(inf) = 1523.247/3033.763 = 0.5021`` are left as
    printed: an unconstrained least-squares quartic over ``0.01 <= k <= 2``
    gives 0.9947 and 0.5011, so they look like genuine fit results, not
    typos (an edit such as 0.995 -> 0.9965 only trims the error at the
    lowest k, 0.0041 -> 0.0028, and has no other support). The 0.005
    steady-lift deficit is the largest error of the corrected form (at
    ``k = K_MIN``); it raises a divergence speed by about 0.25 %
    (``U_div ~ 1/sqrt(C(0))``). Use :func:`fit` for ``C(0) = 1`` exactly.

    Parameters
    ----------
    printed : bool
        If True, return eq. 11 exactly as printed (for comparison only).

    Returns
    -------
    RationalC
        Order 4 (four aerodynamic states, as in the paper).
    """
    if printed:
        return RationalC("quartic (eq. 11 as printed)", _QUARTIC_PRINTED_NUM, _QUARTIC_DEN)
    return RationalC("quartic", _QUARTIC_NUM, _QUARTIC_DEN)


# -- flaptui's own fit -------------------------------------------------------

#: Spreads (lowest, highest lag rate) of the log-spaced starting poles; the
#: best of these local solutions is kept. Random restarts (30 per order) found
#: no better minimum for orders 3-8.
_FIT_STARTS = ((0.01, 1.0), (0.003, 3.0), (0.03, 0.5), (0.001, 10.0))
#: Bounds on the lag rates lam (poles at -lam): keep them finite and away from 0.
_LAM_BOUNDS = (1e-5, 1e2)


def _lag_basis(s: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """Columns ``s / (s + lam_i)``, shape (len(s), len(lam))."""
    return s[:, None] / (s[:, None] + lam[None, :])


def _solve_residues(
    lam: np.ndarray, s: np.ndarray, target: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Residues ``a`` minimising ``|1 - sum a_i s/(s+lam_i) - target|`` with ``sum a = 1/2``.

    The constraint (``C(inf) = 1/2``) is eliminated by ``a_n = 1/2 - sum(a_<n)``,
    leaving an ordinary real least-squares problem on the stacked real and
    imaginary parts. Returns ``(a, complex residual)``.
    """
    phi = _lag_basis(s, lam)
    rhs = 1.0 - 0.5 * phi[:, -1] - target
    if len(lam) == 1:
        return np.array([0.5]), rhs
    M = phi[:, :-1] - phi[:, -1:]
    x = np.linalg.lstsq(np.vstack([M.real, M.imag]), np.r_[rhs.real, rhs.imag], rcond=None)[0]
    return np.r_[x, 0.5 - x.sum()], rhs - M @ x


@functools.lru_cache(maxsize=MAX_FIT_ORDER)
def _fit_lags(order: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Least-squares residues and lag rates ``(a, lam)`` of :func:`fit`, sorted by ``lam``."""
    k = np.logspace(np.log10(K_MIN), np.log10(K_MAX), FIT_GRID_POINTS)
    s = 1j * k
    target = theodorsen(k)

    def residual(log_lam: np.ndarray) -> np.ndarray:
        # Variable projection: only the poles are nonlinear unknowns.
        _, r = _solve_residues(np.exp(log_lam), s, target)
        return np.r_[r.real, r.imag]

    best = None
    bounds = (np.log(_LAM_BOUNDS[0]), np.log(_LAM_BOUNDS[1]))
    for lo, hi in _FIT_STARTS:
        start = np.log(np.geomspace(lo, hi, order) if order > 1 else [np.sqrt(lo * hi)])
        sol = least_squares(residual, start, bounds=bounds, xtol=1e-12, ftol=1e-12, gtol=1e-12)
        if best is None or sol.cost < best.cost:
            best = sol
    lam = np.sort(np.exp(best.x))
    a, _ = _solve_residues(lam, s, target)
    return tuple(a), tuple(lam)


@functools.lru_cache(maxsize=MAX_FIT_ORDER)
def fit(order: int) -> RationalC:
    """flaptui's least-squares rational fit of Theodorsen's function.

    Form (a sum of first-order lags, i.e. a Wagner-type indicial response)::

        C(s_hat) = 1 - sum_{i=1..order} a_i s_hat / (s_hat + lam_i),  sum a_i = 1/2

    so ``C(0) = 1`` (steady lift exact: divergence speeds depend on it) and
    ``C(inf) = 1/2`` (the impulsive, non-lagged part exact) are enforced, and
    every pole ``-lam_i`` is real and stable because ``lam_i = exp(theta_i)``.

    Method: minimise ``sum |approx(i k) - C(k)|^2`` over ``FIT_GRID_POINTS``
    = 401 log-spaced ``k`` in ``[K_MIN, K_MAX]``. The log-poles ``theta`` are
    found by nonlinear least squares (``scipy.optimize.least_squares``, from
    the log-spaced starts in ``_FIT_STARTS``, best kept); for each trial set
    the residues ``a`` are solved linearly (variable projection). Results are
    cached per order.

    Parameters
    ----------
    order : int
        Number of lag states, 1 to ``MAX_FIT_ORDER`` (8).

    Returns
    -------
    RationalC
        Named ``f"fit{order}"``. Measured ``max_error``: about 0.062 (1),
        0.014 (2), 0.0042 (3), 0.0015 (4), 6.8e-4 (5), 3.4e-4 (6),
        1.5e-4 (7), 6.4e-5 (8); for order >= 6 the maximum sits at ``K_MIN``,
        where ``C`` has its ``k log k`` branch point behaviour.

    Raises
    ------
    ValueError
        If ``order`` is not an integer in 1..8.
    """
    if isinstance(order, bool) or not isinstance(order, int | np.integer):
        raise ValueError(f"order: must be an integer in 1..{MAX_FIT_ORDER}, got {order!r}")
    if not 1 <= order <= MAX_FIT_ORDER:
        raise ValueError(f"order: must be in 1..{MAX_FIT_ORDER}, got {order}")
    a, lam = _fit_lags(int(order))
    return _from_lags(f"fit{order}", a, lam)


# ---------------------------------------------------------------------------
# Look-up by name
# ---------------------------------------------------------------------------


def approximation(model: str, order: int = 4) -> RationalC:
    """The rational approximation called ``model``.

    Parameters
    ----------
    model : {"jones", "quartic", "fit"}
        ``"quartic"`` is the corrected eq. 11 (see :func:`quartic`).
    order : int
        Order of ``"fit"`` (1..8); ignored by the fixed-order models
        ("jones" is order 2, "quartic" order 4).

    Raises
    ------
    ValueError
        For an unknown model (the message lists the allowed ones) or a bad
        fit order.
    """
    if model == "jones":
        return jones()
    if model == "quartic":
        return quartic()
    if model == "fit":
        return fit(order)
    allowed = ", ".join(repr(m) for m in APPROXIMATIONS)
    raise ValueError(f"model: must be one of {allowed}, got {model!r}")


def circulation(k: ArrayLike, model: str = "exact", order: int = 4) -> np.ndarray:
    """``C(i k)`` from the exact function or one of its approximations.

    Parameters
    ----------
    k : array_like
        Reduced frequency ``omega b / U`` (dimensionless), any shape.
    model : {"exact", "jones", "quartic", "fit"}
    order : int
        Order of ``"fit"`` (1..8).

    Returns
    -------
    ndarray of complex, same shape as ``k``

    Raises
    ------
    ValueError
        For an unknown model; the message lists the allowed ones.
    """
    if model == "exact":
        return theodorsen(k)
    if model not in APPROXIMATIONS:
        allowed = ", ".join(repr(m) for m in MODELS)
        raise ValueError(f"model: must be one of {allowed}, got {model!r}")
    return approximation(model, order)(1j * np.asarray(k, dtype=float))
