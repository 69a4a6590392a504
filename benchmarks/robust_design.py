"""Robust synthesis: core.ncfsyn against python-control's hinfsyn, and a design sweep.

Run: ``python benchmarks/robust_design.py``.

1. The 2400 m example's 11-flap bridge plant at 60 m/s (144 states): flaptui's
   Glover-McFarlane synthesis (two Riccati equations, closed-form controller)
   against `control.hinfsyn` (SLICOT SB10AD, gamma iteration) on the
   equivalent generalised plant, whose lower LFT with ``u = K y`` is
   ``[K; I](I - P K)^-1 [P I]``: times, their ratio, and both gammas.
2. A 30-speed full-bridge design sweep (11 flaps, 50-79 m/s): total time and
   time per speed.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import control as ct

from core.control import gamma_min, generalised_plant, ncfsyn, robust_sweep, robustness_index
from core.plant import build_plant
from core.session import load_session


def main() -> None:
    session, _ = load_session("long-span-2400", ["flaps.count=11"])
    plant = build_plant(session, 60.0, model="fe")
    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    print(f"plant: {plant.order} states, {B.shape[1]} inputs, {C.shape[0]} outputs, 60 m/s")

    t0 = time.perf_counter()
    K, _, g_min = ncfsyn(plant.to_statespace(), factor=1.0)
    t_ncf = time.perf_counter() - t0
    t0 = time.perf_counter()
    _, _, g_hinf, _ = ct.hinfsyn(generalised_plant(A, B, C, D), C.shape[0], B.shape[1])
    t_hinf = time.perf_counter() - t0
    print(f"ncfsyn (optimal)  : {t_ncf:7.3f} s  gamma_min {g_min:.5f}")
    print(f"hinfsyn (SB10AD)  : {t_hinf:7.3f} s  gamma     {g_hinf:.5f}")
    print(
        f"ratio hinfsyn/ncfsyn: {t_hinf / t_ncf:.1f} x; gamma difference "
        f"{abs(g_hinf - g_min) / g_min:.2%} (target < 1 %)"
    )
    t0 = time.perf_counter()
    achieved = robustness_index(plant.to_statespace(), K)
    print(
        f"robustness index of the optimal controller: {achieved:.5f} "
        f"({time.perf_counter() - t0:.2f} s); gamma_min check {gamma_min((A, B, C, D)):.5f}"
    )

    speeds = [50.0 + i for i in range(30)]
    t0 = time.perf_counter()
    result = robust_sweep(session, design="fe", speeds=speeds)
    total = time.perf_counter() - t0
    finite = [g for g in result.gamma if g is not None]
    print(
        f"fe design sweep, 11 flaps, 30 speeds: {total:.1f} s ({total / 30:.2f} s per speed); "
        f"gamma {min(finite):.2f} to {max(finite):.2f}, "
        f"{len(speeds) - len(finite)} speeds without a stabilising controller"
    )


if __name__ == "__main__":
    main()
