"""The registry of jobs: every user action, once, for the CLI and the app.

A `Job` names an action, its request type and its runner; the CLI commands
and the app's jobs (keys, palette entries, progress titles) are built from
`JOBS`, and `run_job` is the one way either face runs an action.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from core.errors import InputError, Problem
from core.jobs import analyses, assessment, buffeting, control, operation, report, study
from core.jobs.request import Request
from core.progress import Progress
from core.session import Session
from core.threads import one_blas_thread


@dataclass(frozen=True)
class Job:
    """One user action.

    ``name`` is also the key of its stored result in a session,
    ``command`` the CLI command, ``title`` the words the faces show
    ("running the robust design...").
    """

    name: str
    command: str
    title: str
    summary: str
    request: type[Request]
    runner: Callable[..., Any]
    stored: bool = True  # the app keeps the result in the session
    verb: str = "Run"
    partial: bool = False  # the runner takes ``partial`` (results as they arrive)

    @property
    def label(self) -> str:
        """The action in words, as a menu shows it ("Run stability analysis")."""
        return f"{self.verb} {self.title}"


JOBS: dict[str, Job] = {
    job.name: job
    for job in (
        Job(
            "modes",
            "modes",
            "modal analysis",
            "Natural modes of the bridge",
            analyses.ModesRequest,
            analyses.modes,
        ),
        Job(
            "stability",
            "stability",
            "stability analysis",
            "Flutter and divergence",
            analyses.StabilityRequest,
            analyses.stability,
        ),
        Job(
            "plant",
            "plant",
            "control plant",
            "Flap plant at control.plant_speed",
            analyses.PlantRequest,
            analyses.plant,
            verb="Build",
        ),
        Job(
            "robust",
            "robust",
            "robust design",
            "Glover-McFarlane over control.speeds",
            control.RobustRequest,
            control.robust,
        ),
        Job(
            "controller",
            "controller",
            "controller map",
            "Controller at control.plant_speed",
            control.ControllerRequest,
            control.controller,
        ),
        Job(
            "layout",
            "layout",
            "flap-layout study",
            "Gamma for control.layout_counts",
            control.LayoutRequest,
            control.layout,
            partial=True,
        ),
        Job(
            "simulation",
            "simulate",
            "time simulation",
            "Open and closed loop",
            control.SimulationRequest,
            control.simulation,
        ),
        Job(
            "margins",
            "margins",
            "margin analysis",
            "Delay and disk margins over control.speeds",
            assessment.MarginsRequest,
            assessment.margins,
        ),
        Job(
            "faults",
            "faults",
            "failure analysis",
            "Flap and sensor failures at control.plant_speed",
            assessment.FaultsRequest,
            assessment.faults,
        ),
        Job(
            "buffeting",
            "buffeting",
            "buffeting analysis",
            "RMS response to turbulence",
            buffeting.BuffetingRequest,
            buffeting.buffeting,
        ),
        Job(
            "schedule",
            "schedule",
            "controller schedule",
            "One controller for every wind speed, checked at frozen speeds",
            operation.ScheduleRequest,
            operation.schedule,
        ),
        Job(
            "storm",
            "storm",
            "storm simulation",
            "A storm's ramp of the mean wind, open and scheduled closed loop",
            operation.StormRequest,
            operation.storm,
        ),
        Job(
            "envelope",
            "envelope",
            "operating envelope",
            "The wind speed up to which the design is safe, and what limits it",
            operation.EnvelopeRequest,
            operation.envelope,
        ),
        Job(
            "study",
            "study",
            "design study",
            "A grid of designs on Dask workers",
            study.StudyRequest,
            study.study,
            partial=True,
        ),
        Job(
            "report",
            "report",
            "design review",
            "Results for the review document",
            report.ReportRequest,
            report.report,
            stored=False,
        ),
    )
}


def run_job(
    name: str,
    session: Session,
    request: Request | None = None,
    *,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
    partial: Callable[[dict[str, Any]], None] | None = None,
) -> Any:
    """Run job `name` on a validated `session`; the result has ``to_dict()``.

    (The study job also takes raw session data: `core.jobs.study`.)

    `request` defaults to the job's empty request (everything from the
    session).  ``progress(done, total, text)``: ``total`` is the whole job's
    (the same in every call), ``done`` never decreases and reaches ``total``
    only in the last call.  ``cancel``: a `threading.Event`; once set, the job
    raises `Cancelled` within about a second (the study returns what is done,
    ``cancelled`` true).  ``partial(data)``: the jobs with ``Job.partial``
    (``layout``: after each flap count; ``study``: after each point) call it
    with a dict of the shape of the final ``to_dict()`` holding the rows done
    so far and ``pending``, those still to come; the others ignore it.
    Raises `InputError` (naming session keys or request fields),
    `NumericalError` or `Cancelled`.
    """
    job = JOBS.get(name)
    if job is None:
        raise InputError(Problem("job", f"unknown job {name!r} (one of {', '.join(JOBS)})"))
    request = job.request() if request is None else request
    if not isinstance(request, job.request):
        raise InputError(
            Problem(
                "request",
                f"job {name!r} takes a {job.request.__name__}, got {type(request).__name__}",
            )
        )
    # One BLAS thread: faster at our sizes for every job (core.threads), and
    # the parallel designs of a layout run in processes instead.
    with one_blas_thread():
        if job.partial:
            return job.runner(session, request, progress=progress, cancel=cancel, partial=partial)
        return job.runner(session, request, progress=progress, cancel=cancel)
