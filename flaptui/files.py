"""The app's own files, and the checks that keep a session's file safe.

- the last session opened (``state.json`` in the config folder, `config_folder`);
- recovery copies (``recovery/`` in the cache folder, `cache_folder`): one per session
  file, named by its stem and a hash of its full resolved path (so that
  ``/X/a_b.json`` and ``/X/a/b.json`` never share one), and one per untitled
  session of each app instance (``untitled-<id>.json``).  A copy the user
  chose to keep is renamed ``<name>.kept-<date>.json`` and never written again;
- `FileStamp`: modification time and content hash of the open file, recorded
  at open and save, so that a save over a file another program changed asks
  first;
- `target_problem`: why a path cannot take a save (a folder, not writable, an
  input of the session).

The config and cache folders are the platform's (platformdirs):
``~/.config/flaptui`` and ``~/.cache/flaptui`` on Linux,
``~/Library/Application Support/flaptui`` and ``~/Library/Caches/flaptui`` on
macOS, ``%LOCALAPPDATA%\\flaptui`` and ``%LOCALAPPDATA%\\flaptui\\Cache`` on
Windows.  An explicit ``XDG_CONFIG_HOME`` / ``XDG_CACHE_HOME`` is honoured on
every platform (``$XDG_CONFIG_HOME/flaptui``): the tests keep their files in
a temporary folder that way.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import platformdirs

from core.session import write_atomic

APP_NAME = "flaptui"


def _folder(variable: str, platform_folder: Callable[..., str]) -> Path:
    """``$variable/flaptui`` when the variable is set (non-empty), else the platform's."""
    explicit = os.environ.get(variable, "").strip()
    if explicit:
        return Path(explicit) / APP_NAME
    return Path(platform_folder(APP_NAME, appauthor=False))


def config_folder() -> Path:
    """The app's config folder (`XDG_CONFIG_HOME` first, then platformdirs')."""
    return _folder("XDG_CONFIG_HOME", platformdirs.user_config_dir)


def cache_folder() -> Path:
    """The app's cache folder (`XDG_CACHE_HOME` first, then platformdirs')."""
    return _folder("XDG_CACHE_HOME", platformdirs.user_cache_dir)


def state_file() -> Path:
    return config_folder() / "state.json"


def recovery_folder() -> Path:
    return cache_folder() / "recovery"


def last_session() -> Path | None:
    """The session the app had open last time, if it still exists."""
    try:
        path = Path(json.loads(state_file().read_text())["last_session"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return path if path.is_file() else None


def remember_session(path: Path) -> None:
    target = state_file()
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(target, json.dumps({"last_session": str(full_path(path))}) + "\n")
    except Exception:
        pass  # remembering is a convenience, never a reason to fail


def full_path(path: Path) -> Path:
    """`path` absolute, symbolic links resolved (as far as they exist)."""
    try:
        return path.resolve()
    except (OSError, RuntimeError):
        return Path(os.path.abspath(path))


def recovery_path(path: Path | None, instance: str) -> Path:
    """The recovery copy of the session file `path`, or of this instance's untitled session."""
    if path is None:
        return recovery_folder() / f"untitled-{instance}.json"
    resolved = str(full_path(path)).encode("utf-8", "surrogateescape")
    digest = hashlib.sha256(resolved).hexdigest()[:16]
    stem = re.sub(r"[^A-Za-z0-9_.-]", "_", path.stem)[:40]
    return recovery_folder() / f"{stem}-{digest}.json"


def is_recovery_copy(path: Path) -> bool:
    return full_path(path).parent == full_path(recovery_folder())


def kept_name(recovery: Path) -> Path:
    """A free name for keeping a copy of `recovery` (never used by `recovery_path`)."""
    base = f"{recovery.stem}.kept-{time.strftime('%Y%m%d-%H%M%S')}"
    candidate, n = recovery.with_name(base + ".json"), 1
    while candidate.exists():
        candidate, n = recovery.with_name(f"{base}-{n}.json"), n + 1
    return candidate


def keep_copy(recovery: Path) -> Path:
    """Rename a recovery copy to a kept name (content and time unchanged); the new path."""
    target = kept_name(recovery)
    os.rename(recovery, target)
    return target


def write_kept(recovery: Path, text: str) -> Path:
    """Write `text` under a kept name next to `recovery`; the path written."""
    target = kept_name(recovery)
    target.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(target, text)
    return target


def untitled_copies(exclude: Path) -> list[Path]:
    """Recovery copies of untitled sessions of other (earlier) app instances."""
    try:
        return sorted(p for p in recovery_folder().glob("untitled-*.json") if p != exclude)
    except OSError:
        return []


@dataclass(frozen=True)
class FileStamp:
    """What a file was when the app read or wrote it."""

    mtime_ns: int
    size: int
    digest: str

    @classmethod
    def of(cls, path: Path) -> FileStamp:
        """The stamp of `path` now (OSError if it cannot be read)."""
        with open(path, "rb") as handle:
            data = handle.read()
            info = os.fstat(handle.fileno())
        return cls(info.st_mtime_ns, info.st_size, hashlib.sha256(data).hexdigest())

    def changed(self, path: Path) -> FileStamp | None:
        """The file's stamp if its content is no longer the one stamped, else None.

        A file touched but not changed is not a change; a file that is gone
        or unreadable has no content to lose and is not one either.
        """
        try:
            now = FileStamp.of(path)
        except OSError:
            return None
        return now if now.digest != self.digest else None


def same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return full_path(a) == full_path(b)


def target_problem(path: Path, inputs: dict[str, Path]) -> str | None:
    """Why a session cannot be saved to `path` (None: it can).

    `inputs` are the other files the session reads, by what they are
    (``"the study results file"``): a session never replaces one of them.
    """
    if path.is_dir():
        return f"{path} is a folder; give a file name"
    if path.exists() and not path.is_file():
        return f"{path} is not a regular file"
    for what, other in inputs.items():
        if path.exists() and other.exists() and same_file(path, other):
            return f"{path} is {what} of this session"
    folder = full_path(path).parent
    if not folder.is_dir():
        return f"{folder}: no such folder"
    if not os.access(folder, os.W_OK | os.X_OK):
        return f"{folder}: folder not writable"
    if path.exists() and not os.access(path, os.W_OK):
        return f"{path} is read-only"
    return None
