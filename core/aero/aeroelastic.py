"""Aeroelastic state-space models of the 2-DOF section and the full bridge.

Both models share one form.  Generalised coordinates ``eta`` carry structural
mass ``M``, damping ``C`` and stiffness ``K``; the deck's local loads, written
with 2x2 coefficient matrices ``X`` acting on ``q = [h, alpha]`` (paper
eq. 3-4 for thin-aerofoil theory, eq. 22-23 for flutter derivatives), become
generalised matrices by `Basis.project`:

* the section: ``eta = q`` and ``project(X) = X``;
* the bridge: ``eta`` are the amplitudes of the lowest vertical and torsional
  natural modes (``Q = Phi eta``), and the loads are integrated consistently
  along every element: ``project(X) = Phi^T (sum_ij X_ij G_ij) Phi`` with the
  Gram matrices ``G_ij = int N_i^T N_j dx`` of the heave (Hermitian) and
  pitch (linear) interpolations.

The circulation function ``C(s_hat)`` is the same scalar transfer function at
every point of the deck, so the circulatory loads of all elements (paper
eq. 16-17, one feedback loop per element) sum to one filter acting on the
projected input ``u = W0 eta + W1 eta'``: a rational ``C`` with ``n`` lags
adds ``n`` states per generalised coordinate.  This is the same transfer
function as the element-by-element loops, without their unobservable lag
states.

The state vector is ``x = [eta, eta', z]`` and the model at speed ``U`` is the
standard ``x' = A(U) x`` (the mass matrix is small and inverted), or the
sparse descriptor ``E x' = A x`` for the full-order bridge.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from core.aero.basis import PAIRS, Basis, bridge_dofs
from core.aero.circulation_models import approximation
from core.aero.derivatives_csv import load_table
from core.aero.flap_loads import deck_flap_coefficients
from core.aero.flutter_derivatives import thin_plate
from core.aero.modal_basis_file import basis_from_modal
from core.aero.rational_c import RationalC
from core.aero.roger import RogerFit, roger_fit
from core.errors import InputError, NumericalError, Problem
from core.session import Session, resolve_relative
from core.structure import (
    Modes,
    T,
    V,
    assemble,
    natural_modes,
    rayleigh_damping,
)
from core.structure.deck import deck_line, modal_file_path, read_cached


@dataclass(frozen=True)
class SectionProperties:
    """The 2-DOF section actually used (explicit values or derived)."""

    half_chord: float
    mass: float
    inertia: float
    f_heave: float
    f_pitch: float
    zeta_heave: float
    zeta_pitch: float
    derived: tuple[str, ...] = ()


def resolve_section(session: Session, modes: Modes | None = None) -> SectionProperties:
    """Fill the null `section` values from the bridge (paper Table II, two modes).

    A modal bridge (``bridge.model = "modal"``) gives its file's half chord,
    its deck's mass and inertia (`core.structure.deck_line`) and the
    frequencies of its first symmetric vertical and torsional modes; the
    damping ratios are ``bridge.damping_ratio`` for either model.
    """
    given = session.section.to_dict() if session.section else {}
    bridge = session.bridge
    deck = deck_line(session)
    derived = {
        "half_chord": deck.half_chord,
        "mass": deck.mass,
        "inertia": deck.inertia,
        "zeta_heave": bridge.damping_ratio,
        "zeta_pitch": bridge.damping_ratio,
    }
    frequencies = given.get("f_heave") is None or given.get("f_pitch") is None
    if frequencies and bridge.model == "modal":
        derived |= _modal_section_frequencies(deck.modal, given)
    elif frequencies:
        if modes is None:
            derived["f_heave"], derived["f_pitch"] = _section_frequencies(bridge)
        else:
            derived["f_heave"] = float(modes.frequency_hz[modes.first("vertical", "symmetric")])
            derived["f_pitch"] = float(modes.frequency_hz[modes.first("torsional", "symmetric")])
    values = {}
    for key in ("half_chord", "mass", "inertia", "f_heave", "f_pitch", "zeta_heave", "zeta_pitch"):
        values[key] = given[key] if given.get(key) is not None else derived[key]
    return SectionProperties(**values, derived=tuple(k for k in values if given.get(k) is None))


def _modal_section_frequencies(model, given: dict) -> dict[str, float]:
    """The frequencies of a modal file's first symmetric vertical and torsional modes
    (the first of the kind when the file states no symmetry), for those not `given`.

    The damping ratios are `bridge.damping_ratio`, as for the built-in model.
    """
    out = {}
    for kind, key in (("vertical", "f_heave"), ("torsional", "f_pitch")):
        if given.get(key) is not None:
            continue
        modes = sorted((m for m in model.modes if m.kind == kind), key=lambda m: m.frequency_hz)
        symmetric = [m for m in modes if m.symmetry in ("symmetric", None)]
        if not symmetric:
            raise InputError(
                Problem(
                    f"section.{key}",
                    f"the modal file has no {kind} mode to derive it from: give it",
                )
            )
        out[key] = float(symmetric[0].frequency_hz)
    return out


@functools.lru_cache(maxsize=8)
def _section_frequencies(bridge) -> tuple[float, float]:
    """First symmetric vertical and torsional frequencies (Hz) of a bridge.

    Kept for the last few bridges: every section plant of a design sweep asks.
    """
    modes = natural_modes(assemble(bridge), 6)
    return (
        float(modes.frequency_hz[modes.first("vertical", "symmetric")]),
        float(modes.frequency_hz[modes.first("torsional", "symmetric")]),
    )


def section_basis(section: SectionProperties) -> Basis:
    wh, wa = 2 * np.pi * section.f_heave, 2 * np.pi * section.f_pitch
    m, inertia = section.mass, section.inertia
    unit = {p: np.zeros((2, 2)) for p in PAIRS}
    unit["hh"][0, 0] = unit["ha"][0, 1] = unit["ah"][1, 0] = unit["aa"][1, 1] = 1.0
    return Basis(
        M=np.diag([m, inertia]),
        C=np.diag([2 * section.zeta_heave * wh * m, 2 * section.zeta_pitch * wa * inertia]),
        K=np.diag([wh**2 * m, wa**2 * inertia]),
        gram=unit,
        labels=["h heave", "alpha pitch"],
        kind="section",
    )


def modal_basis(session: Session, modes_per_kind: int) -> Basis:
    """The lowest vertical and torsional modes as generalised coordinates.

    Structural damping is Rayleigh's, fitted on the first vertical and first
    torsional modes (paper section 3.3), hence diagonal in the modes.  A modal
    bridge (``bridge.model = "modal"``) takes its file's deck modes, the
    lowest `modes_per_kind` of each kind, with their own damping ratios
    (`core.aero.modal_basis_file.basis_from_modal`).

    The basis depends on the bridge alone; the last few are kept
    (`_cached_modal_basis`, a file's by its resolved path and content), their
    arrays read-only, because a design at each wind speed asks for the same
    one several times.
    """
    if session.bridge.model == "modal":
        deck = deck_line(session)
        return _cached_file_basis(
            str(modal_file_path(session).resolve()),
            deck.digest,
            modes_per_kind,
            session.bridge.damping_ratio,
            deck.mass,
            deck.inertia,
        )
    return _cached_modal_basis(session.bridge, modes_per_kind)


@functools.lru_cache(maxsize=4)
def _cached_file_basis(
    path: str, digest: str, modes_per_kind: int, damping_ratio: float, mass, inertia
) -> Basis:
    basis = basis_from_modal(
        read_cached(path, digest), damping_ratio, modes_per_kind, mass, inertia
    )
    return _freeze(basis)


def _read_only(array):
    if isinstance(array, np.ndarray):
        array.setflags(write=False)
    return array


@functools.lru_cache(maxsize=4)
def _cached_modal_basis(bridge, modes_per_kind: int) -> Basis:
    return _freeze(_modal_basis(bridge, modes_per_kind))


def _freeze(basis: Basis) -> Basis:
    for array in (basis.M, basis.C, basis.K, basis.shapes, *basis.gram.values()):
        _read_only(array)
    return basis


def _modal_basis(bridge, modes_per_kind: int) -> Basis:
    model = assemble(bridge)
    dofs = bridge_dofs(model)
    modes = natural_modes(model, modes_per_kind)
    damping = rayleigh_damping(modes, bridge.damping_ratio)
    keep = [i for i, k in enumerate(modes.kinds) if k in ("vertical", "torsional")]
    if not keep:
        raise NumericalError("no vertical or torsional modes to build the aeroelastic model on")
    shapes = modes.shapes[dofs.index][:, keep]  # mass-normalised on the v/theta DOFs
    omega = modes.omega[keep]
    zeta = damping.ratio_at(omega)
    gram = {p: shapes.T @ (g @ shapes) for p, g in dofs.gram.items()}
    return Basis(
        M=np.eye(len(keep)),
        C=np.diag(2 * zeta * omega),
        K=np.diag(omega**2),
        gram=gram,
        labels=[modes.labels[i] for i in keep],
        kind="modal",
        shapes=shapes,
        extra={"dofs": dofs, "omega": omega, "damping": damping},
    )


def full_basis(session: Session) -> Basis:
    """Every vertical and torsional DOF: the paper's full-order model (built-in FE only)."""
    if session.bridge.model == "modal":
        raise InputError(
            Problem(
                "analysis.model",
                "the full-order model needs the built-in finite-element model: a modal bridge "
                '(bridge.model "modal") has its modes only; use analysis.model "modal"',
            )
        )
    model = assemble(session.bridge)
    dofs = bridge_dofs(model)
    modes = natural_modes(model, 2)
    damping = rayleigh_damping(modes, session.bridge.damping_ratio)
    C = (damping.alpha * dofs.M + damping.beta * dofs.K).tocsr()
    return Basis(
        M=dofs.M, C=C, K=dofs.K, gram=dofs.gram, labels=[], kind="full", extra={"dofs": dofs}
    )


# --------------------------------------------------------------------------
# Aerodynamic models
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class ThinAerofoil:
    """Theodorsen loads with a rational circulation function (paper eq. 3-17)."""

    half_chord: float
    rho: float
    circulation: RationalC

    @property
    def lags(self) -> int:
        return self.circulation.order

    def blocks(self, basis: Basis, U: float) -> dict:
        c = deck_flap_coefficients(half_chord=self.half_chord, rho=self.rho, speed=U)
        Ar, Br, Cr, Dr = self.circulation.state_space()
        scale = U / self.half_chord
        return {
            "Ma": basis.project(c.M_nc[:, :2]),
            "Ca": basis.project(c.C_nc[:, :2]),
            "Ka": basis.project(c.K_nc[:, :2]),
            "W0": basis.project(np.outer(c.w, c.y0[:2])),
            "W1": basis.project(np.outer(c.w, c.y1[:2])),
            "lag": (scale * Ar, scale * Br[:, 0], Cr[0], float(Dr[0, 0])),
        }

    def describe(self) -> dict:
        return {
            "theory": "thin-aerofoil",
            "circulation": self.circulation.name,
            "lag_states_per_coordinate": self.lags,
            "circulation_max_error": float(self.circulation.max_error),
        }


@dataclass(frozen=True)
class FlutterDerivativeLoads:
    """Roger's approximation of the flutter-derivative loads (paper eq. 23-28)."""

    width: float
    fit: RogerFit
    warnings: tuple[str, ...] = ()  # sign and normalisation checks of a measured table
    source: str = "thin plate"

    @property
    def lags(self) -> int:
        return len(self.fit.poles)

    def blocks(self, basis: Basis, U: float) -> dict:
        B = self.width
        f = self.fit
        # loads = U^2 [P0 q + P1 (B/U) q' + P2 (B/U)^2 q'' + sum P_j X_j]
        return {
            "Ma": -(B**2) * basis.project(f.P2),
            "Ca": -U * B * basis.project(f.P1),
            "Ka": -(U**2) * basis.project(f.P0),
            "roger": [U**2 * basis.project(P) for P in f.P],
            "poles": (U / B) * np.asarray(f.poles),
        }

    def describe(self) -> dict:
        return {
            "theory": "flutter-derivatives",
            "poles": [float(p) for p in self.fit.poles],
            "lag_states_per_coordinate": self.lags,
            "fit_error": self.fit.error_summary(),
            "derivatives": self.source,
            "warnings": list(self.warnings),
        }


def aero_model(session: Session, theory: str | None = None, half_chord: float | None = None):
    """The aerodynamic model a session asks for."""
    theory = theory or session.aero.theory
    b = half_chord or deck_line(session).half_chord
    if theory == "thin-aerofoil":
        return ThinAerofoil(
            b, session.aero.rho, approximation(session.aero.circulation, session.aero.fit_order)
        )
    if theory == "flutter-derivatives":
        if session.aero.derivatives_table:
            derivatives = load_table(resolve_relative(session, session.aero.derivatives_table))
        else:
            derivatives = thin_plate(np.geomspace(0.02, 8.0, 120))
        poles = session.aero.roger_poles
        fit = roger_fit(
            derivatives,
            rho=session.aero.rho,
            B=2 * b,
            poles=poles,
            optimise=session.aero.roger_optimise,
        )
        source = session.aero.derivatives_table or "thin plate"
        return FlutterDerivativeLoads(2 * b, fit, tuple(derivatives.warnings), source)
    raise InputError(f"aero.theory: unknown theory {theory!r}")


# --------------------------------------------------------------------------
# State matrices
# --------------------------------------------------------------------------


def _kron_identity(small: np.ndarray, n: int, sparse: bool):
    return sp.kron(small, sp.identity(n)) if sparse else np.kron(small, np.eye(n))


def state_space_blocks(basis: Basis, aero, U: float):
    """``(E, A)`` of ``E x' = A x`` with ``x = [eta, eta', lag states]``.

    Dense for the section and modal bases, sparse for the full-order one.
    """
    n = basis.size
    sparse = basis.kind == "full"
    blocks = aero.blocks(basis, U)
    stack = sp.bmat if sparse else np.block
    I = sp.identity(n) if sparse else np.eye(n)
    Z = None if sparse else np.zeros((n, n))
    Mtot = basis.M + blocks["Ma"]
    if "lag" in blocks:
        Al, Bl, Cl, Dl = blocks["lag"]
        m = len(Al)
        K_eff = basis.K + blocks["Ka"] - Dl * blocks["W0"]
        C_eff = basis.C + blocks["Ca"] - Dl * blocks["W1"]
        lag_out = _kron_identity(Cl[None, :], n, sparse)  # (n, m n)
        lag_in = _kron_identity(Bl[:, None], n, sparse)  # (m n, n)
        row_struct = [-K_eff, -C_eff, lag_out]
        row_lag = [lag_in @ blocks["W0"], lag_in @ blocks["W1"], _kron_identity(Al, n, sparse)]
    else:
        poles = blocks["poles"]
        m = len(poles)
        K_eff = basis.K + blocks["Ka"]
        C_eff = basis.C + blocks["Ca"]
        row_struct = [
            -K_eff,
            -C_eff,
            stack([list(blocks["roger"])]) if sparse else np.hstack(blocks["roger"]),
        ]
        ones = np.ones((m, 1))
        row_lag = [
            _kron_identity(np.zeros((m, 1)), n, sparse),
            _kron_identity(ones, n, sparse),
            _kron_identity(-np.diag(poles), n, sparse),
        ]
    lag_zeros = _kron_identity(np.zeros((1, m)), n, sparse)
    A = stack([[Z, I, lag_zeros], row_struct, row_lag])
    E_blocks = [I, Mtot, sp.identity(m * n) if sparse else np.eye(m * n)]
    E = sp.block_diag(E_blocks) if sparse else _block_diag(E_blocks)
    return E, A


def _block_diag(blocks):
    import scipy.linalg

    return scipy.linalg.block_diag(*blocks)


def state_matrix(basis: Basis, aero, U: float) -> np.ndarray:
    """Standard ``x' = A(U) x`` for the small (section, modal) models."""
    E, A = state_space_blocks(basis, aero, U)
    n = basis.size
    A = np.array(A, dtype=float)
    Mtot = E[n : 2 * n, n : 2 * n]
    A[n : 2 * n] = np.linalg.solve(Mtot, A[n : 2 * n])
    return A


# --------------------------------------------------------------------------
# Results at a crossing: complex mode shape, modal truncation check
# --------------------------------------------------------------------------


def complex_shape(basis: Basis, eta: np.ndarray, half_chord: float) -> dict | None:
    """Vertical and torsional amplitude and phase along the span at a crossing.

    Normalised so that the largest of ``|v| / b`` and ``|theta|`` is 1 and
    the phase is zero where that largest value sits.
    """
    if basis.kind != "modal":
        h, a = eta[0], eta[1]
        scale = max(abs(h) / half_chord, abs(a))
        ref = h / half_chord if abs(h) / half_chord >= abs(a) else a
        phase = np.exp(-1j * np.angle(ref))
        return {
            "heave_over_b": [float(abs(h) / half_chord / scale)],
            "heave_phase_deg": [float(np.degrees(np.angle(h * phase)))],
            "pitch": [float(abs(a) / scale)],
            "pitch_phase_deg": [float(np.degrees(np.angle(a * phase)))],
        }
    dofs = basis.extra["dofs"]
    model = dofs.model
    full = np.zeros(model.n_dof, dtype=complex)
    full[dofs.index] = basis.shapes @ eta
    v = model.nodal_field(full, V) / half_chord
    t = model.nodal_field(full, T)
    scale = max(np.abs(v).max(), np.abs(t).max())
    ref = (
        v[np.argmax(np.abs(v))] if np.abs(v).max() >= np.abs(t).max() else t[np.argmax(np.abs(t))]
    )
    phase = np.exp(-1j * np.angle(ref)) / scale
    v, t = v * phase, t * phase
    return {
        "x": [float(x) for x in model.mesh.x],
        "heave_over_b": [float(x) for x in np.abs(v)],
        "heave_phase_deg": [float(x) for x in np.degrees(np.angle(v))],
        "pitch": [float(x) for x in np.abs(t)],
        "pitch_phase_deg": [float(x) for x in np.degrees(np.angle(t))],
    }


def full_order_eigenvalue(session: Session, aero, U: float, guess: complex) -> complex:
    """The eigenvalue of the full-order bridge model nearest `guess` (shift-invert)."""
    import scipy.sparse.linalg as sla

    basis = full_basis(session)
    E, A = state_space_blocks(basis, aero, U)
    E, A = sp.csc_matrix(E), sp.csc_matrix(A)
    lu = sla.splu((A - guess * E).astype(complex).tocsc())
    op = sla.LinearOperator(A.shape, matvec=lambda x: lu.solve(E @ x), dtype=complex)
    nu = sla.eigs(op, k=1, which="LM", return_eigenvectors=False, tol=1e-10)
    return complex(guess + 1 / nu[0])


def truncation_check(session: Session, basis: Basis, aero, crossing, state) -> dict:
    """How far the modal truncation moves the critical speed.

    The full-order model's eigenvalue next to the crossing is computed at the
    crossing speed; its real part divided by the rate at which the branch's
    real part grows with speed estimates the critical-speed error (m/s).
    """
    U = crossing.speed
    lam = crossing.eigenvalue
    exact = full_order_eigenvalue(session, aero, U, lam)
    dU = 0.05
    ahead = np.linalg.eigvals(state(U + dU))
    growth = (ahead[np.argmin(np.abs(ahead - lam))].real - lam.real) / dU
    estimate = -(exact.real - lam.real) / growth if growth != 0 else float("nan")
    return {
        "modes": int(basis.size),
        "full_order_real_part": float(exact.real),
        "reduced_real_part": float(lam.real),
        "speed_error_estimate": float(estimate),
    }
