"""The whole session: `Session` (format, name, every parameter block and the stored
results) and `validate`, which builds one from plain data or lists every problem.

Stored results are checked on the way in by `clean_results`: one that is not
an object, has no ``data`` object, or holds a non-finite number or invalid
text is dropped with a warning naming it, and the parameters still load.
`validate` applies it and keeps the warnings with the session
(`load_warnings`), so every face that loads a session gets the same check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

from core.errors import InputError, Problem
from core.session.actuator import Actuator
from core.session.aerodynamics import Aero, Flaps
from core.session.bridge import Bridge, Section
from core.session.consistency import flap_problems
from core.session.migration import CURRENT_VERSION, migrate, newer_version_problem
from core.session.operation import Envelope, Storm
from core.session.settings import Analysis, Control, Simulation
from core.session.spec import Params, block, is_valid_text, param, show_value
from core.session.wind import Buffeting, Wind

FORMAT_NAME = "flaptui-session"
#: The format version this flaptui reads and writes (older ones are migrated on load).
FORMAT_VERSION = CURRENT_VERSION


@dataclass(frozen=True, kw_only=True)
class Session(Params):
    """A whole flaptui session: parameters plus stored results."""

    path: ClassVar[str] = ""

    format: str = param(kind="choice", choices=(FORMAT_NAME,), doc="file format")
    version: int = param(kind="int", doc="format version", ge=1, le=FORMAT_VERSION)
    name: str = param(kind="str", doc="session name")
    bridge: Bridge = block(Bridge, required=True)
    section: Section | None = block(Section, optional=True)
    aero: Aero = block(Aero)
    flaps: Flaps = block(Flaps)
    actuator: Actuator = block(Actuator)
    analysis: Analysis = block(Analysis)
    control: Control = block(Control)
    simulation: Simulation = block(Simulation)
    wind: Wind = block(Wind)
    buffeting: Buffeting = block(Buffeting)
    storm: Storm = block(Storm)
    envelope: Envelope = block(Envelope)
    results: dict = field(default_factory=dict, metadata={"results": True})

    def cross_checks(self) -> list[Problem]:
        # the flaps against the deck and the mesh
        problems = flap_problems(self.bridge, self.section, self.flaps, self.control)
        if not isinstance(self.results, dict):
            problems.append(Problem("results", "must be an object"))
        return problems

    def to_dict(self) -> dict[str, Any]:
        out = super().to_dict()
        out["results"] = dict(self.results)
        return out

    def params_dict(self) -> dict[str, Any]:
        """The parameters alone (no name, no results): what results depend on."""
        out = self.to_dict()
        for key in ("format", "version", "name", "results"):
            out.pop(key)
        return out

    @classmethod
    def from_dict(cls, data: Any, problems: list[Problem]) -> Session | None:
        if isinstance(data, dict):
            version = data.get("version")
            newer = isinstance(version, int) and not isinstance(version, bool)
            if newer and version > FORMAT_VERSION:
                problems.append(newer_version_problem(version))
                return None
            results = data.get("results", {})
            if not isinstance(results, dict):
                problems.append(
                    Problem("results", f"must be an object, got {show_value(results)}")
                )
                return None
        return super().from_dict(data, problems)


def validate(data: Any) -> Session:
    """Validate plain session data; raise `InputError` listing every problem.

    Data of an earlier format version is migrated first (`migrate`: a version
    newer than `FORMAT_VERSION` is refused, "written by a newer flaptui"), then
    invalid stored results are dropped (`clean_results`); the warnings of both
    stay with the session (`load_warnings`).
    """
    data, moved = migrate(data, FORMAT_VERSION)
    data, warnings = clean_results(data)
    warnings = moved + warnings
    problems: list[Problem] = []
    session = Session.from_dict(data, problems)
    if problems or session is None:
        raise InputError(problems or [Problem("", "invalid session")])
    object.__setattr__(session, "_warnings", tuple(warnings))
    return session


def load_warnings(session: Session) -> tuple[str, ...]:
    """What `validate` migrated and dropped from the stored results of `session`, one line each."""
    return getattr(session, "_warnings", ())


def add_warnings(session: Session, earlier: list[str]) -> None:
    """Put `earlier` warnings (a migration done before `validate`) first in `load_warnings`."""
    object.__setattr__(session, "_warnings", (*earlier, *load_warnings(session)))


# --------------------------------------------------------------------------
# Stored results
# --------------------------------------------------------------------------

#: Provenance fields of a stored result and the JSON types they may hold (or null).
PROVENANCE_TYPES: dict[str, tuple[type, ...]] = {
    "fingerprint": (str,),
    "flaptui": (str,),
    "computed": (str,),
    "seconds": (int, float),
    "method": (dict,),
}


def clean_results(data: Any) -> tuple[Any, list[str]]:
    """Session data without its invalid stored results, and a warning for each.

    A stored result must be an object with a ``data`` object; its provenance
    fields (`PROVENANCE_TYPES`) must have their types; no number anywhere in
    it may be NaN, infinite or beyond the float range, and no text (keys
    included) may hold a lone surrogate.  Anything else is dropped, with a
    warning that names it (``results.stability: ...; dropped``); ``results``
    that is not an object is dropped as a whole.  `data` itself is not
    changed; data that is not a session object, or has no results, is
    returned as it is.
    """
    if not isinstance(data, dict) or "results" not in data:
        return data, []
    results = data["results"]
    if not isinstance(results, dict):
        warning = f"results: must be an object, got {show_value(results)}; dropped"
        return {**data, "results": {}}, [warning]
    kept: dict[str, Any] = {}
    warnings = []
    for kind, record in results.items():
        problem = result_problem(record)
        name = kind if isinstance(kind, str) and is_valid_text(kind) else show_value(kind)
        if problem is None and name == kind:
            kept[kind] = record
        else:
            reason = problem or "its name is not valid text"
            warnings.append(f"results.{name}: {reason}; dropped (the parameters are loaded)")
    if not warnings:
        return data, []
    return {**data, "results": kept}, warnings


def result_problem(record: Any) -> str | None:
    """What is wrong with one stored result, or ``None`` when it may be used."""
    if not isinstance(record, dict):
        return f"must be an object with a data object, got {show_value(record)}"
    if not isinstance(record.get("data"), dict):
        return f"has no data object (data: {show_value(record.get('data'))})"
    for key, types in PROVENANCE_TYPES.items():
        value = record.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, types)):
            return f"{key} must be {_type_words(types)} or null, got {show_value(value)}"
    return _value_problem(record)


def _fits_a_float(number: int) -> bool:
    try:
        float(number)
    except OverflowError:
        return False
    return True


def _type_words(types: tuple[type, ...]) -> str:
    return {str: "a text", dict: "an object"}.get(types[0], "a number")


def _value_problem(value: Any) -> str | None:
    """A non-finite number or invalid text anywhere in `value` (iterative: no recursion)."""
    stack: list[tuple[str, Any]] = [("", value)]
    while stack:
        where, item = stack.pop()
        if isinstance(item, bool) or item is None:
            continue
        if isinstance(item, float) and not math.isfinite(item):
            return f"holds a non-finite number ({item}) at {where or 'the top'}"
        if isinstance(item, int) and not _fits_a_float(item):
            return f"holds a number beyond the float range at {where or 'the top'}"
        if isinstance(item, str) and not is_valid_text(item):
            return f"holds invalid text (a lone surrogate) at {where or 'the top'}"
        if isinstance(item, dict):
            for key, child in item.items():
                if not isinstance(key, str) or not is_valid_text(key):
                    return f"holds an invalid key {show_value(key)} at {where or 'the top'}"
                stack.append((f"{where}.{key}" if where else key, child))
        elif isinstance(item, list | tuple):
            stack.extend((f"{where}[{i}]", child) for i, child in enumerate(item))
    return None


__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "PROVENANCE_TYPES",
    "Session",
    "add_warnings",
    "clean_results",
    "load_warnings",
    "result_problem",
    "validate",
]
