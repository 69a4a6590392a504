"""One robust Glover-McFarlane design at 144 states: where the time goes, what is free (issue 18).

Run: ``python benchmarks/design_profile.py [--counts 5,11,19] [--speeds 52:72:2]
[--repeats 5] [--factor 1.1]`` (about 3 minutes; one BLAS thread).

The 2400 m example's ``"fe"`` design (``ncfsyn`` on the bridge plant, then the
achieved index of its central controller), timed as medians of ``--repeats``
calls with one BLAS thread.  Written by a helper to find what was free to
take; the two exact wins it found (the balanced SB02MD and the n-state
index) are in ``core`` since, and "before" is the code before them, kept
here.  Printed:

1. the split of one design (11 flaps, 62 m/s) into the two Riccati solves
   (SB02MD, rejected by the residual check, then the scipy fallback), the
   checks, ``gamma_min``, the controller, the closed loop, its eigenvalues and
   SLICOT AB13DD, against one dense ``eig`` of ``A`` as the floor;
2. the candidates, each with its time at 11 flaps / 62 m/s and the largest
   relative change over every count and speed given:

   a. the Riccati solvers: SB02MD with ``scal`` ``"G"``/``"N"``, with and
      without a symplectic power-of-2 balancing of the Hamiltonian (an exact
      diagonal similarity, scipy's recipe), SLICOT SB02OD, scipy's
      ``solve_continuous_are`` balanced or not, and an ordered real Schur form
      of the balanced Hamiltonian; changes of X, Z and ``gamma_min`` against
      the solution before issue 18, and each solution's distance to the Newton-refined
      one (two Newton-Kleinman steps: the independent truth);
   b. the checks with SB02MD's closed-loop spectrum or their own ``eig``;
   c. AB13DD's ``tol`` and equilibration on the ``n + n_K`` closed loop, and the
      index from the n-state realisation of ``[K; I](I - P K)^-1 M~^-1``
      (`central_loop`: the same norm, because ``[N~ M~]`` is co-inner);
   d. Newton-Kleinman warm-started from the previous speed's solution;

3. the design before issue 18 (raw SB02MD then scipy, the index on 2n
   states; written here) against the library's now (balanced SB02MD,
   `core.control.central.central_index`): time per design, ratio, and the
   largest relative change of ``gamma_min``, ``gamma_design`` and the index.

No timing is asserted.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
import scipy.linalg as sla
from slycot import ab13dd, sb02md, sb02od

from core.control import coprime as cp
from core.control import robustness as rb
from core.control.central import central_index, central_loop
from core.control.design import design_at
from core.control.request import design_request
from core.plant import build_plant
from core.session import load_session
from core.threads import one_blas_thread

Abcd = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
REPEATS = 5


def median_time(fn: Callable[[], object], repeats: int | None = None) -> tuple[float, object]:
    """Median wall time (s) of ``repeats`` calls and the last result."""
    times, out = [], None
    for _ in range(repeats or REPEATS):
        clock = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - clock)
    return float(np.median(times)), out


def rel(new: np.ndarray | float, old: np.ndarray | float) -> float:
    """Relative change in the 1-norm (a matrix) or absolute value (a number)."""
    new, old = np.atleast_1d(new), np.atleast_1d(old)
    return float(np.linalg.norm(new - old, 1) / max(np.linalg.norm(old, 1), 1e-300))


# --------------------------------------------------------------------------
# The two CARE of ncf_riccati and the candidate solvers
# --------------------------------------------------------------------------


def equations(A, B, C, D) -> dict[str, tuple[np.ndarray, ...]]:
    """``(a, G, q, b, r)`` of the control (X) and filter (Z) equation, as `ncf_riccati`."""
    m, p = B.shape[1], C.shape[0]
    R, S = np.eye(p) + D @ D.T, np.eye(m) + D.T @ D
    Abar = A - B @ np.linalg.solve(S, D.T @ C)
    CRC = C.T @ np.linalg.solve(R, C)
    BSB = B @ np.linalg.solve(S, B.T)
    CRC, BSB = 0.5 * (CRC + CRC.T), 0.5 * (BSB + BSB.T)
    return {"X": (Abar, BSB, CRC, B, S), "Z": (Abar.T, CRC, BSB, C.T, R)}


def symplectic_scaling(a: np.ndarray, G: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Powers of 2 ``d`` with ``diag(d, 1/d)`` balancing the Hamiltonian (Benner 2001).

    scipy's recipe: balance ``|H|`` without its diagonal, then keep the
    symplectic part.  Scaling by powers of 2 is exact in floating point.
    """
    n = a.shape[0]
    M = np.abs(np.block([[a, G], [q, a.T]]))
    np.fill_diagonal(M, 0.0)
    _, (sca, _) = sla.matrix_balance(M, permute=False, separate=True)
    return 2.0 ** np.round((np.log2(sca[n:]) - np.log2(sca[:n])) / 2)


def sb02md_solve(a, G, q, scal="G", balance=True) -> tuple[np.ndarray, np.ndarray]:
    """SB02MD on ``(D a D^-1, D G D, D^-1 q D^-1)``; ``X = D Xs D``; and ``eig(a - G X)``."""
    n = a.shape[0]
    d = symplectic_scaling(a, G, q) if balance else np.ones(n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        Xs, _, w, *_ = sb02md(
            n, d[:, None] * a / d, d[:, None] * G * d, q / d[:, None] / d, "C", scal=scal
        )
    return d[:, None] * Xs * d, np.asarray(w[:n])


def hamiltonian_schur(a, G, q) -> np.ndarray:
    """Ordered real Schur form of the balanced Hamiltonian (scipy's LAPACK gees)."""
    n = a.shape[0]
    d = symplectic_scaling(a, G, q)
    a_s = d[:, None] * a / d
    H = np.block([[a_s, -d[:, None] * G * d], [-q / d[:, None] / d, -a_s.T]])
    _, U, _ = sla.schur(H, sort="lhp")
    Xs = np.linalg.solve(U[:n, :n].T, U[n:, :n].T).T
    return d[:, None] * Xs * d


def sb02od_solve(a, b, q, r) -> np.ndarray:
    n, m = b.shape
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return sb02od(n, m, a.copy(), b.copy(), q.copy(), r.copy(), "C")[0]


def newton(a, G, q, X0, steps=30, tol=1e-13) -> tuple[np.ndarray | None, int]:
    """Newton-Kleinman from ``X0`` (balanced coordinates); ``None`` if ``a - G X0`` is unstable."""
    d = symplectic_scaling(a, G, q)
    a_s, G_s, q_s = d[:, None] * a / d, d[:, None] * G * d, q / d[:, None] / d
    X = X0 / d[:, None] / d
    if np.max(np.linalg.eigvals(a_s - G_s @ X).real) >= 0:
        return None, 0
    done = 0
    while done < steps:
        done += 1
        new = sla.solve_continuous_lyapunov((a_s - G_s @ X).T, -(q_s + X @ G_s @ X))
        new = 0.5 * (new + new.T)
        step, X = rel(new, X), new
        if step < tol:
            break
    return d[:, None] * X * d, done


SOLVERS: dict[str, Callable[..., np.ndarray]] = {
    "SB02MD scal=G raw (first try before)": lambda a, G, q, b, r: sb02md_solve(
        a, G, q, "G", False
    )[0],
    "SB02MD scal=N": lambda a, G, q, b, r: sb02md_solve(a, G, q, "N", False)[0],
    "scipy CARE balanced (answer before)": lambda a, G, q, b, r: sla.solve_continuous_are(
        a, b, q, r
    ),
    "scipy CARE unbalanced": lambda a, G, q, b, r: sla.solve_continuous_are(
        a, b, q, r, balanced=False
    ),
    "SB02OD (extended pencil, QZ)": lambda a, G, q, b, r: sb02od_solve(a, b, q, r),
    "Schur(H) balanced, scipy": lambda a, G, q, b, r: hamiltonian_schur(a, G, q),
    "SB02MD balanced, scal=N": lambda a, G, q, b, r: sb02md_solve(a, G, q, "N")[0],
    "SB02MD balanced, scal=G (proposed)": lambda a, G, q, b, r: sb02md_solve(a, G, q, "G")[0],
}


def before_riccati(A, B, C, D) -> tuple[np.ndarray, np.ndarray]:
    """`ncf_riccati` before issue 18: SB02MD on the raw equation, scipy when its answer
    fails the checks (on every bridge plant measured)."""
    out = []
    for a, G, q, b, r in equations(A, B, C, D).values():
        X, closed = sb02md_solve(a, G, q, "G", False)
        if cp._care_problem(a, G, q, X, closed):
            X = sla.solve_continuous_are(a, b, q, r)
        out.append(0.5 * (X + X.T))
    return out[0], out[1]


def before_design(P: Abcd, factor: float) -> tuple[float, float, float]:
    """Synthesis and achieved index before issue 18: ``(gamma_min, gamma, index)``."""
    X, Z = before_riccati(*P)
    g_min = cp._gamma_min_xz(X, Z)
    K = controller_of(*P, X, Z, factor * g_min)
    return g_min, factor * g_min, rb.robustness_index(P, K)


def after_design(P: Abcd, factor: float) -> tuple[float, float, float]:
    """The library's design since issue 18 (`ncf_synthesis`, `central_index`)."""
    found = cp.ncf_synthesis(P, factor)
    index = central_index(*P, found.X, found.Z, found.gamma)
    return found.gamma_min, found.gamma, index


# --------------------------------------------------------------------------
# The achieved index of the central controller on n states
# --------------------------------------------------------------------------


def norm(system: Abcd, tol=1e-10, equil="S") -> float:
    A, B, C, D = system
    n, m = B.shape
    return float(ab13dd("C", "I", equil, "D", n, m, C.shape[0], A, np.eye(n), B, C, D, tol)[0])


def controller_of(A, B, C, D, X, Z, gamma) -> Abcd:
    return cp._deflate_descriptor(
        *cp._descriptor_central(A, B, C, D, X, Z, gamma), cp.DEFAULT_RANK_TOL, False
    )


# --------------------------------------------------------------------------
# The report
# --------------------------------------------------------------------------


def split(P: Abcd, factor: float, session) -> float:
    """Section 1; returns the library's time of synthesis + 2n index (s)."""
    A, B, C, D = P
    req = design_request(session, design="fe", gamma_factor=factor)
    design_at(session, req, 62.0)
    runs = [design_at(session, req, 62.0).timings for _ in range(REPEATS)]
    print("1. one 11-flap fe design at 62 m/s (144 states), medians in ms, one thread")
    print(
        "   design_at: "
        + ", ".join(f"{k} {np.median([r[k] for r in runs]) * 1e3:.0f}" for k in runs[0])
    )
    rows = []
    for name, (a, G, q, b, r) in equations(A, B, C, D).items():
        t, (X, w) = median_time(lambda a=a, G=G, q=q: sb02md_solve(a, G, q, "G", False))
        why = cp._care_problem(a, G, q, X, w)
        rows.append((f"{name}: SB02MD (rejected: {why or 'passed'})", t))
        t, X = median_time(lambda a=a, b=b, q=q, r=r: sla.solve_continuous_are(a, b, q, r))
        rows.append((f"{name}: scipy solve_continuous_are (the answer used before issue 18)", t))
        t, _ = median_time(lambda a=a, G=G, q=q, X=X: cp._care_problem(a, G, q, X, None))
        rows.append((f"{name}: checks with their own eig(a - G X)", t))
    t_ric, (X, Z) = median_time(lambda: cp.ncf_riccati(A, B, C, D))
    rows.append(("ncf_riccati total (balanced SB02MD since issue 18)", t_ric))
    t, g_min = median_time(lambda: cp._gamma_min_xz(X, Z))
    rows.append(("gamma_min (two eigh)", t))
    gamma = factor * g_min
    desc = cp._descriptor_central(A, B, C, D, X, Z, gamma)
    rows.append(
        (
            "controller: descriptor form",
            median_time(lambda: cp._descriptor_central(A, B, C, D, X, Z, gamma))[0],
        )
    )
    rows.append(
        (
            "controller: deflation (SVD of E_K)",
            median_time(lambda: cp._deflate_descriptor(*desc, 1e-9, False))[0],
        )
    )
    t_syn, (K, _, _) = median_time(lambda: cp.ncfsyn(P, factor))
    rows.append(("ncfsyn total", t_syn))
    K = tuple(np.asarray(M) for M in (K.A, K.B, K.C, K.D))
    t, cl = median_time(lambda: rb._closed_loop_abcd(P, K))
    rows.append(("closed loop (288 states)", t))
    rows.append(("its eigenvalues (stability)", median_time(lambda: rb._is_stable(cl[0]))[0]))
    rows.append(("AB13DD tol 1e-10 equil S", median_time(lambda: rb.hinf_norm(cl))[0]))
    t_idx, _ = median_time(lambda: rb.robustness_index(P, K))
    rows.append(("robustness_index total (2n states)", t_idx))
    t_cen, _ = median_time(lambda: central_index(A, B, C, D, X, Z, gamma))
    rows.append(("central_index (n states, since issue 18)", t_cen))
    t_eig, _ = median_time(lambda: np.linalg.eig(A))
    rows.append(("floor: one dense eig of A (144)", t_eig))
    for name, t in rows:
        print(f"   {name:64s} {t * 1e3:7.1f}")
    return t_syn + t_idx


def solver_table(plants: dict, P11: Abcd) -> None:
    """Section 2a-2b."""
    print("\n2a. CARE solvers: ms for X+Z at 11/62; over all plants: checks passed, largest")
    print(
        "    relative change of X, Z, gamma_min vs before issue 18, and distance of X, Z to "
        "Newton-refined"
    )
    eq11 = equations(*P11)
    before = {k: before_riccati(*P) for k, P in plants.items()}
    truth = {}
    for key, P in plants.items():
        sol = {}
        for name, (a, G, q, _, _) in equations(*P).items():
            X0 = sb02md_solve(a, G, q)[0]
            sol[name] = newton(a, G, q, X0, steps=2, tol=0.0)[0]
        truth[key] = sol
    for label, solve in SOLVERS.items():
        try:
            t = sum(median_time(lambda e=e, f=solve: f(*e))[0] for e in eq11.values())
        except Exception:  # the solver fails at 11/62: no time
            t = float("nan")
        passed, raised, dx, dg, dt = 0, 0, 0.0, 0.0, 0.0
        for key, P in plants.items():
            try:
                XZ = []
                for name, (a, G, q, b, r) in equations(*P).items():
                    X = solve(a, G, q, b, r)
                    passed += not cp._care_problem(a, G, q, X, None)
                    XZ.append(0.5 * (X + X.T))
                    dt = max(dt, rel(XZ[-1], truth[key][name]))
                dx = max(dx, rel(XZ[0], before[key][0]), rel(XZ[1], before[key][1]))
                dg = max(dg, rel(cp._gamma_min_xz(*XZ), cp._gamma_min_xz(*before[key])))
            except Exception:  # slycot/scipy raise their own classes: a failure, not passed
                raised += 1
        print(
            f"   {label:36s} {t * 1e3:5.0f} ms  passed {passed:2d}/{2 * len(plants)} "
            f"raised {raised:2d}  X,Z {dx:.0e}  gmin {dg:.0e}  to truth {dt:.0e}"
        )
    (a, G, q, b, r) = eq11["X"]
    X, w = sb02md_solve(a, G, q)
    t_w = median_time(lambda: cp._care_problem(a, G, q, X, w))[0]
    t_n = median_time(lambda: cp._care_problem(a, G, q, X, None))[0]
    print(
        f"2b. checks of one solution: {t_w * 1e3:.1f} ms with SB02MD's spectrum, "
        f"{t_n * 1e3:.1f} ms with eig"
    )


def index_table(plants: dict, P11: Abcd, factor: float) -> None:
    """Section 2c."""
    print(
        "\n2c. achieved index: ms at 11/62, largest relative change over all plants vs the 2n norm"
    )
    loops = {}
    for key, P in plants.items():
        X, Z = cp.ncf_riccati(*P)
        gamma = factor * cp._gamma_min_xz(X, Z)
        K = controller_of(*P, X, Z, gamma)
        loops[key] = (rb._closed_loop_abcd(P, K), central_loop(*P, X, Z, gamma))
    ref = {k: norm(cl) for k, (cl, _) in loops.items()}
    key11 = next(k for k, P in plants.items() if P is P11)
    for what, tol, equil in [
        ("2n loop", 1e-10, "S"),
        ("2n loop", 1e-10, "N"),
        ("2n loop", 1e-6, "S"),
        ("2n loop", 1e-8, "S"),
        ("2n loop", 1e-12, "S"),
        ("n-state", 1e-10, "S"),
        ("n-state", 1e-8, "S"),
        ("n-state", 1e-12, "S"),
    ]:
        pick = 0 if what == "2n loop" else 1
        t = median_time(lambda s=loops[key11][pick], tol=tol, eq=equil: norm(s, tol, eq))[0]
        change = max(rel(norm(loops[k][pick], tol, equil), ref[k]) for k in plants)
        print(
            f"   AB13DD on the {what:7s} tol {tol:.0e} equil {equil}: {t * 1e3:6.1f} ms  "
            f"change {change:.1e}"
        )


def warm_table(session_of, speeds: list[float]) -> None:
    """Section 2d, 11 flaps: one line per equation over the speeds after the first."""
    print("\n2d. Newton-Kleinman from the previous speed's X/Z (11 flaps) vs cold balanced SB02MD")
    prev = None
    found: dict[str, list] = {"X": [], "Z": []}  # (steps, t_nk, t_cold, change) or None
    for U in speeds:
        P = plant_abcd(session_of(11), U)
        now = {}
        for name, (a, G, q, _, _) in equations(*P).items():
            t_cold, (X, _) = median_time(lambda a=a, G=G, q=q: sb02md_solve(a, G, q), 3)
            now[name] = X
            if prev is not None:
                t_nk, (Xn, steps) = median_time(
                    lambda a=a, G=G, q=q, X0=prev[name]: newton(a, G, q, X0), 3
                )
                found[name].append(None if Xn is None else (steps, t_nk, t_cold, rel(Xn, X)))
        prev = now
    for name, rows in found.items():
        ok = np.array([r for r in rows if r is not None])
        if ok.size == 0:
            print(f"   {name}: the previous solution never stabilises")
            continue
        print(
            f"   {name}: {len(ok)}/{len(rows)} speeds start stabilising; {ok[:, 0].min():.0f}-"
            f"{ok[:, 0].max():.0f} steps, {np.median(ok[:, 1]) * 1e3:.0f} ms vs cold "
            f"{np.median(ok[:, 2]) * 1e3:.0f} ms (medians), change <= {ok[:, 3].max():.0e}"
        )


def proposal(plants: dict, factor: float) -> None:
    """Section 3."""
    print("\n3. before issue 18 against the library now, synthesis + index per design")
    t_old, t_new = [], []
    worst = dict.fromkeys(("gmin", "gdesign", "index"), 0.0)
    for P in plants.values():
        t0, before = median_time(lambda P=P: before_design(P, factor), 1)
        t1, after = median_time(lambda P=P: after_design(P, factor), 1)
        t_old.append(t0)
        t_new.append(t1)
        for key, old, new in zip(worst, before, after, strict=True):
            worst[key] = max(worst[key], rel(new, old))
    old, new = float(np.median(t_old)), float(np.median(t_new))
    print(
        f"   before {old:.3f} s, now {new:.3f} s per design: {old / new:.1f}x, "
        f"saves {1 - new / old:.0%}"
    )
    print("   largest relative change: " + ", ".join(f"{k} {v:.1e}" for k, v in worst.items()))


def plant_abcd(session, speed: float) -> Abcd:
    P = build_plant(session, speed, model="fe")
    return tuple(np.asarray(M, dtype=float) for M in (P.A, P.B, P.C, P.D))


def main() -> None:
    global REPEATS
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", default="5,11,19")
    parser.add_argument("--speeds", default="52:72:2")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--factor", type=float, default=1.1)
    args = parser.parse_args()
    REPEATS = args.repeats
    start, stop, step = (float(x) for x in args.speeds.split(":"))
    speeds = [start + i * step for i in range(round((stop - start) / step) + 1)]
    counts = [int(c) for c in args.counts.split(",")]
    sessions: dict[int, object] = {}

    def session_of(count: int):
        if count not in sessions:
            sessions[count] = load_session("long-span-2400", [f"flaps.count={count}"])[0]
        return sessions[count]

    with one_blas_thread():
        plants = {(c, U): plant_abcd(session_of(c), U) for c in counts for U in speeds}
        P11 = plants.get((11, 62.0)) or plant_abcd(session_of(11), 62.0)
        plants.setdefault((11, 62.0), P11)
        print(
            f"{len(plants)} plants: {counts} flaps x {speeds[0]:g}..{speeds[-1]:g} m/s, "
            f"factor {args.factor}\n"
        )
        split(P11, args.factor, session_of(11))
        solver_table(plants, P11)
        index_table(plants, P11, args.factor)
        warm_table(session_of, speeds)
        proposal(plants, args.factor)


if __name__ == "__main__":
    main()
