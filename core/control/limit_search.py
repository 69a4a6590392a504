"""The speed up to which a design keeps gamma at or below a target, found by search.

The question "up to which wind speed does this layout keep gamma <= 6?" was
answered by a design at every speed of the user's grid.  Gamma rises with
the wind speed (the flutter mode gets harder to hold), so the answer is a
crossing, and a crossing is found by bracketing and bisection:

1. **Bracket on the grid.**  Grid speeds are probed by a search in rounds of
   `SPLIT` designs for the first one that fails (gamma above the target, or
   no stabilising controller): about ``log2(n)`` designs instead of ``n``.
   Each grid probe has its full robustness index, and the result reports
   gamma at the grid speeds computed (`LimitSearch.evaluated`).
2. **Bisect inside the bracket** (rounds of `SPLIT` designs as well) to
   ``resolution`` m/s (default 0.1).  The
   limit is the highest speed *shown* to meet the target; the crossing lies
   within ``resolution`` above it.

Gamma is not proved monotone.  The reading rule stays "from the lowest
speed upward, the last speed before gamma first fails", and the search
checks what it sees: when a grid speed that passes lies above one that
fails, or gamma falls between computed grid speeds, it says so and falls
back to every speed of the grid (then bisects the first failure's bracket).

A bisection probe needs only the verdict, and for the full central
controller of an ``fe`` design the synthesis gives it exactly without the
achieved index (half of a design's cost): the central controller at level
``gamma_design`` achieves an index of at most ``gamma_design``, and no
controller does better than ``gamma_min`` (Glover and McFarlane, 1989;
``docs/method-robust.md``).  So ``gamma_design <= target`` passes and
``gamma_min > target`` fails; only between the two is the index computed.
A reduced controller (``order``) or a diagonal design has no such bound and
is always measured.
"""

from __future__ import annotations

import itertools
import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from core.control.design import achieved_index, design_at
from core.control.request import DesignRequest
from core.errors import InputError, NumericalError, Problem
from core.session import Session

#: Default bisection resolution (m/s).
RESOLUTION = 0.1
#: The finest resolution (m/s): bisection speeds are kept to 6 decimals.
MIN_RESOLUTION = 0.001

#: Designs per round of a search: the bracket is split into SPLIT + 1 parts.  Fixed,
#: so that the answer never depends on the workers or their timing.  1 (bisection)
#: needs the fewest designs: 20 against 24 with 2 for the 5/11/19-flap question of
#: ``benchmarks/layout_search.py``, whose flap counts keep the cores busy anyway.
SPLIT = 1


@dataclass(frozen=True)
class Probe:
    """One design at one speed, as the search sees it.

    Attributes
    ----------
    speed : float
        m/s.
    passes : bool
        gamma at or below the target (False also without a stabilising controller).
    gamma : float or None
        The implemented controller's achieved index, when computed (``None``
        when it does not stabilise, or when the bounds decided: ``by``).
    gamma_min, gamma_design : float or None
        The optimal index and the synthesis level.
    by : str
        ``"index"`` (measured), ``"bound"`` (decided by gamma_min or
        gamma_design) or ``"failed"`` (no synthesis: `note`).
    note : str
        Why a ``"failed"`` probe has no controller.
    elements : tuple of dict
        The flapped elements of the design (the layout reports them).
    """

    speed: float
    passes: bool
    gamma: float | None
    gamma_min: float | None
    gamma_design: float | None
    by: str
    note: str = ""
    elements: tuple[dict[str, Any], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "speed": self.speed,
            "passes": self.passes,
            "gamma": self.gamma,
            "gamma_min": self.gamma_min,
            "gamma_design": self.gamma_design,
            "by": self.by,
        }


def bound_applies(request: DesignRequest) -> bool:
    """Whether the synthesis bounds decide a verdict: the full central ``fe`` controller."""
    return request.design == "fe" and request.order is None and request.controller is None


def probe_design(
    session: Session,
    request: DesignRequest,
    speed: float,
    target: float,
    measure: bool,
    cancel: threading.Event | None = None,
) -> Probe:
    """The design at ``speed`` and its verdict against ``target``.

    ``measure`` asks for the achieved index (a grid speed, whose gamma is
    reported); otherwise the synthesis bounds decide where they can
    (`bound_applies`).  The index is the one `sweep_designs` reports: the
    same function (`achieved_index`) on the same controller.  A module-level function of
    picklable arguments, so that `core.control.pool.DesignPool` runs it in a
    worker; ``cancel`` (checked inside the design) only in this process, a
    worker's design is ended with its process.
    """
    bounded = bound_applies(request)
    try:
        designed = design_at(session, request, speed, indices=not bounded, cancel=cancel)
    except NumericalError as exc:
        return Probe(speed, False, None, None, None, "failed", note=f"no controller ({exc})")
    elements = tuple(e.to_dict() for e in designed.plant.flapped_elements)
    g_min, g_design = designed.gamma_min, designed.gamma_design
    if not bounded:
        gamma, by = designed.active_gamma, "index"
    elif (not measure and g_design is not None and g_design <= target) or (
        not measure and g_min is not None and g_min > target
    ):
        gamma, by = None, "bound"
    else:
        gamma, by = achieved_index(designed, cancel), "index"
    if by == "bound":
        passes = g_design is not None and g_design <= target
    else:
        passes = gamma is not None and gamma <= target
    return Probe(
        float(speed),
        passes,
        gamma,
        g_min,
        g_design,
        by,
        elements=elements,
    )


def limit_speed(
    speeds: Sequence[float], gamma: Sequence[float | None], target: float
) -> tuple[float | None, str, str]:
    """Highest speed up to which ``gamma`` stays at or below ``target``.

    Read from the lowest speed upward: the last speed before ``gamma`` first
    exceeds ``target`` or becomes ``None``.  When the next value is a
    number above the target, the crossing is interpolated linearly between
    the two speeds; when it is ``None`` (no stabilising controller) the
    last good speed is returned as it is.

    Returns
    -------
    (speed, kind, note)
        ``kind`` as in `LayoutRow.limit_kind`; ``speed`` is ``None`` for ``"none"``.
    """
    for j, g in enumerate(gamma):
        if g is not None and g <= target:
            continue
        if j == 0:
            return None, "none", f"gamma above {target:g} already at {speeds[0]:g} m/s"
        u0, u1, g0 = speeds[j - 1], speeds[j], gamma[j - 1]
        if g is None:
            return (
                float(u0),
                "last-speed",
                f"no stabilising controller at {u1:g} m/s; limit is the last good speed",
            )
        u = u0 + (target - g0) / (g - g0) * (u1 - u0)
        return (
            round(float(u), 4),
            "interpolated",
            f"gamma crosses {target:g} between {u0:g} and {u1:g} m/s (linear interpolation)",
        )
    return (
        float(speeds[-1]),
        "whole-range",
        f"gamma <= {target:g} at every speed up to {speeds[-1]:g} m/s",
    )


class LimitSearch:
    """The search for one design's limit speed over a grid (see the module docstring).

    Ask `wanted` for the speeds to design next, give each `Probe` to
    `record`, until `done`; then `answer`.  With ``full_grid`` every grid
    speed is designed and the limit is read as before the search (linear
    interpolation of gamma between the two grid speeds around the crossing).
    """

    def __init__(
        self,
        grid: list[float],
        target: float,
        resolution: float = RESOLUTION,
        full_grid: bool = False,
    ) -> None:
        if not resolution >= MIN_RESOLUTION:  # also NaN
            raise InputError(
                Problem("resolution", f"must be at least {MIN_RESOLUTION:g} m/s, got {resolution}")
            )
        self.grid = [float(u) for u in grid]
        self.target = float(target)
        self.resolution = float(resolution)
        self.full_grid = full_grid
        self.fallback = False  # gamma seen not monotone: every grid speed
        self.grid_probes: dict[int, Probe] = {}
        self.probes: list[Probe] = []  # bisection
        self.notes: list[str] = []
        self._asked: set[float] = set()
        self._low: float | None = None  # bisection bracket: passes here ...
        self._high: float | None = None  # ... fails here

    # ---- the grid phase

    def _bracket(self) -> tuple[int, int]:
        """(highest passing, lowest failing) grid index seen; -1 and n when none."""
        failing = [i for i, p in self.grid_probes.items() if not p.passes]
        high = min(failing, default=len(self.grid))
        passing = [i for i, p in self.grid_probes.items() if p.passes and i < high]
        return max(passing, default=-1), high

    def _every_grid_speed(self) -> bool:
        return self.full_grid or self.fallback

    def _grid_wanted(self) -> list[int]:
        if self._every_grid_speed():
            return [i for i in range(len(self.grid)) if i not in self.grid_probes]
        low, high = self._bracket()
        inside = high - low - 1
        if inside <= 0:
            return []
        k = min(SPLIT, inside)
        picks = {low + max(1, round((high - low) * j / (k + 1))) for j in range(1, k + 1)}
        return sorted(i for i in picks if low < i < high)

    def _check_monotone(self) -> None:
        """Fall back to the whole grid when the computed grid speeds break monotony."""
        if self._every_grid_speed():
            return
        seen = sorted(self.grid_probes.items())
        flags = [p.passes for _, p in seen]
        # a pass above a failure: the bracket cannot be trusted
        broken = any(not a and b for a, b in itertools.pairwise(flags))
        values = [p.gamma for _, p in seen if p.gamma is not None]
        falls = any(b < a for a, b in itertools.pairwise(values))
        if broken or falls:
            self.fall_back(
                "gamma is not monotone over the speeds computed ("
                + ", ".join(f"{p.speed:g}: {_words(p)}" for _, p in seen)
                + "): every grid speed designed"
            )

    def fall_back(self, note: str) -> None:
        """Design every grid speed from now on (then bisect the first failure's
        bracket), saying why in ``note``: what was computed is not monotone.  For a
        caller whose verdict has more to it than gamma (the envelope's criteria);
        call it only while the grid is searched (after a grid speed's `record`)."""
        if not self._every_grid_speed():
            self.fallback = True
            self.notes.append(note)

    # ---- the bisection phase

    def _bisection_wanted(self) -> list[float]:
        low, high = self._low, self._high
        if low is None or high is None or high - low <= self.resolution * (1 + 1e-9):
            return []
        # k probes split the bracket into k+1 parts: ceil(log_{k+1}(width/resolution)) rounds
        k = max(1, min(SPLIT, math.ceil((high - low) / self.resolution) - 1))
        return [round(low + (high - low) * j / (k + 1), 6) for j in range(1, k + 1)]

    def _start_bisection(self) -> None:
        low, high = self._bracket()
        if low >= 0 and high < len(self.grid) and self._low is None and not self.full_grid:
            self._low, self._high = self.grid[low], self.grid[high]

    # ---- the driver's side

    def wanted(self) -> list[tuple[float, bool]]:
        """The speeds to design next, as ``(speed, measure)``: a round of the search,
        or every grid speed left with ``full_grid``; empty while a round is awaited
        and when `done`."""
        if self._asked and not self._every_grid_speed():
            return []  # the next round depends on the answers awaited
        if self._grid_pending():
            out = [(self.grid[i], True) for i in self._grid_wanted()]
        else:
            self._start_bisection()
            out = [(u, False) for u in self._bisection_wanted()]
        out = [(u, measure) for u, measure in out if u not in self._asked]
        self._asked.update(u for u, _ in out)
        return out

    def _grid_pending(self) -> bool:
        if self._every_grid_speed():
            return len(self.grid_probes) < len(self.grid)
        low, high = self._bracket()
        return high - low > 1

    def record(self, probe: Probe) -> None:
        """The answer for a speed `wanted` asked for."""
        self._asked.discard(probe.speed)
        if probe.speed in self.grid and self._low is None:
            self.grid_probes[self.grid.index(probe.speed)] = probe
            self._check_monotone()
            return
        self.probes.append(probe)
        assert self._low is not None and self._high is not None
        # the bracket from every probe, so the order of a round's answers does not
        # matter: the lowest failure, and the highest pass below it
        low, high = self._bracket()  # the grid's: bisection lies strictly inside it
        self._high = min([self.grid[high], *(p.speed for p in self.probes if not p.passes)])
        below = [p.speed for p in self.probes if p.passes and p.speed < self._high]
        self._low = max([self.grid[low], *below])

    def expected(self) -> int:
        """About how many designs the search makes when the limit lies inside the
        grid (`expected_designs`; for progress bars only)."""
        step = max((b - a for a, b in itertools.pairwise(self.grid)), default=0.0)
        bisections = max(1, math.ceil(math.log2(max(step / self.resolution, 1.0))))
        return expected_designs(len(self.grid), self.full_grid, bisections)

    @property
    def designs(self) -> int:
        """Designs recorded so far (grid and bisection)."""
        return len(self.grid_probes) + len(self.probes)

    @property
    def done(self) -> bool:
        if self._asked or self._grid_pending():
            return False
        self._start_bisection()
        return not self._bisection_wanted()

    def answer(self) -> tuple[float | None, str, str]:
        """``(limit speed, kind, note)`` (kinds as `LayoutRow.limit_kind`)."""
        if self.full_grid:
            gamma = [self.grid_probes[i].gamma for i in range(len(self.grid))]
            return limit_speed(self.grid, gamma, self.target)
        low, high = self._bracket()
        t = f"{self.target:g}"
        if low < 0 and high == 0:
            return None, "none", f"gamma above {t} already at {self.grid[0]:g} m/s"
        if high >= len(self.grid):
            top = self.grid[-1]
            return top, "whole-range", f"gamma <= {t} at every speed up to {top:g} m/s"
        assert self._low is not None and self._high is not None
        return (
            self._low,
            "bisection",
            f"gamma <= {t} at {self._low:g} m/s, above it (or no stabilising controller) at "
            f"{self._high:g} m/s: the crossing is within {self._high - self._low:.2g} m/s "
            "above the limit (bisection)",
        )

    def gamma(self) -> list[float | None]:
        """Gamma at each grid speed (``None`` where not computed: `evaluated`)."""
        return self._at_grid("gamma")

    def gamma_min(self) -> list[float | None]:
        """``gamma_min`` at each grid speed (``None`` where not computed)."""
        return self._at_grid("gamma_min")

    def _at_grid(self, name: str) -> list[float | None]:
        probes = self.grid_probes
        return [getattr(probes[i], name) if i in probes else None for i in range(len(self.grid))]

    def evaluated(self) -> list[float]:
        """The grid speeds designed, in increasing order."""
        return [self.grid[i] for i in sorted(self.grid_probes)]


def expected_designs(count: int, full_grid: bool, bisections: int = 5) -> int:
    """Designs a search of a grid of ``count`` speeds makes when the limit lies inside it:
    every speed with ``full_grid``, else the grid's bisection (``ceil(log2(count + 1))``)
    and ``bisections`` in the bracket (5: a 2 m/s step to 0.1 m/s)."""
    if full_grid or count < 2:
        return count
    return min(count, math.ceil(math.log2(count + 1))) + bisections


def search_limits(
    session: Session,
    requests: Sequence[DesignRequest],
    searches: Sequence[LimitSearch],
    *,
    workers: int | None = None,
    cancel: threading.Event | None = None,
    on_probe: Callable[[int, Probe], None] | None = None,
    on_done: Callable[[int], None] | None = None,
) -> int:
    """Run ``searches[n]`` for ``requests[n]`` side by side in a `DesignPool`; the designs made.

    Each search's rounds go to the pool as soon as it asks; ``on_probe(n, probe)``
    after every design (in the order asked, whatever the order the workers
    finish in), ``on_done(n)`` when search ``n`` has its answer.  Raises
    `Cancelled` when ``cancel`` is set (the designs running finish, about a
    second, and the pool ends).
    """
    from core.control.pool import DesignPool

    finished: set[int] = set()
    designs = 0
    with DesignPool(workers) as pool:
        running: dict[Any, int] = {}
        while len(finished) < len(searches):
            active = [n for n in range(len(searches)) if n not in finished]
            for n in active:
                for speed, measure in searches[n].wanted():
                    target = searches[n].target
                    args = (session, requests[n], speed, target, measure)
                    running[pool.submit_cancellable(probe_design, *args, cancel=cancel)] = n
            for n in active:
                if searches[n].done:
                    finished.add(n)
                    if on_done is not None:
                        on_done(n)
            if not running:
                if len(finished) < len(searches):  # cannot happen: a search always asks
                    raise NumericalError("the limit search stopped without an answer")
                break
            done = pool.completed(running, cancel)
            for future in [f for f in running if f in done]:  # in the order asked
                n = running.pop(future)
                probe = future.result()
                searches[n].record(probe)
                designs += 1
                if on_probe is not None:
                    on_probe(n, probe)
    return designs


def _decided(g_min: float | None, g_design: float | None, target: float) -> bool:
    """Whether the synthesis alone settles the verdict: ``gamma <= gamma_design <=
    target`` passes, ``gamma >= gamma_min > target`` fails."""
    passes = g_design is not None and g_design <= target
    fails = g_min is not None and g_min > target
    return passes or fails


def _words(probe: Probe) -> str:
    if probe.gamma is not None:
        return f"{probe.gamma:.3g}"
    return "passes" if probe.passes else "fails"


__all__ = [
    "RESOLUTION",
    "SPLIT",
    "LimitSearch",
    "Probe",
    "bound_applies",
    "expected_designs",
    "limit_speed",
    "probe_design",
    "search_limits",
]
