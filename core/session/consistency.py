"""Checks across the blocks of a session: what the engine would refuse, found on load.

A session whose values are each in range may still ask for something no
analysis can build: more flapped elements than the main span has, flaps so
wide that no deck is left or that a hinge lies past mid-chord.  These checks
involve keys of several blocks, so they run on the whole `Session`
(`Session.cross_checks`) and every face that validates a session (the app's
forms, the CLI, a request, a study point) refuses it before anything runs,
naming the key to change (`Session.cross_checks` passes its blocks to
`flap_problems`).  The engine keeps its own checks for the values
it is given directly (an explicit flap count, a layout study's counts),
with the same message (`core.session.model_size.flap_count_problem`).
"""

from __future__ import annotations

from core.errors import Problem
from core.session.aerodynamics import Flaps
from core.session.bridge import Bridge, Section
from core.session.model_size import flap_count_problem, main_span_elements
from core.session.settings import Control
from core.session.spec import format_number


def flap_problems(
    bridge: Bridge, section: Section | None, flaps: Flaps, control: Control
) -> list[Problem]:
    """The flaps against the deck: widths against each half chord, count against the mesh.

    The blocks of one session: `section` may be None (derived from the bridge).
    A modal bridge (``bridge.model = "modal"``) has its mesh and half chord in
    its file, which a session check does not read: the plant checks the count
    and the widths against them when it is built (`core.plant.elements`).
    """
    problems = _width_problems(bridge, section, flaps)
    if bridge.model == "modal":
        return problems
    if flaps.coverage is None:  # a coverage is a fraction of the main span: it always fits
        problem = flap_count_problem(
            "flaps.count", flaps.count, bridge.spans, bridge.element_length
        )
        if problem is not None:
            problems.append(problem)
    n_main = main_span_elements(bridge.spans, bridge.element_length)
    largest = max(control.layout_counts, default=0)
    problem = flap_count_problem(
        "control.layout_counts", int(largest), bridge.spans, bridge.element_length
    )
    if largest > n_main and problem is not None:
        problems.append(Problem(problem.path, "each count " + problem.message))
    return problems


def _width_problems(bridge: Bridge, section: Section | None, flaps: Flaps) -> list[Problem]:
    """Flap widths that leave no deck, or put a hinge past mid-chord.

    The half chords are the bridge's (the bridge plant) and, when given, the
    section's (the section plant, ``section.half_chord``).  With integral
    flaps both flaps lie inside the chord ``2 b``; flaps that extend the chord
    move the hinges outwards, and only a flap wider than the other by more
    than ``2 b`` puts its hinge past mid-chord.
    """
    chords = []
    if bridge.girder is not None:
        chords.append(("bridge.girder.half_chord", bridge.girder.half_chord))
    if section is not None and section.half_chord is not None:
        chords.append(("section.half_chord", section.half_chord))
    return flap_width_problems(chords, flaps)


def flap_width_problems(chords: list[tuple[str, float]], flaps: Flaps) -> list[Problem]:
    """`_width_problems` for the half chords ``[(what, b), ...]`` given (m).

    Also the plant's check of a modal bridge's half chord (from its file).
    """
    lead, trail = flaps.lead_width, flaps.trail_width
    for key, b in chords:
        if flaps.integral and lead + trail >= 2 * b:
            return [
                Problem(
                    "flaps.trail_width",
                    f"flaps of {format_number(lead + trail)} m leave no deck in a "
                    f"{format_number(2 * b)} m chord ({key} {format_number(b)} m); "
                    f"lead_width + trail_width must be < {format_number(2 * b)}",
                )
            ]
        for name, width, other in (("lead_width", lead, trail), ("trail_width", trail, lead)):
            reach = (
                b if flaps.integral else 2 * b + other
            )  # the width at which the hinge is mid-chord
            if width >= reach:
                words = (
                    f"{key} {format_number(b)} m"
                    if flaps.integral
                    else f"2 {key} + the other flap, {format_number(2 * b)} + "
                    f"{format_number(other)} m"
                )
                return [
                    Problem(
                        f"flaps.{name}",
                        f"must be < {format_number(reach)} m ({words}): a wider flap puts "
                        f"its hinge past mid-chord, got {format_number(width)}",
                    )
                ]
    return []


__all__ = ["flap_problems", "flap_width_problems"]
