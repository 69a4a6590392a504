"""Robust designs along the wind speed (core.control: design, sweep, compensators,
responses, layout), on the 2400 m design example.

Independent routes used as references:
- the exported ``.npz`` files, loaded back and closed with ``robustness_index``;
- ``gamma_min`` from the Hankel norm of the normalised left coprime factors
  ``[N M]`` (two Lyapunov equations, scipy), ``(1 - ||[N M]||_H^2)^-1/2``,
  which does not use the X Z route of ``coprime.gamma_min``;
- a dense frequency grid of ``[K; I] (I - P K)^-1 [P I]`` built from the
  plant's and controller's own frequency responses (a lower bound of gamma);
- a direct state-space evaluation of the controller's frequency response;
- python-control's ``tf`` -> ``ss`` realisation of the user compensator.

Measured facts the acceptance checks use: open-loop flutter 54.43 m/s and
divergence 67.39 m/s (bridge), hence the section sweep 47.4:65.4:3 and the
bridge checks at 69.4 m/s.
"""

from __future__ import annotations

import json
import math
import threading
from pathlib import Path

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla

from core.control import design as design_module
from core.control.compensators import compensator_sweep
from core.control.coprime import normalized_left_coprime
from core.control.design import design_controller
from core.control.layout import layout_study, limit_speed
from core.control.responses import controller_frequency_response, magnitude_map
from core.control.robustness import robustness_index
from core.control.sweep import robust_sweep
from core.control.systems import as_abcd
from core.errors import Cancelled, InputError, NumericalError
from core.plant import build_plant, state_space_response
from core.session import bundled_path, validate

SECTION_SPEEDS = [47.4, 50.4, 53.4, 56.4, 59.4, 62.4, 65.4]  # flutter - 7 .. divergence - 2
ABOVE_DIVERGENCE = 69.4  # divergence + 2 m/s
#: A first-order leading / second-order trailing compensator (docs/method-robust.md):
#: the section design at 62 m/s, each row balanced-truncated and rounded.
TRAIL = ([0.79, -1.71], [1.0, 0.84, 1.32])
LEAD = ([0.063], [1.0, 0.044])


@pytest.fixture(scope="module")
def data() -> dict:
    return json.loads(bundled_path("long-span-2400").read_text())


@pytest.fixture(scope="module")
def session(data):
    return validate(data)


@pytest.fixture(scope="module")
def fe11(session):
    """The bridge design with 11 flaps at divergence + 2 m/s, reduced to 20 states."""
    return design_controller(session, ABOVE_DIVERGENCE, design="fe", flaps=11, order=20)


def strict_json(result) -> dict:
    """The result's JSON, refusing NaN and inf (None must be used instead)."""
    data = result.to_dict()
    json.loads(json.dumps(data, allow_nan=False))
    return data


def hankel_gamma_min(plant) -> float:
    """``(1 - ||[N M]||_H^2)^(-1/2)`` from the gramians of the coprime factors."""
    N, M = normalized_left_coprime(plant.to_statespace())
    A = np.asarray(N.A)
    B = np.hstack([np.asarray(N.B), np.asarray(M.B)])
    C = np.asarray(N.C)
    P = sla.solve_continuous_lyapunov(A, -B @ B.T)
    Q = sla.solve_continuous_lyapunov(A.T, -C.T @ C)
    hankel2 = float(np.max(np.linalg.eigvals(P @ Q).real))
    return 1.0 / math.sqrt(1.0 - hankel2)


def grid_gamma(plant, controller, omega) -> float:
    """``max_w sigma_max([K; I] (I - P K)^-1 [P I])`` on a frequency grid."""
    P = plant.frequency_response(omega)
    K = state_space_response(*as_abcd(controller), omega)
    p = P.shape[1]
    peak = 0.0
    for Pw, Kw in zip(P, K, strict=True):
        S = np.linalg.inv(np.eye(p) - Pw @ Kw)
        T = np.vstack([Kw, np.eye(p)]) @ S @ np.hstack([Pw, np.eye(p)])
        peak = max(peak, np.linalg.svd(T, compute_uv=False)[0])
    return peak


# --------------------------------------------------------------------------
# Section design: the acceptance sweep and the independent checks
# --------------------------------------------------------------------------


def test_section_sweep_is_robust_from_flutter_minus_7_to_divergence_minus_2(session):
    result = robust_sweep(session, design="section", speeds=SECTION_SPEEDS)
    data = strict_json(result)
    assert data["feedback"] == "positive: u = K y"
    assert result.speeds == SECTION_SPEEDS
    assert all(g is not None and g < 10 for g in result.gamma)
    for g, g_min, g_design in zip(
        result.gamma, result.gamma_min, result.gamma_design, strict=True
    ):
        assert 1.0 <= g_min <= g <= g_design * (1 + 1e-9)  # achieved, between optimum and level
        assert g_design == pytest.approx(1.1 * g_min, rel=1e-12)
    assert result.gamma_reduced is None and result.reduced_order is None
    assert result.controller_order == [8] * len(SECTION_SPEEDS)
    # the section's own open-loop flutter speed, from the same model
    assert result.open_loop.model == "section"
    assert result.open_loop.flutter == pytest.approx(55.67, abs=0.05)
    # open loop: finite index below flutter, None (unstable) above
    assert result.gamma_open_loop[0] is not None and result.gamma_open_loop[-1] is None
    assert result.open_loop_unstable[0] == 0 and result.open_loop_unstable[-1] == 2
    assert result.flap_count is None and result.flapped_elements == []
    assert len(result.timings["per_speed_s"]) == len(SECTION_SPEEDS)


def test_exported_files_reproduce_the_reported_gammas(session, tmp_path):
    folder = tmp_path / "out" / "designs"  # created by the sweep
    result = robust_sweep(
        session, design="section", speeds=[50.0, 62.4], order=4, export_dir=folder
    )
    names = sorted(p.name for p in folder.iterdir())
    assert names == sorted(
        f"{kind}_U{u:g}{suffix}"
        for u in (50.0, 62.4)
        for kind in ("plant", "controller", "controller_reduced")
        for suffix in (".npz", ".mat")
    )
    assert len(result.exported) == 12
    for i, u in enumerate(result.speeds):
        plant = np.load(folder / f"plant_U{u:g}.npz")
        P = tuple(plant[k] for k in "ABCD")
        for name, reported in (
            ("controller", result.gamma[i]),
            ("controller_reduced", result.gamma_reduced[i]),
        ):
            with np.load(folder / f"{name}_U{u:g}.npz") as K:
                assert str(K["feedback"]) == "positive" and str(K["feedback_law"]) == "u = K y"
                assert list(K["input_names"]) == list(plant["output_names"])
                assert list(K["output_names"]) == list(plant["input_names"])
                again = robustness_index(P, tuple(K[k] for k in "ABCD"))
                assert again == pytest.approx(reported, rel=1e-6)
                assert float(K["gamma"]) == pytest.approx(reported, rel=1e-12)
    assert result.reduced_order == [4, 4]
    assert all(r["error_bound"] > 0 for r in result.reduction)


def test_fe_export_round_trip_at_one_speed(session, tmp_path):
    d = design_controller(session, 60.0, design="fe", flaps=5)
    files = d.export(tmp_path)
    assert [p.name for p in files] == [
        "plant_U60.npz",
        "plant_U60.mat",
        "controller_U60.npz",
        "controller_U60.mat",
    ]
    with np.load(files[0]) as P, np.load(files[2]) as K:
        assert K["A"].shape == (144, 144) and K["D"].shape == (10, 5)
        again = robustness_index(tuple(P[k] for k in "ABCD"), tuple(K[k] for k in "ABCD"))
    assert again == pytest.approx(d.gamma, rel=1e-6)
    assert not [p for p in Path(tmp_path).iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize("speed", [50.0, 65.4])
def test_section_gamma_min_by_hankel_norm_and_gamma_by_grid(session, speed):
    d = design_controller(session, speed, design="section")
    assert hankel_gamma_min(d.plant) == pytest.approx(d.gamma_min, rel=0.02)
    omega = np.concatenate([[0.0], np.geomspace(1e-3, 1e3, 3000)])
    grid = grid_gamma(d.plant, d.controller, omega)
    assert grid <= d.gamma * (1 + 1e-6)  # a grid never exceeds the true peak
    assert grid >= 0.98 * d.gamma


def test_fe_gamma_min_by_hankel_norm(session):
    plant = build_plant(session, 60.0, model="fe", flaps=11)
    d = design_controller(session, 60.0, design="diagonal", flaps=11, order=4)
    assert d.plant.order == plant.order == 144
    assert hankel_gamma_min(plant) == pytest.approx(d.gamma_min, rel=0.02)
    # the section's controller, eleven times on the diagonal; its 4-state reduction too
    assert d.controller_order == 11 * 8 and d.reduced_order == 11 * 4
    assert d.element_controller.nstates == 4
    assert d.gamma is not None and d.gamma >= d.gamma_min
    assert d.gamma_reduced == pytest.approx(d.gamma, rel=0.10)
    section = design_controller(session, 60.0, design="section", order=4)
    assert d.reduction.error_bound == pytest.approx(section.reduction.error_bound, rel=1e-9)


# --------------------------------------------------------------------------
# Bridge designs above divergence (paper Fig. 16c)
# --------------------------------------------------------------------------


def test_half_span_flaps_meet_the_target_above_divergence(session, fe11):
    result = robust_sweep(session, design="fe", speeds=[ABOVE_DIVERGENCE], coverage=0.5, order=20)
    strict_json(result)
    assert result.flap_count == 19  # round(0.5 * 37)
    half = result.gamma[0]
    assert half is not None and half <= 6.0
    assert result.gamma_reduced[0] == pytest.approx(half, rel=0.10)
    assert result.open_loop.flutter == pytest.approx(54.43, abs=0.05)
    assert result.open_loop.divergence == pytest.approx(67.39, abs=0.05)
    # 11 flaps: finite, not better than the half span, 20 states within 10 %
    assert fe11.gamma is not None and math.isfinite(fe11.gamma)
    assert fe11.gamma >= half
    assert fe11.reduced_order == 20
    assert fe11.gamma_reduced == pytest.approx(fe11.gamma, rel=0.10)
    assert fe11.reduction.error_bound > 0


def test_diagonal_section_design_above_divergence_gives_none(session):
    d = design_controller(session, ABOVE_DIVERGENCE, design="diagonal", flaps=11)
    assert d.gamma is None  # the section controller does not stabilise the bridge
    assert d.gamma_min is not None and d.gamma_min > 1
    assert any("does not stabilise" in n for n in d.notes)
    assert d.to_dict()["gamma"] is None
    strict_json(d)


# --------------------------------------------------------------------------
# Controller frequency responses (paper Figs 17-18)
# --------------------------------------------------------------------------


def test_frequency_response_matches_direct_evaluation(fe11):
    omega = np.array([0.0, 0.3, 1.0, 4.0])
    fr = controller_frequency_response(fe11, omega)
    assert fr.pairs == [
        ("beta_l1", "alpha_1"),
        ("beta_t1", "alpha_1"),
        ("beta_l6", "alpha_6"),
        ("beta_t6", "alpha_6"),
    ]
    K = fe11.reduced
    A, B, C, D = (np.asarray(M) for M in (K.A, K.B, K.C, K.D))
    for w_i, w in enumerate(omega):
        H = C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D
        for (o, i), mag in zip(fr.pairs, fr.magnitude, strict=True):
            row, col = K.output_labels.index(o), K.input_labels.index(i)
            assert mag[w_i] == pytest.approx(abs(H[row, col]), rel=1e-9)
    strict_json(fr)


def test_magnitude_map_shape_and_maximum(fe11):
    omega = np.geomspace(1e-2, 1e2, 300)
    mm = magnitude_map(fe11, omega)
    assert np.array(mm.magnitude).shape == (22, 11)
    assert mm.outputs[:2] == ["beta_t1", "beta_l1"] and mm.inputs[0] == "alpha_1"
    fr = controller_frequency_response(fe11.reduced, omega, [("beta_t6", "alpha_6"), (0, 0)])
    assert mm.magnitude[10][5] == pytest.approx(max(fr.magnitude[0]), rel=1e-12)
    assert mm.magnitude[0][0] == pytest.approx(max(fr.magnitude[1]), rel=1e-12)
    assert mm.max_gain == pytest.approx(np.max(mm.array()))
    strict_json(mm)
    with pytest.raises(InputError, match="output"):
        controller_frequency_response(fe11, omega, [("beta_x", "alpha_1")])


# --------------------------------------------------------------------------
# User compensator (paper Fig. 15)
# --------------------------------------------------------------------------


def test_compensator_sweep_matches_an_independent_realisation(session):
    speeds = [50.0, 62.0, 70.0]
    result = compensator_sweep(session, speeds, trail=TRAIL, lead=LEAD)
    strict_json(result)
    plant = build_plant(session, 62.0, model="section")
    tf = ct.tf([[TRAIL[0]], [LEAD[0]]], [[TRAIL[1]], [LEAD[1]]])
    again = robustness_index(plant.to_statespace(), ct.ss(tf))
    assert result.gamma[1] == pytest.approx(again, rel=1e-6)
    assert result.gamma[0] is not None and result.gamma[0] < 3.5
    assert result.gamma[2] is None  # not stabilised above divergence
    assert result.compensator.order == 3


def test_session_compensator_joins_the_section_sweep(data):
    changed = json.loads(json.dumps(data))
    changed["control"] = {
        "trail_num": TRAIL[0],
        "trail_den": TRAIL[1],
        "lead_num": LEAD[0],
        "lead_den": LEAD[1],
    }
    result = robust_sweep(validate(changed), design="section", speeds=[50.0, 60.0])
    assert len(result.gamma_compensator) == 2
    assert all(
        g is not None and g > r
        for g, r in zip(result.gamma_compensator, result.gamma, strict=True)
    )
    assert result.compensator["trail"]["den"] == TRAIL[1]


def test_compensator_errors_name_the_key(session, data):
    with pytest.raises(InputError) as err:
        compensator_sweep(session, [50.0])
    assert err.value.paths == ["control.trail_num"]
    with pytest.raises(InputError) as err:
        compensator_sweep(session, [50.0], trail=([1.0, 2.0, 3.0], [1.0, 1.0]), lead=LEAD)
    assert err.value.paths == ["control.trail_num"]
    with pytest.raises(InputError) as err:
        compensator_sweep(session, [50.0], trail=TRAIL, lead=([1.0], [0.0]))
    assert err.value.paths == ["control.lead_den"]
    half = json.loads(json.dumps(data))
    half["control"] = {"trail_num": TRAIL[0], "trail_den": TRAIL[1]}
    with pytest.raises(InputError) as err:
        robust_sweep(validate(half), design="section", speeds=[50.0])
    assert err.value.paths == ["control.lead_num"]


# --------------------------------------------------------------------------
# Failures, cancel, bad requests
# --------------------------------------------------------------------------


def test_a_failed_speed_gives_none_and_the_sweep_goes_on(session, monkeypatch):
    real = design_module._synthesise

    def failing(plant, factor, cancel=None):
        if plant.speed == 56.4:
            raise NumericalError("synthesis failed: injected")
        return real(plant, factor, cancel)

    monkeypatch.setattr(design_module, "_synthesise", failing)
    result = robust_sweep(session, design="section", speeds=[50.0, 56.4, 60.0], order=4)
    data = strict_json(result)
    assert data["gamma"][1] is None and data["gamma_min"][1] is None
    assert data["gamma_reduced"][1] is None and data["controller_order"][1] is None
    assert data["gamma"][0] is not None and data["gamma"][2] is not None
    assert any("56.4 m/s" in n and "injected" in n for n in result.notes)


def test_cancel_stops_a_sweep(session):
    cancel = threading.Event()
    seen = []

    def progress(done, total, text):
        seen.append((done, total, text))
        if "design at" in text:
            cancel.set()

    with pytest.raises(Cancelled):
        robust_sweep(
            session, design="section", speeds=SECTION_SPEEDS, progress=progress, cancel=cancel
        )
    designs = [text for _, _, text in seen if "design at" in text]
    assert len(designs) == 1 and "47.4 m/s" in designs[0]  # stopped before the second
    assert seen[0][2] == "open-loop stability of the section model"
    assert len({total for _, total, _ in seen}) == 1
    assert seen[-1][0] < seen[-1][1]


@pytest.mark.parametrize(
    ("kwargs", "path"),
    [
        ({"design": "bridge"}, "control.design"),
        ({"gamma_factor": 0.9}, "control.gamma_factor"),
        ({"order": -1}, "control.order"),
        ({"order": 0}, "control.order"),  # None is the only "no reduction"
        ({"gamma_factor": "1.1"}, "control.gamma_factor"),
        ({"speeds": "50:40:1"}, "control.speeds.stop"),
        ({"flaps": 40, "design": "fe"}, "flaps.count"),
        ({"flaps": 0, "design": "fe"}, "flaps.count"),
        ({"flaps": 11, "coverage": 0.5}, "flaps.coverage"),
        ({"coverage": 1.5, "design": "fe"}, "flaps.coverage"),
        ({"speeds": [0.0, 50.0]}, "control.speeds"),
        ({"speeds": []}, "control.speeds"),
    ],
)
def test_bad_requests_name_the_key(session, kwargs, path):
    with pytest.raises(InputError) as err:
        robust_sweep(session, **{"speeds": [50.0], **kwargs})
    assert err.value.paths == [path]


# --------------------------------------------------------------------------
# Layout study (paper Fig. 16c)
# --------------------------------------------------------------------------


def test_limit_speed_reading_rule():
    speeds = [60.0, 64.0, 68.0, 72.0]
    assert limit_speed(speeds, [2.0, 4.0, 8.0, 3.0], 6.0)[:2] == (66.0, "interpolated")
    assert limit_speed(speeds, [2.0, 4.0, None, 3.0], 6.0)[:2] == (64.0, "last-speed")
    assert limit_speed(speeds, [7.0, 4.0, 5.0, 5.0], 6.0)[:2] == (None, "none")
    assert limit_speed(speeds, [2.0, 3.0, 4.0, 5.0], 6.0)[:2] == (72.0, "whole-range")
    assert limit_speed(speeds, [2.0, 6.0, 9.0, 9.0], 6.0)[:2] == (64.0, "interpolated")


def test_layout_study_reads_off_the_smallest_layout(session):
    seen = []
    result = layout_study(
        session,
        [5, 19],
        speeds=[62.0, ABOVE_DIVERGENCE],
        target_gamma=6.0,
        full_grid=True,  # the reading rule on the grid (the search: test_limit_search.py)
        progress=lambda done, total, text: seen.append((done, total, text)),
    )
    strict_json(result)
    assert seen[-1][0] == seen[-1][1]  # full at the end only
    assert all(done < total for done, total, _ in seen[:-1])
    assert sum("flaps: fe design at" in text for _, _, text in seen) == 4
    few, many = result.rows
    assert few.count == 5 and many.count == 19
    assert many.limit_kind == "whole-range" and many.limit_speed == ABOVE_DIVERGENCE
    assert few.limit_kind == "interpolated" and 62.0 < few.limit_speed < ABOVE_DIVERGENCE
    g0, g1 = few.gamma
    assert few.limit_speed == pytest.approx(62.0 + (6.0 - g0) / (g1 - g0) * 7.4, abs=1e-3)
    assert result.smallest(ABOVE_DIVERGENCE).count == 19
    assert result.smallest(62.0).count == 5
    assert result.open_loop.divergence == pytest.approx(67.39, abs=0.05)
