"""Fake engines for the app's job worker, importable by its child process.

Each has ``core.jobs.run_job``'s signature and is named to the app as
``"fake_jobs:NAME"`` (``FlaptuiApp.job_runner``); pytest puts this folder on
``sys.path``, and the child inherits it.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time


def hog(job, session, request=None, *, progress=None, cancel=None, partial=None):
    """Hold the interpreter, as slycot's and python-control's loops do; ignores cancel.

    ``sum(range(n))`` runs in C without releasing the GIL, so in the app's
    own process this would freeze its screen for the length of each call.
    """
    started = time.monotonic()
    step = 0
    while time.monotonic() - started < 60:
        sum(range(3_000_000))
        step += 1
        progress(step, 10_000, f"step {step}")


def chatty(job, session, request=None, *, progress=None, cancel=None, partial=None):
    """10 000 progress reports and 2 000 partial results in a burst, then an error."""
    for i in range(1, 10_001):
        progress(i, 10_000, f"step {i}")
        if i % 5 == 0:
            partial({"rows": list(range(i // 5))})
    time.sleep(0.6)  # the latest progress held back is still shown
    raise RuntimeError("chatty engine done")


def die(job, session, request=None, *, progress=None, cancel=None, partial=None):
    """The process ends without a word (a crash of the interpreter, os._exit)."""
    progress(0, 1, "about to die")
    time.sleep(0.2)
    os._exit(3)


def segfault(job, session, request=None, *, progress=None, cancel=None, partial=None):
    """A fault in native code."""
    os.kill(os.getpid(), signal.SIGSEGV)
    time.sleep(5)


def out_of_memory(job, session, request=None, *, progress=None, cancel=None, partial=None):
    raise MemoryError()


def with_grandchild(job, session, request=None, *, progress=None, cancel=None, partial=None):
    """A job with a process of its own (a study's worker): its pid in the progress text."""
    child = subprocess.Popen(["sleep", "60"])
    progress(0, 1, f"grandchild {child.pid}")
    while True:
        sum(range(3_000_000))


def describe(job, session, request=None, *, progress=None, cancel=None, partial=None):
    """How the child runs, as the error of a failed job."""
    from core.study import current_blas_threads

    own_group = os.getpgid(0) == os.getpid()
    raise RuntimeError(f"blas {current_blas_threads()}, nice {os.nice(0)}, own group {own_group}")
