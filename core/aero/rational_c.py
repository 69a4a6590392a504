"""One rational approximation of Theodorsen's function: :class:`RationalC`.

A :class:`RationalC` is a ratio of polynomials in ``s_hat = s b / U`` with its
poles, a real state-space realisation and its error against the exact
function (`core.aero.theodorsen`).  Every rational approximation reports
``max_error``, the largest modulus of its complex error
``|approx(i k) - C(k)|`` over ``K_MIN <= k <= K_MAX`` (``ERROR_GRID_POINTS``
log-spaced points).  The named approximations are in
`core.aero.circulation_models`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
from numpy.polynomial import polynomial as npoly
from numpy.typing import ArrayLike

from core.aero.theodorsen import theodorsen

__all__ = [
    "ERROR_GRID_POINTS",
    "K_MAX",
    "K_MIN",
    "RationalC",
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


@functools.lru_cache(maxsize=1)
def _error_grid() -> tuple[np.ndarray, np.ndarray]:
    """Reduced frequencies and exact ``C(k)`` on the ``max_error`` grid (read-only)."""
    k = np.logspace(np.log10(K_MIN), np.log10(K_MAX), ERROR_GRID_POINTS)
    c = theodorsen(k)
    k.flags.writeable = False
    c.flags.writeable = False
    return k, c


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
