"""Tests of Theodorsen's function: the exact function and its continuation
(core.aero.theodorsen), RationalC (core.aero.rational_c) and every approximation
(core.aero.circulation_models).

Reference values come from outside the modules (published tables, the
paper's Bessel form, a Poisson-integral quadrature), never from the modules'
own output.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial import polynomial as npoly
from scipy.integrate import quad
from scipy.special import jv, yv

from core.aero.circulation_models import (
    MAX_FIT_ORDER,
    approximation,
    circulation,
    fit,
    jones,
    quartic,
)
from core.aero.rational_c import ERROR_GRID_POINTS, K_MAX, K_MIN, RationalC
from core.aero.theodorsen import theodorsen, theodorsen_s

# Documented error bounds (docs/method-theodorsen.md): measured values are
# jones 0.0145, corrected quartic 0.0041, fit(4) 0.0015, printed eq. 11 0.86.
MAX_ERROR_BOUND = {"jones": 0.02, "quartic": 0.005, "fit4": 0.002}
#: The printed eq. 11 must be shown to be wrong, by a wide margin.
PRINTED_QUARTIC_MIN_ERROR = 0.5


#: Every approximation by a test id; built lazily so collection stays cheap.
MODELS: dict[str, Callable[[], RationalC]] = {
    "jones": jones,
    "quartic": quartic,
    "quartic-printed": lambda: quartic(printed=True),
    **{f"fit{n}": functools.partial(fit, n) for n in range(1, MAX_FIT_ORDER + 1)},
}


# ---------------------------------------------------------------------------
# The exact function
# ---------------------------------------------------------------------------

# Theodorsen, NACA Report 496 (1935), and Bisplinghoff, Ashley & Halfman,
# Aeroelasticity (1955), table of F = Re C and G = Im C, four decimals.
TABULATED = [
    (0.1, 0.8319, -0.1723),
    (0.2, 0.7276, -0.1886),
    (0.3, 0.6650, -0.1793),
    (0.5, 0.5979, -0.1507),
    (1.0, 0.5394, -0.1003),
]


@pytest.mark.parametrize(("k", "F", "G"), TABULATED)
def test_exact_matches_tabulated_values(k: float, F: float, G: float) -> None:
    c = theodorsen(k)
    # Tables are rounded to 4 decimals: allow half a unit plus float slack.
    assert abs(c.real - F) <= 5.5e-5
    assert abs(c.imag - G) <= 5.5e-5


def test_exact_limits() -> None:
    assert theodorsen(0.0) == 1.0
    assert abs(theodorsen(1e-9) - 1.0) < 1e-7
    # C = 1/2 + O(1/k) with Im C ~ -1/(8k) for large k.
    assert abs(theodorsen(1e4) - 0.5) < 2e-5
    assert theodorsen_s(0.0) == 1.0
    assert abs(theodorsen_s(1e4) - 0.5) < 2e-5
    assert abs(theodorsen_s(1e3 * 1j) - theodorsen(1e3)) < 1e-12


def test_exact_preserves_shape_and_conjugate_symmetry() -> None:
    k = np.logspace(-2, 1, 12).reshape(3, 4)
    c = theodorsen(k)
    assert c.shape == (3, 4)
    np.testing.assert_allclose(theodorsen(-k), np.conj(c), rtol=0, atol=0)


def test_bessel_form_of_eq5_equals_hankel_form() -> None:
    k = np.logspace(-3, 2, 300)
    J0, J1, Y0, Y1 = jv(0, k), jv(1, k), yv(0, k), yv(1, k)
    eq5 = (J1 - 1j * Y1) / ((J1 + Y0) - 1j * (Y1 - J0))
    np.testing.assert_allclose(theodorsen(k), eq5, rtol=1e-12, atol=0)


# ---------------------------------------------------------------------------
# The analytic continuation
# ---------------------------------------------------------------------------


def test_continuation_equals_exact_on_axis_grid() -> None:
    k = np.logspace(-3, 2, 500)
    np.testing.assert_allclose(theodorsen_s(1j * k), theodorsen(k), rtol=1e-12, atol=0)


@settings(max_examples=50, deadline=None)
@given(st.floats(min_value=1e-4, max_value=100.0))
def test_continuation_equals_exact_on_axis(k: float) -> None:
    assert abs(theodorsen_s(1j * k) - theodorsen(k)) <= 1e-12


@pytest.mark.parametrize("s0", [0.3 + 0.0j, 0.05 + 0.4j, 1.0 + 2.0j, 3.0 - 0.5j])
def test_continuation_satisfies_cauchy_riemann(s0: complex) -> None:
    h = 1e-5
    d_dx = (theodorsen_s(s0 + h) - theodorsen_s(s0 - h)) / (2 * h)
    d_dy = (theodorsen_s(s0 + 1j * h) - theodorsen_s(s0 - 1j * h)) / (2 * h)
    # Analytic: dC/dy = i dC/dx (central differences are O(h^2) accurate).
    assert abs(d_dy - 1j * d_dx) <= 1e-7 * max(1.0, abs(d_dx))


def _poisson_integral(s0: complex) -> complex:
    """Bounded analytic C in Re s > 0 from its values on the axis only.

    ``C(sig + i w) = 1/2 + (1/pi) int (C(ik) - 1/2) sig / (sig^2 + (w - k)^2) dk``;
    ``C(ik)`` comes from the Hankel form, so this is independent of K0, K1.
    """
    sig, w = s0.real, s0.imag

    def integrand(k: float, part: int) -> float:
        v = complex(theodorsen(k)) - 0.5
        return (v.real, v.imag)[part] * sig / (sig**2 + (w - k) ** 2) / np.pi

    # Break the line at 0 (branch point of C) and around the kernel's peak.
    breaks = sorted({-1.0, 0.0, w, w + 1.0, w - 1.0})
    edges = [-np.inf, *breaks, np.inf]
    total = [0.5, 0.0]
    for part in (0, 1):
        for a, b in itertools.pairwise(edges):
            total[part] += quad(integrand, a, b, args=(part,), limit=200, epsrel=1e-11)[0]
    return complex(total[0], total[1])


@pytest.mark.parametrize("s0", [0.2 + 0.0j, 0.01 + 0.1j, 0.5 + 0.3j, 1.0 + 2.0j])
def test_continuation_equals_poisson_integral_of_axis_values(s0: complex) -> None:
    assert abs(theodorsen_s(s0) - _poisson_integral(s0)) <= 1e-10


def test_continuation_on_real_axis_is_real_and_decreasing() -> None:
    # C(sigma) = 1/2 + int phi'(tau) exp(-sigma tau) dtau with Wagner's phi
    # increasing: real, strictly decreasing from 1 to 1/2.
    sigma = np.logspace(-4, 3, 200)
    c = theodorsen_s(sigma)
    assert np.max(np.abs(c.imag)) <= 1e-15
    assert np.all(np.diff(c.real) < 0)
    assert c.real.min() > 0.5
    assert c.real.max() < 1.0


# ---------------------------------------------------------------------------
# Rational approximations: errors
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(MAX_ERROR_BOUND))
def test_max_error_below_documented_bound(name: str) -> None:
    model = {"jones": jones(), "quartic": quartic(), "fit4": fit(4)}[name]
    print(f"{model.name}: max error {model.max_error:.3g} at k = {model.max_error_k:.3g}")
    assert model.max_error < MAX_ERROR_BOUND[name]


def test_error_ranking_jones_quartic_fit4() -> None:
    # The paper calls its quartic more accurate than Jones; flaptui's fit(4),
    # with the same number of states, must do better still.
    assert fit(4).max_error < quartic().max_error < jones().max_error / 3


@pytest.mark.parametrize("name", MODELS)
def test_max_error_is_the_maximum_on_a_denser_grid(name: str) -> None:
    model = MODELS[name]()
    k = np.logspace(np.log10(K_MIN), np.log10(K_MAX), 5 * ERROR_GRID_POINTS)
    err = np.abs(model(1j * k) - theodorsen(k))
    assert model.max_error == pytest.approx(err.max(), rel=1e-4)
    assert K_MIN <= model.max_error_k <= K_MAX
    assert model.error(model.max_error_k) == pytest.approx(model.max_error, rel=1e-12)


def test_fit_error_decreases_with_order() -> None:
    errors = [fit(n).max_error for n in range(1, MAX_FIT_ORDER + 1)]
    print("fit max errors:", ", ".join(f"{e:.3g}" for e in errors))
    assert all(b < 0.8 * a for a, b in itertools.pairwise(errors))
    assert errors[-1] < 1e-4


@pytest.mark.parametrize("order", range(1, MAX_FIT_ORDER + 1))
def test_fit_limits_and_real_stable_poles(order: int) -> None:
    m = fit(order)
    assert m.order == order
    assert m.steady == pytest.approx(1.0, abs=1e-12)
    assert m.high_frequency == pytest.approx(0.5, abs=1e-12)
    assert np.all(np.abs(m.poles.imag) == 0.0)
    assert np.all(m.poles.real < 0.0)


def test_fit_is_cached() -> None:
    assert fit(4) is fit(4)


def test_jones_is_the_two_lag_form() -> None:
    s = np.array([0.01j, 0.3j, 2.0j, 0.5 + 0.5j])
    expected = 1 - 0.165 * s / (s + 0.0455) - 0.335 * s / (s + 0.3)
    np.testing.assert_allclose(jones()(s), expected, rtol=1e-14)
    np.testing.assert_allclose(np.sort(jones().poles.real), [-0.3, -0.0455], rtol=1e-12)
    assert jones().steady == pytest.approx(1.0, abs=1e-15)
    assert jones().high_frequency == pytest.approx(0.5, abs=1e-15)


# ---------------------------------------------------------------------------
# The paper's eq. 11: printed versus corrected
# ---------------------------------------------------------------------------

PRINTED_NUM = (0.995, 57.018, 23.788, 1895.463, 1523.247)
PRINTED_DEN = (1.0, 62.304, 807.784, 3060.678, 3033.763)


def _grid_max_error(num: tuple[float, ...], den: tuple[float, ...]) -> float:
    k = np.logspace(np.log10(K_MIN), np.log10(K_MAX), 801)
    return float(
        np.max(np.abs(npoly.polyval(1j * k, num) / npoly.polyval(1j * k, den) - theodorsen(k)))
    )


def test_printed_quartic_is_wrong_and_corrected_is_good() -> None:
    printed, corrected = quartic(printed=True), quartic()
    assert printed.num == PRINTED_NUM and printed.den == PRINTED_DEN
    assert corrected.num == (0.995, 57.018, 623.788, 1895.463, 1523.247)
    assert corrected.den == PRINTED_DEN
    print(f"printed eq. 11: {printed.max_error:.3g} at k = {printed.max_error_k:.3g}")
    print(f"corrected eq. 11: {corrected.max_error:.3g} at k = {corrected.max_error_k:.3g}")
    assert printed.max_error > PRINTED_QUARTIC_MIN_ERROR
    assert corrected.max_error < MAX_ERROR_BOUND["quartic"]
    # Printed: non-minimum-phase (zeros in the right half plane); corrected:
    # real negative zeros interlacing the real negative poles.
    assert np.any(printed.zeros.real > 0)
    assert np.all(np.abs(corrected.zeros.imag) < 1e-12)
    assert np.all(np.abs(corrected.poles.imag) < 1e-12)
    roots = np.r_[corrected.poles.real, corrected.zeros.real]
    kinds = np.r_[np.zeros(4), np.ones(4)][np.argsort(-roots)]  # 0 pole, 1 zero
    np.testing.assert_array_equal(kinds, [0, 1, 0, 1, 0, 1, 0, 1])  # from s = 0 leftwards


def test_only_the_623_reading_repairs_eq11() -> None:
    """Every one-character edit (substitute, delete, insert a digit) of every coefficient."""
    results = []
    for which, coefs in (("num", PRINTED_NUM), ("den", PRINTED_DEN)):
        for i, value in enumerate(coefs):
            if which == "den" and i == 0:
                continue  # the normalisation
            text = f"{value:.3f}"
            edits = set()
            for pos in range(len(text) + 1):
                for digit in "0123456789":
                    edits.add(text[:pos] + digit + text[pos:])
                    if pos < len(text) and text[pos] != ".":
                        edits.add(text[:pos] + digit + text[pos + 1 :])
                if pos < len(text) and text[pos] != ".":
                    edits.add(text[:pos] + text[pos + 1 :])
            for edit in edits - {text}:
                num, den = list(PRINTED_NUM), list(PRINTED_DEN)
                (num if which == "num" else den)[i] = float(edit)
                results.append((_grid_max_error(tuple(num), tuple(den)), which, i, edit))
    results.sort()
    best, runner_up = results[0], results[1]
    assert best[1:] == ("num", 2, "623.788")
    assert best[0] < 0.005
    assert runner_up[0] > 20 * best[0]


def test_least_squares_value_of_the_suspect_coefficient_is_623_788() -> None:
    # With the other eight coefficients as printed, N/D is linear in num[2]:
    # N/D = N0/D + num[2] s^2/D. Solve for it by least squares on the axis.
    k = np.logspace(np.log10(K_MIN), np.log10(K_MAX), 2001)
    s = 1j * k
    den = npoly.polyval(s, PRINTED_DEN)
    rest = npoly.polyval(s, (*PRINTED_NUM[:2], 0.0, *PRINTED_NUM[3:])) / den
    col = s**2 / den
    rhs = theodorsen(k) - rest
    x = np.linalg.lstsq(np.r_[col.real, col.imag][:, None], np.r_[rhs.real, rhs.imag], rcond=None)[
        0
    ][0]
    assert x == pytest.approx(623.788, rel=1e-3)


def test_coefficient_ratios_fall_smoothly_from_one_to_a_half() -> None:
    ratios = np.array(quartic().num) / np.array(quartic().den)
    assert np.all(np.diff(ratios) < 0)
    assert ratios[0] == pytest.approx(1.0, abs=0.01)
    assert ratios[-1] == pytest.approx(0.5, abs=0.01)
    printed = np.array(PRINTED_NUM) / np.array(PRINTED_DEN)
    assert not np.all(np.diff(printed) < 0)


# ---------------------------------------------------------------------------
# State-space realisations
# ---------------------------------------------------------------------------

S_POINTS = np.array([1e-3j, 0.05j, 0.3j, 1.0j, 10.0j, 0.2 + 0.1j, 2.0 + 0.0j])


def _transfer(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, s: complex) -> complex:
    n = A.shape[0]
    return complex((D + C @ np.linalg.solve(s * np.eye(n) - A, B))[0, 0])


@pytest.mark.parametrize("name", MODELS)
def test_state_space_reproduces_rational_function(name: str) -> None:
    model = MODELS[name]()
    A, B, C, D = model.state_space()
    n = model.order
    assert A.shape == (n, n) and B.shape == (n, 1) and C.shape == (1, n) and D.shape == (1, 1)
    assert all(np.isrealobj(m) for m in (A, B, C, D))
    assert D[0, 0] == pytest.approx(model.high_frequency, rel=1e-14)
    ss = np.array([_transfer(A, B, C, D, s) for s in S_POINTS])
    # The printed quartic has cancelling numerator terms: a looser round-off.
    tol = 1e-10 if name == "quartic-printed" else 1e-12
    np.testing.assert_allclose(ss, model(S_POINTS), rtol=tol, atol=0)
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(A)), np.sort_complex(model.poles), rtol=1e-9, atol=1e-14
    )


@pytest.mark.parametrize("name", MODELS)
def test_poles_are_stable(name: str) -> None:
    model = MODELS[name]()
    assert model.is_stable
    assert np.all(np.linalg.eigvals(model.state_space()[0]).real < 0)


@pytest.mark.parametrize(
    ("num", "den"),
    [
        ((1.0,), (1.0, 2.0, 1.0)),  # repeated pole: companion-form fallback
        ((1.0, 0.3), (1.0, 0.2, 1.0)),  # complex pair: 2x2 modal block
        ((0.5, 0.1, 2.0), (1.0, 0.7, 1.5)),  # biproper with complex pair
        ((3.0,), (2.0,)),  # order 0: a pure gain
    ],
)
def test_state_space_general_forms(num: tuple[float, ...], den: tuple[float, ...]) -> None:
    model = RationalC("test", num, den)
    A, B, C, D = model.state_space()
    for s in S_POINTS:
        assert _transfer(A, B, C, D, s) == pytest.approx(complex(model(s)), rel=1e-12)


# ---------------------------------------------------------------------------
# Validation and look-up
# ---------------------------------------------------------------------------


def test_rationalc_validation_names_the_field() -> None:
    with pytest.raises(ValueError, match=r"RationalC\.num: degree 2 exceeds"):
        RationalC("bad", (1.0, 2.0, 3.0), (1.0, 1.0))
    with pytest.raises(ValueError, match=r"RationalC\.den: must be finite"):
        RationalC("bad", (1.0,), (1.0, np.nan))
    with pytest.raises(ValueError, match=r"RationalC\.den: must not be identically zero"):
        RationalC("bad", (1.0,), (0.0, 0.0))


def test_rationalc_is_frozen_and_hashable() -> None:
    m = jones()
    with pytest.raises(AttributeError):
        m.name = "other"  # type: ignore[misc]
    assert hash(m) == hash(RationalC("jones", m.num, m.den))
    assert not m.poles.flags.writeable


def test_approximation_lookup() -> None:
    assert approximation("jones") is jones()
    assert approximation("quartic") is quartic()
    assert approximation("fit", 3) is fit(3)
    assert approximation("fit").order == 4
    with pytest.raises(ValueError, match="'jones', 'quartic', 'fit'"):
        approximation("roger")


@pytest.mark.parametrize("order", [0, 9, 2.5, True, "4"])
def test_fit_rejects_bad_orders(order: object) -> None:
    with pytest.raises(ValueError, match="order"):
        fit(order)  # type: ignore[arg-type]


def test_circulation_models() -> None:
    k = np.array([[0.05, 0.2], [1.0, 3.0]])
    np.testing.assert_array_equal(circulation(k), theodorsen(k))
    for model in ("jones", "quartic", "fit"):
        c = circulation(k, model)
        assert c.shape == k.shape
        np.testing.assert_allclose(c, approximation(model)(1j * k), rtol=0, atol=0)
        assert np.max(np.abs(c - theodorsen(k))) < 0.02
    np.testing.assert_allclose(circulation(0.3, "fit", 6), fit(6)(0.3j))
    with pytest.raises(ValueError, match="'exact', 'jones', 'quartic', 'fit'"):
        circulation(0.1, "wagner")
