"""Open-loop critical speeds: the flutter and divergence speeds of the model a
design is closed around, with the flaps fixed.

One `core.stability.run_stability` sweep (thin-aerofoil, no cross-check) from
0 m/s up to the highest design speed, in steps of `OPEN_LOOP_STEP`; the
crossings are refined to ``analysis.refine_tol``.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any

from core.progress import Progress
from core.result import Result
from core.session import Flaps, Session
from core.stability import run_stability

#: Step (m/s) of the open-loop stability sweep behind the critical speeds.
OPEN_LOOP_STEP = 1.0


def open_loop_speeds(stop: float) -> list[float]:
    """The speeds (m/s) of the open-loop sweep: ``0..stop`` in steps of `OPEN_LOOP_STEP`."""
    steps = max(1, math.ceil(stop / OPEN_LOOP_STEP - 1e-9))
    return [round(min(i * OPEN_LOOP_STEP, stop), 10) for i in range(steps + 1)]


@dataclass(frozen=True)
class OpenLoopCritical(Result):
    """Open-loop critical speeds of one model (`core.stability.run_stability`).

    Attributes
    ----------
    model : str
        ``"section"`` or ``"fe"``.
    flutter, divergence : float or None
        The lowest flutter and divergence speeds (m/s) found up to ``stop``.
    critical : list of dict
        Every crossing: ``kind``, ``speed`` (m/s), ``frequency_hz``, ``branch``.
    stop : float
        The sweep ran over ``0..stop`` m/s in steps of ``step`` (crossings
        refined to ``analysis.refine_tol``).
    """

    model: str
    flutter: float | None
    divergence: float | None
    critical: list[dict[str, Any]]
    stop: float
    step: float
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "model": self.model,
            "flutter": self.flutter,
            "divergence": self.divergence,
            "critical": self.critical,
            "speeds": f"0:{self.stop:g}:{self.step:g}",
            "notes": list(self.notes),
        }


def open_loop_critical(
    session: Session,
    model: str,
    stop: float,
    *,
    flaps: Flaps | None = None,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> OpenLoopCritical:
    """Flutter and divergence speeds of the flaps-fixed model over ``0..stop`` m/s.

    One `run_stability` sweep (thin-aerofoil, ``cross_check=False``) in
    steps of `OPEN_LOOP_STEP`; about 0.1 s for the section and 1.2 s for the
    bridge up to 80 m/s.  ``progress`` and ``cancel`` are the sweep's.
    """

    speeds = open_loop_speeds(stop)
    result = run_stability(
        session,
        model=model,
        theory="thin-aerofoil",
        speeds=speeds,
        progress=progress,
        cancel=cancel,
        cross_check=False,
    )
    flutter = result.first("flutter")
    divergence = result.first("divergence")
    notes = []
    spec = flaps or session.flaps
    if model == "fe" and not spec.integral:
        notes.append(
            "flaps.integral is false: these speeds are the plain deck's; with the flaps "
            "fixed the extended-chord plant has its own (docs/method-plant.md section 6)"
        )
    return OpenLoopCritical(
        model=model,
        flutter=None if flutter is None else float(flutter.speed),
        divergence=None if divergence is None else float(divergence.speed),
        critical=[
            {
                "kind": c.kind,
                "speed": float(c.speed),
                "frequency_hz": float(c.frequency_hz),
                "branch": c.branch,
            }
            for c in result.critical
        ],
        stop=float(stop),
        step=OPEN_LOOP_STEP,
        notes=tuple(notes),
    )


__all__ = ["OPEN_LOOP_STEP", "OpenLoopCritical", "open_loop_critical", "open_loop_speeds"]
