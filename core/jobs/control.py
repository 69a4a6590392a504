"""The control jobs: robust designs over wind speed, the controller map, the
flap-layout study and the time simulations.

Every design choice a request leaves out comes from the session, through one
rule: the request's value if given, else the session key it stands for
(`core.jobs.request`).  The robust design and the controller map follow
``control.design``, the layout study ``control.layout_design`` and the
simulation ``simulation.design`` (both ``"fe"`` by default: a layout study
needs a bridge design, and the paper simulates the full bridge).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from core.errors import InputError, Problem
from core.jobs.request import Request, Resolved, option
from core.progress import Phases, Progress, check_cancel
from core.result import Result
from core.session import Session, Spec, check_outputs_in

if TYPE_CHECKING:
    from core.control import GivenController


@dataclass(frozen=True, kw_only=True)
class DesignChoices(Request):
    """The design choices shared by every control job."""

    flaps: int | None = option(
        key="flaps.count", also={"flaps.coverage": None}, doc="number of flapped elements"
    )
    coverage: float | None = option(key="flaps.coverage", doc="fraction of the main span")
    gamma_factor: float | None = option(key="control.gamma_factor", doc="gamma / gamma_min")
    order: int | str | None = option(key="control.order", doc="reduced order, or none")

    exclusive = (("flaps", "coverage"),)


def design_arguments(
    s: Session, design: str, request: DesignChoices | None = None
) -> dict[str, Any]:
    """The engine's design arguments, every one resolved from the session `s`.

    A flap count or coverage the request gave is passed on as well (it is
    already in `s`), so the engine can say when a design does not use it.
    """
    out = {"design": design, "gamma_factor": s.control.gamma_factor, "order": s.control.order}
    return out | ({} if request is None else flap_arguments(s, request))


def flap_arguments(s: Session, request: DesignChoices) -> dict[str, Any]:
    """The flap count or coverage the request gave (already in `s`), to pass on."""
    out: dict[str, Any] = {}
    if request.flaps is not None:
        out["flaps"] = s.flaps.count
    if request.coverage is not None:
        out["coverage"] = s.flaps.coverage
    return out


#: The feedback signs of a controller file (`core.control.controller_file`).
FEEDBACK_CHOICES = ("positive", "negative")


@dataclass(frozen=True, kw_only=True)
class ControllerChoices(DesignChoices):
    """The design choices, and a controller from a file that replaces the design.

    The file (``.mat`` or ``.npz``, ``docs/controller-files.md``) is read
    and matched to each speed's plant by signal name; ``feedback`` says its
    sign when the file does not (``positive``: ``u = K y``, ours;
    ``negative``: ``u = -K y``, applied as ``-K``).  The design then only
    chooses the plant (the section for ``section``, the bridge otherwise).
    """

    controller: str | None = option(
        spec=Spec(kind="str"),
        doc="state-space controller file (.mat or .npz) evaluated instead of the design",
        reads="the controller file",
    )
    feedback: str | None = option(
        spec=Spec(kind="choice", choices=FEEDBACK_CHOICES),
        doc="the controller file's feedback sign when it does not state it: "
        "positive (u = K y) or negative (u = -K y)",
    )


def given_of(resolved: Resolved) -> GivenController | None:
    """The controller file of a resolved `ControllerChoices`, read and its sign settled.

    ``None`` without ``controller``; `InputError` naming ``controller`` or
    ``feedback`` (`core.control.given_controller`).
    """
    from core.control import given_controller

    options = resolved.options
    return given_controller(options["controller"], options["feedback"])


#: The controller's frequency responses and magnitude map against its design, in time
#: (measured on the Great Belt at 48-192 plant states since issue 18's cheaper
#: designs: 1.2-2.9 for fe, whose controller has the plant's states; 0.3-1.8 for the
#: diagonal's few; 0.3-0.4 for the section's).
RESPONSES = {"fe": 2.0, "diagonal": 0.8, "section": 0.4}


def workers_option() -> Any:
    """The ``workers`` option of the commands that design at many speeds."""
    return option(
        spec=Spec(kind="int", ge=1, le=1024),
        doc="processes designing in parallel (default: one per core)",
    )


def resolution_option() -> Any:
    """The ``resolution`` option of the commands that search a limit speed."""
    return option(
        spec=Spec(kind="float", unit="m/s", ge=0.001, le=10),
        doc="bisection resolution of each limit speed (default 0.1 m/s)",
    )


@dataclass(frozen=True, kw_only=True)
class RobustRequest(ControllerChoices):
    """Glover-McFarlane designs over wind speed (`flaptui robust`, F9)."""

    design: str | None = option(key="control.design", doc="controller design")
    speeds: str | None = option(key="control.speeds", doc="wind speeds")
    export_dir: str | None = option(
        spec=Spec(kind="str"), doc="folder for the plant and controller files"
    )
    workers: int | None = workers_option()


def robust(
    session: Session,
    request: RobustRequest,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
):
    from core.control import robust_sweep

    resolved = request.resolve(session)
    s = resolved.session
    given = given_of(resolved)
    export_dir = resolved.options["export_dir"]
    if export_dir is not None and given is not None:
        # the export would replace a controller file read from the same folder
        names = robust_export_names(session, request)
        check_outputs_in(export_dir, names, request.input_files(), "export_dir")
    return robust_sweep(
        s,
        speeds=s.control.speeds.values(),
        export_dir=export_dir,
        controller=given,
        workers=resolved.options["workers"],
        progress=progress,
        cancel=cancel,
        **design_arguments(s, s.control.design, request),
    )


def robust_export_names(session: Session, request: RobustRequest) -> list[str]:
    """The files `robust` would write into ``export_dir`` (to check them before it runs)."""
    from core.control import EXPORT_KINDS, DesignedController
    from core.control.controller_file import EXPORT_SUFFIXES

    speeds = request.resolve(session).session.control.speeds.values()
    return [
        DesignedController.export_name(kind, u, suffix)
        for u in speeds
        for kind in EXPORT_KINDS
        for suffix in EXPORT_SUFFIXES
    ]


@dataclass(frozen=True, kw_only=True)
class ControllerRequest(DesignChoices):
    """The controller at one speed: magnitude map and main entries (paper Figs 17-18)."""

    design: str | None = option(key="control.design", doc="controller design")
    speed: float | None = option(key="control.plant_speed", doc="wind speed (m/s)")


@dataclass(frozen=True)
class ControllerResult(Result):
    """The designed controller, its magnitude map and frequency response."""

    data: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return self.data


def controller(
    session: Session,
    request: ControllerRequest,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> ControllerResult:
    from core.control import (
        controller_frequency_response,
        design_controller,
        design_cost,
        magnitude_map,
    )

    s = request.resolve(session).session
    speed = s.control.plant_speed
    design = s.control.design
    cost = design_cost(s, design)
    phases = Phases(progress, [("design", cost), ("responses", cost * RESPONSES[design])])
    phases.report("design", 0, 1, f"{design} design at {speed:g} m/s")
    check_cancel(cancel)
    designed = design_controller(s, speed, cancel=cancel, **design_arguments(s, design, request))
    phases.report("responses", 0, 1, "frequency responses and magnitude map")
    check_cancel(cancel)
    response = controller_frequency_response(designed, np.geomspace(1e-2, 1e2, 300))
    check_cancel(cancel)
    data = {
        "speed": speed,
        "design": designed.to_dict(),
        "map": magnitude_map(designed).to_dict(),
        "response": response.to_dict(),
    }
    phases.finish(f"{design} controller at {speed:g} m/s")
    return ControllerResult(data)


@dataclass(frozen=True, kw_only=True)
class LayoutRequest(Request):
    """Flap-layout study: the speed up to which each flap count keeps gamma below a target."""

    counts: str | None = option(key="control.layout_counts", doc="flap counts, e.g. 5,11,19")
    speeds: str | None = option(key="control.speeds", doc="wind speeds")
    target_gamma: float | None = option(key="control.target_gamma", doc="robustness target")
    design: str | None = option(
        key="control.layout_design", doc="controller design of the layout study"
    )
    gamma_factor: float | None = option(key="control.gamma_factor", doc="gamma / gamma_min")
    order: int | str | None = option(key="control.order", doc="reduced order, or none")
    resolution: float | None = resolution_option()
    full_grid: bool | None = option(
        spec=Spec(kind="bool"),
        doc="design at every grid speed and interpolate (the method before the search)",
    )
    workers: int | None = workers_option()


def _counts(s: Session) -> list[int]:
    counts = s.control.layout_counts
    if not counts:
        raise InputError(Problem("control.layout_counts", "give at least one flap count"))
    if any(not float(c).is_integer() for c in counts):
        raise InputError(
            Problem("control.layout_counts", f"must be whole flap counts, got {list(counts)}")
        )
    return [int(c) for c in counts]


def layout(
    session: Session,
    request: LayoutRequest,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
    partial: Callable[[dict[str, Any]], None] | None = None,
):
    """The layout study; ``partial(data)`` gets the rows done after each flap count."""
    from core.control import layout_study
    from core.control.limit_search import RESOLUTION

    resolved = request.resolve(session)
    s, o = resolved.session, resolved.options
    return layout_study(
        s,
        _counts(s),
        speeds=s.control.speeds.values(),
        target_gamma=s.control.target_gamma,
        resolution=o["resolution"] or RESOLUTION,
        full_grid=bool(o["full_grid"]),
        workers=o["workers"],
        progress=progress,
        cancel=cancel,
        partial=partial,
        **design_arguments(s, s.control.layout_design),
    )


@dataclass(frozen=True, kw_only=True)
class SimulationRequest(ControllerChoices):
    """Open- and closed-loop response from an initial twist (`flaptui simulate`, F10)."""

    speeds: str | None = option(key="simulation.speeds", doc="wind speeds (m/s)")
    design: str | None = option(key="simulation.design", doc="controller design")
    duration: float | None = option(key="simulation.duration", doc="simulated time (s)")


@dataclass(frozen=True)
class SimulationsResult(Result):
    """One `core.simulation.SimulationResult` per wind speed."""

    speeds: list[float]
    runs: list[Any]

    def to_dict(self) -> dict[str, Any]:
        return {"speeds": self.speeds, "runs": [r.to_dict() for r in self.runs]}


def simulation(
    session: Session,
    request: SimulationRequest,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> SimulationsResult:
    from core.simulation import simulate, simulation_cost

    resolved = request.resolve(session)
    s = resolved.session
    given = given_of(resolved)
    speeds = [float(u) for u in s.simulation.speeds]
    if not speeds:
        raise InputError(Problem("simulation.speeds", "give at least one wind speed"))
    choices = design_arguments(s, s.simulation.design, request)
    steps = max(1, round(s.simulation.duration / s.simulation.time_step))
    each = sum(simulation_cost(s, s.simulation.design, steps))
    phases = Phases(progress, [(f"speed {i}", each) for i in range(len(speeds))])
    runs = []
    for i, speed in enumerate(speeds):
        check_cancel(cancel)
        step = phases.part(f"speed {i}", f"U = {speed:g} m/s: ")
        if given is None:
            run = simulate(
                s, speed, duration=s.simulation.duration, progress=step, cancel=cancel, **choices
            )
        else:
            run = _simulate_given(s, given, speed, choices, step, cancel)
        runs.append(run)
    phases.finish(f"{len(speeds)} speeds simulated")
    return SimulationsResult(speeds=speeds, runs=runs)


def _simulate_given(
    s: Session,
    given: GivenController,
    speed: float,
    choices: dict[str, Any],
    step: Progress | None,
    cancel: threading.Event | None,
) -> Any:
    """One speed's simulation with the controller from a file in place of the design.

    The design is replaced at the level of `core.control.design_at` (the
    plant of ``choices``, the file's controller matched to it) and the loop is
    simulated by `core.simulation.simulate_designed`, the simulation of a
    controller the caller already has; returns its `SimulationResult`.
    """
    from core.control import design_at, design_request
    from core.simulation import simulate_designed

    check_cancel(cancel)
    if step:
        step(0, 1, f"{given.name} at {speed:g} m/s")
    request = design_request(s, controller=given, **choices)
    designed = design_at(s, request, speed, cancel=cancel)
    check_cancel(cancel)
    run = simulate_designed(s, designed, duration=s.simulation.duration, cancel=cancel)
    if step:
        step(1, 1, f"simulated at {speed:g} m/s")
    return run
