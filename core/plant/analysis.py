"""The plant view: a control plant at one speed and the response of one channel."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from core.plant.build import build_plant
from core.plant.statespace import channel_index
from core.result import SESSION_HINT, Result, check_type
from core.session import Session, check_key


@dataclass(frozen=True)
class PlantResult(Result):
    """A control plant at one speed and the frequency response of one channel."""

    plant: dict[str, Any]
    response: dict[str, Any]
    export: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {**self.plant, "response": self.response, "export": self.export}


def run_plant(
    session: Session,
    speed: float | None = None,
    *,
    model: str = "fe",
    input: str | int = 0,
    output: str | int = 0,
    export: str | None = None,
) -> PlantResult:
    """Build the open-loop flap plant and the response of one input/output pair.

    Parameters
    ----------
    speed
        Wind speed (m/s); default ``control.plant_speed`` (a given speed is
        checked as that key).
    model
        ``"fe"`` (bridge with ``flaps.count`` or ``flaps.coverage`` flapped
        elements) or ``"section"``.
    input, output
        The channel for the frequency response, by name or index ``0..n - 1``
        (`core.plant.statespace.channel_index`; errors name ``input`` or
        ``output``).
    export
        Write A, B, C, D and the names to this ``.npz`` or ``.mat`` file.
    """
    check_type("session", session, Session, SESSION_HINT)
    speed = (
        session.control.plant_speed if speed is None else check_key("control.plant_speed", speed)
    )
    plant = build_plant(session, speed, model=model)
    poles = plant.poles()
    top = max(float(np.abs(poles.imag).max(initial=0.0)), 1.0)
    omega = np.geomspace(1e-2, 4 * top, 400)
    j = channel_index(input, plant.input_names, "input")
    i = channel_index(output, plant.output_names, "output")
    h = plant.frequency_response(omega, j, i)
    written = str(plant.export(export)) if export else None
    return PlantResult(
        plant=plant.to_dict(),
        response={
            "input": plant.input_names[j],
            "output": plant.output_names[i],
            "frequency_hz": [float(w / (2 * np.pi)) for w in omega],
            "magnitude": [float(abs(v)) for v in h],
            "phase_deg": [float(np.degrees(np.angle(v))) for v in h],
        },
        export=written,
    )
