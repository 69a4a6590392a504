"""Structure: the Abdel-Ghaffar finite-element bridge (`assembly`), its natural
modes (`modes`) and the modal analysis the faces show (`analysis`).
"""

from core.structure.analysis import ModesResult, run_modes
from core.structure.assembly import (
    DOFS_PER_NODE,
    RV,
    StructuralModel,
    T,
    V,
    assemble,
    build_mesh,
    hermite_integral,
    hermite_linear_mass,
    hermite_mass,
    hermite_shapes,
    linear_mass,
    linear_shapes,
)
from core.structure.modes import Modes, natural_modes, rayleigh_damping

__all__ = [
    "DOFS_PER_NODE",
    "RV",
    "Modes",
    "ModesResult",
    "StructuralModel",
    "T",
    "V",
    "assemble",
    "build_mesh",
    "hermite_integral",
    "hermite_linear_mass",
    "hermite_mass",
    "hermite_shapes",
    "linear_mass",
    "linear_shapes",
    "natural_modes",
    "rayleigh_damping",
    "run_modes",
]
