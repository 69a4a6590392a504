"""Stability margins of a designed loop: the delay margin and the multiloop disk margin.

Convention (``docs/conventions.md``): plant ``P`` (``m`` flap inputs, ``p``
sensors), **positive feedback** ``u = K y``, stable when every eigenvalue of
``closed_loop(P, K).A`` has Re < 0.  Responses: `ModalResponse`, shared.

Delay margin.  A delay ``tau`` common to every channel (a scalar delay
commutes with the loop) gives ``det(I - exp(-s tau) P(s) K(s)) = 0``, whose
roots reach ``s = i w`` only where an eigenvalue ``lam`` of the ``p x p``
loop ``L(i w) = P(i w) K(i w)`` has ``|lam| = 1`` and ``w tau = arg(lam) mod
2 pi`` (frequency sweeping: Chen, Gu and Nett, Systems & Control Letters 26,
1995, 107-117; Gu, Kharitonov and Chen, "Stability of Time-Delay Systems",
Birkhauser 2003, ch. 2); the margin is the smallest such ``tau > 0``.  The
moduli sorted in descending order are continuous in ``w``: a crossing is a
sign change of some ``r_j - 1`` between grid neighbours (where ``#{i :
|lam_i| > 1}`` changes), bracketed to ``1e-12`` relative, no eigenvalue
tracking; two crossings between grid points show as a dip of ``r_j``
towards 1 (golden sections).  Grid: `loop_grid` of the poles and ``w = 0``,
extended by decades until ``|lam| < 1`` at its top.  If ``D_P D_K`` (the
loop at infinite frequency) has a spectral radius ``>= 1``, the delayed loop
is a neutral system whose difference equation ``y(t) = D_P D_K y(t - tau)``
is unstable for any ``tau > 0`` (Hale and Verduyn Lunel, "Introduction to
Functional Differential Equations", Springer 1993, ch. 9): margin 0.  No
crossing: any delay (inf).

Disk margin.  Seiler, Packard and Gahinet, "An introduction to disk
margins", IEEE Control Systems Magazine 40(5), 2020, 78-95: every channel at
the broken point is multiplied by ``(1 + delta/2)/(1 - delta/2)``, ``|delta|
<= alpha`` (skew 0), independently; for a negative-feedback loop ``L``, ``S = (I +
L)^-1``, the loop stays stable iff ``alpha < 1 / sup_w mu(S - I/2)``.  Ours
broken at the plant input is ``L = -K P`` (``S = (I - K P)^-1``), at the
output ``L = -P K``.  ``mu <= inf_D sigma_max(D M D^-1)`` (Packard and Doyle,
Automatica 29(1), 1993, 71-109; equal up to three channels), so ``alpha`` is
guaranteed over the frequencies evaluated.  ``D``: Osborne's balancing (J.
ACM 7, 1960, 338-345), tightened at the worst frequency by BFGS on ``log D``
(convex: Sezginer and Overton, IEEE Trans. Automatic Control 35(2), 1990,
229-230).  ``1 / ||S - I/2||_inf = 2 / ||S - T||_inf`` (unstructured) is
reported as a lower bound.  Gains ``[(2 - a)/(2 + a), (2 + a)/(2 - a)]``,
``20 log10((2 + a)/(2 - a))`` dB, phase ``+-2 atan(a/2)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.control.loop_frequency import ModalResponse, largest_singular_values, loop_grid
from core.control.mu_bound import mu_upper, sigma_max, tighten
from core.control.robustness import _is_stable, closed_loop
from core.control.systems import SystemLike, as_abcd
from core.errors import InputError, NumericalError, Problem
from core.jsonsafe import finite_or_none
from core.result import Result

#: Where the disk margin breaks the loop.
SIDES = ("input", "output")

_CROSSING_RTOL = 1e-12  # relative width of a bracketed crossing
_MAX_EXTENSION_DECADES = 12  # how far the delay grid may grow past its top
_KEEP_PEAKS = 3  # local maxima of a disk bound refined in frequency
_GOLDEN_ITERATIONS = 26  # golden sections: the bracket shrinks by 0.618 each
_GOLD = (math.sqrt(5.0) - 1.0) / 2.0


@dataclass(frozen=True)
class DelayMargin(Result):
    """The largest delay common to all loop channels that keeps the loop stable.

    Attributes
    ----------
    stable : bool
        Whether the nominal loop (no delay) is stable.
    delay_s : float or None
        Delay margin (s); ``math.inf``: no loop eigenvalue reaches the unit
        circle; ``0.0``: a neutral loop; ``None``: the loop is not stable.
    omega, phase_deg : float or None
        Frequency of the critical crossing (rad/s; `frequency_hz` in Hz) and
        the phase there of the loop eigenvalue on the unit circle (deg, in
        ``[0, 360)``): the lag the delay adds, ``omega * delay_s``.
    loop_at_infinity : float
        Spectral radius of ``D_P D_K`` (dimensionless).
    crossings : tuple of (float, float)
        Every crossing found, ``(omega rad/s, delay s)``, by delay.  And `notes`.
    """

    stable: bool
    delay_s: float | None
    omega: float | None = None
    phase_deg: float | None = None
    loop_at_infinity: float = 0.0
    crossings: tuple[tuple[float, float], ...] = ()
    notes: tuple[str, ...] = ()

    @property
    def frequency_hz(self) -> float | None:
        """`omega` in Hz."""
        return None if self.omega is None else self.omega / (2 * math.pi)

    @property
    def unbounded(self) -> bool:
        """True when any delay is tolerated."""
        return self.delay_s is not None and math.isinf(self.delay_s)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``None`` for what does not exist, never NaN or inf."""
        return {
            "stable": self.stable,
            "delay_margin_s": finite_or_none(self.delay_s),
            "delay_unbounded": self.unbounded,
            "omega": finite_or_none(self.omega),
            "frequency_hz": finite_or_none(self.frequency_hz),
            "phase_deg": finite_or_none(self.phase_deg),
            "loop_at_infinity": finite_or_none(self.loop_at_infinity),
            "crossings": [{"omega": w, "delay_s": t} for w, t in self.crossings],
            "notes": list(self.notes),
        }


@dataclass(frozen=True)
class DiskMargin(Result):
    """The symmetric (skew 0) multiloop disk margin at the plant input or output.

    Attributes
    ----------
    stable : bool
        Whether the nominal loop is stable.
    at : str
        ``"input"`` (the ``m`` flap channels) or ``"output"`` (the ``p`` sensors).
    alpha, omega : float or None
        Disk margin (dimensionless), ``1 /`` the peak D-scaled upper bound of
        ``mu(S - I/2)``: simultaneous independent gain-phase disks in all
        channels that the loop is guaranteed to stand; ``None`` if it is not
        stable.  The frequency of the peak (rad/s, ``math.inf`` at infinite
        frequency; `frequency_hz` in Hz).
    alpha_unstructured, omega_unstructured : float or None
        ``1 / ||S - I/2||_inf`` (a full complex perturbation), ``<= alpha``,
        and the frequency of that peak (rad/s).
    channels : int
        Number of perturbed channels.
    notes : tuple of str
    """

    stable: bool
    at: str
    alpha: float | None
    omega: float | None = None
    alpha_unstructured: float | None = None
    omega_unstructured: float | None = None
    channels: int = 0
    notes: tuple[str, ...] = ()

    @property
    def frequency_hz(self) -> float | None:
        """`omega` in Hz."""
        return None if self.omega is None else self.omega / (2 * math.pi)

    @property
    def gain_range(self) -> tuple[float, float] | None:
        """Gain factors ``((2 - a)/(2 + a), (2 + a)/(2 - a))`` all channels may take at once."""
        a = self.alpha
        return None if a is None else ((2 - a) / (2 + a), (2 + a) / (2 - a) if a < 2 else math.inf)

    @property
    def gain_margin_db(self) -> float | None:
        """``20 log10((2 + a)/(2 - a))`` (dB); ``math.inf`` for ``a >= 2``."""
        return None if self.alpha is None else gain_margin_db(self.alpha)

    @property
    def phase_margin_deg(self) -> float | None:
        """``2 atan(a / 2)`` (deg): the phase all channels may shift by at once, + or -."""
        return None if self.alpha is None else phase_margin_deg(self.alpha)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``None`` for what does not exist, never NaN or inf."""
        gain, gm = self.gain_range, self.gain_margin_db
        return {
            "stable": self.stable,
            "at": self.at,
            "disk_margin": finite_or_none(self.alpha),
            "gain_margin_db": finite_or_none(gm),
            "gain_margin_unbounded": gm is not None and math.isinf(gm),
            "gain_range": None if gain is None else [finite_or_none(g) for g in gain],
            "phase_margin_deg": finite_or_none(self.phase_margin_deg),
            "omega": finite_or_none(self.omega),
            "frequency_hz": finite_or_none(self.frequency_hz),
            "disk_margin_unstructured": finite_or_none(self.alpha_unstructured),
            "omega_unstructured": finite_or_none(self.omega_unstructured),
            "channels": self.channels,
            "notes": list(self.notes),
        }


#: Keys of the parts' dictionaries that `LoopMargins.to_dict` prefixes.
_PREFIXED = {
    "delay_": ("stable", "omega", "frequency_hz", "phase_deg", "crossings", "notes"),
    "disk_": ("stable", "at", "omega", "frequency_hz", "omega_unstructured", "channels", "notes"),
}


@dataclass(frozen=True)
class LoopMargins(Result):
    """The delay margin and the disk margin of one loop."""

    delay: DelayMargin
    disk: DiskMargin

    @property
    def stable(self) -> bool:
        """Whether the nominal loop is stable."""
        return self.delay.stable

    def to_dict(self) -> dict[str, Any]:
        """Both parts' dictionaries, their own keys prefixed ``delay_``/``disk_`` (JSON-ready).

        ``delay_margin_s`` is ``None`` for an unstable loop and for an unbounded
        margin: ``delay_unbounded`` tells which.
        """
        out: dict[str, Any] = {"stable": self.stable}
        for prefix, part in (("delay_", self.delay), ("disk_", self.disk)):
            own = _PREFIXED[prefix]
            out.update({prefix + k if k in own else k: v for k, v in part.to_dict().items()})
        out["notes"] = [*out.pop("delay_notes"), *out.pop("disk_notes")]
        del out["delay_stable"], out["disk_stable"]
        return out


def gain_margin_db(alpha: float) -> float:
    """Disk-based gain margin ``20 log10((2 + a)/(2 - a))`` (dB) of a disk margin ``a >= 0``."""
    return math.inf if alpha >= 2 else 20.0 * math.log10((2 + alpha) / (2 - alpha))


def phase_margin_deg(alpha: float) -> float:
    """Disk-based phase margin ``2 atan(a / 2)`` (deg) of a disk margin ``a >= 0``."""
    return math.degrees(2.0 * math.atan(alpha / 2.0))


class _Loop:
    """Plant and controller responses, the nominal stability and the frequency grid."""

    def __init__(
        self,
        plant: SystemLike,
        controller: SystemLike,
        grid: ArrayLike | None,
        delay: float = 0.0,
        stable: bool | None = None,
    ):
        A, B, C, D = as_abcd(plant)
        self.delay = float(delay)
        Ak, Bk, Ck, Dk = as_abcd(controller)
        self.m, self.p = B.shape[1], C.shape[0]
        if Dk.shape != (self.m, self.p):
            got = f"got {Dk.shape[1]} inputs and {Dk.shape[0]} outputs"
            message = f"must have {self.p} inputs and {self.m} outputs for this plant, {got}"
            raise InputError(Problem("controller", message))
        try:
            self.stable = (
                _is_stable(closed_loop((A, B, C, D), (Ak, Bk, Ck, Dk)).A)
                if stable is None
                else bool(stable)
            )
        except NumericalError:  # I - D_P D_K is singular
            self.stable = False
        self.notes = () if self.stable else ("the nominal loop is unstable or ill-posed",)
        self.loop_at_infinity = D @ Dk  # (p, p)
        self.plant, self.controller = ModalResponse(A, B, C, D), ModalResponse(Ak, Bk, Ck, Dk)
        poles = np.concatenate([self.plant.poles, self.controller.poles])
        if grid is None:
            w = np.r_[0.0, loop_grid(poles)]
        else:
            w = np.unique(np.asarray(grid, dtype=float).ravel())
            if w.size < 3 or not np.all(np.isfinite(w)) or w[0] < 0:
                raise InputError(Problem("grid", "must hold 3 or more finite frequencies >= 0"))
        # an undamped pole (the loop may still be stable) has no response at its frequency
        axis = np.abs(poles.imag)[np.abs(poles.real) <= 1e-10 * np.abs(poles)]
        near = np.abs(w[:, None] - axis[None, :]) <= 1e-10 * np.maximum(axis, 1e-9)[None, :]
        self.grid = w[~near.any(axis=1)]
        self.on_grid = self.responses(self.grid) if self.stable else None

    def responses(self, omega: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        """``P(i w) exp(-i w delay)`` (k, p, m) and ``K(i w)`` (k, m, p)."""
        Pw, Kw = self.plant(omega), self.controller(omega)
        if self.delay:
            Pw = Pw * np.exp(-1j * omega * self.delay)[:, None, None]
        if not (np.all(np.isfinite(Pw)) and np.all(np.isfinite(Kw))):
            raise NumericalError("margins: a plant or controller response is not finite")
        return Pw, Kw


def _golden(f: Callable[[NDArray], NDArray], lo: NDArray, hi: NDArray) -> tuple[NDArray, NDArray]:
    """Golden sections minimising ``f`` (a value per bracket) on all brackets: best x, f."""
    a, b = lo.astype(float), hi.astype(float)
    c, d = b - _GOLD * (b - a), a + _GOLD * (b - a)
    fc, fd = f(c), f(d)
    xs, fs = [lo, hi, c, d], [f(lo), f(hi), fc, fd]
    for _ in range(_GOLDEN_ITERATIONS):
        left = fc <= fd  # the minimum is in [a, d]: the old c becomes the new d
        a, b = np.where(left, a, c), np.where(left, d, b)
        x = np.where(left, b - _GOLD * (b - a), a + _GOLD * (b - a))
        fx = f(x)
        c, d = np.where(left, x, d), np.where(left, c, x)
        fc, fd = np.where(left, fx, fd), np.where(left, fc, fx)
        xs, fs = [*xs, x], [*fs, fx]
    j, rows = np.argmin(np.stack(fs), axis=0), np.arange(len(lo))
    return np.stack(xs)[j, rows], np.stack(fs)[j, rows]


def _sorted_moduli(L: NDArray[np.complex128]) -> NDArray[np.float64]:
    """Moduli of the eigenvalues of each loop matrix, in descending order, (k, p)."""
    return -np.sort(-np.abs(np.linalg.eigvals(L)), axis=1)


def delay_margin(
    plant: SystemLike, controller: SystemLike, *, grid: ArrayLike | None = None
) -> DelayMargin:
    """The largest delay common to all loop channels for which the loop stays stable.

    Parameters
    ----------
    plant : control.StateSpace or (A, B, C, D)
        ``m`` inputs, ``p`` outputs (time in s).
    controller : control.StateSpace or (Ak, Bk, Ck, Dk)
        ``p`` inputs, ``m`` outputs; positive feedback ``u = K y``.
    grid : array_like, optional
        Frequencies (rad/s, >= 0); default `loop_grid` of the poles and 0;
        extended by decades until every loop eigenvalue is inside the unit
        circle at its top.

    Returns
    -------
    DelayMargin
        ``delay_s`` (s): ``math.inf`` for any delay, ``0`` for a neutral
        loop, ``None`` when the nominal loop is not stable.  Raises
        `InputError` (a controller that does not fit, a bad grid) and
        `NumericalError` (a response not finite; ``|lam| >= 1`` 12 decades on).
    """
    return _delay(_Loop(plant, controller, grid))


def _delay(loop: _Loop) -> DelayMargin:
    rho = float(np.abs(np.linalg.eigvals(loop.loop_at_infinity)).max(initial=0.0))
    if not loop.stable:
        return DelayMargin(False, None, loop_at_infinity=rho, notes=loop.notes)
    if rho >= 1:
        note = (
            f"D_P D_K (the loop at infinite frequency) has spectral radius {rho:.4g} >= 1: "
            "with any delay the loop is an unstable neutral system; delay margin 0"
        )
        return DelayMargin(True, 0.0, loop_at_infinity=rho, notes=(note,))

    def moduli(freqs: NDArray[np.float64]) -> NDArray[np.float64]:
        return _sorted_moduli(np.matmul(*loop.responses(freqs)))

    w, r = loop.grid, _sorted_moduli(np.matmul(*loop.on_grid))
    for _ in range(_MAX_EXTENSION_DECADES):
        if r[-1, 0] < 1:
            break
        more = np.geomspace(w[-1], 10 * w[-1], 81)[1:]
        w, r = np.r_[w, more], np.vstack([r, moduli(more)])
    if r[-1, 0] >= 1:
        raise NumericalError(f"delay margin: loop eigenvalues outside |lam| = 1 at {w[-1]:.3g}")
    lo, hi, col = _brackets(w, r, moduli)
    if lo.size == 0:
        note = "no loop eigenvalue reaches the unit circle: any delay is tolerated"
        return DelayMargin(True, math.inf, loop_at_infinity=rho, notes=(note,))
    omega = np.sort(_bracket_roots(lo, hi, col, moduli))
    omega = omega[np.r_[True, np.diff(omega) > 1e-9 * omega[1:]]]  # found from two brackets
    lam = np.linalg.eigvals(np.matmul(*loop.responses(omega)))
    pick = np.argmin(np.abs(np.abs(lam) - 1.0), axis=1)  # the one on the unit circle
    theta = np.mod(np.angle(lam[np.arange(len(omega)), pick]), 2 * math.pi)
    tau = theta / omega
    order = np.argsort(tau)
    best, crossings = int(order[0]), tuple((float(omega[i]), float(tau[i])) for i in order)
    phase = math.degrees(float(theta[best]))
    return DelayMargin(True, float(tau[best]), float(omega[best]), phase, rho, crossings)


def _brackets(
    w: NDArray, r: NDArray, moduli: Callable[[NDArray], NDArray]
) -> tuple[NDArray, NDArray, NDArray]:
    """Brackets ``[lo, hi]`` (rad/s) of one crossing of ``r_col = 1`` each."""
    e = r - 1.0  # (k, p)
    i, j = np.nonzero((e[1:] > 0) != (e[:-1] > 0))
    lo, hi, col = [w[i]], [w[i + 1]], [j]
    # Two crossings between grid points: e_j keeps its sign at three
    # neighbours but the middle one is closest to zero and nearer to it than
    # the curvature there; search that bracket for the extremum towards zero.
    mid = e[1:-1]
    same = (np.sign(e[:-2]) == np.sign(mid)) & (np.sign(e[2:]) == np.sign(mid))
    closest = (np.abs(mid) <= np.abs(e[:-2])) & (np.abs(mid) <= np.abs(e[2:]))
    ci, cj = np.nonzero(same & closest & (np.abs(mid) < np.abs(e[:-2] - 2 * mid + e[2:])))
    if ci.size:
        sign, a, b = np.sign(mid[ci, cj]), w[ci], w[ci + 2]
        x, fx = _golden(lambda f: sign * (moduli(f)[np.arange(len(f)), cj] - 1.0), a, b)
        hit = fx < 0
        lo, hi, col = [*lo, a[hit], x[hit]], [*hi, x[hit], b[hit]], [*col, cj[hit], cj[hit]]
    return np.concatenate(lo), np.concatenate(hi), np.concatenate(col)


def _bracket_roots(
    lo: NDArray, hi: NDArray, col: NDArray, moduli: Callable[[NDArray], NDArray]
) -> NDArray[np.float64]:
    """Brackets of roots of ``r_col - 1`` shrunk to 1e-12 relative (Illinois false position)."""
    rows = np.arange(len(lo))
    f_lo, f_hi = moduli(lo)[rows, col] - 1.0, moduli(hi)[rows, col] - 1.0
    kept = np.zeros(len(lo))  # +1: the high end was kept last, -1: the low end
    for _ in range(200):
        done = hi - lo <= _CROSSING_RTOL * hi
        if np.all(done):
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            x = hi - f_hi * (hi - lo) / (f_hi - f_lo)
        x = np.where(np.isfinite(x) & (x > lo) & (x < hi), x, 0.5 * (lo + hi))
        fx = moduli(x)[rows, col] - 1.0
        right = (fx > 0) == (f_lo > 0)  # the root is in [x, hi]
        exact = fx == 0  # a root hit: the bracket collapses onto it
        new_lo, new_hi = np.where(right | exact, x, lo), np.where(right & ~exact, hi, x)
        new_flo = np.where(right, fx, np.where(kept == -1, 0.5 * f_lo, f_lo))
        new_fhi = np.where(right, np.where(kept == 1, 0.5 * f_hi, f_hi), fx)
        lo, hi = np.where(done, lo, new_lo), np.where(done, hi, new_hi)
        f_lo, f_hi = np.where(done, f_lo, new_flo), np.where(done, f_hi, new_fhi)
        kept = np.where(right, 1.0, -1.0)
    return 0.5 * (lo + hi)


def _offset_sensitivity(Pw: NDArray, Kw: NDArray, at: str) -> NDArray[np.complex128]:
    """``S - I/2`` of the negative-feedback loop broken at ``at``, shape (k, n, n)."""
    p, m = Pw.shape[1:]
    R = np.eye(p) - Pw @ Kw  # the return difference at the output, I - P K
    if at == "input":  # (I - K P)^-1 = I + K (I - P K)^-1 P: a p x p solve
        return Kw @ np.linalg.solve(R, Pw) + 0.5 * np.eye(m)
    return np.linalg.solve(R, np.broadcast_to(np.eye(p), R.shape)) - 0.5 * np.eye(p)


def _peaks(values: NDArray, keep: int) -> NDArray[np.intp]:
    """Indices of the ``keep`` largest local maxima of ``values`` (end points included)."""
    v = np.r_[-np.inf, values, -np.inf]
    idx = np.flatnonzero((v[1:-1] >= v[:-2]) & (v[1:-1] >= v[2:]))
    return idx[np.argsort(values[idx])[::-1][:keep]]


def disk_margin(
    plant: SystemLike, controller: SystemLike, *, at: str = "input", grid: ArrayLike | None = None
) -> DiskMargin:
    """The symmetric multiloop disk margin (Seiler, Packard and Gahinet 2020).

    Parameters
    ----------
    plant, controller, grid
        As in `delay_margin` (positive feedback ``u = K y``).
    at : {"input", "output"}
        Break the loop at the plant input (the ``m`` flap channels; the
        negative-feedback loop ``-K P``) or output (the ``p`` sensors;
        ``-P K``).  Every channel there varies independently and at once.

    Returns
    -------
    DiskMargin
        ``alpha`` (dimensionless) with its gain (dB) and phase (deg)
        equivalents; ``None`` when the nominal loop is not stable.  Errors
        as `delay_margin`, and `InputError` for a bad ``at``.
    """
    _check_side(at)
    return _disk(_Loop(plant, controller, grid), at)


def _check_side(at: str) -> None:
    if at not in SIDES:
        raise InputError(Problem("at", f"must be 'input' or 'output', got {at!r}"))


def _disk(loop: _Loop, at: str) -> DiskMargin:
    n = loop.m if at == "input" else loop.p
    if not loop.stable:
        return DiskMargin(False, at, None, channels=n, notes=loop.notes)
    w = loop.grid
    M = _offset_sensitivity(*loop.on_grid, at)
    sigma = sigma_max(M)  # the bound with D = I: unstructured
    # each grid point's bound: state 0 = sigma, 1 = balanced D, 2 = tightened D (or SISO)
    bound, state = sigma.copy(), np.full(len(w), 2 if n == 1 else 0)
    if n > 1:  # sigma bounds the balanced value: balance where it may exceed the first
        first = int(np.argmax(sigma))
        todo = sigma >= mu_upper(M[first : first + 1])[0]
        bound[todo], state[todo] = mu_upper(M[todo]), 1

    # refine the largest local maxima of both bounds in frequency, together
    iu, i_s = _peaks(sigma, _KEEP_PEAKS), _peaks(bound, _KEEP_PEAKS)
    idx, k = np.r_[iu, i_s], len(iu)

    def negative(freqs: NDArray) -> NDArray:
        Mf = _offset_sensitivity(*loop.responses(freqs), at)
        return -np.r_[largest_singular_values(Mf[:k]), mu_upper(Mf[k:])]

    x, fx = _golden(negative, w[np.maximum(idx - 1, 0)], w[np.minimum(idx + 1, len(w) - 1)])
    # the loop at infinite frequency, D_P D_K (S - I/2 = I/2 for a strictly proper loop)
    M_inf = _offset_sensitivity(loop.plant.D[None], loop.controller.D[None], at)
    inf_value = float(sigma_max(M_inf)[0])
    top_u = int(np.argmax(-fx[:k]))
    alpha_u, omega_u = -1.0 / float(fx[top_u]), float(x[top_u])
    if inf_value > -fx[top_u]:
        alpha_u, omega_u = 1.0 / inf_value, math.inf

    # candidates for the structured peak: the refined peaks, infinity and the grid
    # points outside the refined brackets; D is tightened lazily at the largest
    covered = np.zeros(len(w), dtype=bool)
    for i in i_s:
        covered[max(i - 1, 0) : i + 2] = True
    xs = x[k:]
    cand_w = np.r_[xs, math.inf, w[~covered]]
    cand_M = np.concatenate([_offset_sensitivity(*loop.responses(xs), at), M_inf, M[~covered]])
    cand_v = np.r_[-fx[k:], inf_value, bound[~covered]]
    cand_s = np.r_[np.ones(len(xs)), 0, state[~covered]] if n > 1 else np.full(len(cand_w), 2)
    for _ in range(4 * _KEEP_PEAKS):
        done = cand_s == 2
        if cand_v[done].max(initial=-np.inf) >= (1 - 1e-12) * cand_v[~done].max(initial=0.0):
            break
        top = int(np.argmax(np.where(done, -np.inf, cand_v)))
        if cand_s[top] == 0:
            sel = (cand_s == 0) & (cand_v >= cand_v[cand_s > 0].max(initial=0.0))
            cand_v[sel], cand_s[sel] = mu_upper(cand_M[sel]), 1
        else:  # the optimal D there is a good D nearby: try it on every open candidate
            value, d = tighten(cand_M[top])
            cand_v[top], cand_s[top] = min(cand_v[top], value), 2
            rest = (cand_s == 1) & (cand_v > cand_v[top])
            scaled = sigma_max(d[:, None] * cand_M[rest] / d[None, :])
            cand_v[rest] = np.minimum(cand_v[rest], scaled)
    top = int(np.argmax(cand_v))
    alpha = 1.0 / float(cand_v[top])
    return DiskMargin(True, at, alpha, float(cand_w[top]), min(alpha_u, alpha), omega_u, n)


def loop_margins(
    plant: SystemLike,
    controller: SystemLike,
    *,
    at: str = "input",
    grid: ArrayLike | None = None,
    delay: float = 0.0,
    stable: bool | None = None,
) -> LoopMargins:
    """The delay and disk margins of one loop, sharing the responses (see `disk_margin`).

    ``delay`` (s): a delay common to every channel that ``plant`` leaves out,
    applied exactly, ``exp(-i w delay)``, to its response; the delay margin is
    then the delay on top of it.  ``stable``: the nominal loop's verdict when
    the plant leaves the delay out (its eigenvalues cannot give it); default
    the eigenvalues of ``closed_loop(plant, controller)``.
    """
    _check_side(at)
    loop = _Loop(plant, controller, grid, delay, stable)
    return LoopMargins(delay=_delay(loop), disk=_disk(loop, at))


__all__ = [
    "SIDES",
    "DelayMargin",
    "DiskMargin",
    "LoopMargins",
    "delay_margin",
    "disk_margin",
    "gain_margin_db",
    "loop_margins",
    "phase_margin_deg",
]
