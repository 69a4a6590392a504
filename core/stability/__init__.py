"""Stability: flutter and divergence of the section or the bridge along a wind-speed sweep.

Modules:

* `tracking` -- eigenvalues of ``A(U)`` at each speed, structural branches
  tracked from the zero-wind modes, critical speeds bracketed and bisected
  (flutter: an unstable complex pair; divergence: an unstable real
  eigenvalue; growth above `GROWTH_TOL`);
* `pk` -- the p-k method and static divergence with the exact Theodorsen
  function, the independent check of the state-space critical speeds;
* `analysis` -- the stability analysis the faces show (`run_stability` ->
  `StabilityResult`): critical speeds with their p-k check, complex mode
  shapes and the modal-truncation check; `sweep_cost`, the estimated cost
  that sizes a sweep's share of a longer job's progress.
"""

from core.stability.analysis import StabilityResult, run_stability, sweep_cost
from core.stability.tracking import GROWTH_TOL

__all__ = [
    "GROWTH_TOL",
    "StabilityResult",
    "run_stability",
    "sweep_cost",
]
