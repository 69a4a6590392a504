"""Parameters and results compared: against the reference session and between sessions.

* `parameter_rows` lists every session parameter with its unit and whether it
  differs from `reference_values` (the bundled Great Belt session: the
  schema defaults plus the paper's Table I for the bridge);
* `diff_sessions` gives the parameters that differ between two sessions and
  their results side by side, with the numeric change;
* `result_summary` flattens the headline numbers of every stored result
  (modal frequencies in Hz, critical speeds in m/s, gamma per speed, plant
  order), which the diff compares.

Pure data: the CLI's ``report`` and ``diff`` commands format what these return.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from core.result import Result
from core.session import (
    Session,
    bundled_path,
    field_specs,
    get_path,
    key_applies,
    read_session_data,
    validate,
)


def _flat(data: dict[str, Any]) -> dict[str, Any]:
    keys = field_specs(Session)
    return {k: get_path(data, k) for k in keys}


def reference_values() -> dict[str, Any]:
    """What each parameter is 'by default': the bundled Great Belt session.

    Its blocks other than the bridge hold the schema defaults (they are left
    out of the file), and the bridge block, which has no defaults, holds the
    paper's Table I.
    """
    data, _ = read_session_data(bundled_path("great-belt"))
    return _flat(validate(data).to_dict())


@dataclass(frozen=True)
class ParameterRow:
    """One session key: its value, unit, reference value and whether they differ."""

    key: str
    value: Any
    unit: str
    reference: Any
    differs: bool


def parameter_rows(session: Session) -> list[ParameterRow]:
    """Every parameter the session's bridge model uses (`key_applies`), with its unit
    and whether it differs from the reference."""
    specs = field_specs(Session)
    values = _flat(session.to_dict())
    reference = reference_values()
    rows = []
    for key, spec in specs.items():
        if key in ("format", "version", "name") or not key_applies(key, session.bridge.model):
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
    """A key whose value differs between session ``a`` and session ``b``."""

    key: str
    a: Any
    b: Any
    unit: str = ""
    change: float | None = None  # b - a for numbers


@dataclass(frozen=True)
class SessionDiff(Result):
    """The parameters and the result headline numbers that differ."""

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
    """The headline numbers of every stored result, flat (for diffs and reports).

    A stored result whose data do not have the expected shape (a file edited
    by hand, another tool's output) gives ``{kind}.unreadable`` with the
    reason instead of its numbers; it never raises.
    """
    out: dict[str, Any] = {}
    for kind, summarise in _SUMMARIES.items():
        stored = session.results.get(kind)
        data = stored.get("data") if isinstance(stored, dict) else None
        if not isinstance(data, dict):
            continue
        part: dict[str, Any] = {}
        try:
            summarise(data, part)
        except (KeyError, TypeError, ValueError, AttributeError, IndexError) as exc:
            part = {f"{kind}.unreadable": f"stored data malformed ({type(exc).__name__})"}
        out.update(part)
    return out


def _modes(data: dict[str, Any], out: dict[str, Any]) -> None:
    for m in data.get("modes", [])[:12]:
        out[f"modes.{m['label'].split()[0]}_hz"] = round(m["frequency_hz"], 6)


def _stability(data: dict[str, Any], out: dict[str, Any]) -> None:
    counts: dict[str, int] = {}
    for c in data.get("critical", []):
        kind = str(c["kind"])
        counts[kind] = counts.get(kind, 0) + 1
        out[f"stability.{kind}_{counts[kind]}"] = round(c["speed"], 3)


def _robust(data: dict[str, Any], out: dict[str, Any]) -> None:
    for u, g in zip(data.get("speeds", []), data.get("gamma", []), strict=False):
        out[f"robust.gamma_at_{u:g}"] = None if g is None else round(g, 4)
    if "controller_order" in data:
        out["robust.controller_order"] = data["controller_order"]


def _plant(data: dict[str, Any], out: dict[str, Any]) -> None:
    out["plant.order"] = data.get("order")
    out["plant.unstable"] = data.get("unstable")


def _buffeting(data: dict[str, Any], out: dict[str, Any]) -> None:
    loops = (("open", data.get("open_loop")), ("closed", data.get("closed_loop")))
    for i, u in enumerate(data.get("speeds", [])):
        for name, loop in loops:
            if loop:
                pitch = loop["rms_pitch"][i]
                out[f"buffeting.{name}_rms_pitch_at_{u:g}"] = (
                    None if pitch is None else round(pitch, 6)
                )


def _margins(data: dict[str, Any], out: dict[str, Any]) -> None:
    for u, tau in zip(data.get("speeds", []), data.get("delay_margin_s", []), strict=False):
        out[f"margins.delay_margin_s_at_{u:g}"] = None if tau is None else round(tau, 4)


def _faults(data: dict[str, Any], out: dict[str, Any]) -> None:
    cases = data.get("cases", [])
    out[f"faults.unstable_at_{data['speed']:g}"] = sum(not c["stable"] for c in cases)
    worst = data.get("worst") or {}
    out["faults.worst"] = worst.get("failed")


def _schedule(data: dict[str, Any], out: dict[str, Any]) -> None:
    out["schedule.designs"] = len(data.get("speeds", []))
    checks = data.get("checks", [])
    out["schedule.unstable_checks"] = sum(not c["stable"] for c in checks)


def _storm(data: dict[str, Any], out: dict[str, Any]) -> None:
    for name in ("open", "closed"):
        loop = data.get(name) or {}
        out[f"storm.{name}_diverged"] = loop.get("diverged")
        out[f"storm.{name}_max_pitch_deg"] = loop.get("max_pitch_deg")


def _envelope(data: dict[str, Any], out: dict[str, Any]) -> None:
    out["envelope.speed_limit"] = data.get("speed_limit")
    out["envelope.limited_by"] = data.get("limited_by")
    out["envelope.open_loop_limit"] = data.get("open_loop_limit")


#: The stored results the summary reads, and how.
_SUMMARIES = {
    "modes": _modes,
    "stability": _stability,
    "robust": _robust,
    "plant": _plant,
    "buffeting": _buffeting,
    "margins": _margins,
    "faults": _faults,
    "schedule": _schedule,
    "storm": _storm,
    "envelope": _envelope,
}
