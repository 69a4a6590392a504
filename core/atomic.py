"""Atomic file writes: a file is either its old content or its new content, never half.

Every file flaptui writes (sessions, plants, controllers, reports, CSV) goes
through `write_atomic_with`: the data go to a temporary file in the target's
folder, are flushed to disk and renamed over the target. On top of that:

* the target keeps its permission bits (and, where allowed, its owner); a new
  file gets the mode a plain ``open(path, "w")`` gives (``0o666`` less the
  umask);
* a symlink (also a chain of them, relative or absolute) is written through:
  its final target is replaced atomically and the link stays a link;
* a target that is not a regular file (directory, FIFO, device node, socket)
  is refused with an `InputError` before anything is opened, so a FIFO never
  blocks the writer;
* temporary files are named ``.NAME.<pid>.<8 hex>.tmp``; before writing NAME,
  those left by a process that no longer exists (a crash, ``kill -9``) are
  removed; nothing else is touched;
* a refusal of the operating system (disk full, quota, read-only folder, file
  or file system) removes the temporary file, leaves the old file as it was
  and raises `WriteFailed`, whose one-line message names the path and the
  cause.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import stat
from collections.abc import Callable
from pathlib import Path
from typing import Any

from core.errors import InputError, Problem, WriteFailed

# What follows ".NAME." in a temporary file of ours: "<pid>.<8 hex>.tmp".
_TEMP_TAIL = re.compile(r"(?P<pid>[1-9][0-9]*)\.[0-9a-f]{8}\.tmp")

_KINDS = (
    (stat.S_ISFIFO, "FIFO"),
    (stat.S_ISCHR, "character device"),
    (stat.S_ISBLK, "block device"),
    (stat.S_ISSOCK, "socket"),
)


def write_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write `text` (UTF-8) to `path` via a temporary file, fsync and rename."""
    return write_atomic_with(path, lambda handle: handle.write(text.encode("utf-8")))


def write_atomic_with(path: str | os.PathLike[str], write: Callable[[Any], Any]) -> Path:
    """Atomically replace `path` with what `write(binary_handle)` writes; return `Path(path)`.

    The data go to a temporary file next to the final target (through
    symlinks), are flushed to disk (fsync) and renamed over it; the folder is
    fsynced too. An invalid target raises `InputError`; an OS failure raises
    `WriteFailed`; an error raised by `write` itself propagates. In every
    failure the temporary file is removed and the old file is left as it was.
    """
    shown = os.fspath(path)
    real, old = _target(path)
    existed = old is not None
    if existed and not os.access(real, os.W_OK):
        # What a plain open(path, "w") refuses, the rename must not bypass.
        raise WriteFailed(shown, _refusal(real), existed)
    folder = real.parent
    _remove_stale_temps(folder, real.name)
    try:
        fd, tmp = _create_temp(folder, real.name, old)
    except OSError as exc:
        raise WriteFailed(shown, _cause(exc), existed) from exc
    try:
        try:
            with os.fdopen(fd, "wb") as handle:
                write(handle)
                handle.flush()
                os.fsync(handle.fileno())
            os.replace(tmp, real)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
    except WriteFailed:
        raise
    except OSError as exc:
        raise WriteFailed(shown, _cause(exc), existed) from exc
    _fsync_folder(folder)
    return Path(path)


def _target(path: str | os.PathLike[str]) -> tuple[Path, os.stat_result | None]:
    """The regular file to replace (symlinks followed) and its status, None if new."""
    shown = os.fspath(path)
    real = Path(os.path.realpath(path))
    try:
        old = os.stat(real)
    except FileNotFoundError:
        old = None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InputError(Problem(shown, "is a symlink loop")) from None
        raise WriteFailed(shown, _cause(exc)) from exc
    if old is not None:
        if stat.S_ISDIR(old.st_mode):
            raise InputError(Problem(shown, "is a directory"))
        if not stat.S_ISREG(old.st_mode):
            kind = next((name for test, name in _KINDS if test(old.st_mode)), "unknown kind")
            raise InputError(Problem(shown, f"is not a regular file ({kind})"))
    if not real.parent.is_dir():
        typed = Path(path).parent
        missing = typed if not typed.is_dir() else real.parent
        raise InputError(Problem(str(missing), "no such folder"))
    return real, old


def _create_temp(folder: Path, name: str, old: os.stat_result | None) -> tuple[int, Path]:
    """Create ``.NAME.<pid>.<hex>.tmp`` in `folder` with the mode the target will have."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    for _ in range(100):
        tmp = folder / f".{name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
        try:
            # A new file: 0o666 less the umask, applied by the kernel as for open().
            fd = os.open(tmp, flags, 0o600 if old is not None else 0o666)
        except FileExistsError:
            continue
        if old is None:
            return fd, tmp
        try:
            if (old.st_uid, old.st_gid) != (os.geteuid(), os.getegid()):
                with contextlib.suppress(OSError):  # allowed for root only, mostly
                    os.fchown(fd, old.st_uid, old.st_gid)
            os.fchmod(fd, stat.S_IMODE(old.st_mode))
        except BaseException:
            os.close(fd)
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
        return fd, tmp
    raise FileExistsError(errno.EEXIST, "no free temporary file name", str(folder))


def _remove_stale_temps(folder: Path, name: str) -> None:
    """Remove ``.NAME.<pid>.<hex>.tmp`` files whose process no longer exists."""
    if os.name != "posix":  # os.kill(pid, 0) only probes on POSIX
        return
    prefix = f".{name}."
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return
    for entry in entries:
        if not entry.name.startswith(prefix):
            continue
        match = _TEMP_TAIL.fullmatch(entry.name[len(prefix) :])
        if match is None or not _is_dead(int(match["pid"])):
            continue
        with contextlib.suppress(OSError):
            if entry.is_file(follow_symlinks=False):
                os.unlink(entry.path)


def _is_dead(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except (OSError, OverflowError):  # another user's process, or not a pid at all
        return False
    return False


def _fsync_folder(folder: Path) -> None:
    """Make the rename durable; a folder that cannot be opened or synced is left as is."""
    try:
        dir_fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dir_fd)
    except OSError:
        pass
    finally:
        os.close(dir_fd)


def _refusal(real: Path) -> str:
    """Why the existing file may not be written: a read-only file system or file."""
    with contextlib.suppress(OSError, AttributeError):
        if os.statvfs(real).f_flag & os.ST_RDONLY:
            return os.strerror(errno.EROFS)
    return f"{os.strerror(errno.EACCES)}: the file is read-only"


def _cause(exc: OSError) -> str:
    """The operating system's reason, on one line."""
    text = exc.strerror or str(exc) or type(exc).__name__
    return " ".join(str(text).split())
