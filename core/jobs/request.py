"""Typed requests: what a user asks of one action, checked by the session's own rules.

A request is a frozen dataclass whose fields are declared with `option`.
A field that stands for a session key (``option(key="control.gamma_factor")``)
is not checked here at all: `Request.resolve` writes it into a copy of the
session and validates that copy with the session schema, so a command-line
flag, an app field and the session file accept exactly the same values and
report the same message, naming the key.  A field with no session key
carries its own `Spec` (``option(spec=Spec(kind="int", ge=1))``) and is
checked with it, its problems naming the field.

Every field defaults to ``None``, "not given": the session's value is used.
A nullable key is set to null explicitly with the text ``"none"`` (or
``"null"``), as on the command line: ``order="none"`` asks for the full
controller even when ``control.order`` is set.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, ClassVar

from core.errors import InputError, Problem
from core.session import Session, Spec, check_field, resolve_block_type, with_values


def option(
    *,
    key: str | None = None,
    spec: Spec | None = None,
    doc: str = "",
    also: Mapping[str, Any] | None = None,
) -> Any:
    """A request field: the session `key` it overrides, or its own `spec`.

    ``also`` are further session values set together with this one when it
    is given (a flap count clears ``flaps.coverage``, which would win).
    """
    if (key is None) == (spec is None):
        raise TypeError("an option has either a session key or a spec of its own")
    meta = {"key": key, "spec": spec, "doc": doc, "also": dict(also or {})}
    return dataclasses.field(default=None, metadata=meta)


def _typed(value: Any, target: Any) -> Any:
    """Text (from a command line or a form) typed by the key's kind; else unchanged."""
    if (
        isinstance(value, str)
        and isinstance(target, Spec)
        and target.kind not in ("str", "choice")
    ):
        return target.parse_text(value)
    return value


@dataclasses.dataclass(frozen=True)
class Resolved:
    """A request checked against a session: the session with the request's keys set."""

    session: Session
    options: dict[str, Any]
    keys: dict[str, str]  # session key -> request field that set it


@dataclasses.dataclass(frozen=True, kw_only=True)
class Request:
    """Base of every action's request (see the module docstring)."""

    #: Pairs of fields that may not both be given.
    exclusive: ClassVar[tuple[tuple[str, str], ...]] = ()

    @classmethod
    def fields(cls) -> dict[str, dict[str, Any]]:
        """Field name -> ``{"key", "spec", "doc", "also"}``."""
        return {f.name: dict(f.metadata) for f in dataclasses.fields(cls) if "key" in f.metadata}

    @classmethod
    def field_of_key(cls, key: str) -> str | None:
        """The request field that overrides session key `key` (or a key below it)."""
        for name, meta in cls.fields().items():
            own = meta["key"]
            if own and (key == own or key.startswith(own + ".")):
                return name
        return None

    def given(self) -> dict[str, Any]:
        """The fields that were given (not ``None``)."""
        return {n: getattr(self, n) for n in self.fields() if getattr(self, n) is not None}

    def resolve(self, session: Session) -> Resolved:
        """Check every field and apply the session keys; `InputError` lists all problems."""
        given = self.given()
        problems: list[Problem] = []
        for a, b in self.exclusive:
            if a in given and b in given:
                problems.append(Problem(b, f"give {a} or {b}, not both"))
        values: dict[str, Any] = {}
        keys: dict[str, str] = {}
        options: dict[str, Any] = {}
        for name, meta in self.fields().items():
            if name not in given:
                if meta["spec"] is not None:
                    options[name] = None
                continue
            value = given[name]
            if meta["key"] is None:
                try:
                    options[name] = check_field(name, meta["spec"], _typed(value, meta["spec"]))
                except InputError as exc:
                    problems.extend(exc.problems)
                continue
            key = meta["key"]
            values[key] = _typed(value, resolve_block_type(key))
            keys[key] = name
            for other, fixed in meta["also"].items():
                values.setdefault(other, fixed)
        if problems:
            raise InputError(problems)
        return Resolved(session=with_values(session, values), options=options, keys=keys)
