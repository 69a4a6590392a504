"""Tests of core.aero.flutter_derivatives (thin plate, sign check), core.aero.derivatives_csv
(CSV tables) and core.aero.roger (Roger fit).

The thin-plate derivatives are checked against Theodorsen's loads written out
here from NACA Report 496 (a = 0, no flap: an independent route from the
paper's eq. 20), against hand values from the published table of F and G, and
against their K -> 0 and K -> inf limits.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.aero.derivatives_csv import load_table, save_table
from core.aero.flutter_derivatives import (
    DERIVATIVE_NAMES,
    FlutterDerivatives,
    check_signs,
    thin_plate,
)
from core.aero.roger import default_poles, roger_fit
from core.aero.theodorsen import theodorsen
from core.errors import InputError

RHO = 1.225  # kg/m^3
B = 31.0  # m, Great Belt deck width
b = B / 2.0

#: Bounds asserted on the thin-plate fits (steady slopes pinned, the default).
#: Measured (docs/method-flutter-derivatives.md section 4): 0.51 % and 1.19 %
#: with the rule's poles, 0.10 % and 0.20 % with optimised poles.
FIT_BOUND_K005_3 = 0.007  # 4 poles by the rule, K in [0.05, 3]
FIT_BOUND_K002_8 = 0.015  # the same on the lead's default table, K in [0.02, 8]
OPT_BOUND_K005_3 = 0.002  # optimised poles, K in [0.05, 3]
OPT_BOUND_K002_8 = 0.003


def dimensionless_scale() -> np.ndarray:
    """``Q / Q_tilde``: 1/2 rho [[1, B], [B, B^2]] (eq. 22)."""
    return 0.5 * RHO * np.array([[1.0, B], [B, B**2]])


# ---------------------------------------------------------------------------
# Theodorsen's loads (NACA Report 496, a = 0, no flap)
# ---------------------------------------------------------------------------


def theodorsen_loads(K: float, U: float, h0: complex, a0: complex) -> tuple[complex, complex]:
    """Complex amplitudes of Theodorsen's P (down) and M_alpha (nose-up), harmonic motion.

    P = -rho b^2 (U pi a' + pi h'') - 2 pi rho U b C (U a + h' + b/2 a')
    M = -rho b^2 (pi/2 U b a' + pi b^2/8 a'') + pi rho U b^2 C (U a + h' + b/2 a')
    with ' = d/dt -> i omega, omega = K U / B, C = C(k), k = K / 2.
    """
    w = K * U / B
    C = theodorsen(K / 2.0)
    hd, hdd = 1j * w * h0, -(w**2) * h0
    ad, add = 1j * w * a0, -(w**2) * a0
    Qc = U * a0 + hd + b / 2.0 * ad
    P = -RHO * b**2 * (U * np.pi * ad + np.pi * hdd) - 2.0 * np.pi * RHO * U * b * C * Qc
    M = -RHO * b**2 * (np.pi / 2.0 * U * b * ad + np.pi * b**2 / 8.0 * add) + (
        np.pi * RHO * U * b**2 * C * Qc
    )
    return complex(P), complex(M)


def scanlan_loads(
    fd: FlutterDerivatives, i: int, U: float, h0: complex, a0: complex
) -> tuple[complex, complex]:
    """Eq. 18-19 evaluated term by term at row ``i`` (derivatives as phasors)."""
    K = fd.K[i]
    w = K * U / B
    hd, ad = 1j * w * h0, 1j * w * a0
    L = (
        0.5
        * RHO
        * U**2
        * B
        * (
            K * fd.H1[i] * hd / U
            + K * fd.H2[i] * B * ad / U
            + K**2 * fd.H3[i] * a0
            + K**2 * fd.H4[i] * h0 / B
        )
    )
    M = (
        0.5
        * RHO
        * U**2
        * B**2
        * (
            K * fd.A1[i] * hd / U
            + K * fd.A2[i] * B * ad / U
            + K**2 * fd.A3[i] * a0
            + K**2 * fd.A4[i] * h0 / B
        )
    )
    return L, M


MOTIONS = [(1.0, 0.0), (0.0, 1.0), (0.3 - 0.2j, 0.01 + 0.02j)]  # (h0 in m, alpha0 in rad)


def test_thin_plate_reproduces_theodorsen_loads() -> None:
    K = np.geomspace(0.01, 10.0, 61)
    fd = thin_plate(K)
    Q = fd.q_matrix(RHO, B)
    U = 40.0
    for i in range(K.size):
        for h0, a0 in MOTIONS:
            P, M = theodorsen_loads(K[i], U, h0, a0)
            L18, M19 = scanlan_loads(fd, i, U, h0, a0)
            LQ, MQ = U**2 * Q[i] @ np.array([h0, a0])
            # Scale: the larger of the two load amplitudes per unit motion.
            scale_L = max(abs(P), 1e-300)
            scale_M = max(abs(M), 1e-300)
            assert abs(L18 - P) <= 1e-10 * scale_L, (K[i], h0, a0)
            assert abs(M19 - M) <= 1e-10 * scale_M, (K[i], h0, a0)
            assert abs(LQ - P) <= 1e-10 * scale_L, (K[i], h0, a0)
            assert abs(MQ - M) <= 1e-10 * scale_M, (K[i], h0, a0)


@settings(max_examples=40, deadline=None)
@given(
    K=st.floats(0.01, 10.0),
    U=st.floats(1.0, 100.0),
    h0=st.complex_numbers(max_magnitude=2.0, allow_nan=False, allow_infinity=False),
    a0=st.complex_numbers(max_magnitude=0.1, allow_nan=False, allow_infinity=False),
)
def test_q_matrix_matches_theodorsen_for_any_motion(K, U, h0, a0) -> None:
    Q = thin_plate([K]).q_matrix(RHO, B)[0]
    P, M = theodorsen_loads(K, U, h0, a0)
    LQ, MQ = U**2 * Q @ np.array([h0, a0])
    # Compare with the size each load would have from the larger motion term.
    scale = U**2 * np.abs(Q) @ np.array([abs(h0), abs(a0)])
    assert abs(LQ - P) <= 1e-10 * scale[0] + 1e-300
    assert abs(MQ - M) <= 1e-10 * scale[1] + 1e-300


# K = 2 k with F, G from Theodorsen's table (NACA 496; Bisplinghoff-Ashley-Halfman)
# at k = 0.1, 0.5, 1.0, and the eight derivatives worked out from them.
HAND = {
    0.2: (-26.1349, 12.6771, -132.0278, -3.8422, 6.5337, -7.0963, 33.056, 1.3532),
    1.0: (-3.7567, -1.5631, -3.9934, 0.6239, 0.9392, -0.3946, 1.0474, 0.2367),
    2.0: (-1.6946, -1.0515, -0.9261, 1.2557, 0.4236, -0.1298, 0.2806, 0.0788),
}


@pytest.mark.parametrize("K", sorted(HAND))
def test_thin_plate_hand_values(K: float) -> None:
    fd = thin_plate([K])
    for name, expected in zip(DERIVATIVE_NAMES, HAND[K], strict=True):
        # F, G were rounded to 4 decimals: allow 0.2 % (and 2e-4 absolute).
        assert getattr(fd, name)[0] == pytest.approx(expected, rel=2e-3, abs=2e-4), name


def test_thin_plate_limits() -> None:
    hi = thin_plate([1e4])
    # C -> 1/2: H1* K -> -pi, A1* K -> pi/4, H4* -> pi/2, A3* -> pi/64 (apparent mass).
    assert hi.H1[0] * 1e4 == pytest.approx(-np.pi, rel=1e-3)
    assert hi.A1[0] * 1e4 == pytest.approx(np.pi / 4, rel=1e-3)
    assert hi.H4[0] == pytest.approx(np.pi / 2, rel=1e-3)
    assert hi.A3[0] == pytest.approx(np.pi / 64, rel=1e-3)
    lo = thin_plate([1e-5])
    # C -> 1: steady lift slope 2 pi (down: -), moment pi/2 about mid-chord.
    assert lo.K[0] ** 2 * lo.H3[0] == pytest.approx(-2 * np.pi, rel=1e-3)
    assert lo.K[0] ** 2 * lo.A3[0] == pytest.approx(np.pi / 2, rel=1e-3)
    assert lo.H1[0] * 1e-5 == pytest.approx(-2 * np.pi, rel=1e-3)
    Q = lo.q_matrix(RHO, B)[0]
    np.testing.assert_allclose(Q, lo.q_steady(RHO, B), atol=1e-3 * RHO * B**2)


def test_vr_is_two_pi_over_k() -> None:
    fd = thin_plate([0.5, 1.0, 2.0])
    np.testing.assert_allclose(fd.Vr, 2 * np.pi / np.array([0.5, 1.0, 2.0]))


@pytest.mark.parametrize(
    ("K", "match"),
    [([1.0, 0.5], "strictly increasing"), ([0.0, 1.0], "> 0"), ([1.0, np.nan], "finite")],
)
def test_bad_k_raises(K, match) -> None:
    with pytest.raises(InputError, match=match):
        thin_plate(K)


def test_mismatched_lengths_raise() -> None:
    fd = thin_plate([0.5, 1.0, 2.0])
    fields = {n: getattr(fd, n) for n in ("K", *DERIVATIVE_NAMES)}
    fields["A3"] = fields["A3"][:2]
    with pytest.raises(InputError, match=r"derivatives\.A3: must have one value per K"):
        FlutterDerivatives(**fields)


def test_q_matrix_rejects_bad_rho() -> None:
    with pytest.raises(InputError, match="rho"):
        thin_plate([1.0]).q_matrix(-1.0, B)


# ---------------------------------------------------------------------------
# CSV tables
# ---------------------------------------------------------------------------

TABLE_K = np.geomspace(0.1, 5.0, 12)


def assert_same_table(a: FlutterDerivatives, b_: FlutterDerivatives, rtol: float) -> None:
    for name in ("K", *DERIVATIVE_NAMES):
        np.testing.assert_allclose(getattr(a, name), getattr(b_, name), rtol=rtol, err_msg=name)


@pytest.mark.parametrize(("abscissa", "rtol"), [("K", 0.0), ("Vr", 1e-13)])
def test_csv_round_trip(tmp_path: Path, abscissa: str, rtol: float) -> None:
    fd = thin_plate(TABLE_K)
    path = save_table(fd, tmp_path / f"plate-{abscissa}.csv", abscissa=abscissa)
    header = next(ln for ln in path.read_text().splitlines() if not ln.startswith("#"))
    assert header.split(",")[0] == abscissa
    back = load_table(path)
    assert_same_table(back, fd, rtol)
    assert back.warnings == ()
    assert back.source == str(path)


def test_csv_spellings_comments_and_order(tmp_path: Path) -> None:
    fd = thin_plate(TABLE_K)
    names = ["a1*", "H1*", " h2 ", "H3", "h4*", "A2", "a3", "A4 *"]
    cols = {"a1*": fd.A1, "H1*": fd.H1, " h2 ": fd.H2, "H3": fd.H3, "h4*": fd.H4,
            "A2": fd.A2, "a3": fd.A3, "A4 *": fd.A4}  # fmt: skip
    lines = ["# measured, made up for the test", "", "VR," + ",".join(names) + ",P1*"]
    for i in np.argsort(fd.Vr):  # ascending Vr = descending K
        lines.append(",".join(f"{v:.17g}" for v in [fd.Vr[i], *(cols[n][i] for n in names), 0.0]))
    path = tmp_path / "spellings.csv"
    path.write_text("\n".join(lines) + "\n")
    back = load_table(path)
    assert_same_table(back, fd, 1e-13)
    assert len(back.warnings) == 1 and "ignored column(s) 'P1*'" in back.warnings[0]


GOOD_HEADER = "K,H1,H2,H3,H4,A1,A2,A3,A4"


def good_rows(n: int = 6) -> list[str]:
    fd = thin_plate(np.linspace(0.3, 3.0, n))
    return [
        ",".join(f"{v:.6g}" for v in [fd.K[i], *(getattr(fd, m)[i] for m in DERIVATIVE_NAMES)])
        for i in range(n)
    ]


def replace_cell(row: str, col: int, value: str) -> str:
    cells = row.split(",")
    cells[col] = value
    return ",".join(cells)


BAD_TABLES = {
    "missing column": (
        [
            GOOD_HEADER.replace(",H3", ""),
            *[",".join(r.split(",")[:3] + r.split(",")[4:]) for r in good_rows()],
        ],
        r"missing column\(s\) H3",
    ),
    "non-numeric": (
        [GOOD_HEADER, *good_rows()[:2], replace_cell(good_rows()[2], 6, "abc"), *good_rows()[3:]],
        r"line 4, column 'A2': not a number: 'abc'",
    ),
    "too few rows": ([GOOD_HEADER, *good_rows(4)], "has 4 data row.*at least 5"),
    "NaN": (
        [GOOD_HEADER, replace_cell(good_rows()[0], 3, "nan"), *good_rows()[1:]],
        r"line 2, column 'H3': must be a finite number, got 'nan'",
    ),
    "inf": (
        [GOOD_HEADER, *good_rows()[:5], replace_cell(good_rows()[5], 8, "inf")],
        r"line 7, column 'A4': must be a finite number",
    ),
    "empty cell": (
        [GOOD_HEADER, replace_cell(good_rows()[0], 1, ""), *good_rows()[1:]],
        r"line 2, column 'H1': not a number: ''",
    ),
    "lower-case k": ([GOOD_HEADER.replace("K", "k", 1), *good_rows()], r"column 'k': ambiguous"),
    "no abscissa": (
        [GOOD_HEADER[2:], *[r.split(",", 1)[1] for r in good_rows()]],
        r"missing column 'K'.*or 'Vr'",
    ),
    "both K and Vr": ([GOOD_HEADER + ",Vr", *[r + ",1" for r in good_rows()]], "not both"),
    "duplicate": ([GOOD_HEADER + ",h1*", *[r + ",1" for r in good_rows()]], "'H1' appears twice"),
    "short row": (
        [GOOD_HEADER, *good_rows()[:3], "0.9,1,2", *good_rows()[3:]],
        "line 5: 3 values",
    ),
    "unsorted": (
        [GOOD_HEADER, *good_rows()[:2], good_rows()[4], good_rows()[2], *good_rows()[5:]],
        r"line 5, column 'K': rows must be sorted",
    ),
    "repeated K": (
        [GOOD_HEADER, good_rows()[0], *good_rows()],
        r"line 3, column 'K': rows must be sorted",
    ),
    "K not positive": (
        [GOOD_HEADER, replace_cell(good_rows()[0], 0, "-0.1"), *good_rows()[1:]],
        r"line 2, column 'K': must be > 0",
    ),
    "empty": (["# only a comment"], "is empty"),
}


@pytest.mark.parametrize("case", sorted(BAD_TABLES))
def test_bad_csv_raises_naming_the_problem(tmp_path: Path, case: str) -> None:
    lines, match = BAD_TABLES[case]
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=match) as info:
        load_table(path)
    assert str(path) in str(info.value)


def test_good_rows_fixture_loads(tmp_path: Path) -> None:
    # The bad tables above are single edits of this one, which must load.
    path = tmp_path / "good.csv"
    path.write_text("\n".join([GOOD_HEADER, *good_rows()]) + "\n")
    assert len(load_table(path)) == 6


def test_missing_file_raises(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="file not found"):
        load_table(tmp_path / "nope.csv")


# ---------------------------------------------------------------------------
# Sign and normalisation check
# ---------------------------------------------------------------------------


def scaled(fd: FlutterDerivatives, **factors: float) -> FlutterDerivatives:
    """The table with some derivatives multiplied by factors (e.g. H1=-1)."""
    return dataclasses.replace(
        fd, **{n: getattr(fd, n) * f for n, f in factors.items()}, steady_slopes=None
    )


def test_thin_plate_passes_sign_check() -> None:
    assert check_signs(thin_plate(np.geomspace(0.01, 10.0, 50))) == []


def test_flipped_h_convention_warns(tmp_path: Path) -> None:
    # h positive up (loads as ours): every term in h changes sign.
    flipped = scaled(thin_plate(TABLE_K), H1=-1, H4=-1, A1=-1, A4=-1)
    path = save_table(flipped, tmp_path / "h-up.csv")
    warnings = load_table(path).warnings
    assert len(warnings) == 1
    assert "H1*, A1* have the opposite sign" in warnings[0]
    assert "(h positive up)" in warnings[0]


def test_lift_up_and_h_up_warns_about_coupling_terms() -> None:
    # Lift and h both positive up: the h-L and alpha-M terms keep their sign,
    # the coupling terms H2*, H3*, A1*, A4* change it.
    warnings = check_signs(scaled(thin_plate(TABLE_K), H2=-1, H3=-1, A1=-1, A4=-1))
    assert len(warnings) == 1
    assert "H3*, A1*" in warnings[0] and "lift positive up, h positive up" in warnings[0]


def test_lift_positive_up_warns() -> None:
    warnings = check_signs(scaled(thin_plate(TABLE_K), H1=-1, H2=-1, H3=-1, H4=-1))
    assert "(lift positive up)" in warnings[0]


def test_positive_a2_alone_mentions_torsional_flutter() -> None:
    warnings = check_signs(scaled(thin_plate(TABLE_K), A2=-1))
    assert len(warnings) == 1 and "torsional flutter" in warnings[0]


def test_half_chord_normalisation_warns() -> None:
    # Derivatives defined with b and k = omega b / U: 2x (H1, H4, A1, A4), 4x the rest.
    fd = thin_plate(TABLE_K)
    b_table = scaled(fd, H1=2, H4=2, A1=2, A4=2, H2=4, H3=4, A2=4, A3=4)
    warnings = check_signs(b_table)
    assert len(warnings) == 1 and "normalisation" in warnings[0]
    assert "check_signs" not in warnings[0]
    assert any("normalisation" in w for w in check_signs(scaled(fd, **dict.fromkeys(
        DERIVATIVE_NAMES, 0.5))))  # fmt: skip


def test_noisy_plate_passes_sign_check() -> None:
    # 10 % scatter on every value is a measured table, not another convention.
    rng = np.random.default_rng(1)
    fd = thin_plate(TABLE_K)
    noisy = scaled(
        fd, **{n: 1 + 0.1 * rng.standard_normal(TABLE_K.size) for n in DERIVATIVE_NAMES}
    )
    assert check_signs(noisy) == []


# ---------------------------------------------------------------------------
# Roger's approximation
# ---------------------------------------------------------------------------


def test_default_poles_are_log_midpoints() -> None:
    np.testing.assert_allclose(default_poles([0.1, 10.0], 2), [10**-0.5, 10**0.5])
    g = default_poles(np.geomspace(0.05, 3.0, 9))
    assert g.size == 4 and 0.05 < g[0] < g[-1] < 3.0
    np.testing.assert_allclose(np.diff(np.log(g)), np.log(60.0) / 4)
    # With P0 pinned at K = 0 the range starts a factor 4 lower.
    pinned = default_poles([0.05, 3.0], 4, steady_pinned=True)
    np.testing.assert_allclose(pinned, default_poles([0.05 / 4, 3.0], 4))
    assert roger_fit(thin_plate([0.05, 0.3, 1.0, 3.0]), rho=RHO, B=B).poles[0] < 0.05


@pytest.mark.parametrize(
    ("K_range", "bound"), [((0.05, 3.0), FIT_BOUND_K005_3), ((0.02, 8.0), FIT_BOUND_K002_8)]
)
def test_thin_plate_fit_is_accurate(K_range, bound) -> None:
    fd = thin_plate(np.geomspace(*K_range, 60))
    fit = roger_fit(fd, rho=RHO, B=B)
    assert fit.poles.shape == (4,) and fit.P.shape == (4, 2, 2)
    assert fit.error.overall_max < bound
    assert np.all(fit.error.max_rel < bound)
    # Between the table's points too: a dense grid over the same range.
    dense = fit.error_against(thin_plate(np.geomspace(*K_range, 400)))
    assert dense.overall_max < bound
    assert fit.error.overall_rms <= fit.error.overall_max


def test_fit_reproduces_q_at_table_points() -> None:
    fd = thin_plate(np.geomspace(0.05, 3.0, 30))
    fit = roger_fit(fd, rho=RHO, B=B)
    Q = fd.q_matrix(RHO, B)
    rel = np.abs(fit.evaluate(1j * fd.K) - Q) / np.abs(Q)
    np.testing.assert_allclose(rel.max(axis=0), fit.error.max_rel, rtol=1e-12)


def test_quasi_steady_limit() -> None:
    fd = thin_plate(np.geomspace(0.01, 10.0, 80))
    Q0 = 0.5 * RHO * np.array([[0.0, -2 * np.pi * B], [0.0, np.pi / 2 * B**2]])
    # Free fit: P0 = Q_hat(0) is extrapolated from K = 0.01; it must equal
    # the steady slopes within the fit's own error.
    free = roger_fit(fd, rho=RHO, B=B, pin_steady=False)
    assert not free.steady_pinned
    np.testing.assert_array_equal(free.P0[:, 0], 0.0)  # steady heave: no load
    rel = np.abs(free.P0[:, 1] - Q0[:, 1]) / np.abs(Q0[:, 1])
    assert np.all(rel <= free.error.overall_max), (rel, free.error.overall_max)
    np.testing.assert_allclose(free.evaluate(0.0), free.P0)
    # Pinned (the default when the slopes are known): exact.
    pinned = roger_fit(fd, rho=RHO, B=B)
    assert pinned.steady_pinned
    np.testing.assert_allclose(pinned.P0, Q0, rtol=1e-14, atol=0.0)
    assert pinned.error.overall_max < 2 * free.error.overall_max


def test_p2_is_the_apparent_mass() -> None:
    # Only P2 multiplies s^2: B^2 P2 = -(pi rho b^2, pi rho b^4 / 8) on the diagonal.
    fit = roger_fit(thin_plate(np.geomspace(0.02, 8.0, 120)), rho=RHO, B=B)
    added = B**2 * fit.P2
    assert added[0, 0] == pytest.approx(-np.pi * RHO * b**2, rel=0.01)
    assert added[1, 1] == pytest.approx(-np.pi * RHO * b**4 / 8, rel=0.03)
    assert abs(added[0, 1]) < 0.01 * np.pi * RHO * b**3


@pytest.mark.parametrize(
    ("K_range", "bound"), [((0.05, 3.0), OPT_BOUND_K005_3), ((0.02, 8.0), OPT_BOUND_K002_8)]
)
def test_optimised_poles_are_not_worse(K_range, bound) -> None:
    fd = thin_plate(np.geomspace(*K_range, 60))
    rule = roger_fit(fd, rho=RHO, B=B)
    opt = roger_fit(fd, rho=RHO, B=B, optimise=True)
    assert opt.error.overall_rms <= rule.error.overall_rms
    assert opt.error.overall_max <= rule.error.overall_max
    assert opt.error.overall_max < bound
    assert opt.pole_rule == "log mid-points from K_min/4, optimised"
    assert np.all(opt.poles > 0) and np.all(np.diff(opt.poles) > 0)


def test_optimised_poles_on_scattered_data() -> None:
    # A 'measured' table: the plate with 3 % scatter, 15 rows.
    rng = np.random.default_rng(7)
    K = np.geomspace(0.2, 4.0, 15)
    fd = thin_plate(K)
    noisy = scaled(fd, **{n: 1 + 0.03 * rng.standard_normal(K.size) for n in DERIVATIVE_NAMES})
    rule = roger_fit(noisy, rho=RHO, B=B)
    opt = roger_fit(noisy, rho=RHO, B=B, optimise=True)
    assert not rule.steady_pinned  # scaled() dropped the slopes
    assert opt.error.overall_rms <= rule.error.overall_rms
    assert np.all(opt.poles >= K[0] / 10 * (1 - 1e-9)) and np.all(opt.poles <= K[-1] * 10)


def test_given_poles_are_used() -> None:
    fd = thin_plate(np.geomspace(0.05, 3.0, 30))
    fit = roger_fit(fd, rho=RHO, B=B, poles=(1.0, 0.1, 0.3))
    np.testing.assert_allclose(fit.poles, [0.1, 0.3, 1.0])
    assert fit.pole_rule == "given" and fit.P.shape == (3, 2, 2)


def test_time_domain_form_matches_evaluate() -> None:
    # Docstring claim used by the state space: with s physical (1/s),
    # U^2 [P0 + P1 (B/U) s + P2 (B/U)^2 s^2 + sum P_j s / (s + (U/B) gamma_j)]
    # equals U^2 Q_hat(s B / U), i.e. X_j' = q' - (U/B) gamma_j X_j.
    fit = roger_fit(thin_plate(np.geomspace(0.05, 3.0, 30)), rho=RHO, B=B)
    U = 45.0
    for s in (0.3j, 0.05 + 1.2j, -0.02 + 0.4j):
        direct = fit.P0 + fit.P1 * (B / U) * s + fit.P2 * (B / U) ** 2 * s**2
        for Pj, g in zip(fit.P, fit.poles, strict=True):
            direct = direct + Pj * s / (s + (U / B) * g)
        np.testing.assert_allclose(U**2 * direct, U**2 * fit.evaluate(s * B / U), rtol=1e-13)


def test_evaluate_shapes_and_symmetry() -> None:
    fit = roger_fit(thin_plate(np.geomspace(0.05, 3.0, 30)), rho=RHO, B=B)
    s = np.array([[0.1j, 0.2 + 0.5j], [1j, 2j]])
    out = fit.evaluate(s)
    assert out.shape == (2, 2, 2, 2) and out.dtype == complex
    assert fit.evaluate(0.5j).shape == (2, 2)
    # Real coefficient matrices: Q_hat(conj s) = conj Q_hat(s).
    np.testing.assert_allclose(fit.evaluate(np.conj(s)), np.conj(out), rtol=1e-14)


def test_error_summary_is_json_ready() -> None:
    import json

    fit = roger_fit(thin_plate(np.geomspace(0.05, 3.0, 30)), rho=RHO, B=B)
    summary = json.loads(json.dumps(fit.error_summary()))
    assert summary["max"] == pytest.approx(fit.error.overall_max)
    assert len(summary["poles"]) == 4 and summary["steady_pinned"] is True
    assert np.shape(summary["max_per_entry"]) == (2, 2)


def test_nondimensional_fit_is_independent_of_rho_and_b() -> None:
    fd = thin_plate(np.geomspace(0.05, 3.0, 30))
    one = roger_fit(fd, rho=1.0, B=2.0)
    two = roger_fit(fd, rho=RHO, B=B)
    scale = dimensionless_scale() / (0.5 * np.array([[1.0, 2.0], [2.0, 4.0]]))
    np.testing.assert_allclose(two.P1, one.P1 * scale, rtol=1e-9, atol=1e-12)
    assert two.error.overall_max == pytest.approx(one.error.overall_max, rel=1e-9)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"poles": (0.1, -0.2)}, "poles: must be finite and > 0"),
        ({"poles": (0.1, 0.1)}, "poles: must be distinct"),
        ({"n_poles": 11}, "n_poles: must be in 0..10"),
        ({"n_poles": 2.5}, "n_poles: must be an integer"),
        ({"rho": 0.0}, "rho: must be a finite number > 0"),
        ({"B": math.inf}, "B: must be a finite number > 0"),
    ],
)
def test_roger_fit_rejects_bad_input(kwargs, match) -> None:
    args = {"rho": RHO, "B": B, **kwargs}
    with pytest.raises(InputError, match=match):
        roger_fit(thin_plate(np.geomspace(0.05, 3.0, 30)), **args)


def test_too_few_rows_for_the_poles() -> None:
    fd = thin_plate(np.geomspace(0.2, 2.0, 5))
    roger_fit(fd, rho=RHO, B=B, n_poles=4)  # 10 equations, 7 unknowns: fine
    with pytest.raises(InputError, match="5 values of K give 10 real equations"):
        roger_fit(fd, rho=RHO, B=B, n_poles=7)
