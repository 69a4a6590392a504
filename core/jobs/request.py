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
from pathlib import Path
from typing import Any, ClassVar

from core.errors import InputError, Problem
from core.session import (
    Session,
    Spec,
    check_field,
    check_value,
    resolve_block_type,
    type_text,
    with_values,
)


def option(
    *,
    key: str | None = None,
    spec: Spec | None = None,
    doc: str = "",
    also: Mapping[str, Any] | None = None,
    reads: str | None = None,
) -> Any:
    """A request field: the session `key` it overrides, or its own `spec`.

    ``also`` are further session values set together with this one when it
    is given (a flap count clears ``flaps.coverage``, which would win).
    ``reads``: the field is the path of a file the action reads, and these
    words name that file (`Request.input_files`).
    """
    if (key is None) == (spec is None):
        raise TypeError("an option has either a session key or a spec of its own")
    meta = {"key": key, "spec": spec, "doc": doc, "also": dict(also or {}), "reads": reads}
    return dataclasses.field(default=None, metadata=meta)


@dataclasses.dataclass(frozen=True)
class Resolved:
    """A request checked against a session: the session with the request's keys set."""

    session: Session
    options: dict[str, Any]  # the fields with no session key, checked (None: not given)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Request:
    """Base of every action's request (see the module docstring)."""

    #: Pairs of fields that may not both be given.
    exclusive: ClassVar[tuple[tuple[str, str], ...]] = ()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        # A misspelt key fails when the request is declared, not when it runs.
        for f in cls.__dict__.values():
            meta = getattr(f, "metadata", None) or {}
            for key in (meta.get("key"), *meta.get("also", ())):
                if key is not None and resolve_block_type(key) is None:
                    raise TypeError(f"{cls.__name__}: {key!r} is not a session key")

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

    def input_files(self) -> dict[Path, str]:
        """The files the given fields declared with ``reads`` name, with their words.

        For `core.session.check_output` next to `core.session.inputs_of`:
        an output never replaces a file the request reads.
        """
        out: dict[Path, str] = {}
        for name, meta in self.fields().items():
            value = getattr(self, name)
            if meta.get("reads") and isinstance(value, str) and value.strip():
                out[Path(value).expanduser()] = f"{meta['reads']} ({name})"
        return out

    def given(self) -> dict[str, Any]:
        """The fields that were given (not ``None``)."""
        return {n: getattr(self, n) for n in self.fields() if getattr(self, n) is not None}

    def check(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """Check each given value on its own; ``(session values by key, options)``.

        `InputError` lists every bad value at once.  What involves other
        keys of the session is left to `resolve`.
        """
        given = self.given()
        problems = [
            Problem(b, f"{a} and {b} exclude each other: give one")
            for a, b in self.exclusive
            if a in given and b in given
        ]
        values: dict[str, Any] = {}
        options: dict[str, Any] = {}
        for name, meta in self.fields().items():
            value = given.get(name)
            key, spec = meta["key"], meta["spec"]
            try:
                if key is None:
                    if isinstance(value, str):
                        value = spec.parse_text(value)
                    options[name] = None if value is None else check_field(name, spec, value)
                elif name in given:
                    value = type_text(key, value) if isinstance(value, str) else value
                    check_value(key, value)
                    values[key] = value
                    for other, fixed in meta["also"].items():
                        values.setdefault(other, fixed)
            except InputError as exc:
                problems.extend(exc.problems)
        if problems:
            raise InputError(problems)
        return values, options

    def resolve(self, session: Session) -> Resolved:
        """Check every field and apply the session keys to a copy of `session`.

        Each value is checked on its own first (`check`), then the session
        with the values set is validated as a whole; problems name the keys.
        """
        values, options = self.check()
        return Resolved(session=with_values(session, values), options=options)
