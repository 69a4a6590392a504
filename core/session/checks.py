"""One validation path for values that override a session key.

A command-line flag, an app field and a request object that stands for a
session key are all checked here, with that key's own `Spec` (same limits,
same message, the key named), so they accept exactly what the session file
accepts.  Values with no session key (an export path, a worker count) are
checked with a `Spec` of their own through `check_field`.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

from core.errors import InputError, Problem
from core.session.files import keep_origin, set_path
from core.session.schema import resolve_block_type
from core.session.session import Session, validate
from core.session.settings import SPEEDS_FORMS
from core.session.spec import Params, Spec, show_value


def check_field(name: str, spec: Spec, value: Any) -> Any:
    """``value`` converted by `spec`, or `InputError` naming ``name``."""
    if getattr(value, "shape", None) == () and hasattr(value, "item"):
        value = value.item()  # a numpy scalar counts as the number it holds
    converted, error = spec.check(value)
    if error:
        raise InputError(Problem(name, error))
    return converted


def key_spec(key: str) -> Spec:
    """The `Spec` of one leaf session key (`InputError` for an unknown key)."""
    target = resolve_block_type(key)
    if not isinstance(target, Spec):
        raise InputError(Problem(key, "not a session parameter (see `flaptui schema`)"))
    return target


def check_key(key: str, value: Any) -> Any:
    """``value`` checked and converted as the session key ``key`` would be."""
    return check_field(key, key_spec(key), value)


def check_value(key: str, value: Any) -> None:
    """Check ``value`` for the session key or block ``key`` on its own (`InputError`).

    A leaf is checked by its `Spec`, a block (a speed range) by its fields
    and cross-checks; what involves other keys is left to `with_values`.
    """
    target = resolve_block_type(key)
    if isinstance(target, Spec):
        check_field(key, target, value)
        return
    if not (isinstance(target, type) and issubclass(target, Params)):
        raise InputError(Problem(key, "unknown key (see `flaptui schema`)"))
    problems: list[Problem] = []
    target.from_dict(target.coerce(value), problems)
    if problems:
        raise InputError(problems)


def speed_range(key: str, raw: Any) -> list[float]:
    """The speeds given for the speeds block ``key`` (e.g. ``control.speeds``), in m/s.

    ``raw`` takes every form the block takes in a session file (one rule, the
    block's): ``"start:stop:step"``, a comma list ``"60,65,70"``, a list of
    speeds or a mapping, checked by that block's fields and cross-checks.
    Anything else is an `InputError` naming ``key``: "must be start:stop:step
    or a list of speeds like 60,65,70, got ...".
    """
    block = resolve_block_type(key)
    if not (isinstance(block, type) and issubclass(block, Params) and hasattr(block, "values")):
        raise InputError(Problem(key, "not a speed range of the session"))
    if hasattr(raw, "tolist"):  # a numpy array of speeds
        raw = raw.tolist()
    problems: list[Problem] = []
    built = block.from_dict(block.coerce(raw), problems)
    if problems or built is None:
        raise InputError(problems or [Problem(key, f"must be {SPEEDS_FORMS}")])
    return built.values()


def speed_list(
    key: str, raw: Any, *, name: str | None = None, positive: bool = False
) -> list[float]:
    """Wind speeds given for the speeds block ``key``, ascending without repeats (m/s).

    ``raw`` is any form `speed_range` takes (a range, a comma list, a list of
    speeds, a mapping); with `positive` each speed must also be ``> 0``.  A
    problem of the speeds as a whole (a list, a text) names ``name`` (default
    ``key``); one of a range's field names that field (``control.speeds.stop``).
    """
    name = name or key
    if not isinstance(raw, str | Mapping | Sequence) and not hasattr(raw, "tolist"):
        raise InputError(Problem(name, f"must be {SPEEDS_FORMS}, got {show_value(raw)}"))
    try:
        values = speed_range(key, raw)
    except InputError as exc:  # a problem of the speeds as a whole names `name`
        raise InputError(
            [Problem(name, p.message) if p.path == key else p for p in exc.problems]
        ) from None
    if positive:
        spec = dataclasses.replace(key_spec(f"{key}.stop"), ge=None, gt=0.0)
        values = [check_field(name, spec, value) for value in values]
    return sorted(set(values))


def with_values(session: Session, values: Mapping[str, Any]) -> Session:
    """A copy of `session` with the dotted keys in `values` set, validated as a whole.

    Every problem names its session key; the copy keeps the folder that
    relative paths in the session are resolved against.
    """
    if not values:
        return session
    data = copy.deepcopy(session.to_dict())
    for key, value in values.items():
        set_path(data, key, value)
    return keep_origin(session, validate(data))
