"""The design-study job: a grid of session variants on Dask workers.

The study settings a request gives (design, design speeds, target gamma)
override every point's session; those it leaves out come from each point's
own session, so a study that varies ``control.design`` designs each point
as its session says.  Both faces pass the same request, so the CLI and the
app run the same designs.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from core.errors import InputError, Problem
from core.jobs.request import Request, option
from core.progress import Progress
from core.session import Session, Spec, validate, with_absolute_paths

#: Request fields passed to the study engine as its settings.
STUDY_SETTINGS = ("design", "speeds", "target_gamma")


@dataclass(frozen=True, kw_only=True)
class StudyRequest(Request):
    """A grid of design variants (`flaptui study`, the app's Study tab)."""

    varies: tuple[str, ...] = field(
        default=()
    )  # "KEY=V1,V2,..." or "KEY=a:b:c", checked by the grid
    design: str | None = option(key="control.design", doc="controller design")
    speeds: str | None = option(key="control.speeds", doc="design speeds")
    target_gamma: float | None = option(key="control.target_gamma", doc="robustness target")
    out_path: str | None = option(spec=Spec(kind="str"), doc="results file (JSON lines)")
    workers: int | None = option(
        spec=Spec(kind="int", ge=1, le=1024), doc="local workers (default: one per core)"
    )
    scheduler: str | None = option(spec=Spec(kind="str"), doc="Dask scheduler address")
    resume: bool | None = option(spec=Spec(kind="bool"), doc="keep the finished points")
    overwrite: bool | None = option(
        spec=Spec(kind="bool"),
        doc="start afresh over finished points (the old file is kept as a dated backup)",
    )
    envelope: bool | None = option(
        spec=Spec(kind="bool"),
        doc="each point also runs the operating envelope (speed_limit, limited_by)",
    )
    threads: bool | None = option(
        spec=Spec(kind="bool"),
        doc="local workers as threads of this process (for a host that cannot fork)",
    )


def _base(session: Session | Mapping[str, Any], request: StudyRequest) -> tuple[dict, dict]:
    """The base session as plain data, and the request's checked options.

    The base may be raw session data that only becomes valid through the
    variations (``--vary analysis.mode_count=4,6`` on a base without it):
    then each setting is checked by its own session key alone.  Valid data
    is used in its validated form, so both faces give the same study.
    """
    if isinstance(session, Mapping):
        try:
            session = validate(dict(session))
        except InputError:
            return dict(session), request.check()[1]
    # absolute file paths: a point is validated again on a worker, elsewhere
    return with_absolute_paths(session), request.resolve(session).options


def study(
    session: Session | Mapping[str, Any],
    request: StudyRequest,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
    partial: Callable[[dict[str, Any]], None] | None = None,
):
    """Run the study's grid; `session` may also be raw session data (see `_base`).

    ``partial(data)`` gets the study's ``to_dict()`` so far after each point
    (`core.study.run_study`).
    """
    from core.study import run_study

    base, o = _base(session, request)
    if not request.varies:
        raise InputError(Problem("varies", "give at least one KEY=V1,V2,... to vary"))
    if o["out_path"] is None:
        raise InputError(Problem("out_path", "the results file is required"))
    # The study settings have the names of these fields; the ones not given are
    # resolved from each point's own session by the study engine.
    settings = {k: v for k, v in request.given().items() if k in STUDY_SETTINGS}

    def study_progress(done: int, running: int, failed: int, total: int) -> None:
        if progress is not None:
            progress(done, total, f"{done}/{total} points, {running} running, {failed} failed")

    arguments = {
        "out_path": o["out_path"],
        "resume": bool(o["resume"]),
        "overwrite": bool(o["overwrite"]),
        "progress": study_progress,
        "cancel": cancel,
        "partial": partial,
    }
    if not o["threads"]:
        return run_study(
            base,
            request.varies,
            settings,
            workers=o["workers"],
            scheduler=o["scheduler"],
            **arguments,
        )
    from distributed import Client

    from core.study import local_cluster

    cluster = local_cluster(o["workers"] or 1, processes=False)
    try:
        with Client(cluster) as client:
            return run_study(base, request.varies, settings, client=client, **arguments)
    finally:
        if cancel is not None and cancel.is_set():
            # Closing the in-process cluster takes 0.3 s, a second on a loaded machine
            # (measured): a cancelled study returns what it kept at once, and its idle
            # cluster closes behind it.
            threading.Thread(target=cluster.close, name="close-study-cluster", daemon=True).start()
        else:
            cluster.close()
