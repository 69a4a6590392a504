"""Reading session files of an earlier format version (`migrate`): a chain of steps.

Each format change is one small function that turns data of version ``n``
into data of version ``n + 1``, registered with ``@step(n)`` in order;
`migrate` applies them one after the other, from the file's version up to
`CURRENT_VERSION`, so a file of any earlier version is read.  A step takes a
copy of the data (the caller's is never changed) and returns it with the
warnings that say what it changed (`load_warnings`).  A step never validates
what it moves: the validation that follows names a bad value by its new key.

The steps:

- 1 -> 2: version 1 held the flap servo as ``flaps.actuator`` (``enabled``,
  ``bandwidth_hz``, ``damping``: a second-order servo).  Version 2 has the
  ``actuator`` block (`core.session.actuator`): an enabled servo becomes
  ``actuator.bandwidth_hz`` and ``actuator.damping`` (the same second-order
  servo, so results do not change), a disabled one is dropped.
- 2 -> 3: version 2 read a speeds block (``analysis.speeds``,
  ``control.speeds``, ``buffeting.speeds``) given as a list of two or three
  numbers as ``[start, stop(, step)]``.  Version 3 reads a list as the speeds
  themselves (``[60, 65, 70]``), so such a list becomes the object
  ``{"start", "stop", "step"}`` it meant.

To add a step: raise ``FORMAT_VERSION`` (`core.session.session`) and
`CURRENT_VERSION` here together, write ``@step(n)`` for the old version
``n``, list it above and in ``docs/sessions.md``, and test a file of version
``n``.  A version newer than `CURRENT_VERSION` is refused
(`newer_version_problem`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from core.errors import InputError, Problem
from core.session.spec import format_number, show_value

#: The format version this flaptui writes (``FORMAT_VERSION`` of `core.session.session`).
CURRENT_VERSION = 3

#: A step: data of version ``n`` (a copy) -> data of version ``n + 1``, and its warnings.
Step = Callable[[dict[str, Any]], tuple[dict[str, Any], list[str]]]

#: The registered steps, by the version each reads.
STEPS: dict[int, Step] = {}


def step(version: int) -> Callable[[Step], Step]:
    """Register the step that reads data of format `version` (steps in order, no gaps)."""

    def register(function: Step) -> Step:
        expected = max(STEPS) + 1 if STEPS else 1
        if version != expected or version >= CURRENT_VERSION:
            raise ValueError(f"migration step {version}: expected the step of {expected}")
        STEPS[version] = function
        return function

    return register


def newer_version_problem(version: int) -> Problem:
    """The problem of a file of a format version newer than this flaptui reads."""
    return Problem(
        "version",
        f"format version {format_number(version)} was written by a newer flaptui (this one "
        f"reads versions 1 to {CURRENT_VERSION}); upgrade flaptui to open this session",
    )


def file_version(data: Any) -> int | None:
    """The format version of session `data` (an integer, ``2.0`` too), or None."""
    version = data.get("version") if isinstance(data, dict) else None
    if isinstance(version, float) and version.is_integer():
        return int(version)
    return version if type(version) is int else None  # not True


def migrate(data: Any, version: int = CURRENT_VERSION) -> tuple[Any, list[str]]:
    """Session data in format `version` (the current one), and what was changed.

    Data that is not a session object, has no integer version, is already
    current or has a version no step reads (``0``: the validation names it) is
    returned as it is; the data passed in is never changed.  A version newer
    than `version` is an `InputError` (`newer_version_problem`).  A step may
    refuse an old block that breaks its own version's rules (`InputError`
    naming the old key).
    """
    found = file_version(data)
    if found is None or found == version:
        return data, []
    if found > version:
        raise InputError(newer_version_problem(found))
    warnings: list[str] = []
    while found < version and found in STEPS:
        data, said = STEPS[found](dict(data))
        found += 1
        data["version"] = found
        warnings += said
    return data, warnings


# --------------------------------------------------------------------------
# 1 -> 2: flaps.actuator becomes the actuator block
# --------------------------------------------------------------------------

#: Defaults of version 1's ``flaps.actuator``.
_V1_SERVO = {"bandwidth_hz": 2.0, "damping": 0.7}
_V1_KEYS = ("enabled", *_V1_SERVO)


def _check_v1_servo(old: dict) -> None:
    """Version 1's own rules for ``flaps.actuator``: known keys, a real boolean.

    The values are checked again under their new keys after the move.
    """
    problems = [
        Problem(f"flaps.actuator.{key}", f"unknown key (allowed: {', '.join(_V1_KEYS)})")
        for key in old
        if key not in _V1_KEYS
    ]
    enabled = old.get("enabled", False)
    if not isinstance(enabled, bool):
        problems.append(
            Problem("flaps.actuator.enabled", f"must be true or false, got {show_value(enabled)}")
        )
    if problems:
        raise InputError(problems)


@step(1)
def servo_to_actuator(data: dict[str, Any]) -> tuple[dict[str, Any], list[str]]:
    """Version 1's ``flaps.actuator`` servo as version 2's ``actuator`` block."""
    flaps = data.get("flaps")
    if not isinstance(flaps, dict) or "actuator" not in flaps:
        return data, []
    flaps = dict(flaps)
    old = flaps.pop("actuator")
    data["flaps"] = flaps
    if not isinstance(old, dict):
        data["flaps"]["actuator"] = old  # let the validation name it
        return data, []
    _check_v1_servo(old)
    if not old.get("enabled", False):
        return data, ["flaps.actuator (disabled) dropped: the servo is now the actuator block"]
    servo = {key: old.get(key, default) for key, default in _V1_SERVO.items()}
    if isinstance(data.get("actuator"), dict):
        servo = {**servo, **data["actuator"]}
    data["actuator"] = servo
    return data, [
        f"flaps.actuator moved to actuator.bandwidth_hz = {servo['bandwidth_hz']}, "
        f"actuator.damping = {servo['damping']} (the same second-order servo)"
    ]


# --------------------------------------------------------------------------
# 2 -> 3: a speeds list of two or three numbers was a range
# --------------------------------------------------------------------------

#: The speeds blocks, as ``(block, key)``.
_SPEEDS_BLOCKS = (("analysis", "speeds"), ("control", "speeds"), ("buffeting", "speeds"))


def _old_range(value: Any) -> dict[str, float] | None:
    """Version 2's reading of a list ``[start, stop(, step)]`` (None: not one)."""
    if not isinstance(value, list) or len(value) not in (2, 3):
        return None
    try:
        numbers = [float(v) for v in value]
    except (TypeError, ValueError, OverflowError):
        return None  # version 2 refused it too; it is now read as a list and checked
    start, stop, step_ = numbers if len(numbers) == 3 else [*numbers, 1.0]
    return {"start": start, "stop": stop, "step": step_}


@step(2)
def speeds_lists_as_ranges(data: dict[str, Any]) -> tuple[dict[str, Any], list[str]]:
    """Version 2's ``[start, stop, step]`` speeds lists as the objects they meant."""
    warnings = []
    for block, key in _SPEEDS_BLOCKS:
        node = data.get(block)
        old = _old_range(node.get(key)) if isinstance(node, dict) else None
        if old is None:
            continue
        data[block] = {**node, key: old}
        text = ":".join(format_number(v) for v in old.values())
        warnings.append(
            f"{block}.{key} {show_value(node[key])} read as the range {text} (a version 2 "
            "list of two or three numbers was start, stop, step; a list now holds the speeds)"
        )
    return data, warnings


__all__ = [
    "CURRENT_VERSION",
    "STEPS",
    "file_version",
    "migrate",
    "newer_version_problem",
    "step",
]
