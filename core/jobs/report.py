"""The review job: the results a design-review document needs, computed when asked.

`flaptui report --compute` runs the results that are missing or out of date
(the modal, stability and buffeting analyses, through their own jobs, each
with the session's own choices) and stores each with its provenance record;
rendering the document is the face's work.
"""

from __future__ import annotations

import dataclasses
import threading
from dataclasses import dataclass
from typing import Any

from core.jobs.analyses import ModesRequest, StabilityRequest, modes, stability
from core.jobs.buffeting import BuffetingRequest, buffeting
from core.jobs.request import Request, option
from core.progress import Progress
from core.result import Result
from core.review import result_status
from core.review.records import ResultStatus
from core.session import Session, Spec, keep_origin

#: The results ``--compute`` fills in, in report order, with their runners.
_RUNNERS = {
    "modes": (modes, ModesRequest),
    "stability": (stability, StabilityRequest),
    "buffeting": (buffeting, BuffetingRequest),
}


@dataclass(frozen=True, kw_only=True)
class ReportRequest(Request):
    """What the review document should hold."""

    compute: bool | None = option(
        spec=Spec(kind="bool"), doc="run the missing or out-of-date results first"
    )


@dataclass(frozen=True)
class ReportResult(Result):
    """The session with the results the report shows, and which were computed now."""

    session: Session
    computed: list[str]

    def to_dict(self) -> dict[str, Any]:
        return {"computed": self.computed, "results": dict(self.session.results)}


def report_status(session: Session) -> list[ResultStatus]:
    """Each stored result the report shows, with its provenance and whether it is current
    (`core.review.result_status`, buffeting included)."""
    return result_status(session)


def missing_for_report(session: Session) -> list[str]:
    """The results ``--compute`` would run: those of `_RUNNERS` absent or out of date."""
    current = {s.kind for s in report_status(session) if s.current}
    return [kind for kind in _RUNNERS if kind not in current]


def report(
    session: Session,
    request: ReportRequest,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> ReportResult:
    from core.review import result_record

    resolved = request.resolve(session)
    s = resolved.session
    if not resolved.options["compute"]:
        return ReportResult(session=s, computed=[])
    results = dict(s.results)
    computed = []
    for kind in missing_for_report(s):
        run, make = _RUNNERS[kind]
        outcome = run(s, make(), progress=progress, cancel=cancel)
        results[kind] = result_record(s, kind, outcome.to_dict())
        computed.append(kind)
    updated = keep_origin(s, dataclasses.replace(s, results=results))
    return ReportResult(session=updated, computed=computed)


__all__ = ["ReportRequest", "ReportResult", "missing_for_report", "report", "report_status"]
