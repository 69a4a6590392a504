"""Outputs that must not be inputs: `inputs_of` a session and `check_output`.

A report, a CSV, an exported plant or controller and a study's results file
are written where the user says.  None of them may replace the session file
or a file the session reads (the flutter-derivative table of
``aero.derivatives_table``): `check_output` refuses such a path with an
`InputError` naming the option, before any work runs.  Paths are compared by
`os.path.samefile`, so a symlink, a hard link or ``./x/../s.json`` is the
same file; an output that does not exist yet cannot be an input.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from core.errors import InputError, Problem
from core.session.files import FILE_KEYS, get_path, resolve_relative
from core.session.session import Session

#: Session keys that name a file the session reads, and what that file is.
INPUT_KEYS = FILE_KEYS

Inputs = Mapping[str | os.PathLike[str], str] | Iterable[str | os.PathLike[str]]


def inputs_of(
    session: Session | Mapping[str, Any], session_path: str | os.PathLike[str] | None
) -> dict[Path, str]:
    """The files a session is read from: the session file and every file key it sets.

    `session` is a validated `Session` (relative paths resolved against its
    folder) or raw session data (resolved against the folder of
    `session_path`).  Returns each path with the words that name it.
    """
    inputs: dict[Path, str] = {}
    if session_path is not None:
        inputs[Path(session_path)] = "the session file"
    for key, words in INPUT_KEYS.items():
        if isinstance(session, Session):
            value = get_path(session.to_dict(), key)
            if isinstance(value, str) and value.strip():
                inputs[resolve_relative(session, value)] = f"{words} ({key})"
            continue
        value = get_path(dict(session), key)
        if isinstance(value, str) and value.strip():
            candidate = Path(value).expanduser()
            if not candidate.is_absolute() and session_path is not None:
                candidate = Path(session_path).parent / candidate
            inputs[candidate] = f"{words} ({key})"
    return inputs


def same_file(a: str | os.PathLike[str], b: str | os.PathLike[str]) -> bool:
    """Whether `a` and `b` are one existing file (symlinks and hard links followed)."""
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):  # one of them does not exist (or is no usable path)
        return False


def check_output(path: str | os.PathLike[str], inputs: Inputs, name: str) -> None:
    """Refuse `path` as an output when it is one of `inputs` (`InputError` naming `name`).

    `inputs` maps each input path to the words that name it (`inputs_of`),
    or is a plain list of paths.
    """
    items = inputs.items() if isinstance(inputs, Mapping) else ((p, "an input") for p in inputs)
    for source, words in items:
        if same_file(path, source):
            raise InputError(
                Problem(
                    name,
                    f"{path} is {words}; an output never replaces an input: "
                    "give another file name",
                )
            )


def check_outputs_in(
    folder: str | os.PathLike[str], names: Iterable[str], inputs: Inputs, name: str
) -> None:
    """`check_output` for each file `names` that would be written into `folder`."""
    for file_name in names:
        check_output(Path(folder) / file_name, inputs, name)


__all__ = [
    "INPUT_KEYS",
    "check_output",
    "check_outputs_in",
    "inputs_of",
    "same_file",
]
