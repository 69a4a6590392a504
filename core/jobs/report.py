"""The review job: the results a design-review document needs, computed when asked.

`flaptui report --compute` runs the results that are missing or out of date
(the modal and stability analyses, through their own jobs) and stores each
with its provenance record; rendering the document is the face's work.
"""

from __future__ import annotations

import dataclasses
import threading
from dataclasses import dataclass
from typing import Any

from core.jobs.analyses import ModesRequest, StabilityRequest, modes, stability
from core.jobs.request import Request, option
from core.progress import Progress
from core.session import Session, Spec, keep_origin

_RUNNERS = {"modes": (modes, ModesRequest), "stability": (stability, StabilityRequest)}


@dataclass(frozen=True, kw_only=True)
class ReportRequest(Request):
    """What the review document should hold."""

    compute: bool | None = option(
        spec=Spec(kind="bool"), doc="run the missing or out-of-date results first"
    )


@dataclass(frozen=True)
class ReportResult:
    """The session with the results the report shows, and which were computed now."""

    session: Session
    computed: list[str]

    def to_dict(self) -> dict[str, Any]:
        return {"computed": self.computed, "results": dict(self.session.results)}


def report(
    session: Session,
    request: ReportRequest,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> ReportResult:
    from core.review import missing_results, result_record

    resolved = request.resolve(session)
    s = resolved.session
    if not resolved.options["compute"]:
        return ReportResult(session=s, computed=[])
    results = dict(s.results)
    computed = []
    for kind in missing_results(s):
        run, make = _RUNNERS[kind]
        outcome = run(s, make(), progress=progress, cancel=cancel)
        results[kind] = result_record(s, kind, outcome.to_dict())
        computed.append(kind)
    updated = keep_origin(s, dataclasses.replace(s, results=results))
    return ReportResult(session=updated, computed=computed)
