"""The buffeting result: statistics per loop and speed, spectra, JSON form."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from core.result import Result

#: Frequencies kept per stored spectrum (plus every local peak): the plot's
#: resolution, without megabytes of JSON in the session.
STORED_POINTS = 160


@dataclass(frozen=True, eq=False)
class LoopStatistics(Result):
    """One loop at one speed: RMS and peaks (m, rad; flaps in rad and rad/s)."""

    rms_heave: float
    rms_pitch: float
    peak_heave: float
    peak_pitch: float
    span_rms_heave: NDArray | None = None  # (nodes,) bridge only
    span_rms_pitch: NDArray | None = None
    flap_names: tuple[str, ...] = ()
    flap_x: tuple[float, ...] = ()  # element mid-points (m), bridge only
    rms_flap: NDArray | None = None  # (flap inputs,)
    peak_flap: NDArray | None = None
    rms_flap_rate: NDArray | None = None

    def edge(self, values: NDArray, which: str) -> NDArray:
        """The values of the trailing (``"t"``) or leading (``"l"``) flaps, in order."""
        picked = [v for v, n in zip(values, self.flap_names, strict=True) if n[5] == which]
        return np.asarray(picked)


def _deg(value: float) -> float:
    return math.degrees(float(value))


def _list(values) -> list[float] | None:
    return None if values is None else [float(v) for v in values]


def _keep(f: NDArray, series: list[NDArray]) -> NDArray:
    """Indices of `STORED_POINTS` log-spaced frequencies and every local peak."""
    idx = set(np.unique(np.round(np.linspace(0, len(f) - 1, STORED_POINTS)).astype(int)))
    for s in series:
        if s is None or len(s) < 3:
            continue
        inner = np.flatnonzero((s[1:-1] >= s[:-2]) & (s[1:-1] >= s[2:])) + 1
        top = inner[np.argsort(s[inner])[::-1][:40]]  # the 40 highest peaks of each series
        for j in top:
            idx.update((int(j) - 1, int(j), int(j) + 1))
    return np.array(sorted(i for i in idx if 0 <= i < len(f)))


@dataclass(frozen=True, eq=False)
class BuffetingResult(Result):
    """RMS and peak response over wind speed; ``None`` where a loop does not exist."""

    model: str
    speeds: list[float]
    design: str | None
    flaps: int | None
    band: tuple[float, float]
    rows: list[dict[str, Any]]
    span_x: NDArray | None
    notes: list[str]
    wind: dict[str, Any]
    coefficients: dict[str, Any]
    peak_duration: float

    @classmethod
    def from_rows(cls, **kwargs: Any) -> BuffetingResult:
        return cls(**kwargs)

    @property
    def closed(self) -> bool:
        return self.design is not None

    def loop(self, which: str) -> list[LoopStatistics | None]:
        """Statistics of ``"open"`` or ``"closed"`` at each speed."""
        return [row.get(which) for row in self.rows]

    def _loop_dict(self, which: str) -> dict[str, Any]:
        stats = self.loop(which)

        def column(get):
            return [None if s is None else get(s) for s in stats]

        out = {
            "rms_heave": column(lambda s: s.rms_heave),
            "rms_pitch": column(lambda s: s.rms_pitch),
            "peak_heave": column(lambda s: s.peak_heave),
            "peak_pitch": column(lambda s: s.peak_pitch),
        }
        if which == "closed":
            out.update(
                rms_flap_deg=column(lambda s: _deg(np.max(s.rms_flap))),
                peak_flap_deg=column(lambda s: _deg(np.max(s.peak_flap))),
                rms_flap_trail_deg=column(lambda s: _deg(np.max(s.edge(s.rms_flap, "t")))),
                rms_flap_lead_deg=column(lambda s: _deg(np.max(s.edge(s.rms_flap, "l")))),
                peak_flap_trail_deg=column(lambda s: _deg(np.max(s.edge(s.peak_flap, "t")))),
                peak_flap_lead_deg=column(lambda s: _deg(np.max(s.edge(s.peak_flap, "l")))),
                rms_flap_rate_deg_s=column(lambda s: _deg(np.max(s.rms_flap_rate))),
                gamma_design=[row.get("gamma_design") for row in self.rows],
            )
        return out

    def _along_span(self) -> dict[str, Any] | None:
        if self.span_x is None:
            return None

        def span(which: str, attr: str):
            return [None if s is None else _list(getattr(s, attr)) for s in self.loop(which)]

        out: dict[str, Any] = {
            "x": _list(self.span_x),
            "open_loop": {
                "rms_heave": span("open", "span_rms_heave"),
                "rms_pitch": span("open", "span_rms_pitch"),
            },
            "closed_loop": None,
            "flaps": None,
        }
        if self.closed:
            out["closed_loop"] = {
                "rms_heave": span("closed", "span_rms_heave"),
                "rms_pitch": span("closed", "span_rms_pitch"),
            }
            first = next((s for s in self.loop("closed") if s is not None), None)
            edges = {
                f"rms_{name}_deg": [
                    None if s is None else [_deg(v) for v in s.edge(s.rms_flap, e)]
                    for s in self.loop("closed")
                ]
                for name, e in (("trail", "t"), ("lead", "l"))
            } | {
                f"peak_{name}_deg": [
                    None if s is None else [_deg(v) for v in s.edge(s.peak_flap, e)]
                    for s in self.loop("closed")
                ]
                for name, e in (("trail", "t"), ("lead", "l"))
            }
            out["flaps"] = {"x": None if first is None else list(first.flap_x), **edges}
        return out

    def _spectra(self) -> dict[str, Any]:
        freq, wind, loops = [], [], {"open": ([], []), "closed": ([], [])}
        for row in self.rows:
            f = row["frequency_hz"]
            series = [row.get("open_spectra"), row.get("closed_spectra")]
            keep = _keep(f, [s[:, j] for s in series if s is not None for j in (0, 1)])
            freq.append(_list(f[keep]))
            wind.append(_list(row["wind_w"][keep]))
            for which, key in (("open", "open_spectra"), ("closed", "closed_spectra")):
                s = row.get(key)
                loops[which][0].append(None if s is None else _list(s[keep, 0]))
                loops[which][1].append(None if s is None else _list(s[keep, 1]))
        out = {
            "speeds": list(self.speeds),
            "frequency_hz": freq,
            "wind_w": wind,
            "open_loop": {"heave": loops["open"][0], "pitch": loops["open"][1]},
            "closed_loop": None,
        }
        if self.closed:
            out["closed_loop"] = {"heave": loops["closed"][0], "pitch": loops["closed"][1]}
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "model": self.model,
            "speeds": list(self.speeds),
            "design": self.design,
            "flaps": self.flaps,
            "open_loop": self._loop_dict("open"),
            "closed_loop": self._loop_dict("closed") if self.closed else None,
            "along_span": self._along_span(),
            "spectra": self._spectra(),
            "frequency_band_hz": [float(v) for v in self.band],
            "peak": {"method": "Davenport (1964) peak factor", "duration_s": self.peak_duration},
            "units": {
                "heave": "m (positive down)",
                "pitch": "rad (nose-up)",
                "flap": "deg",
                "flap_rate": "deg/s",
                "spectra": "one-sided, per Hz: m^2/Hz, rad^2/Hz, (m/s)^2/Hz",
            },
            "where": "mid-main-span" if self.model == "fe" else "section",
            "wind": self.wind,
            "coefficients": self.coefficients,
            "notes": list(self.notes),
        }

    def tables(self) -> dict[str, list[dict[str, Any]]]:
        """``speeds``: `summary_rows`, one row per speed."""
        return {"speeds": self.summary_rows()}

    def summary_rows(self) -> list[dict[str, Any]]:
        """One flat row per speed (the CSV): RMS and peaks of both loops."""
        data = self.to_dict()
        out = []
        for i, speed in enumerate(self.speeds):
            row: dict[str, Any] = {"speed": speed}
            for loop in ("open_loop", "closed_loop"):
                values = data[loop]
                if values is None:
                    continue
                prefix = "open" if loop == "open_loop" else "closed"
                for key, column in values.items():
                    row[f"{prefix}_{key}"] = column[i]
            out.append(row)
        return out


__all__ = ["STORED_POINTS", "BuffetingResult", "LoopStatistics"]
