"""Issue 18 before and after, in one run: the flap-layout question and the studies
issue's acceptance study, each by the code before issue 18 and by today's.

Run: ``python benchmarks/layout_search.py [--counts 5,11,19] [--speeds 52:72:2]
[--target 6] [--skip-before] [--skip-study]`` (about 4 minutes; needs git for
"before").

"Before" is the code of commit `BEFORE_COMMIT` (the last before issue 18),
unpacked from this repository's history (``git archive``) into a temporary
folder and run with it first on ``PYTHONPATH``; "after" is this checkout.
Each command runs in a fresh process as a user runs it, so neither inherits
the other's caches or thread settings (before: the BLAS threads numpy starts
with, one per core; after: one per process, the designs in one process per
core):

- ``flaptui -q layout long-span-2400 --flaps 5,11,19 --speeds 52:72:2
  --target-gamma 6 --json`` (the issue's acceptance);
- ``flaptui -q study great-belt --vary flaps.count=5,11,19 --design fe
  --speeds 50:80:2 --target-gamma 6 --workers 2 --json`` (the studies
  issue's), in a scratch folder.

Printed: wall and CPU seconds of each, the ratios, every limit speed with the
old grid's bracket, the largest difference, and the designs each made.  Then
the cost of one 11-flap design at 62 m/s (144 states), split into synthesis
and achieved index, against one dense eigendecomposition of the same plant as
the floor (``benchmarks/design_profile.py`` splits it further).  Results:
``benchmarks/README.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The last commit before issue 18 ("README: figures and reports, ...").
BEFORE_COMMIT = "6fa886b"

STUDY = ["--vary", "flaps.count=5,11,19", "--design", "fe", "--speeds", "50:80:2"]
STUDY += ["--target-gamma", "6", "--workers", "2", "--json"]


@contextlib.contextmanager
def before_tree() -> Iterator[Path | None]:
    """The code of `BEFORE_COMMIT` in a temporary folder (``None`` without git)."""
    with tempfile.TemporaryDirectory(prefix="flaptui-before-") as folder:
        try:
            archive = subprocess.run(
                ["git", "-C", str(ROOT), "archive", BEFORE_COMMIT],
                capture_output=True,
                check=True,
            )
            subprocess.run(["tar", "-x", "-C", folder], input=archive.stdout, check=True)
        except (OSError, subprocess.CalledProcessError) as exc:
            print(f"no 'before' run: the code of {BEFORE_COMMIT} is not available ({exc})")
            yield None
            return
        yield Path(folder)


def flaptui(tree: Path, args: list[str], cwd: Path) -> tuple[dict, float, float]:
    """``flaptui -q ARGS`` with the code of ``tree``: its JSON, wall and CPU seconds."""
    env = {k: v for k, v in os.environ.items() if "NUM_THREADS" not in k}
    env.pop("FLAPTUI_WORKERS", None)
    env["PYTHONPATH"] = str(tree)
    return timed_run([sys.executable, "-m", "flaptui", "-q", *args], env, cwd)


def speeds_of(text: str) -> list[float]:
    start, stop, step = (float(x) for x in text.split(":"))
    count = round((stop - start) / step) + 1
    return [round(start + i * step, 6) for i in range(count)]


def timed_run(command: list[str], env: dict[str, str], cwd: Path) -> tuple[dict, float, float]:
    """The JSON a child prints, its wall time and the CPU time of it and its children."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    clock = time.perf_counter()
    done = subprocess.run(command, env=env, capture_output=True, text=True, cwd=cwd, check=True)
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
    parser.add_argument("--skip-before", action="store_true", help="only today's code")
    parser.add_argument("--skip-study", action="store_true", help="only the layout")
    args = parser.parse_args()
    layout = ["layout", "long-span-2400", "--flaps", args.counts, "--speeds", args.speeds]
    layout += ["--target-gamma", f"{args.target:g}", "--json"]
    with before_tree() as old_tree, tempfile.TemporaryDirectory() as scratch:
        trees = {"after": ROOT}
        if old_tree is not None and not args.skip_before:
            trees["before"] = old_tree
        # a scratch folder as the working directory: python puts it before PYTHONPATH
        runs = {name: flaptui(tree, layout, Path(scratch)) for name, tree in trees.items()}
        compare("layout", runs, speeds_of(args.speeds), args.target, rows_of_layout)
        if not args.skip_study:
            study = {}
            for name, tree in trees.items():
                folder = Path(scratch) / name
                folder.mkdir()
                study[name] = flaptui(tree, ["study", "great-belt", *STUDY], folder)
            compare("study", study, speeds_of("50:80:2"), 6.0, rows_of_study)
    design_split()


def rows_of_layout(data: dict) -> list[tuple[str, float | None, str, list, int]]:
    """(name, limit, kind, gamma on the grid, designs) of each flap count."""
    rows = []
    for row in data["rows"]:
        # before the search: a design at every grid speed (no "evaluated")
        designs = len(row.get("evaluated", data["speeds"])) + len(row.get("probes", []))
        name = f"{row['count']} flaps"
        rows.append((name, row["limit_speed"], row["limit_kind"], row["gamma"], designs))
    return rows


def rows_of_study(data: dict) -> list[tuple[str, float | None, str, list, int]]:
    rows = []
    for point in data["points"]:
        designs = len(point.get("evaluated", point["speeds"])) + len(point.get("probes", []))
        name = ", ".join(f"{k}={v}" for k, v in point["params"].items())
        rows.append((name, point["target_speed"], point["target_kind"], point["gamma"], designs))
    return rows


def compare(what: str, runs: dict, grid: list[float], target: float, rows_of) -> None:
    """Times, ratios and limit speeds of the runs of one command."""
    print(f"\n{what}:")
    for name, (data, wall, cpu) in runs.items():
        designs = sum(r[4] for r in rows_of(data))
        print(f"  {name:6s}: {wall:6.1f} s wall, {cpu:6.1f} s CPU, {designs} designs")
    if "before" not in runs:
        return
    (old, old_wall, old_cpu), (new, new_wall, new_cpu) = runs["before"], runs["after"]
    print(f"  ratio: {old_wall / new_wall:.2f}x wall, {old_cpu / new_cpu:.2f}x CPU")
    worst = 0.0
    for before, after in zip(rows_of(old), rows_of(new), strict=True):
        low, high = bracket(grid, before[3], target)
        inside = low <= (after[1] or 0) <= high if low is not None else None
        diff = abs((before[1] or 0) - (after[1] or 0))
        worst = max(worst, diff)
        print(
            f"  {before[0]}: before {before[1]} ({before[2]}), after {after[1]} ({after[2]}); "
            f"grid bracket [{low}, {high}], after inside: {inside}, difference {diff:.3f} m/s"
        )
    print(f"  largest difference of the limit speeds: {worst:.3f} m/s")


def bracket(grid: list[float], gamma: list, target: float) -> tuple[float | None, float | None]:
    """The grid speeds around the first failure (the last passing, the first failing)."""
    for i, g in enumerate(gamma):
        if g is None or g > target:
            return (grid[i - 1], grid[i]) if i else (None, grid[0])
    return grid[-1], grid[-1]


if __name__ == "__main__":
    main()
