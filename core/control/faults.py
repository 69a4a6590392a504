"""Failure analysis of a designed loop: stuck flaps and lost pitch sensors.

The loop is closed with positive feedback ``u = K y`` (``docs/conventions.md``,
"Feedback convention").  A bridge plant with ``k`` flapped elements has
``2 k`` inputs in pairs, ``beta_ti, beta_li`` (inputs ``2 i`` and ``2 i + 1``
of flapped element ``i``, counted from 0; with a servo the names end in
``_cmd``), and ``k`` outputs, the pitches ``alpha_1 .. alpha_k``.  The cases:

``"flap-stuck"`` (flap pair ``i`` stuck at zero)
    its two plant inputs are removed, ``P_f = P[:, keep]``, and so are the
    controller's two outputs that drove them, ``K_f = K[keep, :]``.  A pair
    *frozen at its current angle* has the same linear stability and the same
    index: the frozen angle is a constant input, an offset of the equilibrium
    that the linear loop's poles and transfer functions do not see.
``"sensor-lost"`` (pitch sensor ``i`` lost, read as zero)
    the plant's output is removed, ``P_f = P[keep, :]``, and so is the
    controller's input, ``K_f = K[:, keep]``.
``"double"`` (``double=True``)
    every unordered pair of two distinct single failures (flap + flap,
    sensor + sensor, flap + sensor): ``n (n - 1) / 2`` cases of the
    ``n = 2 k`` singles, counted by `count_cases` before anything runs and
    refused beyond `MAX_CASES`.

For each case: ``stable`` (every eigenvalue of the failed closed loop
``core.control.closed_loop(P_f, K_f).A`` in the open left half-plane, the
test of `core.control.robustness`), the robustness index ``gamma =
|| [K_f; I] (I - P_f K_f)^-1 [P_f  I] ||_inf`` of the failed loop (``None``
when it is not stable), the largest real part of its poles (1/s) and its
least damping ratio ``-Re(lam) / |lam|`` (negative for an unstable
oscillation).  No pitch sensor left: no flap command, ``gamma = ||[P_f I]||``.

Speed.  SLICOT's norm (`core.control.hinf_norm`) costs about 0.35 s per case
on the 288-state loops of the 2400 m example.  Here the plant and the
controller are diagonalised once (`core.control.loop_frequency.ModalResponse`)
and sampled once on `loop_grid` of their poles (plus ``w = 0``), with the
nominal ``P K``, ``K^H K`` and ``P P^H``; a failed loop's are these less the
stuck inputs' terms, restricted to the kept outputs.  Each case adds grid
points around its own lightly damped closed-loop poles, and its index is the
refined peak (`peak_gain`) of

    sigma_max([K_f; I] S [P_f  I]) = sqrt(lambda_max(W^H Y W)),
    S = (I - P_f K_f)^-1,  Y = I + P_f P_f^H,  W = S^H L_x,  L_x L_x^H = I + K_f^H K_f,

a Hermitian ``p_f x p_f`` problem (``M^H M`` and ``M M^H`` share their nonzero
eigenvalues, and ``M M^H = [K_f; I] S Y S^H [K_f; I]^H`` has those of
``S Y S^H X``), or its high-frequency limit (``P = D``, ``K = D_k``) when
larger (checked against AB13DD in ``tests/core/test_faults.py``); each failed
loop's eigenvalues still give its verdict.

Measured (2400 m example, 11 flaps, ``fe`` design, 60 m/s, one BLAS thread):
the nominal loop and the 22 single failures in 1.7 s of CPU, of which 0.7 s
are the eigenvalues (0.03 s per 288-state loop) and 0.15 s the two modal
decompositions; every index within 1e-10 of AB13DD's (58-66 m/s).
"""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from core.control.loop_frequency import ModalResponse, loop_grid, peak_gain
from core.control.robustness import _closed_loop_abcd, stable_spectrum
from core.control.systems import SystemLike, as_abcd
from core.errors import InputError, NumericalError, Problem
from core.jsonsafe import finite_or_none
from core.plant import Plant
from core.progress import Progress, check_cancel
from core.result import Result

#: Most failure cases one analysis computes.  ``k`` flaps have ``2k (2k - 1) / 2`` double
#: failures: 231 for 11, 703 for 19, 1035 for 23 (refused); 0.07 s each (2400 m, 288 states).
MAX_CASES = 1000

KINDS = ("flap-stuck", "sensor-lost", "double")  #: the case kinds

#: Closed-loop poles with a damping ratio below this get grid points of their
#: own: the base grid (80 points a decade, 2.9 % apart) resolves broader peaks.
_PACK_DAMPING = 0.1

#: Local maxima of the grid's gain at least this fraction of its largest value
#: are refined (`_peaks_to_refine`).
_REFINE_WITHIN = 0.9


@dataclass(frozen=True)
class FaultCase(Result):
    """One failed (or the nominal) loop.

    Attributes
    ----------
    failed : str
        ``"flap 3"``, ``"sensor 3"``, ``"flap 3 + sensor 5"`` (flapped elements
        numbered from 1, left to right) or ``"none"`` (the nominal loop).
    kind : str
        ``"flap-stuck"``, ``"sensor-lost"``, ``"double"`` or ``"nominal"``.
    stable : bool
        Every closed-loop pole has ``Re < 0`` (and the loop is well-posed).
    gamma : float or None
        Robustness index of the failed loop; ``None`` when not stable.
    max_real_per_s : float or None
        Largest real part of the closed-loop poles (1/s); ``None`` for an
        ill-posed loop (``I - D_P D_K`` singular: no state space).
    min_damping : float or None
        Least damping ratio ``-Re(lam) / |lam|`` of the closed-loop poles (a
        pole at 0 counts as 0); ``None`` for an ill-posed loop.
    inputs, outputs : tuple of int
        The plant inputs and outputs kept (0-based; not in the JSON).
    omega_peak : float or None
        Frequency of the index's peak (rad/s; ``inf`` for the high-frequency
        limit; not in the JSON).
    """

    failed: str
    kind: str
    stable: bool
    gamma: float | None
    max_real_per_s: float | None
    min_damping: float | None
    inputs: tuple[int, ...] = ()
    outputs: tuple[int, ...] = ()
    omega_peak: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """``failed, kind, stable, gamma, max_real_per_s, min_damping`` (JSON-safe)."""
        numbers = {
            key: finite_or_none(getattr(self, key))
            for key in ("gamma", "max_real_per_s", "min_damping")
        }
        return {"failed": self.failed, "kind": self.kind, "stable": self.stable, **numbers}


@dataclass(frozen=True)
class OpenLoop(Result):
    """The plant without control (``K = 0``).

    Attributes
    ----------
    stable : bool
        Every plant pole has ``Re < 0`` (the closed-loop test).
    unstable_poles : int
        Poles with ``Re > 0`` (``Plant.unstable_poles``).
    max_real_per_s : float
        Largest real part of the plant's poles (1/s).
    """

    stable: bool
    unstable_poles: int
    max_real_per_s: float

    def to_dict(self) -> dict[str, Any]:
        real = finite_or_none(self.max_real_per_s)
        return {
            "stable": self.stable,
            "unstable_poles": self.unstable_poles,
            "max_real_per_s": real,
        }


@dataclass(frozen=True)
class FaultResult(Result):
    """Every failure case of one designed loop at one wind speed.

    Attributes
    ----------
    speed : float
        Wind speed (m/s) of the plant.
    flaps : int
        Flapped elements ``k``.
    double : bool
        The cases are the double failures (otherwise the singles: ``k`` flap
        cases, then ``k`` sensor cases).
    cases : tuple of FaultCase
    worst : FaultCase or None
        The largest ``gamma``; an unstable case (the largest real part first) is
        worse than any stable one.  ``None`` only without cases.
    nominal : FaultCase
        The loop without failure.
    open_loop : OpenLoop
    timings : dict
        Seconds (wall clock): ``modal``, ``eigenvalues``, ``gamma``, ``total``.
    notes : tuple of str
    """

    speed: float
    flaps: int
    double: bool
    cases: tuple[FaultCase, ...]
    worst: FaultCase | None
    nominal: FaultCase
    open_loop: OpenLoop
    timings: dict[str, float] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    def unstable(self) -> list[str]:
        """The ``failed`` labels of the unstable cases."""
        return [case.failed for case in self.cases if not case.stable]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``speed, flaps, cases, worst, nominal, open_loop, double,
        notes, timings`` (no NaN or infinity)."""
        return {
            "speed": self.speed,
            "flaps": self.flaps,
            "cases": [case.to_dict() for case in self.cases],
            "worst": None if self.worst is None else self.worst.to_dict(),
            "nominal": self.nominal.to_dict(),
            "open_loop": self.open_loop.to_dict(),
            "double": self.double,
            "notes": list(self.notes),
            "timings": {key: round(value, 4) for key, value in self.timings.items()},
        }


def count_cases(flaps: int, double: bool = False) -> int:
    """Number of failure cases of ``flaps`` flapped elements.

    ``2 k`` single failures (a flap pair or a sensor each); with ``double``,
    the ``2k (2k - 1) / 2`` unordered pairs of distinct singles.
    """
    if isinstance(flaps, bool) or not isinstance(flaps, (int, np.integer)) or flaps < 1:
        raise InputError(Problem("flaps", f"must be an integer >= 1, got {flaps!r}"))
    singles = 2 * int(flaps)
    return singles * (singles - 1) // 2 if double else singles


def check_case_count(flaps: int, double: bool = False) -> int:
    """`count_cases`, or `InputError` naming ``double`` beyond `MAX_CASES`."""
    count = count_cases(flaps, double)
    if count > MAX_CASES:
        raise InputError(
            Problem(
                "double",
                f"{count} cases (pairs of failures) for {flaps} flaps exceed the limit of "
                f"{MAX_CASES}; use at most {_max_double_flaps()} flaps or single failures",
            )
        )
    return count


def _max_double_flaps() -> int:
    """The most flaps whose ``k (2k - 1)`` double failures fit in `MAX_CASES`."""
    return int((1 + np.sqrt(1 + 8 * MAX_CASES)) // 4)


def _case_list(k: int, double: bool) -> list[tuple[str, str, tuple[int, ...], tuple[int, ...]]]:
    """``(failed, kind, plant inputs kept, plant outputs kept)`` of every case:
    the flaps then the sensors, left to right; pairs in that order, each once."""
    singles = [("flap", i) for i in range(k)] + [("sensor", i) for i in range(k)]
    groups = itertools.combinations(singles, 2) if double else ((one,) for one in singles)
    cases = []
    for group in groups:
        flaps = {i for what, i in group if what == "flap"}
        sensors = {i for what, i in group if what == "sensor"}
        kind = "double" if len(group) == 2 else ("flap-stuck" if flaps else "sensor-lost")
        inputs = tuple(j for j in range(2 * k) if j // 2 not in flaps)
        outputs = tuple(i for i in range(k) if i not in sensors)
        label = " + ".join(f"{what} {i + 1}" for what, i in group)
        cases.append((label, kind, inputs, outputs))
    return cases


# -- one case ----------------------------------------------------------------------


def _failed_systems(
    plant: tuple[np.ndarray, ...],
    controller: tuple[np.ndarray, ...],
    inputs: Sequence[int],
    outputs: Sequence[int],
) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """``(P_f, K_f)``: the plant's kept inputs and outputs, the controller's
    matching outputs (rows) and inputs (columns)."""
    A, B, C, D = plant
    Ak, Bk, Ck, Dk = controller
    ins, outs = list(inputs), list(outputs)
    P_f = (A, B[:, ins], C[outs], D[np.ix_(outs, ins)])
    K_f = (Ak, Bk[:, outs], Ck[ins], Dk[np.ix_(ins, outs)])
    return P_f, K_f


def _spectrum(lam: NDArray[np.complex128]) -> tuple[bool, float, float]:
    """``(stable, largest real part, least damping ratio)`` of closed-loop poles."""
    if lam.size == 0:
        return True, -np.inf, 1.0
    stable = stable_spectrum(lam)  # the loop test of core.control.robustness
    size = np.abs(lam)
    damping = np.where(size > 0, -lam.real / np.where(size > 0, size, 1.0), 0.0)
    return stable, float(lam.real.max()), float(damping.min())


@dataclass(frozen=True)
class _Sampled:
    """Plant and controller responses at ``omega`` (rad/s, N) and the nominal
    products that `_gain` updates: ``P`` (N, p, m), ``K`` (N, m, p), ``PK``,
    ``KhK`` (``K^H K``), ``PPh`` (``P P^H``) (N, p, p)."""

    omega: NDArray[np.float64]
    P: NDArray[np.complex128]
    K: NDArray[np.complex128]
    PK: NDArray[np.complex128]
    KhK: NDArray[np.complex128]
    PPh: NDArray[np.complex128]


def _hermitian(M: NDArray[np.complex128]) -> NDArray[np.complex128]:
    return np.conj(np.swapaxes(M, 1, 2))


def _sample(plant: ModalResponse, controller: ModalResponse, omega: np.ndarray) -> _Sampled:
    P, K = plant(omega), controller(omega)
    return _Sampled(omega, P, K, P @ K, _hermitian(K) @ K, P @ _hermitian(P))


def _gain(
    sampled: _Sampled, dropped: Sequence[int], outputs: Sequence[int], control: bool = True
) -> NDArray[np.float64]:
    """``sigma_max([K_f; I] (I - P_f K_f)^-1 [P_f  I])`` at each frequency, shape (N,).

    ``dropped``: the plant inputs removed (stuck flaps); ``outputs``: the plant
    outputs kept.  The failed loop's ``P_f K_f``, ``K_f^H K_f`` and
    ``P_f P_f^H`` are the nominal ones less the dropped inputs' terms,
    restricted to the kept outputs.  With ``X = I + K_f^H K_f = L_x L_x^H``,
    ``Y = I + P_f P_f^H`` and ``W = S^H L_x`` the gain squared is the largest
    eigenvalue of the Hermitian ``T T^H = W^H Y W`` (module docstring).
    Without ``control`` (``K = 0``) it is ``sigma_max([P_f  I])``.
    """
    PK, KhK, PPh = sampled.PK, sampled.KhK, sampled.PPh
    if dropped:
        Pd = sampled.P[:, :, list(dropped)]
        Kd = sampled.K[:, list(dropped), :]
        PK = PK - Pd @ Kd
        KhK = KhK - _hermitian(Kd) @ Kd
        PPh = PPh - Pd @ _hermitian(Pd)
    kept = list(outputs)
    if len(kept) < PK.shape[1]:
        PK, KhK, PPh = (M[:, kept][:, :, kept] for M in (PK, KhK, PPh))
    p = PK.shape[1]
    eye = np.eye(p)
    if not control:
        return np.sqrt(np.linalg.eigvalsh(eye + PPh)[:, -1])
    Lx = np.linalg.cholesky(eye + KhK)
    W = np.linalg.solve(_hermitian(eye - PK), Lx)
    top = np.linalg.eigvalsh(_hermitian(W) @ ((eye + PPh) @ W))[:, -1]
    return np.sqrt(np.maximum(top, 0.0))


class _Responses:
    """The samples on the base grid (`loop_grid` of the plant's and the
    controller's poles), and at any other frequency by their modal forms."""

    def __init__(self, plant: tuple[np.ndarray, ...], controller: tuple[np.ndarray, ...]):
        self.plant = ModalResponse(*plant)
        self.controller = ModalResponse(*controller)
        self.known = np.concatenate([self.plant.poles, self.controller.poles])
        grid = loop_grid(self.known)
        if np.all(np.abs(self.known) > 0):
            # the gain's supremum may be its static value (w = 0 itself)
            grid = np.concatenate([[0.0], grid])
        self.base = self.sample(grid)
        # the high-frequency limit P(i inf) = D, K(i inf) = Dk: a supremum that
        # no finite grid point reaches
        D, Dk = plant[3].astype(complex)[None], controller[3].astype(complex)[None]
        self.infinity = _Sampled(
            np.array([np.inf]), D, Dk, D @ Dk, _hermitian(Dk) @ Dk, D @ _hermitian(D)
        )

    def sample(self, omega: np.ndarray) -> _Sampled:
        return _sample(self.plant, self.controller, np.asarray(omega, dtype=float))

    def extra_points(self, poles: NDArray[np.complex128]) -> NDArray[np.float64]:
        """Frequencies (rad/s) packed around ``poles``' lightly damped resonances
        that the base grid does not already pack (not in the base grid)."""
        upper = poles[poles.imag > 0]
        light = upper[-upper.real < _PACK_DAMPING * np.abs(upper)]
        if light.size and self.known.size:
            half = np.maximum(np.abs(light.real), 1e-9 * np.abs(light))
            near = np.min(np.abs(light[:, None] - self.known[None, :]), axis=1)
            light = light[near > 0.25 * half]
        if light.size == 0:
            return np.zeros(0)
        grid = self.base.omega
        # per_decade=1: the packed points (and a handful of decade points) only
        extra = loop_grid(light, per_decade=1, low=grid[grid > 0][0], high=grid[-1])
        return extra[~np.isin(extra, grid)]


def _case_gamma(
    responses: _Responses,
    poles: NDArray[np.complex128],
    inputs: Sequence[int],
    outputs: Sequence[int],
) -> tuple[float, float]:
    """``(gamma, omega of the peak)`` of a stable failed loop with closed-loop
    ``poles``, keeping the plant's ``inputs`` and ``outputs``."""
    p, m = responses.base.P.shape[1:]
    dropped = [j for j in range(m) if j not in set(inputs)]
    # no pitch sensor left: no flap command, the open loop's index ||[P_f I]|| (K = 0)
    control, outputs = bool(outputs), outputs or range(p)
    grid, gains = responses.base.omega, _gain(responses.base, dropped, outputs, control)
    extra = responses.extra_points(poles)
    if extra.size:
        grid = np.concatenate([grid, extra])
        gains = np.concatenate([gains, _gain(responses.sample(extra), dropped, outputs, control)])
        order = np.argsort(grid)
        grid, gains = grid[order], gains[order]

    def transfer(omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        if omega.shape == grid.shape and np.array_equal(omega, grid):
            value = gains  # computed above, without the merge of the samples
        else:
            value = _gain(responses.sample(omega), dropped, outputs, control)
        # a 1 x 1 "transfer" whose largest singular value is the gain
        return value.reshape(-1, 1, 1).astype(complex)

    peak, omega = peak_gain(transfer, grid, keep=_peaks_to_refine(gains))
    limit = float(_gain(responses.infinity, dropped, outputs, control)[0])
    return (limit, np.inf) if limit > peak else (peak, omega)


def _peaks_to_refine(gains: NDArray[np.float64]) -> int:
    """The grid's local maxima within `_REFINE_WITHIN` of its largest value.

    The grid resolves every resonance to within a few per cent of its peak
    (`loop_grid` packs points at a quarter of each lightly damped pole's
    half-width, and the other peaks are wider than the 2.9 % grid spacing), so a
    local maximum further below the largest cannot overtake it when refined.
    A plateau counts once; at most 8 (`peak_gain`'s default).
    """
    inner = (gains[1:-1] > gains[:-2]) & (gains[1:-1] >= gains[2:])
    count = int(np.sum(inner & (gains[1:-1] >= _REFINE_WITHIN * gains.max())))
    return min(max(1, count), 8)


def _analyse(
    plant: tuple[np.ndarray, ...],
    controller: tuple[np.ndarray, ...],
    responses: _Responses,
    failed: str,
    kind: str,
    inputs: tuple[int, ...],
    outputs: tuple[int, ...],
    clock: dict[str, float],
) -> FaultCase:
    start = time.perf_counter()
    if not outputs:  # no measurement: the controller runs free, a triangular loop
        lam = np.concatenate([responses.plant.poles, responses.controller.poles])
    else:
        try:
            Acl = _closed_loop_abcd(*_failed_systems(plant, controller, inputs, outputs))[0]
        except NumericalError:  # ill-posed: no state space, counted as unstable
            return FaultCase(failed, kind, False, None, None, None, inputs, outputs)
        lam = np.linalg.eigvals(Acl)
    stable, max_real, min_damping = _spectrum(lam)
    middle = time.perf_counter()
    gamma, omega = _case_gamma(responses, lam, inputs, outputs) if stable else (None, None)
    clock["eigenvalues"] += middle - start
    clock["gamma"] += time.perf_counter() - middle
    return FaultCase(failed, kind, stable, gamma, max_real, min_damping, inputs, outputs, omega)


def _severity(case: FaultCase) -> tuple[int, float]:
    """Sort key, smallest = worst: ill-posed, then unstable by largest real part,
    then stable by largest gamma."""
    if case.max_real_per_s is None:
        return (0, 0.0)
    if not case.stable:
        return (1, -case.max_real_per_s)
    return (2, -(case.gamma if case.gamma is not None else np.inf))


# -- the analysis ------------------------------------------------------------------


def fault_cases(
    plant: Plant,
    controller: SystemLike,
    *,
    double: bool = False,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> FaultResult:
    """Stability and robustness index of every single (or double) failure.

    Parameters
    ----------
    plant : Plant
        The bridge plant the loop is closed around: ``2 k`` inputs (flap
        pairs ``beta_ti, beta_li``, or their servo commands), ``k`` outputs
        (``alpha_1 .. alpha_k``).
    controller : control.StateSpace or (Ak, Bk, Ck, Dk)
        The designed controller, ``k`` inputs, ``2 k`` outputs, positive
        feedback ``u = K y`` (e.g. ``DesignedController.active``).
    double : bool
        All pairs of two distinct single failures instead of the singles
        (`count_cases`; refused beyond `MAX_CASES`).
    progress : callable, optional
        ``progress(done, total, text)`` after the nominal loop and after each
        case (``total`` = cases + 1).
    cancel : threading.Event, optional
        Checked before the nominal loop and between cases (`Cancelled`).

    Returns
    -------
    FaultResult

    Raises
    ------
    InputError
        ``double`` with more than `MAX_CASES` cases (the message gives the
        count), a plant without ``2 k`` inputs for its ``k`` outputs
        (``plant``), a controller that does not fit it (``controller``).
    """
    started = time.perf_counter()
    P, K = as_abcd((plant.A, plant.B, plant.C, plant.D)), as_abcd(controller)
    (p, m), (mk, pk) = P[3].shape, K[3].shape
    if p < 1 or m != 2 * p:
        got = f"got {m} inputs and {p} outputs"
        raise InputError(Problem("plant", f"must have 2 inputs (a flap pair) per output, {got}"))
    total = check_case_count(p, bool(double)) + 1  # before any work
    if (mk, pk) != (m, p):
        got = f"got {pk} inputs and {mk} outputs"
        raise InputError(Problem("controller", f"must have {p} inputs and {m} outputs, {got}"))
    k = p
    check_cancel(cancel)
    responses = _Responses(P, K)
    clock = {"modal": time.perf_counter() - started, "eigenvalues": 0.0, "gamma": 0.0}
    open_poles = responses.plant.poles
    open_loop = OpenLoop(
        stable=_spectrum(open_poles)[0],
        unstable_poles=int(np.sum(open_poles.real > 0.0)),
        max_real_per_s=float(open_poles.real.max(initial=-np.inf)),
    )
    everything = (tuple(range(2 * k)), tuple(range(k)))
    nominal = _analyse(P, K, responses, "none", "nominal", *everything, clock)
    if progress is not None:
        progress(1, total, "nominal loop")
    cases = []
    for failed, kind, inputs, outputs in _case_list(k, bool(double)):
        check_cancel(cancel)
        cases.append(_analyse(P, K, responses, failed, kind, inputs, outputs, clock))
        if progress is not None:
            progress(len(cases) + 1, total, failed)
    worst = min(cases, key=_severity) if cases else None
    notes = _notes(nominal, cases, open_loop)
    clock["total"] = time.perf_counter() - started
    return FaultResult(
        speed=float(plant.speed),
        flaps=k,
        double=bool(double),
        cases=tuple(cases),
        worst=worst,
        nominal=nominal,
        open_loop=open_loop,
        timings=clock,
        notes=tuple(notes),
    )


def _notes(nominal: FaultCase, cases: Sequence[FaultCase], open_loop: OpenLoop) -> list[str]:
    notes = [
        "flap-stuck: the pair held at zero; a pair frozen at its current angle has the "
        "same linear stability and index (a constant offset)"
    ]
    if not nominal.stable:
        notes.append("the nominal loop is not stable: the controller does not stabilise it")
    unstable = [case.failed for case in cases if not case.stable]
    if unstable:
        named = ", ".join(unstable[:12]) + (", ..." if len(unstable) > 12 else "")
        notes.append(f"{len(unstable)} of {len(cases)} cases unstable: {named}")
    if open_loop.stable:
        notes.append("the plant is stable without control at this speed")
    if any(case.max_real_per_s is None for case in cases):
        notes.append("ill-posed loops (I - D_P D_K singular) count as unstable")
    if any(case.stable and not case.outputs for case in cases):
        notes.append("no pitch sensor left: the flaps get no command, gamma is ||[P I]||_inf")
    return notes


__all__ = [
    "KINDS",
    "MAX_CASES",
    "FaultCase",
    "FaultResult",
    "OpenLoop",
    "check_case_count",
    "count_cases",
    "fault_cases",
]
