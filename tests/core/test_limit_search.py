"""The limit-speed search (core.control.limit_search), the design pool
(core.control.pool) and the layout study that drives both (core.control.layout).

Independent truths used:
- synthetic gamma(u) functions whose crossing of the target is known in
  closed form (exponential, linear, a "no controller" region, a bump), and
  the grid reading rule `limit_speed` (the method before the search);
- the design-count bound of bracketing plus bisection:
  ``ceil(log2(n + 1)) + ceil(log2(step / resolution)) + 2``;
- the Glover-McFarlane bounds ``gamma_min <= gamma <= gamma_design`` of the
  central controller, and `robust_sweep`'s gamma at the same speed;
- the full-grid layout study (every grid speed designed).

Designs are on the 2400 m example with four aerodynamic modes (about 0.1 s
each), so the file runs in well under a minute in one process.
"""

from __future__ import annotations

import itertools
import math
import multiprocessing
import random
import threading
import time
from collections.abc import Callable

import pytest

from core.control import limit_search
from core.control.layout import layout_study, limit_speed
from core.control.limit_search import LimitSearch, Probe, probe_design
from core.control.pool import DesignPool
from core.control.request import design_request
from core.control.sweep import robust_sweep
from core.errors import Cancelled
from core.session import load_session

TARGET = 6.0
GRID = [40.0 + 2.0 * i for i in range(21)]  # 40:80:2, n = 21

Gamma = Callable[[float], float | None]


# --------------------------------------------------------------------------
# A synthetic driver: the search without designs
# --------------------------------------------------------------------------


def synthetic_probe(gamma: Gamma, target: float, u: float, measure: bool) -> Probe:
    """What `probe_design` returns, from a known gamma(u) (``None``: no controller)."""
    g = gamma(u)
    passes = g is not None and g <= target
    if measure or g is None:
        return Probe(u, passes, g, None if g is None else g / 1.1, g, "index")
    return Probe(u, passes, None, g / 1.1, g, "bound")  # decided without the index


def drive(
    search: LimitSearch, gamma: Gamma, order: Callable[[list[Probe]], list[Probe]] | None = None
) -> list[tuple[float, bool]]:
    """Run `search` to `done` on `gamma`; every ``(speed, measure)`` designed, in order."""
    asked: list[tuple[float, bool]] = []
    for _ in range(1000):  # a search that never ends fails here, not by hanging
        if search.done:
            return asked
        wanted = search.wanted()
        assert wanted, "not done, but no speed wanted and none awaited"
        probes = [synthetic_probe(gamma, search.target, u, m) for u, m in wanted]
        for p in order(probes) if order else probes:
            search.record(p)
        asked.extend(wanted)
    raise AssertionError("the search did not end after 1000 rounds")


def design_bound(grid: list[float], resolution: float) -> int:
    step = max(b - a for a, b in itertools.pairwise(grid)) if len(grid) > 1 else 0
    bisection = math.ceil(math.log2(step / resolution)) if step > resolution else 0
    return math.ceil(math.log2(len(grid) + 1)) + bisection + 2


def first_failure_above(search: LimitSearch, limit: float) -> float:
    """The lowest speed designed that fails, above the limit."""
    failing = [p.speed for p in [*search.grid_probes.values(), *search.probes] if not p.passes]
    return min(u for u in failing if u > limit)


def exponential(scale: float, start: float = 40.0) -> Gamma:
    return lambda u: math.exp((u - start) / scale)


def crossing_of_exponential(scale: float, target: float, start: float = 40.0) -> float:
    return start + scale * math.log(target)


# --------------------------------------------------------------------------
# 1. LimitSearch alone
# --------------------------------------------------------------------------


@pytest.mark.parametrize("scale", [3.0, 5.0, 8.0, 12.0, 16.0, 21.0])
@pytest.mark.parametrize("resolution", [0.1, 0.37])
def test_the_limit_is_the_crossing_within_the_resolution(scale, resolution):
    gamma = exponential(scale)
    crossing = crossing_of_exponential(scale, TARGET)
    assert GRID[0] < crossing < GRID[-1]
    search = LimitSearch(GRID, TARGET, resolution)
    asked = drive(search, gamma)
    limit, kind, note = search.answer()
    assert kind == "bisection"
    assert gamma(limit) <= TARGET  # a speed shown to pass ...
    assert crossing - resolution <= limit <= crossing  # ... within the resolution below
    above = first_failure_above(search, limit)
    assert gamma(above) > TARGET
    assert limit < above <= limit + resolution * (1 + 1e-9)
    assert f"{limit:g} m/s" in note and f"{above:g} m/s" in note
    # (b) bracketing + bisection, far fewer than the grid and its bisection
    bound = design_bound(GRID, resolution)
    assert len(asked) <= bound
    assert len(asked) < len(GRID)
    assert len(asked) <= (len(GRID) + math.ceil(math.log2(2.0 / resolution))) / 2
    # the grid speeds designed report their gamma, the rest None
    assert search.evaluated() == sorted(search.evaluated())
    for u, g in zip(GRID, search.gamma(), strict=True):
        assert g == (gamma(u) if u in search.evaluated() else None)
    assert all(m == (u in GRID) for u, m in asked)  # only grid speeds are measured


def test_a_crossing_exactly_on_a_grid_speed_and_on_an_irregular_grid():
    line = lambda u: 1.0 + 0.25 * (u - 40.0)  # noqa: E731 - crosses 6 at 60 exactly
    search = LimitSearch(GRID, TARGET, 0.1)
    drive(search, line)
    limit, kind, _ = search.answer()
    assert (limit, kind) == (60.0, "bisection")
    assert 60.0 < first_failure_above(search, limit) <= 60.1
    grid = [30.0, 41.0, 45.5, 47.0, 58.0, 75.0, 76.0, 90.0]
    for scale in (4.0, 9.0, 15.0, 25.0):
        search = LimitSearch(grid, TARGET, 0.05)
        asked = drive(search, exponential(scale, 30.0))
        limit = search.answer()[0]
        crossing = crossing_of_exponential(scale, TARGET, 30.0)
        assert crossing - 0.05 <= limit <= crossing
        assert len(asked) <= design_bound(grid, 0.05)


def test_no_stabilising_controller_is_a_failure():
    """Above 63.3 m/s no controller: the limit is that edge, not a gamma crossing."""
    edge = 63.3
    gamma = lambda u: None if u >= edge else 1.0 + 0.05 * (u - 40.0)  # noqa: E731
    search = LimitSearch(GRID, TARGET, 0.1)
    asked = drive(search, gamma)
    limit, kind, note = search.answer()
    assert kind == "bisection" and "no stabilising controller" in note
    assert edge - 0.1 <= limit < edge
    assert edge <= first_failure_above(search, limit) <= limit + 0.1 * (1 + 1e-9)
    assert len(asked) <= design_bound(GRID, 0.1)
    # a region of no controller above a gamma crossing changes nothing
    mixed = lambda u: None if u >= 70.0 else math.exp((u - 40.0) / 8.0)  # noqa: E731
    search = LimitSearch(GRID, TARGET, 0.1)
    drive(search, mixed)
    crossing = crossing_of_exponential(8.0, TARGET)
    assert crossing - 0.1 <= search.answer()[0] <= crossing


@pytest.mark.parametrize(
    ("gamma", "kind"),
    [
        (lambda u: 1.0 + 0.01 * u, "whole-range"),
        (lambda u: 5.0 + 0.049 * (u - 60.0), "whole-range"),  # 5.98 at the top
        (lambda u: 7.0 + u, "none"),
        (lambda u: None, "none"),  # no controller anywhere
        (lambda u: 6.5 - 0.0 * u, "none"),
    ],
)
def test_whole_range_and_none_read_as_the_grid_rule(gamma, kind):
    search = LimitSearch(GRID, TARGET, 0.1)
    asked = drive(search, gamma)
    expected = limit_speed(GRID, [gamma(u) for u in GRID], TARGET)
    assert expected[1] == kind
    assert search.answer() == expected  # speed, kind and the note's words
    assert search.probes == []  # nothing to bisect
    assert len(asked) <= math.ceil(math.log2(len(GRID) + 1)) + 1


@pytest.mark.parametrize(
    "gamma",
    [
        exponential(8.0),
        lambda u: None if u >= 63.3 else 1.0 + 0.05 * (u - 40.0),  # last-speed
        lambda u: 1.0 + 0.25 * (u - 40.0),  # on a grid speed
        lambda u: 1.0 + 0.01 * u,  # whole range
        lambda u: 9.0,  # none
        lambda u: 1.0 + 9.0 * math.exp(-(((u - 50.0) / 6.0) ** 2)),  # not monotone
    ],
)
def test_full_grid_is_the_grid_reading_rule_exactly(gamma):
    search = LimitSearch(GRID, TARGET, 0.1, full_grid=True)
    first = search.wanted()
    assert first == [(u, True) for u in GRID]  # every speed at once, measured
    for u, m in reversed(first):
        search.record(synthetic_probe(gamma, TARGET, u, m))
    assert search.done and search.wanted() == []
    assert search.answer() == limit_speed(GRID, [gamma(u) for u in GRID], TARGET)
    assert search.evaluated() == GRID and search.probes == []
    assert search.gamma() == [gamma(u) for u in GRID]
    assert search.notes == []


def bump(u: float) -> float:
    """Rises to 10 at 50 m/s and falls back: crosses 6 upward at 45.40 m/s (and down
    at 54.60); the search's first probes (60, 72 m/s) pass with gamma falling."""
    return 1.0 + 9.0 * math.exp(-(((u - 50.0) / 6.0) ** 2))


BUMP_CROSSING = 50.0 - 6.0 * math.sqrt(math.log(9.0 / 5.0))


def test_gamma_falling_between_grid_speeds_falls_back_to_the_whole_grid():
    search = LimitSearch(GRID, TARGET, 0.1)
    asked = drive(search, bump)
    assert search.fallback
    assert search.evaluated() == GRID  # every grid speed designed
    assert len(search.notes) == 1 and "not monotone" in search.notes[0]
    assert "every grid speed designed" in search.notes[0]
    # the reading rule: first failure from the lowest speed upward (46), bisected
    grid_rule = limit_speed(GRID, [bump(u) for u in GRID], TARGET)
    assert grid_rule[1] == "interpolated" and 44.0 < grid_rule[0] < 46.0
    limit, kind, _ = search.answer()
    assert kind == "bisection"
    assert BUMP_CROSSING - 0.1 <= limit <= BUMP_CROSSING and bump(limit) <= TARGET
    assert 44.0 <= limit < first_failure_above(search, limit) <= 46.0
    assert len(asked) == len(GRID) + len(search.probes)
    assert len(search.probes) <= math.ceil(math.log2(2.0 / 0.1))


def test_a_pass_above_a_failure_falls_back_to_the_whole_grid(monkeypatch):
    """With one probe a round (SPLIT 1) a new grid probe always lies below the lowest
    failure seen, so only a round of two or more can show a pass above a failure."""
    monkeypatch.setattr(limit_search, "SPLIT", 2)

    def gamma(u: float) -> float | None:  # no controller in a narrow band, else fine
        return None if 51.3 <= u <= 52.5 else 1.0 + 0.05 * (u - 40.0)

    first = LimitSearch(GRID, TARGET, 0.1).wanted()
    assert first == [(52.0, True), (68.0, True)]  # the fail below the pass, in one round
    search = LimitSearch(GRID, TARGET, 0.1)
    drive(search, gamma)
    assert search.fallback and search.evaluated() == GRID
    assert any("not monotone" in n for n in search.notes)
    assert "52: fails" in search.notes[0] and "68: " in search.notes[0]
    limit, kind, _ = search.answer()
    assert kind == "bisection" and 51.2 <= limit < 51.3
    assert 51.3 <= first_failure_above(search, limit) <= 51.4


ORDERS = {
    "as asked": lambda ps: ps,
    "reversed": lambda ps: ps[::-1],
    "shuffled": lambda ps: random.Random(len(ps)).sample(ps, len(ps)),
}


def outcome(search: LimitSearch) -> tuple:
    return (
        search.answer(),
        search.evaluated(),
        search.gamma(),
        sorted(p.speed for p in search.probes),
        search.fallback,
        search.notes,
    )


@pytest.mark.parametrize("split", [1, 2, 3])
@pytest.mark.parametrize("full_grid", [False, True])
@pytest.mark.parametrize(
    "gamma",
    [exponential(8.0), bump, lambda u: None if u >= 63.3 else 1.0 + 0.05 * (u - 40.0)],
    ids=["exponential", "bump", "no-controller"],
)
def test_the_answer_does_not_depend_on_the_order_of_a_round(monkeypatch, split, full_grid, gamma):
    """SPLIT is 1 (one probe a round, so only the whole-grid rounds have an order);
    the search must stay order-free if it is raised."""
    monkeypatch.setattr(limit_search, "SPLIT", split)
    seen = set()
    for order in ORDERS.values():
        search = LimitSearch(GRID, TARGET, 0.1, full_grid=full_grid)
        drive(search, gamma, order)
        if split == 1:
            seen.add(repr(outcome(search)))
        else:  # the note's list of speeds: test_order_of_a_round_with_split_above_one
            seen.add(repr(outcome(search)[:-1]))
    assert len(seen) == 1


@pytest.mark.parametrize(
    "case",
    [
        pytest.param(
            "note",
            marks=pytest.mark.xfail(
                strict=True,
                reason="SPLIT > 1 only (it is 1): _check_monotone runs after each record, "
                "so the note lists the probes recorded so far",
            ),
        ),
        "bisection",  # the bracket is read from every probe: the order does not matter
    ],
)
def test_order_of_a_round_with_split_above_one(monkeypatch, case):
    if case == "note":
        monkeypatch.setattr(limit_search, "SPLIT", 3)
        grid, gamma = GRID, bump
    else:  # passes to 44.5, fails on [44.5, 45], passes to 46, fails above
        monkeypatch.setattr(limit_search, "SPLIT", 2)
        grid = [40.0, 42.0, 44.0, 46.0, 48.0]
        gamma = lambda u: 7.0 if (44.5 <= u <= 45.0 or u >= 46.0) else 1.0  # noqa: E731
    seen = set()
    for order in ORDERS.values():
        search = LimitSearch(grid, TARGET, 0.1)
        drive(search, gamma, order)
        # the reading rule: the limit lies below every failure designed
        assert search.answer()[0] < first_failure_above(search, -math.inf)
        seen.add(repr(outcome(search)))
    assert len(seen) == 1


@pytest.mark.parametrize(
    ("gamma", "expected"),
    [
        (lambda u: 3.0, (55.0, "whole-range", "gamma <= 6 at every speed up to 55 m/s")),
        (lambda u: 8.0, (None, "none", "gamma above 6 already at 55 m/s")),
        (lambda u: None, (None, "none", "gamma above 6 already at 55 m/s")),
    ],
)
def test_a_grid_of_one_speed(gamma, expected):
    for full_grid in (False, True):
        search = LimitSearch([55.0], TARGET, 0.1, full_grid=full_grid)
        asked = drive(search, gamma)
        assert asked == [(55.0, True)]
        assert search.answer() == expected == limit_speed([55.0], [gamma(55.0)], TARGET)
        assert search.evaluated() == [55.0]


# --------------------------------------------------------------------------
# 2. probe_design on real fe designs
# --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small():
    """The 2400 m bridge with four aerodynamic modes: a design takes about 0.1 s."""
    return load_session("long-span-2400", ["analysis.aero_modes=4"])[0]


#: 3 flaps cross gamma = 6 near 58.7 m/s (gamma 5.68 at 58, 6.90 at 62):
#: 57 is decided by gamma_design <= 6, 63 by gamma_min > 6, 58.7-60 need the index.
PROBE_SPEEDS = [57.0, 58.6, 58.7, 60.0, 63.0]


def test_probe_verdicts_do_not_depend_on_measuring_and_respect_the_bounds(small):
    request = design_request(small, design="fe", flaps=3, order=None)
    assert limit_search.bound_applies(request)
    sweep = robust_sweep(small, design="fe", flaps=3, order=None, speeds=PROBE_SPEEDS)
    decided = {"bound pass": 0, "bound fail": 0, "index": 0}
    for u, swept in zip(PROBE_SPEEDS, sweep.gamma, strict=True):
        measured = probe_design(small, request, u, TARGET, measure=True)
        quick = probe_design(small, request, u, TARGET, measure=False)
        assert measured.by == "index" and measured.gamma is not None
        assert measured.passes == quick.passes == (swept <= TARGET)
        assert measured.gamma == pytest.approx(swept, rel=1e-9)  # the sweep's index
        assert measured.gamma_min <= measured.gamma <= measured.gamma_design * (1 + 1e-9)
        assert quick.gamma_min == pytest.approx(measured.gamma_min, rel=1e-9)
        if quick.by == "bound":
            assert quick.gamma is None
            if quick.passes:
                assert measured.gamma <= quick.gamma_design <= TARGET
                decided["bound pass"] += 1
            else:
                assert measured.gamma >= quick.gamma_min > TARGET
                decided["bound fail"] += 1
        else:
            assert quick.gamma == pytest.approx(measured.gamma, rel=1e-9)
            assert quick.gamma_min <= TARGET < quick.gamma_design
            decided["index"] += 1
        assert measured.elements and measured.elements == quick.elements
    assert all(decided.values()), decided  # each way of deciding was exercised


def test_a_reduced_controller_is_always_measured(small):
    request = design_request(small, design="fe", flaps=3, order=20)
    assert not limit_search.bound_applies(request)
    quick = probe_design(small, request, 57.0, TARGET, measure=False)
    assert quick.by == "index" and quick.gamma is not None
    assert quick.passes == (quick.gamma <= TARGET)


# --------------------------------------------------------------------------
# 3. layout_study
# --------------------------------------------------------------------------

LAYOUT_SPEEDS = [50.0 + 2.0 * i for i in range(13)]  # 50:74:2
LAYOUT = {"speeds": LAYOUT_SPEEDS, "target_gamma": TARGET, "design": "fe", "order": None}


@pytest.fixture(scope="module")
def searched(small):
    return layout_study(small, [3, 5], resolution=0.25, workers=1, **LAYOUT)


@pytest.fixture(scope="module")
def full(small):
    return layout_study(small, [3, 5], resolution=0.25, workers=1, full_grid=True, **LAYOUT)


def test_layout_study_does_not_depend_on_the_workers(small, searched):
    two = layout_study(small, [3, 5], resolution=0.25, workers=2, **LAYOUT)
    one, other = searched.to_dict(), two.to_dict()
    assert one.pop("timings")["designs"] == other.pop("timings")["designs"]
    assert one == other


def test_the_search_agrees_with_the_full_grid_and_designs_less(searched, full):
    """The 5-flap gamma of this model dips from 4.277 at 62 m/s to 4.242 at 64 m/s
    (the full grid shows it): the search sees it and designs every grid speed."""
    assert searched.timings["designs"] < full.timings["designs"]
    fell_back = []
    for row, grid_row in zip(searched.rows, full.rows, strict=True):
        assert row.count == grid_row.count
        assert grid_row.evaluated == LAYOUT_SPEEDS
        for u, g in zip(LAYOUT_SPEEDS, row.gamma, strict=True):
            full_g = grid_row.gamma[LAYOUT_SPEEDS.index(u)]
            if u in row.evaluated:
                assert g == pytest.approx(full_g, rel=1e-9)
            else:
                assert g is None
        noted = [n for n in searched.notes if n.startswith(f"{row.count} flaps: ")]
        if len(row.evaluated) == len(LAYOUT_SPEEDS):
            fell_back.append(row.count)
            assert len(noted) == 1 and "not monotone" in noted[0]
            seen = [g for g in grid_row.gamma if g is not None]
            assert any(b < a for a, b in itertools.pairwise(seen))
        else:
            assert noted == []
        # the bracket of the crossing on the full grid
        good = [g is not None and g <= TARGET for g in grid_row.gamma]
        first_bad = good.index(False)
        assert first_bad > 0 and grid_row.limit_kind == "interpolated"
        low, high = LAYOUT_SPEEDS[first_bad - 1], LAYOUT_SPEEDS[first_bad]
        assert row.limit_kind == "bisection"
        assert low <= row.limit_speed < high
        assert low <= grid_row.limit_speed <= high
        passes = {p["speed"]: p["passes"] for p in row.probes}
        assert all(passes[u] for u in passes if u <= row.limit_speed)
        assert any(not passes[u] for u in passes if u <= row.limit_speed + 0.25 + 1e-9)
    assert fell_back == [5]  # 3 flaps fail at 60 m/s, below the dip
    assert full.notes == []


def test_cancel_stops_a_layout_study_and_leaves_no_process(small):
    cancel = threading.Event()
    fired: list[float] = []

    def progress(done: int, total: int, text: str) -> None:
        if "flaps: fe design at" in text and not fired:
            fired.append(time.perf_counter())
            cancel.set()

    with pytest.raises(Cancelled):
        layout_study(
            small,
            [3, 5, 7],
            speeds=[40.0 + 1.0 * i for i in range(41)],
            target_gamma=TARGET,
            workers=2,
            progress=progress,
            cancel=cancel,
        )
    latency = time.perf_counter() - fired[0]
    assert latency < 2.0, latency
    assert multiprocessing.active_children() == []


# --------------------------------------------------------------------------
# 4. DesignPool
# --------------------------------------------------------------------------


def cube(x: int) -> int:
    return x**3


def refuse(x: int) -> int:
    raise ValueError(f"no design for {x}")


def pool_results(workers: int) -> list[int]:
    with DesignPool(workers) as pool:
        futures = {pool.submit(cube, x): x for x in range(7)}
        out: dict[int, int] = {}
        pending = set(futures)
        while pending:
            done = pool.completed(pending)
            for f in done:
                out[futures[f]] = f.result()
            pending -= done
    return [out[x] for x in range(7)]


@pytest.mark.parametrize("workers", [1, 2])
def test_the_pool_gives_the_same_results_and_raises_the_function_s_error(workers):
    assert pool_results(workers) == [x**3 for x in range(7)]
    with DesignPool(workers) as pool:
        future = pool.submit(refuse, 4)
        assert pool.completed([future]) == {future}
        with pytest.raises(ValueError, match="no design for 4"):
            future.result()
    assert multiprocessing.active_children() == []


def pool_in_daemon(queue) -> None:
    try:
        queue.put(pool_results(2))
    except Exception as exc:  # the parent reads the failure
        queue.put(repr(exc))


def test_a_pool_of_two_runs_inside_a_daemonic_process():
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    job = context.Process(target=pool_in_daemon, args=(queue,), daemon=True)
    job.start()
    try:
        assert queue.get(timeout=30) == [x**3 for x in range(7)]
    finally:
        job.join(timeout=10)
    assert job.exitcode == 0
    assert multiprocessing.active_children() == []


def test_flaptui_workers_caps_the_default_processes(monkeypatch):
    from core.control.pool import default_workers

    monkeypatch.delenv("FLAPTUI_WORKERS", raising=False)
    cores = default_workers()
    monkeypatch.setenv("FLAPTUI_WORKERS", "1")
    assert default_workers() == 1
    monkeypatch.setenv("FLAPTUI_WORKERS", str(cores + 5))
    assert default_workers() == cores  # a cap, never more than the cores
    for ignored in ("0", "-2", "two", ""):
        monkeypatch.setenv("FLAPTUI_WORKERS", ignored)
        assert default_workers() == cores
