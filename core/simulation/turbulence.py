"""The bridge plant under turbulent wind: gust forces, their input matrix and the exact march.

With ``simulation.turbulence`` the open and closed loops of `core.simulation.response`
start from rest and are driven by the turbulent wind of the ``wind`` block
(`core.wind.wind_loads`, spectral representation) at four points per deck element:

* **Forces.**  The quasi-steady gust loads per unit length (`core.aero.gust_load_matrix`,
  width ``B = 2 b``) reach the plant's modal coordinates through the consistent
  nodal-load map (`core.aero.bridge_load_map`): ``F(t) = G_u u_load(t) + G_w w_load(t)``
  (N, generalised), with the admittance-filtered load fields of the wind field
  (`force_history`).  These are the loads of the frequency-domain engine
  (`core.buffeting.loads.load_spectra`), sample by sample.
* **Input matrix.**  ``F`` enters ``M eta'' + ... = F`` (``M`` structure plus added
  mass).  In the proper form the states are ``r = eta - G beta``,
  ``p = eta' - G beta' - E1 beta`` and the lag states ``w``; the shifts involve
  only ``beta``, so ``p' = eta'' - ...`` takes ``M^-1 F`` and ``r'``, ``w'`` take
  nothing: ``B_F = [0; M^-1; 0]`` (`force_input`).  With the servo
  (`core.plant.equations.actuated_form`) the states are ``[eta, eta', z, beta, beta']``
  and ``F`` enters the ``eta'`` rows the same way.  In the closed loop (plant states
  first, `core.control.closed_loop`) the controller rows get zeros: the force
  does not reach the measured pitch directly.
* **Discretisation.**  ``F`` is taken piecewise linear between the samples
  (first-order hold, FOH) and the march is exact for it: one matrix exponential
  of the augmented matrix ``[[A dt, B dt, 0], [0, 0, I], [0, 0, 0]]`` gives
  ``x_{k+1} = Ad x_k + B0 F_k + B1 F_{k+1}`` (`foh_discretise`; Franklin, Powell
  & Workman, *Digital Control of Dynamic Systems*, 3rd ed., section 6.3.2).
  FOH rather than zero-order hold because the synthesised wind is a band-limited
  (smooth) signal known at every sample, not a staircase: linear interpolation
  has no delay and an amplitude error ``1 - sinc^2(f dt)`` (3 % at 2 Hz, 0.05 s),
  whereas the hold delays the force by ``dt / 2`` (a phase lag of 0.31 rad at
  2 Hz, 0.05 s) and is only first-order accurate.
* **March.**  A Python loop of 72 000 matrix-vector products of the 288-state
  closed loop costs seconds; `forced_march` instead marches in blocks of
  `BLOCK` steps: the block-start states by ``s_{b+1} = Ad^L s_b + W f_b``
  (``W`` the stacked ``Ad^i B0``, ``Ad^i B1``; ``f_b`` the block's forces), and
  the outputs inside every block at once, ``y = [R Ad^i] s_b + T f_b`` with the
  block-Toeplitz ``T`` of the Markov parameters ``R Ad^i B0``, ``R Ad^i B1``.
  Everything but the short block recursion is a matrix-matrix product, and the
  recursion is exact (no error beyond round-off).
* **Statistics.**  RMS of each history after the start-up transient: the loop
  starts at rest while the wind is already stationary, so the first
  ``min(3 / decay, duration / 2)`` seconds (``decay`` the smallest
  ``|Re lambda|`` of the loop's poles: the transient's amplitude has fallen to
  5 %) are left out (`rms_window`).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from core.aero import bridge_load_map, gust_load_matrix, subdivided
from core.errors import InputError, NumericalError, Problem
from core.progress import check_cancel
from core.session import Session
from core.structure import deck_line
from core.wind import WindLoads, wind_loads

#: Output steps per block of `forced_march` (measured optimum 16-32 for the
#: 288-state closed loop of the 2400 m bridge: smaller blocks lengthen the
#: sequential recursion, larger ones the Toeplitz product).
BLOCK = 24

#: Points of the wind field per deck element (`core.aero.subdivided`).  The
#: loads' spectra against the continuous coherence integral of the frequency
#: domain (torsional loads of long-span-2400, 40 m/s, c = 6.5): at
#: c f h / U = 1.05, 2.1, 3.2 the nodes alone are +9 %, +34 %, +72 %; four
#: points per element +0.6 %, +2.3 %, +5 %.  The field's cost grows with the
#: points (linearly: one factor per frequency is O(points)).
LOAD_POINTS = 4

# The field generator's argument names -> the session keys a user sets.
_SETTING = {"duration": "simulation.duration", "dt": "simulation.time_step"}


@dataclass(frozen=True, eq=False)
class GustForces:
    """The wind along the deck and the generalised forces it makes.

    Attributes
    ----------
    field : WindLoads
        The realisation at `LOAD_POINTS` points per deck element (followed by
        mid-main-span when no point is there), reduced to its loads on the
        modes and the gust at mid-span (`core.wind.wind_loads`).
    forces : ndarray, shape (nt, n)
        ``F(t_j) = G_u u_load(t_j) + G_w w_load(t_j)`` on the plant's modal coordinates (N).
    wind_w_mid : ndarray, shape (nt,)
        Physical vertical gust at mid-main-span (m/s, positive up), synthesised
        at that point with its exact coherence with the nodes.
    wind_u_mid : ndarray, shape (nt,)
        The along-wind gust there (m/s): what an anemometer at mid-span adds to
        the mean wind (the storm's mean-wind estimate reads it).
    """

    field: WindLoads
    forces: NDArray[np.float64]
    wind_w_mid: NDArray[np.float64]
    wind_u_mid: NDArray[np.float64] | None = None


def force_history(
    session: Session,
    basis,
    speed: float,
    duration: float,
    dt: float,
    mid: float,
    cancel: threading.Event | None = None,
) -> GustForces:
    """The turbulent wind at the nodes of ``basis`` and its generalised forces.

    Parameters
    ----------
    session
        Its ``wind`` block, ``aero.coefficients``, ``aero.rho``,
        ``bridge.girder.half_chord``, ``simulation.seed`` and the upper limit of
        ``buffeting.band_hz`` (the highest frequency synthesised, so that the
        record and the frequency-domain analysis cover the same band; capped at
        the Nyquist frequency ``1 / (2 dt)``).
    basis
        The plant's modal basis (``meta["basis"]`` of `core.plant.plant_equations`).
    speed
        Mean wind speed (m/s).
    duration, dt
        Record length and step (s).
    mid
        Where ``wind_w_mid`` is read (m from the left end).

    Raises
    ------
    InputError
        A record too large for the field generator (keyed ``simulation.duration``).
    """
    wind = session.wind
    width = 2.0 * deck_line(session).half_chord
    # the field at LOAD_POINTS points per element: the loads then carry the
    # spanwise coherence within each element, as the frequency domain's
    # continuous integral does (nodes alone overstate it once c f h / U ~ 1)
    load_map = subdivided(bridge_load_map(basis), LOAD_POINTS)
    loads = gust_load_matrix(
        session.aero.coefficients, rho=session.aero.rho, speed=speed, width=width
    )
    G_u, G_w = load_map.gust_maps(loads)
    f_max = min(float(session.buffeting.band_hz[1]), 0.5 / dt)
    # The gust at mid-span is synthesised at that point itself (an extra point of the
    # field when no node is there): interpolating two partially coherent nodal
    # signals would lose variance at the frequencies where they decorrelate.
    nodes = load_map.x
    at = np.flatnonzero(np.abs(nodes - mid) <= 1e-9 * max(1.0, abs(mid)))
    points = nodes if at.size else np.append(nodes, mid)
    mid_index = int(at[0]) if at.size else len(nodes)
    maps = {
        "u": np.hstack([G_u, np.zeros((G_u.shape[0], len(points) - len(nodes)))]),
        "w": np.hstack([G_w, np.zeros((G_w.shape[0], len(points) - len(nodes)))]),
    }
    try:
        field = wind_loads(
            points,
            maps,
            [mid_index],
            U=speed,
            sigma_u=wind.intensity_u * speed,
            sigma_w=wind.intensity_w * speed,
            length_u=wind.length_u,
            length_w=wind.length_w,
            spectrum_kind=wind.spectrum,
            decay_u=wind.coherence_u,
            decay_w=wind.coherence_w,
            admittance_kind=wind.admittance,
            B=width,
            duration=duration,
            dt=dt,
            seed=int(session.simulation.seed),
            f_max=f_max,
            cancel=cancel,
        )
    except InputError as exc:
        # the generator names its own arguments; the user sets simulation.*
        problems = [Problem(_SETTING.get(p.path, p.path), p.message) for p in exc.problems]
        raise InputError(problems) from exc
    forces = np.asarray(field.forces)
    wind_w_mid = np.array(field.w[:, 0])
    return GustForces(
        field=field,
        forces=forces,
        wind_w_mid=np.asarray(wind_w_mid),
        wind_u_mid=np.array(field.u[:, 0]),
    )


def force_input(M: NDArray[np.float64], order: int) -> NDArray[np.float64]:
    """``B_F = [0; M^-1; 0]``, shape (order, n): where a generalised force enters.

    ``M`` (n, n) is the plant's mass matrix (structure plus added mass,
    `core.plant.PlantEquations.M`); rows ``n:2n`` are the velocity-like states
    (``p`` of the proper form, ``eta'`` of the actuated form), see the module
    docstring.  ``order`` is the plant's state count.
    """
    n = M.shape[0]
    B = np.zeros((order, n))
    B[n : 2 * n] = np.linalg.inv(M)
    return B


def foh_discretise(
    A: NDArray[np.float64], B: NDArray[np.float64], dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Exact first-order-hold discretisation ``(Ad, B0, B1)`` of ``x' = A x + B F``.

    With ``F`` linear between samples, ``x_{k+1} = Ad x_k + B0 F_k + B1 F_{k+1}``
    exactly: ``expm([[A dt, B dt, 0], [0, 0, I], [0, 0, 0]]) = [[Ad, G1, G2], ...]``
    and ``B0 = G1 - G2``, ``B1 = G2``.
    """
    N, m = B.shape
    aug = np.zeros((N + 2 * m, N + 2 * m))
    aug[:N, :N] = A * dt
    aug[:N, N : N + m] = B * dt
    aug[N : N + m, N + m :] = np.eye(m)
    E = sla.expm(aug)
    Ad, G1, G2 = E[:N, :N], E[:N, N : N + m], E[:N, N + m :]
    return Ad, G1 - G2, G2


def forced_march(
    Ad: NDArray[np.float64],
    B0: NDArray[np.float64],
    B1: NDArray[np.float64],
    forces: NDArray[np.float64],
    rows: NDArray[np.float64],
    x0: NDArray[np.float64] | None = None,
    *,
    block: int = BLOCK,
    what: str = "response",
    cancel: threading.Event | None = None,
) -> NDArray[np.float64]:
    """``rows @ x_j`` for ``x_{j+1} = Ad x_j + B0 F_j + B1 F_{j+1}``, shape (nt, r).

    Parameters
    ----------
    Ad, B0, B1
        The discrete system (`foh_discretise`), (N, N), (N, m), (N, m).
    forces : ndarray, shape (nt, m)
        ``F_j`` at every sample.
    rows : ndarray, shape (r, N)
        Output rows.
    x0 : ndarray, shape (N,), optional
        Initial state (default rest).
    block
        Steps per block (the method is in the module docstring).
    cancel
        Checked every 64 blocks of the recursion.

    Raises
    ------
    NumericalError
        The response leaves floating point (an unstable loop over a long record).
    """
    nt, m = forces.shape
    N, r, L = Ad.shape[0], rows.shape[0], max(1, min(block, nt))
    nb = -(-nt // L)
    # R Ad^i (i < L) and Ad^i [B0 B1] (i < L)
    P = np.empty((L, r, N))
    P[0] = rows
    X = np.empty((L, N, 2 * m))
    X[0] = np.hstack([B0, B1])
    for i in range(1, L):
        P[i] = P[i - 1] @ Ad
        X[i] = Ad @ X[i - 1]
    AdL = np.linalg.matrix_power(Ad, L)
    # block-start recursion s_{b+1} = Ad^L s_b + W f_b, f_b = F[bL : bL + L + 1]:
    # the coefficient of F_{bL+k} is Ad^{L-1-k} B0 (k < L) + Ad^{L-k} B1 (k >= 1)
    W = np.zeros((N, L + 1, m))
    for k in range(L + 1):
        if k < L:
            W[:, k] += X[L - 1 - k][:, :m]
        if k >= 1:
            W[:, k] += X[L - k][:, m:]
    # outputs inside a block: y_{bL+i} = R Ad^i s_b + sum_k T[i, k] F_{bL+k}, with
    # T[i, k] = R Ad^{i-1-k} B0 (k <= i-1) + R Ad^{i-k} B1 (1 <= k <= i)
    H = np.einsum("irn,nm->irm", P, np.hstack([B0, B1]))  # (L, r, 2m): R Ad^i [B0 B1]
    T = np.zeros((L, r, L, m))
    for i in range(L):
        for k in range(i):
            T[i, :, k] += H[i - 1 - k, :, :m]
        for k in range(1, i + 1):
            T[i, :, k] += H[i - k, :, m:]
    padded = np.zeros((nb * L + 1, m))
    padded[:nt] = forces
    index = L * np.arange(nb)[:, None] + np.arange(L + 1)[None, :]
    f = padded[index].reshape(nb, (L + 1) * m)  # (nb, (L+1) m)
    drive = f @ W.reshape(N, (L + 1) * m).T  # (nb, N)
    S = np.empty((nb, N))
    s = np.zeros(N) if x0 is None else np.asarray(x0, dtype=float)
    for b in range(nb):
        if b % 64 == 0:
            check_cancel(cancel)
        S[b] = s
        s = AdL @ s + drive[b]
    out = S @ P.reshape(L * r, N).T + f[:, : L * m] @ T.reshape(L * r, L * m).T
    return require_finite(out.reshape(nb * L, r)[:nt], what)


def require_finite(
    out: NDArray[np.float64], what: str, dt: float | None = None
) -> NDArray[np.float64]:
    """``out`` (steps, signals) of a march, or `NumericalError` at its first non-finite step
    (named by its time when the step ``dt`` (s) is given)."""
    bad = ~np.all(np.isfinite(out), axis=1)
    if np.any(bad):
        at = int(np.argmax(bad))
        where = f"t = {at * dt:.1f} s" if dt is not None else f"step {at}"
        raise NumericalError(
            f"the {what} grows beyond floating point at {where}; shorten simulation.duration"
        )
    return out


def rms_window(poles: NDArray[np.complex128], duration: float) -> float:
    """Start (s) of the statistics window: ``min(3 / min |Re lambda|, duration / 2)``.

    ``poles`` are the loop's eigenvalues (1/s).
    """
    decay = float(np.min(np.abs(np.asarray(poles).real)))
    return duration / 2 if decay <= 0 else min(3.0 / decay, duration / 2)


def rms_statistics(
    time_: NDArray[np.float64], start: float, histories: dict[str, NDArray[np.float64]]
) -> dict[str, float]:
    """RMS (about zero) of each history over ``time >= start``, keyed ``rms_<name>``."""
    keep = time_ >= start - 1e-9
    out = {"window_start_s": float(start)}
    for name, values in histories.items():
        out[f"rms_{name}"] = float(math.sqrt(np.mean(np.square(values[keep]))))
    return out


__all__ = [
    "BLOCK",
    "GustForces",
    "foh_discretise",
    "force_history",
    "force_input",
    "forced_march",
    "require_finite",
    "rms_statistics",
    "rms_window",
]
