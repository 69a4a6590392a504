"""Parameter studies: the grid, one point, the results file, and runs on Dask.

Every point here uses the section design and the section stability model
over a few speeds, about 0.2-0.4 s each.  The Dask tests start real worker
processes (a local cluster, and a scheduler plus a worker as separate
processes on 127.0.0.1); every process they start is killed in a teardown.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from core.control.limit_search import Probe
from core.errors import InputError, NumericalError
from core.session import validate
from core.study import (
    BLAS_ENV,
    ResultsFile,
    append_record,
    blas_threads,
    check_grid,
    default_results_path,
    expand_grid,
    grid_error,
    latest_records,
    load_study,
    local_cluster,
    normalize_settings,
    parse_vary,
    point_fingerprint,
    read_records,
    resolve_settings,
    run_point,
    run_study,
    study_fingerprint,
)

ROOT = Path(__file__).resolve().parents[2]

#: Fast settings: section design and section stability, few speeds.
FAST = {
    "design": "section",
    "speeds": "50:80:5",
    "stability_speeds": "0:100:5",
    "model": "section",
    "target_gamma": 1.3,
}
GRID = ["flaps.trail_width=2,3", "flaps.lead_width=2,3"]
BIG_GRID = ["flaps.trail_width=2,2.5,3", "flaps.lead_width=2,2.5,3,3.5"]
VOLATILE = ("timings", "worker")


def stable(record: dict) -> dict:
    """A record without what differs from run to run (times, process)."""
    return {k: v for k, v in record.items() if k not in VOLATILE}


def assert_same_records(got: list[dict], want: list[dict]) -> None:
    assert [r["index"] for r in got] == [r["index"] for r in want]
    for a, b in zip(got, want, strict=True):
        assert stable(a) == stable(b), (a["params"], b["params"])


def child_env() -> dict[str, str]:
    """Environment of a child Python that must import this checkout's `core`."""
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    return {**os.environ, **BLAS_ENV, "PYTHONPATH": path}


def kill_group(proc: subprocess.Popen, sig: int = signal.SIGKILL) -> None:
    """Kill a child started with ``start_new_session=True`` and its whole group."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, sig)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=10)
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline:  # the group's other members (workers)
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            return
        time.sleep(0.05)


@pytest.fixture(scope="module")
def base(great_belt_data) -> dict:
    return json.loads(json.dumps(great_belt_data))


@pytest.fixture(scope="module")
def reference(base, tmp_path_factory) -> dict[str, list[dict]]:
    """The direct (in-process loop) results of GRID and BIG_GRID."""
    folder = tmp_path_factory.mktemp("reference")
    return {
        "grid": run_study(base, GRID, FAST, out_path=folder / "g.jsonl", direct=True).points,
        "big": run_study(base, BIG_GRID, FAST, out_path=folder / "b.jsonl", direct=True).points,
    }


# --------------------------------------------------------------------------
# The grid
# --------------------------------------------------------------------------


def test_parse_vary_types_values_by_the_schema():
    assert parse_vary("flaps.count=5,11,19") == ("flaps.count", [5, 11, 19])
    _, values = parse_vary("flaps.count=5,11,19")
    assert all(type(v) is int for v in values)
    assert parse_vary("bridge.cables.stretch=shared,per-span") == (
        "bridge.cables.stretch",
        ["shared", "per-span"],
    )
    assert parse_vary("flaps.coverage=null,0.5") == ("flaps.coverage", [None, 0.5])
    assert parse_vary("flaps.integral=true,false") == ("flaps.integral", [True, False])
    assert parse_vary(" flaps.lead_width = 2, 3 ") == ("flaps.lead_width", [2.0, 3.0])
    assert parse_vary("bridge.spans=500,1600,500;535,1624,535") == (
        "bridge.spans",
        [[500.0, 1600.0, 500.0], [535.0, 1624.0, 535.0]],
    )
    # an integer written 5.0 is the integer 5 (same point, same fingerprint)
    assert parse_vary("flaps.count=5.0,7") == ("flaps.count", [5, 7])


def test_parse_vary_ranges_are_inclusive():
    assert parse_vary("flaps.count=5:19:7") == ("flaps.count", [5, 12, 19])
    assert parse_vary("flaps.count=1:3") == ("flaps.count", [1, 2, 3])
    assert parse_vary("flaps.count=1:9:4,19") == ("flaps.count", [1, 5, 9, 19])
    _, values = parse_vary("aero.rho=1.0:1.3:0.1")
    assert values == [1.0, 1.1, 1.2, 1.3]
    _, values = parse_vary("flaps.coverage=0.1:0.35:0.1")
    assert values == [0.1, 0.2, 0.3]  # stop not on the step grid: the last value below it


@pytest.mark.parametrize(
    ("text", "path", "fragment"),
    [
        ("flaps.cnt=1,2", "flaps.cnt", "unknown key"),
        ("bogus=1", "bogus", "unknown key"),
        ("flaps=1", "flaps", "is a block"),
        ("name=a,b", "name", "cannot be varied"),
        ("flaps.count", "flaps.count", "KEY=V1,V2"),
        ("flaps.count=", "flaps.count", "no values"),
        ("flaps.count=1,,2", "flaps.count", "empty value"),
        ("flaps.count=1:5:0", "flaps.count", "step must be > 0"),
        ("flaps.count=5:1:1", "flaps.count", "stop must be >= start"),
        ("flaps.count=1.5:3", "flaps.count", "integers"),
        ("flaps.count=1:2:3:4", "flaps.count", "start:stop:step"),
        ("aero.rho=a:b", "aero.rho", "needs numbers"),
        ("flaps.count=3,1:5", "flaps.count", "twice"),
        ("flaps.count=1:100000", "flaps.count", "at most"),
    ],
)
def test_parse_vary_errors_name_the_key(text, path, fragment):
    with pytest.raises(InputError) as info:
        parse_vary(text)
    assert info.value.paths == [path]
    assert fragment in str(info.value)


def test_expand_grid_is_the_cartesian_product_in_a_stable_order(base):
    points = expand_grid(base, ["flaps.count=5,11", "bridge.cables.stretch=shared,per-span"])
    assert [p.index for p in points] == [0, 1, 2, 3]
    assert [p.params for p in points] == [
        {"flaps.count": 5, "bridge.cables.stretch": "shared"},
        {"flaps.count": 5, "bridge.cables.stretch": "per-span"},
        {"flaps.count": 11, "bridge.cables.stretch": "shared"},
        {"flaps.count": 11, "bridge.cables.stretch": "per-span"},
    ]
    assert all(p.valid and p.session is not None for p in points)
    assert points[1].session.flaps.count == 5
    assert points[1].session.bridge.cables.stretch == "per-span"
    assert points[1].data["flaps"]["count"] == 5  # plain data, block created
    assert "results" not in points[0].data
    assert "flaps" not in base  # the base is not touched
    again = expand_grid(base, [("flaps.count", [5, 11]), "bridge.cables.stretch=shared,per-span"])
    assert [p.data for p in again] == [p.data for p in points]
    assert [p.label for p in points][:1] == ['flaps.count=5, bridge.cables.stretch="shared"']


def test_expand_grid_without_variations_is_the_base(base):
    (point,) = expand_grid(base, [])
    assert point.params == {} and point.label == "base" and point.valid


def test_a_key_varied_twice_is_an_error(base):
    with pytest.raises(InputError) as info:
        expand_grid(base, ["flaps.count=5,11", "flaps.count=19"])
    assert info.value.paths == ["flaps.count"]


def test_invalid_points_are_reported_each_with_its_problem(base):
    points = expand_grid(base, ["flaps.count=0,5", "flaps.lead_width=3,30"])
    problems = check_grid(points)
    assert [g.index for g in problems] == [0, 1, 3]
    by_index = {g.index: g for g in problems}
    assert [p.path for p in by_index[0].problems] == ["flaps.count"]
    assert [p.path for p in by_index[3].problems] == ["flaps.trail_width"]
    assert "point 3 (flaps.count=5, flaps.lead_width=30.0)" in str(by_index[3])
    error = grid_error(problems)
    assert error.paths == ["flaps.count", "flaps.count", "flaps.trail_width"]
    assert "[point 0: flaps.count=0, flaps.lead_width=3.0]" in str(error)


def test_check_grid_catches_what_the_design_would_reject(base):
    points = expand_grid(
        base, ["flaps.count=11,500", "aero.theory=thin-aerofoil,flutter-derivatives"]
    )
    problems = {
        g.index: [p.path for p in g.problems] for g in check_grid(points, {"design": "fe"})
    }
    # 500 flaps do not fit the 41 main-span elements (refused with the session itself,
    # whatever the design); flutter derivatives have no flap loads
    assert problems == {1: ["aero.theory"], 2: ["flaps.count"], 3: ["flaps.count"]}
    assert [g.index for g in check_grid(points, {"design": "section"})] == [1, 2, 3]


def test_nothing_runs_when_a_point_is_invalid(base, tmp_path):
    calls = []

    def task(data, settings, *, params):
        calls.append(params)
        return run_point(data, settings, params=params)

    out = tmp_path / "s.study.jsonl"
    with pytest.raises(InputError) as info:
        run_study(base, ["flaps.count=0,5,-1"], FAST, out_path=out, direct=True, task=task)
    assert info.value.paths == ["flaps.count", "flaps.count"]
    assert calls == [] and not out.exists()


def test_settings_are_checked_and_resolved(great_belt):
    settings = normalize_settings({"design": "fe", "speeds": "50:60:5", "target_gamma": 4})
    assert settings["speeds"] == [50.0, 55.0, 60.0] and settings["target_gamma"] == 4.0
    assert settings["model"] is None and settings["stability_speeds"] is None
    resolved = resolve_settings(great_belt, settings)
    assert resolved["model"] == "fe"  # the bridge, whatever analysis.model says
    assert resolved["stability_speeds"] == great_belt.analysis.speeds.values()
    assert resolved["gamma_factor"] == great_belt.control.gamma_factor
    assert normalize_settings({"speeds": [60, 50, 50]})["speeds"] == [50.0, 60.0]
    for bad, path in [
        ({"desing": "fe"}, "desing"),
        ({"design": "wing"}, "design"),
        ({"target_gamma": 0.5}, "target_gamma"),
        ({"speeds": "0:80:5"}, "speeds"),
        ({"speeds": "fast"}, "speeds"),
        ({"model": "cfd"}, "model"),
    ]:
        with pytest.raises(InputError) as info:
            normalize_settings(bad)
        assert info.value.paths == [path], bad
    with pytest.raises(InputError) as info:
        normalize_settings({"design": "fe"}, ["control.design"])
    assert "control.design is varied" in str(info.value)
    with pytest.raises(InputError):
        normalize_settings({"speeds": "50:80:5"}, ["control.speeds.stop"])


def test_fingerprints(base, great_belt):
    resolved = resolve_settings(great_belt, normalize_settings(FAST))
    fp = point_fingerprint(great_belt, resolved)
    # the name and stored results are not parameters
    renamed = validate({**base, "name": "other", "results": {"x": {}}})
    assert point_fingerprint(renamed, resolved) == fp
    assert point_fingerprint(great_belt, {**resolved, "target_gamma": 2.0}) != fp
    one = study_fingerprint(base, GRID, FAST)
    assert study_fingerprint(base, GRID, dict(FAST)) == one
    assert study_fingerprint(base, GRID[:1], FAST) != one
    assert study_fingerprint(base, GRID, {**FAST, "design": "fe"}) != one


# --------------------------------------------------------------------------
# One point
# --------------------------------------------------------------------------


def test_run_point_gives_the_record(base, great_belt):
    record = run_point(base, FAST, params={"flaps.count": 11})
    json.dumps(record, allow_nan=False)
    assert record["status"] == "ok" and record["error"] is None
    assert record["params"] == {"flaps.count": 11}
    assert record["speeds"] == [50.0, 55.0, 60.0, 65.0, 70.0, 75.0, 80.0]
    # the target speed is searched: gamma at the design speeds the search needed only
    evaluated = record["evaluated"]
    assert evaluated and set(evaluated) <= set(record["speeds"]) and len(evaluated) < 7
    for u, g in zip(record["speeds"], record["gamma"], strict=True):
        assert (g is not None and g > 1) if u in evaluated else g is None
    # the section flutter speed of the Great Belt section (docs/validation.md: ~77 m/s)
    assert 70 < record["flutter"] < 85
    assert record["divergence"] is None or record["divergence"] > record["flutter"]
    # gamma passes 1.3 between 70 and 75 m/s, bisected to 0.1 m/s
    assert record["target_kind"] == "bisection"
    assert 70 < record["target_speed"] < 75 and "bisection" in record["target_note"]
    assert record["target_gamma"] == 1.3
    resolved = resolve_settings(great_belt, normalize_settings(FAST))
    assert record["fingerprint"] == point_fingerprint(great_belt, resolved)
    assert record["blas_threads"] == 1  # numpy's and scipy's OpenBLAS, limited
    assert record["timings"]["total_s"] > 0
    # the same data and settings give the same numbers
    again = run_point(base, FAST, params={"flaps.count": 11})
    assert stable(again) == stable(record)


def test_run_point_records_failures(base, monkeypatch):
    bad = json.loads(json.dumps(base))
    bad["flaps"] = {"count": 0}
    record = run_point(bad, FAST)
    assert record["status"] == "failed" and record["error_kind"] == "input"
    assert "flaps.count" in record["error"] and record["fingerprint"]

    import core.control as robust  # the study looks the design functions up here

    def no_controller(*args, **kwargs):
        raise NumericalError("Riccati failed")

    monkeypatch.setattr(robust, "search_limits", no_controller)
    record = run_point(base, FAST)
    assert record["status"] == "failed" and record["error_kind"] == "numerical"
    assert record["error"] == "design: Riccati failed"
    assert record["flutter"] is not None  # the stability part survives

    def broken(*args, **kwargs):
        raise ZeroDivisionError("oops")

    monkeypatch.setattr(robust, "search_limits", broken)
    record = run_point(base, FAST)
    assert record["error_kind"] == "error" and "ZeroDivisionError: oops" in record["error"]
    assert "ZeroDivisionError" in record["traceback"]

    def unstable(session, requests, searches, **kwargs):
        for search in searches:  # no stabilising controller at any speed asked
            while not search.done:
                for speed, _ in search.wanted():
                    search.record(Probe(speed, False, None, None, None, "index"))
        return 0

    monkeypatch.setattr(robust, "search_limits", unstable)
    record = run_point(base, FAST)
    assert record["status"] == "failed" and record["error_kind"] == "numerical"
    assert "no stabilising controller" in record["error"]
    assert record["gamma"] == [None] * 7 and record["target_speed"] is None


def test_blas_threads_limit_and_restore():
    import numpy as np
    from threadpoolctl import threadpool_info, threadpool_limits

    from core.threads import current_blas_threads

    np.dot(np.ones((4, 4)), np.ones(4))  # numpy's OpenBLAS is loaded
    assert any(i["user_api"] == "blas" for i in threadpool_info())
    with threadpool_limits(limits=2, user_api="blas"):
        env = os.environ.get("OPENBLAS_NUM_THREADS")
        with blas_threads(1):
            assert os.environ["OPENBLAS_NUM_THREADS"] == "1"  # for the child processes
            assert current_blas_threads() == 1
        assert current_blas_threads() == min(2, os.cpu_count() or 1)
        assert os.environ.get("OPENBLAS_NUM_THREADS") == env


# --------------------------------------------------------------------------
# The results file
# --------------------------------------------------------------------------


def test_read_records_ignores_a_truncated_last_line(tmp_path):
    path = tmp_path / "r.jsonl"
    assert read_records(path) == []
    path.write_text('{"fingerprint": "a", "status": "ok"}\nnot json\n\n[1]\n{"fingerprint": "b"')
    assert read_records(path) == [{"fingerprint": "a", "status": "ok"}]
    # a resume cuts the fragment off before appending
    with ResultsFile(path, fresh=False) as results:
        results.append({"fingerprint": "c", "status": "ok"})
    assert path.read_text().endswith('[1]\n{"fingerprint":"c","status":"ok"}\n')
    assert [r["fingerprint"] for r in read_records(path)] == ["a", "c"]


def test_results_file_appends_whole_lines_and_is_locked(tmp_path):
    path = tmp_path / "r.jsonl"
    path.write_text("old\n")
    with ResultsFile(path, fresh=True) as results:
        assert path.read_text() == "old\n"  # emptied when the first point runs
        results.begin()
        assert path.read_text() == ""
        with pytest.raises(InputError, match="in use by another running study"):
            ResultsFile(path, fresh=False)
        for i in range(3):
            results.append({"fingerprint": str(i), "status": "ok", "x": [1.5, None]})
    lines = path.read_text().splitlines()
    assert [json.loads(line)["fingerprint"] for line in lines] == ["0", "1", "2"]
    with pytest.raises(ValueError):
        fd = os.open(path, os.O_WRONLY | os.O_APPEND)
        try:
            append_record(fd, {"bad": float("nan")})
        finally:
            os.close(fd)
    assert len(read_records(path)) == 3


def test_latest_record_of_a_fingerprint_wins():
    records = [
        {"fingerprint": "a", "status": "failed", "error_kind": "worker"},
        {"fingerprint": "b", "status": "ok"},
        {"fingerprint": "a", "status": "ok"},
    ]
    assert {k: v["status"] for k, v in latest_records(records).items()} == {"a": "ok", "b": "ok"}


def test_default_results_path(tmp_path, monkeypatch):
    assert default_results_path(tmp_path / "bridge.json") == tmp_path / "bridge.study.jsonl"
    from core.session import bundled_path

    monkeypatch.chdir(tmp_path)
    assert default_results_path(bundled_path("great-belt")) == tmp_path / "great-belt.study.jsonl"


# --------------------------------------------------------------------------
# Direct studies: resume and cancel
# --------------------------------------------------------------------------


def test_direct_study_writes_one_record_per_point(base, tmp_path, reference):
    seen = []
    out = tmp_path / "s.jsonl"
    result = run_study(
        base, GRID, FAST, out_path=out, direct=True, progress=lambda *a: seen.append(a)
    )
    assert_same_records(result.points, reference["grid"])
    assert seen[0] == (0, 0, 0, 4) and seen[-1] == (4, 0, 0, 4)
    records = read_records(out)
    assert len(records) == 4 and len({r["fingerprint"] for r in records}) == 4
    data = result.to_dict()
    json.dumps(data, allow_nan=False)
    assert data["varied"] == ["flaps.trail_width", "flaps.lead_width"]
    assert data["fingerprint"] == study_fingerprint(base, GRID, FAST)
    assert data["complete"] and data["total"] == 4 and data["failed"] == 0
    for point in data["points"]:
        assert {"params", "flutter", "divergence", "target_speed", "gamma", "speeds"} <= set(point)
        assert point["status"] in ("ok", "failed") and "error" in point
    # the flap widths reach the design: every point has its own gamma curve
    assert len({tuple(p["gamma"]) for p in data["points"]}) == 4
    loaded = load_study(base, GRID, FAST, out_path=out)
    assert_same_records(loaded.points, result.points)
    assert loaded.reused == 4 and loaded.complete


def test_resume_reuses_points_across_grids(base, tmp_path, reference):
    out = tmp_path / "s.jsonl"
    first = run_study(base, ["flaps.trail_width=2,3"], FAST, out_path=out, direct=True)
    # the grid grows: the two points done are the same parameters, with another index
    calls = []

    def task(data, settings, *, params):
        calls.append(params)
        return run_point(data, settings, params=params)

    second = run_study(base, GRID, FAST, out_path=out, direct=True, resume=True, task=task)
    assert second.reused == 2 and second.computed == 2 and len(calls) == 2
    assert_same_records(second.points, reference["grid"])
    kept = {r["fingerprint"] for r in first.points}
    assert kept <= {r["fingerprint"] for r in second.points}
    assert len(read_records(out)) == 4
    # with overwrite the file starts again (without resume or overwrite: refused,
    # tests/core/test_study_safety.py)
    third = run_study(base, GRID[:1], FAST, out_path=out, direct=True, overwrite=True)
    assert third.reused == 0 and len(read_records(out)) == 2


def test_cancel_keeps_what_is_done_and_resume_completes(base, tmp_path, reference):
    out = tmp_path / "s.jsonl"
    cancel = threading.Event()

    def progress(done, running, failed, total):
        if done >= 2:
            cancel.set()

    result = run_study(
        base, GRID, FAST, out_path=out, direct=True, progress=progress, cancel=cancel
    )
    assert result.cancelled and not result.complete
    assert result.done == 2 and len(result.pending) == 2
    assert len(read_records(out)) == 2
    assert result.to_dict()["pending"] == [p["params"] for p in reference["grid"][2:]]
    rest = run_study(base, GRID, FAST, out_path=out, direct=True, resume=True)
    assert rest.reused == 2 and rest.computed == 2 and rest.complete
    assert_same_records(rest.points, reference["grid"])


def test_failed_points_are_recorded_and_the_study_goes_on(base, tmp_path, monkeypatch):
    import core.control as robust  # the study looks the design functions up here

    out = tmp_path / "s.jsonl"
    varies = ["aero.rho=1.225,1.3", "flaps.trail_width=2,3"]
    real = robust.search_limits

    def flaky(session, *args, **kwargs):
        if session.aero.rho == 1.3:
            raise NumericalError("no controller")
        return real(session, *args, **kwargs)

    monkeypatch.setattr(robust, "search_limits", flaky)
    result = run_study(base, varies, FAST, out_path=out, direct=True)
    assert [p["status"] for p in result.points] == ["ok", "ok", "failed", "failed"]
    assert result.points[2]["error"] == "design: no controller"
    assert result.failed == 2 and result.complete
    # a failure of the point itself is final: a resume does not run it again
    again = run_study(base, varies, FAST, out_path=out, direct=True, resume=True)
    assert again.reused == 4 and again.computed == 0
    # unless asked to
    monkeypatch.setattr(robust, "search_limits", real)
    again = run_study(
        base, varies, FAST, out_path=out, direct=True, resume=True, retry_failed=True
    )
    assert again.reused == 2 and again.computed == 2 and again.failed == 0
    assert len(read_records(out)) == 6
    assert len(latest_records(read_records(out))) == 4


# --------------------------------------------------------------------------
# Dask
# --------------------------------------------------------------------------


def test_importing_the_study_module_pulls_in_no_dask():
    code = "import sys, core.study; assert 'distributed' not in sys.modules, 'distributed'"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT, env=child_env())


@pytest.fixture(scope="module")
def local_client():
    """A 2-worker local cluster that gives up on a task after one worker death."""

    import dask
    from distributed import Client

    # the first death of a worker fails its tasks at once (no retry on another worker)
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster = local_cluster(2)
    client = Client(cluster, set_as_default=False)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def test_local_cluster_gives_the_direct_results(base, tmp_path, reference):
    seen = []
    out = tmp_path / "s.jsonl"
    result = run_study(
        base, GRID, FAST, out_path=out, workers=2, progress=lambda *a: seen.append(a)
    )
    assert_same_records(result.points, reference["grid"])
    assert result.mode == "dask" and result.workers == 2 and not result.notes
    assert result.scheduler.startswith("tcp://127.0.0.1:")
    assert seen[-1] == (4, 0, 0, 4) and max(a[1] for a in seen) <= 2
    assert {r["worker"] for r in result.points} != {f"{socket.gethostname()}:{os.getpid()}"}
    assert all(r["blas_threads"] == 1 for r in result.points)
    assert sorted(r["fingerprint"] for r in read_records(out)) == sorted(
        r["fingerprint"] for r in reference["grid"]
    )


def test_a_worker_that_dies_is_recorded_and_retried(base, tmp_path, reference, local_client):
    out = tmp_path / "s.jsonl"

    def crashing(data, settings, *, params):
        from core.study import run_point

        if params == {"flaps.trail_width": 2.0, "flaps.lead_width": 3.0}:
            os._exit(3)  # the worker process dies mid-task
        return run_point(data, settings, params=params)

    result = run_study(base, GRID, FAST, out_path=out, client=local_client, task=crashing)
    assert result.complete and 1 <= result.failed < 4
    dead = result.points[1]
    assert dead["status"] == "failed" and dead["error_kind"] == "worker"
    assert "worker died" in dead["error"]
    assert dead["fingerprint"] == reference["grid"][1]["fingerprint"]
    # the others are done, or died with the worker they were assigned to (with few
    # points Dask assigns every task up front; allowed-failures 0 gives no retry here)
    for got, want in zip(result.points, reference["grid"], strict=True):
        if got["status"] == "ok":
            assert stable(got) == stable(want)
        else:
            assert got["error_kind"] == "worker"
    failed = result.failed
    # a resume runs the failed points again (on the same cluster), nothing else
    again = run_study(base, GRID, FAST, out_path=out, client=local_client, resume=True)
    assert again.reused == 4 - failed and again.computed == failed and again.failed == 0
    assert_same_records(again.points, reference["grid"])
    assert len(read_records(out)) == 4 + failed


def test_cancel_on_dask_keeps_what_is_done(base, tmp_path, reference, local_client):
    out = tmp_path / "s.jsonl"
    cancel = threading.Event()

    def progress(done, running, failed, total):
        if done >= 1:
            cancel.set()

    result = run_study(
        base,
        BIG_GRID,
        FAST,
        out_path=out,
        client=local_client,
        progress=progress,
        cancel=cancel,
    )
    assert result.cancelled and 1 <= result.done < 12
    assert [stable(p) for p in result.points] == [
        stable(reference["big"][p["index"]]) for p in result.points
    ]
    assert len(read_records(out)) == result.done
    # the cluster is still usable and nothing cancelled was recorded as failed
    assert result.failed == 0
    assert local_client.submit(sum, [1, 2]).result() == 3


@pytest.fixture
def scheduler_address(tmp_path):
    """A `dask scheduler` and one `dask worker` as separate processes on 127.0.0.1."""
    env = child_env()
    file = tmp_path / "scheduler.json"
    log = open(tmp_path / "dask.log", "wb")  # noqa: SIM115 - closed in the finally
    procs = []
    try:
        procs.append(
            subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                 "--port", "0", "--no-dashboard", "--scheduler-file", str(file)],
                env=env, cwd=tmp_path, stdout=log, stderr=log, start_new_session=True,
            )
        )  # fmt: skip
        deadline = time.monotonic() + 60
        while not (file.exists() and file.stat().st_size):
            assert time.monotonic() < deadline, "the scheduler did not start"
            assert procs[0].poll() is None, "the scheduler exited"
            time.sleep(0.1)
        address = json.loads(file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(
            subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                 "--nworkers", "1", "--host", "127.0.0.1", "--no-dashboard"],
                env=env, cwd=tmp_path, stdout=log, stderr=log, start_new_session=True,
            )
        )  # fmt: skip
        from distributed import Client

        with Client(address, timeout="30s", set_as_default=False) as client:
            client.wait_for_workers(1, timeout=60)
        yield address
    finally:
        for proc in reversed(procs):
            kill_group(proc, signal.SIGTERM)
            kill_group(proc)
        log.close()


def test_study_on_an_existing_scheduler(base, tmp_path, reference, scheduler_address, monkeypatch):
    out = tmp_path / "s.jsonl"
    result = run_study(base, GRID, FAST, out_path=out, scheduler=scheduler_address)
    assert result.scheduler == scheduler_address and result.workers == 1
    assert_same_records(result.points, reference["grid"])
    assert len({r["worker"] for r in result.points}) == 1
    assert all(r["blas_threads"] == 1 for r in result.points)
    # the same scheduler through the environment variable
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", scheduler_address)
    again = run_study(base, GRID[:1], FAST, out_path=tmp_path / "t.jsonl")
    assert again.scheduler == scheduler_address
    # flaps.lead_width stays at the session's 3 m: reference points 1 and 3
    assert [p["gamma"] for p in again.points] == [reference["grid"][i]["gamma"] for i in (1, 3)]


def test_unreachable_scheduler_is_an_input_error(base, tmp_path, monkeypatch):
    monkeypatch.setattr("core.study.cluster.CONNECT_TIMEOUT", 1.0)
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]  # nothing listens once closed
    out = tmp_path / "s.jsonl"
    out.write_text('{"fingerprint": "old", "status": "ok"}\n')
    with pytest.raises(InputError, match="cannot connect"):  # overwrite: nothing finished kept
        run_study(
            base, GRID, FAST, out_path=out, scheduler=f"tcp://127.0.0.1:{port}", overwrite=True
        )
    assert len(read_records(out)) == 1  # the previous results are still there


KILLED_STUDY = """
import json, sys
from core.study import run_study
base = json.loads(sys.argv[1])
run_study(base, json.loads(sys.argv[2]), json.loads(sys.argv[3]), out_path=sys.argv[4], workers=2)
"""


@pytest.mark.slow
def test_a_killed_study_resumes_without_recomputing(base, tmp_path, reference, local_client):
    out = tmp_path / "s.study.jsonl"
    proc = subprocess.Popen(
        [sys.executable, "-c", KILLED_STUDY, json.dumps(base), json.dumps(BIG_GRID),
         json.dumps(FAST), str(out)],
        cwd=ROOT, env=child_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        start_new_session=True,  # its own process group: the study and its workers
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while not read_records(out):
            assert proc.poll() is None, proc.stderr.read().decode()[-3000:]
            assert time.monotonic() < deadline, "no record within 120 s"
            time.sleep(0.01)
    finally:
        kill_group(proc)  # SIGKILL to the study and its worker processes
        proc.stderr.close()
    raw = out.read_bytes()
    lines = raw.split(b"\n")
    complete = [json.loads(line) for line in lines[:-1]]  # every full line is a record
    assert complete and len(complete) < 12, "the study finished before it was killed"
    done = {r["fingerprint"] for r in complete}
    calls = []
    result = run_study(base, BIG_GRID, FAST, out_path=out, client=local_client, resume=True,
                       progress=lambda *a: calls.append(a))  # fmt: skip
    assert result.reused == len(done) and result.computed == 12 - len(done)
    assert calls[0] == (len(done), 0, 0, 12) and calls[-1] == (12, 0, 0, 12)
    records = [json.loads(line) for line in out.read_text().splitlines()]  # no corrupt line
    assert len(records) == 12 and len({r["fingerprint"] for r in records}) == 12
    assert out.read_bytes().startswith(b"\n".join(lines[:-1]))  # finished points kept as written
    assert_same_records(result.points, reference["big"])
