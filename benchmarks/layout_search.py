"""The flap-layout question: today's sweep against the search (issue 18).

Run: ``python benchmarks/layout_search.py [--counts 5,11,19] [--speeds 52:72:2]
[--target 6] [--skip-before]``.

Both methods answer "up to which wind speed does each flap count keep gamma
below the target?" on the 2400 m example, each in a fresh process so that
neither inherits the other's caches or thread settings:

- **before**: the method before this issue: a design at every grid speed,
  one after another, with the BLAS threads numpy starts with (one per core),
  the limit interpolated between grid speeds (``layout_study(full_grid=True,
  workers=1)`` outside the job layer, which now limits BLAS to one thread);
- **after**: ``flaptui layout ... --json`` as a user runs it: one BLAS thread
  per process, the designs in one process per core, the limit bracketed on
  the grid and bisected to 0.1 m/s.

Printed: wall and CPU seconds of each, the ratio, every limit speed with its
bracket, the largest difference, and the designs each method made.  Then the
cost of one 11-flap design at 62 m/s (144 states), split into synthesis and
achieved index, against one dense eigendecomposition of the same plant as
the floor.  Results: ``benchmarks/README.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

BEFORE = """
import json, sys, time
from core.control import layout_study
from core.session import load_session
counts, speeds, target = json.loads(sys.argv[1])
session, _ = load_session("long-span-2400")
start = time.perf_counter()
result = layout_study(session, counts, speeds=speeds, target_gamma=target,
                      full_grid=True, workers=1)
print(json.dumps(result.to_dict()))
"""


def speeds_of(text: str) -> list[float]:
    start, stop, step = (float(x) for x in text.split(":"))
    count = round((stop - start) / step) + 1
    return [round(start + i * step, 6) for i in range(count)]


def timed_run(command: list[str], env: dict[str, str]) -> tuple[dict, float, float]:
    """The JSON a child prints, its wall time and the CPU time of it and its children."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    clock = time.perf_counter()
    done = subprocess.run(command, env=env, capture_output=True, text=True, cwd=ROOT, check=True)
    wall = time.perf_counter() - clock
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return json.loads(done.stdout), wall, cpu


def design_split() -> None:
    """One 11-flap fe design at 62 m/s: synthesis and index against one eig."""
    os.environ.update({"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"})
    sys.path.insert(0, str(ROOT))
    import numpy as np

    from core.control import design_controller
    from core.session import load_session
    from core.threads import one_blas_thread

    session, _ = load_session("long-span-2400", ["flaps.count=11"])
    with one_blas_thread():
        design_controller(session, 62.0, design="fe")  # caches: modes, aerodynamics
        runs = [design_controller(session, 62.0, design="fe") for _ in range(3)]
        plant = runs[0].plant
        clock = time.perf_counter()
        for _ in range(5):
            np.linalg.eig(plant.A)
        eig = (time.perf_counter() - clock) / 5
    synthesis = min(r.timings["synthesis"] for r in runs)
    index = min(r.timings["index"] for r in runs)
    build = min(r.timings["plant"] for r in runs)
    n = plant.A.shape[0]
    print(f"\none 11-flap design at 62 m/s ({n} states, {plant.B.shape[1]} inputs), one thread:")
    print(f"  plant {build:.3f} s, synthesis {synthesis:.3f} s, achieved index {index:.3f} s")
    print(
        f"  one dense eig of A ({n}x{n}): {eig * 1000:.1f} ms; synthesis = {synthesis / eig:.0f}"
        f" eigs, index = {index / eig:.0f} eigs"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", default="5,11,19")
    parser.add_argument("--speeds", default="52:72:2")
    parser.add_argument("--target", type=float, default=6.0)
    parser.add_argument("--skip-before", action="store_true", help="only the search")
    args = parser.parse_args()
    counts = [int(c) for c in args.counts.split(",")]
    grid = speeds_of(args.speeds)
    env = {k: v for k, v in os.environ.items() if "NUM_THREADS" not in k}
    env["PYTHONPATH"] = str(ROOT)

    after, after_wall, after_cpu = timed_run(
        [
            sys.executable,
            "-m",
            "flaptui",
            "-q",
            "layout",
            "long-span-2400",
            "--flaps",
            args.counts,
            "--speeds",
            args.speeds,
            "--target-gamma",
            f"{args.target:g}",
            "--json",
        ],
        env,
    )
    print(
        f"after (search, processes, one BLAS thread): {after_wall:.1f} s wall, "
        f"{after_cpu:.1f} s CPU, {after['timings']['designs']} designs"
    )
    if args.skip_before:
        return
    before, before_wall, before_cpu = timed_run(
        [sys.executable, "-c", BEFORE, json.dumps([counts, grid, args.target])], env
    )
    designs = len(grid) * len(counts)
    print(
        f"before (every grid speed, one process, default BLAS threads): {before_wall:.1f} s "
        f"wall, {before_cpu:.1f} s CPU, {designs} designs"
    )
    print(f"ratio: {before_wall / after_wall:.2f}x wall, {before_cpu / after_cpu:.2f}x CPU")
    worst = 0.0
    for old, new in zip(before["rows"], after["rows"], strict=True):
        low, high = bracket(grid, old["gamma"], args.target)
        inside = low <= (new["limit_speed"] or 0) <= high if low is not None else None
        diff = abs((old["limit_speed"] or 0) - (new["limit_speed"] or 0))
        worst = max(worst, diff)
        print(
            f"  {old['count']:>3} flaps: before {old['limit_speed']} ({old['limit_kind']}), "
            f"after {new['limit_speed']} ({new['limit_kind']}); grid bracket "
            f"[{low}, {high}], after inside: {inside}, difference {diff:.3f} m/s"
        )
    print(f"largest difference of the limit speeds: {worst:.3f} m/s")
    design_split()


def bracket(grid: list[float], gamma: list, target: float) -> tuple[float | None, float | None]:
    """The grid speeds around the first failure (the last passing, the first failing)."""
    for i, g in enumerate(gamma):
        if g is None or g > target:
            return (grid[i - 1], grid[i]) if i else (None, grid[0])
    return grid[-1], grid[-1]


if __name__ == "__main__":
    main()
