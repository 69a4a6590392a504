"""Great Belt stability sweep: flaptui's modal model against the dense full order.

Run: ``python benchmarks/stability_sweep.py [--speeds 0:100:1]``.

Three ways to the same critical speeds, in one run:

1. flaptui (`core.stability.run_stability`): the bridge in its lowest modes,
   one small dense eigenproblem per speed, bisection on the unstable count;
2. the baseline, the paper's direct approach: a dense eigen-decomposition of
   the full-order model ``E x' = A x`` (as ``E^-1 A``) at every speed step,
   the same bisection;
3. the p-k method with the exact C(k) on the modal model, from flaptui's
   crossings.

Prints times, the speed-up ratios, the largest difference in critical speeds
and the peak memory (resident set) of the process.
"""

from __future__ import annotations

import argparse
import itertools
import os
import resource
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from core.aero import aeroelastic as ae
from core.session import load_session, parse_speed_range
from core.stability import GROWTH_TOL, run_stability


def unstable_counts(values: np.ndarray) -> tuple[int, int]:
    finite = values[np.isfinite(values)]
    right = finite.real > GROWTH_TOL
    cplx = np.abs(finite.imag) > 1e-6
    return int(np.sum(right & cplx & (finite.imag > 0))), int(np.sum(right & ~cplx))


def dense_full_order(session, speeds, tol):
    """The baseline: dense generalised eigenvalues of the full model at every step."""
    basis = ae.full_basis(session)
    aero = ae.aero_model(session)

    evaluations = [0]

    def counts(U):
        E, A = ae.state_space_blocks(basis, aero, U)
        evaluations[0] += 1
        if evaluations[0] % 10 == 0:
            print(f"  baseline: {evaluations[0]} dense eigenproblems, U = {U:.2f}", flush=True)
        # E is block diagonal and well conditioned: E^-1 A is the standard form. The
        # generalised QZ on (A, E) directly returns spurious unstable eigenvalues
        # on this badly scaled pencil (+0.0086 1/s at 1 m/s, +0.62 at 10 m/s).
        return unstable_counts(np.linalg.eigvals(np.linalg.solve(E.toarray(), A.toarray())))

    crossings = []
    previous = counts(speeds[0])
    size = ae.state_space_blocks(basis, aero, speeds[0])[1].shape[0]
    for lo, hi in itertools.pairwise(speeds):
        current = counts(hi)
        for slot, kind in enumerate(("flutter", "divergence")):
            if current[slot] > previous[slot]:
                a, b = lo, hi
                while b - a > tol:
                    mid = 0.5 * (a + b)
                    if counts(mid)[slot] >= current[slot]:
                        b = mid
                    else:
                        a = mid
                crossings.append((kind, b))
        previous = current
    return sorted(crossings, key=lambda c: c[1]), size


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--session", default="great-belt")
    parser.add_argument("--speeds", default="0:100:1")
    args = parser.parse_args()
    session, _ = load_session(args.session)
    r = parse_speed_range(args.speeds)
    speeds = list(np.arange(r["start"], r["stop"] + 1e-9, r["step"]))

    t0 = time.perf_counter()
    fast = run_stability(session, speeds=speeds, cross_check=False)
    t_fast = time.perf_counter() - t0

    t0 = time.perf_counter()
    checked = run_stability(session, speeds=speeds, cross_check=True)
    t_checked = time.perf_counter() - t0

    t0 = time.perf_counter()
    baseline, size = dense_full_order(session, speeds, session.analysis.refine_tol)
    t_base = time.perf_counter() - t0

    ours = [(c.kind, c.speed) for c in fast.critical]
    print(f"session {args.session}, speeds {args.speeds} ({len(speeds)} steps)")
    print(f"flaptui modal sweep      : {t_fast:8.2f} s  ({fast.states} states)")
    print(f"  with p-k and full-order checks: {t_checked:6.2f} s")
    print(f"dense full-order baseline: {t_base:8.2f} s  ({size} states)")
    print(f"speed-up vs baseline     : {t_base / t_fast:8.1f} x")
    print(f"p-k share of the checked run: {t_checked - t_fast:6.2f} s")
    width = max(len(ours), len(baseline))
    diffs = []
    for i in range(width):
        a = ours[i] if i < len(ours) else ("-", float("nan"))
        b = baseline[i] if i < len(baseline) else ("-", float("nan"))
        pk = checked.critical[i].pk_speed if i < len(checked.critical) else None
        diffs.append(abs(a[1] - b[1]))
        pk_text = "" if pk is None else f"  p-k {pk:7.2f}"
        print(f"  {a[0]:10s} flaptui {a[1]:7.2f}  baseline {b[0]:10s} {b[1]:7.2f}{pk_text}")
    print(f"largest difference in critical speeds: {max(diffs):.3f} m/s")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory (max RSS of the process): {peak:.0f} MiB")


if __name__ == "__main__":
    main()
