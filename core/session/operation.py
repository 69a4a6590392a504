"""The blocks of the whole-storm operation: the scheduled controller
(`Schedule`, ``control.schedule``), the storm of the time simulation (`Storm`,
``storm``) and the limits of the operating envelope (`Envelope`, ``envelope``).

Method, defaults and their sources: ``docs/method-schedule.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise
from typing import Any, ClassVar

from core.errors import Problem
from core.session.spec import Params, format_number, param


def _ascending(path: str, speeds: tuple[float, ...] | None) -> list[Problem]:
    """``speeds`` strictly ascending (None: no problem; the count is the key's `Spec`'s)."""
    if speeds is None:
        return []
    if any(b <= a for a, b in pairwise(speeds)):
        shown = ", ".join(format_number(s) for s in speeds)
        return [Problem(path, f"must be strictly ascending, got [{shown}]")]
    return []


@dataclass(frozen=True, kw_only=True)
class Schedule(Params):
    """One controller for every wind speed: observer-form designs interpolated in the
    estimated mean wind."""

    path: ClassVar[str] = "control.schedule"

    speeds: tuple[float, ...] | None = param(
        None,
        kind="floats",
        unit="m/s",
        doc="design speeds of the scheduled controller",
        gt=0,
        le=1000,
        min_items=2,
        nullable=True,
        null_means="every `spacing` m/s from below 0.75 x the open-loop flutter speed up "
        "to the highest speed where gamma_min <= max_gamma",
    )
    spacing: float = param(
        4.0, kind="float", unit="m/s", doc="spacing of the default design speeds", gt=0, le=100
    )
    max_gamma: float = param(
        10.0,
        kind="float",
        doc="the default design speeds end where the optimal index gamma_min passes this",
        gt=1,
        le=1e6,
    )
    checks: int = param(
        3,
        kind="int",
        doc="frozen-speed checks between neighbouring design speeds",
        ge=1,
        le=50,
    )
    max_designs: int = param(
        24,
        kind="int",
        doc="most design speeds once the schedule is refined where a check fails",
        ge=2,
        le=200,
    )
    refine_gamma: float = param(
        1.25,
        kind="float",
        doc="a design speed is added where the scheduled index passes this times the "
        "index interpolated (geometrically) between the two neighbouring designs'",
        ge=1,
        le=100,
    )
    filter_s: float = param(
        30.0,
        kind="float",
        unit="s",
        doc="time constant of the first-order low-pass that estimates the mean wind "
        "from the measured wind",
        gt=0,
        le=3600,
    )

    def cross_checks(self) -> list[Problem]:
        return _ascending(f"{self.path}.speeds", self.speeds)


@dataclass(frozen=True, kw_only=True)
class Storm(Params):
    """The storm of the time simulation: the mean wind ramps up, then holds."""

    path: ClassVar[str] = "storm"

    start_speed: float = param(
        40.0, kind="float", unit="m/s", doc="mean wind at the start", gt=0, le=1000
    )
    end_speed: float | None = param(
        None,
        kind="float",
        unit="m/s",
        doc="mean wind at the end of the ramp",
        gt=0,
        le=1000,
        nullable=True,
        null_means="the highest design speed of the schedule",
    )
    ramp_s: float = param(
        600.0, kind="float", unit="s", doc="duration of the ramp", ge=0, le=36000
    )
    duration_s: float | None = param(
        None,
        kind="float",
        unit="s",
        doc="simulated time (the mean holds after the ramp)",
        gt=0,
        le=36000,
        nullable=True,
        null_means="the ramp's duration",
    )
    scheduled: bool = param(
        True,
        kind="bool",
        doc="the scheduled controller (false: one controller, designed at the storm's "
        "highest mean wind, from the start)",
    )
    diverged_deg: float = param(
        10.0,
        kind="float",
        unit="deg",
        doc="pitch at mid-span beyond which a loop counts as diverged (its march stops): "
        "no deck survives it, and no linear model holds there",
        gt=0,
        le=90,
    )

    @classmethod
    def schema_conditions(cls) -> list[dict[str, Any]]:
        """`cross_checks` as the JSON Schema states it: no ramp needs a duration."""
        return [
            {
                "if": {"properties": {"ramp_s": {"maximum": 0}}, "required": ["ramp_s"]},
                "then": {
                    "required": ["duration_s"],
                    "properties": {"duration_s": {"type": "number"}},
                },
            }
        ]

    def cross_checks(self) -> list[Problem]:
        if self.duration_s is None and self.ramp_s <= 0:
            return [Problem(f"{self.path}.duration_s", "must be set when storm.ramp_s is 0")]
        return []


@dataclass(frozen=True, kw_only=True)
class Envelope(Params):
    """The limits of the operating envelope: what a design must meet at a mean wind speed."""

    path: ClassVar[str] = "envelope"

    speeds: tuple[float, ...] | None = param(
        None,
        kind="floats",
        unit="m/s",
        doc="mean wind speeds assessed",
        gt=0,
        le=1000,
        min_items=1,
        nullable=True,
        null_means="15 speeds from the schedule's lowest design speed to its highest",
    )
    max_gamma: float = param(
        4.0,
        kind="float",
        doc="largest robustness index (4: a quarter of the coprime factors may be uncertain)",
        gt=1,
        le=1e6,
    )
    delay_factor: float = param(
        2.0,
        kind="float",
        doc="the delay margin must be at least this times actuator.delay_s, plus the floor",
        ge=0,
        le=1000,
    )
    delay_floor_s: float = param(
        0.02,
        kind="float",
        unit="s",
        doc="delay margin required on top of delay_factor x actuator.delay_s",
        ge=0,
        le=10,
    )
    failures: bool = param(
        True,
        kind="bool",
        doc="require a stable loop with any single flap pair stuck or pitch sensor lost",
    )

    def cross_checks(self) -> list[Problem]:
        return _ascending(f"{self.path}.speeds", self.speeds)


__all__ = ["Envelope", "Schedule", "Storm"]
