"""Control plants: the deck with flap inputs and pitch outputs in proper state-
space form (`plant`) and the plant view (`analysis`).
"""

from core.plant.analysis import run_plant
from core.plant.plant import Plant, build_plant, flapped_elements, plant_equations

__all__ = [
    "Plant",
    "build_plant",
    "flapped_elements",
    "plant_equations",
    "run_plant",
]
