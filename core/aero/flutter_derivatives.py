"""Scanlan's flutter derivatives: the table, the thin plate and the sign check.

The self-excited loads per unit span on a deck section (paper section 3.4,
eq. 18-19), in flaptui's convention (docs/conventions.md, "Coordinates and
signs" and "Aerodynamic loads": heave ``h`` positive **down**, pitch ``alpha``
positive **nose-up** about mid-chord, lift ``L`` positive down, moment ``M``
positive nose-up, ``B = 2 b`` the deck width, ``K = omega B / U``)::

    L = 1/2 rho U^2 B   [K H1* h'/U + K H2* B alpha'/U + K^2 H3* alpha + K^2 H4* h/B]
    M = 1/2 rho U^2 B^2 [K A1* h'/U + K A2* B alpha'/U + K^2 A3* alpha + K^2 A4* h/B]

For harmonic motion this is ``[L, M] = U^2 Q(iK) [h, alpha]`` (eq. 22).

What this module offers:

- :class:`FlutterDerivatives` -- a table of the eight derivatives against
  ``K``, with :meth:`FlutterDerivatives.q_matrix` (eq. 22).
- :func:`thin_plate` -- the flat-plate derivatives from Theodorsen's ``C(k)``
  (eq. 20, checked term by term against Theodorsen's loads).
- :func:`check_signs` -- the convention sanity check of a measured table.

A table is read from and written to CSV by `core.aero.derivatives_csv`, and
fitted by Roger's rational approximation in `core.aero.roger`.
``docs/method-flutter-derivatives.md`` gives the derivations, the CSV format,
the pole rule and the measured fit errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from core.aero.theodorsen import theodorsen
from core.errors import InputError, Problem

__all__ = [
    "DERIVATIVE_NAMES",
    "THIN_PLATE_STEADY_SLOPES",
    "FlutterDerivatives",
    "check_signs",
    "thin_plate",
]

#: The eight derivatives, in the order of the CSV columns and of the fields.
DERIVATIVE_NAMES = ("H1", "H2", "H3", "H4", "A1", "A2", "A3", "A4")

#: Thin-plate steady slopes ``(dC_L/dalpha, dC_M/dalpha)``: lift up per radian
#: normalised by ``1/2 rho U^2 B`` (``2 pi``), moment nose-up about mid-chord
#: normalised by ``1/2 rho U^2 B^2`` (lift at the quarter chord, ``B/4`` ahead).
THIN_PLATE_STEADY_SLOPES = (2.0 * math.pi, math.pi / 2.0)

# Sign check: fraction of rows whose sign must disagree before a derivative
# counts as "flipped", and the magnitude band (ratio to the thin plate) outside
# which the normalisation is questioned. A B-vs-b or 1/2-vs-1 normalisation
# error moves the ratio by a factor 2 to 4.
_FLIP_FRACTION = 0.5
_MAGNITUDE_BAND = 1.8


# ---------------------------------------------------------------------------
# The table
# ---------------------------------------------------------------------------


def _as_vector(values: ArrayLike, name: str, problems: list[Problem]) -> np.ndarray:
    """One read-only 1-D float array, with problems recorded (not raised)."""
    try:
        arr = np.atleast_1d(np.asarray(values, dtype=float)).copy()
    except (TypeError, ValueError):
        problems.append(Problem(f"derivatives.{name}", f"must be numbers, got {values!r}"))
        return np.empty(0)
    if arr.ndim != 1:
        problems.append(Problem(f"derivatives.{name}", f"must be 1-D, got shape {arr.shape}"))
    elif not np.all(np.isfinite(arr)):
        problems.append(Problem(f"derivatives.{name}", "must be finite (no NaN or inf)"))
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True, eq=False)
class FlutterDerivatives:
    """Scanlan's eight flutter derivatives tabulated against ``K``.

    The convention is the module's (eq. 18-19 in the module docstring): ``h``
    down, ``alpha`` nose-up about mid-chord, lift down, moment nose-up,
    normalised with the deck width ``B`` and ``K = omega B / U``.

    Parameters
    ----------
    K : ndarray, shape (n,)
        Reduced frequency ``omega B / U`` (dimensionless), strictly
        increasing, all ``> 0``.
    H1, H2, H3, H4, A1, A2, A3, A4 : ndarray, shape (n,)
        The derivatives at ``K`` (dimensionless).
    source : str
        Where the table came from (``"thin plate"``, a file path), for messages.
    steady_slopes : (float, float) or None
        Steady slopes ``(dC_L/dalpha, dC_M/dalpha)`` per radian, if known:
        lift positive **up** normalised by ``1/2 rho U^2 B``, moment nose-up
        about mid-chord normalised by ``1/2 rho U^2 B^2`` (the thin plate:
        ``(2 pi, pi/2)``). They are the ``K -> 0`` limits ``-K^2 H3*`` and
        ``K^2 A3*``; :func:`~core.aero.roger.roger_fit` pins ``P0`` to them
        when given.
    warnings : tuple of str
        Convention warnings from :func:`check_signs` (set by
        :func:`~core.aero.derivatives_csv.load_table`; empty if none).

    Raises
    ------
    InputError
        If the arrays are not 1-D, of equal length, finite, or ``K`` is not
        positive and strictly increasing.
    """

    K: np.ndarray
    H1: np.ndarray
    H2: np.ndarray
    H3: np.ndarray
    H4: np.ndarray
    A1: np.ndarray
    A2: np.ndarray
    A3: np.ndarray
    A4: np.ndarray
    source: str = ""
    steady_slopes: tuple[float, float] | None = None
    warnings: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        problems: list[Problem] = []
        for name in ("K", *DERIVATIVE_NAMES):
            # Frozen: store the validated read-only copy through object.__setattr__.
            object.__setattr__(self, name, _as_vector(getattr(self, name), name, problems))
        if problems:
            raise InputError(problems)
        n = self.K.size
        for name in DERIVATIVE_NAMES:
            if getattr(self, name).size != n:
                problems.append(
                    Problem(
                        f"derivatives.{name}",
                        f"must have one value per K ({n}), got {getattr(self, name).size}",
                    )
                )
        if n == 0:
            problems.append(Problem("derivatives.K", "must not be empty"))
        elif np.any(self.K <= 0.0):
            problems.append(Problem("derivatives.K", "must be > 0 (K = omega B / U)"))
        elif np.any(np.diff(self.K) <= 0.0):
            problems.append(Problem("derivatives.K", "must be strictly increasing"))
        if self.steady_slopes is not None:
            slopes = tuple(float(v) for v in self.steady_slopes)
            if len(slopes) != 2 or not all(math.isfinite(v) for v in slopes):
                problems.append(
                    Problem(
                        "derivatives.steady_slopes",
                        f"must be two finite numbers (dCL/dalpha, dCM/dalpha), "
                        f"got {self.steady_slopes!r}",
                    )
                )
            object.__setattr__(self, "steady_slopes", slopes)
        object.__setattr__(self, "warnings", tuple(str(w) for w in self.warnings))
        if problems:
            raise InputError(problems)

    @property
    def Vr(self) -> np.ndarray:
        """Reduced velocity ``U / (f B) = 2 pi / K`` (dimensionless), shape (n,)."""
        return 2.0 * np.pi / self.K

    def __len__(self) -> int:
        return int(self.K.size)

    def q_matrix(self, rho: float, B: float) -> np.ndarray:
        """Aerodynamic transfer matrix ``Q(iK)`` of eq. 22.

        ``[L, M] = U^2 Q(iK) [h, alpha]`` for harmonic motion
        ``h = h0 exp(i omega t)``, ``alpha = alpha0 exp(i omega t)``::

            Q = 1/2 rho [[K^2 (H4* + i H1*),    B K^2 (H3* + i H2*)],
                         [B K^2 (A4* + i A1*),  B^2 K^2 (A3* + i A2*)]]

        (from eq. 18-19 with ``h' = i omega h`` and ``omega / U = K / B``;
        the printed eq. 22 has the same ``B`` factors).

        Parameters
        ----------
        rho : float
            Air density (kg/m^3), > 0.
        B : float
            Deck width (m), > 0.

        Returns
        -------
        ndarray of complex, shape (n, 2, 2)
            Units: ``Q11`` kg/m^3, ``Q12`` and ``Q21`` kg/m^2, ``Q22`` kg/m
            (so that ``U^2 Q q`` is N/m and N m/m).
        """
        _check_positive(rho=rho, B=B)
        K2 = self.K**2
        Q = np.empty((len(self), 2, 2), dtype=complex)
        Q[:, 0, 0] = K2 * (self.H4 + 1j * self.H1)
        Q[:, 0, 1] = B * K2 * (self.H3 + 1j * self.H2)
        Q[:, 1, 0] = B * K2 * (self.A4 + 1j * self.A1)
        Q[:, 1, 1] = B**2 * K2 * (self.A3 + 1j * self.A2)
        return 0.5 * rho * Q

    def q_steady(self, rho: float, B: float) -> np.ndarray | None:
        """``Q(0)`` from :attr:`steady_slopes`, shape (2, 2), or None if not known.

        A steady heave is a rigid translation in uniform flow and carries no
        load, so the first column is zero for any section; the second holds
        the steady lift (down) and moment slopes.
        """
        if self.steady_slopes is None:
            return None
        _check_positive(rho=rho, B=B)
        cl, cm = self.steady_slopes
        return 0.5 * rho * np.array([[0.0, -B * cl], [0.0, B**2 * cm]])


def _check_positive(**values: object) -> None:
    """Raise InputError unless every value is a finite real number > 0."""
    problems = [
        Problem(name, f"must be a finite number > 0, got {value!r}")
        for name, value in values.items()
        if not _is_positive(value)
    ]
    if problems:
        raise InputError(problems)


def _is_positive(value: object) -> bool:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        return False
    return math.isfinite(value) and value > 0


# ---------------------------------------------------------------------------
# Thin plate
# ---------------------------------------------------------------------------


def thin_plate(K: ArrayLike) -> FlutterDerivatives:
    """Flat-plate flutter derivatives from Theodorsen's function (paper eq. 20).

    With ``C(k) = F + i G`` at ``k = K / 2``::

        H1* = -2 pi F / K                    A1* = pi F / (2 K)
        H2* = -pi/(2K) [1 + F + 4 G / K]     A2* = -pi/(2 K^2) [K/4 - G - K F / 4]
        H3* = -pi/K^2 [2 F - G K / 2]        A3* = pi/(2 K^2) [K^2/32 + F - K G / 4]
        H4* = pi/2 [1 + 4 G / K]             A4* = -pi G / (2 K)

    These are Theodorsen's loads (a = 0, no flap) rewritten in the form of
    eq. 18-19; every term of the printed eq. 20 was re-derived and agrees
    (docs/method-flutter-derivatives.md; the tests compare the loads with
    Theodorsen's to 1e-10).

    Parameters
    ----------
    K : array_like, shape (n,) or scalar
        Reduced frequency ``omega B / U``, > 0 and strictly increasing.

    Returns
    -------
    FlutterDerivatives
        ``source = "thin plate"``, ``steady_slopes = (2 pi, pi/2)``.

    Raises
    ------
    InputError
        If ``K`` is not positive, finite and strictly increasing.
    """
    problems: list[Problem] = []
    K = _as_vector(K, "K", problems)
    if not problems and (K.size == 0 or np.any(K <= 0.0)):
        problems.append(Problem("derivatives.K", "must be non-empty and > 0 (K = omega B / U)"))
    if problems:
        raise InputError(problems)
    C = theodorsen(K / 2.0)
    F, G = C.real, C.imag
    pi = np.pi
    return FlutterDerivatives(
        K=K,
        H1=-2.0 * pi * F / K,
        H2=-pi / (2.0 * K) * (1.0 + F + 4.0 * G / K),
        H3=-pi / K**2 * (2.0 * F - G * K / 2.0),
        H4=pi / 2.0 * (1.0 + 4.0 * G / K),
        A1=pi * F / (2.0 * K),
        A2=-pi / (2.0 * K**2) * (K / 4.0 - G - K * F / 4.0),
        A3=pi / (2.0 * K**2) * (K**2 / 32.0 + F - K * G / 4.0),
        A4=-pi * G / (2.0 * K),
        source="thin plate",
        steady_slopes=THIN_PLATE_STEADY_SLOPES,
    )


# ---------------------------------------------------------------------------
# Sign and normalisation check
# ---------------------------------------------------------------------------

#: Derivatives whose sign is the same for the thin plate at every K and for
#: nearly every deck tested (heave damping H1* < 0, steady lift H3* < 0,
#: A1* > 0, torsional damping A2* < 0, steady moment A3* > 0). H2* and H4*
#: change sign with K even for the plate, and the small A4* is left out too, so
#: these three say nothing about conventions.
_ROBUST = ("H1", "H3", "A1", "A2", "A3")

#: Which load and which motion each derivative couples: (load, motion).
_COUPLES = {
    "H1": ("L", "h"),
    "H3": ("L", "alpha"),
    "A1": ("M", "h"),
    "A2": ("M", "alpha"),
    "A3": ("M", "alpha"),
}

_REVERSED = {
    "L": "lift positive up",
    "M": "moment positive nose-down",
    "h": "h positive up",
    "alpha": "alpha positive nose-down",
}


def _conventions_for(flipped: frozenset[str]) -> list[str]:
    """Descriptions of the sign conventions that flip exactly ``flipped``.

    A derivative changes sign when exactly one of its load and its motion is
    reversed. Each pattern is produced by two conventions (one the overall
    negation of the other), both are named.
    """
    found = []
    quantities = ("L", "M", "h", "alpha")
    for mask in range(1, 16):
        reversed_ = {q for i, q in enumerate(quantities) if mask >> i & 1}
        pattern = frozenset(
            name
            for name, (load, motion) in _COUPLES.items()
            if (load in reversed_) != (motion in reversed_)
        )
        if pattern == flipped:
            found.append(", ".join(_REVERSED[q] for q in quantities if q in reversed_))
    return found


def check_signs(derivatives: FlutterDerivatives) -> list[str]:
    """Warnings for a table that looks like it uses another convention.

    Two checks against the thin plate at the table's own ``K``:

    1. **Signs** of the robust derivatives (H1* < 0, H3* < 0, A1* > 0,
       A2* < 0, A3* > 0). A derivative whose sign disagrees on more than half
       the rows is reported. When the set of disagreeing derivatives is the
       one a reversed quantity would produce (e.g. ``h`` measured up flips
       H1*, H4*, A1*, A4*, of which H1* and A1* are robust), the warning names
       that convention. A2* > 0 alone is also what a bluff section prone to
       torsional flutter shows at high ``Vr``; the warning says so.
    2. **Magnitude**: the median of ``|table / thin plate|`` over the robust
       derivatives and rows. Outside ``[1/1.8, 1.8]`` the normalisation is
       questioned: half-chord ``b`` and ``k = omega b / U`` instead of ``B``
       and ``K`` multiply H1*, A1* by 2 and H3*, A2*, A3* by 4; ``rho U^2``
       instead of ``1/2 rho U^2`` halves all of them.

    Parameters
    ----------
    derivatives : FlutterDerivatives

    Returns
    -------
    list of str
        Empty when the table looks like flaptui's convention.
    """
    plate = thin_plate(derivatives.K)
    warnings: list[str] = []
    flipped = []
    for name in _ROBUST:
        table = getattr(derivatives, name)
        ref = getattr(plate, name)
        disagree = np.sign(table) == -np.sign(ref)
        if disagree.mean() > _FLIP_FRACTION:
            flipped.append(name)
    if flipped:
        names = ", ".join(f"{n}*" for n in flipped)
        where = f"{derivatives.source}: " if derivatives.source else ""
        message = (
            f"{where}{names} {'has' if len(flipped) == 1 else 'have'} the opposite sign to "
            "the thin plate on most rows (flaptui: h down, alpha nose-up, lift down, "
            "moment nose-up)"
        )
        conventions = _conventions_for(frozenset(flipped))
        if conventions:
            message += "; the table looks like it uses " + " or ".join(
                f"({c})" for c in conventions
            )
        if flipped == ["A2"]:
            message += (
                "; A2* > 0 alone can also be genuine: bluff sections prone to torsional "
                "flutter have it at high Vr"
            )
        warnings.append(message)
    ratios = np.concatenate([np.abs(getattr(derivatives, n) / getattr(plate, n)) for n in _ROBUST])
    median = float(np.median(ratios))
    if not 1.0 / _MAGNITUDE_BAND <= median <= _MAGNITUDE_BAND:
        where = f"{derivatives.source}: " if derivatives.source else ""
        warnings.append(
            f"{where}the robust derivatives are {median:.2g} times the thin plate's "
            "(median): check the normalisation (flaptui uses the deck width B, "
            "K = omega B / U and 1/2 rho U^2; half-chord b with k = omega b / U gives "
            "2x H1*, A1* and 4x H3*, A2*, A3*; rho U^2 gives 0.5x), or the section is "
            "far from a flat plate"
        )
    return warnings
