"""flaptui's engine: structure, aerodynamics, stability and control (no terminal code).

The names a script needs most are importable from here::

    import core
    core.circulation(0.2, "quartic")          # C(k) at i k, any approximation
    core.section_loads(0.2, half_chord=15.5, rho=1.225, speed=60.0, trail_hinge=0.8)
    controller, gamma, gamma_min = core.ncfsyn(plant, factor=1.1)
"""

__version__ = "0.1.0"

from core.aero import circulation, section_loads, theodorsen
from core.control import ncfsyn, robustness_index

__all__ = [
    "__version__",
    "circulation",
    "ncfsyn",
    "robustness_index",
    "section_loads",
    "theodorsen",
]
