"""What every result object shares: a readable ``repr`` and its tables as DataFrames.

`Result` is a mixin for the engine's result dataclasses.  A notebook shows a
result by its ``repr``; the default dataclass one prints every array and list
in full (a stability result is megabytes of text), so `Result` gives instead
the class name, the scalars, arrays as shape and dtype and long lists cut
short, at most `MAX_LINES` lines.  Its `Result.tables` are the lists of
per-speed or per-mode rows its ``to_dict()`` holds, as plain rows of scalars,
and `Result.to_frame` turns one into a pandas ``DataFrame`` -- pandas is
optional: without it `to_frame` raises `ImportError` saying how to install it,
and everything else works.

A class adopts it in one line, ``class ModesResult(Result):``; the mixin puts
its ``__repr__`` on the class itself when the class is created, so the
``@dataclass`` decorator does not replace it (no ``repr=False`` needed).
Every result keeps its own ``to_dict()``, the JSON form the faces show.

`check_type` is the type check of the engine's public entry points: a wrong
type gives an `InputError` naming the argument, not an ``AttributeError``
deep inside; `named` renames the problems of the session key an argument
stands for to the argument.  Only the standard library here (no numpy: arrays are recognised
by their ``shape`` and ``dtype``), so the base layer stays light.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Iterator, Mapping, Sequence
from typing import Any, ClassVar

from core.errors import InputError, Problem

#: Longest ``repr`` in lines: one screen.
MAX_LINES = 24
#: A ``repr`` fits on one line up to this many characters.
LINE_WIDTH = 100
#: Lists up to this long are shown in full (when their items are short).
SHOWN_ITEMS = 6
#: Texts longer than this are cut in a ``repr``.
TEXT_WIDTH = 60

#: The message `to_frame` gives without pandas.
PANDAS_MISSING = "pandas is optional: pip install pandas"

#: What to tell a user who passed something else than a session.
SESSION_HINT = 'load one with core.load_session("great-belt") or a path'

Row = dict[str, Any]
SCALARS = (str, int, float, bool, type(None))


def _is_scalar(value: Any) -> bool:
    """A plain number, text, bool or None, or a numpy scalar (shape ``()``)."""
    return isinstance(value, SCALARS) or getattr(value, "shape", None) == ()


def _scalar(value: Any) -> Any:
    """A numpy scalar as the Python number it holds; others unchanged."""
    return value.item() if getattr(value, "shape", None) == () else value


# --------------------------------------------------------------------------
# repr
# --------------------------------------------------------------------------


def _number(value: float) -> str:
    return f"{value:.6g}"


def short(value: Any) -> str:
    """One value in a few characters: numbers to 6 digits, arrays as shape and dtype,
    long lists and dicts by their length and first items, objects by class name."""
    value = _scalar(value)
    if isinstance(value, bool) or value is None:
        return repr(value)
    if isinstance(value, float):
        return _number(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        cut = value if len(value) <= TEXT_WIDTH else value[: TEXT_WIDTH - 3] + "..."
        return repr(cut)
    shape, dtype = getattr(value, "shape", None), getattr(value, "dtype", None)
    if shape is not None and dtype is not None:
        return f"<array {tuple(shape)} {dtype}>"
    if hasattr(value, "nstates") and hasattr(value, "ninputs"):  # python-control system
        return (
            f"<{type(value).__name__} {value.nstates} states, "
            f"{value.ninputs} inputs, {value.noutputs} outputs>"
        )
    if isinstance(value, Mapping):
        return _short_mapping(value)
    if isinstance(value, list | tuple):
        return _short_sequence(value)
    return f"<{type(value).__name__}>"


def _short_sequence(values: Sequence[Any]) -> str:
    open_, close = ("[", "]") if isinstance(values, list) else ("(", ")")
    if not values:
        return open_ + close
    items = [short(v) for v in values]
    if len(values) <= SHOWN_ITEMS and all(_is_scalar(v) for v in values):
        one = "," if len(values) == 1 and close == ")" else ""  # (x,) is a tuple
        return open_ + ", ".join(items) + one + close
    kinds = {type(v).__name__ for v in values}
    if all(_is_scalar(v) for v in values):
        return f"{open_}{items[0]}, {items[1]}, ..., {items[-1]}{close} ({len(values)} values)"
    what = kinds.pop() if len(kinds) == 1 else "items"
    if what == "dict":
        keys = list(values[0])[:4] if isinstance(values[0], Mapping) else []
        return f"<{len(values)} rows: {', '.join(keys)}{', ...' if keys else ''}>"
    return f"<{len(values)} {what}>"


def _short_mapping(value: Mapping[str, Any]) -> str:
    if len(value) <= 4 and all(_is_scalar(v) for v in value.values()):
        return "{" + ", ".join(f"{k}: {short(v)}" for k, v in value.items()) + "}"
    keys = [str(k) for k in list(value)[:4]]
    more = ", ..." if len(value) > 4 else ""
    return f"<dict of {len(value)}: {', '.join(keys)}{more}>"


def render(name: str, items: Mapping[str, Any]) -> str:
    """``name(key=value, ...)`` on one line if short, else one item a line (at most
    `MAX_LINES` lines)."""
    parts = [f"{key}={short(value)}" for key, value in items.items()]
    line = f"{name}({', '.join(parts)})"
    if len(line) <= LINE_WIDTH:
        return line
    if len(parts) > MAX_LINES - 2:
        hidden = len(parts) - (MAX_LINES - 3)
        parts = [*parts[: MAX_LINES - 3], f"... {hidden} more"]
    return f"{name}(\n" + "".join(f"    {p},\n" for p in parts) + ")"


# --------------------------------------------------------------------------
# tables
# --------------------------------------------------------------------------


def flat_row(row: Mapping[str, Any], prefix: str = "") -> Row:
    """The scalar cells of one row; a nested dict's scalars as ``outer.inner``.

    Lists inside a row (a mode's shape, a branch's curve) are left out: they
    stay in ``to_dict()``.
    """
    out: Row = {}
    for key, value in row.items():
        name = f"{prefix}{key}"
        if _is_scalar(value):
            out[name] = _scalar(value)
        elif isinstance(value, Mapping):
            out.update(flat_row(value, prefix=f"{name}."))
    return out


def _columns(block: Mapping[str, Any], prefix: str = "") -> dict[str, list[Any]]:
    """The lists of scalars in ``block`` (one level of nested dicts as ``outer.inner``)."""
    out: dict[str, list[Any]] = {}
    for key, value in block.items():
        name = f"{prefix}{key}"
        if isinstance(value, list | tuple) and value and all(_is_scalar(v) for v in value):
            out[name] = [_scalar(v) for v in value]
        elif isinstance(value, Mapping) and not prefix:
            out.update(_columns(value, prefix=f"{name}."))
    return out


def column_rows(block: Mapping[str, Any]) -> list[Row] | None:
    """Rows from a dict of equal-length lists (``{"time": [...], "pitch": [...]}``),
    or ``None`` when it has fewer than two lists or they are not all of one length."""
    columns = _columns(block)
    lengths = {len(v) for v in columns.values()}
    if len(columns) < 2 or len(lengths) != 1:
        return None
    n = lengths.pop()
    return [{name: values[i] for name, values in columns.items()} for i in range(n)]


def tables_of(data: Mapping[str, Any]) -> dict[str, list[Row]]:
    """The tables in a ``to_dict()``: each key holding a list of row dicts, each dict of
    two or more equal-length lists, and, as ``"series"``, the top level's own
    equal-length lists (two or more)."""
    out: dict[str, list[Row]] = {}
    # the top level's series: its lists of the length most of them share (not `notes`)
    columns = _columns({k: v for k, v in data.items() if not isinstance(v, Mapping)})
    lengths = [len(v) for v in columns.values()]
    common = max(set(lengths), key=lambda n: (lengths.count(n), n), default=0)
    rows = column_rows({k: v for k, v in columns.items() if len(v) == common})
    if rows is not None:
        out["series"] = rows
    for key, value in data.items():
        if isinstance(value, list) and value and all(isinstance(v, Mapping) for v in value):
            out[key] = [flat_row(v) for v in value]
        elif isinstance(value, Mapping):
            rows = column_rows(value)
            if rows is not None:
                out[key] = rows
    return out


def pandas():
    """The pandas module, or `ImportError` with `PANDAS_MISSING`."""
    try:
        import pandas as pd
    except ImportError as exc:
        raise ImportError(PANDAS_MISSING) from exc
    return pd


def frame(rows: list[Row]):
    """``rows`` (dicts of scalars) as a pandas ``DataFrame``; pandas is optional."""
    return pandas().DataFrame.from_records(rows)


# --------------------------------------------------------------------------
# the mixin
# --------------------------------------------------------------------------


class Result:
    """Mixin of the engine's results: a short ``repr``, `tables` and `to_frame`.

    A subclass may override `summary` (what the ``repr`` shows: default every
    dataclass field) and `tables` (default: found in ``to_dict()`` by
    `tables_of`).
    """

    __slots__ = ()

    #: The fields the ``repr`` shows, in order (empty: every dataclass field).
    repr_fields: ClassVar[tuple[str, ...]] = ()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        # @dataclass adds its own __repr__ unless the class itself has one: put ours
        # there (a __repr__ a class or its parent wrote stays theirs).
        if "__repr__" not in cls.__dict__ and cls.__repr__ is Result.__repr__:
            cls.__repr__ = Result.__repr__

    def summary(self) -> dict[str, Any]:
        """Name -> value of what the ``repr`` shows."""
        if self.repr_fields:
            return {name: getattr(self, name) for name in self.repr_fields}
        if dataclasses.is_dataclass(self):
            return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.repr}
        return dict(vars(self))

    def __repr__(self) -> str:
        return render(type(self).__name__, self.summary())

    def tables(self) -> dict[str, list[Row]]:
        """Table name -> rows (dicts of scalars): the per-speed or per-mode lists of
        ``to_dict()`` (none without one).  The first is the main one (`to_frame`'s
        default)."""
        to_dict = getattr(self, "to_dict", None)
        return tables_of(to_dict()) if callable(to_dict) else {}

    def to_frame(self, table: str | None = None):
        """One of `tables` as a pandas ``DataFrame`` (default the first).

        Raises
        ------
        ImportError
            pandas is not installed (it is optional: ``pip install pandas``).
        InputError
            ``table`` is not one of this result's tables (the message lists them).
        """
        found = self.tables()
        if not found:
            raise InputError(Problem("table", f"{type(self).__name__} has no tables"))
        name = next(iter(found)) if table is None else table
        if name not in found:
            allowed = ", ".join(found)
            raise InputError(Problem("table", f"must be one of {allowed}, got {table!r}"))
        return frame(found[name])


@contextlib.contextmanager
def named(name: str, key: str) -> Iterator[None]:
    """Problems about the session key ``key`` (or a key below it) renamed to the
    argument ``name`` that stands for it: ``analysis.speeds.stop`` -> ``speeds.stop``."""
    try:
        yield
    except InputError as exc:
        problems = [
            Problem(name + p.path[len(key) :], p.message)
            if p.path == key or p.path.startswith(key + ".")
            else p
            for p in exc.problems
        ]
        raise InputError(problems) from None


def check_type(name: str, value: Any, kind: type | tuple[type, ...], hint: str = "") -> Any:
    """``value`` when it is an instance of ``kind``, else `InputError` naming ``name``.

    ``hint`` says where a right value comes from (e.g. `SESSION_HINT`).
    """
    if isinstance(value, kind):
        return value
    kinds = kind if isinstance(kind, tuple) else (kind,)
    wanted = " or ".join(k.__name__ for k in kinds)
    tail = f" ({hint})" if hint else ""
    raise InputError(
        Problem(name, f"must be a {wanted}, got {type(value).__name__} {short(value)}{tail}")
    )


__all__ = [
    "MAX_LINES",
    "PANDAS_MISSING",
    "SESSION_HINT",
    "Result",
    "check_type",
    "column_rows",
    "flat_row",
    "frame",
    "named",
    "pandas",
    "render",
    "short",
    "tables_of",
]
