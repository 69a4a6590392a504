"""Glover-McFarlane synthesis and the coprime robustness index (core.control.coprime,
core.control.robustness).

Independent routes used as references:
- closed forms for first-order SISO plants (derived in docs/method-control.md),
- Skogestad & Postlethwaite's Example 9.3 (gamma_min = 2.34),
- the Hankel norm of the normalised coprime factors [N M],
- SLICOT SB10FD's central H-infinity controller and python-control's
  ``hinfsyn`` (SB10AD) on the equivalent generalised plant,
- a dense frequency grid of [K; I](I - P K)^-1 [P I] built from P(jw), K(jw).
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

from core.control.coprime import gamma_min, ncf_riccati, ncfsyn, normalized_left_coprime
from core.control.robustness import (
    closed_loop,
    generalised_plant,
    robustness_blocks,
    robustness_index,
)
from core.control.systems import as_abcd
from core.errors import InputError, NumericalError

SQRT2 = math.sqrt(2.0)


def random_plant(seed: int, n: int, m: int, p: int, d_scale: float = 0.5):
    """A generic (stabilisable, detectable, usually unstable) plant with D != 0."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((p, n))
    D = d_scale * rng.standard_normal((p, m))
    return A, B, C, D


def static(D) -> ct.StateSpace:
    D = np.atleast_2d(D)
    return ct.ss(np.zeros((0, 0)), np.zeros((0, D.shape[1])), np.zeros((D.shape[0], 0)), D)


def first_order_gamma_min(a: float, b: float, c: float, d: float) -> float:
    """Closed form for P = c b / (s - a) + d (docs/method-control.md)."""
    s0 = 1.0 + d * d
    abar = a - b * d * c / s0
    rho = math.sqrt(abar**2 + (b * c / s0) ** 2)
    return math.sqrt(1.0 + (s0 * (abar + rho)) ** 2 / (b * c) ** 2)


def index_on_grid(plant, controller, w: np.ndarray) -> np.ndarray:
    """sigma_max of [K; I](I - P K)^-1 [P I] at s = jw, from P(jw) and K(jw) only."""
    P = ct.ss(*as_abcd(plant))
    K = ct.ss(*as_abcd(controller))
    p = P.noutputs
    out = np.empty(w.size)
    for i, wi in enumerate(w):
        Pj = np.atleast_2d(P(1j * wi))
        Kj = np.atleast_2d(K(1j * wi))
        Sj = np.linalg.inv(np.eye(p) - Pj @ Kj)
        T = np.vstack([Kj, np.eye(p)]) @ Sj @ np.hstack([Pj, np.eye(p)])
        out[i] = np.linalg.norm(T, 2)
    return out


# --------------------------------------------------------------------------
# gamma_min: closed forms, published example, Hankel norm
# --------------------------------------------------------------------------


def test_gamma_min_unstable_first_order_closed_form():
    # P = 1/(s - 1): X = Z = 1 + sqrt(2), gamma_min^2 = 1 + (1 + sqrt2)^2 = 4 + 2 sqrt2,
    # i.e. the optimal margin 1/gamma_min = sin(pi/8).
    P = ct.ss(ct.tf([1], [1, -1]))
    assert gamma_min(P) == pytest.approx(math.sqrt(4 + 2 * SQRT2), rel=1e-12)
    assert 1 / gamma_min(P) == pytest.approx(math.sin(math.pi / 8), rel=1e-12)


def test_gamma_min_integrator_is_sqrt2():
    assert gamma_min(ct.ss(ct.tf([1], [1, 0]))) == pytest.approx(SQRT2, rel=1e-12)


@pytest.mark.parametrize(
    ("a", "b", "c", "d"),
    [(1.0, 1.0, 1.0, 0.0), (-2.0, 3.0, 0.5, 0.0), (0.7, 2.0, 1.5, 0.4), (3.0, -1.0, 2.0, -1.3)],
)
def test_gamma_min_first_order_with_feedthrough(a, b, c, d):
    X, Z = ncf_riccati([[a]], [[b]], [[c]], [[d]])
    assert X[0, 0] >= 0 and Z[0, 0] >= 0
    assert gamma_min(([[a]], [[b]], [[c]], [[d]])) == pytest.approx(
        first_order_gamma_min(a, b, c, d), rel=1e-10
    )


def test_skogestad_postlethwaite_example_9_3():
    # Multivariable Feedback Control, Example 9.3: G = 200/((10s+1)(0.05s+1)^2),
    # W1 = (s+2)/s (here with the pole at -1e-6, as in the book's computation);
    # the book reports gamma_min = 2.34.
    G = ct.ss(ct.tf(200, [10, 1]) * ct.tf(1, [0.05, 1]) ** 2)
    W1 = ct.ss(ct.tf([1, 2], [1, 1e-6]))
    Gs = G * W1
    K, gamma, g_min = ncfsyn(Gs, 1.0)
    assert g_min == pytest.approx(2.34, abs=0.005)
    assert gamma == g_min
    assert K.nstates < Gs.nstates
    assert robustness_index(Gs, K) == pytest.approx(g_min, rel=1e-6)


@pytest.mark.parametrize(("seed", "n", "m", "p"), [(0, 3, 1, 1), (1, 5, 2, 2), (2, 4, 2, 1)])
def test_gamma_min_equals_hankel_norm_route(seed, n, m, p):
    A, B, C, D = random_plant(seed, n, m, p)
    N, M = normalized_left_coprime((A, B, C, D))
    # The factors are stable, give back P, and are normalised: N N~ + M M~ = I.
    assert np.all(np.linalg.eigvals(N.A).real < 0)
    P = ct.ss(A, B, C, D)
    for w in (0.0, 0.3, 2.0, 40.0):
        Nj = np.atleast_2d(N(1j * w))
        Mj = np.atleast_2d(M(1j * w))
        np.testing.assert_allclose(np.linalg.solve(Mj, Nj), np.atleast_2d(P(1j * w)), atol=1e-10)
        np.testing.assert_allclose(Nj @ Nj.conj().T + Mj @ Mj.conj().T, np.eye(p), atol=1e-10)
    # Hankel norm of [N M] from its gramians.
    Af, Bf, Cf = N.A, np.hstack([N.B, M.B]), N.C
    Wc = sla.solve_continuous_lyapunov(Af, -Bf @ Bf.T)
    Wo = sla.solve_continuous_lyapunov(Af.T, -Cf.T @ Cf)
    hankel = math.sqrt(max(np.linalg.eigvals(Wc @ Wo).real))
    assert gamma_min((A, B, C, D)) == pytest.approx((1 - hankel**2) ** -0.5, rel=1e-8)


def test_riccati_solutions_satisfy_the_equations():
    A, B, C, D = random_plant(5, 6, 2, 3)
    X, Z = ncf_riccati(A, B, C, D)
    R = np.eye(3) + D @ D.T
    S = np.eye(2) + D.T @ D
    Abar = A - B @ np.linalg.solve(S, D.T @ C)
    res_x = Abar.T @ X + X @ Abar - X @ B @ np.linalg.solve(S, B.T) @ X
    res_x += C.T @ np.linalg.solve(R, C)
    res_z = Abar @ Z + Z @ Abar.T - Z @ C.T @ np.linalg.solve(R, C) @ Z
    res_z += B @ np.linalg.solve(S, B.T)
    assert np.linalg.norm(res_x) < 1e-9 * np.linalg.norm(X) ** 2
    assert np.linalg.norm(res_z) < 1e-9 * np.linalg.norm(Z) ** 2
    assert np.linalg.eigvalsh(X)[0] > -1e-10 and np.linalg.eigvalsh(Z)[0] > -1e-10


# --------------------------------------------------------------------------
# Controllers
# --------------------------------------------------------------------------


def test_optimal_controller_of_first_order_plant_is_static_gain():
    # For P = 1/(s - 1) the optimal controller is u = -(1 + sqrt2) y: with it the
    # closed loop [K; 1] (1 - P K)^-1 [P 1] has the flat gain gamma_min at every w.
    P = ct.ss(ct.tf([1], [1, -1]))
    K, gamma, g_min = ncfsyn(P, factor=1.0)
    assert gamma == g_min
    assert K.nstates == 0
    assert K.D[0, 0] == pytest.approx(-(1 + SQRT2), rel=1e-10)
    assert robustness_index(P, K) == pytest.approx(g_min, rel=1e-10)
    flat = index_on_grid(P, K, np.logspace(-2, 2, 9))
    np.testing.assert_allclose(flat, g_min, rtol=1e-10)


@pytest.mark.parametrize(("seed", "n", "m", "p"), [(1, 4, 2, 2), (2, 6, 1, 2), (3, 5, 2, 1)])
def test_optimal_controller_has_fewer_states_and_achieves_gamma_min(seed, n, m, p):
    plant = random_plant(seed, n, m, p)
    K, gamma, g_min = ncfsyn(plant, factor=1.0)
    assert gamma == g_min
    assert K.nstates <= n - 1
    assert (K.ninputs, K.noutputs) == (p, m)
    assert robustness_index(plant, K) == pytest.approx(g_min, rel=1e-6)


def test_optimal_controller_with_repeated_singular_direction():
    # Two identical decoupled channels: lambda_max(XZ) is double, E_K loses
    # rank 2 at gamma_min and the optimal controller has n - 2 states.
    P1 = ct.ss(ct.tf([1, 2], [1, -0.5, 4]))
    I2 = np.eye(2)
    plant = (np.kron(I2, P1.A), np.kron(I2, P1.B), np.kron(I2, P1.C), 0.3 * I2)
    K, _, g_min = ncfsyn(plant, factor=1.0)
    assert K.nstates == 2
    assert g_min == pytest.approx(gamma_min((P1.A, P1.B, P1.C, [[0.3]])), rel=1e-10)
    assert robustness_index(plant, K) == pytest.approx(g_min, rel=1e-8)


@pytest.mark.parametrize("factor", [1.05, 1.1, 1.5, 3.0])
def test_central_controller_guarantees_gamma(factor):
    # The central controller meets the bound gamma = factor * gamma_min; like any
    # central H-infinity controller it is usually strictly inside it.
    plant = random_plant(7, 5, 2, 2)
    K, gamma, g_min = ncfsyn(plant, factor)
    assert K.nstates == 5
    assert gamma == pytest.approx(factor * g_min, rel=1e-14)
    achieved = robustness_index(plant, K)
    assert g_min * (1 - 1e-9) <= achieved <= gamma * (1 + 1e-9)


@pytest.mark.parametrize(("seed", "n", "m", "p"), [(0, 1, 1, 1), (4, 4, 2, 2), (5, 5, 2, 1)])
def test_central_controller_equals_slicot_sb10fd(seed, n, m, p):
    # SB10FD's central controller at the same gamma on the generalised plant
    # (loop-shifted to D22 = 0: it sees y~ = y - D u and is converted back by
    # u = K~ (y - D u)) must be the same transfer function.
    from slycot import sb10fd

    A, B, C, D = random_plant(seed, n, m, p)
    K, gamma, _ = ncfsyn((A, B, C, D), 1.2)
    G = generalised_plant(A, B, C, D)
    Dg = G.D.copy()
    Dg[m + p :, m + p :] = 0.0  # D22: rows y, columns u
    Ak, Bk, Ck, Dk, _ = sb10fd(n, 2 * m + p, m + 2 * p, m, p, gamma, G.A, G.B, G.C, Dg)
    K_ref = ct.feedback(ct.ss(Ak, Bk, Ck, Dk), static(D), sign=-1)
    for w in (0.0, 0.1, 1.0, 10.0, 1e3):
        np.testing.assert_allclose(
            np.atleast_2d(K(1j * w)), np.atleast_2d(K_ref(1j * w)), rtol=1e-8, atol=1e-10
        )


@pytest.mark.parametrize(
    ("seed", "n", "m", "p"), [(11, 4, 2, 2), (12, 3, 1, 1), (19, 3, 1, 1), (4, 5, 2, 1)]
)
def test_gamma_min_matches_hinfsyn_on_generalised_plant(seed, n, m, p):
    A, B, C, D = random_plant(seed, n, m, p)
    g_min = gamma_min((A, B, C, D))
    _, _, gam, _ = ct.hinfsyn(generalised_plant(A, B, C, D), nmeas=p, ncon=m)
    assert gam == pytest.approx(g_min, rel=1e-2)
    assert gam >= g_min * (1 - 1e-9)  # no controller beats gamma_min


@pytest.mark.parametrize(("seed", "n", "m", "p"), [(11, 4, 2, 2), (19, 3, 1, 1)])
def test_hinfsyn_controller_has_the_same_sign_convention(seed, n, m, p):
    # hinfsyn's controller, used with u = K y unchanged, achieves about its gamma.
    # (Only on plants with moderate gamma_min: SB10AD's near-optimal
    # controllers for plants like seed 12, gamma_min = 858, do not stabilise.)
    A, B, C, D = random_plant(seed, n, m, p)
    K_h, _, gam, _ = ct.hinfsyn(generalised_plant(A, B, C, D), nmeas=p, ncon=m)
    assert robustness_index((A, B, C, D), K_h) == pytest.approx(gam, rel=1e-2)
    # With the opposite sign the loop is unstable.
    assert robustness_index((A, B, C, D), -K_h) == math.inf


def test_raw_arrays_and_statespace_give_the_same_controller():
    A, B, C, D = random_plant(3, 3, 1, 1)
    K1, g1, _ = ncfsyn((A, B, C, D))
    K2, g2, _ = ncfsyn(ct.ss(A, B, C, D))
    assert g1 == g2
    np.testing.assert_allclose(K1(0.5j), K2(0.5j), rtol=1e-12)


def test_factor_below_one_is_rejected():
    with pytest.raises(InputError, match="factor"):
        ncfsyn(ct.ss(ct.tf([1], [1, -1])), 0.9)


def test_unstabilisable_plant_raises_numerical_error():
    # The unstable mode at s = 1 is not reached by the input.
    A = np.diag([1.0, -1.0])
    with pytest.raises(NumericalError, match="not stabilisable"):
        ncfsyn((A, [[0.0], [1.0]], [[1.0, 1.0]], [[0.2]]))


def test_undetectable_plant_raises_numerical_error():
    A = np.diag([1.0, -1.0])
    with pytest.raises(NumericalError, match="not detectable"):
        gamma_min((A, [[1.0], [1.0]], [[0.0, 1.0]], [[0.0]]))


# --------------------------------------------------------------------------
# Robustness index
# --------------------------------------------------------------------------


def test_robustness_index_agrees_with_dense_frequency_grid():
    plant = random_plant(21, 4, 2, 2)
    K, _, _ = ncfsyn(plant, 1.3)
    value = robustness_index(plant, K)
    w = np.logspace(-3, 3, 3001)
    grid = index_on_grid(plant, K, w)
    # The grid can only under-estimate the supremum; refine around its peak.
    assert grid.max() <= value * (1 + 1e-9)
    i = int(np.argmax(grid))
    fine = index_on_grid(plant, K, np.linspace(w[max(i - 1, 0)], w[min(i + 1, w.size - 1)], 401))
    assert max(grid.max(), fine.max()) == pytest.approx(value, rel=1e-6)


def test_closed_loop_state_space_matches_transfer_function_formula():
    plant = random_plant(22, 3, 2, 1)
    K, _, _ = ncfsyn(plant, 1.2)
    T = closed_loop(plant, K)
    for w in (0.05, 1.0, 20.0):
        direct = index_on_grid(plant, K, np.array([w]))[0]
        assert np.linalg.norm(np.atleast_2d(T(1j * w)), 2) == pytest.approx(direct, rel=1e-10)


@pytest.mark.parametrize("gain", [0.5, -0.5, -1.0])
def test_destabilising_controller_gives_infinity(gain):
    # P = 1/(s - 1), u = k y: closed-loop pole at 1 + k, stable only for k < -1.
    P = ct.ss(ct.tf([1], [1, -1]))
    assert robustness_index(P, static([[gain]])) == math.inf
    assert robustness_blocks(P, static([[gain]])).s == math.inf


def test_stabilising_static_gain_closed_form():
    # k = -kappa < -1: sigma^2(w) = (1 + kappa^2)(2 + w^2) / (w^2 + (kappa - 1)^2),
    # maximal at w = 0 for kappa = 2 (c = 1 < 2): gamma^2 = 2 (1 + 4) / 1 = 10.
    P = ct.ss(ct.tf([1], [1, -1]))
    assert robustness_index(P, static([[-2.0]])) == pytest.approx(math.sqrt(10), rel=1e-9)


def test_ill_posed_loop_gives_infinity():
    plant = ([[-1.0]], [[1.0]], [[1.0]], [[1.0]])
    assert robustness_index(plant, static([[1.0]])) == math.inf  # I - D_P D_K = 0


def test_robustness_blocks_are_the_four_sub_blocks():
    plant = random_plant(23, 4, 1, 1)
    K, _, _ = ncfsyn(plant, 1.2)
    blocks = robustness_blocks(plant, K)
    P = ct.ss(*plant)
    w = np.logspace(-3, 3, 2001)
    S = 1 / (1 - P(1j * w) * K(1j * w))
    grid = {
        "KS": np.abs(K(1j * w) * S),
        "S": np.abs(S),
        "KSP": np.abs(K(1j * w) * S * P(1j * w)),
        "SP": np.abs(S * P(1j * w)),
    }
    for name, value in blocks.to_dict().items():
        assert grid[name].max() <= value * (1 + 1e-9)
        assert grid[name].max() >= value * (1 - 1e-2)
    index = robustness_index(plant, K)
    assert max(blocks.to_dict().values()) <= index * (1 + 1e-9)


# --------------------------------------------------------------------------
# Random plants
# --------------------------------------------------------------------------


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n=st.integers(1, 4),
    m=st.integers(1, 2),
    p=st.integers(1, 2),
    d_scale=st.sampled_from([0.1, 0.5, 2.0]),
)
def test_random_plants_synthesis_properties(seed, n, m, p, d_scale):
    plant = random_plant(seed, n, m, p, d_scale)
    K_opt, _, g_min = ncfsyn(plant, 1.0)
    assert g_min >= 1.0
    assert K_opt.nstates <= n - 1
    # The optimal controller's accuracy degrades like eps * gamma_min^2 (the
    # deflated singular value of E_K is only known to that precision): about
    # 5e-5 for the rare nearly unstabilisable draws with gamma_min ~ 5e5.
    tol = max(1e-6, 100 * np.finfo(float).eps * g_min**2)
    assert robustness_index(plant, K_opt) == pytest.approx(g_min, rel=tol)
    K_sub, gamma, _ = ncfsyn(plant, 1.1)
    assert K_sub.nstates == n
    assert g_min * (1 - 1e-8) <= robustness_index(plant, K_sub) <= gamma * (1 + 1e-8)
