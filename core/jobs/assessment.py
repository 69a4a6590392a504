"""The assessment jobs: what a designed controller can stand before the bridge is at risk.

* ``margins``: the delay and disk margins of the designed loop at every
  speed of ``control.speeds`` (`core.control.run_margins`);
* ``faults``: every single (or, asked, every double) failure of a flap pair
  or a pitch sensor at ``control.plant_speed`` (`core.control.run_faults`).

Both design the controller as the robust design does (``control.design``,
the flaps, ``control.gamma_factor``, ``control.order``), on the plant with
the session's actuator (``docs/method-actuator.md``), or take it from a
file (``controller``, ``feedback``: `core.jobs.control.ControllerChoices`).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from core.jobs.control import ControllerChoices, design_arguments, given_of, workers_option
from core.jobs.request import option
from core.progress import Progress
from core.session import Session, Spec


@dataclass(frozen=True, kw_only=True)
class MarginsRequest(ControllerChoices):
    """Delay and disk margins of the designed loop against wind speed (`flaptui margins`)."""

    design: str | None = option(key="control.design", doc="controller design")
    speeds: str | None = option(key="control.speeds", doc="wind speeds")
    workers: int | None = workers_option()


@dataclass(frozen=True, kw_only=True)
class FaultsRequest(ControllerChoices):
    """Single (or double) flap and sensor failures at one speed (`flaptui faults`)."""

    design: str | None = option(key="control.design", doc="controller design")
    speed: float | None = option(key="control.plant_speed", doc="wind speed (m/s)")
    double: bool | None = option(spec=Spec(kind="bool"), doc="also every pair of failures")


def margins(
    session: Session,
    request: MarginsRequest,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
):
    """The margins along ``control.speeds``; returns a `core.control.MarginsResult`."""
    from core.control import run_margins

    resolved = request.resolve(session)
    s = resolved.session
    return run_margins(
        s,
        speeds=s.control.speeds.values(),
        controller=given_of(resolved),
        workers=resolved.options["workers"],
        progress=progress,
        cancel=cancel,
        **design_arguments(s, s.control.design, request),
    )


def faults(
    session: Session,
    request: FaultsRequest,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
):
    """The failure cases at ``control.plant_speed``; returns a `core.control.FaultResult`."""
    from core.control import run_faults

    resolved = request.resolve(session)
    s = resolved.session
    return run_faults(
        s,
        s.control.plant_speed,
        double=bool(resolved.options["double"]),
        controller=given_of(resolved),
        progress=progress,
        cancel=cancel,
        **design_arguments(s, s.control.design, request),
    )


__all__ = ["FaultsRequest", "MarginsRequest", "faults", "margins"]
