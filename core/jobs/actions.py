"""Actions that assemble several engine results (controller map, simulations, layout)."""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from core.progress import Progress, check_cancel
from core.session import Session


@dataclass(frozen=True)
class DictResult:
    """A result the action assembles as plain data from several engine results."""

    data: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return self.data


def run_controller_map(session: Session, speed: float | None = None, **choices: Any) -> DictResult:
    """The controller designed at one speed: its magnitude map and main entries (Figs 17-18)."""
    from core.control import controller_frequency_response, design_controller, magnitude_map

    speed = session.control.plant_speed if speed is None else speed
    designed = design_controller(session, speed, **choices)
    mapped = magnitude_map(designed).to_dict()
    response = controller_frequency_response(designed, np.geomspace(1e-2, 1e2, 300))
    return DictResult(
        {
            "speed": speed,
            "design": designed.to_dict(),
            "map": mapped,
            "response": response.to_dict(),
        }
    )


def run_simulations(
    session: Session,
    speeds: list[float] | None = None,
    *,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
    **choices: Any,
) -> DictResult:
    """`core.simulation.response.simulate` at each of `speeds` (default ``simulation.speeds``)."""
    from core.simulation import simulate

    speeds = list(session.simulation.speeds if speeds is None else speeds)
    runs = []
    for i, speed in enumerate(speeds):
        check_cancel(cancel)
        runs.append(simulate(session, speed, **choices).to_dict())
        if progress is not None:
            progress(i + 1, len(speeds), f"U = {speed:g} m/s")
    return DictResult({"speeds": speeds, "runs": runs})


def run_layout(
    session: Session,
    counts: list[int] | None = None,
    *,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
    **choices: Any,
):
    """`core.control.robust.layout_study` over ``control.layout_counts`` (a `LayoutResult`)."""
    from core.control import layout_study

    counts = [int(c) for c in (session.control.layout_counts if counts is None else counts)]
    return layout_study(session, counts, progress=progress, cancel=cancel, **choices)
