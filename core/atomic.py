"""Atomic file writes: a file is either its old content or its new content, never half.

Every file flaptui writes (sessions, plants, controllers, reports, CSV) goes
through `write_atomic_with`: the data go to a temporary file in the same
folder, are flushed to disk and renamed over the target.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from core.errors import InputError


def write_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write `text` (UTF-8) to `path` via a temporary file, fsync and rename."""
    return write_atomic_with(path, lambda handle: handle.write(text.encode("utf-8")))


def write_atomic_with(path: str | os.PathLike[str], write: Callable[[Any], Any]) -> Path:
    """Atomically replace `path` with what `write(binary_handle)` writes.

    The data go to a temporary file in the same folder, are flushed to disk
    (fsync) and renamed over the target; on any error the temporary file is
    removed and the old file is left as it was.
    """
    target = Path(path)
    if target.is_dir():
        raise InputError(f"{target}: is a directory")
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"{folder}: no such folder")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    try:
        dir_fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return target
    try:
        os.fsync(dir_fd)
    except OSError:
        pass
    finally:
        os.close(dir_fd)
    return target
