"""Roger's rational approximation of the flutter-derivative loads (paper eq. 23).

Roger's form replaces the aerodynamic transfer matrix ``Q(iK)`` of a
:class:`~core.aero.flutter_derivatives.FlutterDerivatives` table by a rational
function of ``s_hat = s B / U``, so that the loads have a finite state-space
form:

- :func:`roger_fit` -> :class:`RogerFit` -- the fit by weighted linear least
  squares, with optional pole optimisation (variable projection) and its
  error against the data (:class:`FitError`);
- :func:`default_poles` -- flaptui's rule for the lag poles.

``docs/method-flutter-derivatives.md`` gives the pole rule and the measured
fit errors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import least_squares

from core.aero.flutter_derivatives import FlutterDerivatives
from core.errors import InputError, Problem

__all__ = [
    "DEFAULT_POLES",
    "MAX_POLES",
    "REL_FLOOR",
    "STEADY_POLE_EXTENSION",
    "FitError",
    "RogerFit",
    "default_poles",
    "roger_fit",
]

#: Floor of the relative-error weight, as a fraction of an entry's largest
#: modulus over the table (see :func:`roger_fit`): it keeps an entry that
#: passes near zero in measured data from dominating the fit.
REL_FLOOR = 1.0e-3

#: Default number of lag poles (the paper's choice, ``N - 2 = 4``).
DEFAULT_POLES = 4
#: Largest number of lag poles :func:`roger_fit` accepts.
MAX_POLES = 10
#: Optimised poles stay within this factor of the table's K range: a lag far
#: outside the data is indistinguishable from ``P0`` (``gamma << K``) or from
#: ``P1`` (``gamma >> K``), and the least-squares problem becomes singular.
POLE_RANGE_FACTOR = 10.0

#: With P0 pinned to the steady slopes the pole rule starts this factor below
#: the lowest tabulated K (of 1, 2, 3, 4, 6 the smallest worst case over six
#: thin-plate tables, and the best on five of them).
STEADY_POLE_EXTENSION = 4.0


@dataclass(frozen=True, eq=False)
class FitError:
    """Relative error of a Roger fit against tabulated ``Q(iK)``.

    The relative error of entry ``(i, j)`` at ``K_n`` is
    ``|Q_hat_ij(i K_n) - Q_ij(i K_n)| / max(|Q_ij(i K_n)|, REL_FLOOR * max_m |Q_ij(i K_m)|)``
    (pointwise relative, floored at 1e-3 of the entry's peak), the quantity
    the least-squares fit minimises.

    Attributes
    ----------
    max_rel, rms_rel : ndarray, shape (2, 2)
        Largest and root-mean-square relative error of each entry over the K.
    K_at_max : ndarray, shape (2, 2)
        The K at which each ``max_rel`` occurs.
    overall_max, overall_rms : float
        The same over all four entries and all K.
    K_range : (float, float)
        Smallest and largest K compared.
    """

    max_rel: np.ndarray
    rms_rel: np.ndarray
    K_at_max: np.ndarray
    overall_max: float
    overall_rms: float
    K_range: tuple[float, float]

    def as_dict(self) -> dict:
        """JSON-ready summary (plain floats and nested lists)."""
        return {
            "definition": "pointwise relative |Q_fit - Q| / |Q| per entry (floor 1e-3 of peak)",
            "K_range": [float(v) for v in self.K_range],
            "max": float(self.overall_max),
            "rms": float(self.overall_rms),
            "max_per_entry": self.max_rel.tolist(),
            "rms_per_entry": self.rms_rel.tolist(),
            "max_at_K": self.K_at_max.tolist(),
        }


def _weights(Q: np.ndarray) -> np.ndarray:
    """Relative-error weights ``1 / max(|Q_ij|, REL_FLOOR peak_ij)``, shape (n, 2, 2)."""
    mag = np.abs(Q)
    floor = REL_FLOOR * mag.max(axis=0)
    floor = np.where(floor > 0.0, floor, 1.0)  # an all-zero entry: absolute error
    return 1.0 / np.maximum(mag, floor)


def _fit_error(K: np.ndarray, Q: np.ndarray, Q_hat: np.ndarray) -> FitError:
    rel = np.abs(Q_hat - Q) * _weights(Q)
    at = rel.argmax(axis=0)
    return FitError(
        max_rel=rel.max(axis=0),
        rms_rel=np.sqrt(np.mean(rel**2, axis=0)),
        K_at_max=K[at],
        overall_max=float(rel.max()),
        overall_rms=float(np.sqrt(np.mean(rel**2))),
        K_range=(float(K[0]), float(K[-1])),
    )


def _basis(s_hat: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """Roger's basis ``[1, s, s^2, s/(s+gamma_1), ...]``, shape (len(s), 3 + n)."""
    s = s_hat[:, None]
    return np.hstack([np.ones_like(s), s, s**2, s / (s + poles[None, :])])


def _combine(s_hat: np.ndarray, poles: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """``sum_k Phi_k(s_hat) coef_k``: Roger's form at 1-D ``s_hat``, shape (n, 2, 2)."""
    return np.einsum("nk,kij->nij", _basis(s_hat, poles), coef)


def _solve(
    K: np.ndarray, Q: np.ndarray, poles: np.ndarray, Q0: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """Weighted linear least squares for the real coefficients of every entry.

    Each entry ``(i, j)`` is an independent real problem (the poles are shared,
    the matrices are not coupled): minimise ``sum_n w_n^2 |Phi(iK_n) x - Q_n|^2``
    over real ``x``, stacking real and imaginary parts. ``P0[:, 0]`` is always
    zero (a steady heave carries no load); with ``Q0`` given, ``P0[:, 1]`` is
    pinned to it too.

    Returns
    -------
    coef : ndarray, shape (3 + n, 2, 2)
        ``[P0, P1, P2, P_1 .. P_n]``.
    residual : ndarray of complex, shape (nK, 2, 2)
        Weighted residuals (the relative errors, with sign and phase).
    """
    Phi = _basis(1j * K, poles)
    W = _weights(Q)
    coef = np.zeros((Phi.shape[1], 2, 2))
    residual = np.empty_like(Q)
    for i in range(2):
        for j in range(2):
            w = W[:, i, j]
            if j == 0 or Q0 is not None:
                p0 = 0.0 if j == 0 else float(Q0[i, j])
                cols = slice(1, None)
            else:
                p0, cols = 0.0, slice(None)
            A = Phi[:, cols] * w[:, None]
            y = (Q[:, i, j] - p0) * w
            A_ri = np.vstack([A.real, A.imag])
            # Column scaling: 1, K, K^2 and the lags differ by orders of magnitude.
            scale = np.linalg.norm(A_ri, axis=0)
            scale[scale == 0.0] = 1.0
            x = np.linalg.lstsq(A_ri / scale, np.r_[y.real, y.imag], rcond=None)[0] / scale
            coef[cols, i, j] = x
            coef[0, i, j] += p0
            residual[:, i, j] = (Phi @ coef[:, i, j] - Q[:, i, j]) * w
    return coef, residual


def default_poles(
    K: ArrayLike, n: int = DEFAULT_POLES, *, steady_pinned: bool = False
) -> np.ndarray:
    """flaptui's pole rule: log-spaced mid-points of the table's K range.

    ``gamma_j = K_lo (K_max / K_lo)^((j - 1/2) / n)``, ``j = 1..n``: the
    centres of ``n`` equal intervals of ``log K`` between ``K_lo = K_min``
    and ``K_max``. Why: a lag ``iK / (iK + gamma)`` changes (its phase peaks)
    at ``K = gamma``, so a pole is only determined by data around it -- one
    far below the data acts as a constant (like ``P0``), one far above as
    ``iK / gamma`` (like ``P1``); the table spans decades, so the poles are
    spread evenly in ``log K``; the mid-points keep them off the ends where
    data exist on one side only.

    When ``P0`` is pinned to the steady slopes (``steady_pinned``), ``K = 0``
    is data too, and the lag between it and the lowest tabulated K needs a
    pole below ``K_min``: then ``K_lo = K_min / STEADY_POLE_EXTENSION`` (4).

    On the thin plate this rule has the smallest worst-case error of three
    rules tried (log spacing with the end points and ``1.7 K_max (j/(n+1))^2``
    do better on narrow tables, much worse on wide ones); the method note
    gives the measurements and those behind the factor 4.

    Parameters
    ----------
    K : array_like
        The table's reduced frequencies (only the smallest and largest are used).
    n : int
        Number of poles.
    steady_pinned : bool
        Extend the range below ``K_min`` as explained above.

    Returns
    -------
    ndarray, shape (n,)
        Lag rates ``gamma_j`` > 0 (in units of ``K``), increasing.
    """
    K = np.asarray(K, dtype=float)
    k_lo = K.min() / (STEADY_POLE_EXTENSION if steady_pinned else 1.0)
    lo, hi = np.log(k_lo), np.log(K.max())
    return np.exp(lo + (hi - lo) * (np.arange(n) + 0.5) / n)


@dataclass(frozen=True, eq=False)
class RogerFit:
    """Roger's rational approximation of ``Q(iK)`` (paper eq. 23).

    ::

        Q_hat(s_hat) = P0 + P1 s_hat + P2 s_hat^2 + sum_j P_j s_hat / (s_hat + gamma_j)

    with ``s_hat = s B / U`` (``= iK`` on the frequency axis) and real 2x2
    matrices. The loads in the time domain, with ``q = [h, alpha]`` (m, rad)::

        [L, M] = U^2 [P0 q + P1 (B/U) q' + P2 (B/U)^2 q'' + sum_j P_j X_j]
        X_j'   = q' - (U/B) gamma_j X_j,    X_j(0) = 0          (eq. 25)

    so each pole adds two lag states (heave and pitch) per section, with the
    physical decay rate ``(U/B) gamma_j`` (1/s). ``M_aero = -B^2 P2``,
    ``C_aero = -U B P1``, ``K_aero = -U^2 P0`` move to the left-hand side of
    the equations of motion (eq. 26's ``M_bar``, ``C_bar``, ``K_bar``).

    Attributes
    ----------
    P0, P1, P2 : ndarray, shape (2, 2)
        Stiffness-, damping- and inertia-like terms, in the units of ``Q``
        (``[[kg/m^3, kg/m^2], [kg/m^2, kg/m]]``). ``P0 = Q_hat(0)``: its first
        column is zero (a steady heave carries no load); its second holds the
        steady lift and moment slopes. P0 and P1 contain circulatory parts;
        only P2 is purely non-circulatory (the plate's apparent mass).
    P : ndarray, shape (n, 2, 2)
        Lag matrices, units of ``Q``.
    poles : ndarray, shape (n,)
        Lag rates ``gamma_j`` > 0, dimensionless (units of ``K``), increasing.
    rho, B : float
        Air density (kg/m^3) and deck width (m) the matrices were built with.
    K : ndarray, shape (nK,)
        The reduced frequencies fitted.
    error : FitError
        Relative error against the fitted table.
    steady_pinned : bool
        True if ``P0[:, 1]`` was set to the table's known steady slopes
        instead of being fitted (extrapolated to K = 0).
    pole_rule : str
        ``"log mid-points"`` (``" from K_min/4"`` added when pinned),
        ``"given"``, with ``", optimised"`` appended when the poles were
        optimised.
    """

    P0: np.ndarray
    P1: np.ndarray
    P2: np.ndarray
    P: np.ndarray
    poles: np.ndarray
    rho: float
    B: float
    K: np.ndarray
    error: FitError
    steady_pinned: bool
    pole_rule: str

    @property
    def n_poles(self) -> int:
        """Number of lag poles (lag states per coordinate)."""
        return int(self.poles.size)

    def evaluate(self, s_hat: ArrayLike) -> np.ndarray:
        """``Q_hat(s_hat)``, the 2x2 matrices of eq. 23.

        Parameters
        ----------
        s_hat : array_like of complex, any shape
            Normalised Laplace variable ``s B / U``; ``1j * K`` on the
            frequency axis.

        Returns
        -------
        ndarray of complex, shape ``s_hat.shape + (2, 2)``
        """
        s = np.asarray(s_hat, dtype=complex)
        coef = np.concatenate([self.P0[None], self.P1[None], self.P2[None], self.P])
        return _combine(s.reshape(-1), self.poles, coef).reshape((*s.shape, 2, 2))

    def error_against(self, derivatives: FlutterDerivatives) -> FitError:
        """Relative error of this fit against another table (same definition as :attr:`error`)."""
        Q = derivatives.q_matrix(self.rho, self.B)
        return _fit_error(derivatives.K, Q, self.evaluate(1j * derivatives.K))

    def error_summary(self) -> dict:
        """JSON-ready description: poles, rule, pinning and :attr:`error`."""
        return {
            "poles": [float(p) for p in self.poles],
            "pole_rule": self.pole_rule,
            "steady_pinned": self.steady_pinned,
            **self.error.as_dict(),
        }


def _check_poles(poles: ArrayLike) -> np.ndarray:
    try:
        arr = np.atleast_1d(np.asarray(poles, dtype=float))
    except (TypeError, ValueError):
        raise InputError(Problem("poles", f"must be numbers, got {poles!r}")) from None
    if arr.ndim != 1 or not 1 <= arr.size <= MAX_POLES:
        raise InputError(
            Problem("poles", f"must be a list of 1 to {MAX_POLES} lag rates, got {poles!r}")
        )
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise InputError(Problem("poles", f"must be finite and > 0 (stable lags), got {poles!r}"))
    if np.unique(arr).size != arr.size:
        raise InputError(Problem("poles", f"must be distinct, got {poles!r}"))
    return np.sort(arr)


def roger_fit(
    derivatives: FlutterDerivatives,
    *,
    rho: float,
    B: float,
    poles: ArrayLike | None = None,
    n_poles: int = DEFAULT_POLES,
    optimise: bool = False,
    pin_steady: bool = True,
) -> RogerFit:
    """Fit Roger's approximation (eq. 23) to a table of flutter derivatives.

    Method:

    - Target ``Q(iK)`` from :meth:`FlutterDerivatives.q_matrix` at the
      table's K. For fixed poles the coefficients are linear: each entry is
      a real weighted least-squares problem in ``P0, P1, P2, P_j`` (real and
      imaginary parts stacked).
    - Weighting: each residual is divided by ``max(|Q_ij(iK)|, 1e-3 peak)``,
      so the fit minimises the pointwise **relative** error of every entry
      (heave entries span ~4 decades between K = 0.01 and 10; an absolute
      fit would ignore the low-K end where the flutter of long spans lies).
      Every row of the table counts equally.
    - ``P0[:, 0] = 0`` always (a steady heave carries no load, for any
      section). If ``pin_steady`` and the table knows its steady slopes
      (:attr:`FlutterDerivatives.steady_slopes`; the thin plate does),
      ``P0[:, 1]`` is set to them, so static divergence is exact; otherwise
      it is fitted, i.e. extrapolated from the lowest tabulated K.
    - Poles: ``poles`` if given, else :func:`default_poles` (log mid-points
      of the table's K range, starting at ``K_min / 4`` when ``P0`` is
      pinned). With ``optimise=True`` they are refined by
      ``scipy.optimize.least_squares`` on ``log gamma`` (so they stay > 0)
      with the coefficients solved linearly at each step (variable
      projection), bounded to a decade beyond the table's K range; the
      result is kept only if its RMS error is not larger.

    Parameters
    ----------
    derivatives : FlutterDerivatives
    rho : float
        Air density (kg/m^3), > 0.
    B : float
        Deck width (m), > 0.
    poles : array_like of float, optional
        Lag rates ``gamma_j`` > 0, distinct, in units of K (1 to 10 of them).
        ``n_poles`` is ignored when given.
    n_poles : int
        Number of poles for the default rule (0 to 10; 4 as in the paper).
    optimise : bool
        Refine the poles by nonlinear least squares.
    pin_steady : bool
        Pin ``P0[:, 1]`` to the table's steady slopes when it has them.

    Returns
    -------
    RogerFit
        In the time domain (``s_hat = s B / U``, ``q = [h, alpha]``) the loads
        are ``U^2 [P0 q + P1 (B/U) q' + P2 (B/U)^2 q'' + sum_j P_j X_j]`` with
        ``X_j' = q' - (U/B) gamma_j X_j`` (eq. 25); see :class:`RogerFit`.

    Raises
    ------
    InputError
        Bad ``rho``, ``B``, ``poles`` or ``n_poles``, or a table with too few
        rows for the number of coefficients (``2 nK`` real equations must
        exceed ``3 + n`` unknowns per entry).
    """
    K = derivatives.K
    Q = derivatives.q_matrix(rho, B)  # checks rho and B
    Q0 = derivatives.q_steady(rho, B) if pin_steady else None
    if poles is not None:
        gamma = _check_poles(poles)
        rule = "given"
    else:
        if isinstance(n_poles, bool) or not isinstance(n_poles, int | np.integer):
            raise InputError(Problem("n_poles", f"must be an integer, got {n_poles!r}"))
        if not 0 <= n_poles <= MAX_POLES:
            raise InputError(Problem("n_poles", f"must be in 0..{MAX_POLES}, got {n_poles}"))
        gamma = default_poles(K, int(n_poles), steady_pinned=Q0 is not None)
        rule = "log mid-points"
        if Q0 is not None:
            rule += f" from K_min/{STEADY_POLE_EXTENSION:g}"
    unknowns = 3 + gamma.size
    if 2 * len(derivatives) <= unknowns:
        raise InputError(
            Problem(
                "derivatives",
                f"{len(derivatives)} values of K give {2 * len(derivatives)} real equations "
                f"per entry, not more than the {unknowns} coefficients of a fit with "
                f"{gamma.size} poles; use more rows or fewer poles",
            )
        )

    coef, residual = _solve(K, Q, gamma, Q0)
    if optimise and gamma.size:
        gamma, coef, residual, improved = _optimise_poles(K, Q, gamma, Q0, residual)
        if improved:
            rule += ", optimised"
    return RogerFit(
        P0=coef[0],
        P1=coef[1],
        P2=coef[2],
        P=coef[3:],
        poles=gamma,
        rho=float(rho),
        B=float(B),
        K=K,
        error=_fit_error(K, Q, _combine(1j * K, gamma, coef)),
        steady_pinned=Q0 is not None,
        pole_rule=rule,
    )


def _optimise_poles(
    K: np.ndarray,
    Q: np.ndarray,
    gamma: np.ndarray,
    Q0: np.ndarray | None,
    residual: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Nonlinear least squares on ``log gamma``; keeps the start if not better."""

    def stacked(log_gamma: np.ndarray) -> np.ndarray:
        _, r = _solve(K, Q, np.exp(log_gamma), Q0)
        return np.r_[r.real.ravel(), r.imag.ravel()]

    lower = np.log(K[0] / POLE_RANGE_FACTOR)
    upper = np.log(K[-1] * POLE_RANGE_FACTOR)
    start = np.clip(np.log(gamma), lower + 1e-9, upper - 1e-9)
    sol = least_squares(stacked, start, bounds=(lower, upper), xtol=1e-10, ftol=1e-10)
    trial = np.sort(np.exp(sol.x))
    if np.unique(trial).size != trial.size:
        return gamma, *_solve(K, Q, gamma, Q0), False
    coef, trial_residual = _solve(K, Q, trial, Q0)
    if np.sum(np.abs(trial_residual) ** 2) <= np.sum(np.abs(residual) ** 2):
        return trial, coef, trial_residual, True
    coef, residual = _solve(K, Q, gamma, Q0)
    return gamma, coef, residual, False
