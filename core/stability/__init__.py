"""Stability: eigenvalue tracking along a wind-speed sweep (`tracking`), the p-k
cross-check (`pk`) and the stability analysis with its critical speeds
(`analysis`).
"""

from core.stability.analysis import StabilityResult, run_stability
from core.stability.tracking import GROWTH_TOL

__all__ = [
    "GROWTH_TOL",
    "StabilityResult",
    "run_stability",
]
