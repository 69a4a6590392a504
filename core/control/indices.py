"""The robustness indices of a designed loop: the 2n-state norm of any controller on a
plant, the n-state one of the central controller on its own plant, and the open loop's.

`core.control.design` measures its designs with these; `plant_index` is the
reference (`core.control.robustness.robustness_index`, SLICOT AB13DD on the
closed loop), and `index_of` takes the n-state route of `core.control.central`
when the synthesis says it applies (`central_synthesis`).
"""

from __future__ import annotations

import threading

import numpy as np
from numpy.typing import NDArray

from core.control.central import central_index
from core.control.coprime import Synthesis
from core.control.robustness import robustness_index
from core.control.systems import SystemLike
from core.jsonsafe import finite_or_none as _finite
from core.plant import Plant


def zero_controller(plant: Plant) -> tuple[NDArray, ...]:
    """``K = 0`` (no states) for a plant: the open loop's robustness index."""
    m, p = plant.B.shape[1], plant.C.shape[0]
    return np.zeros((0, 0)), np.zeros((0, p)), np.zeros((m, 0)), np.zeros((m, p))


def plant_index(
    plant: Plant, controller: SystemLike, cancel: threading.Event | None = None
) -> float | None:
    """Achieved robustness index of ``controller`` on ``plant``.

    ``None`` when the loop is unstable or ill-posed (never inf).
    """
    return _finite(robustness_index(plant.to_statespace(), controller, cancel=cancel))


def index_of(
    plant: Plant,
    central: Synthesis | None,
    controller: SystemLike,
    cancel: threading.Event | None = None,
) -> float | None:
    """``controller``'s achieved index on ``plant``: from ``central`` (its synthesis, when
    `central_synthesis` kept it) on n states, else by `plant_index`."""
    if central is None:
        return plant_index(plant, controller, cancel)
    P = plant
    return _finite(central_index(P.A, P.B, P.C, P.D, central.X, central.Z, central.gamma, cancel))


def central_synthesis(
    synthesis: Synthesis | None, plant: Plant, synthesis_plant: Plant, design: str
) -> Synthesis | None:
    """``synthesis`` when its controller is the central one of ``plant`` itself (``"fe"``
    or ``"section"``, factor > 1, nothing deflated), else ``None``."""
    if synthesis is None or not synthesis.central or plant is not synthesis_plant:
        return None
    return synthesis if design in ("fe", "section") else None


def open_loop_index(plant: Plant, cancel: threading.Event | None = None) -> float | None:
    """Robustness index with ``K = 0``: ``||[P I]||_inf``, ``None`` for an unstable plant."""
    return plant_index(plant, zero_controller(plant), cancel)


__all__ = ["central_synthesis", "index_of", "open_loop_index", "plant_index", "zero_controller"]
