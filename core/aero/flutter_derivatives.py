"""Scanlan's flutter derivatives and Roger's rational approximation of them.

The self-excited loads per unit span on a deck section (paper section 3.4,
eq. 18-19), in flaptui's convention (design.md section 3: heave ``h``
positive **down**, pitch ``alpha`` positive **nose-up** about mid-chord, lift
``L`` positive down, moment ``M`` positive nose-up, ``B = 2 b`` the deck
width, ``K = omega B / U``)::

    L = 1/2 rho U^2 B   [K H1* h'/U + K H2* B alpha'/U + K^2 H3* alpha + K^2 H4* h/B]
    M = 1/2 rho U^2 B^2 [K A1* h'/U + K A2* B alpha'/U + K^2 A3* alpha + K^2 A4* h/B]

For harmonic motion this is ``[L, M] = U^2 Q(iK) [h, alpha]`` (eq. 22), and
Roger's approximation (eq. 23) replaces ``Q(iK)`` by a rational function of
``s_hat = s B / U`` so that the loads have a finite state-space form.

What this module offers:

- :class:`FlutterDerivatives` -- a table of the eight derivatives against
  ``K``, with :meth:`FlutterDerivatives.q_matrix` (eq. 22).
- :func:`thin_plate` -- the flat-plate derivatives from Theodorsen's ``C(k)``
  (eq. 20, checked term by term against Theodorsen's loads).
- :func:`load_table`, :func:`save_table` -- a measured table as CSV, and
  :func:`check_signs`, the convention sanity check whose warnings
  :func:`load_table` attaches to the table.
- :func:`roger_fit` -> :class:`RogerFit` -- Roger's approximation fitted by
  weighted linear least squares, with optional pole optimisation and its
  error against the data (:class:`FitError`).

``docs/method-flutter-derivatives.md`` gives the derivations, the CSV format,
the pole rule and the measured fit errors.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import least_squares

from core.aero.theodorsen import theodorsen
from core.errors import InputError, Problem

__all__ = [
    "DERIVATIVE_NAMES",
    "MIN_TABLE_ROWS",
    "REL_FLOOR",
    "STEADY_POLE_EXTENSION",
    "FitError",
    "FlutterDerivatives",
    "RogerFit",
    "check_signs",
    "default_poles",
    "load_table",
    "roger_fit",
    "save_table",
    "thin_plate",
]

#: The eight derivatives, in the order of the CSV columns and of the fields.
DERIVATIVE_NAMES = ("H1", "H2", "H3", "H4", "A1", "A2", "A3", "A4")

#: Fewest rows :func:`load_table` accepts: fewer cannot constrain even the
#: three polynomial terms of Roger's form together with one lag per entry.
MIN_TABLE_ROWS = 5

#: Floor of the relative-error weight, as a fraction of an entry's largest
#: modulus over the table (see :func:`roger_fit`): it keeps an entry that
#: passes near zero in measured data from dominating the fit.
REL_FLOOR = 1.0e-3

#: Thin-plate steady slopes ``(dC_L/dalpha, dC_M/dalpha)``: lift up per radian
#: normalised by ``1/2 rho U^2 B`` (``2 pi``), moment nose-up about mid-chord
#: normalised by ``1/2 rho U^2 B^2`` (lift at the quarter chord, ``B/4`` ahead).
THIN_PLATE_STEADY_SLOPES = (2.0 * math.pi, math.pi / 2.0)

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
        ``K^2 A3*``; :func:`roger_fit` pins ``P0`` to them when given.
    warnings : tuple of str
        Convention warnings from :func:`check_signs` (set by
        :func:`load_table`; empty if none).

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
#: A1* > 0, torsional damping A2* < 0, steady moment A3* > 0). H2*, H4*, A4*
#: change sign with K even for the plate, so they say nothing about conventions.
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


# ---------------------------------------------------------------------------
# CSV import and export
# ---------------------------------------------------------------------------

#: Most problems listed from one file (the rest are counted).
_MAX_PROBLEMS = 20


def _column_key(name: str) -> str:
    """Canonical column name: strip blanks and a trailing '*', upper-case 'H'/'A'."""
    key = name.strip()
    if key.endswith("*"):
        key = key[:-1].strip()
    if key == "K":
        return "K"  # K is case-sensitive: k = omega b / U is another quantity
    if key.lower() == "vr":
        return "Vr"
    upper = key.upper()
    return upper if upper in DERIVATIVE_NAMES else key


def _read_rows(path: Path) -> list[tuple[int, list[str]]]:
    """Non-blank, non-comment CSV rows with their 1-based line numbers."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError(Problem(str(path), "file not found")) from None
    except IsADirectoryError:
        raise InputError(Problem(str(path), "is a directory, not a CSV file")) from None
    except UnicodeDecodeError:
        raise InputError(Problem(str(path), "is not UTF-8 text")) from None
    except OSError as exc:
        raise InputError(Problem(str(path), f"cannot be read ({exc.strerror})")) from None
    rows = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        rows.append((number, next(csv.reader([line]))))
    return rows


def _parse_header(
    header: list[str], file: str, problems: list[Problem], notes: list[str]
) -> tuple[str | None, dict[str, int]]:
    """Map the needed columns to their indices; returns (abscissa name, index map)."""
    index: dict[str, int] = {}
    ignored = []
    saw_lower_k = False
    for i, raw in enumerate(header):
        key = _column_key(raw)
        if key == "k":
            saw_lower_k = True
            problems.append(
                Problem(
                    file,
                    "column 'k': ambiguous; flaptui's abscissa is K = omega B / U "
                    "(deck width B) or Vr = U / (f B) = 2 pi / K; rename the column to "
                    "'K' or 'Vr' (convert k = omega b / U first: K = 2 k)",
                )
            )
            continue
        if key not in ("K", "Vr", *DERIVATIVE_NAMES):
            ignored.append(raw.strip() or f"#{i + 1}")
            continue
        if key in index:
            problems.append(Problem(file, f"column {key!r} appears twice"))
            continue
        index[key] = i
    if ignored:
        notes.append(f"{file}: ignored column(s) {', '.join(repr(c) for c in ignored)}")
    abscissa = None
    if saw_lower_k:
        pass  # already reported, with the advice to rename
    elif "K" in index and "Vr" in index:
        problems.append(Problem(file, "give either a 'K' or a 'Vr' column, not both"))
    elif "K" in index or "Vr" in index:
        abscissa = "K" if "K" in index else "Vr"
    else:
        problems.append(
            Problem(file, "missing column 'K' (= omega B / U) or 'Vr' (= U / (f B) = 2 pi / K)")
        )
    missing = [n for n in DERIVATIVE_NAMES if n not in index]
    if missing:
        problems.append(
            Problem(
                file,
                f"missing column(s) {', '.join(missing)} (needed: K or Vr, then "
                f"{', '.join(DERIVATIVE_NAMES)}; 'H1*' spellings and any case accepted)",
            )
        )
    return abscissa, index


def load_table(path: str | os.PathLike[str]) -> FlutterDerivatives:
    """Read measured flutter derivatives from a CSV file.

    Format (docs/method-flutter-derivatives.md section 3): comma-separated,
    UTF-8, lines starting with ``#`` and blank lines ignored; the first other
    line is the header. Columns, in any order:

    - ``K`` (= ``omega B / U``, case-sensitive because ``k`` usually means
      ``omega b / U``) **or** ``Vr`` (reduced velocity ``U / (f B) = 2 pi / K``,
      any case);
    - ``H1, H2, H3, H4, A1, A2, A3, A4`` (any case, ``H1*`` accepted), in
      flaptui's convention (h down, alpha nose-up, lift down, moment nose-up,
      normalised with the deck width ``B``).

    Other columns are ignored (with a warning). Rows must be strictly
    monotonic in the abscissa (either direction; a ``Vr`` table ascending in
    ``Vr`` is descending in ``K``); the result is sorted by increasing ``K``.

    Parameters
    ----------
    path : str or path-like
        The CSV file.

    Returns
    -------
    FlutterDerivatives
        ``source`` is the path; ``warnings`` holds the notes on ignored
        columns and the :func:`check_signs` warnings.

    Raises
    ------
    InputError
        Listing every problem found, each naming the file, line and column:
        unreadable file, missing or duplicate columns, a row of the wrong
        length, a value that is not a finite number, ``K`` or ``Vr <= 0``,
        rows not sorted, fewer than ``MIN_TABLE_ROWS`` (5) rows.
    """
    file = str(path)
    rows = _read_rows(Path(path))
    if not rows:
        raise InputError(Problem(file, "is empty (no header line)"))
    problems: list[Problem] = []
    notes: list[str] = []
    abscissa, index = _parse_header(rows[0][1], file, problems, notes)
    if problems:
        raise InputError(problems)
    width = len(rows[0][1])
    wanted = [abscissa, *DERIVATIVE_NAMES]
    values = {name: [] for name in wanted}
    lines = []
    for number, row in rows[1:]:
        if len(row) != width:
            problems.append(
                Problem(file, f"line {number}: {len(row)} values, the header has {width}")
            )
            continue
        for name in wanted:
            cell = row[index[name]].strip()
            try:
                value = float(cell)
            except ValueError:
                value = math.nan
                problems.append(
                    Problem(file, f"line {number}, column {name!r}: not a number: {cell!r}")
                )
            else:
                if not math.isfinite(value):
                    problems.append(
                        Problem(
                            file,
                            f"line {number}, column {name!r}: must be a finite number, "
                            f"got {cell!r}",
                        )
                    )
                elif name == abscissa and value <= 0.0:
                    problems.append(
                        Problem(file, f"line {number}, column {name!r}: must be > 0, got {cell}")
                    )
            values[name].append(value)
        lines.append(number)
    if len(lines) < MIN_TABLE_ROWS:
        problems.append(
            Problem(file, f"has {len(lines)} data row(s); at least {MIN_TABLE_ROWS} needed")
        )
    if not problems:
        x = np.array(values[abscissa])
        steps = np.diff(x)
        if not (np.all(steps > 0.0) or np.all(steps < 0.0)):
            # The first step against the table's overall direction (or a repeat).
            direction = np.sign(x[-1] - x[0]) or 1.0
            bad = int(np.flatnonzero(np.sign(steps) != direction)[0]) + 1
            problems.append(
                Problem(
                    file,
                    f"line {lines[bad]}, column {abscissa!r}: rows must be sorted "
                    f"(strictly increasing or decreasing), got {x[bad - 1]:g} then {x[bad]:g}",
                )
            )
    if problems:
        if len(problems) > _MAX_PROBLEMS:
            more = len(problems) - _MAX_PROBLEMS
            problems = [*problems[:_MAX_PROBLEMS], Problem(file, f"... and {more} more")]
        raise InputError(problems)
    x = np.array(values[abscissa])
    K = x if abscissa == "K" else 2.0 * np.pi / x
    order = np.argsort(K)
    table = FlutterDerivatives(
        K=K[order],
        **{name: np.array(values[name])[order] for name in DERIVATIVE_NAMES},
        source=file,
    )
    return dataclasses.replace(table, warnings=(*notes, *check_signs(table)))


def save_table(
    derivatives: FlutterDerivatives, path: str | os.PathLike[str], *, abscissa: str = "K"
) -> Path:
    """Write a table in the format :func:`load_table` reads.

    Values are written with 17 significant digits, so a round trip through
    a ``K`` column is exact; through ``Vr`` it is exact to round-off.

    Parameters
    ----------
    derivatives : FlutterDerivatives
    path : str or path-like
        Destination file (overwritten).
    abscissa : {"K", "Vr"}
        First column: ``K`` (rows by increasing K) or ``Vr = 2 pi / K``
        (rows by increasing Vr).

    Returns
    -------
    Path
        The file written.
    """
    if abscissa not in ("K", "Vr"):
        raise InputError(Problem("abscissa", f"must be 'K' or 'Vr', got {abscissa!r}"))
    path = Path(path)
    x = derivatives.K if abscissa == "K" else derivatives.Vr
    order = np.argsort(x)
    lines = [
        "# flaptui flutter derivatives: h down, alpha nose-up (mid-chord), lift down, "
        "moment nose-up; deck width B",
        "# K = omega B / U, Vr = U / (f B) = 2 pi / K",
        f"# source: {derivatives.source}" if derivatives.source else "# source: (unknown)",
        ",".join([abscissa, *DERIVATIVE_NAMES]),
    ]
    for i in order:
        row = [x[i], *(getattr(derivatives, n)[i] for n in DERIVATIVE_NAMES)]
        lines.append(",".join(f"{v:.17g}" for v in row))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


# ---------------------------------------------------------------------------
# Roger's approximation
# ---------------------------------------------------------------------------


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
    _check_positive(rho=rho, B=B)
    K = derivatives.K
    Q = derivatives.q_matrix(rho, B)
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
