"""The plant view: a control plant at one speed and the response of one channel."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from core.errors import InputError
from core.plant.plant import build_plant
from core.session import Session


@dataclass(frozen=True)
class PlantResult:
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
        Wind speed (m/s); default ``control.plant_speed``.
    model
        ``"fe"`` (bridge with ``flaps.count`` or ``flaps.coverage`` flapped
        elements) or ``"section"``.
    input, output
        The channel for the frequency response, by name or index.
    export
        Write A, B, C, D and the names to this ``.npz`` or ``.mat`` file.
    """
    speed = session.control.plant_speed if speed is None else speed
    plant = build_plant(session, speed, model=model)
    poles = plant.poles()
    top = max(float(np.abs(poles.imag).max(initial=0.0)), 1.0)
    omega = np.geomspace(1e-2, 4 * top, 400)
    for name, value, names in (
        ("input", input, plant.input_names),
        ("output", output, plant.output_names),
    ):
        if isinstance(value, str) and value not in names:
            raise InputError(f"--{name}: unknown channel {value!r} (one of {', '.join(names)})")
        if isinstance(value, int) and not 0 <= value < len(names):
            raise InputError(f"--{name}: index must be 0..{len(names) - 1}, got {value}")
    h = plant.frequency_response(omega, input, output)
    i_name = input if isinstance(input, str) else plant.input_names[input]
    o_name = output if isinstance(output, str) else plant.output_names[output]
    written = str(plant.export(export)) if export else None
    return PlantResult(
        plant=plant.to_dict(),
        response={
            "input": i_name,
            "output": o_name,
            "frequency_hz": [float(w / (2 * np.pi)) for w in omega],
            "magnitude": [float(abs(v)) for v in h],
            "phase_deg": [float(np.degrees(np.angle(v))) for v in h],
        },
        export=written,
    )
