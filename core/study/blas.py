"""BLAS thread control: one BLAS thread per study point.

Every matrix of a point is small, so a multi-threaded BLAS only makes
parallel workers fight over the cores (`docs/studies.md`, "BLAS threads").
`blas_threads` sets the usual environment variables and, through ``ctypes``,
the thread count of every OpenBLAS already loaded in the process (numpy's and
scipy's); `current_blas_threads` reads it back.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
from collections.abc import Iterator
from typing import Any

#: Environment that limits BLAS/OpenMP to one thread (set in every local worker).
BLAS_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@functools.lru_cache(maxsize=16)
def _openblas_library(path: str) -> tuple[Any, Any] | None:
    """``(get, set)`` thread functions of one OpenBLAS shared library, if it has them."""
    try:
        lib = ctypes.CDLL(path)
    except OSError:
        return None
    for prefix in ("scipy_openblas", "openblas"):
        for suffix in ("64_", ""):
            get = getattr(lib, f"{prefix}_get_num_threads{suffix}", None)
            put = getattr(lib, f"{prefix}_set_num_threads{suffix}", None)
            if get is not None and put is not None:
                get.restype = ctypes.c_int
                put.argtypes = [ctypes.c_int]
                return get, put
    return None


def _openblas_controls() -> list[tuple[Any, Any]]:
    """``(get, set)`` of every OpenBLAS loaded in this process now (Linux: /proc/self/maps)."""
    try:
        with open("/proc/self/maps", encoding="utf-8") as maps:
            paths = {line.split()[-1] for line in maps if "openblas" in line.lower()}
    except OSError:
        return []
    found = []
    for path in sorted(paths):
        if os.path.basename(path).startswith("lib"):
            control = _openblas_library(path)
            if control is not None:
                found.append(control)
    return found


def current_blas_threads() -> int | None:
    """The largest thread count of the OpenBLAS libraries loaded (``None``: none found)."""
    counts = []
    for get, _ in _openblas_controls():
        with contextlib.suppress(Exception):
            counts.append(int(get()))
    return max(counts, default=None)


@contextlib.contextmanager
def blas_threads(count: int = 1) -> Iterator[None]:
    """Limit BLAS to ``count`` threads for the block.

    Sets `BLAS_ENV`'s variables (read by a BLAS loaded later in this process
    and by child processes) and, through ``ctypes``, the thread count of every
    OpenBLAS already loaded (numpy's and scipy's), restored on exit.  Best
    effort: MKL or a library without these entry points keeps its own
    setting, so start workers with ``OPENBLAS_NUM_THREADS=1`` etc. anyway
    (``docs/studies.md``).  See `current_blas_threads`.
    """
    for name in BLAS_ENV:
        os.environ[name] = str(count)
    controls = _openblas_controls()
    before: list[int | None] = []
    for get, put in controls:
        try:
            before.append(get())
            put(count)
        except Exception:  # pragma: no cover - foreign library
            before.append(None)
    try:
        yield
    finally:
        for (_, put), previous in zip(controls, before, strict=True):
            if previous is not None and previous != count:
                with contextlib.suppress(Exception):
                    put(previous)
