"""Robust control: Glover-McFarlane synthesis and the robustness index
(`coprime`), balanced truncation (`reduction`), and designs over wind speed,
controller views and the flap-layout study (`robust`).
"""

from core.control.coprime import (
    closed_loop,
    gamma_min,
    generalised_plant,
    ncfsyn,
    robustness_index,
)
from core.control.robust import (
    DesignedController,
    controller_frequency_response,
    design_controller,
    design_request,
    layout_study,
    limit_speed,
    magnitude_map,
    robust_sweep,
)

__all__ = [
    "DesignedController",
    "closed_loop",
    "controller_frequency_response",
    "design_controller",
    "design_request",
    "gamma_min",
    "generalised_plant",
    "layout_study",
    "limit_speed",
    "magnitude_map",
    "ncfsyn",
    "robust_sweep",
    "robustness_index",
]
