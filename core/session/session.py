"""The whole session: `Session` (format, name, every parameter block and the stored
results) and `validate`, which builds one from plain data or lists every problem.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

from core.errors import InputError, Problem
from core.session.aerodynamics import Aero, Flaps
from core.session.bridge import Bridge, Section
from core.session.settings import Analysis, Control, Simulation
from core.session.spec import Params, block, format_number, param, show_value

FORMAT_NAME = "flaptui-session"
FORMAT_VERSION = 1


@dataclass(frozen=True, kw_only=True)
class Session(Params):
    """A whole flaptui session: parameters plus stored results."""

    path: ClassVar[str] = ""

    format: str = param(FORMAT_NAME, kind="choice", choices=(FORMAT_NAME,), doc="file format")
    version: int = param(FORMAT_VERSION, kind="int", doc="format version", ge=1, le=FORMAT_VERSION)
    name: str = param(kind="str", doc="session name")
    bridge: Bridge = block(Bridge)
    section: Section | None = block(Section, optional=True)
    aero: Aero = block(Aero)
    flaps: Flaps = block(Flaps)
    analysis: Analysis = block(Analysis)
    control: Control = block(Control)
    simulation: Simulation = block(Simulation)
    results: dict = field(default_factory=dict, metadata={"results": True})

    def cross_checks(self) -> list[Problem]:
        problems = []
        chord = 2 * self.bridge.girder.half_chord
        flaps = self.flaps.lead_width + self.flaps.trail_width
        if self.flaps.integral and flaps >= chord:
            problems.append(
                Problem(
                    "flaps.trail_width",
                    f"flaps of {format_number(flaps)} m leave no deck "
                    f"in a {format_number(chord)} m chord; "
                    f"lead_width + trail_width must be < {format_number(chord)}",
                )
            )
        if not isinstance(self.results, dict):
            problems.append(Problem("results", "must be an object"))
        return problems

    def to_dict(self) -> dict[str, Any]:
        out = super().to_dict()
        out["results"] = dict(self.results)
        return out

    def params_dict(self) -> dict[str, Any]:
        """The parameters alone (no name, no results): what results depend on."""
        out = self.to_dict()
        for key in ("format", "version", "name", "results"):
            out.pop(key)
        return out

    @classmethod
    def from_dict(cls, data: Any, problems: list[Problem]) -> Session | None:
        if isinstance(data, dict):
            version = data.get("version")
            newer = isinstance(version, int) and not isinstance(version, bool)
            if newer and version > FORMAT_VERSION:
                problems.append(
                    Problem(
                        "version",
                        f"format version {version} is newer than this flaptui reads "
                        f"({FORMAT_VERSION}); upgrade flaptui",
                    )
                )
                return None
            results = data.get("results", {})
            if not isinstance(results, dict):
                problems.append(
                    Problem("results", f"must be an object, got {show_value(results)}")
                )
                return None
        return super().from_dict(data, problems)


def validate(data: Any) -> Session:
    """Validate plain session data; raise `InputError` listing every problem."""
    problems: list[Problem] = []
    session = Session.from_dict(data, problems)
    if problems or session is None:
        raise InputError(problems or [Problem("", "invalid session")])
    return session


__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "Session",
    "validate",
]
