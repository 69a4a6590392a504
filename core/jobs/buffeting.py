"""The buffeting job: the deck's RMS and peak response to turbulence, open loop
and with the robust controller (`core.buffeting.run_buffeting`).

Every choice the request leaves out comes from the session's ``buffeting``
block (and ``flaps``, ``control`` for the closed loop), by the one rule of
`core.jobs.request`.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from core.errors import InputError, Problem
from core.jobs.control import ControllerChoices, given_of
from core.jobs.request import option
from core.progress import Progress
from core.session import Session, with_values


@dataclass(frozen=True, kw_only=True)
class BuffetingRequest(ControllerChoices):
    """Buffeting analysis (`flaptui buffeting`).

    A ``controller`` file implies the closed loop (``buffeting.closed_loop``
    true); the file's controller replaces the design at every speed.
    """

    model: str | None = option(key="buffeting.model", doc="fe | section")
    speeds: str | None = option(key="buffeting.speeds", doc="wind speeds (m/s)")
    closed_loop: bool | None = option(key="buffeting.closed_loop", doc="also the controlled deck")
    design: str | None = option(key="buffeting.design", doc="bridge design: fe | diagonal")


def buffeting(
    session: Session,
    request: BuffetingRequest,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
):
    """Run the buffeting analysis; returns a `core.buffeting.BuffetingResult`."""
    from core.buffeting import run_buffeting

    resolved = request.resolve(session)
    given = given_of(resolved)
    if given is None:
        return run_buffeting(resolved.session, progress=progress, cancel=cancel)
    if request.closed_loop is not None and not resolved.session.buffeting.closed_loop:
        raise InputError(
            Problem(
                "controller", "a controller file is for the closed loop: leave closed_loop out"
            )
        )
    s = with_values(resolved.session, {"buffeting.closed_loop": True})
    result = run_buffeting(s, controller=given, progress=progress, cancel=cancel)
    result.notes.insert(
        0, f"controller from {given.name} ({given.feedback} feedback) instead of the design"
    )
    return result


__all__ = ["BuffetingRequest", "buffeting"]
