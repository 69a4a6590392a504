"""The analysis blocks of a session: wind-speed ranges (`SpeedRange`,
`ControlSpeeds`), the modal and stability `Analysis`, the robust `Control`
design and the time `Simulation`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

from core.errors import Problem
from core.session.operation import Schedule
from core.session.spec import (
    LIST_PATTERN,
    MAX_RANGE_VALUES,
    RANGE_PATTERN,
    Params,
    Spec,
    block,
    format_number,
    list_numbers,
    param,
    range_parts,
    show_value,
)

#: Most speeds a range gives or a list holds.
MAX_SPEEDS = MAX_RANGE_VALUES
#: The forms of a speeds value, as messages name them.
SPEEDS_FORMS = "start:stop:step or a list of speeds like 60,65,70"


@dataclass(frozen=True, kw_only=True)
class SpeedRange(Params):
    """An inclusive range of wind speeds, start:stop:step, or a list of speeds.

    A speeds block is written as the object ``{"start", "stop", "step"}``, as
    the text ``"start:stop:step"`` (``"start:stop"``: step 1 m/s), as a list
    ``[60, 65, 70]`` or as the text ``"60,65,70"``.  A list is kept (sorted,
    without repeats) and saved as a list; ``start`` and ``stop`` are then its
    lowest and highest speed and ``step`` is not used.
    """

    path: ClassVar[str] = "analysis.speeds"
    shorthand: ClassVar[str] = f"{SPEEDS_FORMS} (m/s)"
    text_patterns: ClassVar[tuple[str, ...]] = (RANGE_PATTERN, LIST_PATTERN)

    start: float = param(0.0, kind="float", unit="m/s", doc="first wind speed", ge=0, le=1000)
    stop: float = param(100.0, kind="float", unit="m/s", doc="last wind speed", ge=0, le=1000)
    step: float = param(1.0, kind="float", unit="m/s", doc="speed step", gt=0, le=1000)
    #: The speeds of a list (None: the range); not a key of its own (the block is the list).
    listed: tuple[float, ...] | None = field(default=None, metadata={"internal": True})

    def cross_checks(self) -> list[Problem]:
        if self.listed is not None:
            return []
        if self.stop < self.start:
            return [
                Problem(
                    f"{self.path}.stop",
                    f"must be >= start ({format_number(self.start)}), "
                    f"got {format_number(self.stop)}",
                )
            ]
        if (self.stop - self.start) / self.step > MAX_SPEEDS:
            return [
                Problem(
                    f"{self.path}.step", f"gives more than {MAX_SPEEDS} speeds; use a larger step"
                )
            ]
        return []

    @classmethod
    def list_spec(cls) -> Spec:
        """A list of speeds: each within ``start``'s bounds, 1 to `MAX_SPEEDS` of them."""
        start = next(f for f in dataclasses.fields(cls) if f.name == "start").metadata["spec"]
        return dataclasses.replace(
            start, kind="floats", doc="wind speeds", min_items=1, max_items=MAX_SPEEDS
        )

    @classmethod
    def coerce(cls, raw: Any) -> Any:
        return parse_speeds(raw)

    @classmethod
    def from_dict(cls, data: Any, problems: list[Problem]) -> Any:
        if isinstance(data, list | tuple):
            speeds, error = cls.list_spec().check(list(data))
            if error:
                problems.append(Problem(cls.path, error))
                return None
            speeds = tuple(sorted(set(speeds)))
            return cls(start=speeds[0], stop=speeds[-1], listed=speeds)
        if not isinstance(data, dict):
            problems.append(Problem(cls.path, f"must be {SPEEDS_FORMS}, got {show_value(data)}"))
            return None
        return super().from_dict(data, problems)

    def to_dict(self) -> Any:
        """The object ``{"start", "stop", "step"}``, or the list of speeds."""
        return super().to_dict() if self.listed is None else list(self.listed)

    def values(self) -> list[float]:
        """The speeds: the list's, or the range's, stop included (to 1e-3 of a step)."""
        if self.listed is not None:
            return list(self.listed)
        count = math.floor((self.stop - self.start) / self.step + 1e-3) + 1
        return [round(self.start + i * self.step, 10) for i in range(count)]

    def text(self) -> str:
        """``start:stop:step``, or the list as ``60,65,70``."""
        if self.listed is not None:
            return ",".join(format_number(u) for u in self.listed)
        return f"{format_number(self.start)}:{format_number(self.stop)}:{format_number(self.step)}"


def parse_speeds(raw: Any) -> Any:
    """A speeds text as data: ``"0:100:1"`` the object, ``"60,65,70"`` a list of speeds.

    Anything else is returned unchanged (a list is a list of speeds, a mapping
    the object) for the block to check.  The texts follow `RANGE_PATTERN` and
    `LIST_PATTERN`, the patterns the JSON Schema gives.
    """
    if not isinstance(raw, str):
        return list(raw) if isinstance(raw, tuple) else raw
    parts = range_parts(raw)
    if parts is not None:
        return dict(zip(("start", "stop", "step"), parts, strict=True))
    numbers = list_numbers(raw)
    return raw if numbers is None else numbers


@dataclass(frozen=True, kw_only=True)
class ControlSpeeds(SpeedRange):
    """Wind speeds of the robust design sweeps (default 50:80:2, paper Figs 15-16)."""

    path: ClassVar[str] = "control.speeds"

    # A design needs a moving wind (the robust, layout and study designs refuse 0 m/s).
    start: float = param(50.0, kind="float", unit="m/s", doc="first wind speed", gt=0, le=1000)
    stop: float = param(80.0, kind="float", unit="m/s", doc="last wind speed", ge=0, le=1000)
    step: float = param(2.0, kind="float", unit="m/s", doc="speed step", gt=0, le=1000)


@dataclass(frozen=True, kw_only=True)
class Analysis(Params):
    """Settings of the modal and stability analyses."""

    path: ClassVar[str] = "analysis"

    speeds: SpeedRange = block(SpeedRange)
    model: str = param(
        "fe", kind="choice", choices=("fe", "section"), doc="model for the stability analysis"
    )
    mode_count: int = param(
        6,
        kind="int",
        doc="natural modes reported of each kind (vertical, torsional, lateral)",
        ge=1,
        le=500,
    )
    aero_modes: int = param(
        12,
        kind="int",
        doc="vertical and torsional modes (of each kind) in the aeroelastic bridge model",
        ge=1,
        le=500,
    )
    refine_tol: float = param(
        0.01,
        kind="float",
        unit="m/s",
        doc="tolerance of the critical-speed refinement",
        gt=0,
        le=10,
    )


@dataclass(frozen=True, kw_only=True)
class Control(Params):
    """Robust flap-control design settings."""

    path: ClassVar[str] = "control"

    design: str = param(
        "section",
        kind="choice",
        choices=("section", "diagonal", "fe"),
        doc="where the controller is designed and how it is applied",
    )
    gamma_factor: float = param(
        1.1, kind="float", doc="gamma = factor * gamma_min (1 = optimal)", ge=1, le=100
    )
    order: int | None = param(
        None,
        kind="int",
        doc="reduced controller order",
        ge=1,
        le=5000,
        nullable=True,
        null_means="no reduction",
    )
    target_gamma: float = param(
        6.0, kind="float", doc="robustness target for layout studies", gt=1, le=1e6
    )
    layout_design: str = param(
        "fe",
        kind="choice",
        choices=("fe", "diagonal"),
        doc="design used by the flap-layout study (a bridge design: the flap count matters)",
    )
    speeds: ControlSpeeds = block(ControlSpeeds)
    schedule: Schedule = block(Schedule)
    plant_speed: float = param(
        60.0,
        kind="float",
        unit="m/s",
        doc="wind speed of the plant and controller views",
        gt=0,
        le=1000,
    )
    layout_counts: tuple[float, ...] = param(
        (5.0, 7.0, 9.0, 11.0, 15.0, 19.0),
        kind="floats",
        doc="flap counts compared by the flap-layout study",
        ge=1,
        le=2000,
        min_items=1,
        whole=True,  # kept as floats: the stored values (and fingerprints) stay as they were
    )
    trail_num: tuple[float, ...] | None = param(
        None,
        kind="floats",
        doc="user compensator beta_t = K_t(s) alpha: numerator, highest power first",
        ge=-1e15,
        le=1e15,
        min_items=1,
        nullable=True,
        null_means="no user compensator",
    )
    trail_den: tuple[float, ...] | None = param(
        None,
        kind="floats",
        doc="user compensator K_t(s): denominator, highest power first",
        ge=-1e15,
        le=1e15,
        min_items=1,
        nullable=True,
        null_means="no user compensator",
    )
    lead_num: tuple[float, ...] | None = param(
        None,
        kind="floats",
        doc="user compensator beta_l = K_l(s) alpha: numerator, highest power first",
        ge=-1e15,
        le=1e15,
        min_items=1,
        nullable=True,
        null_means="no user compensator",
    )
    lead_den: tuple[float, ...] | None = param(
        None,
        kind="floats",
        doc="user compensator K_l(s): denominator, highest power first",
        ge=-1e15,
        le=1e15,
        min_items=1,
        nullable=True,
        null_means="no user compensator",
    )

    def cross_checks(self) -> list[Problem]:
        problem = compensator_problem(
            {f"{self.path}.{name}": getattr(self, name) for name in COMPENSATOR_KEYS}
        )
        return [problem] if problem else []

    @classmethod
    def schema_conditions(cls) -> list[dict[str, Any]]:
        """`compensator_problem`'s rules a JSON Schema can state: all four or none, and
        a denominator with a non-zero coefficient (every list at least one)."""
        dens = {key: {"contains": {"not": {"const": 0}}} for key in COMPENSATOR_KEYS[1::2]}
        return [
            {"properties": dens},
            *(
                {
                    "if": {"properties": {name: {"type": "array"}}, "required": [name]},
                    "then": {
                        "required": list(COMPENSATOR_KEYS),
                        "properties": {key: {"type": "array"} for key in COMPENSATOR_KEYS},
                    },
                }
                for name in COMPENSATOR_KEYS
            ),
        ]


#: The four polynomials of a user compensator (``control.*``), in `compensator_problem`'s order.
COMPENSATOR_KEYS = ("trail_num", "trail_den", "lead_num", "lead_den")


def _trimmed(values: tuple[float, ...]) -> tuple[float, ...]:
    """Polynomial coefficients without leading zeros (they carry no degree)."""
    out = list(values)
    while len(out) > 1 and out[0] == 0.0:
        out.pop(0)
    return tuple(out)


def compensator_problem(polynomials: dict[str, tuple[float, ...] | None]) -> Problem | None:
    """What is wrong with a user compensator given as its four polynomials, or None.

    `polynomials` maps the keys ``control.trail_num``, ``control.trail_den``,
    ``control.lead_num``, ``control.lead_den`` (in this order) to their
    coefficients, highest power of s first (``None``: not set).  None set is
    no compensator; otherwise all four must be set, each denominator must
    have a non-zero coefficient and each transfer function must be proper.
    """
    given = {key: value for key, value in polynomials.items() if value is not None}
    if not given:
        return None
    missing = [key for key in polynomials if key not in given]
    if missing:
        return Problem(
            missing[0],
            "the user compensator needs all four polynomials: set "
            f"{', '.join(polynomials)} (highest power of s first), or none",
        )
    keys = list(polynomials)
    for num_key, den_key in (keys[0:2], keys[2:4]):
        num, den = _trimmed(given[num_key]), _trimmed(given[den_key])
        for key, values in ((num_key, num), (den_key, den)):
            if not values or (key == den_key and values[0] == 0.0):
                return Problem(key, "must have a non-zero coefficient")
        if len(num) > len(den):
            return Problem(
                num_key,
                "the compensator must be proper (numerator degree <= denominator degree)",
            )
    return None


#: Most output steps (``simulation.duration / simulation.time_step``) a simulation takes.
MAX_SIMULATION_STEPS = 200_000


@dataclass(frozen=True, kw_only=True)
class Simulation(Params):
    """Time-simulation settings."""

    path: ClassVar[str] = "simulation"

    speeds: tuple[float, ...] = param(
        (55.0, 62.0, 70.0, 77.0),
        kind="floats",
        unit="m/s",
        doc="wind speeds simulated",
        gt=0,
        le=1000,
        min_items=1,
    )
    design: str = param(
        "fe",
        kind="choice",
        choices=("fe", "diagonal"),
        doc="controller design closed around the bridge in the simulation (a bridge design)",
    )
    duration: float = param(60.0, kind="float", unit="s", doc="simulated time", gt=0, le=3600)
    time_step: float = param(0.05, kind="float", unit="s", doc="output time step", gt=0, le=10)
    twist_deg: float = param(
        2.0, kind="float", unit="deg", doc="initial sinusoidal twist at mid-span", gt=-45, lt=45
    )
    turbulence: bool = param(
        False,
        kind="bool",
        doc="simulate under turbulent wind (the wind block) instead of from the initial twist",
    )
    seed: int = param(
        1,
        kind="int",
        doc="seed of the turbulent wind field (same seed, same wind)",
        ge=0,
        le=2**32 - 1,
    )

    def cross_checks(self) -> list[Problem]:
        problems = []
        step = f"{self.path}.time_step"
        if self.time_step > self.duration:
            problems.append(
                Problem(
                    step,
                    f"must be <= simulation.duration ({format_number(self.duration)} s), "
                    f"got {format_number(self.time_step)}",
                )
            )
        elif self.duration / self.time_step > MAX_SIMULATION_STEPS:
            problems.append(
                Problem(
                    step,
                    f"must be >= {format_number(self.duration / MAX_SIMULATION_STEPS)} s, got "
                    f"{format_number(self.time_step)}: it gives "
                    f"{math.floor(self.duration / self.time_step):,} steps in "
                    f"{format_number(self.duration)} s, and a simulation takes at most "
                    f"{MAX_SIMULATION_STEPS:,}",
                )
            )
        return problems


__all__ = [
    "COMPENSATOR_KEYS",
    "MAX_SIMULATION_STEPS",
    "MAX_SPEEDS",
    "SPEEDS_FORMS",
    "Analysis",
    "Control",
    "ControlSpeeds",
    "Simulation",
    "SpeedRange",
    "compensator_problem",
    "parse_speeds",
]
