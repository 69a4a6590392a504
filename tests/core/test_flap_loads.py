"""Tests of core.aero.flap_loads: T-functions, geometry, time-domain split, harmonic loads.

The closed forms are checked against routes that share none of their code:
the paper's plain-deck eq. 3-4, a direct transcription of Theodorsen's
NACA Report 496 loads (``docs/method-flaps.md`` section 3), Glauert's steady
flap theory, and a frequency-domain discrete-vortex solution
(``tests/core/vortex_panel.py``) that uses neither T-functions nor
Theodorsen's function and models the leading flap as itself rather than by
superposition.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.aero.flap_loads import (
    COORDINATES,
    LOADS,
    deck_flap_coefficients,
    flap_geometry,
    section_loads,
    t_functions,
)
from core.aero.theodorsen import theodorsen
from tests.core.vortex_panel import vortex_load_matrix

PI = math.pi
#: Agreement asked of the closed forms against the vortex model (relative,
#: entry by entry); the measured worst case on the grids below is ~1e-4.
VORTEX_RTOL = 1e-3
K_GRID = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0)
#: (trailing hinge c, leading hinge e, axis a) of the fast vortex checks.
HINGES = ((0.5, -0.6, 0.0), (0.8, -0.8, 0.0), (0.9, -0.9, 0.0), (0.7, -0.75, 0.12))


def _rel_err(approx: np.ndarray, exact: np.ndarray) -> np.ndarray:
    return np.abs(approx - exact) / np.abs(exact)


# --------------------------------------------------------------------------
# T-functions
# --------------------------------------------------------------------------


def test_t_functions_at_mid_chord_hinge():
    # c = 0: arccos = pi/2, sqrt(1 - c^2) = 1, worked by hand from NACA 496.
    t = t_functions(0.0, a=0.3)
    expected = {
        "T1": -2 / 3,
        "T2": -PI / 2,
        "T3": -(PI**2) / 32 - 1 / 2,
        "T4": -PI / 2,
        "T5": -1 - PI**2 / 4,
        "T6": -PI / 2,
        "T7": -PI / 16,
        "T8": -1 / 3,
        "T9": (1 / 3 + 0.3 * (-PI / 2)) / 2,
        "T10": 1 + PI / 2,
        "T11": PI / 2 + 2,
        "T12": 2 - PI / 2,
        "T13": (PI / 16 + 0.3 * (-2 / 3)) / 2,
        "T14": 1 / 16,
    }
    assert set(t) == {f"T{i}" for i in range(1, 15)}
    for name, value in expected.items():
        assert t[name] == pytest.approx(value, abs=1e-14), name


def test_t_functions_vanish_for_a_flap_of_zero_chord():
    t = t_functions(1.0, a=0.4)
    for name, value in t.items():
        if name == "T14":
            assert value == pytest.approx(1 / 16 + 0.2)
        else:
            assert value == pytest.approx(0.0, abs=1e-15), name


@pytest.mark.parametrize("c", [-1.0001, 1.5, math.nan])
def test_t_functions_reject_hinge_off_the_chord(c):
    with pytest.raises(ValueError, match=r"^c: must be"):
        t_functions(c)


def _theodorsen_hinge_moment(k: float, c: float, a: float) -> np.ndarray:
    """NACA 496 flap hinge moment per [h, alpha, beta] (b = U = rho = 1).

    Uses T3, T5, T9, T12, T13 that the deck loads do not, so comparing it
    with the vortex model checks those T-functions too.
    """
    t = t_functions(c, a)
    s = 1j * k
    noncirculatory = -np.array(
        [
            -t["T1"] * s**2,
            (-2 * t["T9"] - t["T1"] + t["T4"] * (a - 0.5)) * s + 2 * t["T13"] * s**2,
            (t["T5"] - t["T4"] * t["T10"]) / PI
            - t["T4"] * t["T11"] / (2 * PI) * s
            - t["T3"] / PI * s**2,
        ]
    )
    Q = np.array([s, 1 + (0.5 - a) * s, t["T10"] / PI + t["T11"] / (2 * PI) * s])
    return noncirculatory - t["T12"] * theodorsen(k) * Q


@pytest.mark.parametrize("c, a", [(0.5, 0.0), (0.8, 0.1), (0.9, 0.0)])
def test_hinge_moment_t_functions_against_vortex_model(c, a):
    for k in (0.01, 0.3, 3.0):
        vortex = vortex_load_matrix(k, axis=a, trail_hinge=c)
        exact = _theodorsen_hinge_moment(k, c, a)
        assert _rel_err(vortex[2, :3], exact).max() < VORTEX_RTOL, k


# --------------------------------------------------------------------------
# Geometry
# --------------------------------------------------------------------------


def test_integral_flaps_sit_inside_the_deck_chord():
    g = flap_geometry(15.5, lead_width=3.0, trail_width=4.0, integral=True)
    assert g.half_chord == 15.5
    assert g.axis == 0.0 and g.a == 0.0
    assert g.lead_hinge == pytest.approx(-1 + 3 / 15.5)
    assert g.trail_hinge == pytest.approx(1 - 4 / 15.5)


def test_extending_flaps_lengthen_the_chord_and_shift_the_axis():
    deck_half = 15.5
    g = flap_geometry(deck_half, lead_width=3.0, trail_width=4.0, integral=False)
    b = deck_half + 3.5
    assert g.half_chord == pytest.approx(b)
    # The deck spans the two hinges, its centre is the axis, its chord is 2 * 15.5.
    assert (g.lead_hinge + g.trail_hinge) / 2 == pytest.approx(g.axis)
    assert (g.trail_hinge - g.lead_hinge) * b == pytest.approx(2 * deck_half)
    assert g.axis == pytest.approx((3.0 - 4.0) / (2 * b))
    assert g.lead_hinge * b == pytest.approx(-b + 3.0)
    assert g.trail_hinge * b == pytest.approx(b - 4.0)
    assert deck_flap_coefficients(rho=1.2, speed=40.0, **g.kwargs()).M_nc.shape == (2, 4)


def test_zero_width_means_no_flap():
    g = flap_geometry(10.0, lead_width=0.0, trail_width=2.0)
    assert g.lead_hinge is None and g.trail_hinge == pytest.approx(0.8)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"half_chord": 0.0, "lead_width": 1, "trail_width": 1}, "half_chord"),
        ({"half_chord": 10, "lead_width": -1, "trail_width": 1}, "lead_width"),
        ({"half_chord": 10, "lead_width": 1, "trail_width": math.inf}, "trail_width"),
        ({"half_chord": 10, "lead_width": 12, "trail_width": 9}, "trail_width"),
        ({"half_chord": 10, "lead_width": 25, "trail_width": 1, "integral": False}, "lead_width"),
        ({"half_chord": 10, "lead_width": 11, "trail_width": 1}, "lead_width"),
    ],
)
def test_geometry_validation_names_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name}: must be"):
        flap_geometry(**kwargs)


# --------------------------------------------------------------------------
# Time-domain coefficients
# --------------------------------------------------------------------------

B, RHO, U = 15.5, 1.22, 45.0


def test_plain_deck_matches_paper_eq_8_and_13():
    co = deck_flap_coefficients(half_chord=B, rho=RHO, speed=U)
    # Paper's eq. 8 lists the loads' own coefficients; ours are minus those.
    np.testing.assert_allclose(co.M_nc[:, :2], np.diag([PI * RHO * B**2, PI * RHO * B**4 / 8]))
    np.testing.assert_allclose(
        co.C_nc[:, :2], [[0, PI * RHO * B**2 * U], [0, PI * RHO * B**3 * U / 2]]
    )
    np.testing.assert_allclose(co.w, [-2 * PI * RHO * U * B, PI * RHO * U * B**2])
    np.testing.assert_allclose(co.y0, [0, U, 0, 0])
    np.testing.assert_allclose(co.y1, [1, B / 2, 0, 0])
    assert not co.K_nc.any()
    assert not co.M_nc[:, 2:].any() and not co.C_nc[:, 2:].any()


def test_coefficients_are_read_only_and_shaped():
    co = deck_flap_coefficients(half_chord=B, rho=RHO, speed=U, lead_hinge=-0.8, trail_hinge=0.8)
    for name in ("M_nc", "C_nc", "K_nc"):
        assert getattr(co, name).shape == (2, 4)
    assert co.w.shape == (2,) and co.y0.shape == (4,) and co.y1.shape == (4,)
    with pytest.raises(ValueError):
        co.M_nc[0, 0] = 1.0
    assert COORDINATES == ("h", "alpha", "beta_t", "beta_l") and LOADS == ("P", "M")


def test_absent_flap_leaves_its_column_zero():
    only_trail = deck_flap_coefficients(half_chord=B, rho=RHO, speed=U, trail_hinge=0.8)
    only_lead = deck_flap_coefficients(half_chord=B, rho=RHO, speed=U, lead_hinge=-0.8)
    both = deck_flap_coefficients(half_chord=B, rho=RHO, speed=U, lead_hinge=-0.8, trail_hinge=0.8)
    for name in ("M_nc", "C_nc", "K_nc"):
        assert not getattr(only_trail, name)[:, 3].any()
        assert not getattr(only_lead, name)[:, 2].any()
        np.testing.assert_array_equal(getattr(both, name)[:, 2], getattr(only_trail, name)[:, 2])
        np.testing.assert_array_equal(getattr(both, name)[:, 3], getattr(only_lead, name)[:, 3])


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"half_chord": -1.0}, "half_chord"),
        ({"rho": 0.0}, "rho"),
        ({"speed": -1.0}, "speed"),
        ({"axis": 1.0}, "axis"),
        ({"lead_hinge": 0.2}, "lead_hinge"),
        ({"lead_hinge": -1.0}, "lead_hinge"),
        ({"trail_hinge": 1.0}, "trail_hinge"),
        ({"trail_hinge": -0.5}, "trail_hinge"),
    ],
)
def test_coefficient_validation_names_the_argument(kwargs, name):
    args = {"half_chord": B, "rho": RHO, "speed": U} | kwargs
    with pytest.raises(ValueError, match=rf"^{name}: must be"):
        deck_flap_coefficients(**args)


def _paper_corrected(b, rho, U, ct, cl):
    """The paper's eq. 29-44 with the misprints corrected, in the paper's conventions.

    Loads ``= +M q'' + C q' + K q + B Cc{C_y x}``; the paper's ``beta_l`` is
    leading edge *down* (the aileron angle of the wing-aileron-tab picture).
    """
    t, l = t_functions(ct), t_functions(cl)
    M = np.array(
        [
            [-PI * rho * b**2, 0, rho * b**3 * t["T1"], rho * b**3 * (l["T1"] - PI * cl)],
            [
                0,
                -PI * rho * b**4 / 8,  # eq. 29 prints +
                rho * b**4 * (t["T7"] + ct * t["T1"]),  # eq. 34 prints c_l
                rho * b**4 * (l["T7"] + cl * l["T1"] + PI / 8),  # eq. 35 prints "T - T7"
            ],
        ]
    )
    C = np.array(
        [
            [0, -PI * rho * b**2 * U, rho * U * b**2 * t["T4"], rho * U * b**2 * (l["T4"] + PI)],
            [
                0,
                -PI / 2 * rho * b**3 * U,
                -rho * b**3 * U * (t["T1"] - t["T8"] - ct * t["T4"] + t["T11"] / 2),
                -rho * b**3 * U * (l["T1"] - l["T8"] - cl * l["T4"] + l["T11"] / 2 - PI / 2),
            ],
        ]
    )
    K = np.zeros((2, 4))
    K[1, 2] = -rho * b**2 * U**2 * (t["T4"] + t["T10"])
    K[1, 3] = -rho * b**2 * U**2 * (l["T4"] + l["T10"])
    Bf = np.array([-2 * PI * rho * U * b, PI * rho * U * b**2])
    Cy = np.array(
        [
            0,
            U,
            t["T10"] * U / PI,
            l["T10"] * U / PI - U,
            1,
            b / 2,
            t["T11"] * b / (2 * PI),
            l["T11"] * b / (2 * PI) + b * (cl - 0.5),
        ]
    )
    return M, C, K, Bf, Cy


@pytest.mark.parametrize("ct, cl", [(0.8, -0.8), (0.6, -0.9)])
def test_corrected_paper_eq_29_to_44_map_onto_ours(ct, cl):
    co = deck_flap_coefficients(half_chord=B, rho=RHO, speed=U, lead_hinge=cl, trail_hinge=ct)
    M, C, K, Bf, Cy = _paper_corrected(B, RHO, U, ct, cl)
    # Our matrices are minus the paper's; our beta_l is minus the paper's.
    flip = np.array([-1.0, -1.0, -1.0, 1.0])
    np.testing.assert_allclose(co.M_nc, M * flip, rtol=1e-13, atol=1e-9)
    np.testing.assert_allclose(co.C_nc, C * flip, rtol=1e-13, atol=1e-9)
    np.testing.assert_allclose(co.K_nc, K * flip, rtol=1e-13, atol=1e-9)
    np.testing.assert_allclose(co.w, Bf)
    sense = np.array([1.0, 1.0, 1.0, -1.0])
    np.testing.assert_allclose(co.y0, Cy[:4] * sense, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(co.y1, Cy[4:] * sense, rtol=1e-13, atol=1e-12)


def test_leading_flap_is_pitch_about_hinge_minus_trailing_flap():
    a, e, k = 0.1, -0.7, 0.4
    L = section_loads(k, half_chord=B, rho=RHO, speed=U, axis=a, lead_hinge=e)
    plate = L[:, 1] + (a - e) * B * L[:, 0]  # pitch about the hinge
    # A trailing flap at c = e (outside trail_hinge's range), from NACA 496.
    cut = _naca496_loads(k, B, RHO, U, a, e)[:, 2]
    np.testing.assert_allclose(L[:, 3], plate - cut, rtol=1e-12)


# --------------------------------------------------------------------------
# Frequency domain against closed forms
# --------------------------------------------------------------------------


def _paper_eq_3_4(k: float, b: float, rho: float, U: float) -> np.ndarray:
    """Paper eq. 3-4 (plain Theodorsen, axis at mid-chord) per [h, alpha]."""
    s = 1j * k * U / b
    Cc = theodorsen(k)
    Q = np.array([s, U + s * b / 2])
    P = -PI * rho * b**2 * np.array([s**2, U * s]) - 2 * PI * rho * U * b * Cc * Q
    M = -PI * rho * b**2 * np.array([0, b * U * s / 2 + b**2 * s**2 / 8]) + (
        PI * rho * U * b**2 * Cc * Q
    )
    return np.array([P, M])


@pytest.mark.parametrize("k", [0.01, 0.2, 1.0, 3.0])
def test_heave_and_pitch_columns_are_plain_theodorsen(k):
    L = section_loads(k, half_chord=B, rho=RHO, speed=U, lead_hinge=-0.8, trail_hinge=0.8)
    np.testing.assert_allclose(L[:, :2], _paper_eq_3_4(k, B, RHO, U), rtol=1e-12)


def _naca496_loads(k: float, b: float, rho: float, U: float, a: float, c: float) -> np.ndarray:
    """NACA Report 496's P and M_alpha, read term by term, per [h, alpha, beta]."""
    t = t_functions(c, a)
    s = 1j * k * U / b
    Cc = theodorsen(k)
    Q = np.array([s, U + b * (0.5 - a) * s, t["T10"] * U / PI + b * t["T11"] / (2 * PI) * s])
    P = (
        -rho
        * b**2
        * np.array(
            [PI * s**2, U * PI * s - PI * b * a * s**2, -U * t["T4"] * s - t["T1"] * b * s**2]
        )
    )
    P = P - 2 * PI * rho * U * b * Cc * Q
    M = (
        -rho
        * b**2
        * np.array(
            [
                -a * PI * b * s**2,
                PI * (0.5 - a) * U * b * s + PI * b**2 * (1 / 8 + a * a) * s**2,
                (t["T4"] + t["T10"]) * U**2
                + (t["T1"] - t["T8"] - (c - a) * t["T4"] + t["T11"] / 2) * U * b * s
                - (t["T7"] + (c - a) * t["T1"]) * b**2 * s**2,
            ]
        )
    )
    M = M + 2 * PI * rho * U * b**2 * (a + 0.5) * Cc * Q
    return np.array([P, M])


@pytest.mark.parametrize("a, c", [(0.0, 0.8), (-0.2, 0.5), (0.15, 0.9)])
def test_trailing_flap_matches_naca_496_as_written(a, c):
    for k in (0.05, 0.5, 2.0):
        L = section_loads(k, half_chord=B, rho=RHO, speed=U, axis=a, trail_hinge=c)
        np.testing.assert_allclose(L[:, :3], _naca496_loads(k, B, RHO, U, a, c), rtol=1e-12)


def test_section_loads_is_the_time_domain_split_at_s_equal_i_omega():
    kw = {"half_chord": B, "rho": RHO, "speed": U, "axis": 0.05}
    co = deck_flap_coefficients(lead_hinge=-0.85, trail_hinge=0.75, **kw)
    k = np.array([[0.02, 0.3], [1.1, 2.7]])
    L = section_loads(k, lead_hinge=-0.85, trail_hinge=0.75, **kw)
    assert L.shape == (2, 2, 2, 4)
    for kk, LL in zip(k.ravel(), L.reshape(-1, 2, 4), strict=True):
        s = 1j * kk * U / B
        y = co.y0 + s * co.y1
        direct = -(s**2 * co.M_nc + s * co.C_nc + co.K_nc) + theodorsen(kk) * np.outer(co.w, y)
        np.testing.assert_allclose(LL, direct, rtol=1e-13)


def test_steady_limit_is_continuous():
    kw = {"half_chord": B, "rho": RHO, "speed": U, "lead_hinge": -0.8, "trail_hinge": 0.85}
    steady, slow = section_loads(0.0, **kw), section_loads(1e-9, **kw)
    np.testing.assert_allclose(steady, slow, rtol=1e-6, atol=1e-6 * np.abs(steady).max())
    assert section_loads(0.0, **kw).imag.max() == 0.0


@pytest.mark.parametrize("a", [0.0, 0.1])
@pytest.mark.parametrize("c", [0.5, 0.8, 0.9])
def test_quasi_steady_trailing_flap(c, a):
    L = section_loads(0.0, half_chord=B, rho=RHO, speed=U, axis=a, trail_hinge=c)
    q = RHO * U**2
    t = t_functions(c, a)
    # Lift slope 2 pi: P = -2 pi rho U^2 b alpha; moment at the quarter chord.
    assert L[0, 1].real == pytest.approx(-2 * PI * q * B)
    assert L[1, 1].real == pytest.approx(2 * PI * q * B**2 * (a + 0.5))
    # Flap effectiveness T10 / pi (lift) and the moment from T4 + T10.
    assert L[0, 2].real == pytest.approx(-2 * PI * q * B * t["T10"] / PI)
    assert L[1, 2].real == pytest.approx(
        q * B**2 * (-(t["T4"] + t["T10"]) + (2 * a + 1) * t["T10"])
    )
    # Glauert's flap theory, independently: cos(theta_h) = -c,
    # dCL/dbeta = 2 (pi - theta_h + sin theta_h), Cm_1/4 = -sin theta_h (1 - cos theta_h) / 2.
    theta = math.acos(-c)
    cl_beta = 2 * (PI - theta + math.sin(theta))
    cm_quarter = -math.sin(theta) * (1 - math.cos(theta)) / 2
    lift = q * B * cl_beta  # 1/2 rho U^2 (2 b) CL
    moment = 2 * q * B**2 * cm_quarter + lift * B * (a + 0.5)  # nose-up about the axis
    assert -L[0, 2].real == pytest.approx(lift)
    assert L[1, 2].real == pytest.approx(moment)


@pytest.mark.parametrize("e", [-0.6, -0.8, -0.9])
def test_quasi_steady_leading_flap(e):
    L = section_loads(0.0, half_chord=B, rho=RHO, speed=U, lead_hinge=e)
    q = RHO * U**2
    # A leading-edge-up flap is Glauert's camber z = (x - e b) beta ahead of
    # the hinge: its lift is the plate's 2 pi minus a trailing flap at e.
    theta = math.acos(-e)
    cl_beta = 2 * PI - 2 * (PI - theta + math.sin(theta))
    cm_quarter = math.sin(theta) * (1 - math.cos(theta)) / 2  # the plate has none
    assert -L[0, 3].real == pytest.approx(q * B * cl_beta)
    assert L[1, 3].real == pytest.approx(2 * q * B**2 * cm_quarter + q * B * cl_beta * B / 2)
    assert cl_beta > 0  # leading edge up raises lift


def test_flaps_of_vanishing_chord_carry_no_load():
    # Glauert: a trailing flap of chord eps b carries load ~ sqrt(eps); a
    # leading flap ~ eps^(3/2) (its camber sits where the plate's own
    # leading-edge suction already dominates).  Both vanish as eps -> 0.
    kw = {"half_chord": B, "rho": RHO, "speed": U}
    for eps in (1e-4, 1e-6):
        for k in (0.0, 0.3, 3.0):
            L = section_loads(k, lead_hinge=-1 + eps, trail_hinge=1 - eps, **kw)
            scale = np.abs(L[:, 1])  # the deck's own pitch column
            assert np.all(np.abs(L[:, 2]) < math.sqrt(eps) * scale)
            assert np.all(np.abs(L[:, 3]) < eps**1.5 * scale)


@settings(max_examples=40, deadline=None)
@given(
    b=st.floats(0.5, 50),
    rho=st.floats(0.5, 2),
    U=st.floats(1, 120),
    k=st.floats(0.0, 4),
    c=st.floats(0.05, 0.98),
    e=st.floats(-0.98, -0.05),
    a=st.floats(-0.3, 0.3),
)
def test_loads_scale_with_dynamic_pressure_and_chord(b, rho, U, k, c, e, a):
    L = section_loads(k, half_chord=b, rho=rho, speed=U, axis=a, lead_hinge=e, trail_hinge=c)
    unit = section_loads(
        k, half_chord=1.0, rho=1.0, speed=1.0, axis=a, lead_hinge=e, trail_hinge=c
    )
    # P ~ rho U^2 b per rad, M ~ rho U^2 b^2 per rad; heave per metre loses one b.
    scale = rho * U**2 * np.outer([b, b**2], [1 / b, 1, 1, 1])
    np.testing.assert_allclose(L, unit * scale, rtol=1e-10, atol=1e-12 * np.abs(L).max())


@pytest.mark.parametrize("bad", [-0.1, math.nan, math.inf])
def test_section_loads_rejects_bad_reduced_frequency(bad):
    with pytest.raises(ValueError, match=r"^k: must be"):
        section_loads([0.1, bad], half_chord=B, rho=RHO, speed=U)


def test_section_loads_needs_wind():
    with pytest.raises(ValueError, match=r"^speed: must be > 0"):
        section_loads(0.1, half_chord=B, rho=RHO, speed=0.0)


# --------------------------------------------------------------------------
# Against the discrete-vortex model
# --------------------------------------------------------------------------


def _vortex_errors(c: float, e: float, a: float, ks) -> np.ndarray:
    """Worst relative error per column [h, alpha, beta_t, beta_l] over ``ks``."""
    worst = np.zeros(4)
    for k in ks:
        exact = section_loads(
            k, half_chord=1.0, rho=1.0, speed=1.0, axis=a, lead_hinge=e, trail_hinge=c
        )
        vortex = vortex_load_matrix(k, axis=a, lead_hinge=e, trail_hinge=c)[:2]
        worst = np.maximum(worst, _rel_err(vortex, exact).max(axis=0))
    return worst


@pytest.mark.parametrize("c, e, a", HINGES)
def test_closed_forms_agree_with_vortex_model(c, e, a):
    worst = _vortex_errors(c, e, a, K_GRID)
    assert worst.max() < VORTEX_RTOL, dict(zip(COORDINATES, worst, strict=True))


def test_vortex_model_is_converged():
    # Doubling the meshes changes the extrapolated answer far below the tolerance.
    for k in (0.01, 3.0):
        coarse = vortex_load_matrix(k, lead_hinge=-0.9, trail_hinge=0.9, m=16)
        fine = vortex_load_matrix(k, lead_hinge=-0.9, trail_hinge=0.9, m=32)
        assert _rel_err(coarse[:2], fine[:2]).max() < VORTEX_RTOL / 5


@pytest.mark.slow
def test_vortex_model_dense_sweep():
    ks = np.geomspace(0.01, 3.0, 15)
    for c in (0.3, 0.5, 0.7, 0.8, 0.9, 0.95):
        for e in (-0.3, -0.6, -0.8, -0.9, -0.95):
            for a in (0.0, 0.1):
                worst = _vortex_errors(c, e, a, ks)
                assert worst.max() < VORTEX_RTOL, (c, e, a, worst)
