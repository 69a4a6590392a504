"""Publication figures: every terminal plot also as an SVG or PNG file (matplotlib).

The plotting layer draws onto a plotext-like object (`flaptui.plots`); here
`Axes` implements the part of that API the draw functions use (``plot``,
``scatter``, ``bar``, ``hline``, ``vline``, ``text``, ``title``, ``xlabel``,
``ylabel``, ``xlim``, ``ylim``, ``xscale``, ``yscale``, ``xticks``,
``yticks``, ``clear_figure``) on a matplotlib ``Axes``.  So each terminal
figure is a file figure with no second copy of its logic: the same series,
labels with units, legend entries (``label=``), critical-speed lines and
their labels (`flaptui.plots._speed_marks`), log axes and titles.

What differs from the terminal, and why:

- a line is a line (plotext's marker characters are its line style); a
  scatter marker maps to the nearest matplotlib one (`MARKERS`), colour
  names to matplotlib's (`COLOURS`);
- on a log axis plotext takes the limits as powers of ten
  (`flaptui.plots._limits`): they are raised back (``10**``) when the figure
  is finished, as the scale is known only then;
- a text label has a white box under it and a small offset from its point,
  so a speed label reads over the curves beside its line;
- ``$`` in any text is shown as it is (matplotlib would read ``$...$`` as
  mathematics).

Figures never need a display: a ``matplotlib.figure.Figure`` is drawn by the
SVG or Agg canvas directly (no pyplot, no global figure).  matplotlib is
imported inside the functions: importing this module costs the CLI nothing.
Files are written atomically (`core.atomic`).  SVG text stays text
(``svg.fonttype`` ``none``): a report's figure can be searched and its labels
read by a test; every id in an SVG carries a prefix of its own, so several
figures inline in one HTML page never share one.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import math
import os
import re
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from core.atomic import write_atomic, write_atomic_with
from core.errors import InputError, Problem
from flaptui import plots

#: A figure of the plotting layer: its draw function and the arguments after ``plt``
#: (as passed to `flaptui.plots.figure`).
Panel = tuple[Callable[..., None], tuple[Any, ...]]

Ticks = Sequence[float] | None
Labels = Sequence[str] | None

#: The file formats written, by suffix.
FORMATS = (".svg", ".png")

#: Width of a figure and height of each of its panels (inches): a page's text width.
WIDTH_IN, PANEL_HEIGHT_IN = 7.0, 3.4

#: Resolution of a PNG figure (dots per inch): sharp in print, small enough to mail.
PNG_DPI = 200

#: plotext colour names in matplotlib's words ("default": the axis colour).
COLOURS = {
    "red": "tab:red",
    "gray": "0.55",
    "grey": "0.55",
    "blue": "tab:blue",
    "cyan": "tab:cyan",
    "orange": "tab:orange",
    "green": "tab:green",
    "magenta": "tab:purple",
    "yellow": "tab:olive",
    "black": "black",
    "white": "white",
    "default": "black",
}

#: Scatter markers of the plotting layer in matplotlib's, with a size (pt²).
#: ``!`` marks a loop not stabilised, ``@`` a critical point without colour; the
#: controller map's band marks (``·░▒▓█``) fill their cells as squares.
MARKERS: dict[str | None, tuple[str, float]] = {
    None: ("o", 10.0),
    "dot": (".", 20.0),
    "braille": (".", 20.0),
    "sd": (".", 20.0),
    "hd": (".", 20.0),
    "fhd": (".", 20.0),
    "•": ("o", 22.0),
    "x": ("x", 30.0),
    "+": ("+", 40.0),
    "o": ("o", 28.0),
    "*": ("*", 40.0),
    "^": ("^", 30.0),
    "!": ("X", 45.0),
    "@": ("X", 45.0),
    **dict.fromkeys("·░▒▓█", ("s", 144.0)),  # 12 pt: the fill points of a cell overlap
}

#: A line of at most this many points shows them (a few speeds: each one computed).
FEW_POINTS = 12

#: plotext options that style the terminal only (no meaning in a file figure).
_TERMINAL_ONLY = frozenset(
    {"xside", "fillx", "filly", "style", "background", "orientation", "width", "minimum"}
)

#: One figure drawn at a time: ``svg.fonttype`` is a matplotlib setting of the process.
_LOCK = threading.Lock()


def _shown(text: Any) -> str:
    """Text as matplotlib shows it literally (``$`` escaped; a leading ``_`` kept)."""
    words = str(text).strip().replace("$", r"\$")
    return " " + words if words.startswith("_") else words  # "_x" would leave the legend


def _colour(name: str | None) -> str | None:
    return None if name is None else COLOURS.get(str(name).lower())


def _check_options(options: dict[str, Any], known: set[str]) -> None:
    unknown = set(options) - known - _TERMINAL_ONLY
    if unknown:  # a draw function using more of plotext than this adapter knows
        raise TypeError(f"figure option(s) not supported: {', '.join(sorted(unknown))}")


class Axes:
    """The plotext API of the draw functions, on one matplotlib ``Axes``.

    Limits and scales are kept until `finish`, which applies them (plotext
    reads log-axis limits as powers of ten, and the scale may come after the
    limits) and draws the legend of every labelled series.
    """

    def __init__(self, ax: Any) -> None:
        self.ax = ax
        self._right: Any = None  # the right y axis (``yside="right"``), made when used
        self._scale: dict[str, str] = {}
        self._limit: dict[str, tuple[float, float]] = {}
        self._series = 0  # series drawn in the colour cycle, on either y axis

    def _next_colour(self, color: str | None) -> str:
        """`color` in matplotlib's words, else the next of the cycle (one for both y axes)."""
        chosen = _colour(color)
        if chosen is None:
            chosen = f"C{self._series % 10}"
            self._series += 1
        return chosen

    def _side(self, yside: str | None) -> Any:
        if yside != "right":
            return self.ax
        if self._right is None:
            self._right = self.ax.twinx()
        return self._right

    # ---- series

    @staticmethod
    def _xy(args: tuple[Any, ...]) -> tuple[list[Any], list[Any]]:
        if len(args) == 1:  # plotext: plot(ys) against 1, 2, ...
            return list(range(1, len(args[0]) + 1)), list(args[0])
        if len(args) != 2:
            raise TypeError(f"a series takes (y) or (x, y), got {len(args)} arguments")
        return list(args[0]), list(args[1])

    def plot(
        self,
        *args: Any,
        label: str | None = None,
        marker: str | None = None,
        color: str | None = None,
        yside: str | None = None,
        **options: Any,
    ) -> None:
        """A line (plotext's marker characters are its line style: a line here)."""
        _check_options(options, set())
        xs, ys = self._xy(args)
        self._side(yside).plot(
            xs,
            ys,
            label=_shown(label) if label else None,
            color=self._next_colour(color),
            linewidth=1.4,
            marker="o" if len(xs) <= FEW_POINTS else None,
            markersize=3.5,
        )

    def scatter(
        self,
        *args: Any,
        label: str | None = None,
        marker: str | None = None,
        color: str | None = None,
        yside: str | None = None,
        **options: Any,
    ) -> None:
        """Points, with the matplotlib marker nearest the plotext one (`MARKERS`)."""
        _check_options(options, set())
        xs, ys = self._xy(args)
        shape, size = MARKERS.get(marker, MARKERS[None])
        self._side(yside).scatter(
            xs,
            ys,
            s=size,
            marker=shape,
            label=_shown(label) if label else None,
            color=self._next_colour(color),
            linewidths=1.0 if shape in ("x", "+") else 0.0,
            zorder=3,
        )

    def bar(
        self,
        xs: Sequence[Any],
        ys: Sequence[Any],
        *,
        label: str | None = None,
        color: str | None = None,
        yside: str | None = None,
        marker: str | None = None,
        **options: Any,
    ) -> None:
        """Bars over categories (names) or numbers."""
        _check_options(options, set())
        names = [_shown(x) if isinstance(x, str) else x for x in xs]
        self._side(yside).bar(
            names, list(ys), label=_shown(label) if label else None, color=self._next_colour(color)
        )

    # ---- lines and texts

    @staticmethod
    def _line_style(color: str | None) -> dict[str, Any]:
        """A red line marks a limit or a critical speed (dashed); gray a reference (thin)."""
        name = str(color or "").lower()
        if name == "red":
            return {"color": COLOURS["red"], "linestyle": "--", "linewidth": 1.2, "zorder": 2}
        if name in ("gray", "grey", ""):
            return {"color": COLOURS["gray"], "linewidth": 0.8, "zorder": 1}
        return {"color": _colour(color), "linewidth": 1.0, "zorder": 2}

    def hline(self, y: float, color: str | None = None, yside: str | None = None) -> None:
        self._side(yside).axhline(y, **self._line_style(color))

    def vline(self, x: float, color: str | None = None, xside: str | None = None) -> None:
        self.ax.axvline(x, **self._line_style(color))

    def text(
        self,
        label: str,
        x: float,
        y: float,
        *,
        color: str | None = None,
        alignment: str = "left",
        yside: str | None = None,
        **options: Any,
    ) -> None:
        """A label at (x, y): ``alignment`` left starts it there, right ends it there.

        A white box under it and a small offset along its side keep it readable
        over the curves and off the line it labels (a critical speed's).
        """
        _check_options(options, set())
        side = {"left": ("left", 3), "right": ("right", -3)}.get(alignment, ("center", 0))
        self._side(yside).annotate(
            _shown(label),
            (x, y),
            xytext=(side[1], 0),
            textcoords="offset points",
            ha=side[0],
            va="center",
            fontsize=8,
            color=_colour(color) or "black",
            bbox={
                "boxstyle": "round,pad=0.2",
                "facecolor": "white",
                "edgecolor": "none",
                "alpha": 0.8,
            },
            zorder=4,
            annotation_clip=False,
        )

    # ---- axes

    def title(self, label: str) -> None:
        self.ax.set_title(_shown(label), fontsize=10)

    def xlabel(self, label: str, xside: str | None = None) -> None:
        self.ax.set_xlabel(_shown(label))

    def ylabel(self, label: str, yside: str | None = None) -> None:
        self._side(yside).set_ylabel(_shown(label))

    def xlim(self, left: float | None = None, right: float | None = None, **_: Any) -> None:
        if left is not None and right is not None:
            self._limit["x"] = (float(left), float(right))

    def ylim(
        self, lower: float | None = None, upper: float | None = None, yside: str | None = None
    ) -> None:
        if lower is not None and upper is not None:
            self._limit["yr" if yside == "right" else "y"] = (float(lower), float(upper))

    def xscale(self, scale: str = "linear", xside: str | None = None) -> None:
        self._scale["x"] = scale

    def yscale(self, scale: str = "linear", yside: str | None = None) -> None:
        self._scale["yr" if yside == "right" else "y"] = scale

    def xticks(self, ticks: Ticks = None, labels: Labels = None, **_: Any) -> None:
        if ticks is not None:
            self.ax.set_xticks(list(ticks), [_shown(t) for t in labels] if labels else None)

    def yticks(self, ticks: Ticks = None, labels: Labels = None, **_: Any) -> None:
        if ticks is not None:
            self.ax.set_yticks(list(ticks), [_shown(t) for t in labels] if labels else None)

    def clear_figure(self) -> None:
        self.ax.cla()
        if self._right is not None:
            self._right.remove()
            self._right = None
        self._scale.clear()
        self._limit.clear()
        self._series = 0

    # ---- the end of a figure

    def finish(self) -> None:
        """Apply scales and limits (log limits were exponents), draw the legend, the grid."""
        for key, ax, axis in (("x", self.ax, "x"), ("y", self.ax, "y"), ("yr", self._right, "y")):
            if ax is None:
                continue
            log = self._scale.get(key) == "log"
            if log:
                (ax.set_xscale if axis == "x" else ax.set_yscale)("log")
            limits = self._limit.get(key)
            if limits is not None and all(math.isfinite(v) for v in limits):
                low, high = (10.0**v for v in limits) if log else limits
                if high > low:
                    (ax.set_xlim if axis == "x" else ax.set_ylim)(low, high)
        self.ax.grid(True, color="0.9", linewidth=0.6, zorder=0)
        self.ax.set_axisbelow(True)
        handles, labels = self.ax.get_legend_handles_labels()
        if self._right is not None:
            more = self._right.get_legend_handles_labels()
            handles, labels = handles + more[0], labels + more[1]
        if handles:  # on top of both y axes' data
            (self._right or self.ax).legend(
                handles, labels, loc="best", fontsize=8, framealpha=0.85
            )


def figure_of(panels: Sequence[Panel], *, title: str = "") -> Any:
    """A matplotlib ``Figure`` with one axes per panel (top to bottom), each drawn by its
    function; no canvas of a display (`save_figure` and `svg_text` write it)."""
    from matplotlib.figure import Figure

    if not panels:
        raise InputError(Problem("figure", "no figure to save: the view or command has none"))
    figure = Figure(figsize=(WIDTH_IN, PANEL_HEIGHT_IN * len(panels)), layout="constrained")
    axes = figure.subplots(len(panels), 1, squeeze=False)[:, 0]
    for ax, (draw, args) in zip(axes, panels, strict=True):
        adapter = Axes(ax)
        plots.figure(adapter, draw, *args, color=True)
        adapter.finish()
    if title:
        figure.suptitle(_shown(title), fontsize=11)
    return figure


def _rendered(panels: Sequence[Panel], title: str, fmt: str) -> bytes:
    """The figure's file content in `fmt` (``svg``: text as text, fixed ids, no date)."""
    import matplotlib

    settings = {"svg.fonttype": "none", "svg.hashsalt": "flaptui"}
    metadata = {"Date": None} if fmt == "svg" else {"Software": None}
    with _LOCK, matplotlib.rc_context(settings):
        figure = figure_of(panels, title=title)
        buffer = io.BytesIO()
        figure.savefig(buffer, format=fmt, dpi=PNG_DPI, metadata=metadata)
    return buffer.getvalue()


_ID = re.compile(r'(\bid="|url\(#|href="#)([^")]+)')


def svg_text(panels: Sequence[Panel], *, title: str = "") -> str:
    """The figure of `panels` (stacked) as an ``<svg>`` element, for inline HTML.

    No XML declaration, DOCTYPE or metadata (nothing that names another
    resource); every id prefixed by a digest of the figure, so that several
    figures in one page keep their own.
    """
    text = _rendered(panels, title, "svg").decode("utf-8")
    text = text[text.index("<svg") :]
    text = re.sub(r"\s*<metadata>.*?</metadata>", "", text, flags=re.S)
    prefix = "f" + hashlib.sha1(text.encode("utf-8")).hexdigest()[:8]
    return _ID.sub(lambda m: f"{m.group(1)}{prefix}-{m.group(2)}", text).strip() + "\n"


def check_figure_path(path: str | os.PathLike[str]) -> str:
    """The format of a figure file by its suffix (``"svg"`` or ``"png"``), else `InputError`."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise InputError(Problem("figure", f"must end in .svg or .png, got {os.fspath(path)!r}"))
    return suffix[1:]


def save_figure(path: str | os.PathLike[str], panels: Sequence[Panel], *, title: str = "") -> Path:
    """Write the figure of `panels`, stacked, to `path` (.svg or .png) atomically.

    Parameters
    ----------
    path
        The file; its suffix chooses the format (else `InputError` naming ``figure``).
    panels
        ``(draw, args)`` each, as passed to `flaptui.plots.figure`: one axes each,
        `WIDTH_IN` wide and `PANEL_HEIGHT_IN` high (inches).
    title
        Above all the panels (each has its own title too).

    Returns
    -------
    Path
        `path`.  Raises `InputError` (suffix, no panel, not a regular file) or
        `core.errors.WriteFailed` (the OS refused the write; no file is half written).
    """
    fmt = check_figure_path(path)
    if fmt == "svg":
        declaration = '<?xml version="1.0" encoding="utf-8" standalone="no"?>\n'
        return write_atomic(path, declaration + svg_text(panels, title=title))
    data = _rendered(panels, title, "png")
    return write_atomic_with(path, lambda handle: handle.write(data))


class _Titles:
    """A stand-in ``plt`` that keeps the titles drawn and ignores everything else."""

    def __init__(self) -> None:
        self.titles: list[str] = []

    def title(self, label: str) -> None:
        self.titles.append(str(label))

    def __getattr__(self, name: str) -> Callable[..., None]:
        return lambda *args, **kwargs: None


def panel_title(panel: Panel) -> str:
    """The title a panel draws (its figure's caption, alt text), without matplotlib."""
    recorder = _Titles()
    draw, args = panel
    # a result the figure cannot read: the caller says so when it draws the figure
    with contextlib.suppress(Exception):
        plots.figure(recorder, draw, *args, color=True)
    return recorder.titles[-1] if recorder.titles else draw.__name__.replace("_", " ")


__all__ = [
    "FORMATS",
    "Axes",
    "Panel",
    "check_figure_path",
    "figure_of",
    "panel_title",
    "save_figure",
    "svg_text",
]
