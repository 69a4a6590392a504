"""Study scaling: one study run directly, then on a local Dask cluster of 1 and 2 workers.

Run: ``python benchmarks/study_scaling.py [--points 8] [--design section]
[--stability-speeds 0:100:1]``.

The study varies ``flaps.trail_width`` and ``flaps.lead_width`` of the Great
Belt session (``--points`` points, at least 8) with the given design and the
bridge's open-loop stability (``model="fe"``, as a real study does).  It is run

1. directly: `core.study.run_point` in a plain loop, no results file (the
   baseline), then `run_study(direct=True)` (adds the results file: one
   fsynced append per point);
2. on a local cluster (`distributed.LocalCluster`, processes, one thread per
   worker, BLAS limited to one thread) of 1 and of 2 workers, through
   `run_study(client=...)`.  Cluster start-up and worker warm-up (importing the
   engine in each worker) are timed apart from the study itself.

Printed: the time per point, the speed-up of 2 workers over 1 and over the
direct loop, and the scheduling overhead per point, ``(T_1 worker - T_loop) / n``,
with the part spent outside `run_point` on the worker (task dispatch, result
transfer, the results file): ``(T_1 worker - sum of run_point times) / n``.
The records of every run are checked to be the same numbers.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core.session import read_session_data  # noqa: E402
from core.study import (  # noqa: E402
    local_cluster,
    normalize_settings,
    plan_study,
    run_point,
    run_study,
)


def grid(points: int) -> list[str]:
    """Two flap widths by ``points / 2`` others: a grid of ``points`` points."""
    half = max(4, (points + 1) // 2)
    widths = ",".join(f"{2 + i * 2 / (half - 1):.4g}" for i in range(half))
    return ["flaps.trail_width=2,3", f"flaps.lead_width={widths}"]


def warm() -> float:
    """In a worker: import the engine (what the first task would otherwise pay)."""
    clock = time.perf_counter()
    import core.control
    import core.stability
    import core.study  # noqa: F401

    return time.perf_counter() - clock


def stable(record: dict) -> dict:
    return {k: v for k, v in record.items() if k not in ("timings", "worker")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--session", default="great-belt")
    parser.add_argument("--points", type=int, default=8)
    parser.add_argument("--design", default="section", choices=("section", "diagonal", "fe"))
    parser.add_argument("--speeds", default="50:80:2", help="design speeds (m/s)")
    parser.add_argument("--stability-speeds", default="0:100:1", help="open-loop sweep (m/s)")
    parser.add_argument("--model", default="fe", choices=("fe", "section"))
    args = parser.parse_args()
    if args.points < 8:
        parser.error("--points must be >= 8")

    import distributed
    from distributed import Client

    base, _ = read_session_data(args.session)
    varies = grid(args.points)
    settings = normalize_settings(
        {
            "design": args.design,
            "speeds": args.speeds,
            "stability_speeds": args.stability_speeds,
            "model": args.model,
        }
    )
    plan = plan_study(base, varies, settings)
    n = len(plan.points)
    print(f"study: {n} points ({', '.join(varies)}), design {args.design}, stability {args.model}")
    print(
        f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}, "
        f"dask.distributed {distributed.__version__}"
    )

    # 1. the baseline: run_point in a plain loop, in this process
    run_point(plan.points[0].data, settings)  # warm this process (imports, caches)
    clock = time.perf_counter()
    loop = [run_point(p.data, settings, params=p.params) for p in plan.points]
    t_loop = time.perf_counter() - clock
    compute = sum(r["timings"]["total_s"] for r in loop)
    print(f"\ndirect loop of run_point      {t_loop:8.2f} s   {t_loop / n:6.3f} s/point")

    folder = Path(tempfile.mkdtemp(prefix="flaptui-study-bench-"))
    clock = time.perf_counter()
    direct = run_study(base, varies, settings, out_path=folder / "direct.jsonl", direct=True)
    t_direct = time.perf_counter() - clock
    print(f"run_study(direct=True)        {t_direct:8.2f} s   {t_direct / n:6.3f} s/point")
    reference = [stable(r) for r in direct.points]

    runs: dict[int, float] = {}
    inside: dict[int, float] = {}  # compute time measured inside run_point on the workers
    for workers in (1, 2):
        clock = time.perf_counter()
        cluster = local_cluster(workers)
        client = Client(cluster, set_as_default=False)
        t_start = time.perf_counter() - clock
        clock = time.perf_counter()
        imports = client.run(warm)
        t_warm = time.perf_counter() - clock
        try:
            clock = time.perf_counter()
            result = run_study(
                base, varies, settings, out_path=folder / f"w{workers}.jsonl", client=client
            )
            t_run = time.perf_counter() - clock
        finally:
            clock = time.perf_counter()
            client.close()
            cluster.close()
            t_close = time.perf_counter() - clock
        same = [stable(r) for r in result.points] == reference
        runs[workers] = t_run
        inside[workers] = sum(r["timings"]["total_s"] for r in result.points)
        print(
            f"\n{workers} worker(s): cluster start {t_start:.2f} s, warm-up {t_warm:.2f} s "
            f"(engine import {max(imports.values()):.2f} s), close {t_close:.2f} s"
        )
        print(
            f"  study                       {t_run:8.2f} s   {t_run / n:6.3f} s/point"
            f"   records identical to direct: {same}"
        )
        print(f"  compute inside run_point    {inside[workers]:8.2f} s   (sum over points)")
        if not same:
            keys = sorted(
                {
                    k
                    for got, want in zip(result.points, reference, strict=True)
                    for k in want
                    if stable(got).get(k) != want[k]
                }
            )
            raise SystemExit(
                f"records differ from the direct run in {', '.join(keys)} "
                "(was core/ edited during the run?)"
            )

    overhead = (runs[1] - t_loop) / n
    dispatch = (runs[1] - inside[1]) / n
    print("\nsummary")
    print(f"  compute per point (in run_point)        {compute / n:.3f} s")
    print(f"  speed-up 2 workers over 1               {runs[1] / runs[2]:.2f}x")
    print(f"  speed-up 2 workers over the direct loop {t_loop / runs[2]:.2f}x")
    print(f"  scheduling overhead per point (1 worker vs loop) {overhead * 1000:+.0f} ms")
    print(f"    of which outside run_point (dispatch, results) {dispatch * 1000:+.0f} ms")
    per_file = (t_direct - t_loop) / n * 1000
    print(f"  results file per point (direct study vs loop)    {per_file:+.1f} ms")


if __name__ == "__main__":
    main()
