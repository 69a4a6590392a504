"""Theodorsen's circulation function C(k) and its rational approximations.

Theodorsen's function ``C`` is the lag between the motion of a thin aerofoil
and the circulatory part of its lift (paper section 3.1, eq. 5). It is a ratio
of Bessel functions, so it has no finite state-space form; the aeroelastic
state space (design.md section 4, stage 2) therefore uses a *rational*
approximation in the normalised Laplace variable ``s_hat = s b / U``.

What this module offers:

- :func:`theodorsen` -- the exact function on the imaginary axis, ``C(k)``.
- :func:`theodorsen_s` -- its analytic continuation ``C(s_hat)`` (modified
  Bessel functions), the function the rational forms approximate.
- :class:`RationalC` -- one rational approximation, with its poles, a real
  state-space realisation and its error against the exact function.
- :func:`jones`, :func:`quartic`, :func:`fit` -- the three approximations
  (R. T. Jones' two-lag form, the paper's eq. 11, flaptui's own fit).
- :func:`approximation` and :func:`circulation` -- look-up by model name.

Every rational approximation reports ``max_error``, the largest modulus of its
complex error ``|approx(i k) - C(k)|`` over ``K_MIN <= k <= K_MAX``
(``ERROR_GRID_POINTS`` log-spaced points). ``docs/method-theodorsen.md``
explains the methods and what was checked in the paper's printed eq. 11.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
from numpy.polynomial import polynomial as npoly
from numpy.typing import ArrayLike
from scipy.optimize import least_squares
from scipy.special import hankel2, kve

__all__ = [
    "APPROXIMATIONS",
    "ERROR_GRID_POINTS",
    "K_MAX",
    "K_MIN",
    "MAX_FIT_ORDER",
    "MODELS",
    "RationalC",
    "approximation",
    "circulation",
    "fit",
    "jones",
    "quartic",
    "theodorsen",
    "theodorsen_s",
]

#: Reduced-frequency band (dimensionless, ``k = omega b / U``) over which every
#: approximation is fitted and judged. Bridge flutter sits near k ~ 0.1-0.5;
#: the band reaches two decades below and above that.
K_MIN = 1.0e-3
K_MAX = 10.0

#: Points of the log-spaced grid on which ``max_error`` is measured
#: (1000 per decade: the error curves are smooth, so the grid maximum is
#: within about 1e-6 relative of the true maximum).
ERROR_GRID_POINTS = 4001

#: Points of the log-spaced grid used by the least-squares fit (100 per decade).
FIT_GRID_POINTS = 401

#: Highest order accepted by :func:`fit`.
MAX_FIT_ORDER = 8

#: Model names accepted by :func:`approximation` and :func:`circulation`.
APPROXIMATIONS = ("jones", "quartic", "fit")
MODELS = ("exact", *APPROXIMATIONS)


# ---------------------------------------------------------------------------
# The exact function
# ---------------------------------------------------------------------------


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


@functools.lru_cache(maxsize=1)
def _error_grid() -> tuple[np.ndarray, np.ndarray]:
    """Reduced frequencies and exact ``C(k)`` on the ``max_error`` grid (read-only)."""
    k = np.logspace(np.log10(K_MIN), np.log10(K_MAX), ERROR_GRID_POINTS)
    c = theodorsen(k)
    k.flags.writeable = False
    c.flags.writeable = False
    return k, c


# ---------------------------------------------------------------------------
# A rational approximation
# ---------------------------------------------------------------------------


def _as_coefficients(values: ArrayLike, name: str) -> tuple[float, ...]:
    """Validate one coefficient list and return it as a tuple of floats."""
    arr = np.atleast_1d(np.asarray(values, dtype=float))
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"RationalC.{name}: must be a non-empty 1-D sequence, got {values!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"RationalC.{name}: must be finite, got {values!r}")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class RationalC:
    """A rational approximation of Theodorsen's function in ``s_hat = s b / U``.

    ``C(s_hat) ~ N(s_hat) / D(s_hat)`` with
    ``N = num[0] + num[1] s_hat + ... + num[m] s_hat^m`` and
    ``D = den[0] + den[1] s_hat + ... + den[n] s_hat^n``,
    i.e. coefficients are stored **lowest power first** (the printed order of
    the paper's eq. 11, and ``numpy.polynomial`` order; note that
    ``numpy.polyval``/``scipy.signal`` use the opposite order). The form must
    be proper (``m <= n``) so it has a state-space realisation.

    Parameters
    ----------
    name : str
        Label shown in results, e.g. ``"jones"``, ``"quartic"``, ``"fit4"``.
    num, den : sequence of float
        Numerator and denominator coefficients, lowest power first.

    Attributes
    ----------
    poles : ndarray of complex, shape (n,)
        Roots of ``D`` in the ``s_hat`` plane (read-only), sorted by modulus.
        The physical poles are ``s = (U/b) * poles`` (1/s).
    """

    name: str
    num: tuple[float, ...]
    den: tuple[float, ...]
    poles: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        num = _as_coefficients(self.num, "num")
        den = _as_coefficients(self.den, "den")
        den = _trim_leading_zeros(den)
        if den == (0.0,):
            raise ValueError(f"RationalC.den: must not be identically zero, got {self.den!r}")
        num = _trim_leading_zeros(num)
        if len(num) > len(den):
            raise ValueError(
                f"RationalC.num: degree {len(num) - 1} exceeds the denominator's "
                f"{len(den) - 1}; the approximation must be proper"
            )
        poles = npoly.polyroots(den) if len(den) > 1 else np.zeros(0, dtype=complex)
        poles = np.asarray(poles, dtype=complex)[np.argsort(np.abs(poles), kind="stable")]
        poles.flags.writeable = False
        # Frozen dataclass: the normalised fields are written once, here.
        object.__setattr__(self, "num", num)
        object.__setattr__(self, "den", den)
        object.__setattr__(self, "poles", poles)

    # -- basic properties ---------------------------------------------------

    @property
    def order(self) -> int:
        """Degree of the denominator = number of aerodynamic lag states."""
        return len(self.den) - 1

    @property
    def steady(self) -> float:
        """``C(0) = num[0] / den[0]`` (exact function: 1)."""
        return self.num[0] / self.den[0]

    @property
    def high_frequency(self) -> float:
        """``C(inf)``, the feed-through ``D`` (exact function: 1/2)."""
        if len(self.num) < len(self.den):
            return 0.0
        return self.num[-1] / self.den[-1]

    @property
    def zeros(self) -> np.ndarray:
        """Roots of ``N`` in the ``s_hat`` plane (exact-function analogue: none off the cut)."""
        if len(self.num) == 1:
            return np.zeros(0, dtype=complex)
        return np.asarray(npoly.polyroots(self.num), dtype=complex)

    @property
    def is_stable(self) -> bool:
        """True if every pole lies strictly in the left half ``s_hat`` plane."""
        return bool(np.all(self.poles.real < 0.0))

    # -- evaluation ----------------------------------------------------------

    def __call__(self, s_hat: ArrayLike) -> np.ndarray:
        """Evaluate ``N(s_hat) / D(s_hat)``.

        Parameters
        ----------
        s_hat : array_like of complex
            Normalised Laplace variable ``s b / U``; use ``1j * k`` for the
            frequency response at reduced frequency ``k``. Any shape.

        Returns
        -------
        ndarray of complex, same shape as ``s_hat``
        """
        s = np.asarray(s_hat, dtype=complex)
        # Horner in lowest-first order. For stable real poles all coefficients
        # share one sign, so on the imaginary axis the evaluation loses at most
        # a factor 2^(n/2) over round-off (no cancellation).
        return npoly.polyval(s, self.num) / npoly.polyval(s, self.den)

    def error(self, k: ArrayLike) -> np.ndarray:
        """Modulus of the complex error ``|approx(i k) - C(k)|`` at reduced frequencies ``k``."""
        k = np.asarray(k, dtype=float)
        return np.abs(self(1j * k) - theodorsen(k))

    @functools.cached_property
    def _error_summary(self) -> tuple[float, float]:
        # cached_property writes straight into the instance __dict__, which a
        # frozen dataclass allows; the result depends only on the fields.
        k, exact = _error_grid()
        err = np.abs(self(1j * k) - exact)
        i = int(np.argmax(err))
        return float(err[i]), float(k[i])

    @property
    def max_error(self) -> float:
        """``max |approx(i k) - C(k)|`` over ``K_MIN <= k <= K_MAX``.

        Measured on ``ERROR_GRID_POINTS`` = 4001 log-spaced points (1000 per
        decade). Dimensionless (``|C|`` is between 1/2 and 1).
        """
        return self._error_summary[0]

    @property
    def max_error_k(self) -> float:
        """Reduced frequency at which :attr:`max_error` occurs."""
        return self._error_summary[1]

    # -- state space ---------------------------------------------------------

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """A real realisation ``C(s_hat) = D + C (s_hat I - A)^-1 B``.

        The realisation is in the *normalised* Laplace variable. In physical
        time the caller scales by ``U / b``: ``x' = (U/b) (A x + B y)``,
        ``y_tilde = C x + D y``, where ``y`` is the circulation input
        (paper Fig. 5b) and ``y_tilde`` its lagged version.

        Distinct poles give a modal form (one state per real pole, a 2x2 block
        per complex pair), which is well conditioned when the poles span
        several decades; repeated poles fall back to the controllable
        companion form.

        Returns
        -------
        A : ndarray, shape (n, n)
        B : ndarray, shape (n, 1)
        C : ndarray, shape (1, n)
        D : ndarray, shape (1, 1)
            ``n = self.order``; all real.
        """
        n = self.order
        lead = self.den[-1]
        monic = np.asarray(self.den) / lead
        num = np.zeros(n + 1)
        num[: len(self.num)] = np.asarray(self.num) / lead
        d = num[n]
        if n == 0:
            return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[d]])
        # Strictly proper remainder: N/D = d + rem/D with deg(rem) < n.
        rem = (num - d * monic)[:n]
        realised = _modal_realisation(self.poles, rem, monic)
        if realised is None:
            realised = _companion_realisation(rem, monic)
        A, B, C = realised
        return A, B, C, np.array([[d]])


def _trim_leading_zeros(coefs: tuple[float, ...]) -> tuple[float, ...]:
    """Drop zero highest-power coefficients (they would add spurious infinite poles)."""
    end = len(coefs)
    while end > 1 and coefs[end - 1] == 0.0:
        end -= 1
    return coefs[:end]


def _modal_realisation(
    poles: np.ndarray, rem: np.ndarray, monic: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Real modal realisation of ``rem / monic``; None if the poles are not distinct."""
    n = len(poles)
    scale = max(1.0, float(np.max(np.abs(poles))))
    gaps = np.abs(poles[:, None] - poles[None, :])
    np.fill_diagonal(gaps, np.inf)
    if np.min(gaps) < 1e-6 * scale:
        return None  # near-repeated poles: residues would be ill-defined
    tol = 1e-10 * scale
    real = poles[np.abs(poles.imag) <= tol].real
    upper = poles[poles.imag > tol]
    if len(real) + 2 * len(upper) != n:
        return None
    dmonic = npoly.polyder(monic)

    def residue(p: complex) -> complex:
        return npoly.polyval(p, rem) / npoly.polyval(p, dmonic)

    A = np.zeros((n, n))
    B = np.zeros((n, 1))
    C = np.zeros((1, n))
    i = 0
    for p in real:
        A[i, i] = p
        B[i, 0] = 1.0
        C[0, i] = residue(p).real
        i += 1
    for p in upper:
        # r/(s-p) + conj(r)/(s-conj(p)) = (2a (s-sig) - 2b w) / ((s-sig)^2 + w^2)
        # with r = a + ib, p = sig + iw; realised by a rotation block.
        r = residue(p)
        sig, w = p.real, p.imag
        A[i : i + 2, i : i + 2] = [[sig, w], [-w, sig]]
        B[i, 0] = 1.0
        C[0, i : i + 2] = [2.0 * r.real, 2.0 * r.imag]
        i += 2
    return A, B, C


def _companion_realisation(
    rem: np.ndarray, monic: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Controllable companion form of ``rem / monic`` (monic denominator, lowest first)."""
    n = len(monic) - 1
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1, :] = -monic[:n]
    B = np.zeros((n, 1))
    B[-1, 0] = 1.0
    C = np.asarray(rem, dtype=float).reshape(1, n)
    return A, B, C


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
