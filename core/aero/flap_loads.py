"""Unsteady thin-aerofoil loads on a bridge deck with leading- and trailing-edge flaps.

The deck and its two flaps are one flat plate (the aerofoil) in incompressible
potential flow.  Theodorsen's NACA Report 496 gives the loads of a plate with
one trailing flap; the leading flap follows by superposition (thin-aerofoil
theory is linear in the camber-line motion).  This module gives the
T-functions, the flap geometry, the time-domain split of the loads into
non-circulatory matrices plus one circulatory loop (what a state-space model
needs), and the exact frequency-domain load matrix.  The derivation, the check
of the paper's eq. 29-44 and the validation are in ``docs/method-flaps.md``.

Conventions (``docs/conventions.md``; every function here follows them)
-----------------------------------------------------------------------
- Chordwise coordinate ``x`` from the leading edge ``x = -b`` to the trailing
  edge ``x = +b``; the wind blows towards ``+x`` at speed ``U``.  Positions on
  the chord (axis ``a``, hinges ``c``, ``e``) are in half-chords ``b`` from
  the aerofoil's mid-chord.
- Generalised coordinates ``q = [h, alpha, beta_t, beta_l]``:

  * ``h`` (m): heave of the axis ``x = a b``, positive **down**;
  * ``alpha`` (rad): pitch about the axis, positive **nose-up**;
  * ``beta_t`` (rad): trailing flap relative to the deck, positive in the
    sense of ``alpha``, i.e. **trailing edge down**; hinge at ``x = c b``,
    ``0 < c < 1``;
  * ``beta_l`` (rad): leading flap relative to the deck, positive in the
    sense of ``alpha``, i.e. **leading edge up**; hinge at ``x = e b``,
    ``-1 < e < 0``.

  The downward displacement of the camber line is therefore
  ``z(x) = h + (x - a b) alpha + (x - c b) beta_t [x > c b]
  + (x - e b) beta_l [x < e b]``.
- Loads ``[P, M]`` are the generalised forces conjugate to ``h`` and
  ``alpha``: ``P`` (N/m) the total force positive **down**, ``M`` (N m/m) the
  total moment about the axis positive **nose-up** (flaps massless, so their
  aerodynamic loads pass to the deck in full).
- Time-domain split (the paper's eq. 8 and 29-44, but with the sign of
  ``M_nc, C_nc, K_nc`` chosen so that they are added mass, damping and
  stiffness)::

      [P, M] = -(M_nc q'' + C_nc q' + K_nc q) + w * Cc{ y0 . q + y1 . q' }

  ``Cc`` is Theodorsen's circulation function acting on the scalar input
  ``y`` (the downwash at the three-quarter chord, ``Q`` of NACA 496).

The paper prints its flap columns with the opposite sign of ``M_nc`` (its
loads are ``+M_ncF q''...``) and with its ``beta_l`` of the opposite sense
(leading edge down); see ``docs/method-flaps.md`` before comparing numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.aero.theodorsen import theodorsen
from core.errors import InputError, Problem

#: Names of the generalised coordinates, in the order of the matrix columns.
COORDINATES: tuple[str, ...] = ("h", "alpha", "beta_t", "beta_l")
#: Names of the loads, in the order of the matrix rows.
LOADS: tuple[str, ...] = ("P", "M")

_H, _ALPHA, _TRAIL, _LEAD = range(4)


# --------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------


def _fmt(value: float) -> str:
    return f"{value:g}"


def _require(name: str, value: float, ok: bool, allowed: str) -> None:
    """Raise ``InputError`` (a ``ValueError``) naming the argument and its range."""
    if not ok:
        raise InputError(Problem(name, f"must be {allowed}, got {_fmt(value)}"))


def _finite(name: str, value: float) -> float:
    value = float(value)
    _require(name, value, math.isfinite(value), "a finite number")
    return value


def _positive(name: str, value: float) -> float:
    value = _finite(name, value)
    _require(name, value, value > 0, "> 0")
    return value


def _in_open(name: str, value: float, lo: float, hi: float) -> float:
    value = _finite(name, value)
    _require(name, value, lo < value < hi, f"in ({_fmt(lo)}, {_fmt(hi)})")
    return value


# --------------------------------------------------------------------------
# T-functions
# --------------------------------------------------------------------------


def t_functions(c: float, a: float = 0.0) -> dict[str, float]:
    """Theodorsen's geometric T-functions of a flap hinged at ``c``.

    Parameters
    ----------
    c : float
        Hinge position in half-chords from mid-chord, ``-1 <= c <= 1``
        (dimensionless).  ``c = 1`` is a flap of zero chord; ``c = -1`` a
        "flap" that is the whole plate.
    a : float, optional
        Axis position in half-chords from mid-chord (dimensionless); only
        ``T9``, ``T13`` and ``T14`` depend on it.

    Returns
    -------
    dict[str, float]
        ``"T1"`` ... ``"T14"`` (dimensionless), as defined in Theodorsen's
        NACA Report 496 (1935); ``docs/method-flaps.md`` section 3 uses them.

    Raises
    ------
    InputError
        (a ``ValueError``) if ``c`` is outside ``[-1, 1]`` or ``a`` not finite.
    """
    c = _finite("c", c)
    _require("c", c, -1.0 <= c <= 1.0, "in [-1, 1]")
    a = _finite("a", a)
    m = math.acos(c)
    s = math.sqrt(max(0.0, 1.0 - c * c))
    t: dict[str, float] = {}
    t["T1"] = -s * (2 + c * c) / 3 + c * m
    t["T2"] = c * (1 - c * c) - s * (1 + c * c) * m + c * m * m
    t["T3"] = (
        -(1 / 8 + c * c) * m * m
        + c * s * m * (7 + 2 * c * c) / 4
        - (1 - c * c) * (5 * c * c + 4) / 8
    )
    t["T4"] = -m + c * s
    t["T5"] = -(1 - c * c) - m * m + 2 * c * s * m
    t["T6"] = t["T2"]
    t["T7"] = -(1 / 8 + c * c) * m + c * s * (7 + 2 * c * c) / 8
    t["T8"] = -s * (2 * c * c + 1) / 3 + c * m
    t["T9"] = (s**3 / 3 + a * t["T4"]) / 2
    t["T10"] = s + m
    t["T11"] = m * (1 - 2 * c) + s * (2 - c)
    t["T12"] = s * (2 + c) - m * (2 * c + 1)
    t["T13"] = (-t["T7"] - (c - a) * t["T1"]) / 2
    t["T14"] = 1 / 16 + a * c / 2
    return t


# --------------------------------------------------------------------------
# Geometry
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class FlapGeometry:
    """Where the deck and its flaps sit on the aerofoil's chord.

    Attributes
    ----------
    half_chord : float
        Aerodynamic half chord ``b`` (m) of the whole aerofoil, flaps included.
    axis : float
        Deck rotation centre (the deck's mid-chord, where ``h`` and ``alpha``
        are measured) in half-chords ``b`` from the aerofoil's mid-chord;
        Theodorsen's ``a`` (dimensionless).
    lead_hinge : float or None
        Leading-flap hinge ``e`` in half-chords, ``-1 < e < 0``; ``None``
        without a leading flap.
    trail_hinge : float or None
        Trailing-flap hinge ``c`` in half-chords, ``0 < c < 1``; ``None``
        without a trailing flap.
    """

    half_chord: float
    axis: float
    lead_hinge: float | None
    trail_hinge: float | None

    @property
    def a(self) -> float:
        """Theodorsen's name for :attr:`axis`."""
        return self.axis

    def kwargs(self) -> dict[str, float | None]:
        """Keyword arguments for :func:`deck_flap_coefficients` and :func:`section_loads`."""
        return {
            "half_chord": self.half_chord,
            "axis": self.axis,
            "lead_hinge": self.lead_hinge,
            "trail_hinge": self.trail_hinge,
        }


def flap_geometry(
    half_chord: float, lead_width: float, trail_width: float, integral: bool = True
) -> FlapGeometry:
    """Aerodynamic half chord, axis and hinge positions of a deck with flaps.

    Parameters
    ----------
    half_chord : float
        Half of the deck width ``B / 2`` (m), ``> 0``.
    lead_width, trail_width : float
        Chord of the leading and trailing flap (m), ``>= 0``; ``0`` means no
        flap on that edge (its hinge is ``None``).
    integral : bool, optional
        ``True``: the flaps are part of the deck chord (the aerofoil is the
        deck, ``b = half_chord``, ``a = 0``, and ``lead_width + trail_width <
        2 half_chord``).  ``False``: the flaps extend the chord, so
        ``b = half_chord + (lead_width + trail_width) / 2`` and the deck
        centre sits at ``a = (lead_width - trail_width) / (2 b)``.

    Returns
    -------
    FlapGeometry
        With ``e = -1 + lead_width / b`` and ``c = 1 - trail_width / b`` in
        both cases (the flaps' outer edges are the aerofoil's edges).

    Raises
    ------
    InputError
        (a ``ValueError``) naming the argument and its allowed range.
    """
    half_chord = _positive("half_chord", half_chord)
    lead_width = _finite("lead_width", lead_width)
    _require("lead_width", lead_width, lead_width >= 0, ">= 0")
    trail_width = _finite("trail_width", trail_width)
    _require("trail_width", trail_width, trail_width >= 0, ">= 0")
    if integral:
        # Both flaps inside the deck chord must leave some deck between them.
        _require(
            "trail_width",
            trail_width,
            lead_width + trail_width < 2 * half_chord,
            f"< {_fmt(2 * half_chord - lead_width)} (2 half_chord - lead_width) "
            "for integral flaps",
        )
        b, axis = half_chord, 0.0
    else:
        b = half_chord + (lead_width + trail_width) / 2
        # Deck mid-chord: leading edge -b, plus the leading flap, plus half the deck.
        axis = (lead_width - trail_width) / (2 * b)
    lead = -1.0 + lead_width / b if lead_width > 0 else None
    trail = 1.0 - trail_width / b if trail_width > 0 else None
    # A flap wider than the half chord would put its hinge past mid-chord.
    if lead is not None:
        _require("lead_width", lead_width, lead < 0, f"< {_fmt(b)} (the half chord b)")
    if trail is not None:
        _require("trail_width", trail_width, trail > 0, f"< {_fmt(b)} (the half chord b)")
    return FlapGeometry(half_chord=b, axis=axis, lead_hinge=lead, trail_hinge=trail)


# --------------------------------------------------------------------------
# Time-domain coefficients
# --------------------------------------------------------------------------


def _frozen(values: ArrayLike) -> NDArray[np.float64]:
    array = np.array(values, dtype=float)
    array.flags.writeable = False
    return array


@dataclass(frozen=True, eq=False)  # eq=False: element-wise array == has no single truth value
class DeckFlapCoefficients:
    """Coefficients of the deck-and-flaps loads in the time domain.

    ``[P, M] = -(M_nc q'' + C_nc q' + K_nc q) + w * Cc{y0 . q + y1 . q'}`` for
    ``q = [h, alpha, beta_t, beta_l]`` (m, rad, rad, rad).  Columns of an
    absent flap are zero.  Arrays are read-only.

    Attributes
    ----------
    M_nc : ndarray, shape (2, 4)
        Non-circulatory (added) mass; row ``P``: kg/m per (m or rad), row
        ``M``: kg m/m per (m or rad).
    C_nc : ndarray, shape (2, 4)
        Non-circulatory damping (per m/s or rad/s).
    K_nc : ndarray, shape (2, 4)
        Non-circulatory stiffness (per m or rad); only the flap columns of the
        moment row are non-zero.
    w : ndarray, shape (2,)
        Circulatory load factors ``[-2 pi rho U b, 2 pi rho U b^2 (a + 1/2)]``
        (N s/m^2, N s/m) that turn ``Cc{y}`` (m/s) into ``[P, M]``.
    y0 : ndarray, shape (4,)
        Weights of ``q`` in the circulatory input ``y`` (m/s per m or rad).
    y1 : ndarray, shape (4,)
        Weights of ``q'`` in ``y`` (dimensionless for ``h'``, m for the
        angular rates).
    """

    M_nc: NDArray[np.float64]
    C_nc: NDArray[np.float64]
    K_nc: NDArray[np.float64]
    w: NDArray[np.float64]
    y0: NDArray[np.float64]
    y1: NDArray[np.float64]

    def __post_init__(self) -> None:
        for name in ("M_nc", "C_nc", "K_nc", "w", "y0", "y1"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    def transfer(self, s: ArrayLike, circulation: ArrayLike) -> NDArray[np.complex128]:
        """Load matrix for motion ``~ exp(s t)``.

        Parameters
        ----------
        s : array_like of complex
            Laplace variable (1/s), any shape.
        circulation : array_like of complex
            Value of the circulation function at that ``s`` (dimensionless),
            broadcastable with ``s``; Theodorsen's ``C(k)`` for ``s = i k U / b``.

        Returns
        -------
        ndarray of complex, shape ``s.shape + (2, 4)``
            ``L`` with ``[P, M] = L @ q`` (amplitudes).
        """
        s, circulation = np.broadcast_arrays(
            np.asarray(s, dtype=complex), np.asarray(circulation, dtype=complex)
        )
        s_ = s[..., None, None]
        noncirculatory = -(s_**2 * self.M_nc + s_ * self.C_nc + self.K_nc)
        y = self.y0 + s[..., None] * self.y1  # shape (..., 4)
        return noncirculatory + circulation[..., None, None] * self.w[:, None] * y[..., None, :]


def _deck_columns(b: float, rho: float, U: float, a: float) -> tuple[NDArray, ...]:
    """Theodorsen's heave and pitch columns (shape (2, 2) each, y's shape (2,))."""
    pi = math.pi
    M = rho * b**2 * np.array([[pi, -pi * b * a], [-pi * b * a, pi * b**2 * (1 / 8 + a * a)]])
    C = rho * b**2 * np.array([[0.0, pi * U], [0.0, pi * (0.5 - a) * U * b]])
    K = np.zeros((2, 2))
    y0 = np.array([0.0, U])
    y1 = np.array([1.0, b * (0.5 - a)])
    return M, C, K, y0, y1


def _trailing_column(b: float, rho: float, U: float, a: float, c: float) -> tuple[NDArray, ...]:
    """NACA 496 column of a trailing flap hinged at ``c`` (shapes (2,), y's scalars).

    Read off NACA 496's ``P`` and ``M_alpha`` (docs/method-flaps.md section 3): everything
    outside the ``C(k) Q`` terms is non-circulatory (Theodorsen puts the
    ``(T4 + T10) U^2 beta`` stiffness there), ``Q`` gives ``y``.
    """
    t = t_functions(c, a)
    M = -rho * b**3 * np.array([t["T1"], b * (t["T7"] + (c - a) * t["T1"])])
    C = (
        rho
        * U
        * b**2
        * np.array([-t["T4"], b * (t["T1"] - t["T8"] - (c - a) * t["T4"] + t["T11"] / 2)])
    )
    K = rho * U**2 * b**2 * np.array([0.0, t["T4"] + t["T10"]])
    y0 = U * t["T10"] / math.pi
    y1 = b * t["T11"] / (2 * math.pi)
    return M, C, K, y0, y1


def deck_flap_coefficients(
    *,
    half_chord: float,
    rho: float,
    speed: float,
    axis: float = 0.0,
    lead_hinge: float | None = None,
    trail_hinge: float | None = None,
) -> DeckFlapCoefficients:
    """Time-domain coefficients of the loads on a deck with flaps.

    Parameters
    ----------
    half_chord : float
        Aerodynamic half chord ``b`` (m), ``> 0``.
    rho : float
        Air density (kg/m^3), ``> 0``.
    speed : float
        Wind speed ``U`` (m/s), ``>= 0``.
    axis : float, optional
        Deck rotation centre ``a`` in half-chords from the aerofoil's
        mid-chord, ``-1 < a < 1``; ``0`` for integral flaps.
    lead_hinge : float or None, optional
        Leading-flap hinge ``e``, ``-1 < e < 0``; ``None``: no leading flap.
    trail_hinge : float or None, optional
        Trailing-flap hinge ``c``, ``0 < c < 1``; ``None``: no trailing flap.

    Returns
    -------
    DeckFlapCoefficients
        ``M_nc, C_nc, K_nc`` (2, 4), ``w`` (2,), ``y0, y1`` (4,).

    Notes
    -----
    The leading flap is built by superposition: turning it by ``beta_l``
    gives the camber line ``(x - e b) beta_l`` ahead of the hinge, which is the
    whole plate pitched by ``beta_l`` about the hinge (``alpha = beta_l`` and
    the pitch-and-heave correction ``h = (a - e) b beta_l``) minus a trailing
    flap hinged at ``c = e`` turned by ``beta_l``.  Every coefficient is
    linear in the motion, so the same combination holds column by column.
    """
    b = _positive("half_chord", half_chord)
    rho = _positive("rho", rho)
    U = _finite("speed", speed)
    _require("speed", U, U >= 0, ">= 0")
    a = _in_open("axis", axis, -1.0, 1.0)
    if lead_hinge is not None:
        lead_hinge = _in_open("lead_hinge", lead_hinge, -1.0, 0.0)
    if trail_hinge is not None:
        trail_hinge = _in_open("trail_hinge", trail_hinge, 0.0, 1.0)

    M = np.zeros((2, 4))
    C = np.zeros((2, 4))
    K = np.zeros((2, 4))
    y0 = np.zeros(4)
    y1 = np.zeros(4)
    deck = (M, C, K, y0, y1)
    for full, part in zip(deck, _deck_columns(b, rho, U, a), strict=True):
        full[..., :2] = part
    if trail_hinge is not None:
        for full, part in zip(deck, _trailing_column(b, rho, U, a, trail_hinge), strict=True):
            full[..., _TRAIL] = part
    if lead_hinge is not None:
        e = lead_hinge
        heave = (a - e) * b  # heave of the axis when the plate pitches about the hinge
        cut = _trailing_column(b, rho, U, a, e)
        for full, part in zip(deck, cut, strict=True):
            full[..., _LEAD] = full[..., _ALPHA] + heave * full[..., _H] - part
    w = np.array([-2 * math.pi * rho * U * b, 2 * math.pi * rho * U * b**2 * (a + 0.5)])
    return DeckFlapCoefficients(M_nc=M, C_nc=C, K_nc=K, w=w, y0=y0, y1=y1)


# --------------------------------------------------------------------------
# Frequency domain
# --------------------------------------------------------------------------


def _circulation(k: NDArray[np.float64]) -> NDArray[np.complex128]:
    """Exact ``C(k)``, with its limit ``C(0) = 1`` (Hankel functions blow up at 0)."""
    safe = np.where(k > 0, k, 1.0)
    return np.where(k > 0, theodorsen(safe), 1.0 + 0.0j)


def section_loads(
    k: ArrayLike,
    *,
    half_chord: float,
    rho: float,
    speed: float,
    lead_hinge: float | None = None,
    trail_hinge: float | None = None,
    axis: float = 0.0,
) -> NDArray[np.complex128]:
    """Harmonic load matrix of a deck with flaps, with the exact ``C(k)``.

    For motion ``q(t) = q_hat exp(i omega t)``, ``omega = k U / b``, the load
    amplitudes are ``[P_hat, M_hat] = L @ q_hat`` with
    ``q = [h, alpha, beta_t, beta_l]``.

    Parameters
    ----------
    k : array_like of float
        Reduced frequency ``omega b / U`` (dimensionless), ``>= 0``, any shape;
        ``k = 0`` is the steady limit.
    half_chord, rho, lead_hinge, trail_hinge, axis
        As in :func:`deck_flap_coefficients`.
    speed : float
        Wind speed ``U`` (m/s), ``> 0``.

    Returns
    -------
    ndarray of complex, shape ``k.shape + (2, 4)``
        Rows ``P`` (N/m, down), ``M`` (N m/m, nose-up about the axis);
        columns ``h`` (per m), ``alpha``, ``beta_t``, ``beta_l`` (per rad);
        zero columns for absent flaps.
    """
    speed = _positive("speed", speed)
    k = np.asarray(k, dtype=float)
    if not (np.all(np.isfinite(k)) and np.all(k >= 0)):
        bad = k[~(np.isfinite(k) & (k >= 0))].flat[0]
        _require("k", float(bad), False, ">= 0 and finite")
    coefficients = deck_flap_coefficients(
        half_chord=half_chord,
        rho=rho,
        speed=speed,
        axis=axis,
        lead_hinge=lead_hinge,
        trail_hinge=trail_hinge,
    )
    s = 1j * k * speed / float(half_chord)
    return coefficients.transfer(s, _circulation(k))
