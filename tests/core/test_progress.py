"""Every job's progress is honest, its cancel prompt, and the long ones show results as they come.

Progress (`core.progress.Phases`): one constant total for the whole job,
``done`` never decreasing and equal to the total only in the last call.
Cancel: `Cancelled` within 1 s of ``cancel.set()`` (the issue's limit; the
measured latency is printed).  Partial results: the layout study after each
flap count, the study after each point, in the shape of the final result.
The settings are coarse (small bridge models, few speeds) so each test is fast;
the cancel tests use settings that would run for several seconds.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from scipy.sparse.linalg._eigen.arpack.arpack import get_OPinv_matvec

import core.control  # the control stage is loaded here, not inside a timed run
import core.simulation  # noqa: F401
from core.errors import Cancelled
from core.jobs import (
    ControllerRequest,
    LayoutRequest,
    ModesRequest,
    RobustRequest,
    SimulationRequest,
    StabilityRequest,
    StudyRequest,
    run_job,
)
from core.progress import Phases
from core.session import load_session, set_path
from core.structure.assembly import assemble
from core.structure.modes import _inverse, _solve_block

#: A small bridge model: 4 vertical and 4 torsional modes (a 48-state plant).
SMALL = ["analysis.aero_modes=4"]

#: The issue's cancel limit (s).
CANCEL_LIMIT = 1.0


def session(*overrides: str):
    return load_session("great-belt", overrides)[0]


class Recorder:
    """A progress callback that keeps every call."""

    def __init__(self) -> None:
        self.calls: list[tuple[int, int, str]] = []

    def __call__(self, done: int, total: int, text: str) -> None:
        self.calls.append((done, total, text))

    def assert_honest(self) -> None:
        assert self.calls, "no progress reported"
        done = [d for d, _, _ in self.calls]
        totals = {t for _, t, _ in self.calls}
        assert len(totals) == 1, f"the total changed: {sorted(totals)}"
        total = totals.pop()
        assert done == sorted(done), "done went backwards"
        assert done[-1] == total, "the last call is not the whole job"
        assert all(d < total for d in done[:-1]), "full before the end"

    def fraction(self, text: str) -> float:
        """The largest done/total of the calls whose text starts with `text`."""
        return max(d / t for d, t, x in self.calls if x.startswith(text))


# --------------------------------------------------------------------------
# Phases
# --------------------------------------------------------------------------


def test_phases_map_each_part_into_its_share_and_end_only_at_finish():
    record = Recorder()
    phases = Phases(record, [("first", 1.0), ("skipped", 0.0), ("second", 3.0)])
    assert phases.total == 4000
    first = phases.part("first", "a: ")
    first(1, 2, "half")
    first(2, 2, "all")
    phases.report("second", 3, 3, "all of it")  # held below the total
    phases.report("first", 0, 1, "late")  # never backwards
    phases.finish("done")
    phases.finish("again")  # once
    assert record.calls == [
        (500, 4000, "a: half"),
        (1000, 4000, "a: all"),
        (3999, 4000, "all of it"),
        (3999, 4000, "late"),
        (4000, 4000, "done"),
    ]
    quiet = Phases(None, [("x", 1.0)])
    assert quiet.part("x") is None
    quiet.report("x", 1, 1, "")
    quiet.finish()


# --------------------------------------------------------------------------
# Honest progress of every job (coarse settings)
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("job", "overrides", "req"),
    [
        # (the bridge stability, the fe robust design and the layout: tests below)
        ("modes", (), ModesRequest()),
        ("stability", (), StabilityRequest(model="section", speeds="0:100:5")),
        ("robust", (), RobustRequest(speeds="50:80:10")),
        ("robust", SMALL, RobustRequest(design="diagonal", speeds="65:70:5", order=2)),
        ("simulation", SMALL, SimulationRequest(speeds="60,70", duration=5.0)),
        ("controller", SMALL, ControllerRequest(design="fe")),
    ],
    ids=lambda v: v if isinstance(v, str) else None,
)
def test_progress_is_honest(job, overrides, req):
    record = Recorder()
    run_job(job, session(*overrides), req, progress=record)
    record.assert_honest()


def test_the_bar_is_not_full_before_the_last_phase():
    """Seen: robust full during the open loop; stability full before the p-k checks."""
    record = Recorder()
    run_job(
        "robust", session(*SMALL), RobustRequest(design="fe", speeds="50:80:2"), progress=record
    )
    record.assert_honest()
    assert record.fraction("open loop") < 0.6  # 16 designs are the larger part
    record = Recorder()
    run_job("stability", session(), StabilityRequest(speeds="0:100:5"), progress=record)
    record.assert_honest()
    assert any(text.startswith("cross-check") for _, _, text in record.calls)
    assert record.fraction("U = ") < 0.95  # the sweep ends before the checks


def test_the_layout_counts_every_flap_count_and_speed():
    record = Recorder()
    run_job(
        "layout",
        session(*SMALL),
        LayoutRequest(counts="3,5", speeds="60:70:10", full_grid=True, workers=1),
        progress=record,
    )
    record.assert_honest()
    # every grid speed (--full-grid): four designs after the open loop, a larger count's
    # a little longer
    designs = [d for d, _, text in record.calls if "flaps: fe design" in text]
    assert len(designs) == 4
    first, second, third = np.diff(designs)
    assert first < third and abs(second - third) <= 1  # the 5-flap designs share alike
    assert record.fraction("3 flaps") < record.fraction("5 flaps") <= 1


# --------------------------------------------------------------------------
# Cancel within 1 s
# --------------------------------------------------------------------------


def cancel_latency(job, s, request, *, after=0.3, from_call=0) -> float:
    """Seconds from ``cancel.set()`` to the `Cancelled` the job raises; the timer
    sets it `after` s after the start (or after progress call `from_call`)."""
    cancel = threading.Event()
    fired: list[float] = []
    calls: list[str] = []

    def fire() -> None:
        fired.append(time.perf_counter())
        cancel.set()

    timer = threading.Timer(after, fire)

    def progress(done: int, total: int, text: str) -> None:
        calls.append(text)
        if from_call and len(calls) == from_call:
            timer.start()

    if not from_call:
        timer.start()
    try:
        with pytest.raises(Cancelled):
            run_job(job, s, request, progress=progress, cancel=cancel)
    finally:
        timer.cancel()
    assert fired, "the job ended before the cancel"
    latency = time.perf_counter() - fired[0]
    print(f"{job}: cancelled {latency:.3f} s after the set")
    return latency


@pytest.mark.parametrize(
    ("job", "overrides", "req"),
    [
        ("stability", (), StabilityRequest(speeds="0:100:0.25")),
        ("robust", SMALL, RobustRequest(design="fe", speeds="30:80:1")),
        ("robust", SMALL, RobustRequest(design="diagonal", speeds="30:80:1")),
        ("layout", SMALL, LayoutRequest(counts="3,5,7", speeds="40:80:2")),
        ("simulation", SMALL, SimulationRequest(speeds="40,45,50,55,60,65,70", duration=600.0)),
        ("controller", ("analysis.aero_modes=16",), ControllerRequest(design="fe")),
    ],
    ids=lambda v: v if isinstance(v, str) else None,
)
def test_cancel_stops_the_job_within_a_second(job, overrides, req):
    assert cancel_latency(job, session(*overrides), req) < CANCEL_LIMIT


@pytest.mark.parametrize(
    ("job", "req"),
    [
        ("robust", RobustRequest(design="fe", speeds="60:70:10")),  # the layout's too
        ("controller", ControllerRequest(design="fe")),
    ],
    ids=["robust", "controller"],
)
def test_cancel_stops_a_design_between_its_steps(monkeypatch, job, req):
    """Before, a design (1.4-2 s of CPU for the Great Belt bridge) ran to its end."""
    from core.control import design as design_module
    from core.control import indices

    cancel = threading.Event()
    plants, index = design_module._plants, indices.robustness_index
    norms: list[int] = []

    def cancelled_while_built(*args, **kwargs):
        built = plants(*args, **kwargs)
        cancel.set()  # the user cancels while the plant is being built
        return built

    def counted(*args, **kwargs):
        norms.append(1)
        return index(*args, **kwargs)

    monkeypatch.setattr(design_module, "_plants", cancelled_while_built)
    monkeypatch.setattr(indices, "robustness_index", counted)
    monkeypatch.setattr(indices, "central_index", counted)
    with pytest.raises(Cancelled):
        run_job(job, session(*SMALL), req, cancel=cancel)
    assert norms == []  # stopped in the synthesis, before any index


def test_cancel_stops_a_simulation_inside_its_march(monkeypatch):
    """Before, both responses of a speed were marched to the end after the cancel."""
    from core.simulation import response

    cancel = threading.Event()
    march = response._march
    calls: list[int] = []

    def cancelled_at_the_start(*args, **kwargs):
        calls.append(1)
        cancel.set()
        return march(*args, **kwargs)

    monkeypatch.setattr(response, "_march", cancelled_at_the_start)
    request = SimulationRequest(speeds="60,70", duration=600.0)
    with pytest.raises(Cancelled):
        run_job("simulation", session(*SMALL), request, cancel=cancel)
    assert calls == [1]  # the open loop's march stopped; the closed loop never started


def test_cancel_stops_the_modal_analysis_within_a_second():
    """A large eigenproblem (Lanczos) and the mode shapes stop on cancel.  The
    timer starts after the vertical modes: the assembly and a dense block's
    eigenproblem are single steps (0.3-0.7 s of CPU each here)."""
    s = session("bridge.element_length=5", "analysis.mode_count=400")
    latency = cancel_latency("modes", s, ModesRequest(), from_call=2)
    assert latency < CANCEL_LIMIT


def test_cancel_stops_a_large_eigenproblem_between_lanczos_steps():
    model = assemble(session("bridge.element_length=5").bridge)
    lateral = np.flatnonzero(model.dof_kind() == "lateral")
    assert len(lateral) > 1500  # the shift-invert Lanczos path
    K, M = model.K[lateral][:, lateral].tocsc(), model.M[lateral][:, lateral]
    # the operator is eigsh's own K^-1 (its sparse LU), to the last bit
    x = np.random.default_rng(1).standard_normal(K.shape[0])
    own = get_OPinv_matvec(K, M, 0.0, hermitian=True)(x)
    assert np.array_equal(_inverse(K, threading.Event()).matvec(x), own)
    plain, _ = _solve_block(K, M, 20)
    checked, _ = _solve_block(K, M, 20, threading.Event())
    # eigsh starts from a random vector: the frequencies agree to round-off
    np.testing.assert_allclose(checked, plain, rtol=1e-8)
    cancel = threading.Event()
    cancel.set()
    with pytest.raises(Cancelled):
        _solve_block(K, M, 20, cancel)


def test_cancel_stops_a_study_within_a_second(great_belt_data, tmp_path):
    """A study returns what is done (``cancelled``) instead of raising."""
    cancel = threading.Event()
    fired: list[float] = []

    def fire() -> None:
        fired.append(time.perf_counter())
        cancel.set()

    timer = threading.Timer(0.3, fire)

    def progress(done: int, total: int, text: str) -> None:
        if not timer.is_alive() and not fired:
            timer.start()  # once the (in-process) cluster is up: its start is one step

    request = study_request(tmp_path, 15)
    try:
        result = run_job("study", great_belt_data, request, progress=progress, cancel=cancel)
    finally:
        timer.cancel()
    latency = time.perf_counter() - fired[0]
    print(f"study: returned {latency:.3f} s after the set")
    assert result.cancelled and result.pending
    assert latency < CANCEL_LIMIT


# --------------------------------------------------------------------------
# Partial results
# --------------------------------------------------------------------------


def study_request(folder, points: int) -> StudyRequest:
    """A study of `points` trailing-flap widths on one in-process worker thread."""
    widths = ",".join(f"{2 + 0.1 * i:g}" for i in range(points))
    return StudyRequest(
        varies=(f"flaps.trail_width={widths}",),
        design="section",
        speeds="50:80:10",
        out_path=str(folder / "study.jsonl"),
        workers=1,
        threads=True,
    )


@pytest.fixture
def coarse_data(gb_data) -> dict:
    """Great Belt with a coarse stability sweep (the study's open-loop part)."""
    set_path(gb_data, "analysis.speeds.step", 10.0)
    return gb_data


def test_layout_shows_each_flap_count_as_it_finishes():
    parts: list[dict] = []
    result = run_job(
        "layout",
        session(*SMALL),
        LayoutRequest(counts="3,5,7", speeds="65:70:5"),
        partial=parts.append,
    )
    final = result.to_dict()
    assert [len(p["rows"]) for p in parts] == [1, 2, 3]
    # the counts are searched side by side: each partial holds the rows finished so
    # far (in the order given) and the counts still pending
    for p in parts:
        shown = [r["count"] for r in p["rows"]]
        assert shown == sorted(shown, key=[3, 5, 7].index)
        assert sorted(shown + p["pending"]) == [3, 5, 7]
    assert parts[-1]["pending"] == []
    assert all(set(p) == set(final) | {"pending"} for p in parts)
    assert parts[-1]["rows"] == final["rows"]
    first = parts[0]["rows"][0]  # a row does not change once shown
    assert first == next(r for r in final["rows"] if r["count"] == first["count"])
    assert "pending" not in final


def test_study_shows_each_point_as_it_finishes(coarse_data, tmp_path):
    parts: list[dict] = []
    record = Recorder()
    request = study_request(tmp_path, 2)
    result = run_job("study", coarse_data, request, progress=record, partial=parts.append)
    record.assert_honest()  # points done of the total
    final = result.to_dict()
    assert [p["done"] for p in parts] == [1, 2]
    assert [len(p["pending"]) for p in parts] == [1, 0]
    assert all(set(p) == set(final) for p in parts)
    assert parts[-1]["points"] == final["points"]


def test_jobs_without_partial_results_ignore_the_callback():
    parts: list[dict] = []
    run_job("modes", session(), ModesRequest(), partial=parts.append)
    assert parts == []
