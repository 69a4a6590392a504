"""What each stored result depends on, and whether a stored result is still current.

A stored result is out of date when a parameter it was computed from has
changed since, and only then: changing ``flaps.count`` leaves the modal and
stability results current (neither reads it), changing
``bridge.element_length`` makes every result out of date.  `DEPENDENCIES`
lists, for each stored job (`core.jobs.JOBS` with ``stored=True``), the
parameter keys its runner reads with the job's default request (the one the
app and ``report --compute`` store); a block's key stands for every key
below it.  `result_fingerprint` hashes the values of those keys alone; the
result's record keeps it (`core.review.result_record`) and
`result_is_current` compares it with the session's.

Declaring a key a job does not read only makes its result go out of date
more often; leaving out a key it reads would show a stale result as
current.  So keys a job reads on only one of its paths are declared
(``section`` for the robust design: the section design reads it), and
``tests/core/test_dependencies.py`` perturbs every key a job does not
declare and checks that its result does not change.

The content of the files a key names (``aero.derivatives_table``, and the
modal file of ``bridge.modal_file`` with its shapes CSV) is part of the
fingerprint: a result computed from another version of the file, or from
another bridge's file at the same path, is out of date.  What the
fingerprint cannot see: options of a request that are not session keys
(the study's variations): a result computed with other ones still looks
current.

Records written before the fingerprints were per job hold the fingerprint of
every parameter (`core.session.fingerprint`).  Such a record is current while
no parameter at all has changed (then none of its own has either); after any
change it is out of date, since it cannot tell which keys it depended on,
until the result is computed again.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

from core.session import Session, field_specs, fingerprint, get_path, resolve_relative
from core.structure import modal_file_digest
from core.structure.deck import file_digest

#: Keys the control plant reads (`core.plant.build_plant`, the bridge and the
#: section plants): the structure, the flaps, the thin-aerofoil loads (the
#: plant refuses any other theory) and the modes of the aeroelastic model.
_PLANT = (
    "bridge",
    "section",
    "flaps",
    "aero.theory",
    "aero.rho",
    "aero.circulation",
    "aero.fit_order",
    "analysis.aero_modes",
    # the servo and the Padé delay are part of every plant; the limits and the
    # noise act in the time simulation only
    "actuator.bandwidth_hz",
    "actuator.damping",
    "actuator.delay_s",
    "actuator.pade_order",
)
#: Keys of the open-loop stability sweep a design starts with (thin aerofoil).
_OPEN_LOOP = ("analysis.refine_tol",)
#: The synthesis settings of every design.
_DESIGN = ("control.gamma_factor", "control.order")
#: The user compensator, swept beside the section design.
_COMPENSATOR = ("control.trail_num", "control.trail_den", "control.lead_num", "control.lead_den")
#: Every parameter block (a study point may vary any key).
_EVERYTHING = (
    "bridge",
    "section",
    "aero",
    "flaps",
    "actuator",
    "analysis",
    "control",
    "simulation",
    "wind",
    "buffeting",
    "storm",
    "envelope",
)
#: The scheduled controller: its designs, its open-loop sweep (the default design
#: speeds start below the flutter speed and it ends at 1.25 times the top design
#: speed, control.speeds.stop without given speeds) and its checks; control.order
#: only adds a note (it does not apply).
_SCHEDULE = (
    *_PLANT,
    *_OPEN_LOOP,
    *_DESIGN,
    "control.schedule",
    "control.speeds",
)

#: The parameter keys (or blocks) each stored job's result depends on.
DEPENDENCIES: dict[str, tuple[str, ...]] = {
    "modes": ("bridge", "analysis.mode_count"),
    "stability": (
        "bridge",
        "section",
        "aero",
        "analysis.model",
        "analysis.speeds",
        "analysis.aero_modes",
        "analysis.refine_tol",
    ),
    "plant": (*_PLANT, "control.plant_speed"),
    "robust": (*_PLANT, *_OPEN_LOOP, *_DESIGN, *_COMPENSATOR, "control.design", "control.speeds"),
    "controller": (*_PLANT, *_DESIGN, "control.design", "control.plant_speed"),
    # The study's counts replace flaps.count and flaps.coverage: it reads the
    # flaps' widths only (the actuator keys are the plant's).
    "layout": (
        *(key for key in _PLANT if key != "flaps"),
        "flaps.lead_width",
        "flaps.trail_width",
        "flaps.integral",
        *_OPEN_LOOP,
        *_DESIGN,
        "control.layout_design",
        "control.layout_counts",
        "control.speeds",
        "control.target_gamma",
    ),
    # the margins and the failures design as the robust design does, without
    # its open-loop sweep or the user compensator
    "margins": (*_PLANT, *_DESIGN, "control.design", "control.speeds"),
    "faults": (*_PLANT, *_DESIGN, "control.design", "control.plant_speed"),
    # the turbulent simulation reads the wind, the static coefficients and the band
    "simulation": (
        *_PLANT,
        *_DESIGN,
        "simulation",
        "actuator",
        "wind",
        "aero.coefficients",
        "buffeting.band_hz",  # the top of the synthesised band (core.simulation.turbulence)
    ),
    # the open loop reads every aerodynamic key (either theory), the closed
    # loop the plant's and the design's
    "buffeting": (*_PLANT, *_DESIGN, "aero", "wind", "buffeting"),
    "schedule": _SCHEDULE,
    # the storm's wind field reads the wind, the coefficients and the band's top
    "storm": (
        *_SCHEDULE,
        "storm",
        "simulation",
        "actuator",
        "wind",
        "aero.coefficients",
        "buffeting.band_hz",
    ),
    # the buffeting criteria read every aerodynamic and buffeting key
    "envelope": (*_SCHEDULE, "envelope", "actuator", "aero", "wind", "buffeting"),
    "study": _EVERYTHING,
}

#: Keys that are not parameters (no result depends on them).
_NOT_PARAMETERS = ("format", "version", "name")


def parameter_keys() -> list[str]:
    """Every parameter key of a session (the leaves), in declaration order."""
    return [key for key in field_specs(Session) if key not in _NOT_PARAMETERS]


def _under(key: str, prefix: str) -> bool:
    return key == prefix or key.startswith(prefix + ".")


def dependency_keys(kind: str) -> list[str]:
    """The parameter keys the result of `kind` depends on (every key for an unknown kind)."""
    prefixes = DEPENDENCIES.get(kind, _EVERYTHING)
    return [key for key in parameter_keys() if any(_under(key, p) for p in prefixes)]


def result_fingerprint(kind: str, session: Session) -> str:
    """Short hash of the values of the keys the result of `kind` depends on.

    A kind with no entry in `DEPENDENCIES` depends on every parameter.
    """
    data = session.to_dict()
    keys = dependency_keys(kind)
    values: dict[str, Any] = {key: get_path(data, key) for key in keys}
    values |= _file_contents(session, keys)
    canonical = json.dumps(values, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


def _file_contents(session: Session, keys: list[str]) -> dict[str, str]:
    """Content hashes of the files the session's `keys` name (absent when none is named)."""
    out = {}
    table = session.aero.derivatives_table
    if "aero.derivatives_table" in keys and table:
        out["aero.derivatives_table#content"] = file_digest([resolve_relative(session, table)])
    if "bridge.modal_file" in keys and session.bridge.model == "modal":
        out["bridge.modal_file#content"] = modal_file_digest(session)
    return out


def result_is_current(kind: str, record: Any, session: Session) -> bool:
    """Whether a stored result of `kind` was computed from the session's values.

    True when the record's fingerprint is `result_fingerprint` of the
    session, or (a record written before the fingerprints were per job) the
    fingerprint of all of its parameters.
    """
    stored = record.get("fingerprint") if isinstance(record, dict) else None
    if not isinstance(stored, str):
        return False
    return stored in (result_fingerprint(kind, session), fingerprint(session))


__all__ = [
    "DEPENDENCIES",
    "dependency_keys",
    "parameter_keys",
    "result_fingerprint",
    "result_is_current",
]
