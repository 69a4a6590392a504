"""Provenance of stored results and their status.

A result is stored in a session with its provenance (`result_record`: the
flaptui version, the fingerprint of the parameters it depends on, the time
and the method choices, `method_choices`).  `result_status` says, for each
stored result, whether it is still current (`core.review.dependencies`: only
a change of a key the result depends on makes it out of date), and
`missing_results` what a report would need recomputed.

Pure data: nothing here recomputes a result; callers compute what
`missing_results` lists, on request.  Comparing parameters and results is in
`core.review.compare`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from core.review.dependencies import result_fingerprint, result_is_current
from core.session import Session
from core.structure import modal_file_digest
from core.version import __version__


def result_record(
    session: Session, kind: str, data: dict[str, Any], seconds: float | None = None
) -> dict[str, Any]:
    """A result as a session stores it: the data and its provenance.

    Provenance: flaptui version, the fingerprint of the parameters the
    result of `kind` depends on (`result_fingerprint`), the time, and the
    method choices (RFA model, stretch model, design, reduction order, ...).
    """
    return {
        "fingerprint": result_fingerprint(kind, session),
        "flaptui": __version__,
        "computed": datetime.now(UTC).isoformat(timespec="seconds"),
        "seconds": None if seconds is None else round(seconds, 3),
        "method": method_choices(session, kind),
        "data": data,
    }


def method_choices(session: Session, kind: str) -> dict[str, Any]:
    """The modelling choices behind a result of `kind`."""
    bridge = session.bridge
    if bridge.model == "modal":  # the modes of another program: the file and its content
        choices: dict[str, Any] = {
            "bridge": "modal",
            "modal_file": bridge.modal_file,
            "modal_file_digest": modal_file_digest(session),
        }
    else:
        choices = {"stretch": bridge.cables.stretch}
    if kind in ("stability", "study"):
        choices |= {"model": session.analysis.model, "aero": session.aero.theory}
    if kind != "modes":
        choices |= {
            "circulation": session.aero.circulation,
            "aero_modes": session.analysis.aero_modes,
        }
    if kind in ("robust", "controller", "layout", "simulation", "margins", "faults", "study"):
        choices |= {
            "design": session.control.design,
            "gamma_factor": session.control.gamma_factor,
            "order": session.control.order,
        }
    if kind in ("schedule", "storm", "envelope"):
        choices |= {
            "design": "fe (scheduled observer form)",
            "gamma_factor": session.control.gamma_factor,
            "filter_s": session.control.schedule.filter_s,
        }
    if kind in ("margins", "faults", "simulation", "buffeting", "storm", "envelope"):
        a = session.actuator
        choices |= {"servo": a.servo, "delay_s": a.delay_s}
    if kind == "buffeting":
        b = session.buffeting
        choices |= {
            "model": b.model,
            "aero": session.aero.theory,
            "spectrum": session.wind.spectrum,
            "admittance": session.wind.admittance,
        }
        if b.closed_loop:
            choices |= {
                "design": "section" if b.model == "section" else b.design,
                "gamma_factor": session.control.gamma_factor,
                "order": session.control.order,
            }
    return choices


#: Results the review knows how to summarise, in report order.
RESULT_KINDS = (
    "modes",
    "stability",
    "plant",
    "robust",
    "margins",
    "faults",
    "simulation",
    "buffeting",
    "schedule",
    "storm",
    "envelope",
    "study",
)


@dataclass(frozen=True)
class ResultStatus:
    """A stored result's provenance and whether it matches the current parameters."""

    kind: str
    present: bool
    current: bool
    fingerprint: str | None
    computed: str | None
    method: dict[str, Any] = field(default_factory=dict)
    flaptui: str | None = None


def result_status(session: Session) -> list[ResultStatus]:
    """Each stored result with its provenance and whether it is up to date.

    Up to date: the parameters it depends on have the values it was computed
    from (`result_is_current`).
    """
    out = []
    for kind in RESULT_KINDS:
        stored = session.results.get(kind)
        if not isinstance(stored, dict) or "data" not in stored:
            continue
        out.append(
            ResultStatus(
                kind=kind,
                present=True,
                current=result_is_current(kind, stored, session),
                fingerprint=stored.get("fingerprint"),
                computed=stored.get("computed"),
                method=stored.get("method") or {},
                flaptui=stored.get("flaptui"),
            )
        )
    return out


def missing_results(
    session: Session, wanted: tuple[str, ...] = ("modes", "stability")
) -> list[str]:
    """Results a report would like but the session lacks (or holds out of date)."""
    status = {s.kind: s for s in result_status(session)}
    return [k for k in wanted if k not in status or not status[k].current]
