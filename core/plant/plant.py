"""The open-loop control plant: flap angles in, deck pitch out (paper section 4).

At a wind speed ``U`` the deck-and-flaps loads of thin-aerofoil theory
(`core.aero.flap_loads`, paper eq. 29-44) act on the generalised coordinates
``eta`` of the 2-DOF section or of the bridge's lowest vertical and torsional
modes (`core.aero.aeroelastic`).  With ``p`` flap angles ``beta`` (massless flaps,
prescribed angles) the equations are the second-order form::

    M eta'' + C eta' + K eta + Mb beta'' + Cb beta' + Kb beta = L c
    z' = Al z + Bl v,   c = Cl z + Dl v,   v = Y0 eta + Y1 eta' + Yb0 beta + Yb1 beta'
    alpha = Cz eta

``M, C, K`` hold the structure plus the non-circulatory (added) terms of the
deck, ``Mb, Cb, Kb`` the flaps' non-circulatory terms, and ``z`` the lag
states of the rational circulation function ``C(s b / U)``, the same filter
`core.aero.aeroelastic.state_space_blocks` uses: its input ``v`` gets the flaps'
circulatory input next to the deck's.  ``L`` maps the filter's channels to
generalised forces (the identity on the modal basis; the load vector ``w``
for the section, whose circulatory load is one scalar).

The loads contain ``beta''`` and ``beta'``.  The paper keeps them with the
descriptor of its eq. 48 (``4k`` infinite eigenvalues); here the states are
shifted by multiples of the input (``reference/formulas.md``, "From
flap-angle inputs to a proper plant")::

    r = eta - G beta,  p = eta' - G beta' - E1 beta,  w = z - E2 beta

which removes every input derivative and gives a proper standard form
``x' = A x + B beta``, ``alpha = C x + D beta`` with ``D = Cz G``, no
infinite or spurious eigenvalues, and, with the flaps fixed, exactly the
state matrix of the stability analysis.  An optional second-order servo per
flap makes the commands the inputs (then ``D = 0`` and the states are the
physical ``eta, eta', z, beta, beta'``).

The derivation, the state count and the checks are in ``docs/method-plant.md``.
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike, NDArray

from core.aero import (
    Basis,
    FlapGeometry,
    RationalC,
    ThinAerofoil,
    aero_model,
    deck_flap_coefficients,
    flap_geometry,
    modal_basis,
    resolve_section,
    section_basis,
)
from core.errors import InputError, Problem
from core.session import Flaps, Session, write_atomic_with
from core.structure import (
    DOFS_PER_NODE,
    RV,
    T,
    V,
    hermite_integral,
    hermite_linear_mass,
    hermite_mass,
    linear_mass,
)

MODELS = ("fe", "section")
_TRAIL, _LEAD = 2, 3  # flap columns of core.aero.flap_loads' q = [h, alpha, beta_t, beta_l]


# --------------------------------------------------------------------------
# Result
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class FlappedElement:
    """One deck element carrying a trailing and a leading flap.

    ``index`` is the element's index in the bridge mesh (0 = leftmost);
    ``x_start``, ``x_end`` its ends (m from the left end of the first span).
    """

    index: int
    x_start: float
    x_end: float

    @property
    def x_mid(self) -> float:
        return 0.5 * (self.x_start + self.x_end)

    def to_dict(self) -> dict[str, float | int]:
        return {
            "index": self.index,
            "x_start": self.x_start,
            "x_end": self.x_end,
            "x_mid": self.x_mid,
        }


@dataclass(frozen=True, eq=False)  # eq=False: arrays have no single truth value
class Plant:
    """Open-loop plant ``x' = A x + B u``, ``z = C x + D u`` at one wind speed.

    Attributes
    ----------
    A, B, C, D : ndarray
        Real state-space matrices; time in s, inputs the flap angles (rad) in
        the order ``beta_t1, beta_l1, ..., beta_tk, beta_lk`` (or the servo
        commands with an actuator), outputs the deck pitch of each flapped
        element ``alpha_1 .. alpha_k`` (rad; mean of its two nodal twists).
        Angles follow design.md: ``alpha`` nose-up, flaps relative to the deck
        in the same rotational sense.  Read-only.
    state_names, input_names, output_names : tuple of str
    speed : float
        Wind speed (m/s).
    model : str
        ``"fe"`` (modal bridge model) or ``"section"`` (2-DOF section).
    flapped_elements : tuple of FlappedElement
        The flapped elements of the bridge, left to right (empty for the
        section).
    info : dict
        JSON-ready description: hinges, half chords, circulation model,
        actuator, state counts.
    notes : tuple of str
        What the user should know about this plant (centring, conventions).
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    D: NDArray[np.float64]
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    speed: float
    model: str
    flapped_elements: tuple[FlappedElement, ...] = ()
    info: dict[str, Any] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for name in ("A", "B", "C", "D"):
            array = np.array(getattr(self, name), dtype=float)
            array.flags.writeable = False
            object.__setattr__(self, name, array)
        n, m, p = self.A.shape[0], self.B.shape[1], self.C.shape[0]
        shapes = {"A": (n, n), "B": (n, m), "C": (p, n), "D": (p, m)}
        for name, shape in shapes.items():
            if getattr(self, name).shape != shape:
                raise ValueError(f"Plant.{name}: shape {getattr(self, name).shape}, not {shape}")
        if (len(self.state_names), len(self.input_names), len(self.output_names)) != (n, m, p):
            raise ValueError("Plant: the name lists do not match the matrix sizes")

    # -- sizes and poles ------------------------------------------------------

    @property
    def order(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    def poles(self) -> NDArray[np.complex128]:
        """Eigenvalues of ``A`` (1/s), sorted by imaginary then real part."""
        values = np.linalg.eigvals(self.A)
        return values[np.lexsort((values.real, values.imag))]

    def unstable_poles(self) -> NDArray[np.complex128]:
        """The poles with a positive real part (1/s)."""
        values = self.poles()
        return values[values.real > 0.0]

    # -- frequency response ---------------------------------------------------

    def _index(self, which: int | str | None, names: tuple[str, ...], kind: str) -> slice | int:
        if which is None:
            return slice(None)
        if isinstance(which, str):
            if which not in names:
                raise InputError(
                    Problem(kind, f"unknown {kind} {which!r}; one of {', '.join(names)}")
                )
            return names.index(which)
        index = int(which)
        if not -len(names) <= index < len(names):
            raise InputError(Problem(kind, f"index {index} out of range for {len(names)}"))
        return index

    def frequency_response(
        self,
        omega: ArrayLike,
        input: int | str | None = None,
        output: int | str | None = None,
    ) -> NDArray[np.complex128]:
        """``C (i omega I - A)^-1 B + D`` at the circular frequencies ``omega`` (rad/s).

        ``input`` and ``output`` pick one channel by name or index; ``None``
        keeps all.  The result has shape ``omega.shape + (outputs, inputs)``
        with the ``None`` axes only (a scalar per frequency for one pair).
        """
        omega = np.asarray(omega, dtype=float)
        j = self._index(input, self.input_names, "input")
        i = self._index(output, self.output_names, "output")
        B = self.B[:, j].reshape(self.order, -1)
        C = self.C[i].reshape(-1, self.order)
        D = np.reshape(self.D[i, j], (C.shape[0], B.shape[1]))
        n = self.order
        flat = omega.ravel()
        out = np.empty((len(flat), C.shape[0], B.shape[1]), dtype=complex)
        for start in range(0, len(flat), 64):  # batched solves, bounded memory
            w = flat[start : start + 64]
            pencil = 1j * w[:, None, None] * np.eye(n) - self.A
            X = np.linalg.solve(pencil, np.broadcast_to(B, (len(w), *B.shape)))
            out[start : start + len(w)] = C @ X + D
        keep = (C.shape[0],) * (not isinstance(i, int)) + (B.shape[1],) * (not isinstance(j, int))
        return out.reshape(omega.shape + keep)

    # -- python-control, files, JSON ------------------------------------------

    def to_statespace(self):
        """The plant as a ``control.StateSpace`` with named signals."""
        import control as ct

        return ct.ss(
            self.A,
            self.B,
            self.C,
            self.D,
            inputs=list(self.input_names),
            outputs=list(self.output_names),
            states=list(self.state_names),
        )

    def arrays(self) -> dict[str, Any]:
        """Everything `export` writes, as arrays."""
        return {
            "A": np.asarray(self.A),
            "B": np.asarray(self.B),
            "C": np.asarray(self.C),
            "D": np.asarray(self.D),
            "state_names": np.array(self.state_names, dtype=str),
            "input_names": np.array(self.input_names, dtype=str),
            "output_names": np.array(self.output_names, dtype=str),
            "speed": np.array(self.speed),
            "model": np.array(self.model),
            "flapped_elements": np.array([e.index for e in self.flapped_elements], dtype=int),
            "flapped_x_mid": np.array([e.x_mid for e in self.flapped_elements], dtype=float),
        }

    def export(self, path: str | os.PathLike[str]) -> Path:
        """Write the plant to ``.npz`` (numpy) or ``.mat`` (MATLAB) atomically.

        The file holds ``A, B, C, D``, the state, input and output names
        (string arrays; cell arrays in ``.mat``), ``speed``, ``model`` and the
        flapped elements.  A temporary file in the same folder is renamed over
        the target, so a failed write never leaves a half-written file.
        """
        target = Path(path)
        suffix = target.suffix.lower()
        if suffix not in (".npz", ".mat"):
            raise InputError(Problem("path", f"must end in .npz or .mat, got {target.name!r}"))
        data = self.arrays()

        def write(handle) -> None:
            if suffix == ".npz":
                np.savez(handle, **data)
                return
            import scipy.io

            mat = dict(data)
            for key in ("state_names", "input_names", "output_names"):
                mat[key] = np.array(list(data[key]), dtype=object)  # cell arrays
            mat["model"] = self.model
            scipy.io.savemat(handle, mat, do_compression=True)

        return write_atomic_with(target, write)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no matrices): order, signals, poles, flapped elements."""
        poles = self.poles()
        unstable = poles[poles.real > 0.0]
        return {
            "model": self.model,
            "speed": float(self.speed),
            "order": self.order,
            "inputs": list(self.input_names),
            "outputs": list(self.output_names),
            "states": list(self.state_names),
            "biproper": bool(np.any(self.D != 0.0)),
            "poles": {
                "real": [float(v.real) for v in poles],
                "imag": [float(v.imag) for v in poles],
            },
            "unstable": len(unstable),
            "unstable_poles": {
                "real": [float(v.real) for v in unstable],
                "imag": [float(v.imag) for v in unstable],
            },
            "flapped_elements": [e.to_dict() for e in self.flapped_elements],
            "info": self.info,
            "notes": list(self.notes),
        }


# --------------------------------------------------------------------------
# The second-order equations before the shifts
# --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PlantEquations:
    """The plant's equations with the input derivatives still in them.

    ``M eta'' + C eta' + K eta + Mb beta'' + Cb beta' + Kb beta = L c``,
    ``z' = Al z + Bl v``, ``c = Cl z + Dl v``,
    ``v = Y0 eta + Y1 eta' + Yb0 beta + Yb1 beta'``, ``alpha = Cz eta``.

    ``groups`` lists the filter channels of each aerodynamic half chord as
    ``(half_chord, slice of channels)``: the filter of a channel is
    ``C(s b / U)`` with its group's ``b`` (integral flaps: one group).
    """

    M: NDArray
    C: NDArray
    K: NDArray
    Mb: NDArray
    Cb: NDArray
    Kb: NDArray
    L: NDArray
    Y0: NDArray
    Y1: NDArray
    Yb0: NDArray
    Yb1: NDArray
    Al: NDArray
    Bl: NDArray
    Cl: NDArray
    Dl: float
    Cz: NDArray
    speed: float
    circulation: RationalC
    groups: tuple[tuple[float, slice], ...]

    @property
    def n(self) -> int:
        return self.M.shape[0]

    @property
    def inputs(self) -> int:
        return self.Mb.shape[1]

    @property
    def lag_states(self) -> int:
        return self.Al.shape[0]

    def effective(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """``K, C, Kb, Cb`` with the filter's feed-through ``Dl`` moved to the left."""
        LD = self.Dl * self.L
        return (
            self.K - LD @ self.Y0,
            self.C - LD @ self.Y1,
            self.Kb - LD @ self.Yb0,
            self.Cb - LD @ self.Yb1,
        )

    def transfer(self, s: complex, circulation=None) -> NDArray[np.complex128]:
        """Direct frequency-domain solve ``alpha = H(s) beta`` at one ``s`` (1/s).

        ``circulation(s_hat)`` gives ``C`` at ``s_hat = s b / U`` (default: the
        rational function itself, evaluated as a ratio of polynomials, not
        through its realisation).
        """
        circulation = circulation or self.circulation
        values = np.empty(self.L.shape[1], dtype=complex)
        for b, channels in self.groups:
            values[channels] = complex(circulation(s * b / self.speed))
        LC = self.L * values[None, :]
        dynamic = s * s * self.M + s * self.C + self.K - LC @ (self.Y0 + s * self.Y1)
        load = -(s * s * self.Mb + s * self.Cb + self.Kb) + LC @ (self.Yb0 + s * self.Yb1)
        return self.Cz @ np.linalg.solve(dynamic, load)

    def descriptor(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """The paper's descriptor form (eq. 45-48): ``E x' = A x + B beta``, ``alpha = C x``.

        States ``[eta, eta', z, x1, x2]`` with eq. 48 per flap
        (``0 = x1 - beta``, ``x1' = x2``): ``x1 = beta``, ``x2 = beta'``; the
        pencil has ``2 p`` infinite eigenvalues (``4k`` for ``k`` flapped
        elements).
        """
        n, m, p = self.n, self.lag_states, self.inputs
        Ke, Ce, Kbe, Cbe = self.effective()
        N = 2 * n + m + 2 * p
        E = np.zeros((N, N))
        A = np.zeros((N, N))
        B = np.zeros((N, p))
        q, v, z = slice(0, n), slice(n, 2 * n), slice(2 * n, 2 * n + m)
        x1, x2 = slice(2 * n + m, 2 * n + m + p), slice(2 * n + m + p, N)
        E[q, q] = np.eye(n)
        A[q, v] = np.eye(n)
        E[v, v] = self.M
        E[v, x2] = self.Mb
        A[v, q], A[v, v], A[v, z], A[v, x1], A[v, x2] = -Ke, -Ce, self.L @ self.Cl, -Kbe, -Cbe
        E[z, z] = np.eye(m)
        A[z, q], A[z, v], A[z, z] = self.Bl @ self.Y0, self.Bl @ self.Y1, self.Al
        A[z, x1], A[z, x2] = self.Bl @ self.Yb0, self.Bl @ self.Yb1
        A[x1, x1] = np.eye(p)
        B[x1] = -np.eye(p)
        E[x2, x1] = np.eye(p)
        A[x2, x2] = np.eye(p)
        C = np.zeros((self.Cz.shape[0], N))
        C[:, q] = self.Cz
        return E, A, B, C


def proper_form(eq: PlantEquations) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """``(A, B, C, D)`` with every input derivative removed by state shifts.

    ``eta = r + G beta`` with ``G = -M^-1 Mb`` cancels ``beta''``; the velocity
    ``eta' - G beta' = p + E1 beta`` with ``E1 = -M^-1 (C G + Cb)`` (feed-through
    of ``C`` included) and the lags ``z = w + E2 beta`` with
    ``E2 = Bl (Y1 G + Yb1)`` cancel ``beta'``.  States ``[r, p, w]``;
    ``D = Cz G``.
    """
    n, m = eq.n, eq.lag_states
    Ke, Ce, Kbe, Cbe = eq.effective()
    LC = eq.L @ eq.Cl
    G = -np.linalg.solve(eq.M, eq.Mb)
    E1 = -np.linalg.solve(eq.M, Ce @ G + Cbe)
    E2 = eq.Bl @ (eq.Y1 @ G + eq.Yb1)
    A = np.block(
        [
            [np.zeros((n, n)), np.eye(n), np.zeros((n, m))],
            [-np.linalg.solve(eq.M, Ke), -np.linalg.solve(eq.M, Ce), np.linalg.solve(eq.M, LC)],
            [eq.Bl @ eq.Y0, eq.Bl @ eq.Y1, eq.Al],
        ]
    )
    B = np.vstack(
        [
            E1,
            np.linalg.solve(eq.M, -Ce @ E1 - Ke @ G - Kbe + LC @ E2),
            eq.Al @ E2 + eq.Bl @ (eq.Y0 @ G + eq.Y1 @ E1 + eq.Yb0),
        ]
    )
    C = np.hstack([eq.Cz, np.zeros((eq.Cz.shape[0], n + m))])
    D = eq.Cz @ G
    return A, B, C, D


def actuated_form(
    eq: PlantEquations, omega_a: float, zeta: float
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """``(A, B, C, D)`` with a servo ``beta'' + 2 zeta w beta' + w^2 beta = w^2 u`` per flap.

    States ``[eta, eta', z, beta, beta']`` (physical, no shift needed: ``beta''``
    is a state combination plus the command); ``D = 0``.
    """
    n, m, p = eq.n, eq.lag_states, eq.inputs
    Ke, Ce, Kbe, Cbe = eq.effective()
    w2, c = omega_a**2, 2 * zeta * omega_a

    def solve(X):
        return np.linalg.solve(eq.M, X)

    N = 2 * n + m + 2 * p
    A = np.zeros((N, N))
    B = np.zeros((N, p))
    q, v, z = slice(0, n), slice(n, 2 * n), slice(2 * n, 2 * n + m)
    b, db = slice(2 * n + m, 2 * n + m + p), slice(2 * n + m + p, N)
    A[q, v] = np.eye(n)
    A[v, q], A[v, v], A[v, z] = solve(-Ke), solve(-Ce), solve(eq.L @ eq.Cl)
    A[v, b] = solve(-Kbe + w2 * eq.Mb)
    A[v, db] = solve(-Cbe + c * eq.Mb)
    B[v] = solve(-w2 * eq.Mb)
    A[z, q], A[z, v], A[z, z] = eq.Bl @ eq.Y0, eq.Bl @ eq.Y1, eq.Al
    A[z, b], A[z, db] = eq.Bl @ eq.Yb0, eq.Bl @ eq.Yb1
    A[b, db] = np.eye(p)
    A[db, b], A[db, db] = -w2 * np.eye(p), -c * np.eye(p)
    B[db] = w2 * np.eye(p)
    C = np.zeros((eq.Cz.shape[0], N))
    C[:, q] = eq.Cz
    return A, B, C, np.zeros((eq.Cz.shape[0], p))


# --------------------------------------------------------------------------
# Assembly
# --------------------------------------------------------------------------


def _lag_blocks(circulation: RationalC, groups: list[tuple[float, int]], speed: float):
    """Block-diagonal filter of all channels, lag-major inside each group.

    The first group's ordering is the one of `state_space_blocks`
    (``[lag1 of every channel, lag2 of every channel, ...]``).
    """
    Ar, Br, Cr, Dr = circulation.state_space()
    Al, Bl, Cl = [], [], []
    for b, r in groups:
        scale = speed / b
        Al.append(np.kron(scale * Ar, np.eye(r)))
        Bl.append(np.kron(scale * Br, np.eye(r)))
        Cl.append(np.kron(Cr, np.eye(r)))
    return sla.block_diag(*Al), sla.block_diag(*Bl), sla.block_diag(*Cl), float(Dr[0, 0])


def _lag_dict(circulation: RationalC, groups: list[tuple[float, int]], speed: float):
    return dict(
        zip(("Al", "Bl", "Cl", "Dl"), _lag_blocks(circulation, groups, speed), strict=True)
    )


class _ElementMap:
    """Consistent element loads on the modal coordinates (as `bridge_dofs` does)."""

    def __init__(self, basis: Basis):
        dofs = basis.extra["dofs"]
        self.model = dofs.model
        self.shapes = np.asarray(basis.shapes)
        self.row = {int(g): i for i, g in enumerate(dofs.model.free[dofs.index])}
        self.n = basis.size

    def _rows(self, dofs: list[int]) -> NDArray:
        """Modal values at element DOFs (constrained DOFs are zero), shape (len, n)."""
        out = np.zeros((len(dofs), self.n))
        for i, g in enumerate(dofs):
            if g in self.row:
                out[i] = self.shapes[self.row[g]]
        return out

    def element(self, e: int) -> tuple[NDArray, NDArray, float]:
        heave = [DOFS_PER_NODE * node + d for node in (e, e + 1) for d in (V, RV)]
        pitch = [DOFS_PER_NODE * node + T for node in (e, e + 1)]
        return self._rows(heave), self._rows(pitch), float(self.model.mesh.lengths[e])

    def square(self, e: int, X: NDArray) -> NDArray:
        """``Phi^T int N^T X N dx Phi`` for 2x2 local coefficients ``X`` on one element."""
        Ph, Pa, length = self.element(e)
        ha = hermite_linear_mass(length)
        return (
            X[0, 0] * Ph.T @ hermite_mass(length) @ Ph
            + X[0, 1] * Ph.T @ ha @ Pa
            + X[1, 0] * Pa.T @ ha.T @ Ph
            + X[1, 1] * Pa.T @ linear_mass(length) @ Pa
        )

    def column(self, e: int, x: NDArray) -> NDArray:
        """``Phi^T int N^T x dx`` for a load ``x = [P, M]`` per unit length, uniform on ``e``."""
        Ph, Pa, length = self.element(e)
        return x[0] * Ph.T @ hermite_integral(length) + x[1] * Pa.T @ np.full(2, length / 2)

    def pitch(self, e: int) -> NDArray:
        """Mean twist of element ``e`` (its two nodal values), a row on the coordinates."""
        _, Pa, _ = self.element(e)
        return Pa.mean(axis=0)


def _flap_geometry(half_chord: float, flaps: Flaps) -> FlapGeometry:
    try:
        return flap_geometry(half_chord, flaps.lead_width, flaps.trail_width, flaps.integral)
    except InputError as exc:
        raise InputError(
            [Problem(f"flaps.{p.path}" if p.path else "flaps", p.message) for p in exc.problems]
        ) from None


def _flap_coefficients(geometry: FlapGeometry, rho: float, speed: float):
    return deck_flap_coefficients(rho=rho, speed=speed, **geometry.kwargs())


def flapped_elements(session: Session, flaps: Flaps | int | Sequence[int] | None = None):
    """The flapped elements of the bridge mesh: ``(indices, mesh, notes)``.

    ``flaps.count`` elements (or ``round(flaps.coverage * n_main)``, at least
    1) centred on mid-span: the window starts ``(n_main - k) // 2`` elements
    into the main span, so when ``n_main - k`` is odd the extra element lies
    on the right and the window's centre is half an element left of
    mid-span.  An explicit sequence of element indices is used as given.
    """
    from core.structure import build_mesh

    mesh = build_mesh(session.bridge)
    main = mesh.main_elements()
    notes: list[str] = []
    integer = isinstance(flaps, numbers.Integral) and not isinstance(flaps, bool)
    if flaps is not None and not (integer or isinstance(flaps, Flaps)):
        chosen = sorted(int(i) for i in flaps)
        if not chosen:
            raise InputError(Problem("flaps", "the list of flapped elements is empty"))
        if len(set(chosen)) != len(chosen):
            raise InputError(Problem("flaps", "lists an element twice"))
        if chosen[0] < 0 or chosen[-1] >= mesh.n_elements:
            raise InputError(
                Problem("flaps", f"element indices must be in 0..{mesh.n_elements - 1}")
            )
        return np.array(chosen), mesh, notes
    spec = flaps if isinstance(flaps, Flaps) else session.flaps
    if integer:
        flaps = int(flaps)
        if flaps < 1:
            raise InputError(Problem("flaps.count", f"must be >= 1, got {flaps}"))
        count, key = flaps, "flaps.count"
    elif spec.coverage is not None:
        count, key = max(1, math.floor(spec.coverage * len(main) + 0.5)), "flaps.coverage"
        notes.append(
            f"flaps.coverage {spec.coverage:g} of {len(main)} main-span elements: {count} flapped"
        )
    else:
        count, key = spec.count, "flaps.count"
    if count > len(main):
        raise InputError(Problem(key, f"must be <= {len(main)} main-span elements, got {count}"))
    start = (len(main) - count) // 2
    chosen = main[start : start + count]
    if (len(main) - count) % 2:
        notes.append(
            f"{count} flapped elements of {len(main)}: the window is centred to half an "
            "element (its centre lies half an element left of mid-span)"
        )
    return np.asarray(chosen), mesh, notes


def _resolve_flaps(session: Session, flaps) -> Flaps:
    return flaps if isinstance(flaps, Flaps) else session.flaps


def plant_equations(
    session: Session,
    speed: float,
    *,
    model: str = "fe",
    flaps: Flaps | int | Sequence[int] | None = None,
) -> tuple[PlantEquations, dict[str, Any]]:
    """The plant's second-order equations and a description of what was built.

    Parameters as in :func:`build_plant`.  Returns ``(equations, meta)``;
    ``meta`` holds the labels, the basis, the flapped elements and the notes.
    """
    speed = _check_request(session, speed, model)
    spec = _resolve_flaps(session, flaps)
    rho = session.aero.rho
    if model == "section":
        props = resolve_section(session)
        basis = section_basis(props)
        deck_b = props.half_chord
        geometry = _flap_geometry(deck_b, spec)
        aero = aero_model(session, "thin-aerofoil", half_chord=geometry.half_chord)
        c = _flap_coefficients(geometry, rho, speed)
        # One scalar circulatory input: loads w * C{y}; the channel map is w.
        M = basis.M + c.M_nc[:, :2]
        C = basis.C + c.C_nc[:, :2]
        K = basis.K + c.K_nc[:, :2]
        eq = PlantEquations(
            M=M,
            C=C,
            K=K,
            Mb=c.M_nc[:, 2:].copy(),
            Cb=c.C_nc[:, 2:].copy(),
            Kb=c.K_nc[:, 2:].copy(),
            L=c.w[:, None].copy(),
            Y0=c.y0[None, :2].copy(),
            Y1=c.y1[None, :2].copy(),
            Yb0=c.y0[None, 2:].copy(),
            Yb1=c.y1[None, 2:].copy(),
            **_lag_dict(aero.circulation, [(geometry.half_chord, 1)], speed),
            Cz=np.array([[0.0, 1.0]]),
            speed=speed,
            circulation=aero.circulation,
            groups=((geometry.half_chord, slice(0, 1)),),
        )
        meta = {
            "labels": ["h", "alpha"],
            "basis": basis,
            "geometry": geometry,
            "elements": (),
            "notes": [],
            "section": props,
            "circulation": aero.circulation,
        }
        return eq, meta

    chosen, mesh, notes = flapped_elements(session, flaps)
    basis = modal_basis(session, session.analysis.aero_modes)
    deck_b = session.bridge.girder.half_chord
    geometry = _flap_geometry(deck_b, spec)
    aero = aero_model(session, "thin-aerofoil")
    assert isinstance(aero, ThinAerofoil)
    blocks = aero.blocks(basis, speed)
    emap = _ElementMap(basis)
    n, k = basis.size, len(chosen)
    p = 2 * k
    c = _flap_coefficients(geometry, rho, speed)
    M = np.asarray(basis.M + blocks["Ma"], dtype=float)
    C = np.asarray(basis.C + blocks["Ca"], dtype=float)
    K = np.asarray(basis.K + blocks["Ka"], dtype=float)
    Y0 = [np.asarray(blocks["W0"], dtype=float)]
    Y1 = [np.asarray(blocks["W1"], dtype=float)]
    groups = [(deck_b, n)]
    extended = not spec.integral
    if extended:
        # The flapped elements' aerofoil is the deck plus its flaps (half chord
        # b', deck centre at a != 0): replace the plain deck's loads there and
        # give them their own filter C(s b' / U).
        plain = deck_flap_coefficients(half_chord=deck_b, rho=rho, speed=speed)
        for e in chosen:
            M -= emap.square(e, plain.M_nc[:, :2]) - emap.square(e, c.M_nc[:, :2])
            C -= emap.square(e, plain.C_nc[:, :2]) - emap.square(e, c.C_nc[:, :2])
            K -= emap.square(e, plain.K_nc[:, :2]) - emap.square(e, c.K_nc[:, :2])
            Y0[0] = Y0[0] - emap.square(e, np.outer(plain.w, plain.y0[:2]))
            Y1[0] = Y1[0] - emap.square(e, np.outer(plain.w, plain.y1[:2]))
        Y0.append(sum(emap.square(e, np.outer(c.w, c.y0[:2])) for e in chosen))
        Y1.append(sum(emap.square(e, np.outer(c.w, c.y1[:2])) for e in chosen))
        groups.append((geometry.half_chord, n))
    Mb, Cb, Kb = (np.zeros((n, p)) for _ in range(3))
    Yb0 = [np.zeros((n, p)) for _ in groups]
    Yb1 = [np.zeros((n, p)) for _ in groups]
    Cz = np.zeros((k, n))
    g = len(groups) - 1  # the flaps' circulation runs in the last group's filter
    for i, e in enumerate(chosen):
        for col, j in ((_TRAIL, 2 * i), (_LEAD, 2 * i + 1)):
            Mb[:, j] = emap.column(e, c.M_nc[:, col])
            Cb[:, j] = emap.column(e, c.C_nc[:, col])
            Kb[:, j] = emap.column(e, c.K_nc[:, col])
            Yb0[g][:, j] = emap.column(e, c.w * c.y0[col])
            Yb1[g][:, j] = emap.column(e, c.w * c.y1[col])
        Cz[i] = emap.pitch(e)
    R = sum(r for _, r in groups)
    slices, start = [], 0
    for b, r in groups:
        slices.append((b, slice(start, start + r)))
        start += r
    eq = PlantEquations(
        M=M,
        C=C,
        K=K,
        Mb=Mb,
        Cb=Cb,
        Kb=Kb,
        L=np.hstack([np.eye(n)] * len(groups)) if R else np.zeros((n, 0)),
        Y0=np.vstack(Y0),
        Y1=np.vstack(Y1),
        Yb0=np.vstack(Yb0),
        Yb1=np.vstack(Yb1),
        **_lag_dict(aero.circulation, groups, speed),
        Cz=Cz,
        speed=speed,
        circulation=aero.circulation,
        groups=tuple(slices),
    )
    x = mesh.x
    elements = tuple(FlappedElement(int(e), float(x[e]), float(x[e + 1])) for e in chosen)
    meta = {
        "labels": _unique([label.split()[0] for label in basis.labels]),
        "basis": basis,
        "geometry": geometry,
        "elements": elements,
        "notes": notes,
        "circulation": aero.circulation,
    }
    return eq, meta


def _unique(names: list[str]) -> list[str]:
    """Names made unique by a numeric suffix where they repeat."""
    seen: dict[str, int] = {}
    out = []
    for name in names:
        seen[name] = seen.get(name, 0) + 1
        out.append(name if seen[name] == 1 else f"{name}_{seen[name]}")
    return out


def _check_request(session: Session, speed: float, model: str) -> float:
    problems = []
    try:
        value = float(speed)
    except (TypeError, ValueError):
        raise InputError(Problem("speed", f"must be a number, got {speed!r}")) from None
    if not (math.isfinite(value) and value > 0):
        problems.append(Problem("speed", f"must be > 0, got {value:g}"))
    if model not in MODELS:
        problems.append(Problem("model", f"must be 'fe' or 'section', got {model!r}"))
    if session.aero.theory != "thin-aerofoil":
        problems.append(
            Problem(
                "aero.theory",
                f"the control plant needs thin-aerofoil theory, got {session.aero.theory!r}: "
                "the flap loads come from thin-aerofoil theory only (no flutter "
                "derivatives of the flaps exist); set aero.theory=thin-aerofoil",
            )
        )
    if problems:
        raise InputError(problems)
    return value


def build_plant(
    session: Session,
    speed: float,
    *,
    model: str = "fe",
    flaps: Flaps | int | Sequence[int] | None = None,
) -> Plant:
    """The open-loop control plant at wind speed ``speed`` (m/s).

    Parameters
    ----------
    session
        Validated session; ``aero.theory`` must be ``"thin-aerofoil"``
        (its ``aero.circulation`` is the rational ``C`` used).
    speed
        Wind speed (m/s), ``> 0``.
    model
        ``"fe"``: the bridge in its lowest ``analysis.aero_modes`` vertical and
        torsional modes with ``k`` flapped elements centred on mid-span;
        ``"section"``: the 2-DOF section (`resolve_section`) with one pair of
        flaps.
    flaps
        ``None``: the session's ``flaps`` block; a `core.session.params.Flaps` block;
        an ``int``: that many flapped elements (the session's widths); a
        sequence of mesh element indices: exactly those elements.

    Returns
    -------
    Plant
        Inputs ``beta_t1, beta_l1, ..., beta_tk, beta_lk`` (rad; section:
        ``beta_t, beta_l``), or their servo commands ``..._cmd`` when
        ``flaps.actuator.enabled``; outputs ``alpha_1 .. alpha_k`` (section:
        ``alpha``).

    Raises
    ------
    InputError
        ``speed`` not > 0, unknown ``model``, ``aero.theory`` not thin-aerofoil,
        more flaps than main-span elements (``flaps.count``), or flap widths
        that leave no deck (``flaps.trail_width`` / ``flaps.lead_width``).
    """
    eq, meta = plant_equations(session, speed, model=model, flaps=flaps)
    spec = _resolve_flaps(session, flaps)
    labels = meta["labels"]
    elements = meta["elements"]
    if model == "section":
        flap_names = ["beta_t", "beta_l"]
        output_names = ["alpha"]
    else:
        flap_names = [f"beta_{edge}{i + 1}" for i in range(len(elements)) for edge in "tl"]
        output_names = [f"alpha_{i + 1}" for i in range(len(elements))]
    order = eq.circulation.order
    channels = [f"{labels[j]}" for j in range(eq.n)] if model == "fe" else []
    lag_names = []
    for group, (_, chans) in enumerate(eq.groups):
        r = chans.stop - chans.start
        tag = "" if group == 0 else "x"  # second filter: extended-chord flapped elements
        for i in range(order):
            if model == "section":
                lag_names += [f"lag{i + 1}"]
            else:
                lag_names += [f"lag{i + 1}{tag}_{channels[j]}" for j in range(r)]
    notes = list(meta["notes"])
    actuator = spec.actuator
    if actuator.enabled:
        omega_a = 2 * math.pi * actuator.bandwidth_hz
        A, B, C, D = actuated_form(eq, omega_a, actuator.damping)
        state_names = (
            [f"q_{s}" for s in labels]
            + [f"dq_{s}" for s in labels]
            + lag_names
            + flap_names
            + [f"d{name}" for name in flap_names]
        )
        input_names = [f"{name}_cmd" for name in flap_names]
        notes.append(
            f"servo per flap: {actuator.bandwidth_hz:g} Hz, damping {actuator.damping:g}; "
            "inputs are the angle commands, states are physical"
        )
    else:
        A, B, C, D = proper_form(eq)
        state_names = [f"q_{s}" for s in labels] + [f"dq_{s}" for s in labels] + lag_names
        input_names = flap_names
        notes.append(
            "states shifted by the input to remove beta' and beta'': q = eta - G beta, "
            "dq = eta' - G beta' - E1 beta, lag = z - E2 beta (docs/method-plant.md)"
        )
    geometry = meta["geometry"]
    info = {
        "aero": "thin-aerofoil",
        "circulation": eq.circulation.name,
        "circulation_max_error": float(eq.circulation.max_error),
        "coordinates": list(labels),
        "structural_states": 2 * eq.n,
        "lag_states": eq.lag_states,
        "actuator_states": 2 * eq.inputs if actuator.enabled else 0,
        "half_chord": geometry.half_chord,
        "axis": geometry.axis,
        "trail_hinge": geometry.trail_hinge,
        "lead_hinge": geometry.lead_hinge,
        "integral": spec.integral,
        "actuator": {
            "enabled": actuator.enabled,
            "bandwidth_hz": actuator.bandwidth_hz,
            "damping": actuator.damping,
        },
    }
    return Plant(
        A=A,
        B=B,
        C=C,
        D=D,
        state_names=tuple(state_names),
        input_names=tuple(input_names),
        output_names=tuple(output_names),
        speed=eq.speed,
        model=model,
        flapped_elements=elements,
        info=info,
        notes=tuple(notes),
    )


__all__ = [
    "MODELS",
    "FlappedElement",
    "Plant",
    "PlantEquations",
    "actuated_form",
    "build_plant",
    "flapped_elements",
    "plant_equations",
    "proper_form",
]
