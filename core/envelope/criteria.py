"""The envelope's criteria, their limits, and the verdict along the wind speed.

Every criterion is read at each assessed mean wind speed ``U`` as a `Reading`
(value, verdict, reason) and judged against one limit from the session
(`limits`):

==================  =========  ========  ==========================================
criterion           unit       rule      limit
==================  =========  ========  ==========================================
``stable``          1/s        at most   0: the largest real part of the closed
                                         loop's poles must be negative (strictly,
                                         `core.control.robustness.stable_spectrum`)
``gamma``                      at most   ``envelope.max_gamma``
``delay_margin``    s          at least  ``envelope.delay_factor`` x
                                         ``actuator.delay_s`` + ``envelope.delay_floor_s``
``flap_angle``      deg        at most   ``actuator.max_angle_deg``
``flap_rate``       deg/s      at most   ``actuator.max_rate_deg_s`` (null: no limit,
                                         always met)
``single_failure``  cases      at most   0 unstable single failures
                                         (only with ``envelope.failures``)
==================  =========  ========  ==========================================

A criterion that cannot be evaluated at a speed (the loop is unstable, so its
index, margins and buffeting response do not exist; a numerical failure)
fails there, with its reason (`not_evaluated`).

The verdict (`envelope_limit`): ``speed_limit`` is the highest assessed speed
up to which, from the lowest, every criterion holds; ``limited_by`` the
criterion failing first at the next speed (a criterion that failed on its
own value before one that was not evaluated), or ``"range"`` when every
criterion holds at every speed (the true limit is higher).

Each reading also has a normalised ``margin`` for the chart (`margin`):
``(limit - value) / limit`` for "at most", ``(value - limit) / value`` for
"at least" (1 for an unbounded value: any delay), so both are 1 at best, 0 on
the limit and negative outside it; clipped to ``[-1, 1]`` (the value keeps
the number).  ``stable`` and ``single_failure`` are verdicts, +1 or -1;
``null`` where not evaluated or without a limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from core.jsonsafe import finite_or_none
from core.result import Result
from core.session import Session

#: The criteria in the order they are computed and reported.
CRITERIA = ("stable", "gamma", "delay_margin", "flap_angle", "flap_rate", "single_failure")

#: ``limited_by`` when every criterion holds at every assessed speed.
RANGE = "range"


@dataclass(frozen=True)
class Limit:
    """One criterion's limit and how to read it.

    Attributes
    ----------
    name : str
        One of `CRITERIA`.
    unit : str
        Unit of the values and the limit (``""``: dimensionless).
    rule : str
        ``"at most"`` or ``"at least"``.
    limit : float or None
        ``None``: no limit (every value meets it).
    label : str
        What the value is, for the reasons ("peak", "robustness index").
    source : str
        The session keys that set the limit, for the reasons.
    verdict : bool
        The margin is the verdict, +1 or -1 (`margin`).
    """

    name: str
    unit: str
    rule: str
    limit: float | None
    label: str
    source: str
    verdict: bool = False

    def show(self, value: float) -> str:
        """``value`` with its unit, for a reason."""
        unit = f" {self.unit}" if self.unit else ""
        return f"{value:.4g}{unit}"

    def holds(self, value: float) -> bool:
        """``value`` meets the limit (always without one)."""
        if self.limit is None:
            return True
        return value <= self.limit if self.rule == "at most" else value >= self.limit

    def judge(self, value: float) -> Reading:
        """The `Reading` of a computed value: the verdict, and why when it fails."""
        if self.holds(value):
            return Reading(value, True)
        sign = ">" if self.rule == "at most" else "<"
        reason = f"{self.label} {self.show(value)} {sign} {self.show(self.limit)} ({self.source})"
        return Reading(value, False, reason)


@dataclass(frozen=True)
class Reading:
    """One criterion at one speed.

    ``value`` in the criterion's unit (``math.inf`` for an unbounded delay
    margin; ``None`` when not evaluated); ``ok`` the verdict; ``reason``
    why it fails, or what the user should know when it holds (``None``:
    nothing to say); ``evaluated`` False when the value could not be
    computed (the criterion then fails, unless it has no limit).
    """

    value: float | None
    ok: bool
    reason: str | None = None
    evaluated: bool = True


def not_evaluated(limit: Limit, why: str) -> Reading:
    """The `Reading` of a criterion that cannot be computed: failed, with ``why``
    (held only when it has no limit to fail)."""
    if limit.limit is None:
        return Reading(None, True, f"not evaluated ({why}); no limit", evaluated=False)
    return Reading(None, False, f"not evaluated: {why}", evaluated=False)


def limits(session: Session) -> dict[str, Limit]:
    """Every criterion's `Limit` from the session's ``envelope`` and ``actuator`` blocks,
    in the order of `CRITERIA` (``single_failure`` only with ``envelope.failures``)."""
    env, act = session.envelope, session.actuator
    delay = env.delay_factor * act.delay_s + env.delay_floor_s
    rate = act.max_rate_deg_s
    out = {
        "stable": Limit(
            "stable",
            "1/s",
            "at most",
            0.0,
            "largest real part of the closed-loop poles",
            "a stable loop",
            verdict=True,
        ),
        "gamma": Limit(
            "gamma", "", "at most", env.max_gamma, "robustness index", "envelope.max_gamma"
        ),
        "delay_margin": Limit(
            "delay_margin",
            "s",
            "at least",
            delay,
            "delay margin",
            f"envelope.delay_factor {env.delay_factor:g} x actuator.delay_s {act.delay_s:g} s "
            f"+ envelope.delay_floor_s {env.delay_floor_s:g} s",
        ),
        "flap_angle": Limit(
            "flap_angle",
            "deg",
            "at most",
            act.max_angle_deg,
            "peak",
            "actuator.max_angle_deg",
        ),
        "flap_rate": Limit(
            "flap_rate", "deg/s", "at most", rate, "peak", "actuator.max_rate_deg_s"
        ),
    }
    if env.failures:
        out["single_failure"] = Limit(
            "single_failure",
            "cases",
            "at most",
            0.0,
            "unstable single failures",
            "envelope.failures",
            verdict=True,
        )
    return out


def margin(limit: Limit, reading: Reading) -> float | None:
    """The normalised margin of a reading (module docstring); ``None`` not evaluated or
    without a limit."""
    if not reading.evaluated or reading.value is None or limit.limit is None:
        return None
    if limit.verdict:
        return 1.0 if reading.ok else -1.0
    value, bound = float(reading.value), float(limit.limit)
    if limit.rule == "at most":
        scale = abs(bound)
        raw = (bound - value) / scale if scale > 0 else (1.0 if value <= bound else -1.0)
    elif math.isinf(value):
        raw = 1.0
    elif value > 0:
        raw = (value - bound) / value
    else:
        raw = 0.0 if bound <= 0 else -1.0
    return float(min(1.0, max(-1.0, raw)))


@dataclass(frozen=True)
class Criterion(Result):
    """One criterion along the assessed speeds: its `Limit` and one `Reading` per speed."""

    limit: Limit
    readings: tuple[Reading, ...]

    def to_dict(self) -> dict[str, Any]:
        """``values, limit, ok, margin, reasons, unit, rule`` (JSON-safe)."""
        return {
            "values": [finite_or_none(r.value) for r in self.readings],
            "limit": finite_or_none(self.limit.limit),
            "ok": [bool(r.ok) for r in self.readings],
            "margin": [margin(self.limit, r) for r in self.readings],
            "reasons": [r.reason for r in self.readings],
            "unit": self.limit.unit,
            "rule": self.limit.rule,
        }


@dataclass(frozen=True)
class Verdict:
    """The envelope's limit: ``speed_limit`` (m/s or ``None``: the first speed fails),
    ``limited_by`` (a criterion, or `RANGE`), every criterion failing at the first
    failing speed (``failing``) and the sentence that explains it (``text``)."""

    speed_limit: float | None
    limited_by: str
    failing: tuple[str, ...]
    text: str


def envelope_limit(speeds: list[float], criteria: dict[str, Criterion]) -> Verdict:
    """The highest speed up to which every criterion holds, and what stops it."""
    for i, speed in enumerate(speeds):
        failed = [name for name, c in criteria.items() if not c.readings[i].ok]
        if not failed:
            continue
        # a criterion failing on its own value explains the limit; one that could not be
        # evaluated (the loop is unstable) follows from it
        own = [n for n in failed if criteria[n].readings[i].evaluated]
        order = own + [n for n in failed if n not in own]
        parts = [f"{n}: {criteria[n].readings[i].reason} at {speed:g} m/s" for n in order]
        text = "; ".join(parts)
        if i == 0:
            text += f" (the lowest speed assessed: no envelope from {speed:g} m/s)"
            return Verdict(None, order[0], tuple(order), text)
        return Verdict(speeds[i - 1], order[0], tuple(order), text)
    last = speeds[-1]
    text = (
        f"every criterion holds at every assessed speed up to {last:g} m/s: the envelope "
        "reaches at least that (assess higher speeds to find its limit)"
    )
    return Verdict(last, RANGE, (), text)


@dataclass(frozen=True)
class EnvelopeResult(Result):
    """Every criterion along the mean wind speed and the envelope they give.

    Attributes
    ----------
    speeds : list of float
        Assessed mean wind speeds (m/s), ascending: the grid speeds the
        search needed and its bisection speeds between them.
    criteria : dict of str to Criterion
        In the order of `CRITERIA` (``single_failure`` only with
        ``envelope.failures``).
    verdict : Verdict
    open_loop_limit : float or None
        The lower of the open-loop flutter and divergence speeds (m/s) of the
        design model; ``open_loop_kind`` which (``None``: neither found).
    design : str
        ``"fe"``.
    flaps : int
        Flapped elements of the design.
    schedule : ScheduledController
        The scheduled controller assessed (`core.control.schedule`).
    notes : list of str
    timings : dict
        Seconds (wall clock) per step, summed over the speeds.
    grid : list of float
        The speeds asked for (``envelope.speeds`` or the default), m/s.
    method : str
        ``"bisection"`` (the limit searched on the grid, then resolved to
        ``resolution`` m/s) or ``"full-grid"`` (every grid speed, nothing
        between).
    resolution : float or None
        The bisection's resolution (m/s); ``None`` with ``"full-grid"``.
    """

    speeds: list[float]
    criteria: dict[str, Criterion]
    verdict: Verdict
    open_loop_limit: float | None
    open_loop_kind: str | None
    design: str
    flaps: int
    schedule: Any
    notes: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    grid: list[float] = field(default_factory=list)
    method: str = "full-grid"
    resolution: float | None = None

    repr_fields = ("speeds", "speed_limit", "limited_by", "open_loop_limit", "criteria", "notes")

    @property
    def speed_limit(self) -> float | None:
        return self.verdict.speed_limit

    @property
    def limited_by(self) -> str:
        return self.verdict.limited_by

    def tables(self) -> dict[str, list[dict[str, Any]]]:
        """``criteria``: one row per speed and criterion (``speed, criterion, value,
        limit, ok, margin, reason, unit``)."""
        rows = []
        for name, c in self.to_dict()["criteria"].items():
            for i, speed in enumerate(self.speeds):
                cells = {k: c[k][i] for k in ("values", "ok", "margin", "reasons")}
                rows.append(
                    {"speed": speed, "criterion": name, "value": cells["values"]}
                    | {"limit": c["limit"], "ok": cells["ok"], "margin": cells["margin"]}
                    | {"reason": cells["reasons"], "unit": c["unit"]}
                )
        return {"criteria": rows}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (every number finite or ``None``): ``kind, speeds, criteria,
        speed_limit, limited_by, limited_by_all, limited_by_text, open_loop_limit,
        open_loop_kind, design, flaps, schedule, notes, timings, grid, method,
        resolution``."""
        return {
            "kind": "envelope",
            "speeds": [float(s) for s in self.speeds],
            "grid": [float(s) for s in self.grid or self.speeds],
            "method": self.method,
            "resolution": self.resolution,
            "criteria": {name: c.to_dict() for name, c in self.criteria.items()},
            "speed_limit": finite_or_none(self.verdict.speed_limit),
            "limited_by": self.verdict.limited_by,
            "limited_by_all": list(self.verdict.failing),
            "limited_by_text": self.verdict.text,
            "open_loop_limit": finite_or_none(self.open_loop_limit),
            "open_loop_kind": self.open_loop_kind,
            "design": self.design,
            "flaps": self.flaps,
            "schedule": self.schedule.to_dict(),
            "notes": list(self.notes),
            "timings": {k: round(v, 4) for k, v in self.timings.items()},
        }


__all__ = [
    "CRITERIA",
    "RANGE",
    "Criterion",
    "EnvelopeResult",
    "Limit",
    "Reading",
    "Verdict",
    "envelope_limit",
    "limits",
    "margin",
    "not_evaluated",
]
