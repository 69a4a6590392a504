"""Design review: what a saved session's results say, whether they are current,
and how two sessions differ.

Pure data: the CLI's `report` and `diff` commands format what these functions
return.  Nothing here recomputes a result silently; `missing_results` says
what is absent so a caller can compute it on request.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from core.session import Session, field_specs, fingerprint, get_path, read_session_data


def result_record(
    session: Session, kind: str, data: dict[str, Any], seconds: float | None = None
) -> dict[str, Any]:
    """A result as a session stores it: the data and its provenance.

    Provenance: flaptui version, the parameters fingerprint, the time, and
    the method choices the result depends on (RFA model, stretch model,
    design, reduction order, ...).
    """
    from datetime import UTC, datetime

    from core import __version__

    return {
        "fingerprint": fingerprint(session),
        "flaptui": __version__,
        "computed": datetime.now(UTC).isoformat(timespec="seconds"),
        "seconds": None if seconds is None else round(seconds, 3),
        "method": method_choices(session, kind),
        "data": data,
    }


def method_choices(session: Session, kind: str) -> dict[str, Any]:
    """The modelling choices behind a result of `kind`."""
    choices: dict[str, Any] = {"stretch": session.bridge.cables.stretch}
    if kind in ("stability", "study"):
        choices |= {"model": session.analysis.model, "aero": session.aero.theory}
    if kind != "modes":
        choices |= {
            "circulation": session.aero.circulation,
            "aero_modes": session.analysis.aero_modes,
        }
    if kind in ("robust", "controller", "layout", "simulation", "study"):
        choices |= {
            "design": session.control.design,
            "gamma_factor": session.control.gamma_factor,
            "order": session.control.order,
        }
    return choices


#: Results the review knows how to summarise, in report order.
RESULT_KINDS = ("modes", "stability", "plant", "robust", "simulation", "study")


@dataclass(frozen=True)
class ResultStatus:
    kind: str
    present: bool
    current: bool
    fingerprint: str | None
    computed: str | None
    method: dict[str, Any] = field(default_factory=dict)
    flaptui: str | None = None


def result_status(session: Session) -> list[ResultStatus]:
    """Each stored result with its provenance and whether it is up to date."""
    current = fingerprint(session)
    out = []
    for kind in RESULT_KINDS:
        stored = session.results.get(kind)
        if not isinstance(stored, dict) or "data" not in stored:
            continue
        out.append(
            ResultStatus(
                kind=kind,
                present=True,
                current=stored.get("fingerprint") == current,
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


def _flat(data: dict[str, Any]) -> dict[str, Any]:
    keys = field_specs(Session)
    return {k: get_path(data, k) for k in keys}


def reference_values() -> dict[str, Any]:
    """What each parameter is 'by default': the bundled Great Belt session.

    Its blocks other than the bridge hold the schema defaults (they are left
    out of the file), and the bridge block, which has no defaults, holds the
    paper's Table I.
    """
    from core.session import bundled_path, validate

    data, _ = read_session_data(bundled_path("great-belt"))
    return _flat(validate(data).to_dict())


@dataclass(frozen=True)
class ParameterRow:
    key: str
    value: Any
    unit: str
    reference: Any
    differs: bool


def parameter_rows(session: Session) -> list[ParameterRow]:
    """Every parameter with its unit and whether it differs from the reference."""
    specs = field_specs(Session)
    values = _flat(session.to_dict())
    reference = reference_values()
    rows = []
    for key, spec in specs.items():
        if key in ("format", "version", "name"):
            continue
        value, ref = _plain(values.get(key)), _plain(reference.get(key))
        rows.append(ParameterRow(key, value, spec.unit, ref, value != ref))
    return rows


def _plain(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


# --------------------------------------------------------------------------
# Comparing two sessions
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Change:
    key: str
    a: Any
    b: Any
    unit: str = ""
    change: float | None = None  # b - a for numbers


@dataclass(frozen=True)
class SessionDiff:
    parameters: list[Change]
    results: list[Change]

    @property
    def empty(self) -> bool:
        return not self.parameters and not self.results

    def to_dict(self) -> dict[str, Any]:
        return {
            "parameters": [c.__dict__ for c in self.parameters],
            "results": [c.__dict__ for c in self.results],
            "empty": self.empty,
        }


def _numeric_change(a: Any, b: Any) -> float | None:
    numbers = (int, float)
    if isinstance(a, numbers) and isinstance(b, numbers) and not isinstance(a, bool):
        return float(b) - float(a)
    return None


def diff_sessions(a: Session, b: Session) -> SessionDiff:
    """Parameters that differ and the results side by side (with the change)."""
    specs = field_specs(Session)
    flat_a, flat_b = _flat(a.to_dict()), _flat(b.to_dict())
    parameters = [
        Change(
            key,
            _plain(flat_a[key]),
            _plain(flat_b[key]),
            specs[key].unit,
            _numeric_change(flat_a[key], flat_b[key]),
        )
        for key in specs
        if key not in ("format", "version") and _plain(flat_a[key]) != _plain(flat_b[key])
    ]
    results = []
    summary_a, summary_b = result_summary(a), result_summary(b)
    for key in sorted(set(summary_a) | set(summary_b)):
        va, vb = summary_a.get(key), summary_b.get(key)
        if va != vb:
            results.append(Change(key, va, vb, _result_unit(key), _numeric_change(va, vb)))
    return SessionDiff(parameters, results)


def _result_unit(key: str) -> str:
    if key.endswith("_hz"):
        return "Hz"
    if "speed" in key or key.startswith("stability."):
        return "m/s"
    return ""


def result_summary(session: Session) -> dict[str, Any]:
    """The headline numbers of every stored result, flat (for diffs and reports)."""
    out: dict[str, Any] = {}
    results = session.results
    modes = (results.get("modes") or {}).get("data")
    if isinstance(modes, dict):
        for m in modes.get("modes", [])[:12]:
            out[f"modes.{m['label'].split()[0]}_hz"] = round(m["frequency_hz"], 6)
    stability = (results.get("stability") or {}).get("data")
    if isinstance(stability, dict):
        counts: dict[str, int] = {}
        for c in stability.get("critical", []):
            counts[c["kind"]] = counts.get(c["kind"], 0) + 1
            out[f"stability.{c['kind']}_{counts[c['kind']]}"] = round(c["speed"], 3)
    robust = (results.get("robust") or {}).get("data")
    if isinstance(robust, dict):
        for u, g in zip(robust.get("speeds", []), robust.get("gamma", []), strict=False):
            out[f"robust.gamma_at_{u:g}"] = None if g is None else round(g, 4)
        if "controller_order" in robust:
            out["robust.controller_order"] = robust["controller_order"]
    plant = (results.get("plant") or {}).get("data")
    if isinstance(plant, dict):
        out["plant.order"] = plant.get("order")
        out["plant.unstable"] = plant.get("unstable")
    return out
