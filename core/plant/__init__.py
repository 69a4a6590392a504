"""Control plants: the deck with flap inputs and pitch outputs in proper state-
space form.

* `elements` -- the flapped deck elements (`flapped_elements`,
  `FlappedElement`) and how an element load enters the modal coordinates.
* `equations` -- the second-order equations with the input derivatives
  (`PlantEquations`) and their proper forms (`proper_form`, `actuated_form`).
* `build` -- the equations and the `Plant` of the bridge or the section at one
  wind speed (`plant_equations`, `build_plant`, `check_speed`).
* `statespace` -- the `Plant` (poles, frequency response, export), the one
  state-space frequency response (`state_space_response`) and the one rule for
  picking a signal by name or index (`channel_index`).
* `analysis` -- the plant view (`run_plant`).
"""

from core.plant.analysis import PlantResult, run_plant
from core.plant.build import MODELS, build_plant, check_speed, plant_equations
from core.plant.elements import FlappedElement, flapped_elements
from core.plant.equations import PlantEquations, actuated_form, proper_form
from core.plant.statespace import Plant, channel_index, state_space_response

__all__ = [
    "MODELS",
    "FlappedElement",
    "Plant",
    "PlantEquations",
    "PlantResult",
    "actuated_form",
    "build_plant",
    "channel_index",
    "check_speed",
    "flapped_elements",
    "plant_equations",
    "proper_form",
    "run_plant",
    "state_space_response",
]
