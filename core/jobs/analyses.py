"""The analysis jobs: natural modes, stability and the control plant.

Each job is a request (`core.jobs.request`) and a runner
``run(session, request, progress=None, cancel=None)`` that resolves the
request against the session once and calls the stage's own analysis.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING

from core.jobs.request import Request, option
from core.progress import Progress, check_cancel
from core.session import Session, Spec

if TYPE_CHECKING:
    from core.plant import PlantResult
    from core.stability import StabilityResult
    from core.structure import ModesResult


@dataclass(frozen=True, kw_only=True)
class ModesRequest(Request):
    """Natural modes (`flaptui modes`, F5)."""

    count: int | None = option(key="analysis.mode_count", doc="modes reported of each kind")
    export: str | None = option(
        spec=Spec(kind="str"),
        doc="also write the modal model (analysis.aero_modes of each kind) to this file",
    )


def modes(
    session: Session,
    request: ModesRequest,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> ModesResult:
    """The natural modes; with ``export`` the modal model is also written to that file
    (``docs/modal-format.md``, atomically: a failed write leaves what was there)."""
    from core.structure import run_modes

    resolved = request.resolve(session)
    s = resolved.session
    result = run_modes(s, s.analysis.mode_count, progress=progress, cancel=cancel)
    target = resolved.options["export"]
    if target is not None:
        from core.structure.deck import exported_model
        from core.structure.modal_file import write_modal_file

        write_modal_file(exported_model(s), target)
    return result


def modal_file_schema() -> dict:
    """The JSON Schema of a modal-model file (`core.structure.modal_file.modal_schema`)."""
    from core.structure.modal_file import modal_schema

    return modal_schema()


@dataclass(frozen=True, kw_only=True)
class StabilityRequest(Request):
    """Flutter and divergence along a wind-speed sweep (`flaptui stability`, F6)."""

    model: str | None = option(key="analysis.model", doc="model of the stability analysis")
    theory: str | None = option(key="aero.theory", doc="aerodynamic theory")
    speeds: str | None = option(key="analysis.speeds", doc="wind speeds")
    cross_check: bool | None = option(
        spec=Spec(kind="bool"), doc="p-k and modal-truncation checks of each speed (default true)"
    )


def stability(
    session: Session,
    request: StabilityRequest,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> StabilityResult:
    from core.stability import run_stability

    resolved = request.resolve(session)
    check = resolved.options["cross_check"]
    return run_stability(
        resolved.session,
        progress=progress,
        cancel=cancel,
        cross_check=True if check is None else check,
    )


@dataclass(frozen=True, kw_only=True)
class PlantRequest(Request):
    """The open-loop flap plant at one speed (`flaptui plant`, F7)."""

    speed: float | None = option(key="control.plant_speed", doc="wind speed (m/s)")
    model: str | None = option(
        spec=Spec(kind="choice", choices=("fe", "section")), doc="plant model (default fe)"
    )
    input: str | None = option(
        spec=Spec(kind="str"), doc="input of the frequency response, name or index (default 0)"
    )
    output: str | None = option(
        spec=Spec(kind="str"), doc="output of the frequency response, name or index (default 0)"
    )
    export: str | None = option(
        spec=Spec(kind="str"), doc="write the plant to this .npz or .mat file"
    )


def _channel(text: str | None) -> str | int:
    """A channel given as text: an index when it is all digits, else a name."""
    if text is None:
        return 0
    return int(text) if text.strip().isdigit() else text


def plant(
    session: Session,
    request: PlantRequest,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> PlantResult:
    from core.plant import run_plant

    resolved = request.resolve(session)
    s, o = resolved.session, resolved.options
    check_cancel(cancel)
    return run_plant(
        s,
        s.control.plant_speed,
        model=o["model"] or "fe",
        input=_channel(o["input"]),
        output=_channel(o["output"]),
        export=o["export"],
    )
