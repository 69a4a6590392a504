"""Two exact shortcuts of one robust design (issue 18; benchmarks/design_profile.py):

- the Riccati equations by SLICOT SB02MD on the balanced equation (`_care_sb02md`),
  against scipy's solver and against the equation's own residual;
- the central controller's achieved index on n states (`core.control.central`),
  against the 2n-state norm of the loop (`robustness_index`, SLICOT AB13DD on the
  plant and the controller), which does not use the coprime factors.

A wrong similarity ``T`` or a sign error in the realisation changes the index by
O(1), so the 1e-8 tolerances below are far from what a mistake gives.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla

import core.control.coprime as coprime
from core.control import design_request
from core.control.central import central_index, central_loop
from core.control.coprime import ncf_riccati, ncf_synthesis, ncfsyn
from core.control.design import design_at
from core.control.robustness import robustness_index
from core.plant import build_plant
from core.session import load_session


def random_plant(seed: int, n: int, m: int, p: int, unstable: bool = True):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) - (0.5 if unstable else 3.0) * np.eye(n)
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((p, n))
    D = 0.3 * rng.standard_normal((p, m))  # D != 0: every term of the realisation counts
    return A, B, C, D


@pytest.fixture(scope="module")
def small():
    return load_session("long-span-2400", ["analysis.aero_modes=4"])[0]


# --------------------------------------------------------------------------
# The index on n states
# --------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("factor", [1.02, 1.1, 1.5, 3.0])
def test_the_n_state_index_is_the_2n_state_norm_on_random_plants(seed, factor):
    n, m, p = 6 + seed, 1 + seed % 3, 1 + (seed + 1) % 3
    A, B, C, D = random_plant(seed, n, m, p)
    found = ncf_synthesis((A, B, C, D), factor)
    assert found.central and found.controller.nstates == n
    loop = central_loop(A, B, C, D, found.X, found.Z, found.gamma)
    assert loop[0].shape == (n, n) and loop[1].shape == (n, p) and loop[2].shape == (m + p, n)
    quick = central_index(A, B, C, D, found.X, found.Z, found.gamma)
    reference = robustness_index((A, B, C, D), found.controller)
    assert math.isfinite(reference)
    assert quick == pytest.approx(reference, rel=1e-8)
    # the central controller's bound: gamma_min <= index <= gamma
    assert found.gamma_min * (1 - 1e-9) <= quick <= found.gamma * (1 + 1e-9)


def test_an_unstable_loop_gives_inf():
    A, B, C, D = random_plant(3, 8, 2, 2)
    assert np.linalg.eigvals(A).real.max() > 0
    X, Z = ncf_riccati(A, B, C, D)
    # X = 0 is not stabilising: A + B F is (nearly) the open plant, unstable
    assert central_index(A, B, C, D, np.zeros_like(X), Z, 2.0) == math.inf


@pytest.mark.parametrize("design", ["fe", "section"])
@pytest.mark.parametrize("speed", [50.0, 58.0, 66.0])
def test_a_design_s_gamma_is_the_2n_state_norm(small, design, speed):
    request = design_request(small, design=design, flaps=3)
    designed = design_at(small, request, speed)
    reference = robustness_index(designed.plant.to_statespace(), designed.controller)
    assert designed.gamma == pytest.approx(reference, rel=1e-8)


def test_the_shortcut_is_not_used_where_it_does_not_hold(small, monkeypatch):
    """A diagonal design (synthesised on the section, measured on the bridge), the
    optimal controller (factor 1) and a reduced controller's index use the 2n norm."""
    import core.control.indices as indices

    used = []
    real = indices.central_index
    monkeypatch.setattr(indices, "central_index", lambda *a, **k: used.append(1) or real(*a, **k))
    design_at(small, design_request(small, design="diagonal", flaps=3), 50.0)
    design_at(small, design_request(small, design="fe", flaps=3, gamma_factor=1.0), 50.0)
    assert used == []
    reduced = design_at(small, design_request(small, design="fe", flaps=3, order=8), 50.0)
    assert used == [1]  # the full controller only
    full_reference = robustness_index(reduced.plant.to_statespace(), reduced.reduced)
    assert reduced.gamma_reduced == pytest.approx(full_reference, rel=1e-12)


# --------------------------------------------------------------------------
# The balanced SB02MD
# --------------------------------------------------------------------------


def relative_residual(a, G, q, X) -> float:
    residual = a.T @ X + X @ a - X @ G @ X + q
    scale = 2 * np.linalg.norm(a, 1) * np.linalg.norm(X, 1)
    scale += np.linalg.norm(X, 1) ** 2 * np.linalg.norm(G, 1) + np.linalg.norm(q, 1)
    return float(np.linalg.norm(residual, 1) / scale)


@pytest.mark.parametrize(("flaps", "speed"), [(3, 50.0), (11, 62.0), (19, 72.0)])
def test_balanced_sb02md_solves_the_bridge_equations_without_the_fallback(
    flaps, speed, monkeypatch
):
    session = load_session("long-span-2400", [f"flaps.count={flaps}"])[0]
    plant = build_plant(session, speed, model="fe")
    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    scipy_X, scipy_Z = ncf_riccati(A, B, C, D)  # whichever solver passes, as before

    def refused(*args, **kwargs):
        raise AssertionError("the scipy fallback ran")

    monkeypatch.setattr(coprime.sla, "solve_continuous_are", refused)
    X, Z = ncf_riccati(A, B, C, D)  # would raise if SB02MD's answer failed a check
    # the control equation's residual, written out here
    S = np.eye(B.shape[1]) + D.T @ D
    R = np.eye(C.shape[0]) + D @ D.T
    Abar = A - B @ np.linalg.solve(S, D.T @ C)
    G = B @ np.linalg.solve(S, B.T)
    assert relative_residual(Abar, G, C.T @ np.linalg.solve(R, C), X) < 1e-10
    # scipy's solution (its relative residual is about 1e-6 on these plants) agrees
    assert np.linalg.norm(X - scipy_X) <= 1e-4 * np.linalg.norm(X)
    assert np.linalg.norm(Z - scipy_Z) <= 1e-4 * np.linalg.norm(Z)
    g_new = coprime._gamma_min_xz(X, Z)
    g_old = coprime._gamma_min_xz(scipy_X, scipy_Z)
    assert g_new == pytest.approx(g_old, rel=1e-8)


def test_the_scaling_is_by_powers_of_two_and_leaves_the_solution_alone():
    rng = np.random.default_rng(7)
    n = 10
    # a badly scaled equation: states of very different sizes
    T = np.diag(10.0 ** rng.uniform(-4, 4, n))
    a = np.linalg.solve(T, (rng.standard_normal((n, n)) - 2 * np.eye(n)) @ T)
    b = np.linalg.solve(T, rng.standard_normal((n, 2)))
    G = b @ b.T
    c = rng.standard_normal((2, n)) @ T
    q = c.T @ c
    d = coprime._symplectic_scaling(a, G, q)
    assert np.all(np.log2(d) == np.round(np.log2(d)))
    X, closed = coprime._care_sb02md(a, G, q)
    reference = sla.solve_continuous_are(a, b, q, np.eye(2))
    assert np.linalg.norm(X - reference) <= 1e-7 * np.linalg.norm(reference)
    assert np.allclose(np.sort_complex(closed), np.sort_complex(np.linalg.eigvals(a - G @ X)))


def test_ncfsyn_is_ncf_synthesis():
    A, B, C, D = random_plant(1, 7, 2, 2)
    K, gamma, g_min = ncfsyn((A, B, C, D), 1.2)
    found = ncf_synthesis((A, B, C, D), 1.2)
    assert (gamma, g_min) == (found.gamma, found.gamma_min)
    np.testing.assert_array_equal(K.A, found.controller.A)
    # the optimal controller is deflated: not the central one
    assert not ncf_synthesis((A, B, C, D), 1.0).central
