"""Structure: the suspension bridge as a finite-element model and its natural modes.

Modules:

* `assembly` -- Abdel-Ghaffar's formulation: the mesh (`build_mesh`), the
  parabolic cable geometry, the Hermitian and linear element matrices
  (`hermite_mass`, `hermite_shapes`, `linear_mass`, ...) and the sparse
  mass and stiffness on the free DOFs (`assemble` -> `StructuralModel`).
  Six DOFs per node, ``v, v', l, l', u, theta`` (indices `V`, `RV`, ..., `T`;
  ``DOFS_PER_NODE * node + dof``);
* `modes` -- natural modes per kind, merged in frequency order and labelled
  ``V1``, ``T1``, ``L1`` ... with their symmetry (`natural_modes` -> `Modes`),
  and Rayleigh damping on the first vertical and torsional modes
  (`rayleigh_damping`);
* `analysis` -- the modal analysis the faces show (`run_modes` ->
  `ModesResult`);
* `deck` -- the deck line every analysis loads, of either structural model
  (``bridge.model``): mesh, half chord, mass and inertia (`deck_line`); a
  modal file read once per content (`session_modal_model`) and its deck as
  a `StructuralModel` (`deck_structure`);
* `modal_file` -- the deck-line modal-model file (``docs/modal-format.md``): the
  built-in model's modes in it (`modal_model`), reading and checking one
  (`read_modal_file`), writing one atomically, its JSON Schema.

Signs and DOF order: ``docs/conventions.md``, "Coordinates and signs".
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
from core.structure.deck import (
    DeckLine,
    deck_line,
    deck_structure,
    modal_file_digest,
    session_modal_model,
)
from core.structure.modes import Modes, natural_modes, rayleigh_damping

__all__ = [
    "DOFS_PER_NODE",
    "RV",
    "DeckLine",
    "Modes",
    "ModesResult",
    "StructuralModel",
    "T",
    "V",
    "assemble",
    "build_mesh",
    "deck_line",
    "deck_structure",
    "hermite_integral",
    "hermite_linear_mass",
    "hermite_mass",
    "hermite_shapes",
    "linear_mass",
    "linear_shapes",
    "modal_file_digest",
    "natural_modes",
    "rayleigh_damping",
    "run_modes",
    "session_modal_model",
]
