"""The job layer: every user action as one function of a session and a typed request.

Both faces go through here: a CLI command and the app's job build the same
request, call `run_job` and show the result's ``to_dict()``, so they cannot
disagree.  A request (`core.jobs.request`) resolves every default once,
from the session, and checks each value with the session key it overrides.

=============  ===========================  ===================================
job            request                      runner (module)
=============  ===========================  ===================================
modes          `ModesRequest`               `core.jobs.analyses.modes`
stability      `StabilityRequest`           `core.jobs.analyses.stability`
plant          `PlantRequest`               `core.jobs.analyses.plant`
robust         `RobustRequest`              `core.jobs.control.robust`
controller     `ControllerRequest`          `core.jobs.control.controller`
layout         `LayoutRequest`              `core.jobs.control.layout`
simulation     `SimulationRequest`          `core.jobs.control.simulation`
margins        `MarginsRequest`             `core.jobs.assessment.margins`
faults         `FaultsRequest`              `core.jobs.assessment.faults`
buffeting      `BuffetingRequest`           `core.jobs.buffeting.buffeting`
schedule       `ScheduleRequest`            `core.jobs.operation.schedule`
storm          `StormRequest`               `core.jobs.operation.storm`
envelope       `EnvelopeRequest`            `core.jobs.operation.envelope`
study          `StudyRequest`               `core.jobs.study.study`
report         `ReportRequest`              `core.jobs.report.report`
=============  ===========================  ===================================

Each stored result's record holds the fingerprint of the parameters that
job depends on (`core.jobs.dependencies`: `result_fingerprint`,
`result_is_current`), so only a change of one of them marks it out of date.

Importing this package loads no control code: the runners import the
stages they need when they run.
"""

from core.jobs.analyses import ModesRequest, PlantRequest, StabilityRequest, modal_file_schema
from core.jobs.assessment import FaultsRequest, MarginsRequest
from core.jobs.buffeting import BuffetingRequest
from core.jobs.control import (
    ControllerRequest,
    LayoutRequest,
    RobustRequest,
    SimulationRequest,
    robust_export_names,
)
from core.jobs.dependencies import (
    DEPENDENCIES,
    job_dependencies,
    result_fingerprint,
    result_is_current,
    undeclared_jobs,
)
from core.jobs.modal_import import import_modes
from core.jobs.operation import EnvelopeRequest, ScheduleRequest, StormRequest
from core.jobs.registry import JOBS, Job, run_job
from core.jobs.report import ReportRequest
from core.jobs.request import Request, Resolved, option
from core.jobs.study import StudyRequest

__all__ = [
    "DEPENDENCIES",
    "JOBS",
    "BuffetingRequest",
    "ControllerRequest",
    "EnvelopeRequest",
    "FaultsRequest",
    "Job",
    "LayoutRequest",
    "MarginsRequest",
    "ModesRequest",
    "PlantRequest",
    "ReportRequest",
    "Request",
    "Resolved",
    "RobustRequest",
    "ScheduleRequest",
    "SimulationRequest",
    "StabilityRequest",
    "StormRequest",
    "StudyRequest",
    "import_modes",
    "job_dependencies",
    "modal_file_schema",
    "option",
    "result_fingerprint",
    "result_is_current",
    "robust_export_names",
    "run_job",
    "undeclared_jobs",
]
