"""Designs along the wind speed in parallel processes (issue 18): `robust_sweep(workers=2)`
gives what the serial loop gives, in the same order, and a design process sends its
controllers back whole.

The reference is the same function in this process (``workers=1``): the answers, the
notes, the progress lines and the exported files must not depend on the workers.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import threading
import time

import numpy as np
import pytest

from core.control import design as design_module
from core.control import design_request
from core.control.design import design_at
from core.control.pool import DesignPool, WorkerLost
from core.control.schedule import design_schedule
from core.control.sweep import robust_sweep
from core.errors import Cancelled, NumericalError
from core.session import load_session

SPEEDS = [52.0, 56.0, 60.0, 64.0]


@pytest.fixture(scope="module")
def small():
    """The 2400 m bridge with four aerodynamic modes: a design takes about 0.1 s."""
    return load_session("long-span-2400", ["analysis.aero_modes=4"])[0]


def sweep(session, workers, **kwargs):
    lines: list[tuple[int, int, str]] = []
    result = robust_sweep(
        session,
        design="fe",
        flaps=3,
        speeds=SPEEDS,
        workers=workers,
        progress=lambda done, total, text: lines.append((done, total, text)),
        **kwargs,
    )
    data = result.to_dict()
    data.pop("timings")
    return result, data, lines


def test_two_workers_give_the_serial_answers_files_and_progress(small, tmp_path):
    one, serial, serial_lines = sweep(small, 1, order=6, export_dir=tmp_path / "one")
    two, parallel, parallel_lines = sweep(small, 2, order=6, export_dir=tmp_path / "two")
    assert all(g is not None for g in one.gamma)
    exported = [p.replace("/two/", "/one/") for p in parallel.pop("exported")]
    assert exported == serial.pop("exported")
    assert parallel == serial
    assert parallel_lines == serial_lines
    assert len(one.timings["per_speed_s"]) == len(two.timings["per_speed_s"]) == len(SPEEDS)
    for name in exported:
        if name.endswith(".npz"):
            with np.load(name) as a, np.load(name.replace("/one/", "/two/")) as b:
                assert sorted(a.files) == sorted(b.files)
                for key in ("A", "B", "C", "D"):
                    np.testing.assert_array_equal(a[key], b[key])
    assert multiprocessing.active_children() == []


def test_a_failed_speed_is_the_same_note_in_a_worker(small, monkeypatch):
    real = design_module._synthesise

    def failing(plant, factor, cancel=None):
        if plant.speed == 56.0:
            raise NumericalError("synthesis failed: injected")
        return real(plant, factor, cancel)

    # the workers are forked after this, so they inherit the patch
    monkeypatch.setattr(design_module, "_synthesise", failing)
    _, serial, _ = sweep(small, 1)
    _, parallel, _ = sweep(small, 2)
    assert parallel == serial
    assert serial["gamma"][1] is None and serial["gamma"][0] is not None
    assert any("56 m/s" in n and "injected" in n for n in serial["notes"])


def test_cancel_ends_the_design_processes(small):
    cancel = threading.Event()
    fired: list[float] = []

    def progress(done, total, text):
        if "at 52 m/s" in text and not fired:
            fired.append(time.perf_counter())
            cancel.set()

    with pytest.raises(Cancelled):
        robust_sweep(
            small,
            design="fe",
            flaps=3,
            speeds=[50.0 + i for i in range(30)],
            workers=2,
            progress=progress,
            cancel=cancel,
        )
    assert fired and time.perf_counter() - fired[0] < 2.0
    assert multiprocessing.active_children() == []


def test_a_design_pickles_whole_with_its_systems(small):
    request = design_request(small, design="fe", flaps=3, order=6)
    designed = design_at(small, request, 60.0)
    back = pickle.loads(pickle.dumps(designed))
    assert back.to_dict() == designed.to_dict()
    for name in ("controller", "reduced"):
        a, b = getattr(designed, name), getattr(back, name)
        for key in ("A", "B", "C", "D"):
            np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
        assert a.input_labels == b.input_labels and a.output_labels == b.output_labels
        assert a.state_labels == b.state_labels and b.isctime()
    diagonal = design_at(small, design_request(small, design="diagonal", flaps=3), 50.0)
    back = pickle.loads(pickle.dumps(diagonal))
    assert back.element_controller.nstates == diagonal.element_controller.nstates


# --------------------------------------------------------------------------
# DesignPool.in_order
# --------------------------------------------------------------------------


def slow_square(x: float, cancel) -> float:
    time.sleep(x)  # later calls finish first: the order must still be the calls'
    return x * x


def test_in_order_keeps_the_order_of_the_calls():
    calls = [(0.3,), (0.05,), (0.2,), (0.0,), (0.1,)]
    for workers in (1, 2):
        with DesignPool(workers) as pool:
            assert list(pool.in_order(slow_square, calls)) == [x * x for (x,) in calls]
    assert multiprocessing.active_children() == []


def test_in_order_with_one_worker_runs_each_call_when_the_last_is_taken():
    started: list[int] = []

    def record(i: int, cancel) -> int:
        started.append(i)
        return i

    with DesignPool(1) as pool:
        for i in pool.in_order(record, [(0,), (1,), (2,)]):
            assert started == list(range(i + 1))  # nothing ran ahead of the consumer


# --------------------------------------------------------------------------
# The schedule: its designs and frozen checks in the pool
# --------------------------------------------------------------------------


@pytest.mark.parametrize("given", [None, [60.0, 68.0, 76.0]])
def test_a_schedule_does_not_depend_on_the_workers(given):
    # refine_gamma 1.0 makes some checks fail, so that the refinement splits intervals
    overrides = ["control.schedule.refine_gamma=1.0", "control.schedule.max_designs=9"]
    session = load_session("great-belt", ["analysis.aero_modes=4", *overrides])[0]
    lines: dict[int, list[str]] = {1: [], 2: []}
    made = {
        w: design_schedule(
            session,
            flaps=3,
            speeds=given,
            pointwise=given is not None,  # the pointwise designs once, on the short schedule
            workers=w,
            progress=lambda done, total, text, w=w: lines[w].append(text),
        )
        for w in (1, 2)
    }
    one, two = (made[w].to_dict() for w in (1, 2))
    one.pop("timings"), two.pop("timings")
    assert one == two and lines[1] == lines[2]
    for a, b in zip(made[1].gains, made[2].gains, strict=True):
        np.testing.assert_array_equal(a.F, b.F)
        np.testing.assert_array_equal(a.H, b.H)
    assert len(made[1].checks) >= 2 * session.control.schedule.checks
    if given is None:  # the refinement split intervals (up to max_designs)
        assert len(made[1].gains) == 9
    assert multiprocessing.active_children() == []


def test_margins_do_not_depend_on_the_workers(small):
    from core.control.assessment import run_margins

    speeds = [50.0, 56.0, 62.0, 70.0]
    found = {
        w: run_margins(small, design="fe", flaps=3, speeds=speeds, workers=w).to_dict()
        for w in (1, 2)
    }
    for data in found.values():
        data.pop("timings")
    assert found[1] == found[2]
    assert found[1]["delay_unbounded"][0] and found[1]["delay_margin_s"][1] > 0
    assert all(d is not None for d in found[1]["disk_margin"])
    assert multiprocessing.active_children() == []


def dies_at_one(x: int, cancel) -> int:
    if x == 1:
        os._exit(3)  # a worker killed (out of memory, say)
    return x


@pytest.mark.parametrize("slow", [False, True])
def test_a_dead_worker_is_reported_as_such_whatever_the_timing(slow):
    with pytest.raises(WorkerLost, match="--workers 1"), DesignPool(2) as pool:
        for _ in pool.in_order(dies_at_one, [(0,), (1,), (2,), (3,)]):
            if slow:
                time.sleep(0.5)  # the worker is dead before the result is taken
    assert issubclass(WorkerLost, NumericalError)
    assert multiprocessing.active_children() == []
