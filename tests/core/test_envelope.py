"""The operating envelope (core.envelope).

The design is the Great Belt in 4 modes (48 plant states) with 3 flaps,
scheduled at 60, 68 and 76 m/s (open-loop flutter at 73.5 m/s); the envelope
is assessed at 60-80 m/s, where the end design no longer stabilises the loop
at 80 m/s.  One schedule per design is shared by the tests (module fixtures).

Independent truths: SLICOT's level-set norm (`robustness_index`) for the
index; the closed loop's poles from the separation principle of the observer
form (`separation_spectra`) and every failed loop's state matrix written here;
the closed-loop buffeting response of `run_buffeting` with its own pointwise
design at a design speed (the same controller: the observer form is the
central controller); Davenport's peak factor of the rate spectrum by hand.
"""

from __future__ import annotations

import json
import math
import threading

import numpy as np
import pytest

import core.envelope.analysis as envelope_analysis
from core.buffeting import run_buffeting
from core.buffeting.analysis import BuffetingModel, closed_loop_flaps
from core.control.robustness import closed_loop, robustness_index
from core.control.schedule import design_schedule, separation_spectra
from core.envelope import CRITERIA, RANGE, run_envelope
from core.errors import Cancelled, InputError, NumericalError
from core.session import load_session

SMALL = ["analysis.aero_modes=4", "control.schedule.checks=1"]
DESIGN_SPEEDS = [60.0, 68.0, 76.0]
SPEEDS = [60.0, 64.0, 68.0, 72.0, 76.0, 80.0]
DELAYED = ["actuator.delay_s=0.1", "actuator.pade_order=2"]


def small(*overrides: str):
    return load_session("great-belt", [*SMALL, *overrides])[0]


def grid_envelope(session, **kwargs):
    """The envelope at every speed given, nothing between: the criteria at known speeds
    (the search is tested at the end of the module)."""
    return run_envelope(session, full_grid=True, **kwargs)


@pytest.fixture(scope="module")
def schedule():
    return design_schedule(small(), flaps=3, speeds=DESIGN_SPEEDS)


@pytest.fixture(scope="module")
def base(schedule):
    return grid_envelope(small(), schedule=schedule, speeds=SPEEDS)


@pytest.fixture(scope="module")
def delayed_schedule():
    return design_schedule(small(*DELAYED), flaps=3, speeds=DESIGN_SPEEDS)


def check_invariants(result) -> None:
    """Every criterion holds up to the speed limit, and it is never above a speed
    where the loop is unstable."""
    speeds = result.speeds
    limit = result.speed_limit
    stable = result.criteria["stable"].readings
    for i, speed in enumerate(speeds):
        if limit is not None and speed <= limit:
            assert all(c.readings[i].ok for c in result.criteria.values())
        if not stable[i].ok:
            assert limit is None or limit < speed
    if limit is not None and limit < speeds[-1]:
        after = speeds.index(limit) + 1
        assert result.limited_by in result.to_dict()["limited_by_all"]
        assert not result.criteria[result.limited_by].readings[after].ok


# -- the result and its JSON ------------------------------------------------------


def test_json_keys_finite_and_the_base_envelope(base):
    data = base.to_dict()
    json.dumps(data, allow_nan=False)  # every number finite or null
    for key in (
        "kind",
        "speeds",
        "criteria",
        "speed_limit",
        "limited_by",
        "limited_by_text",
        "open_loop_limit",
        "open_loop_kind",
        "design",
        "flaps",
        "schedule",
        "notes",
        "timings",
    ):
        assert key in data
    assert data["kind"] == "envelope" and data["design"] == "fe" and data["flaps"] == 3
    assert data["speeds"] == SPEEDS
    assert list(data["criteria"]) == list(CRITERIA)
    for entry in data["criteria"].values():
        assert set(entry) == {"values", "limit", "ok", "margin", "reasons", "unit", "rule"}
        for key in ("values", "ok", "margin", "reasons"):
            assert len(entry[key]) == len(SPEEDS)
        assert entry["rule"] in ("at most", "at least")
        # a positive margin is a criterion that holds
        for ok, m in zip(entry["ok"], entry["margin"], strict=True):
            assert m is None or (-1 <= m <= 1 and (m >= 0) == ok)
    assert data["schedule"]["speeds"] == DESIGN_SPEEDS
    # the open-loop limit is the model's flutter speed, below the envelope's
    assert data["open_loop_kind"] == "flutter"
    assert data["open_loop_limit"] == pytest.approx(73.5, abs=0.1)
    check_invariants(base)
    # limited at 76 m/s by the index of the end design (5.5 > 4)
    assert base.speed_limit == 72.0
    assert base.limited_by == "gamma"
    assert "gamma: robustness index" in data["limited_by_text"]
    assert "at 76 m/s" in data["limited_by_text"]
    assert data["criteria"]["flap_rate"]["limit"] is None
    assert data["criteria"]["flap_rate"]["reasons"][0].startswith("no rate limit")


def test_a_criterion_not_evaluable_fails_with_its_reason(base):
    at = SPEEDS.index(80.0)  # the end design no longer stabilises the loop
    assert not base.criteria["stable"].readings[at].ok
    assert base.criteria["stable"].readings[at].value > 0
    data = base.to_dict()["criteria"]
    for name in ("gamma", "delay_margin", "flap_angle"):
        assert data[name]["ok"][at] is False
        assert data[name]["values"][at] is None and data[name]["margin"][at] is None
        assert data[name]["reasons"][at] == "not evaluated: the closed loop is unstable"
    # without a rate limit there is nothing to fail
    assert data["flap_rate"]["ok"][at] is True
    # the failed loops still exist: all of them are unstable
    assert data["single_failure"]["values"][at] == 6.0
    assert "6 of 6 single failures unstable; the worst" in data["single_failure"]["reasons"][at]


def test_a_numerical_failure_counts_as_failed(schedule, monkeypatch):
    real = envelope_analysis.closed_loop_flaps

    def failing(model, controller, speed, **kwargs):
        if speed == 64.0:
            raise NumericalError("singular at one frequency")
        return real(model, controller, speed, **kwargs)

    monkeypatch.setattr(envelope_analysis, "closed_loop_flaps", failing)
    session = small("envelope.failures=false")
    result = grid_envelope(session, schedule=schedule, speeds=[60.0, 64.0, 68.0])
    assert "single_failure" not in result.criteria
    reading = result.criteria["flap_angle"].readings[1]
    assert not reading.ok and not reading.evaluated
    assert "numerical failure (singular at one frequency)" in reading.reason
    assert result.speed_limit == 60.0 and result.limited_by == "flap_angle"


def test_every_criterion_holding_is_limited_by_the_range(schedule):
    result = grid_envelope(small("envelope.failures=false"), schedule=schedule, speeds=[60, 64])
    assert result.speed_limit == 64.0 and result.limited_by == RANGE
    assert "at least" in result.to_dict()["limited_by_text"]


# -- the limit moves the right way -------------------------------------------------


def test_a_smaller_flap_angle_limit_lowers_the_envelope(base, schedule):
    peaks = base.criteria["flap_angle"].readings
    # between the peaks at 64 and 68 m/s: 68 m/s fails now
    limit = math.sqrt(peaks[1].value * peaks[2].value)
    tight = grid_envelope(
        small(f"actuator.max_angle_deg={limit:.6g}"), schedule=schedule, speeds=SPEEDS
    )
    check_invariants(tight)
    assert tight.speed_limit == 64.0 < base.speed_limit
    assert tight.limited_by == "flap_angle"
    assert f"> {limit:.4g} deg (actuator.max_angle_deg) at 68 m/s" in tight.verdict.text
    # below the first peak: no envelope at all
    none = grid_envelope(
        small("actuator.max_angle_deg=0.001", "envelope.failures=false"),
        schedule=schedule,
        speeds=SPEEDS[:2],
    )
    assert none.speed_limit is None and none.limited_by == "flap_angle"
    assert "the lowest speed assessed" in none.verdict.text


def test_a_longer_delay_lowers_the_envelope(base, delayed_schedule):
    # 30 x the delay: 0.02 s without one, 3.02 s with 0.1 s (the margin is 2.5 s at 72 m/s)
    factor = "envelope.delay_factor=30"
    without = grid_envelope(small(factor), schedule=base.schedule, speeds=SPEEDS)
    delayed = grid_envelope(small(factor, *DELAYED), schedule=delayed_schedule, speeds=SPEEDS)
    check_invariants(without)
    check_invariants(delayed)
    assert without.speed_limit == base.speed_limit == 72.0
    assert delayed.speed_limit == 68.0 < without.speed_limit
    assert delayed.limited_by == "delay_margin"
    limit = delayed.criteria["delay_margin"].limit
    assert limit.limit == pytest.approx(30 * 0.1 + 0.02)
    assert "envelope.delay_factor 30 x actuator.delay_s 0.1 s" in delayed.verdict.text


def test_a_larger_delay_factor_lowers_the_envelope(delayed_schedule):
    loose = grid_envelope(small(*DELAYED), schedule=delayed_schedule, speeds=SPEEDS[2:5])
    tight = grid_envelope(
        small("envelope.delay_factor=30", *DELAYED), schedule=delayed_schedule, speeds=SPEEDS[2:5]
    )
    assert loose.speed_limit == 72.0 and tight.speed_limit == 68.0
    # the delay margin is on top of the modelled delay, applied exactly
    assert loose.criteria["delay_margin"].readings[1].reason == "on top of actuator.delay_s 0.1 s"
    # the same loop: only the verdict changed
    assert [r.value for r in loose.criteria["delay_margin"].readings] == [
        r.value for r in tight.criteria["delay_margin"].readings
    ]


def test_fewer_flaps_lower_the_envelope(base):
    session = small()
    fewer = grid_envelope(
        session, schedule=design_schedule(session, flaps=2, speeds=DESIGN_SPEEDS), speeds=SPEEDS
    )
    check_invariants(fewer)
    assert fewer.flaps == 2
    assert fewer.speed_limit == 68.0 < base.speed_limit
    assert fewer.limited_by == "flap_angle"


# -- each criterion against an independent computation -------------------------------


def test_stable_and_gamma_against_the_separation_principle_and_slicot(base, schedule):
    at = SPEEDS.index(72.0)
    A, B, C, D = schedule.model.matrices(72.0)
    F, H = schedule.interpolated_gains(72.0)
    poles = separation_spectra(A, B, C, D, F, H)
    assert base.criteria["stable"].readings[at].value == pytest.approx(poles.real.max(), rel=1e-8)
    K = schedule.controller_at(72.0)
    gamma = robustness_index((A, B, C, D), K)  # SLICOT AB13DD
    assert base.criteria["gamma"].readings[at].value == pytest.approx(gamma, rel=1e-6)


def failed_loop_unstable(plant, controller, flap=None, sensor=None) -> bool:
    """The failed loop's state matrix written out: positive feedback, ``u = Dk y + Ck xk``."""
    A, B, C, D = plant
    Ak, Bk, Ck, Dk = controller
    ins = [j for j in range(B.shape[1]) if flap is None or j // 2 != flap]
    outs = [i for i in range(C.shape[0]) if i != sensor]
    B, C, D = B[:, ins], C[outs], D[np.ix_(outs, ins)]
    Bk, Ck, Dk = Bk[:, outs], Ck[ins], Dk[np.ix_(ins, outs)]
    phi = np.linalg.inv(np.eye(len(outs)) - D @ Dk)  # y = phi (C x + D Ck xk)
    Acl = np.block(
        [
            [A + B @ Dk @ phi @ C, B @ Ck + B @ Dk @ phi @ D @ Ck],
            [Bk @ phi @ C, Ak + Bk @ phi @ D @ Ck],
        ]
    )
    return bool(np.linalg.eigvals(Acl).real.max() >= 0)


@pytest.mark.parametrize("speed", [76.0, 80.0])
def test_single_failures_against_the_failed_loops_written_out(base, schedule, speed):
    plant, K = schedule.model.matrices(speed), schedule.controller_at(speed)
    cases = [{"flap": i} for i in range(3)] + [{"sensor": i} for i in range(3)]
    unstable = sum(failed_loop_unstable(plant, K, **case) for case in cases)
    value = base.criteria["single_failure"].readings[SPEEDS.index(speed)].value
    assert value == unstable


def test_flap_peaks_against_the_buffeting_analysis_at_a_design_speed(base):
    # at a design speed the schedule is the central controller that run_buffeting designs
    session = small("buffeting.closed_loop=true", "buffeting.speeds=68:68:1", "flaps.count=3")
    closed = run_buffeting(session).rows[0]["closed"]
    at = SPEEDS.index(68.0)
    expected = math.degrees(float(np.max(closed.peak_flap)))
    assert base.criteria["flap_angle"].readings[at].value == pytest.approx(expected, rel=1e-3)


def test_flap_rate_peak_is_davenport_of_the_rate_spectrum(base, schedule):
    session = small()
    K = schedule.controller_at(72.0)
    poles = np.linalg.eigvals(np.asarray(closed_loop(schedule.model.matrices(72.0), K).A))
    flaps = [e.index for e in schedule.flapped_elements]
    response = closed_loop_flaps(BuffetingModel(session, "fe"), K, 72.0, flaps=flaps, poles=poles)
    f = response.frequency_hz
    rate = response.flap_spectra * (2 * np.pi * f[:, None]) ** 2
    T = session.buffeting.peak_duration
    for j in range(rate.shape[1]):
        m0 = np.trapezoid(rate[:, j], f)
        m2 = np.trapezoid(f**2 * rate[:, j], f)
        x = math.sqrt(2 * math.log(max(math.sqrt(m2 / m0) * T, math.e)))
        assert response.peak_rate[j] == pytest.approx((x + 0.5772 / x) * math.sqrt(m0), rel=1e-9)
        assert response.rms_rate[j] == pytest.approx(math.sqrt(m0), rel=1e-12)
    at = SPEEDS.index(72.0)
    expected = math.degrees(float(np.max(response.peak_rate)))
    assert base.criteria["flap_rate"].readings[at].value == pytest.approx(expected, rel=1e-12)
    # a rate limit between the peaks at 68 and 72 m/s limits the envelope at 68
    limit = math.sqrt(base.criteria["flap_rate"].readings[2].value * expected)
    rated = grid_envelope(
        small(f"actuator.max_rate_deg_s={limit:.6g}", "envelope.failures=false"),
        schedule=schedule,
        speeds=[68.0, 72.0],
    )
    assert rated.speed_limit == 68.0 and rated.limited_by == "flap_rate"


# -- requests, progress, cancel ----------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "path"),
    [
        ({"design": "diagonal"}, "design"),
        ({"speeds": [64.0, 60.0]}, "envelope.speeds"),
        ({"speeds": [0.0, 60.0]}, "envelope.speeds"),
        ({"speeds": []}, "envelope.speeds"),
        ({"flaps": 5}, "flaps"),
        ({"coverage": 0.5}, "flaps.coverage"),
    ],
)
def test_bad_requests_name_their_key(schedule, kwargs, path):
    with pytest.raises(InputError) as caught:
        grid_envelope(small(), schedule=schedule, **kwargs)
    assert path in caught.value.paths


def test_a_schedule_of_another_actuator_is_refused(schedule):
    with pytest.raises(InputError) as caught:
        grid_envelope(small(*DELAYED), schedule=schedule, speeds=[60.0])
    assert caught.value.paths == ["schedule"]
    assert "actuator.delay_s" in str(caught.value)


def test_progress_is_honest_and_cancel_stops(schedule):
    calls = []
    session = small("envelope.failures=false")
    grid_envelope(
        session, schedule=schedule, speeds=[60.0, 64.0], progress=lambda *a: calls.append(a)
    )
    done = [c[0] for c in calls]
    assert done == sorted(done) and len({c[1] for c in calls}) == 1
    assert calls[-1][0] == calls[-1][1] and max(done[:-1]) < calls[-1][1]
    cancel = threading.Event()

    def stop(done, total, text):
        cancel.set()

    with pytest.raises(Cancelled):
        grid_envelope(session, schedule=schedule, speeds=[60.0], progress=stop, cancel=cancel)


# -- the search (issue 18): the grid brackets the limit, bisection resolves it -----------

TIGHT_ANGLE = 0.0164  # deg: between the peaks at 64 (0.009) and 68 m/s (0.03)


def test_the_search_resolves_the_limit_inside_the_grid_s_bracket(schedule):
    session = small(f"actuator.max_angle_deg={TIGHT_ANGLE}", "envelope.failures=false")
    grid = grid_envelope(session, schedule=schedule, speeds=SPEEDS)
    found = run_envelope(session, schedule=schedule, speeds=SPEEDS, resolution=0.25)
    assert grid.speed_limit == 64.0 and grid.method == "full-grid"
    check_invariants(found)
    data = found.to_dict()
    assert data["method"] == "bisection" and data["resolution"] == 0.25
    assert data["grid"] == SPEEDS and found.limited_by == "flap_angle"
    # the limit passes, lies inside the grid's bracket and the next speed assessed fails
    limit = found.speed_limit
    assert 64.0 <= limit < 68.0
    above = found.speeds[found.speeds.index(limit) + 1]
    assert 0 < above - limit <= 0.25
    # the same loops as the full grid's at the speeds both assessed
    for name, criterion in found.criteria.items():
        for u, reading in zip(found.speeds, criterion.readings, strict=True):
            if u in SPEEDS:
                same = grid.criteria[name].readings[SPEEDS.index(u)]
                assert reading.value == same.value and reading.ok == same.ok
    # an independent check of the crossing: the full grid on the two speeds around it
    pair = grid_envelope(session, schedule=schedule, speeds=[limit, above])
    assert pair.speed_limit == limit and pair.limited_by == "flap_angle"
    assert len(found.speeds) < len(SPEEDS) + 4  # log2 of the grid, then the bracket's


def test_a_limit_at_the_end_of_the_grid_assesses_few_speeds(schedule):
    session = small("envelope.failures=false")
    speeds = [60.0 + 1.0 * i for i in range(13)]  # 60:72:1, every criterion holds
    found = run_envelope(session, schedule=schedule, speeds=speeds)
    assert found.speed_limit == 72.0 and found.limited_by == RANGE
    assert set(found.speeds) <= set(speeds) and len(found.speeds) <= 4  # ceil(log2(14))
    assert found.method == "bisection" and found.to_dict()["grid"] == speeds


def set_flap_angles(monkeypatch, angles: dict[float, float]) -> None:
    """The flap-angle peak (deg) replaced at the speeds of ``angles``; elsewhere the
    real one (a way to give the search a curve it must handle)."""
    real = envelope_analysis._flaps

    def replaced(sh, loop, notes, cancel):
        out = real(sh, loop, notes, cancel)
        if loop.speed in angles:
            out["flap_angle"] = sh.limits["flap_angle"].judge(angles[loop.speed])
        return out

    monkeypatch.setattr(envelope_analysis, "_flaps", replaced)


def test_a_rising_margin_falls_back_to_every_grid_speed(schedule, monkeypatch):
    set_flap_angles(monkeypatch, {72.0: 14.0, 76.0: 1.0})  # against 15 deg: the margin rises
    session = small("envelope.failures=false")
    found = run_envelope(session, schedule=schedule, speeds=SPEEDS)
    grid = grid_envelope(session, schedule=schedule, speeds=SPEEDS)
    assert set(SPEEDS) <= set(found.speeds)  # every grid speed assessed
    assert any("flap_angle: its margin rises" in n for n in found.notes)
    assert grid.speed_limit == 72.0 and 72.0 <= found.speed_limit < 76.0
    check_invariants(found)


def test_the_search_options_are_checked(schedule):
    with pytest.raises(InputError) as caught:
        run_envelope(small(), schedule=schedule, speeds=SPEEDS, resolution=0.0)
    assert caught.value.paths == ["resolution"]


def test_a_failure_at_the_lowest_speed_is_found_whatever_the_speeds_above(schedule, monkeypatch):
    """The search assesses the lowest grid speed first: a failure there (the end design
    used below the schedule's speeds) is the answer, as on the full grid."""
    set_flap_angles(monkeypatch, {SPEEDS[0]: 20.0})  # > 15 deg
    session = small("envelope.failures=false")
    found = run_envelope(session, schedule=schedule, speeds=SPEEDS)
    grid = grid_envelope(session, schedule=schedule, speeds=SPEEDS)
    assert grid.speed_limit is None and found.speed_limit is None
    assert found.limited_by == grid.limited_by == "flap_angle"
    assert found.speeds == [SPEEDS[0]]


def test_the_full_grid_says_nothing_of_a_search(schedule, monkeypatch):
    set_flap_angles(monkeypatch, {72.0: 14.0, 76.0: 1.0})  # a rising margin, as above
    grid = grid_envelope(small("envelope.failures=false"), schedule=schedule, speeds=SPEEDS)
    assert not any("every grid speed assessed" in n for n in grid.notes)
