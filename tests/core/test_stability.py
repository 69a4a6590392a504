"""Stability analysis: section against closed forms and p-k, the bridge against itself."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from core.aero import aeroelastic as ae
from core.errors import Cancelled
from core.session.files import load_session
from core.stability.analysis import run_stability


@pytest.fixture(scope="module")
def gb_section():
    session, _ = load_session("great-belt", ["analysis.model=section"])
    return session


def test_section_divergence_closed_form(gb_section):
    """Steady moment pi rho U^2 b^2 C(0) alpha cancels the pitch stiffness."""
    result = run_stability(gb_section, speeds=list(np.arange(0.0, 101.0, 2.0)))
    s = ae.resolve_section(gb_section)
    c0 = ae.aero_model(gb_section).circulation.steady
    exact = (
        2 * math.pi * s.f_pitch * math.sqrt(s.inertia / (math.pi * 1.225 * s.half_chord**2 * c0))
    )
    divergence = result.first("divergence")
    assert divergence.speed == pytest.approx(exact, abs=0.02)
    # the static p-k check uses the exact C(0) = 1
    assert divergence.pk_speed == pytest.approx(exact * math.sqrt(c0), rel=1e-6)


def test_section_flutter_matches_pk_and_iabse(gb_section):
    """IABSE TG3.1 step 1.1a (Great Belt, flat plate): 77.45 m/s at rho = 1.22."""
    session, _ = load_session("great-belt", ["analysis.model=section", "aero.rho=1.22"])
    flutter = run_stability(session, speeds=list(np.arange(60.0, 90.0, 1.0))).first("flutter")
    assert flutter.pk_speed == pytest.approx(flutter.speed, rel=0.005)  # quartic vs exact C(k)
    assert flutter.speed == pytest.approx(77.45, rel=0.01)
    assert flutter.frequency_hz == pytest.approx(0.194, rel=0.02)


def test_rational_approximations_agree_with_each_other(gb_section):
    speeds = list(np.arange(60.0, 95.0, 1.0))
    values = {}
    for model in ("quartic", "jones", "fit"):
        session, _ = load_session(
            "great-belt", ["analysis.model=section", f"aero.circulation={model}"]
        )
        values[model] = run_stability(session, speeds=speeds).first("flutter").speed
    assert values["fit"] == pytest.approx(values["quartic"], rel=0.003)
    assert values["jones"] == pytest.approx(values["quartic"], rel=0.02)


def test_critical_speeds_do_not_depend_on_the_step(great_belt):
    coarse = run_stability(great_belt, speeds=list(np.arange(60.0, 100.0, 4.0)), cross_check=False)
    fine = run_stability(great_belt, speeds=list(np.arange(60.0, 100.0, 1.0)), cross_check=False)
    assert [c.kind for c in coarse.critical] == [c.kind for c in fine.critical]
    for a, b in zip(coarse.critical, fine.critical, strict=True):
        assert a.speed == pytest.approx(b.speed, abs=0.02)


def test_modal_truncation_converges(great_belt):
    speeds = list(np.arange(70.0, 100.0, 1.0))
    few = run_stability(
        great_belt.__class__.from_dict(
            great_belt.to_dict() | {"analysis": great_belt.analysis.to_dict() | {"aero_modes": 8}},
            [],
        ),
        speeds=speeds,
        cross_check=False,
    )
    many = run_stability(great_belt, speeds=speeds, cross_check=True)
    for a, b in zip(few.critical, many.critical, strict=True):
        assert a.speed == pytest.approx(b.speed, abs=0.05)
    for c in many.critical:  # the full-order model agrees at the crossing
        assert abs(c.truncation["speed_error_estimate"]) < 0.05
        assert c.pk_speed == pytest.approx(c.speed, rel=0.005)


def test_bridge_critical_speeds_in_the_expected_ranges(great_belt):
    gb = run_stability(great_belt)
    assert 76 <= gb.first("flutter").speed <= 90
    assert 80 <= gb.first("divergence").speed <= 95
    assert gb.first("divergence").branch.startswith("T1")
    assert gb.first("flutter").branch.startswith("T1")
    long_span, _ = load_session("long-span-2400")
    ls = run_stability(long_span)
    flutter, divergence = ls.first("flutter"), ls.first("divergence")
    assert 50 <= flutter.speed <= 64
    assert 57 <= divergence.speed <= 72
    assert divergence.speed > flutter.speed
    assert len([c for c in ls.critical if c.kind == "flutter"]) >= 2  # second flutter


def test_mode_shape_at_crossing(great_belt):
    result = run_stability(great_belt, speeds=list(np.arange(70.0, 85.0, 1.0)))
    shape = result.first("flutter").shape
    n = len(shape["x"])
    assert len(shape["pitch"]) == n and len(shape["heave_phase_deg"]) == n
    assert max(max(shape["pitch"]), max(shape["heave_over_b"])) == pytest.approx(1.0)


def test_cancel_stops_the_sweep(great_belt):
    cancel = threading.Event()
    calls = []

    def progress(done, total, message):
        calls.append(message)
        if message == "U = 1 m/s":
            cancel.set()

    with pytest.raises(Cancelled):
        run_stability(great_belt, progress=progress, cancel=cancel)
    assert calls == ["fe model built", "U = 0 m/s", "U = 1 m/s"]  # stopped before 2 m/s


def test_no_crossing_is_reported_as_none(great_belt):
    result = run_stability(great_belt, speeds=[0.0, 10.0, 20.0])
    assert result.critical == []
    assert result.first("flutter") is None


def test_measured_table_relative_to_the_session(tmp_path):
    """A derivatives table next to the session file (here: the thin plate, as CSV)."""
    import json

    from core.aero import save_table, thin_plate
    from core.session.files import bundled_path

    save_table(thin_plate(np.geomspace(0.02, 8.0, 120)), tmp_path / "fd.csv", abscissa="Vr")
    data = json.loads(bundled_path("great-belt").read_text())
    data["aero"] |= {"theory": "flutter-derivatives", "derivatives_table": "fd.csv"}
    data["analysis"] = {"model": "section"}
    (tmp_path / "s.json").write_text(json.dumps(data))
    session, _ = load_session(tmp_path / "s.json")
    speeds = list(np.arange(60.0, 95.0, 1.0))
    measured = run_stability(session, speeds=speeds).first("flutter").speed
    plate, _ = load_session(
        "great-belt", ["analysis.model=section", "aero.theory=flutter-derivatives"]
    )
    assert measured == pytest.approx(
        run_stability(plate, speeds=speeds).first("flutter").speed, abs=0.05
    )
