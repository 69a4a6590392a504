"""The whole-storm jobs: one scheduled controller, the storm it runs through, and the
operating envelope a design review signs off.

* ``schedule``: the scheduled controller of the session with its frozen-speed
  checks, beside the controller designed at each check speed
  (`core.control.schedule.design_schedule`);
* ``storm``: the time simulation of a storm whose mean wind ramps up, open loop
  and with the scheduled (or one fixed) controller through the actuator
  (`core.simulation.storm.run_storm`);
* ``envelope``: every criterion along the mean wind speed against the limits of
  the ``envelope`` block, the speed up to which the design is safe and what
  limits it (`core.envelope.run_envelope`).

All three design on the bridge (``"fe"``): the observer form of its central
controller is the one whose gains can be interpolated
(``docs/method-schedule.md``).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

from core.jobs.control import DesignChoices, flap_arguments, resolution_option, workers_option
from core.jobs.request import option
from core.progress import Progress
from core.session import Session, Spec


def schedule_arguments(s: Session, request: DesignChoices) -> dict[str, Any]:
    """The schedule's design arguments: the gamma factor, and the flaps the request gave."""
    return {"gamma_factor": s.control.gamma_factor, **flap_arguments(s, request)}


@dataclass(frozen=True, kw_only=True)
class ScheduleRequest(DesignChoices):
    """The scheduled controller and its frozen-speed checks (`flaptui schedule`)."""

    design: str | None = option(spec=Spec(kind="choice", choices=("fe",)), doc="fe only")
    speeds: str | None = option(key="control.schedule.speeds", doc="design speeds (m/s)")
    pointwise: bool | None = option(
        spec=Spec(kind="bool"), doc="compare with the design at each check speed (default on)"
    )
    workers: int | None = workers_option()


@dataclass(frozen=True, kw_only=True)
class StormRequest(DesignChoices):
    """A storm's time simulation with the scheduled controller (`flaptui simulate --storm`)."""

    start_speed: float | None = option(key="storm.start_speed", doc="mean wind at the start")
    end_speed: float | None = option(key="storm.end_speed", doc="mean wind at the ramp's end")
    ramp_s: float | None = option(key="storm.ramp_s", doc="ramp duration (s)")
    duration: float | None = option(key="storm.duration_s", doc="simulated time (s)")
    scheduled: bool | None = option(key="storm.scheduled", doc="the scheduled controller")
    turbulence: bool | None = option(key="simulation.turbulence", doc="turbulent wind")
    seed: int | None = option(key="simulation.seed", doc="seed of the wind field")
    time_step: float | None = option(key="simulation.time_step", doc="output step (s)")


@dataclass(frozen=True, kw_only=True)
class EnvelopeRequest(DesignChoices):
    """The operating envelope of the scheduled design (`flaptui envelope`)."""

    design: str | None = option(spec=Spec(kind="choice", choices=("fe",)), doc="fe only")
    speeds: str | None = option(key="envelope.speeds", doc="mean wind speeds (m/s)")
    resolution: float | None = resolution_option()
    full_grid: bool | None = option(
        spec=Spec(kind="bool"),
        doc="assess every speed of the grid and nothing between (no search)",
    )
    workers: int | None = workers_option()


def schedule(
    session: Session,
    request: ScheduleRequest,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
):
    """The scheduled controller; returns a `core.control.schedule.ScheduledController`."""
    from core.control.schedule import design_schedule

    resolved = request.resolve(session)
    s = resolved.session
    pointwise = resolved.options["pointwise"]
    return design_schedule(
        s,
        design=resolved.options["design"],
        pointwise=True if pointwise is None else bool(pointwise),
        workers=resolved.options["workers"],
        progress=progress,
        cancel=cancel,
        **schedule_arguments(s, request),
    )


def storm(
    session: Session,
    request: StormRequest,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
):
    """The storm simulation; returns a `core.simulation.storm.StormResult`."""
    from core.simulation.storm import run_storm

    s = request.resolve(session).session
    return run_storm(s, progress=progress, cancel=cancel, **schedule_arguments(s, request))


def envelope(
    session: Session,
    request: EnvelopeRequest,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
):
    """The operating envelope; returns a `core.envelope.EnvelopeResult`."""
    from core.control.limit_search import RESOLUTION
    from core.envelope import run_envelope

    resolved = request.resolve(session)
    s, o = resolved.session, resolved.options
    return run_envelope(
        s,
        design=o["design"],
        resolution=o["resolution"] or RESOLUTION,
        full_grid=bool(o["full_grid"]),
        workers=o["workers"],
        progress=progress,
        cancel=cancel,
        **schedule_arguments(s, request),
    )


__all__ = [
    "EnvelopeRequest",
    "ScheduleRequest",
    "StormRequest",
    "envelope",
    "schedule",
    "schedule_arguments",
    "storm",
]
