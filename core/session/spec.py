"""Parameter declarations: `Spec`, the `param` and `block` fields, the `Params` base.

Every session parameter is declared once, as a dataclass field whose metadata
holds a `Spec` (unit, description, allowed range).  From that one declaration
come the validation of loaded sessions and of direct construction, the JSON
Schema (`core.session.schema`), the reference table in `docs/sessions.md`
(`core.session.reference`), the typing of ``key=value`` overrides and the form
fields of the app.

Validation reports every problem with its dotted key path and the allowed
range, e.g. ``bridge.cables.area: must be > 0, got -1``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from dataclasses import MISSING, dataclass, field
from typing import Any, ClassVar

from core.errors import InputError, Problem


@dataclass(frozen=True)
class Spec:
    """What one parameter may hold.

    ``kind`` is one of ``"float"``, ``"int"``, ``"bool"``, ``"choice"``,
    ``"floats"`` (a list of numbers), ``"str"``.  A list (``"floats"``) may
    be held to exact ``lengths``, at least ``min_items`` and at most
    ``max_items`` items, ``whole`` numbers (flap counts) and ``unique`` items.
    Each of these is a rule of `check` and a keyword of the JSON Schema
    (`core.session.schema`): one declaration, one rule.
    """

    kind: str
    unit: str = ""
    doc: str = ""
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple[str, ...] = ()
    nullable: bool = False
    lengths: tuple[int, ...] = ()  # allowed list lengths for "floats"
    null_means: str = ""
    min_items: int = 0
    max_items: int | None = None
    whole: bool = False  # each item of a "floats" list a whole number
    unique: bool = False  # no two items of a "floats" list equal

    def range_text(self) -> str:
        """Human-readable allowed range, e.g. ``> 0`` or ``0 <= x < 1``."""
        if self.kind == "choice":
            text = " | ".join(f'"{c}"' for c in self.choices)
        elif self.kind == "bool":
            text = "true | false"
        elif self.kind == "str":
            text = "text"
        else:
            lo = f"> {format_bound(self.gt)}" if self.gt is not None else None
            lo = f">= {format_bound(self.ge)}" if self.ge is not None else lo
            hi = f"< {format_bound(self.lt)}" if self.lt is not None else None
            hi = f"<= {format_bound(self.le)}" if self.le is not None else hi
            parts = [p for p in (lo, hi) if p]
            text = " and ".join(parts) if parts else "any number"
            if self.kind == "int":
                text = f"integer {text}" if parts else "integer"
            if self.kind == "floats":
                text = f"list of {self._count_text()} {self._item_words()}, each {text}"
        if self.nullable:
            text += " or null"
        return text

    def _count_text(self) -> str:
        """How many items a list may hold, in words: ``1 or 3``, ``at least 2``, ``any``."""
        if self.lengths:
            return " or ".join(str(n) for n in self.lengths)
        low = "one" if self.min_items == 1 else str(self.min_items)
        if self.min_items and self.max_items is not None:
            return f"{low} to {self.max_items}"
        if self.min_items:
            return f"at least {low}"
        return f"at most {self.max_items}" if self.max_items is not None else "any"

    def _item_words(self) -> str:
        words = "whole numbers" if self.whole else "numbers"
        if self._count_text().endswith(" one"):  # "at least one number"
            words = words[:-1]
        return f"distinct {words}" if self.unique else words

    def _list_problem(self, values: list[Any]) -> str | None:
        """What breaks the count, whole-number or distinctness rule of a list (None: nothing)."""
        count = len(values)
        if (
            (self.lengths and count not in self.lengths)
            or count < self.min_items
            or (self.max_items is not None and count > self.max_items)
        ):
            return f"must be a {self.range_text()}, got {count} numbers"
        if self.whole and any(not float(v).is_integer() for v in values):
            shown = ", ".join(format_number(v) for v in values[:8])
            return f"must be whole numbers ({self.range_text()}), got [{shown}]"
        if self.unique and len(set(values)) != count:
            shown = ", ".join(format_number(v) for v in values[:8])
            return f"must be distinct, got {shown}"
        return None

    def check(self, value: Any) -> tuple[Any, str | None]:
        """Return ``(converted value, None)`` or ``(None, error message)``."""
        if value is None:
            if self.nullable:
                return None, None
            return None, f"must not be null (allowed: {self.range_text()})"
        if self.kind == "bool":
            if isinstance(value, bool):
                return value, None
            return None, f"must be true or false, got {show_value(value)}"
        if self.kind == "choice":
            if isinstance(value, str) and value in self.choices:
                return value, None
            return None, f"must be one of {self.range_text()}, got {show_value(value)}"
        if self.kind == "str":
            if not (isinstance(value, str) and value.strip()):
                return None, f"must be a non-empty text, got {show_value(value)}"
            if not is_valid_text(value):
                return None, (
                    "must be valid text (it holds a lone surrogate, which no file or "
                    f"terminal can encode), got {show_value(value)}"
                )
            return value, None
        if self.kind == "floats":
            if not isinstance(value, list | tuple):
                return None, f"must be a {self.range_text()}, got {show_value(value)}"
            if self.lengths and len(value) not in self.lengths:
                return None, f"must be a {self.range_text()}, got {len(value)} numbers"
            out = []
            for item in value:
                number, error = self._number(item)
                if error:
                    return None, f"must be a {self.range_text()}, got {show_value(item)}"
                out.append(number)
            problem = self._list_problem(out)
            return (None, problem) if problem else (tuple(out), None)
        return self._number(value)

    def _number(self, value: Any) -> tuple[Any, str | None]:
        integer = self.kind == "int"
        if isinstance(value, bool) or not isinstance(value, int | float):
            want = "an integer" if integer else "a number"
            return None, f"must be {want} ({self.range_text()}), got {show_value(value)}"
        if integer and isinstance(value, float):
            if not value.is_integer():
                return None, f"must be an integer ({self.range_text()}), got {show_value(value)}"
            value = int(value)
        if not integer:
            try:
                value = float(value)
            except OverflowError:  # an integer beyond the float range
                return None, (
                    f"must be a finite number ({self.range_text()}), got {show_value(value)}"
                )
            if not math.isfinite(value):
                return None, f"must be a finite number ({self.range_text()}), got {value}"
        violated = [
            f"{words} {format_bound(bound)}"
            for words, bound, ok in (
                (">", self.gt, lambda b: value > b),
                (">=", self.ge, lambda b: value >= b),
                ("<", self.lt, lambda b: value < b),
                ("<=", self.le, lambda b: value <= b),
            )
            if bound is not None and not ok(bound)
        ]
        if violated:
            # The side the value is on the wrong side of, then the whole range if two-sided.
            bounds = [b for b in (self.gt, self.ge, self.lt, self.le) if b is not None]
            allowed = f" (allowed: {self.range_text()})" if len(bounds) > 1 else ""
            return None, f"must be {violated[0]}, got {format_number(value)}{allowed}"
        return value, None

    def parse_text(self, text: str) -> Any:
        """Turn command-line text into a JSON-like value of this kind.

        The result is validated afterwards by `check`; this step only decides
        the type, so ``"-1"`` becomes ``-1.0`` and is then rejected by range.
        """
        stripped = text.strip()
        if self.nullable and stripped.lower() in ("null", "none", ""):
            return None
        if self.kind in ("float", "int"):
            try:
                return json.loads(stripped) if self.kind == "int" else float(stripped)
            except (ValueError, RecursionError):  # also an integer of over 4300 digits
                return stripped  # check() reports the wrong type with the key
        if self.kind == "bool":
            lowered = stripped.lower()
            if lowered in ("true", "yes", "on", "1"):
                return True
            if lowered in ("false", "no", "off", "0"):
                return False
            return stripped
        if self.kind == "floats":
            if stripped.startswith("["):
                try:
                    return json.loads(stripped)
                except (ValueError, RecursionError):
                    return stripped
            if range_parts(stripped) is not None:
                return _range_values(stripped)
            numbers = list_numbers(stripped)
            if numbers is not None:
                return numbers
            try:  # "500,nan,500": numbers all the same, so the error can say "finite"
                return [float(item) for item in stripped.split(",")]
            except ValueError:
                return stripped
        return stripped


#: Most values a ``start:stop:step`` text expands to (a list of numbers).
MAX_RANGE_VALUES = 5000

#: A number inside a text of numbers: digits, an optional fraction and exponent, an
#: optional sign (its bound is then the key's to report), spaces around.
_NUMBER = r"\s*[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?\s*"
#: ``start:stop:step`` (or ``start:stop``, step 1), e.g. ``40:80:2``.
RANGE_PATTERN = rf"^{_NUMBER}:{_NUMBER}(?::{_NUMBER})?$"
#: A comma list of numbers, e.g. ``60,65,70`` (one number alone: ``60``).
LIST_PATTERN = rf"^{_NUMBER}(?:,{_NUMBER})*$"


def range_parts(text: str) -> tuple[float, float, float] | None:
    """``"40:80:2"`` as ``(40, 80, 2)``, ``"40:80"`` as ``(40, 80, 1)`` (`RANGE_PATTERN`);
    None for any other text."""
    if not re.match(RANGE_PATTERN, text):
        return None
    parts = [float(p) for p in text.split(":")]
    return (parts[0], parts[1], parts[2] if len(parts) == 3 else 1.0)


def list_numbers(text: str) -> list[float] | None:
    """``"60,65,70"`` as ``[60, 65, 70]`` (`LIST_PATTERN`); None for any other text."""
    return [float(p) for p in text.split(",")] if re.match(LIST_PATTERN, text) else None


def _range_values(text: str) -> list[float] | str:
    """``"40:68:4"`` as ``[40, 44, ..., 68]`` (stop included); the text itself when it is
    not a finite, ascending range of at most `MAX_RANGE_VALUES` values (check() names it)."""
    start, stop, step = range_parts(text) or (math.nan,) * 3
    if not all(math.isfinite(v) for v in (start, stop, step)) or step <= 0 or stop < start:
        return text
    count = math.floor((stop - start) / step + 1e-3) + 1
    if count > MAX_RANGE_VALUES:
        return text
    return [round(start + i * step, 10) for i in range(count)]


def format_number(value: float | int | None) -> str:
    """A limit or value as shown in messages: ``1`` for ``1.0``, else ``%g``."""
    if value is None:
        return ""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**15:
        return _big_integer(value)
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return f"{value:g}"


def format_bound(value: float) -> str:
    """A limit as shown in the allowed range: `format_number`, ``1e+07`` above a million."""
    if abs(value) > 1e6:
        return f"{value:g}"
    return format_number(value)


def _big_integer(value: int) -> str:
    """A huge integer in words (printing its digits may exceed Python's limit)."""
    digits = int(abs(value).bit_length() * 0.30103) + 1
    if digits <= 20:
        return f"{value:g}" if digits > 15 else str(value)
    return f"an integer of about {digits} digits"


def show_value(value: Any) -> str:
    """A raw value as shown in messages: JSON, cut to 60 characters."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**20:
        return _big_integer(value)
    try:
        text = json.dumps(value)
    except (TypeError, ValueError, RecursionError):
        try:
            text = repr(value)
        except (ValueError, RecursionError):  # an integer too long to print, nested deeply
            text = f"a {type(value).__name__} too large to show"
    return text if len(text) < 60 else text[:57] + "..."


def is_valid_text(text: str) -> bool:
    """Whether `text` encodes as UTF-8 (no lone surrogates from a JSON ``\\ud800``)."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def param(default: Any = MISSING, **spec: Any) -> Any:
    """A dataclass field carrying its `Spec` in the metadata."""
    if isinstance(default, list):
        default = tuple(default)
    return field(default=default, metadata={"spec": Spec(**spec)})


def _has_default(f: dataclasses.Field) -> bool:
    return f.default is not MISSING or f.default_factory is not MISSING


def block(cls: type, *, optional: bool = False, required: bool = False) -> Any:
    """A nested parameter block; required unless it has all defaults.

    ``required`` keeps a block whose fields all have defaults required (the
    bridge: its defaults alone are no bridge, `Bridge.cross_checks`).
    """
    if optional:
        return field(default=None, metadata={"block": cls, "optional": True})
    if not required and all(_has_default(f) for f in dataclasses.fields(cls)):
        return field(default_factory=cls, metadata={"block": cls})
    return field(metadata={"block": cls})


# --------------------------------------------------------------------------
# Generic validation over the declared fields
# --------------------------------------------------------------------------


class Params:
    """Base of every parameter block: validates itself on construction."""

    path: ClassVar[str] = ""
    #: Text form the block also accepts (``"start:stop:step"``), for messages.
    shorthand: ClassVar[str] = ""
    #: Regular expressions of the texts the block also accepts (`coerce` turns them
    #: into data); the JSON Schema offers each as a ``pattern``.
    text_patterns: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        problems: list[Problem] = []
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            spec = f.metadata.get("spec")
            if spec is None:
                continue
            value, error = spec.check(getattr(self, f.name))
            if error:
                problems.append(Problem(join_key(self.path, f.name), error))
            else:
                object.__setattr__(self, f.name, value)
        if not problems:
            problems = self.cross_checks()
        if problems:
            raise InputError(problems)

    def cross_checks(self) -> list[Problem]:
        """Checks that involve several fields of this block (override)."""
        return []

    @classmethod
    def list_spec(cls) -> Spec | None:
        """The `Spec` of a plain list the block also accepts instead of its object
        (a list of speeds), or None; the JSON Schema offers it as an alternative."""
        return None

    @classmethod
    def schema_conditions(cls) -> list[dict[str, Any]]:
        """JSON Schema ``if``/``then`` conditions stating the `cross_checks` a schema
        can state (keys one value requires); each is written next to its check."""
        return []

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dictionary (tuples become lists)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            if f.metadata.get("internal"):
                continue
            value = getattr(self, f.name)
            if isinstance(value, Params):
                value = value.to_dict()
            elif isinstance(value, tuple):
                value = list(value)
            out[f.name] = value
        return out

    @classmethod
    def from_dict(cls, data: Any, problems: list[Problem]) -> Any:
        """Build the block from plain data, appending every problem found.

        Returns the block, or ``None`` when any problem was found in it.
        """
        if not isinstance(data, dict):
            problems.append(Problem(cls.path, f"must be an object, got {show_value(data)}"))
            return None
        before = len(problems)
        fields = [f for f in dataclasses.fields(cls) if not f.metadata.get("internal")]  # type: ignore[arg-type]
        names = {f.name for f in fields}
        for key in data:
            if key not in names:
                problems.append(
                    Problem(
                        join_key(cls.path, str(key)),
                        f"unknown key (allowed: {', '.join(sorted(names))})",
                    )
                )
        values: dict[str, Any] = {}
        for f in fields:
            path = join_key(cls.path, f.name)
            spec: Spec | None = f.metadata.get("spec")
            sub: type[Params] | None = f.metadata.get("block")
            if f.name not in data:
                if f.default is MISSING and f.default_factory is MISSING:
                    what = spec.range_text() if spec else "object"
                    unit = f", {spec.unit}" if spec and spec.unit else ""
                    problems.append(Problem(path, f"missing (required: {what}{unit})"))
                continue
            raw = data[f.name]
            if sub is not None:
                if raw is None and f.metadata.get("optional"):
                    values[f.name] = None
                    continue
                raw = sub.coerce(raw)
                built = sub.from_dict(raw, problems)
                if built is not None:
                    values[f.name] = built
                continue
            if spec is None:  # free-form block (stored results)
                values[f.name] = raw
                continue
            value, error = spec.check(raw)
            if error:
                problems.append(Problem(path, error))
            else:
                values[f.name] = value
        if len(problems) > before:
            return None
        try:
            return cls(**values)
        except InputError as exc:
            problems.extend(exc.problems)
            return None

    @classmethod
    def coerce(cls, raw: Any) -> Any:
        """Hook for blocks that accept a shorthand (e.g. ``"0:100:1"``)."""
        return raw


def join_key(prefix: str, name: str) -> str:
    """The dotted key of field ``name`` in the block at ``prefix``."""
    return f"{prefix}.{name}" if prefix else name


def field_specs(cls: type[Params]) -> dict[str, Spec]:
    """Every leaf parameter below `cls`, keyed by its dotted path."""
    out: dict[str, Spec] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if "spec" in f.metadata:
            out[join_key(cls.path, f.name)] = f.metadata["spec"]
        elif "block" in f.metadata:
            out.update(field_specs(f.metadata["block"]))
    return out


def field_default(cls: type[Params], name: str) -> Any:
    """The JSON-ready default of field ``name`` of `cls` (``MISSING`` if required)."""
    f = next(f for f in dataclasses.fields(cls) if f.name == name)  # type: ignore[arg-type]
    if f.default is not MISSING:
        return list(f.default) if isinstance(f.default, tuple) else f.default
    if f.default_factory is not MISSING:
        value = f.default_factory()
        return value.to_dict() if isinstance(value, Params) else value
    return MISSING


__all__ = [
    "LIST_PATTERN",
    "MAX_RANGE_VALUES",
    "RANGE_PATTERN",
    "Params",
    "Spec",
    "block",
    "field_default",
    "field_specs",
    "format_bound",
    "format_number",
    "is_valid_text",
    "join_key",
    "list_numbers",
    "param",
    "range_parts",
    "show_value",
]
