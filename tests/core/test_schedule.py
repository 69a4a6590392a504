"""The scheduled controller: the observer form, the parameter-varying plant, the
interpolation and its frozen-speed checks (core.control.schedule, core.plant.lpv)."""

from __future__ import annotations

import dataclasses
import math

import control as ct
import numpy as np
import pytest

from core.control import closed_loop, design_at, design_request, ncfsyn, robustness_index
from core.control.open_loop import OpenLoopCritical
from core.control.schedule import (
    ObserverGains,
    ScheduledController,
    _default_speeds,
    design_schedule,
    observer_controller,
    observer_gains,
    separation_spectra,
)
from core.errors import InputError, NumericalError
from core.plant import PolynomialPlant, build_plant, polynomial_plant
from core.session import load_session


def random_plant(seed: int, feedthrough: bool):
    rng = np.random.default_rng(seed)
    n, m, p = 6, 2, 2
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, m))
    C = rng.normal(size=(p, n))
    D = 0.3 * rng.normal(size=(p, m)) if feedthrough else np.zeros((p, m))
    return A, B, C, D


def transfer(system, s: complex) -> np.ndarray:
    A, B, C, D = system
    return C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D


@pytest.mark.parametrize("feedthrough", [False, True])
def test_the_observer_form_is_the_central_controller(feedthrough):
    """Same transfer function as ncfsyn's central controller, with and without D."""
    plant = random_plant(3, feedthrough)
    central, gamma, _ = ncfsyn(plant, 1.2)
    g = observer_gains(*plant, 1.2)
    assert g.gamma_design == pytest.approx(gamma, rel=1e-12)
    ours = observer_controller(*plant, g.F, g.H)
    reference = (central.A, central.B, central.C, central.D)
    for w in (0.01, 0.3, 1.0, 7.0, 100.0):
        expected = transfer(reference, 1j * w)
        assert np.abs(transfer(ours, 1j * w) - expected).max() <= 1e-9 * np.abs(expected).max()


def test_the_separation_spectra_are_the_closed_loop_poles():
    plant = random_plant(5, True)
    g = observer_gains(*plant, 1.5)
    loop = closed_loop(plant, observer_controller(*plant, g.F, g.H))
    full = np.sort_complex(np.linalg.eigvals(np.asarray(loop.A)))
    split = np.sort_complex(separation_spectra(*plant, g.F, g.H))
    assert np.abs(full - split).max() <= 1e-8 * np.abs(full).max()


def test_a_scalar_plant_has_the_closed_form_riccati_solution():
    """x' = a x + u, y = x: X = Z = a + sqrt(a^2 + 1), gamma_min = sqrt(1 + X^2)."""
    for a in (-2.0, 0.0, 0.7, 3.0):
        plant = (np.array([[a]]), np.eye(1), np.eye(1), np.zeros((1, 1)))
        g = observer_gains(*plant, 1.0 + 1e-9)
        X = a + math.sqrt(a * a + 1)
        assert g.gamma_min == pytest.approx(math.sqrt(1 + X * X), rel=1e-9)
        assert g.F[0, 0] == pytest.approx(-X, rel=1e-9)


def scalar_schedule(speeds, factor=1.2):
    """x' = (U - 50) / 10 x + u, y = x: the pole crosses into the right half plane at 50."""
    A = np.zeros((4, 1, 1))
    A[0], A[1] = -5.0, 0.1  # powers of U / scale with scale = 1
    B = np.zeros((4, 1, 1))
    B[0] = 1.0
    model = PolynomialPlant(A, B, np.eye(1), np.zeros((1, 1)), 1.0, None, 0.0)
    gains = tuple(observer_gains(*model.matrices(u), factor, u) for u in speeds)
    return ScheduledController(model, gains, factor, 30.0)


def test_the_interpolated_scalar_controller_stabilises_the_whole_band():
    """The known answer: every frozen loop between the design speeds is stable, and at
    a design speed the schedule is that speed's own central controller."""
    schedule = scalar_schedule([30.0, 45.0, 60.0, 75.0])
    assert schedule.model.matrices(50.0)[0][0, 0] == pytest.approx(0.0)
    for u in np.linspace(30, 75, 181):
        check = schedule.frozen(u)
        assert check.stable and check.max_real < 0, u
        assert check.gamma is not None and check.gamma >= 1.0
    A, B, C, D = schedule.model.matrices(45.0)
    own = observer_gains(A, B, C, D, 1.2, 45.0)
    Ak, *_ = schedule.controller_at(45.0)
    assert Ak == pytest.approx(observer_controller(A, B, C, D, own.F, own.H)[0])
    # beyond the design speeds the end design is used as it is
    assert np.array_equal(schedule.controller_at(90.0)[0], schedule.controller_at(75.0)[0])


def test_the_polynomial_plant_is_the_plant_at_every_speed():
    session, _ = load_session(
        "great-belt", ["actuator.bandwidth_hz=5", "actuator.damping=0.7", "actuator.delay_s=0.05"]
    )
    model = polynomial_plant(session, 40.0, 80.0, flaps=5)
    assert model.fit_error < 1e-12
    for u in (12.5, 63.3, 140.0):  # outside the fit range too: the cubic is exact
        plant = build_plant(session, u, flaps=5)
        A, B, C, D = model.matrices(u)
        assert np.abs(A - plant.A).max() <= 1e-11 * np.abs(plant.A).max()
        assert np.abs(B - plant.B).max() <= 1e-11 * np.abs(plant.B).max()
        assert np.array_equal(C, plant.C) and np.array_equal(D, plant.D)


def test_a_plant_that_is_not_a_cubic_is_refused(monkeypatch):
    import core.plant.lpv as lpv

    real = lpv.build_plant

    def quartic(session, speed, **kwargs):
        plant = real(session, speed, **kwargs)
        A = plant.A.copy()
        A[0, 0] += (speed / 50.0) ** 4
        return dataclasses.replace(plant, A=A)

    monkeypatch.setattr(lpv, "build_plant", quartic)
    session, _ = load_session("great-belt")
    with pytest.raises(NumericalError, match="not a cubic"):
        polynomial_plant(session, 40.0, 80.0, flaps=3)


def test_the_default_design_speeds_start_below_flutter_and_end_at_max_gamma():
    session, _ = load_session("great-belt", ["control.schedule.spacing=5"])
    critical = OpenLoopCritical("fe", 70.0, 80.0, [], 100.0, 1.0)
    asked = []

    def gains_along(speeds):
        for speed in speeds:  # designed one by one, as the caller takes them
            asked.append(speed)
            gamma_min = 1.0 + max(0.0, speed - 60.0)  # passes max_gamma 10 above 69 m/s
            zero = np.zeros((1, 1))
            yield ObserverGains(speed, zero, zero, 1.1 * gamma_min, gamma_min)

    notes: list[str] = []
    found = _default_speeds(session, critical, gains_along, notes)
    assert asked[0] == 50.0  # 5 floor(0.75 * 70 / 5)
    assert [g.speed for g in found] == [50.0, 55.0, 60.0, 65.0]
    assert "passes control.schedule.max_gamma" in notes[-1]


@pytest.fixture(scope="module")
def bridge_schedule():
    session, _ = load_session("long-span-2400")
    return session, design_schedule(session, flaps=11, speeds=[50.0, 58.0, 66.0], pointwise=True)


def test_the_bridge_schedule_is_the_pointwise_design_at_its_design_speeds(bridge_schedule):
    session, schedule = bridge_schedule
    assert schedule.speeds[0] == 50.0 and schedule.speeds[-1] == 66.0
    assert schedule.critical.flutter == pytest.approx(54.43, abs=0.05)
    designed = design_at(session, design_request(session, design="fe", flaps=11), 58.0)
    K = schedule.controller_at(58.0)
    for w in (0.2, 1.0, 4.0):
        expected = np.asarray(designed.controller(1j * w))
        assert np.abs(transfer(K, 1j * w) - expected).max() <= 1e-7 * np.abs(expected).max()


def test_the_bridge_schedule_is_checked_between_its_design_speeds(bridge_schedule):
    session, schedule = bridge_schedule
    checks = schedule.checks
    assert len(checks) >= 2 * session.control.schedule.checks
    assert all(c.stable for c in checks)
    assert all(lo < c.speed < hi for c in checks for lo, hi in [c.between])
    # the fast index against SLICOT's level-set norm at one check speed
    check = checks[1]
    plant = ct.ss(*schedule.model.matrices(check.speed))
    slicot = robustness_index(plant, schedule.controller_at(check.speed))
    assert check.gamma == pytest.approx(slicot, rel=1e-6)
    # scheduling costs little robustness where the designs are close
    for c in checks:
        assert c.gamma_pointwise is not None and c.gamma <= 1.5 * c.gamma_pointwise


def test_a_failed_check_adds_a_design_speed():
    session, _ = load_session("long-span-2400", ["control.schedule.max_designs=3"])
    schedule = design_schedule(session, flaps=5, speeds=[40.0, 68.0])
    assert schedule.speeds == [40.0, 54.0, 68.0]
    assert any("cannot be refined further" in note for note in schedule.notes)


def test_bad_requests_name_their_key():
    session, _ = load_session("great-belt")
    with pytest.raises(InputError, match="design"):
        design_schedule(session, design="section")
    with pytest.raises(InputError, match=r"control\.gamma_factor"):
        design_schedule(session, gamma_factor=1.0)  # the optimal controller has no observer form
    with pytest.raises(InputError, match=r"control\.schedule\.speeds"):
        design_schedule(session, speeds=[60.0, 50.0])
    with pytest.raises(InputError, match=r"control\.schedule\.speeds"):
        load_session("great-belt", ["control.schedule.speeds=60"])
