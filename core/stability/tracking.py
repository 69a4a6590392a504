"""Wind-speed sweeps: eigenvalues, tracked branches, flutter and divergence.

At each speed the eigenvalues of ``A(U)`` are computed (a small dense
problem: the section, or the bridge in its lowest modes).  Critical speeds do
not depend on tracking: the number of unstable complex pairs (flutter) and of
unstable real eigenvalues (divergence) is counted at each speed, and every
increase is bracketed and bisected to `tol`.  Branches for the plots are
tracked from the zero-wind structural modes by eigenvector (MAC) and
eigenvalue continuity, with an optimal assignment at each step; the
aerodynamic lag eigenvalues (real, near ``-U/b`` times the lag poles) are kept
apart.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from core.progress import Progress, check_cancel

#: An eigenvalue with |Im| below this (rad/s) counts as real.
REAL_TOL = 1e-6

#: Growth rate (1/s) above which an eigenvalue counts as unstable: far below any
#: physical instability, far above the round-off of the zero-wind lag eigenvalues.
GROWTH_TOL = 1e-8


@dataclass
class Spectrum:
    """Eigenvalues and the structural part of the eigenvectors at one speed."""

    speed: float
    values: np.ndarray  # (N,)
    vectors: np.ndarray  # (n_coordinates, N): the eta part, unit norm

    def unstable(self) -> tuple[int, int]:
        """``(complex pairs, real eigenvalues)`` with a positive real part."""
        right = self.values.real > GROWTH_TOL
        complex_ = np.abs(self.values.imag) > REAL_TOL
        return int(np.sum(right & complex_ & (self.values.imag > 0))), int(
            np.sum(right & ~complex_)
        )


def spectrum(A: np.ndarray, n_coordinates: int, speed: float) -> Spectrum:
    values, vectors = np.linalg.eig(A)
    eta = vectors[:n_coordinates]
    norms = np.linalg.norm(eta, axis=0)
    return Spectrum(speed, values, eta / np.where(norms > 0, norms, 1.0))


@dataclass
class Branch:
    """One structural eigenvalue followed along the speeds."""

    label: str
    speeds: list[float] = field(default_factory=list)
    values: list[complex] = field(default_factory=list)
    vectors: list[np.ndarray] = field(default_factory=list, repr=False)

    def frequency_hz(self) -> list[float]:
        return [abs(v.imag) / (2 * np.pi) for v in self.values]

    def damping_ratio(self) -> list[float]:
        return [float(-v.real / abs(v)) if abs(v) > 0 else 0.0 for v in self.values]

    def predict(self) -> complex:
        if len(self.values) >= 2:
            return 2 * self.values[-1] - self.values[-2]
        return self.values[-1]


def start_branches(spec: Spectrum, labels: list[str], omega: np.ndarray) -> list[Branch]:
    """Branches from the zero-wind (or first) spectrum: one per structural mode."""
    branches = []
    used: set[int] = set()
    for label, w in zip(labels, omega, strict=True):
        cost = np.abs(spec.values - 1j * w) + 1e9 * (spec.values.imag < -REAL_TOL)
        for j in used:
            cost[j] = np.inf
        j = int(np.argmin(cost))
        used.add(j)
        branch = Branch(label)
        branch.speeds.append(spec.speed)
        branch.values.append(complex(spec.values[j]))
        branch.vectors.append(spec.vectors[:, j])
        branches.append(branch)
    return branches


def assignment(branches: list[Branch], spec: Spectrum) -> tuple[np.ndarray, np.ndarray, float]:
    """Optimal branch-to-eigenvalue assignment and its worst single cost."""
    upper = np.flatnonzero(spec.values.imag >= -REAL_TOL)
    cand_values = spec.values[upper]
    cand_vectors = spec.vectors[:, upper]
    cost = np.empty((len(branches), len(upper)))
    for i, branch in enumerate(branches):
        prev = branch.vectors[-1]
        mac = np.abs(prev.conj() @ cand_vectors) ** 2
        predicted = branch.predict()
        scale = abs(branch.values[-1]) + 0.05
        cost[i] = (1 - mac) + np.abs(cand_values - predicted) / scale
    rows, cols = linear_sum_assignment(cost)
    return upper[cols], rows, float(cost[rows, cols].max())


#: Worst acceptable assignment cost; above it the speed step is subdivided.
AMBIGUOUS = 0.25


def track(
    branches: list[Branch],
    spec: Spectrum,
    at: Callable[[float], Spectrum] | None = None,
    depth: int = 0,
) -> None:
    """Extend every branch to the next spectrum.

    Where the best assignment is still ambiguous (an eigenvector changed more
    than `AMBIGUOUS` allows, as when two branches pass close), intermediate
    speeds are solved first, down to a twentieth of the step.
    """
    chosen, rows, worst = assignment(branches, spec)
    previous = branches[0].speeds[-1]
    if at is not None and worst > AMBIGUOUS and depth < 4:
        middle = at(0.5 * (previous + spec.speed))
        track(branches, middle, at, depth + 1)
        for branch in branches:  # the intermediate point guides, it is not kept
            branch.speeds.pop()
            branch.values.pop()
            vector = branch.vectors.pop()
            branch.vectors[-1] = vector
        chosen, rows, worst = assignment(branches, spec)
    for i, j in zip(rows, chosen, strict=True):
        branch = branches[i]
        branch.speeds.append(spec.speed)
        branch.values.append(complex(spec.values[j]))
        branch.vectors.append(spec.vectors[:, j])


@dataclass(frozen=True)
class Crossing:
    """An eigenvalue crossing into the right half plane."""

    kind: str  # "flutter" | "divergence"
    speed: float
    eigenvalue: complex
    vector: np.ndarray  # eta part at the crossing

    @property
    def frequency_hz(self) -> float:
        return abs(self.eigenvalue.imag) / (2 * np.pi)


def refine(
    state: Callable[[float], np.ndarray],
    n_coordinates: int,
    low: Spectrum,
    high: Spectrum,
    kind: str,
    tol: float,
    cancel: threading.Event | None = None,
) -> Crossing:
    """Bisect between two speeds until the unstable count of `kind` changes within `tol`."""
    slot = 0 if kind == "flutter" else 1
    target = high.unstable()[slot]
    while high.speed - low.speed > tol:
        check_cancel(cancel)  # each bisection step is one eigen-solve
        mid = 0.5 * (low.speed + high.speed)
        spec = spectrum(state(mid), n_coordinates, mid)
        if spec.unstable()[slot] >= target:
            high = spec
        else:
            low = spec
    values = high.values
    if kind == "flutter":
        mask = (np.abs(values.imag) > REAL_TOL) & (values.imag > 0)
    else:
        mask = np.abs(values.imag) <= REAL_TOL
    candidates = np.flatnonzero(mask & (values.real > GROWTH_TOL))
    j = int(candidates[np.argmin(values.real[candidates])])
    crossing = complex(values[j])
    # final step: interpolate the real part linearly inside the bracket
    before = low.values[np.argmin(np.abs(low.values - crossing))]
    speed = high.speed
    if before.real < 0 < crossing.real:
        share = -before.real / (crossing.real - before.real)
        speed = low.speed + share * (high.speed - low.speed)
    return Crossing(kind, speed, crossing, high.vectors[:, j])


def sweep(
    state: Callable[[float], np.ndarray],
    n_coordinates: int,
    speeds: list[float],
    labels: list[str],
    omega: np.ndarray,
    *,
    tol: float = 0.01,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> tuple[list[Spectrum], list[Branch], list[Crossing]]:
    """Eigenvalues along `speeds`, tracked branches and refined crossings.

    Parameters
    ----------
    state
        ``state(U)`` returns the state matrix at speed ``U`` (m/s).
    n_coordinates
        Number of generalised coordinates (the leading states).
    labels, omega
        Labels and circular frequencies (rad/s) of the structural modes the
        branches start from.
    """
    spectra: list[Spectrum] = []
    branches: list[Branch] = []
    crossings: list[Crossing] = []
    total = len(speeds)
    for i, U in enumerate(speeds):
        check_cancel(cancel, "stability sweep cancelled")
        spec = spectrum(state(U), n_coordinates, U)
        if not branches:
            branches = start_branches(spec, labels, omega)
        else:
            track(branches, spec, lambda u: spectrum(state(u), n_coordinates, u))
            previous = spectra[-1]
            for slot, kind in enumerate(("flutter", "divergence")):
                if spec.unstable()[slot] > previous.unstable()[slot]:
                    crossing = refine(state, n_coordinates, previous, spec, kind, tol, cancel)
                    crossings.append(crossing)
        spectra.append(spec)
        if progress is not None:
            progress(i + 1, total, f"U = {U:g} m/s")
    crossings.sort(key=lambda c: c.speed)
    return spectra, branches, crossings


def nearest_branch(branches: list[Branch], crossing: Crossing) -> str:
    """Label of the tracked branch that carries the crossing eigenvalue.

    Each branch is compared at its sample nearest the crossing speed by
    eigenvalue distance (relative) and eigenvector match (1 - MAC).
    """
    best, label = np.inf, ""
    for branch in branches:
        k = int(np.argmin(np.abs(np.array(branch.speeds) - crossing.speed)))
        value = branch.values[k]
        mac = abs(branch.vectors[k].conj() @ crossing.vector) ** 2
        distance = abs(value - crossing.eigenvalue) / (abs(crossing.eigenvalue) + 0.05)
        cost = distance + (1 - mac)
        if cost < best:
            best, label = cost, branch.label
    return label


def dominant_mode(
    crossing: Crossing, labels: list[str], omega: np.ndarray, among: str = ""
) -> str:
    """The zero-wind mode holding most of the crossing mode's strain energy.

    The strain energy of coordinate ``i`` is ``k_i |eta_i|^2`` (pass
    ``omega = sqrt(k)``); `among` restricts the choice to labels containing
    it (divergence is torsional: the lift it causes also bends the deck, but
    the instability is the loss of torsional stiffness).
    """
    energy = (np.asarray(omega) * np.abs(crossing.vector)) ** 2
    allowed = np.array([among in label for label in labels])
    if allowed.any():
        energy = np.where(allowed, energy, -1.0)
    return labels[int(np.argmax(energy))]
