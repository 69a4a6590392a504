"""The actuator block in the plant: servo, Padé delay, their exact response, and the
migration of version-1 sessions (``docs/method-actuator.md``).

Independent references: python-control's own Padé (`control.pade`), the
closed-form servo transfer functions, and the bare plant's response times the
drives' at each frequency.
"""

from __future__ import annotations

import json
import math

import control as ct
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from core.errors import InputError
from core.plant import actuator_response, build_plant, pade_coefficients
from core.plant.actuation import pade_system, series
from core.session import FORMAT_VERSION, load_session, save_session, validate
from core.session.session import load_warnings

OMEGA = np.array([0.05, 0.3, 1.0, 3.0, 12.0])  # rad/s
SPEED = 57.0  # m/s, above the 2400 m example's flutter speed (54.4 m/s)


def relative(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def match_sets(a, b):
    cost = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    rows, cols = linear_sum_assignment(cost)
    return float(np.max(cost[rows, cols]) / max(1.0, np.max(np.abs(b))))


@pytest.fixture(scope="module")
def bare():
    session = load_session("long-span-2400", ["flaps.count=3"])[0]
    return build_plant(session, SPEED)


def plant_with(*overrides):
    session = load_session("long-span-2400", ["flaps.count=3", *overrides])[0]
    return build_plant(session, SPEED), session


@pytest.mark.parametrize("order", [1, 2, 3, 6, 10])
def test_pade_coefficients_match_python_control(order):
    num, den = pade_coefficients(0.37, order)
    ref_num, ref_den = ct.pade(0.37, order)
    assert np.allclose(num, np.asarray(ref_num) / ref_den[0], rtol=1e-12, atol=1e-14)
    assert np.allclose(den, np.asarray(ref_den) / ref_den[0], rtol=1e-12, atol=1e-14)


def test_pade_is_all_pass_and_its_phase_converges():
    w = np.linspace(0.1, 10.0, 50)
    tau = 0.2  # w tau up to 2
    errors = []
    for order in (2, 4, 6):
        a, b, c, d = pade_system(tau, order, 1)
        h = np.array([(c @ np.linalg.solve(1j * x * np.eye(order) - a, b) + d)[0, 0] for x in w])
        assert np.allclose(np.abs(h), 1.0, atol=1e-10)
        errors.append(np.max(np.abs(np.angle(h * np.exp(1j * w * tau)))))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-6  # order 6 at w tau <= 2


def test_first_order_servo(bare):
    plant, _ = plant_with("actuator.bandwidth_hz=1.5")
    w = 2 * math.pi * 1.5
    assert plant.order == bare.order + 6
    assert plant.input_names == tuple(f"{n}_cmd" for n in bare.input_names)
    assert plant.state_names[bare.order : bare.order + 6] == bare.input_names
    assert np.all(plant.D == 0)
    expected = bare.frequency_response(OMEGA) * (w / (1j * OMEGA + w))[:, None, None]
    assert relative(plant.frequency_response(OMEGA), expected) < 1e-10
    assert match_sets(plant.poles(), np.r_[bare.poles(), np.full(6, -w)]) < 1e-8
    assert plant.info["actuator_states"] == 6


def test_delay_is_the_pade_on_the_outputs(bare):
    plant, session = plant_with("actuator.delay_s=0.1", "actuator.pade_order=4")
    assert plant.order == bare.order + 4 * 3
    assert plant.state_names[-1] == "pade4_alpha_3"
    assert plant.input_names == bare.input_names
    num, den = pade_coefficients(0.1, 4)
    pade = np.polyval(num, 1j * OMEGA) / np.polyval(den, 1j * OMEGA)
    expected = bare.frequency_response(OMEGA) * pade[:, None, None]
    assert relative(plant.frequency_response(OMEGA), expected) < 1e-10
    # the delay left out on request: the bare plant again
    assert build_plant(session, SPEED, delay=False).order == bare.order
    assert plant.info["actuator"]["delay_modelled"] is True


def test_servo_and_delay_together_against_the_exact_drives(bare):
    plant, session = plant_with(
        "actuator.bandwidth_hz=3", "actuator.damping=0.6", "actuator.delay_s=0.05"
    )
    assert plant.order == bare.order + 12 + 18
    # the Padé of order 6 against the exact delay at w tau <= 0.6: 1e-9 and below
    exact = (
        bare.frequency_response(OMEGA) * actuator_response(OMEGA, session.actuator)[:, None, None]
    )
    assert relative(plant.frequency_response(OMEGA), exact) < 1e-8


def test_series_puts_the_second_system_after_the_first():
    first = (np.array([[-1.0]]), np.array([[1.0]]), np.array([[2.0]]), np.array([[0.5]]))
    second = (np.array([[-3.0]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[1.0]]))
    A, B, C, D = series(first, second)
    s = 0.7j
    h1 = 2.0 / (s + 1.0) + 0.5
    h2 = 1.0 / (s + 3.0) + 1.0
    h = (C @ np.linalg.solve(s * np.eye(2) - A, B) + D)[0, 0]
    assert abs(h - h1 * h2) < 1e-14


def test_damping_needs_a_bandwidth():
    with pytest.raises(InputError) as info:
        load_session("great-belt", ["actuator.damping=0.7"])
    assert "actuator.damping" in str(info.value)


def version_one(**actuator):
    data = load_session("great-belt", [])[0].to_dict()
    data.pop("actuator")
    data["version"] = 1
    if actuator:
        data["flaps"]["actuator"] = actuator
    return data


def test_version_one_servo_is_migrated_to_the_same_servo(tmp_path):
    data = version_one(enabled=True, bandwidth_hz=1.5, damping=0.6)
    session = validate(data)
    assert session.version == FORMAT_VERSION
    assert (session.actuator.bandwidth_hz, session.actuator.damping) == (1.5, 0.6)
    assert any("flaps.actuator moved" in w for w in load_warnings(session))
    assert "actuator" in data["flaps"]  # the input data is not changed
    # written back in the current format, which loads without a warning
    path = save_session(session, tmp_path / "migrated.json")
    saved = json.loads(path.read_text())
    assert saved["version"] == FORMAT_VERSION and "actuator" not in saved["flaps"]
    assert load_warnings(validate(saved)) == ()


def test_version_one_defaults_and_disabled_servo():
    session = validate(version_one(enabled=True))
    assert (session.actuator.bandwidth_hz, session.actuator.damping) == (2.0, 0.7)
    session = validate(version_one(enabled=False, bandwidth_hz=9.0))
    assert session.actuator.bandwidth_hz is None
    assert any("disabled" in w for w in load_warnings(session))
    assert load_warnings(validate(version_one())) == ()


def test_version_one_bad_servo_value_names_the_new_key():
    with pytest.raises(InputError) as info:
        validate(version_one(enabled=True, bandwidth_hz=-1))
    assert "actuator.bandwidth_hz" in str(info.value)


def test_version_two_keeps_flaps_actuator_an_error():
    data = load_session("great-belt", [])[0].to_dict()
    data["flaps"]["actuator"] = {"enabled": True}
    with pytest.raises(InputError) as info:
        validate(data)
    assert "flaps.actuator" in str(info.value)


@pytest.mark.parametrize(
    ("servo", "named"),
    [
        ({"enabled": "false"}, "flaps.actuator.enabled"),
        ({"enabled": True, "bandwith_hz": 5}, "flaps.actuator.bandwith_hz"),
    ],
)
def test_version_one_servo_follows_version_one_rules(servo, named):
    with pytest.raises(InputError) as info:
        validate(version_one(**servo))
    assert named in str(info.value)


def test_a_boolean_version_is_not_version_one():
    data = version_one(enabled=True)
    data["version"] = True
    with pytest.raises(InputError) as info:
        validate(data)
    assert "version" in str(info.value)
