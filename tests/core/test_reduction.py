"""Balanced truncation of possibly unstable systems (core.control.reduction)."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
from slycot import ab09md

from core.control.coprime import ncfsyn
from core.control.reduction import balanced_truncation, hankel_singular_values
from core.control.robustness import robustness_blocks, robustness_index
from core.errors import NumericalError


def unstable_system(seed: int = 3, n: int = 30, m: int = 2, p: int = 3, shift: float = 3.5):
    """Random system with a handful of unstable poles (6 for the defaults)."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) - shift * np.eye(n)
    return A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))


def unstable_poles(A: np.ndarray) -> np.ndarray:
    lam = np.linalg.eigvals(A)
    return np.sort_complex(lam[lam.real > 0])


def grid_error(G, Gr, w: np.ndarray) -> float:
    """max over the grid of sigma_max(G(jw) - Gr(jw)), from the two systems."""
    if isinstance(G, tuple):
        G = ct.ss(*G)
    return max(np.linalg.norm(np.atleast_2d(G(1j * x) - Gr(1j * x)), 2) for x in w)


@pytest.mark.parametrize("order", [6, 9, 14, 20])
def test_error_within_a_priori_bound_and_unstable_poles_kept(order):
    A, B, C, D = unstable_system()
    n_u = unstable_poles(A).size
    assert n_u == 6
    red, rep = balanced_truncation((A, B, C, D), order, compute_error=True)
    assert red.nstates == order == rep.order
    assert rep.n_unstable == n_u
    np.testing.assert_allclose(unstable_poles(red.A), unstable_poles(A), rtol=1e-10)
    assert rep.error_bound == pytest.approx(2 * rep.discarded_hsv.sum(), rel=1e-14)
    # The exact error (AB13DD) and an independent grid on G - Gr both obey the bound,
    # and the error is at least the first discarded Hankel singular value.
    assert rep.error <= rep.error_bound * (1 + 1e-9)
    assert rep.error >= rep.discarded_hsv[0] * (1 - 1e-9)
    on_grid = grid_error((A, B, C, D), red, np.logspace(-2, 2, 400))
    assert on_grid <= rep.error * (1 + 1e-8)
    np.testing.assert_allclose(red.D, D)


def test_hankel_singular_values_match_python_control_for_stable_system():
    np.random.seed(0)
    sys = ct.rss(12, 2, 2, strictly_proper=False)
    sys = ct.ss(sys.A - 0.1 * np.eye(12), sys.B, sys.C, sys.D)
    # python-control forms the gramians themselves (not their Cholesky factors),
    # so its small values carry ~1e-7 relative error.
    np.testing.assert_allclose(hankel_singular_values(sys), ct.hsvd(sys), rtol=1e-5)


def test_hankel_singular_values_match_slicot_ab09md_for_unstable_system():
    # AB09MD does the same stable/unstable split with its own code.
    A, B, C, _ = unstable_system(seed=5, n=20)
    n_u = unstable_poles(A).size
    out = ab09md("C", "B", "N", 20, 2, 3, A, B, C, alpha=0.0, nr=n_u + 4, tol=0.0)
    ns, hsv_ref = out[4], out[5]
    hsv = hankel_singular_values((A, B, C, np.zeros((3, 2))))
    assert hsv.size == ns == 20 - n_u
    np.testing.assert_allclose(hsv, hsv_ref[:ns], rtol=1e-8)


def test_order_below_number_of_unstable_poles_raises():
    A, B, C, D = unstable_system()
    with pytest.raises(NumericalError, match="6 poles must be kept"):
        balanced_truncation((A, B, C, D), 5)


def test_near_axis_pole_is_kept_exactly_not_balanced():
    # A stable pole at -1e-12 has a gramian of size ~1e12; it is kept whole.
    A, B, C, D = unstable_system(seed=7, n=12, shift=6.0)
    assert unstable_poles(A).size == 0
    A = A.copy()
    A[0, :] = 0.0
    A[:, 0] = 0.0
    A[0, 0] = -1e-12
    red, rep = balanced_truncation((A, B, C, D), 4)
    assert rep.n_unstable == rep.n_near_axis == 1
    assert np.min(np.abs(np.linalg.eigvals(red.A) + 1e-12)) < 1e-20
    assert np.all(np.isfinite(red.A))
    with pytest.raises(NumericalError, match="1 of them stable"):
        balanced_truncation((A, B, C, D), 0)


def test_full_order_keeps_the_transfer_function():
    A, B, C, D = unstable_system(seed=9, n=10, shift=2.0)
    red, rep = balanced_truncation((A, B, C, D), 10)
    assert rep.discarded_hsv.size == 0 and rep.error_bound == 0.0
    assert grid_error((A, B, C, D), red, np.logspace(-2, 2, 30)) < 1e-9


def test_non_minimal_states_are_removed():
    # Two copies of the same stable 3-state system in parallel (gain 1/2 each):
    # only 3 Hankel singular values are non-zero.
    G = ct.ss(ct.tf([1, 2], [1, 3, 3, 1]))
    A = np.kron(np.eye(2), G.A)
    B = np.vstack([G.B, G.B])
    C = 0.5 * np.hstack([G.C, G.C])
    red, rep = balanced_truncation((A, B, C, G.D), 6)
    assert rep.order == red.nstates == 3
    assert grid_error(G, red, np.logspace(-2, 2, 30)) < 1e-9


def test_wide_system_more_inputs_than_states():
    red, rep = balanced_truncation(ct.rss(3, 6, 6), 2, compute_error=True)
    assert red.nstates <= 2
    assert rep.error <= rep.error_bound * (1 + 1e-9)


def test_reduced_controller_stabilises_when_small_gain_says_so():
    # Controller reduction with a guarantee: K_r - K is stable (the unstable
    # parts are identical), so the loop stays stable if
    # ||K - K_r||_inf * ||S P||_inf < 1; the a-priori bound makes that checkable
    # before computing anything.
    rng = np.random.default_rng(2)
    n = 20
    A, B, C = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((1, n))
    for i, (wn, zeta) in enumerate(
        zip(np.geomspace(1, 30, n // 2), [-0.02] + [0.05] * (n // 2 - 1), strict=True)
    ):
        A[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = [[0, 1], [-(wn**2), -2 * zeta * wn]]
        B[2 * i + 1] = rng.standard_normal() / wn
        C[0, 2 * i] = rng.standard_normal() / wn
    plant = (A, B, C, np.array([[0.1]]))
    K, _, _ = ncfsyn(plant, 1.2)
    full = robustness_index(plant, K)
    sp = robustness_blocks(plant, K).sp
    orders = [r for r in range(n + 1) if balanced_truncation(K, r)[1].error_bound * sp < 1]
    K_small, _ = balanced_truncation(K, orders[0])
    assert orders[0] < n // 2
    assert robustness_index(plant, K_small) < math.inf
    K_6, _ = balanced_truncation(K, 6)
    assert robustness_index(plant, K_6) == pytest.approx(full, rel=1e-2)
