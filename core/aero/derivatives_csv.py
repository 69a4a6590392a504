"""Flutter-derivative tables as CSV files: :func:`load_table` and :func:`save_table`.

The format (docs/method-flutter-derivatives.md section 3): comma-separated,
UTF-8, ``#`` comments, a header naming ``K`` or ``Vr`` and the eight
derivatives, in flaptui's convention (`core.aero.flutter_derivatives`).
:func:`load_table` attaches the :func:`~core.aero.flutter_derivatives.check_signs`
warnings to the table it reads.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from pathlib import Path

import numpy as np

from core.aero.flutter_derivatives import DERIVATIVE_NAMES, FlutterDerivatives, check_signs
from core.errors import InputError, Problem

__all__ = [
    "MIN_TABLE_ROWS",
    "load_table",
    "save_table",
]

#: Fewest rows :func:`load_table` accepts: fewer cannot constrain even the
#: three polynomial terms of Roger's form together with one lag per entry.
MIN_TABLE_ROWS = 5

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
