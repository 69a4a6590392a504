"""Session files: loading with validation, overrides, atomic saving, fingerprints.

A session is one JSON file (see `docs/sessions.md`).  `load_session` accepts a
path or the name of a bundled session (``great-belt``); `apply_overrides`
applies ``dotted.key=value`` texts typed by the schema; `save_session` writes
atomically (temporary file in the same folder, fsync, rename), so a crash or a
failed run never leaves a half-written or truncated session behind.
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import stat
import sys
from collections.abc import Callable, Iterable
from importlib import resources
from pathlib import Path
from typing import Any

from core.atomic import write_atomic
from core.errors import InputError, Problem
from core.session.migration import migrate
from core.session.schema import resolve_block_type
from core.session.session import Session, add_warnings, validate
from core.session.spec import Params, Spec, show_value

BUNDLED_PACKAGE = "core.bundled_sessions"

#: Deepest nesting of objects and lists a session file may have (a session needs ~10).
MAX_DEPTH = 64


def bundled_folder() -> Path:
    """The folder of the bundled sessions.

    Installed, they are the package ``core.bundled_sessions``; when `core` is
    imported from a source checkout (tests run in the repository), that
    package does not exist and the checkout's ``sessions/`` folder is used.
    """
    try:
        return Path(str(resources.files(BUNDLED_PACKAGE)))
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[2] / "sessions"


def bundled_names() -> list[str]:
    """Names of the sessions shipped with flaptui (``great-belt``, ...)."""
    return sorted(p.stem for p in bundled_folder().glob("*.json"))


def bundled_path(name: str) -> Path:
    """Path of a bundled session file by name (with or without ``.json``)."""
    stem = name[:-5] if name.endswith(".json") else name
    return bundled_folder() / f"{stem}.json"


def resolve_session_path(ref: str | os.PathLike[str]) -> Path:
    """A path as given if it exists, else a bundled session of that name.

    Only the path is looked at (``stat``), never opened: a path that cannot
    be looked at (a folder on the way that is not readable) is an
    `InputError` naming it.
    """
    path = Path(ref)
    text = str(ref)
    try:
        os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        pass
    except OSError as exc:
        raise InputError(f"{text}: cannot be read ({exc.strerror or exc})") from None
    except ValueError as exc:  # a NUL in the path
        raise InputError(f"{show_value(text)}: not a usable path ({exc})") from None
    else:
        return path
    if text and os.sep not in text and "/" not in text:
        candidate = bundled_path(text)
        if candidate.is_file():
            return candidate
    known = ", ".join(bundled_names())
    raise InputError(f"{text}: no such file, and not a bundled session (bundled: {known})")


#: What a path that is not a regular file is, for messages.
_FILE_KINDS = (
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _file_kind(mode: int) -> str:
    return next((words for test, words in _FILE_KINDS if test(mode)), "not a file")


def _read_regular(path: Path) -> bytes:
    """The bytes of a regular file; anything else is refused without blocking.

    The file is opened non-blocking and checked with ``fstat`` on the open
    descriptor, so a FIFO (which would block until a writer comes) or a
    device is refused, even one swapped in after a first look.
    """
    try:
        info = os.stat(path)
        if stat.S_ISDIR(info.st_mode):
            raise InputError(f"{path}: is a directory, not a session file")
        if not stat.S_ISREG(info.st_mode):
            raise InputError(
                f"{path}: not a regular file ({_file_kind(info.st_mode)}); "
                "a session is a JSON file"
            )
        flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
        fd = os.open(path, flags)
    except OSError as exc:
        raise InputError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise InputError(f"{path}: not a regular file; a session is a JSON file")
        with os.fdopen(fd, "rb") as handle:
            fd = -1
            return handle.read()
    except OSError as exc:
        raise InputError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    finally:
        if fd >= 0:
            os.close(fd)


def read_session_data(ref: str | os.PathLike[str]) -> tuple[dict[str, Any], Path]:
    """Read the raw JSON of a session; errors name the file and the cause.

    Refused with an `InputError`: a path that is not a regular file (a
    folder, a FIFO, a device), text that is not UTF-8 or not JSON, a number
    of more digits than Python converts, nesting deeper than `MAX_DEPTH`,
    and JSON that is not an object.
    """
    path = resolve_session_path(ref)
    raw = _read_regular(path)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file (UTF-8 expected)") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(
            f"{path}: invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from None
    except RecursionError:
        raise InputError(
            f"{path}: invalid session: nested deeper than {MAX_DEPTH} levels"
        ) from None
    except ValueError:  # an integer longer than Python converts
        raise InputError(
            f"{path}: invalid JSON: a number of more than {sys.get_int_max_str_digits()} digits"
        ) from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: a session must be a JSON object")
    if nesting_depth(data) > MAX_DEPTH:
        raise InputError(f"{path}: invalid session: nested deeper than {MAX_DEPTH} levels")
    return data, path


def nesting_depth(value: Any) -> int:
    """How deeply objects and lists nest in `value` (a scalar is 0), without recursion."""
    deepest = 0
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if not isinstance(item, dict | list):
            continue
        deepest = max(deepest, depth)
        if depth > MAX_DEPTH:  # deep enough to refuse: no need to walk the rest
            return depth
        children = item.values() if isinstance(item, dict) else item
        stack.extend((child, depth + 1) for child in children)
    return deepest


def load_session(
    ref: str | os.PathLike[str], overrides: Iterable[str] = ()
) -> tuple[Session, Path]:
    """Load, override and validate a session.

    Parameters
    ----------
    ref
        A path, or the name of a bundled session.
    overrides
        Texts ``dotted.key=value``, applied in order before validation.

    Returns
    -------
    (session, path)
        The validated session and the file it came from.

    Raises
    ------
    InputError
        Every problem found, each naming its key path.
    """
    data, path = read_session_data(ref)
    # Migrated before the overrides: an override is of the current format (a speeds
    # list typed on the command line is a list of speeds, whatever the file's version).
    data, moved = migrate(data)
    data = apply_overrides(data, overrides)
    session = validate(data)
    add_warnings(session, moved)
    set_origin(session, path.parent)
    return session, path


def set_origin(session: Session, folder: Path) -> None:
    """Remember the folder a session came from (not a parameter: not saved).

    Relative paths inside the session (``aero.derivatives_table``) are
    resolved against it, so a session and its tables move together.
    """
    object.__setattr__(session, "_origin", Path(folder))


def keep_origin(source: Session, copy: Session) -> Session:
    """`copy` (made from `source`) with the folder `source` resolves relative paths in."""
    origin = getattr(source, "_origin", None)
    if origin is not None:
        set_origin(copy, origin)
    return copy


def resolve_relative(session: Session, path: str) -> Path:
    """A path from the session, relative to the session's folder if it has one."""
    candidate = Path(path).expanduser()
    origin = getattr(session, "_origin", None)
    if not candidate.is_absolute() and origin is not None:
        return origin / candidate
    return candidate


def type_text(key: str, text: str) -> Any:
    """Text given for session key ``key`` (a flag, ``--set``, a form) as its JSON-like value.

    The key's kind decides the type (``"-1"`` becomes ``-1.0``, ``"none"``
    null for a nullable key, ``"0:100:1"`` a speed range); the value is
    checked afterwards, by the key's own rules.
    """
    target = resolve_block_type(key)
    if target is None:
        raise InputError(Problem(key, "unknown key (see `flaptui schema`)"))
    if isinstance(target, Spec):
        return target.parse_text(text)
    if isinstance(target, type) and issubclass(target, Params):
        coerced = target.coerce(text.strip())
        if isinstance(coerced, str) and target.list_spec() is not None and not _is_json(coerced):
            return coerced  # not a speeds text: the block's check names its forms
        if isinstance(coerced, str):
            try:
                coerced = json.loads(coerced)
            except (ValueError, RecursionError):
                form = target.shorthand or "an object (JSON)"
                raise InputError(
                    Problem(key, f"expects {form}, got {show_value(text.strip())}")
                ) from None
        if nesting_depth(coerced) > MAX_DEPTH:
            raise InputError(Problem(key, f"nested deeper than {MAX_DEPTH} levels"))
        return coerced
    raise InputError(Problem(key, "cannot be set from the command line"))


def _is_json(text: str) -> bool:
    """Whether `text` opens a JSON list or object (``[60, 65]``, ``{"start": 40}``)."""
    return text.startswith(("[", "{"))


def parse_override(text: str) -> tuple[str, Any]:
    """Split ``key=value`` and type the value by the schema of ``key`` (`type_text`)."""
    if "=" not in text:
        raise InputError(Problem(text, "override must look like dotted.key=value"))
    key, _, value = text.partition("=")
    key = key.strip()
    return key, type_text(key, value)


def apply_overrides(data: dict[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    """A copy of `data` with each ``dotted.key=value`` override applied.

    Overrides are values of the current format: data of an earlier version is
    migrated first (`migrate`; `load_session` keeps what it says), so that a
    value means what it means today.
    """
    overrides = list(overrides)
    if overrides:
        data, _ = migrate(data)
    out = copy.deepcopy(data)
    for text in overrides:
        key, value = parse_override(text)
        set_path(out, key, value)
    return out


def set_path(data: dict[str, Any], key: str, value: Any) -> None:
    """Set a dotted key in nested dictionaries, creating missing blocks."""
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        child = node.get(part)
        if not isinstance(child, dict):
            child = {}
            node[part] = child
        node = child
    node[parts[-1]] = value


def get_path(data: dict[str, Any], key: str, default: Any = None) -> Any:
    node: Any = data
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return default
        node = node[part]
    return node


def fingerprint(session: Session) -> str:
    """Short hash of the parameters (not the name or results) of a session."""
    canonical = json.dumps(session.params_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


def session_json(session: Session) -> str:
    return json.dumps(session.to_dict(), indent=2, allow_nan=False) + "\n"


#: Session keys that name a file the session reads (relative to its folder when not
#: absolute), and the words that name that file.
FILE_KEYS = {
    "aero.derivatives_table": "the flutter-derivative table of the session",
    "bridge.modal_file": "the modal file of the session",
}


def _map_file_paths(
    data: dict[str, Any], origin: str | os.PathLike[str], convert: Callable[[Path], str]
) -> dict[str, Any]:
    """`data` (a copy when changed) with each relative `FILE_KEYS` path replaced by
    ``convert(its absolute path)``, the path resolved from the folder `origin`."""
    out = data
    for key in FILE_KEYS:
        value = get_path(data, key)
        if not isinstance(value, str) or not value.strip() or Path(value).is_absolute():
            continue
        if out is data:
            out = copy.deepcopy(data)
        set_path(out, key, convert((Path(origin) / Path(value).expanduser()).resolve()))
    return out


def rebased(data: dict[str, Any], origin: Path, folder: Path) -> dict[str, Any]:
    """`data` with each relative `FILE_KEYS` path re-pointed from `origin` to `folder`.

    A session saved into another folder still reads its table and modal
    file: the path becomes relative to the new folder (absolute when no
    relative path leads there, e.g. another drive).
    """

    def relative(target: Path) -> str:
        try:
            return Path(os.path.relpath(target, folder.resolve())).as_posix()
        except ValueError:
            return str(target)

    return _map_file_paths(data, origin, relative)


def with_absolute_paths(session: Session) -> dict[str, Any]:
    """The session as plain data, its relative `FILE_KEYS` resolved against its folder.

    For data that leaves the session's folder: a study's points, validated
    again on a Dask worker that runs elsewhere, still find the modal file.
    """
    origin = getattr(session, "_origin", None)
    data = session.to_dict()
    return data if origin is None else absolute_file_paths(data, origin)


def absolute_file_paths(data: dict[str, Any], folder: str | os.PathLike[str]) -> dict[str, Any]:
    """Raw session `data` with its relative `FILE_KEYS` made absolute from `folder`."""
    return _map_file_paths(data, folder, str)


def save_session(
    session: Session, path: str | os.PathLike[str], *, origin: Path | None = None
) -> Path:
    """Write a session atomically: the old file stays intact until the new one is complete.

    Relative file paths in it (`FILE_KEYS`) are re-pointed to the new file's
    folder from `origin`, default the folder the session was read from
    (`set_origin`), so that saving elsewhere keeps them readable.
    """
    origin = origin if origin is not None else getattr(session, "_origin", None)
    if origin is None:
        return write_atomic(path, session_json(session))
    data = rebased(session.to_dict(), Path(origin), Path(path).parent)
    return write_atomic(path, json.dumps(data, indent=2, allow_nan=False) + "\n")
