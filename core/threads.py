"""BLAS threads: how many threads the linear algebra of a job may use.

Our matrices are small (100-300 states): a multi-threaded BLAS spends more on
waking and synchronising its threads than it saves, and beside parallel
worker processes it oversubscribes the cores.  Measured on the 2-core
machine of ``benchmarks/layout_search.py``: the 11-flap layout question took
64.6 s of wall time and 118 s of CPU with the default threads, 29.7 s with one
thread and the same answers.  Every job therefore runs with one BLAS thread
per process (`one_blas_thread`, applied by `core.jobs.run_job`), and work that
needs more speed uses more processes (`core.control.pool`).

threadpoolctl finds every BLAS and OpenMP runtime loaded in the process
(numpy's and scipy's OpenBLAS, MKL, ...) on Linux, macOS and Windows; the
environment variables in `BLAS_ENV` cover the libraries a child process
loads before any code of ours runs.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

#: Environment that limits BLAS/OpenMP to one thread (set in every worker process).
BLAS_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@contextlib.contextmanager
def blas_threads(count: int | None) -> Iterator[None]:
    """Limit BLAS to `count` threads inside the block.

    Every BLAS library loaded in this process is limited through
    threadpoolctl, and `BLAS_ENV`'s variables are set for the child processes
    started inside the block (a spawned worker loads its own BLAS).  ``None``
    leaves everything as it is.  The previous limits and variables are back
    after the block.
    """
    if count is None:
        yield
        return
    from threadpoolctl import threadpool_limits

    before = {name: os.environ.get(name) for name in BLAS_ENV}
    os.environ.update({name: str(count) for name in BLAS_ENV})
    try:
        with threadpool_limits(limits=count, user_api="blas"):
            yield
    finally:
        for name, value in before.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def one_blas_thread() -> contextlib.AbstractContextManager[None]:
    """`blas_threads` (1): the setting of every job (see the module docstring)."""
    return blas_threads(1)


def current_blas_threads() -> int | None:
    """The largest thread count of the BLAS libraries loaded (``None``: none found)."""
    from threadpoolctl import threadpool_info

    counts = [int(i["num_threads"]) for i in threadpool_info() if i.get("user_api") == "blas"]
    return max(counts) if counts else None


__all__ = ["BLAS_ENV", "blas_threads", "current_blas_threads", "one_blas_thread"]
