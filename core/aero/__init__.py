"""Aerodynamics: Theodorsen's function and its rational approximations
(`theodorsen`), deck-flap loads (`flap_loads`), flutter derivatives and the
Roger fit (`flutter_derivatives`), and the aeroelastic state-space model of the
section or the bridge (`aeroelastic`).
"""

from core.aero.aeroelastic import (
    Basis,
    ThinAerofoil,
    aero_model,
    modal_basis,
    resolve_section,
    section_basis,
)
from core.aero.flap_loads import FlapGeometry, deck_flap_coefficients, flap_geometry, section_loads
from core.aero.theodorsen import RationalC, circulation, theodorsen

__all__ = [
    "Basis",
    "FlapGeometry",
    "RationalC",
    "ThinAerofoil",
    "aero_model",
    "circulation",
    "deck_flap_coefficients",
    "flap_geometry",
    "modal_basis",
    "resolve_section",
    "section_basis",
    "section_loads",
    "theodorsen",
]
