"""The grid of a study: variations of session keys, their cartesian product, its checks.

A variation gives one session key a list or range of values
(``flaps.count=5,11,19``, ``flaps.lead_width=2:4:0.5``), typed and checked by
that key's own `Spec`; the grid is the cartesian product of the variations
over one base session, and every invalid point is reported, with all its
problems, before anything runs (`check_grid`).
"""

from __future__ import annotations

import copy
import itertools
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from core.errors import InputError, Problem
from core.session import Params, Session, Spec, field_specs, resolve_block_type, set_path, validate
from core.study.settings import design_problems, normalize_settings

#: Largest number of values one variation may give, and of grid points.
MAX_VALUES = 10_000
MAX_POINTS = 100_000

#: Keys that identify a session rather than parametrise it.
FIXED_KEYS = ("format", "version", "name")

#: One variation: a session key and its values, in order.
Vary = tuple[str, list[Any]]


def canonical(value: Any) -> str:
    """``value`` as compact JSON with sorted keys (no NaN): equal values, equal text."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


def shown(value: Any, limit: int = 60) -> str:
    """`canonical` text of a value for a message, cut to about ``limit`` characters."""
    try:
        text = canonical(value)
    except (TypeError, ValueError, RecursionError):
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def value_problem(key: str, value: Any) -> Problem | None:
    """Why a variation value cannot be part of a study: not finite, or not plain JSON data.

    A fingerprint and a results record hold every value as JSON without NaN,
    so NaN, infinities and objects JSON cannot write are refused here, with
    the key, before a grid is built.
    """

    def finite(item: Any) -> bool:
        if isinstance(item, float):
            return math.isfinite(item)
        if isinstance(item, list | tuple):
            return all(finite(x) for x in item)
        if isinstance(item, dict):
            return all(finite(x) for x in item.values())
        return True

    try:
        if not finite(value):
            return Problem(key, f"values must be finite numbers, got {shown(value)}")
    except RecursionError:
        return Problem(key, "a value nested too deeply")
    try:
        canonical(value)
    except (TypeError, ValueError, RecursionError):
        return Problem(
            key, f"a value must be plain data (numbers, text, lists), got {shown(value)}"
        )
    return None


def vary_spec(key: str) -> Spec:
    """The `Spec` of a key that may be varied; `InputError` naming the key otherwise."""
    key = key.strip()
    if not key:
        raise InputError(Problem("varies", "missing key: use KEY=V1,V2,... or KEY=a:b:c"))
    if key in FIXED_KEYS:
        raise InputError(Problem(key, "identifies the session and cannot be varied"))
    target = resolve_block_type(key)
    if target is None:
        raise InputError(Problem(key, "unknown key (see `flaptui schema`)"))
    if isinstance(target, type) and issubclass(target, Params):
        leaves = ", ".join(sorted(field_specs(target)))
        raise InputError(Problem(key, f"is a block; vary one of its keys ({leaves})"))
    assert isinstance(target, Spec)
    return target


def _range_values(key: str, spec: Spec, text: str) -> list[Any]:
    """``a:b:c`` (or ``a:b``, step 1): inclusive, like `SpeedRange.values`.

    Only the form of the range is checked here; each value is then checked
    by the key's `Spec` (`parse_vary`).
    """
    parts = [p.strip() for p in text.split(":")]
    if len(parts) == 2:
        parts.append("1")
    if len(parts) != 3:
        raise InputError(Problem(key, f"a range is start:stop:step, got {text!r}"))
    try:
        start, stop, step = (float(p) for p in parts)
    except ValueError:
        raise InputError(Problem(key, f"a range needs numbers, got {text!r}")) from None
    if not all(math.isfinite(v) for v in (start, stop, step)):
        raise InputError(Problem(key, f"a range needs finite numbers, got {text!r}"))
    if step <= 0:
        raise InputError(Problem(key, f"range step must be > 0, got {parts[2]}"))
    if stop < start:
        raise InputError(Problem(key, f"range stop must be >= start, got {text!r}"))
    count = math.floor((stop - start) / step + 1e-3) + 1
    if count > MAX_VALUES:
        raise InputError(
            Problem(key, f"range {text!r} gives {count} values (at most {MAX_VALUES})")
        )
    if spec.kind == "int":
        if not all(v.is_integer() for v in (start, stop, step)):
            raise InputError(Problem(key, f"an integer range needs integers, got {text!r}"))
        return [int(start) + i * int(step) for i in range(count)]
    return [round(start + i * step, 10) for i in range(count)]


def parse_vary(text: str) -> Vary:
    """Parse one variation text into ``(key, values)``.

    Forms
    -----
    ``KEY=V1,V2,...``
        A list, each value typed by the key's schema (`Spec.parse_text`):
        ``flaps.count=5,11,19`` gives ints, ``bridge.cables.stretch=shared,per-span``
        strings, ``flaps.coverage=null,0.5`` ``None`` and a float.
    ``KEY=a:b:c``
        An inclusive range (numeric keys; ``a:b`` has step 1); ranges and
        single values mix: ``flaps.count=1:9:2,19``.
    List-valued keys (``bridge.spans``)
        Values are separated by ``;``: ``bridge.spans=500,1600,500;535,1624,535``.

    Values are converted by the schema where they pass its check (``5.0``
    for an integer key becomes ``5``); a value that fails the check is kept as
    typed, so that `check_grid` reports it with every point it makes invalid.

    Raises
    ------
    InputError
        An unknown key, a block or fixed key, no values, a malformed range, a
        value that is not finite (``nan``, ``inf``, ``1e999``) or a value given
        twice, naming the key.
    """
    if "=" not in text:
        raise InputError(
            Problem(text.strip() or "varies", "must look like KEY=V1,V2,... or KEY=a:b:c")
        )
    key, _, rest = text.partition("=")
    key = key.strip()
    spec = vary_spec(key)
    rest = rest.strip()
    if not rest:
        raise InputError(Problem(key, "no values given (KEY=V1,V2,... or KEY=a:b:c)"))
    separator = ";" if spec.kind == "floats" else ","
    items = [item.strip() for item in rest.split(separator)]
    if any(not item for item in items) and not spec.nullable:
        raise InputError(Problem(key, f"empty value in {rest!r}"))
    values: list[Any] = []
    for item in items:
        numeric = spec.kind in ("float", "int")
        if numeric and ":" in item:
            values.extend(_range_values(key, spec, item))
        else:
            values.append(spec.parse_text(item))
    for raw in values:  # NaN, inf, 1e999: the records and fingerprints cannot hold them
        problem = value_problem(key, raw)
        if problem is not None:
            raise InputError(problem)
    out: list[Any] = []
    seen: set[str] = set()
    for raw in values:
        value, error = spec.check(raw)
        value = raw if error else (list(value) if isinstance(value, tuple) else value)
        token = canonical(value)
        if token in seen:
            raise InputError(Problem(key, f"lists the value {token} twice"))
        seen.add(token)
        out.append(value)
    if len(out) > MAX_VALUES:
        raise InputError(Problem(key, f"gives {len(out)} values (at most {MAX_VALUES})"))
    return key, out


def normalize_varies(varies: Iterable[str | tuple[str, Sequence[Any]]]) -> list[Vary]:
    """Texts (parsed by `parse_vary`) or ``(key, values)`` pairs, checked, in order."""
    out: list[Vary] = []
    keys: set[str] = set()
    for item in varies:
        if isinstance(item, str):
            key, values = parse_vary(item)
        else:
            key, raw = item
            key = str(key).strip()
            vary_spec(key)
            values = list(raw)
            if not values:
                raise InputError(Problem(key, "no values given"))
            for value in values:
                problem = value_problem(key, value)
                if problem is not None:
                    raise InputError(problem)
        if key in keys:
            raise InputError(Problem(key, "is varied twice; give all its values in one variation"))
        keys.add(key)
        out.append((key, values))
    return out


@dataclass(frozen=True, eq=False)
class Point:
    """One grid point.

    Attributes
    ----------
    index : int
        Position in the grid (cartesian product, first variation outermost).
    params : dict
        The varied keys and their values at this point, in the order of the variations.
    data : dict
        The full session as plain data (the base with the values set, no
        stored results): what a worker receives.
    problems : tuple of Problem
        Why the session is invalid (empty when it validates).
    session : Session or None
        The validated session (``None`` when invalid); not sent to workers.
    """

    index: int
    params: dict[str, Any]
    data: dict[str, Any]
    problems: tuple[Problem, ...] = ()
    session: Session | None = field(default=None, repr=False)

    @property
    def valid(self) -> bool:
        return not self.problems

    @property
    def label(self) -> str:
        """``flaps.count=5, bridge.cables.stretch=shared`` (``base`` without variations)."""
        if not self.params:
            return "base"
        return ", ".join(f"{k}={shown(v)}" for k, v in self.params.items())


def base_params_data(base_data: Mapping[str, Any]) -> dict[str, Any]:
    """A deep copy of the base session without its stored results."""
    if not isinstance(base_data, Mapping):
        raise InputError("a session must be a JSON object")
    data = copy.deepcopy(dict(base_data))
    data.pop("results", None)
    return data


def expand_grid(
    base_data: Mapping[str, Any], varies: Iterable[str | tuple[str, Sequence[Any]]]
) -> list[Point]:
    """Every point of the grid, validated, in a stable order.

    The cartesian product of the variations with the first one outermost and
    each key's values in the order given.  No variation gives one point, the
    base session.  Invalid points are kept, with their problems (see
    `check_grid`).

    Raises
    ------
    InputError
        A malformed variation (see `parse_vary`), a key varied twice, or a
        grid of more than `MAX_POINTS` points.
    """
    base = base_params_data(base_data)
    pairs = normalize_varies(varies)
    total = math.prod(len(values) for _, values in pairs)
    if total > MAX_POINTS:
        raise InputError(Problem("varies", f"the grid has {total} points (at most {MAX_POINTS})"))
    keys = [key for key, _ in pairs]
    points = []
    for index, combo in enumerate(itertools.product(*(values for _, values in pairs))):
        data = copy.deepcopy(base)
        for key, value in zip(keys, combo, strict=True):
            set_path(data, key, copy.deepcopy(value))
        try:
            session: Session | None = validate(data)
            problems: tuple[Problem, ...] = ()
        except InputError as exc:
            session, problems = None, tuple(exc.problems)
        points.append(
            Point(
                index=index,
                params=dict(zip(keys, combo, strict=True)),
                data=data,
                problems=problems,
                session=session,
            )
        )
    return points


@dataclass(frozen=True)
class GridProblem:
    """What is wrong with one grid point."""

    index: int
    params: dict[str, Any]
    problems: tuple[Problem, ...]

    @property
    def label(self) -> str:
        return Point(self.index, self.params, {}).label

    def __str__(self) -> str:
        return f"point {self.index} ({self.label}): " + "; ".join(str(p) for p in self.problems)


def check_grid(
    points: Sequence[Point], settings: Mapping[str, Any] | None = None
) -> list[GridProblem]:
    """The invalid points, each with every problem found, before anything runs.

    Besides the session's own validation (ranges, cross-checks), with
    ``settings`` each valid point is checked against the study's design
    (`design_problems`): the design request (`core.control.design_request`),
    the design speeds (> 0), thin-aerofoil theory (the flap loads need it)
    and, for the ``"fe"`` and ``"diagonal"`` designs, the flapped elements
    (``flaps.count`` or ``flaps.coverage`` within the main span).  Returns
    ``[]`` when every point can run.
    """
    normalized = None if settings is None else normalize_settings(settings)
    out = []
    for point in points:
        problems = list(point.problems)
        if point.session is not None and normalized is not None:
            problems.extend(design_problems(point.session, normalized))
        if problems:
            out.append(GridProblem(point.index, dict(point.params), tuple(problems)))
    return out


def grid_error(problems: Sequence[GridProblem]) -> InputError:
    """One `InputError` listing every problem of every bad point (key paths kept)."""
    listed = [
        Problem(p.path, f"{p.message} [point {g.index}: {g.label}]")
        for g in problems
        for p in g.problems
    ]
    return InputError(listed or [Problem("", "invalid study")])
