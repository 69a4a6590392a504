"""What each job's stored result depends on, for the faces: the job layer's view of
`core.review.dependencies`.

The table and the fingerprint live in `core.review` (below this stage, so
that `core.review.result_record` and `result_status` use them too); here they
are re-exported next to the registry, with `job_dependencies`, which names
the keys a job's result depends on, and `undeclared_jobs`, the stored jobs the
table lacks (none: a test checks it, so a new stored job cannot be shown
current by accident).
"""

from __future__ import annotations

from core.errors import InputError, Problem
from core.jobs.registry import JOBS
from core.review import DEPENDENCIES, dependency_keys, result_fingerprint, result_is_current


def job_dependencies(job: str) -> list[str]:
    """The parameter keys the stored result of `job` depends on.

    Raises
    ------
    InputError
        `job` is not a job whose result is stored (naming ``job``).
    """
    spec = JOBS.get(job)
    if spec is None or not spec.stored:
        stored = ", ".join(name for name, j in JOBS.items() if j.stored)
        raise InputError(Problem("job", f"no stored result for {job!r} (one of {stored})"))
    return dependency_keys(job)


def undeclared_jobs() -> list[str]:
    """Stored jobs with no entry in `DEPENDENCIES` (they would depend on every key)."""
    return [name for name, job in JOBS.items() if job.stored and name not in DEPENDENCIES]


__all__ = [
    "DEPENDENCIES",
    "job_dependencies",
    "result_fingerprint",
    "result_is_current",
    "undeclared_jobs",
]
