"""Aerodynamics: the loads on the deck and the aeroelastic state-space model.

- `theodorsen`: Theodorsen's function ``C(k)``, exact, and its continuation
  ``C(s_hat)``;
- `rational_c`: `RationalC`, one rational approximation of ``C`` with its
  poles, state-space realisation and error against the exact function;
- `circulation_models`: the approximations (Jones, the paper's quartic,
  flaptui's fit) and their look-up by name (`approximation`, `circulation`);
- `flap_loads`: thin-aerofoil loads on a deck with leading and trailing flaps
  (T-functions, flap geometry, time-domain split, `section_loads`);
- `flutter_derivatives`: Scanlan's flutter derivatives (`FlutterDerivatives`),
  the thin plate (`thin_plate`) and the sign check (`check_signs`);
- `derivatives_csv`: measured tables as CSV (`load_table`, `save_table`);
- `roger`: Roger's rational approximation of the derivative loads (`roger_fit`);
- `buffeting_loads`: quasi-steady buffeting loads and their generalised forces
  (`gust_load_matrix`, `bridge_load_map`, `section_load_map`);
- `basis`: the generalised coordinates (`Basis`) and the bridge's vertical and
  torsional DOFs with their load Gram matrices (`bridge_dofs`);
- `aeroelastic`: the aeroelastic state-space model of the section or the
  bridge (bases, aerodynamic models, state matrices, mode shapes);
- `modal_basis_file`: the basis of a deck-line modal model from another program
  (`basis_from_modal`; ``docs/modal-format.md``).

Units, signs and the load convention are in ``docs/conventions.md``.
"""

from core.aero.aeroelastic import (
    Basis,
    ThinAerofoil,
    aero_model,
    complex_shape,
    full_basis,
    modal_basis,
    resolve_section,
    section_basis,
    state_matrix,
    state_space_blocks,
    truncation_check,
)
from core.aero.buffeting_loads import (
    NodalLoadMap,
    bridge_load_map,
    gust_load_matrix,
    section_load_map,
    subdivided,
)
from core.aero.circulation_models import approximation, circulation
from core.aero.derivatives_csv import load_table, save_table
from core.aero.flap_loads import (
    FlapGeometry,
    deck_flap_coefficients,
    flap_geometry,
    section_loads,
    t_functions,
)
from core.aero.flutter_derivatives import FlutterDerivatives, check_signs, thin_plate
from core.aero.rational_c import RationalC
from core.aero.roger import RogerFit, roger_fit
from core.aero.theodorsen import theodorsen

__all__ = [
    "Basis",
    "FlapGeometry",
    "FlutterDerivatives",
    "NodalLoadMap",
    "RationalC",
    "RogerFit",
    "ThinAerofoil",
    "aero_model",
    "approximation",
    "bridge_load_map",
    "check_signs",
    "circulation",
    "complex_shape",
    "deck_flap_coefficients",
    "flap_geometry",
    "full_basis",
    "gust_load_matrix",
    "load_table",
    "modal_basis",
    "resolve_section",
    "roger_fit",
    "save_table",
    "section_basis",
    "section_load_map",
    "section_loads",
    "state_matrix",
    "state_space_blocks",
    "subdivided",
    "t_functions",
    "theodorsen",
    "thin_plate",
    "truncation_check",
]
