"""The structural model against closed forms, invariants and published data."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import brentq

from core.session import Bridge, Cables, Girder
from core.structure.assembly import assemble, cable_geometry, hermite_integral, hermite_mass
from core.structure.modes import natural_modes

TINY = 1e-9


def make_bridge(
    spans=(1000.0,),
    *,
    sag=100.0,
    element_length=20.0,
    EI=TINY,
    GJ=TINY,
    EI_lat=TINY,
    cable_E=TINY,
    tension=1e8,
    girder_mass=10000.0,
    cable_mass=1000.0,
    inertia=1e6,
    min_hanger=10.0,
    stretch="shared",
) -> Bridge:
    girder = Girder(
        E=1.0,
        G=1.0,
        I_vertical=EI,
        I_lateral=EI_lat,
        J=GJ,
        mass=girder_mass,
        mass_inertia=inertia,
        half_chord=15.0,
    )
    cables = Cables(
        E=cable_E,
        area=1.0,
        half_spacing=12.0,
        diameter=0.5,
        mass=cable_mass,
        horizontal_tension=tension,
        min_hanger=min_hanger,
        stretch=stretch,
    )
    return Bridge(
        spans=tuple(spans),
        sag=sag,
        element_length=element_length,
        girder=girder,
        cables=cables,
    )


def freqs(bridge: Bridge, kind: str, count: int = 6) -> np.ndarray:
    modes = natural_modes(assemble(bridge), count)
    return np.array([w for w, k in zip(modes.omega, modes.kinds, strict=True) if k == kind])


def test_element_matrices_are_the_exact_integrals():
    # int N dx and int N N^T dx by Gauss quadrature of the shape functions
    from core.structure.assembly import hermite_shapes

    length = 7.0
    xi, w = np.polynomial.legendre.leggauss(8)
    xi, w = (xi + 1) / 2, w * length / 2
    N = hermite_shapes(xi, length)
    assert np.allclose(w @ N, hermite_integral(length))
    assert np.allclose((N * w[:, None]).T @ N, hermite_mass(length))


def test_taut_string_vertical_and_torsion():
    """No bending, no cable stretch: f_n = n/(2L) sqrt(T/m)."""
    bridge = make_bridge(element_length=10.0)
    L = 1000.0
    H = 2 * 1e8
    m = 10000.0 + 2 * 1000.0
    expected = np.arange(1, 7) * math.pi / L * math.sqrt(H / m)
    assert np.allclose(freqs(bridge, "vertical"), expected, rtol=1e-4)
    # torsion: cables at +-b_c give H b_c^2 against the mass inertia; linear
    # elements converge as h^2, so the sixth mode needs a finer mesh
    expected_t = np.arange(1, 7) * math.pi / L * math.sqrt(H * 12.0**2 / 1e6)
    fine = dataclasses.replace(bridge, element_length=4.0)
    assert np.allclose(freqs(fine, "torsional"), expected_t, rtol=3e-4)


def test_simply_supported_beam():
    """Bending only: omega_n = (n pi / L)^2 sqrt(EI / m)."""
    EI = 5e11
    bridge = make_bridge(EI=EI, tension=1e-3, element_length=25.0)
    m = 12000.0
    expected = (np.arange(1, 7) * math.pi / 1000.0) ** 2 * math.sqrt(EI / m)
    assert np.allclose(freqs(bridge, "vertical"), expected, rtol=1e-4)


def continuous_beam_roots(n_spans: int, count: int) -> np.ndarray:
    """lambda L of equal pinned spans from the exact Euler-Bernoulli solution.

    Each span carries w = a sin + b cos + c sinh + d cosh of (lambda x / L);
    the determinant of the support, slope and moment conditions vanishes at
    the natural frequencies.
    """

    def basis(lam, x, order):
        s, c, sh, ch = math.sin(lam * x), math.cos(lam * x), math.sinh(lam * x), math.cosh(lam * x)
        rows = [[s, c, sh, ch], [c, -s, ch, sh], [-s, -c, sh, ch]]
        return np.array(rows[order]) * lam**order

    def det(lam):
        size = 4 * n_spans
        A = np.zeros((size, size))
        row = 0
        for i in range(n_spans):
            cols = slice(4 * i, 4 * i + 4)
            A[row, cols] = basis(lam, 0, 0)
            row += 1
            A[row, cols] = basis(lam, 1, 0)
            row += 1
        A[row, 0:4] = basis(lam, 0, 2)
        row += 1
        A[row, -4:] = basis(lam, 1, 2)
        row += 1
        for i in range(n_spans - 1):
            left, right = slice(4 * i, 4 * i + 4), slice(4 * i + 4, 4 * i + 8)
            for order in (1, 2):
                A[row, left] = basis(lam, 1, order)
                A[row, right] = -basis(lam, 0, order)
                row += 1
        return np.linalg.det(A) / math.cosh(lam) ** n_spans

    grid = np.linspace(2.0, 8.0, 6001)
    values = [det(g) for g in grid]
    roots = [
        brentq(det, a, b)
        for a, b, fa, fb in zip(grid[:-1], grid[1:], values[:-1], values[1:], strict=True)
        if fa * fb < 0
    ]
    return np.array(roots[:count])


def test_three_span_continuous_beam():
    """Three equal pinned spans against the exact beam solution (pi, 3.5564, ...)."""
    EI = 5e11
    bridge = make_bridge(spans=(300.0, 300.0, 300.0), EI=EI, tension=1e-3, element_length=10.0)
    m = 12000.0
    lam = np.sqrt(freqs(bridge, "vertical")[:4] / math.sqrt(EI / m)) * 300.0
    exact = continuous_beam_roots(3, 4)
    assert exact[0] == pytest.approx(math.pi, abs=1e-6)
    assert exact[1] == pytest.approx(3.5564, abs=1e-4)  # Blevins, three equal spans
    assert np.allclose(lam, exact, atol=2e-4)


def test_torsion_of_a_shaft():
    """St Venant torsion only: omega_n = n pi / L sqrt(GJ / I)."""
    GJ = 6e11
    bridge = make_bridge(GJ=GJ, tension=1e-3, element_length=5.0)
    expected = np.arange(1, 4) * math.pi / 1000.0 * math.sqrt(GJ / 1e6)
    assert np.allclose(freqs(bridge, "torsional")[:3], expected, rtol=2e-4)


def irvine_roots(lambda2: float, count: int) -> np.ndarray:
    """Roots Omega of tan(Omega/2) = Omega/2 - (4/lambda^2)(Omega/2)^3."""

    def f(omega):
        x = omega / 2
        return math.sin(x) - math.cos(x) * (x - 4 / lambda2 * x**3)

    grid = np.linspace(0.1, 2 * math.pi * (count + 1), 20000)
    values = [f(g) for g in grid]
    roots = [
        brentq(f, a, b)
        for a, b, fa, fb in zip(grid[:-1], grid[1:], values[:-1], values[1:], strict=True)
        if fa * fb < 0 and abs(math.cos((a + b) / 4)) > 1e-3
    ]
    return np.array(roots[:count])


@pytest.mark.parametrize("cable_E", [2e9, 2e10, 2e11])
def test_irvine_symmetric_and_antisymmetric_modes(cable_E):
    """A single elastic cable (Irvine 1974): symmetric and antisymmetric in-plane modes."""
    bridge = make_bridge(cable_E=cable_E, element_length=5.0, sag=80.0)
    model = assemble(bridge)
    H = 2 * 1e8
    m = 12000.0
    L = 1000.0
    lambda2 = model.cable.irvine_lambda2(0, L, cable_E, 1.0)
    omega = freqs(bridge, "vertical", 8) * L / math.sqrt(H / m)
    sym = irvine_roots(lambda2, 3)
    anti = 2 * math.pi * np.arange(1, 4)
    expected = np.sort(np.concatenate([sym, anti]))[:6]
    assert np.allclose(omega[:6], expected, rtol=2e-4)


def test_irvine_torsional_analogue():
    bridge = make_bridge(cable_E=2e10, element_length=5.0, sag=80.0)
    model = assemble(bridge)
    lambda2 = model.cable.irvine_lambda2(0, 1000.0, 2e10, 1.0)
    scale = math.sqrt(2 * 1e8 * 12.0**2 / 1e6) / 1000.0
    omega = freqs(bridge, "torsional", 6) / scale
    expected = np.sort(np.concatenate([irvine_roots(lambda2, 3), 2 * math.pi * np.arange(1, 4)]))
    assert np.allclose(omega[:6], expected[:6], rtol=5e-4)


def test_lateral_two_field_closed_form():
    """Girder and cable joined by hangers of nearly uniform length (tiny sag).

    With sinusoidal shapes the lateral equations decouple per n into a 2x2
    eigenproblem: [EI b^4 + k, -k; -k, H b^2 + k] = omega^2 diag(m_g, m_c).
    """
    EI_lat = 1e12
    hanger = 5.0
    bridge = make_bridge(
        EI_lat=EI_lat, sag=1e-3, min_hanger=hanger, element_length=5.0, tension=1e8
    )
    got = freqs(bridge, "lateral", 8)
    k = 10000.0 * 9.81 / hanger
    H = 2e8
    expected = []
    for n in range(1, 6):
        beta = n * math.pi / 1000.0
        stiffness = np.array([[EI_lat * beta**4 + k, -k], [-k, H * beta**2 + k]])
        mass = np.diag([10000.0, 2000.0])
        expected += list(np.sqrt(scipy.linalg.eigh(stiffness, mass, eigvals_only=True)))
    expected = np.sort(expected)[:4]
    assert np.allclose(got[:4], expected, rtol=1e-3)


def test_mesh_refinement_converges_from_above():
    base = make_bridge(EI=5e11, cable_E=2e11, element_length=100.0)
    values = []
    for le in (100.0, 50.0, 25.0, 12.5):
        values.append(freqs(dataclasses.replace(base, element_length=le), "vertical")[:4])
    values = np.array(values)
    assert np.all(np.diff(values, axis=0) <= 1e-12)  # consistent mass: upper bounds
    changes = np.abs(np.diff(values, axis=0)).max(axis=1)
    assert changes[-1] < changes[0] / 10


def test_matrices_symmetric_positive_definite(great_belt):
    model = assemble(great_belt.bridge)
    for matrix in (model.M, model.K):
        dense = matrix.toarray()
        assert np.allclose(dense, dense.T, rtol=0, atol=1e-9 * abs(dense).max())
        assert np.linalg.eigvalsh(dense).min() > 0


def test_antisymmetric_modes_ignore_shared_cable_stretch(great_belt):
    """Antisymmetric shapes cause no additional tension with a shared increment."""
    bridge = great_belt.bridge
    soft = dataclasses.replace(bridge, cables=dataclasses.replace(bridge.cables, E=1.0))
    for kind in ("vertical", "torsional"):
        a = natural_modes(assemble(bridge), 6)
        b = natural_modes(assemble(soft), 6)
        fa = [
            w
            for w, k, s in zip(a.omega, a.kinds, a.symmetry, strict=True)
            if k == kind and s == "antisymmetric"
        ]
        fb = [
            w
            for w, k, s in zip(b.omega, b.kinds, b.symmetry, strict=True)
            if k == kind and s == "antisymmetric"
        ]
        n = min(len(fa), len(fb), 2)
        assert n >= 1
        assert np.allclose(fa[:n], fb[:n], rtol=1e-9)


def test_per_span_stretch_stiffens_symmetric_modes(great_belt):
    bridge = great_belt.bridge
    per_span = dataclasses.replace(
        bridge, cables=dataclasses.replace(bridge.cables, stretch="per-span")
    )
    shared = natural_modes(assemble(bridge), 6)
    fixed = natural_modes(assemble(per_span), 6)
    t_shared = shared.omega[shared.first("torsional", "symmetric")]
    t_fixed = fixed.omega[fixed.first("torsional", "symmetric")]
    assert t_fixed > t_shared * 1.1


def test_virtual_length_of_a_flat_parabola():
    """L_E = L (1 + 8 (f/L)^2 + ...) for a shallow main span."""
    bridge = make_bridge(sag=20.0)
    geometry = cable_geometry(bridge)
    f_over_l = 20.0 / 1000.0
    assert geometry.virtual_lengths[0] == pytest.approx(1000.0 * (1 + 8 * f_over_l**2), rel=1e-4)


def test_great_belt_modes(great_belt):
    model = assemble(great_belt.bridge)
    assert 300 <= model.n_dof <= 420
    modes = natural_modes(model, 6)
    fv = modes.frequency_hz[modes.first("vertical", "symmetric")]
    ft = modes.frequency_hz[modes.first("torsional", "symmetric")]
    assert 0.09 <= fv <= 0.11
    assert 0.24 <= ft <= 0.31
    assert "lateral" in modes.kinds
