"""The plotting layer: result objects into plotext figures.

Every function draws onto a plotext-like object ``plt`` (the `plotext` module
for the CLI, ``PlotextPlot.plt`` in the app), so both faces show the same
figures.  Results come in their JSON form (``result.to_dict()``, or as stored
in a session), so a reopened session draws without recomputing.  No
numerics here: the results carry everything drawn.  Text taken from a
result (labels, names) is passed through `flaptui.text.printable`, so a
stored result can put no escape sequence on the terminal.

Draw through `figure` (the app) or `render` (the CLI, the report): without
colour (``NO_COLOR``, a pipe, the report) each series has its own marker
(`MARKERS`); critical speeds and limits are labelled in text; axis ranges
include the zero and critical lines; points ``None`` or not finite are left
out, and a figure with nothing to draw says "no data" (plotext fails on an
empty series).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from contextvars import ContextVar
from dataclasses import dataclass
from typing import Any

from flaptui.text import printable

#: Markers of the series of a figure without colour, in order (plotext draws
#: lines with the marker character too, so they are the line style as well).
MARKERS = ("•", "x", "+", "o", "*", "#", "=", "%", "~", "$")

#: Marker of a critical point (flutter, divergence) without colour.
CRITICAL_MARKER = "@"

_MAP_COLOURS = ("gray", "blue", "cyan", "orange", "red")  # the controller map's bands


@dataclass
class _Style:
    """How the figure being drawn is styled, and what it holds so far."""

    color: bool = True
    series: int = 0  # series drawn (the next one takes MARKERS[series])
    x_low: float = math.inf
    x_high: float = -math.inf
    y_low: float = math.inf
    y_high: float = -math.inf
    title: str = ""

    def extend(self, xs: Sequence[float], ys: Sequence[float]) -> None:
        self.x_low, self.x_high = min([self.x_low, *xs]), max([self.x_high, *xs])
        self.y_low, self.y_high = min([self.y_low, *ys]), max([self.y_high, *ys])

    @property
    def empty(self) -> bool:
        return self.series == 0


_STYLE: ContextVar[_Style | None] = ContextVar("flaptui_plot_style", default=None)


def _style() -> _Style:
    """The style of the figure being drawn (outside `figure`: a colour one, not kept)."""
    return _STYLE.get() or _Style()


def figure(plt: Any, draw: Callable[..., None], *args: Any, color: bool = True) -> None:
    """Draw ``draw(plt, *args)`` for a screen with or without colour ("no data" if empty)."""
    token = _STYLE.set(_Style(color=color))
    try:
        draw(plt, *args)
        if _style().empty:  # the axes are still drawn
            plt.title(f"{_style().title or 'Figure'}: no data")
    finally:
        _STYLE.reset(token)


def render(draw: Any, *args: Any, width: int = 100, height: int = 22, color: bool = True) -> str:
    """Draw a figure with the plotext module and return it as text."""
    import plotext

    plotext.main()  # leave any subplot of the previous figure before clearing
    plotext.clear_figure()
    plotext.plotsize(width, height)
    plotext.theme("clear")
    figure(plotext, draw, *args, color=color)
    text = plotext.build()
    return text if color else plotext.uncolorize(text)


# ---- Series, limits and labels: the parts every figure is made of


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def _clean(
    xs: Sequence[Any], ys: Sequence[Any], log_y: bool = False, log_x: bool = False
) -> tuple[list[float], list[float]]:
    """The pairs with both values finite numbers (and positive on a log axis)."""
    pairs = [(_number(x), _number(y)) for x, y in zip(xs or (), ys or (), strict=False)]
    pairs = [
        (x, y)
        for x, y in pairs
        if x is not None and y is not None and (x > 0 or not log_x) and (y > 0 or not log_y)
    ]
    return [x for x, _ in pairs], [y for _, y in pairs]


def _series(
    plt: Any,
    xs: Sequence[Any],
    ys: Sequence[Any],
    label: str | None,
    *,
    scatter: bool = False,
    marker: str | None = None,
    log_y: bool = False,
    log_x: bool = False,
    color: str | None = None,
    fixed: bool = False,
) -> bool:
    """Draw the finite points of a series; False when it has none (nothing drawn).

    Without colour the series takes the next of `MARKERS`, unless its marker is `fixed`.
    """
    fx, fy = _clean(xs, ys, log_y, log_x)
    if not fx:
        return False
    style = _style()
    options: dict[str, Any] = {}
    chosen = marker if fixed or style.color else MARKERS[style.series % len(MARKERS)]
    if chosen is not None:
        options["marker"] = chosen
    if label:
        options["label"] = printable(label)
    if color and style.color:
        options["color"] = color
    (plt.scatter if scatter else plt.plot)(fx, fy, **options)
    style.series += 1
    style.extend(fx, fy)
    return True


def _title(plt: Any, text: str) -> None:
    _style().title = printable(text)  # kept for a "no data" title
    plt.title(_style().title)


def _padded(low: float, high: float, fraction: float = 0.05) -> tuple[float, float]:
    pad = (high - low) * fraction if high > low else abs(low) * 0.1 or 1.0
    return low - pad, high + pad


def _limits(
    plt: Any,
    *,
    x: Sequence[float | None] = (),
    y: Sequence[float | None] = (),
    log_y: bool = False,
    pad_x: bool = True,
) -> None:
    """Axis ranges over the data drawn and the values `x`, `y` (zero, critical lines)."""
    style = _style()
    if style.empty:
        return
    xs = [v for v in (_number(v) for v in x) if v is not None]
    ys = [v for v in (_number(v) for v in y) if v is not None and (not log_y or v > 0)]
    x_low, x_high = min([style.x_low, *xs]), max([style.x_high, *xs])
    plt.xlim(*(_padded(x_low, x_high, 0.02) if pad_x else (x_low, x_high + 1e-9)))
    y_low, y_high = min([style.y_low, *ys]), max([style.y_high, *ys])
    if log_y:  # plotext takes the limits of a log axis as powers of ten
        plt.ylim(*_padded(math.log10(y_low), math.log10(y_high), 0.03))
    else:
        plt.ylim(*_padded(y_low, y_high))


def _low(log_y: bool = False, step: int = 0) -> float:
    """A height near the bottom of the data drawn, `step` labels up (the legend is on top)."""
    style = _style()
    low, high = style.y_low, style.y_high
    if log_y:
        low, high = math.log10(low), math.log10(high)
    value = low + (high - low) * 0.15 * step
    return 10**value if log_y else value


def _speed_marks(plt: Any, marks: Sequence[tuple[float, str]], log_y: bool = False) -> None:
    """Vertical lines at critical speeds, each labelled in text ("flutter 77.4")."""
    style = _style()
    middle = (style.x_low + style.x_high) / 2
    for step, (speed, words) in enumerate(sorted(marks)):
        plt.vline(speed, "red")
        if not style.empty:  # a label reads away from the nearer edge, so it is not cut
            side = "left" if speed <= middle else "right"
            plt.text(
                f" {printable(words)} ", speed, _low(log_y, step), alignment=side, color="red"
            )


# ---- Modes and stability


def mode_shapes(plt: Any, result: dict, indices: list[int]) -> None:
    """Mode shapes along the bridge, one curve per mode (1-based indices)."""
    x_km = [x / 1000 for x in result["nodes_x"]]
    for index in indices:
        mode = result["modes"][index - 1]
        label = f"{mode['index']}: {mode['frequency_hz']:.3f} Hz {mode['label']}"
        _series(plt, x_km, mode["shape"], label, marker="braille")
    for start, _ in result["span_bounds"][1:]:
        plt.vline(start / 1000, "gray")
    plt.hline(0.0, "gray")
    _limits(plt, y=(0.0,), pad_x=False)
    _title(plt, "Mode shapes")
    plt.xlabel("position along the bridge (km)")
    plt.ylabel("normalised displacement")


def modes_summary(result: dict) -> str:
    """Where the modes come from, in one line.

    A modal bridge's: the file and the program it names (``result["source"]``);
    the built-in model's: its size, the cables' tension and the Rayleigh damping.
    A result stored before modal bridges existed has no ``source``: the built-in model.
    """
    count = len(result.get("modes") or ())
    source = result.get("source")
    if source:
        return f"{count} modes from {printable(source)}"
    words = (
        f"{count} modes of the built-in model: {result.get('dof', '?')} structural DOF, "
        f"{result.get('elements', '?')} elements"
    )
    cable = result.get("cable") or {}
    if "horizontal_tension_N" in cable:
        dead = " (from the dead load)" if cable.get("tension_from_dead_load") else ""
        words += f"; cable H = {cable['horizontal_tension_N']:.4g} N per cable{dead}"
    rayleigh = result.get("rayleigh") or {}
    if "ratio" in rayleigh:
        fitted = " and ".join(f"{f:.3f}" for f in rayleigh.get("fitted_on_hz") or ())
        words += f"; Rayleigh damping {rayleigh['ratio']:.2%}" + (
            f" at {fitted} Hz" if fitted else ""
        )
    return words


def modes_notes(result: dict) -> str:
    """The notes of a modes result (the damping's origin, a file's warnings), one a line."""
    return "\n".join(f"Note: {printable(note)}" for note in result.get("notes") or ())


def critical_words(critical: dict) -> str:
    """``"flutter 77.4 m/s"``: how a critical speed reads on screen."""
    return f"{printable(critical['kind'])} {critical['speed']:.1f} m/s"


def root_locus(plt: Any, result: dict, count: int = 6) -> None:
    """Real part against frequency of the least damped branches (paper Figs 6, 8, 12a)."""
    for branch in _interesting_branches(result, count):
        label = branch["label"].split()[0]
        _series(plt, branch["real"], branch["frequency_hz"], label, scatter=True, marker="dot")
    style = _style()
    # Room right of the zero line for the labels of the critical points.
    span = max(style.x_high - style.x_low, 1e-9) if not style.empty else 1.0
    critical = sorted(result["critical"], key=lambda c: c["frequency_hz"])
    frequencies = [c["frequency_hz"] for c in critical]
    marker, colour = ("x", "red") if style.color else (CRITICAL_MARKER, "default")
    plt.scatter([0.0] * len(frequencies), frequencies, marker=marker, color=colour)
    # Points closer than a text row share one label (one would hide the other).
    near = 0.06 * (max([style.y_high, *frequencies]) - min([style.y_low, *frequencies]))
    groups: list[list[dict]] = []
    for c in critical:
        if groups and c["frequency_hz"] - groups[-1][0]["frequency_hz"] <= near:
            groups[-1].append(c)
        else:
            groups.append([c])
    for group in groups:
        words = "; ".join(
            f"{k} " + ", ".join(f"{c['speed']:.1f}" for c in group if c["kind"] == k) + " m/s"
            for k in dict.fromkeys(c["kind"] for c in group)
        )  # "flutter 65.1, 54.4 m/s; divergence 67.4 m/s"
        # Beside the point, not over it (a text hides what is under it).
        plt.text(printable(words), span * 0.025, group[0]["frequency_hz"], alignment="left")
    plt.vline(0.0, "gray")
    _limits(plt, x=(0.0, span * 0.4), y=frequencies)
    _title(plt, "Root locus over wind speed (unstable right of zero)")
    plt.xlabel("real part (1/s)")
    plt.ylabel("frequency (Hz)")


def frequency_vs_speed(plt: Any, result: dict, count: int = 6) -> None:
    """Frequency of the least damped branches against wind speed (paper Fig. 12b)."""
    for branch in _interesting_branches(result, count):
        _series(plt, branch["speeds"], branch["frequency_hz"], branch["label"].split()[0])
    _limits(plt, x=_speed_range(result), pad_x=False)
    _speed_marks(plt, [(c["speed"], critical_words(c)) for c in result["critical"]])
    _title(plt, "Frequency against wind speed (critical speeds marked)")
    plt.xlabel("wind speed (m/s)")
    plt.ylabel("frequency (Hz)")


def damping_vs_speed(plt: Any, result: dict, count: int = 6) -> None:
    """Damping ratio of the least damped branches against wind speed (paper Fig. 12b)."""
    for branch in _interesting_branches(result, count):
        _series(plt, branch["speeds"], branch["damping_ratio"], branch["label"].split()[0])
    plt.hline(0.0, "gray")
    _limits(plt, x=_speed_range(result), y=(0.0,), pad_x=False)
    _speed_marks(plt, [(c["speed"], critical_words(c)) for c in result["critical"]])
    _title(plt, "Damping ratio against wind speed (unstable below zero)")
    plt.xlabel("wind speed (m/s)")
    plt.ylabel("damping ratio")


def _speed_range(result: dict) -> list[float]:
    speeds = [s for s in (_number(v) for v in result.get("speeds") or ()) if s is not None]
    return [min(speeds), max(speeds)] if speeds else []


def _interesting_branches(result: dict, count: int) -> list[dict]:
    """The branches that reach the lowest damping (the ones a user looks at)."""

    def lowest(branch: dict) -> float:
        values = (_number(d) for d in branch.get("damping_ratio") or ())
        return min((v for v in values if v is not None), default=math.inf)

    return sorted(result["branches"], key=lowest)[:count]


def crossing_shape(plt: Any, result: dict, index: int) -> None:
    """Amplitude of heave (v/b) and pitch along the span at a critical speed (Fig. 13)."""
    critical = result["critical"][index]
    shape = critical.get("shape") or {}
    if "x" not in shape:
        _title(plt, f"{critical_words(critical)}: section model, no span-wise shape")
        return
    x_km = [x / 1000 for x in shape["x"]]
    _series(plt, x_km, shape["heave_over_b"], "heave |v|/b", marker="braille")
    _series(plt, x_km, shape["pitch"], "pitch |theta|", marker="braille")
    _limits(plt, y=(0.0,), pad_x=False)
    _title(plt, f"Mode shape at {critical_words(critical)} ({critical['branch']})")
    plt.xlabel("position along the bridge (km)")
    plt.ylabel("normalised amplitude")


# ---- The plant


def plant_poles(plt: Any, plant: dict) -> None:
    """Poles of a plant (real part against frequency), unstable ones marked."""
    real, imag = plant["poles"]["real"], plant["poles"]["imag"]
    pairs = [(r, i) for r, i in zip(*_clean(real, imag), strict=True) if i >= 0]
    upper = [(r, i / (2 * math.pi)) for r, i in pairs]
    _series(plt, [r for r, _ in upper], [f for _, f in upper], "poles", scatter=True)
    bad = [(r, f) for r, f in upper if r > 0]
    xs, ys = [r for r, _ in bad], [f for _, f in bad]
    _series(plt, xs, ys, f"unstable ({len(bad)})", scatter=True, marker="x", color="red")
    plt.vline(0.0, "gray")
    _limits(plt, x=(0.0,))
    _title(plt, f"Plant poles at {plant['speed']:g} m/s ({plant['order']} states)")
    plt.xlabel("real part (1/s)")
    plt.ylabel("frequency (Hz)")


def plant_response(plt: Any, result: dict) -> None:
    """Magnitude of one plant channel against frequency (log axes)."""
    response = result["response"]
    f, m = response["frequency_hz"], response["magnitude"]
    if _series(plt, f, m, None, marker="braille", log_x=True, log_y=True):
        plt.xscale("log")
        plt.yscale("log")
    _title(plt, f"|{response['output']} / {response['input']}| at {result['speed']:g} m/s")
    plt.xlabel("frequency (Hz)")
    plt.ylabel("magnitude (rad/rad)")


# ---- Tables: the same rows in the CLI, the app and the report

MODE_COLUMNS = ("#", "frequency (Hz)", "period (s)", "kind", "symmetry", "label")
CRITICAL_COLUMNS = ("kind", "speed (m/s)", "frequency (Hz)", "branch", "p-k exact C(k) (m/s)")


def mode_rows(result: dict) -> list[tuple[str, ...]]:
    return [
        (
            str(m["index"]),
            f"{m['frequency_hz']:.4f}",
            f"{m['period_s']:.2f}",
            printable(m["kind"]),
            printable(m["symmetry"]),
            printable(m["label"].split()[0]),
        )
        for m in result["modes"]
    ]


def critical_rows(result: dict) -> list[tuple[str, ...]]:
    return [
        (
            printable(c["kind"]),
            f"{c['speed']:.2f}",
            f"{c['frequency_hz']:.4f}",
            printable(c["branch"]),
            "" if c.get("pk_speed") is None else f"{c['pk_speed']:.2f}",
        )
        for c in result["critical"]
    ]


# ---- Robust control, simulation and the study


def _design_words(result: dict) -> str:
    count = result.get("flap_count")
    return printable(result.get("design", "?")) + (f" {count} flaps" if count else "")


#: Settings a robust result records, compared to say how an earlier design differed.
_DESIGN_SETTINGS = (("gamma_factor", "factor"), ("order", "order"), ("model", "model"))


def robust_labels(history: Sequence[dict]) -> list[str]:
    """Legend labels of robust results, oldest first, the last the current one.

    An earlier design reads ``"earlier: fe 11 flaps (factor 1.3)"``: what differed.
    """
    current = history[-1] if history else {}
    labels = []
    for result in history[:-1]:
        differ = [
            f"{word} {printable(result.get(key))}"
            for key, word in _DESIGN_SETTINGS
            if result.get(key) != current.get(key)
        ]
        if result.get("speeds") != current.get("speeds"):
            speeds = result.get("speeds") or [0.0]
            differ.append(f"speeds {speeds[0]:g}-{speeds[-1]:g}")
        same = _design_words(result) == _design_words(current)
        note = ", ".join(differ) if differ else ("other parameters" if same else "")
        labels.append(f"earlier: {_design_words(result)}" + (f" ({note})" if note else ""))
    return [*labels, _design_words(current)] if history else []


def robustness(
    plt: Any, results: list[dict], labels: list[str] | None = None, earlier: int = 0
) -> None:
    """Robustness index gamma against wind speed, several designs overlaid (Figs 15a, 16).

    A missing point means no stabilising controller (gamma infinite).  The first
    `earlier` results are earlier designs (another marker).  The open-loop
    critical speeds of the last result are marked.
    """
    speeds: list[float] = []
    for i, result in enumerate(results):
        label = labels[i] if labels else result["design"]
        marker = "dot" if i < earlier else "braille"
        speeds += [s for s in (_number(v) for v in result.get("speeds") or ()) if s is not None]
        for key, words in (("gamma", label), ("gamma_reduced", f"{label}, reduced")):
            values = result.get(key) or ()
            _series(plt, result["speeds"], values, words, marker=marker, log_y=True)
    span = [min(speeds), max(speeds)] if speeds else [0.0, 0.0]
    open_loop = (results[-1].get("open_loop") or {}) if results else {}
    speeds = {k: _number(open_loop.get(k)) for k in ("flutter", "divergence")}
    marks = [(v, f"{k} {v:.1f}") for k, v in speeds.items() if v and span[0] <= v <= span[-1]]
    if not _style().empty:
        plt.yscale("log")
        _limits(plt, x=span, log_y=True, pad_x=False)
        _speed_marks(plt, marks, log_y=True)
    _title(plt, "Robustness index gamma against wind speed")
    plt.xlabel("wind speed (m/s)")
    plt.ylabel("gamma")


#: Bands of the controller map: lower bounds (fractions of its largest entry), marks, colours.
_BANDS = tuple(zip((0.0, 0.01, 0.1, 0.3, 0.7), "·░▒▓█", _MAP_COLOURS, strict=True))


def magnitude_map(plt: Any, data: dict) -> None:
    """Largest magnitude of every controller entry (paper Fig. 18), in bands of value.

    Each band has its own mark (the denser, the larger) and its range in the legend.
    """
    data = data.get("map", data)
    matrix = data["magnitude"]
    n_rows, n_cols = len(matrix), max((len(r) for r in matrix), default=0)
    cells = [
        (j + 1, n_rows - i, v)
        for i, row in enumerate(matrix)
        for j, v in enumerate(_number(x) for x in row)
        if v is not None
    ]
    top = max((v for _, _, v in cells), default=0.0)
    band = [max(k for k, b in enumerate(_BANDS) if v >= b[0] * top) for _, _, v in cells]
    # A small map fills each cell with its mark and writes its value; a large one
    # has a point per cell (there is no room for more).
    small = len(cells) <= 16
    fill = [(dx / 100, dy / 100) for dx in range(-45, 46, 2) for dy in range(-30, 31, 15)]
    fill = fill if small else [(0, 0)]
    for k, (low, mark, colour) in enumerate(_BANDS):
        high = _BANDS[k + 1][0] if k + 1 < len(_BANDS) else 1.0
        label = f"{low * top:.3g} to {high * top:.3g}"
        inside = [(x, y) for (x, y, _), b in zip(cells, band, strict=True) if b == k]
        xs = [x + dx for x, _ in inside for dx, _ in fill]
        ys = [y + dy for _, y in inside for _, dy in fill]
        _series(plt, xs, ys, label, scatter=True, marker=mark, fixed=True, color=colour)
    for x, y, v in cells if small else ():
        plt.text(f" {v:.3g} ", x, y, alignment="center")
    outputs, inputs = data.get("outputs") or [], data.get("inputs") or []
    if 0 < n_rows <= 12 and len(outputs) == n_rows:
        plt.yticks(list(range(n_rows, 0, -1)), [printable(o) for o in outputs])
    if 0 < n_cols <= 8 and len(inputs) == n_cols:
        plt.xticks(list(range(1, n_cols + 1)), [printable(i) for i in inputs])
    _limits(plt, x=(0.5, n_cols + 0.5), y=(0.5, n_rows + 0.5), pad_x=False)
    _title(plt, f"Controller max |K_ij| ({n_rows} x {n_cols}), legend in rad/rad")
    plt.xlabel("input (deck pitch of flapped element)")
    plt.ylabel("output (flap)")


#: What a simulated signal is, with its unit (the y label of its figure).
_SIGNALS = {
    "pitch_mid_deg": "pitch at mid-span (deg)",
    "heave_mid": "heave at mid-span (m)",
}


def time_histories(plt: Any, data: dict, signal: str = "pitch_mid_deg") -> None:
    """Open- and closed-loop histories of one signal (paper Fig. 19)."""
    for loop in ("open_loop", "closed_loop"):
        history = data.get(loop) or {}
        _series(plt, history.get("time") or (), history.get(signal) or (), loop.replace("_", " "))
    plt.hline(0.0, "gray")
    _limits(plt, y=(0.0,), pad_x=False)
    what = _SIGNALS.get(signal, signal.replace("_", " "))
    _title(plt, f"{what} at {data['speed']:g} m/s")
    plt.xlabel("time (s)")
    plt.ylabel(what)


#: The flap angle beyond which thin-aerofoil theory is doubtful (deg).
FLAP_LIMIT_DEG = 15.0


def flap_histories(plt: Any, data: dict) -> None:
    """Flap angles of the chosen flaps and their largest magnitude (paper Fig. 20)."""
    closed = data.get("closed_loop") or {}
    for name, values in (closed.get("flaps") or {}).items():
        _series(plt, closed.get("time") or (), values, name)
    style = _style()
    peak = max(abs(style.y_low), abs(style.y_high)) if not style.empty else 0.0
    shown = peak >= FLAP_LIMIT_DEG / 3  # far below the limit, the lines would flatten the curves
    limits = (-FLAP_LIMIT_DEG, FLAP_LIMIT_DEG) if shown else ()
    _limits(plt, y=limits, pad_x=False)
    if shown and not style.empty:
        for value in limits:
            plt.hline(value, "red")
            plt.text(f"limit {value:g} deg", style.x_low, value, alignment="left", color="red")
    peak_words = "" if shown else f"; peak {peak:.2g} deg"
    _title(plt, f"Flap angles at {data['speed']:g} m/s (limit {FLAP_LIMIT_DEG:g} deg{peak_words})")
    plt.xlabel("time (s)")
    plt.ylabel("flap angle (deg)")


def layout_label(row: dict) -> str:
    """``"19 flaps: 64.2 m/s"``; ``"≥ 80 m/s (end of range)"`` when gamma never crossed."""
    limit = _number(row.get("limit_speed"))
    count = row.get("count")
    if limit is None:
        return f"{count} flaps: target not met"
    if row.get("limit_kind") == "whole-range":
        return f"{count} flaps: ≥ {limit:g} m/s (end of range)"
    return f"{count} flaps: {limit:.1f} m/s"


def layout(plt: Any, data: dict) -> None:
    """Gamma against speed for each flap count, with the target (flap-layout study)."""
    for row in data["rows"]:
        # the grid speeds the search designed (all of them with --full-grid)
        designed = set(row.get("evaluated", data["speeds"]))
        points = [
            (u, g) for u, g in zip(data["speeds"], row["gamma"], strict=True) if u in designed
        ]
        xs, ys = [u for u, _ in points], [g for _, g in points]
        _series(plt, xs, ys, layout_label(row), marker="braille", log_y=True)
    target = data["target_gamma"]
    if not _style().empty:
        plt.hline(target, "red")
        plt.yscale("log")
        _limits(plt, x=_speed_range(data), y=(target,), log_y=True, pad_x=False)
        right = max([_style().x_high, *_speed_range(data)])  # the legend is on the left
        plt.text(f"target {target:g} ", right, target, alignment="right", color="red")
    _title(plt, f"Flap-layout study: gamma against wind speed (target {target:g})")
    plt.xlabel("wind speed (m/s)")
    plt.ylabel("gamma")


def controller_entries(plt: Any, data: dict) -> None:
    """Magnitude of chosen controller entries against frequency (paper Fig. 17)."""
    response = data["response"]
    for pair in response["pairs"]:
        label = f"{pair['output']}/{pair['input']}"
        _series(plt, response["frequency_hz"], pair["magnitude"], label, log_x=True)
    if not _style().empty:
        plt.xscale("log")
    _title(plt, f"Controller entries at {data['speed']:g} m/s")
    plt.xlabel("frequency (Hz)")
    plt.ylabel("|K| (rad/rad)")


def study_targets(plt: Any, data: dict) -> None:
    """Target speed against the first varied key, one curve per value of the second."""
    varied = data["varied"]
    target = printable(data.get("settings", {}).get("target_gamma"))
    _title(plt, f"Highest wind speed with gamma below {target}")
    if not varied:
        return
    first, second = varied[0], (varied[1] if len(varied) > 1 else None)
    groups: dict[Any, list[tuple[Any, float]]] = {}
    for point in data["points"]:
        if _number(point.get("target_speed")) is None:
            continue
        key = point["params"].get(second) if second else None
        groups.setdefault(key, []).append((point["params"].get(first), point["target_speed"]))
    for key, pairs in groups.items():
        numeric = all(_number(x) is not None for x, _ in pairs)
        label = f"{second} = {key}" if second else "target speed"
        if numeric:
            pairs.sort(key=lambda p: p[0])
            _series(plt, [p[0] for p in pairs], [p[1] for p in pairs], label, marker="braille")
        else:
            plt.bar([printable(x) for x, _ in pairs], [p[1] for p in pairs], label=label)
            _style().series += 1
    plt.xlabel(printable(first))
    plt.ylabel("target speed (m/s)")
