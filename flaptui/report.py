"""Design-review documents from a saved session (`flaptui report`).

A report is a list of blocks (headings, paragraphs, tables, figures)
rendered as Markdown (`to_markdown`: stdout, figures as terminal plots in
code fences), as one self-contained HTML page (`to_html`: the Markdown
rendered by markdown-it, real tables, the figures inline as SVG,
`flaptui.figures`), or as files (`write_report`: FILE.html, or FILE.md with
its figures in FILE_figures/).  A figure block holds its draw function and
arguments (``Block.panel``), so the terminal plot and the SVG come from the
same plotting code.  It shows the parameters
(with units, and what differs from the bundled Great Belt reference), the
validation status of the models used (the matching sections of
`docs/validation.md`), every stored result with its provenance and the
parameters it depends on, and a clear OUT OF DATE mark on results one of
whose parameters has changed since (`core.review.result_status`; the
fingerprint of all the parameters is shown as the session's identity only).
It never recomputes: the CLI's ``--compute`` runs what is missing and says so.

Everything from the session (its name, values, stored results) is shown as
text: control characters are escaped (`flaptui.text.printable`), HTML is
escaped in both renderings, the HTML page renders no raw HTML, link or
image of the Markdown (a session name cannot make it load anything), and a
stored result whose data cannot be read, or a figure that cannot be drawn,
is named as such instead of stopping the report.
"""

from __future__ import annotations

import html
import math
import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib import resources
from pathlib import Path
from typing import Any
from urllib.parse import quote

from core.errors import WriteFailed
from core.jobs.report import report_status
from core.review import DEPENDENCIES, parameter_rows
from core.session import Session, check_output, fingerprint, write_atomic
from flaptui import (
    __version__,
    assessment_plots,
    buffeting_plots,
    envelope_plots,
    operation_plots,
    plots,
)
from flaptui.text import one_line, printable


@dataclass(frozen=True)
class Block:
    """One part of a report.

    ``kind`` "h1" | "h2" | "h3" | "p" | "table" | "pre" | "md" (raw Markdown,
    flaptui's own documentation).  A figure is a "pre" block holding its
    terminal plot (`text`) and its ``panel``: the draw function and arguments
    that draw it as SVG too.
    """

    kind: str
    text: str = ""
    rows: tuple[tuple[str, ...], ...] = ()
    panel: tuple[Any, tuple[Any, ...]] | None = field(default=None, compare=False)


def _figure(draw: Any, *args: Any) -> Block:
    """A figure block: the terminal plot (colourless) and what draws it again as SVG."""
    return Block("pre", plots.render(draw, *args, color=False), panel=(draw, args))


def validation_text() -> str:
    """docs/validation.md from the checkout, or the copy installed with flaptui."""
    local = Path(__file__).resolve().parents[1] / "docs" / "validation.md"
    if local.is_file():
        return local.read_text(encoding="utf-8")
    try:
        return resources.files("core.bundled_docs").joinpath("validation.md").read_text("utf-8")
    except (ModuleNotFoundError, FileNotFoundError):
        return ""


#: Result kinds whose validation section is found by a word of its title.
_TITLED = {
    "buffeting": "buffeting",
    "margins": "margins",
    "faults": "failures",
    "schedule": "schedul",  # "scheduled control", "controller schedule"
    "storm": "storm",
    "envelope": "envelope",
}


def validation_sections(kinds: set[str]) -> list[str]:
    """The `## ` sections of validation.md relevant to the stored results."""
    text = validation_text()
    sections = ["## " + part for part in text.split("\n## ")[1:]]
    wanted = {"1.": "modes", "2.": "stability", "3.": "plant", "4.": "robust"}
    picked = []
    for section in sections:
        number = section[3:6].strip().split(" ")[0]
        # the later validations are found by their titles: they have no fixed number
        title = section.splitlines()[0].lower()
        titled = any(kind in kinds and word in title for kind, word in _TITLED.items())
        if (
            wanted.get(number) in kinds
            or titled
            or number == "1."
            or section.startswith("## Values")
        ):
            picked.append(section.strip())
    return picked


def _fmt(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list):
        return ", ".join(_fmt(v) for v in value)
    return str(value)


def build_report(
    session: Session, source: str, computed_now: list[str] | None = None
) -> list[Block]:
    """The blocks of a design-review report of `session`."""
    status = report_status(session)
    kinds = {s.kind for s in status}
    blocks = [
        Block("h1", f"Design review: {session.name}"),
        Block(
            "p",
            f"Session `{source}`, parameters fingerprint `{fingerprint(session)}`; report by "
            f"flaptui {__version__} on {datetime.now(UTC).isoformat(timespec='seconds')}.",
        ),
    ]
    if computed_now:
        blocks.append(
            Block("p", "Computed for this report (--compute): " + ", ".join(computed_now) + ".")
        )
    stale = [s.kind for s in status if not s.current]
    if stale:
        blocks.append(
            Block(
                "p",
                "**OUT OF DATE: " + ", ".join(stale) + "** were computed from other values "
                "of parameters they depend on than the ones below; re-run them before "
                "relying on their numbers.",
            )
        )
    blocks.append(Block("h2", "Parameters"))
    rows = [("key", "value", "unit", "reference (Great Belt / default)", "")]
    for row in parameter_rows(session):
        rows.append(
            (
                row.key,
                _fmt(row.value),
                row.unit,
                _fmt(row.reference),
                "differs" if row.differs else "",
            )
        )
    blocks.append(Block("table", rows=tuple(rows)))

    blocks.append(Block("h2", "Results"))
    if not status:
        blocks.append(Block("p", "The session holds no results (run `flaptui report --compute`)."))
    for s in status:
        mark = "current" if s.current else "OUT OF DATE"
        method = ", ".join(f"{k} {v}" for k, v in s.method.items())
        blocks.append(Block("h3", f"{s.kind.capitalize()} ({mark})"))
        blocks.append(
            Block(
                "p",
                f"Computed {s.computed} by flaptui {s.flaptui}, fingerprint `{s.fingerprint}`"
                + (f"; method: {method}" if method else "")
                + f"; depends on {', '.join(DEPENDENCIES.get(s.kind, ('every parameter',)))}"
                + ("" if s.current else " **OUT OF DATE**")
                + ".",
            )
        )
        blocks.extend(result_blocks(s.kind, session.results[s.kind]["data"]))

    blocks.append(Block("h2", "Validation status of the models used"))
    for section in validation_sections(kinds):
        blocks.append(Block("md", section))
    return blocks


def result_blocks(kind: str, data: dict) -> list[Block]:
    """The blocks of one stored result; data of an unexpected shape are said so."""
    try:
        return _result_blocks(kind, data)
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as exc:
        return [
            Block(
                "p",
                f"The stored {kind} result cannot be shown: its data are malformed "
                f"({type(exc).__name__}: {exc}). Run it again to replace it.",
            )
        ]


def _result_blocks(kind: str, data: dict) -> list[Block]:
    if kind == "modes":
        rows = [plots.MODE_COLUMNS, *plots.mode_rows(data)]
        picked = [m["index"] for m in data["modes"] if m["kind"] == "torsional"][:2]
        return [
            Block("p", f"{data['dof']} structural DOF, {data.get('elements', '?')} elements."),
            Block("table", rows=tuple(rows)),
            _figure(plots.mode_shapes, data, picked),
        ]
    if kind == "stability":
        rows = [plots.CRITICAL_COLUMNS, *plots.critical_rows(data)]
        words = "; ".join(plots.critical_words(c) for c in data["critical"]) or "no crossing"
        return [
            Block(
                "p",
                f"Critical speeds: {words} ({data['model']} model, "
                f"{data['aero'].get('theory')}, {data['states']} states).",
            ),
            Block("table", rows=tuple(rows)),
            _figure(plots.damping_vs_speed, data),
        ]
    if kind == "plant":
        return [
            Block(
                "p",
                f"{data['model']} plant at {data['speed']:g} m/s: order {data['order']}, "
                f"{len(data['inputs'])} inputs, {len(data['outputs'])} outputs, "
                f"{data['unstable']} unstable pole(s).",
            ),
            _figure(plots.plant_poles, data),
        ]
    if kind == "robust":
        rows = [("speed (m/s)", "gamma", "gamma_min", "gamma (reduced)")]
        reduced = data.get("gamma_reduced") or [None] * len(data["speeds"])
        for u, g, gm, gr in zip(
            data["speeds"], data["gamma"], data["gamma_min"], reduced, strict=False
        ):
            rows.append((f"{u:g}", _fmt(g), _fmt(gm), _fmt(gr)))
        return [
            Block(
                "p",
                f"Design {data.get('design')}, controller order {data.get('controller_order')}.",
            ),
            Block("table", rows=tuple(rows)),
            _figure(plots.robustness, [data]),
        ]
    if kind == "buffeting":
        return buffeting_blocks(data)
    if kind == "margins":
        return [
            Block(
                "p",
                f"{assessment_plots.margins_title(data).capitalize()}. "
                f"{assessment_plots.margins_words(data)}.",
            ),
            Block("table", rows=assessment_plots.margins_table(data)),
            _figure(assessment_plots.margins, data),
        ]
    if kind == "faults":
        return [
            Block(
                "p",
                f"{assessment_plots.faults_title(data).capitalize()}: "
                + "; ".join(assessment_plots.faults_words(data))
                + ".",
            ),
            Block("table", rows=assessment_plots.faults_table(data)),
        ]
    if kind in OPERATION_BLOCKS:
        operation_plots.check_result(kind, data)  # another shape: said so (result_blocks)
        return [*OPERATION_BLOCKS[kind](data), *notes_blocks(data)]
    return [Block("p", "(summary not shown for this result kind)")]


def _sentence(title: str, lines: list[str]) -> str:
    return f"{title[:1].upper()}{title[1:]}: " + "; ".join(lines) + "."


def schedule_blocks(data: dict[str, Any]) -> list[Block]:
    """The schedule section: its designs and verdict, the frozen-speed checks, gamma."""
    return [
        Block(
            "p",
            _sentence(operation_plots.schedule_title(data), operation_plots.schedule_words(data)),
        ),
        Block("table", rows=operation_plots.schedule_table(data)),
        _figure(operation_plots.schedule, data),
    ]


def storm_blocks(data: dict[str, Any]) -> list[Block]:
    """The storm section: how it was run and each loop's verdict, the loops' table, the
    histories of both loops and of the closed loop alone (the mean wind on the right)."""
    return [
        Block(
            "p", _sentence(operation_plots.storm_title(data), operation_plots.storm_words(data))
        ),
        Block("table", rows=operation_plots.storm_table(data)),
        _figure(operation_plots.storm, data, "both"),
        _figure(operation_plots.storm, data, "closed"),
    ]


def envelope_blocks(data: dict[str, Any]) -> list[Block]:
    """The envelope section: the speed limit, what sets it and the gain over the open loop,
    the criteria per speed, why each fails where it does, the margins against speed."""
    blocks = [
        Block(
            "p",
            _sentence(envelope_plots.envelope_title(data), envelope_plots.envelope_words(data)),
        ),
        Block("table", rows=envelope_plots.envelope_table(data)),
    ]
    for words, lines in (
        ("Where each criterion fails", envelope_plots.envelope_reasons(data)),
        ("Where they hold", envelope_plots.envelope_remarks(data)),
    ):
        if lines:
            blocks.append(Block("p", f"{words}: " + "; ".join(lines) + "."))
    blocks.append(_figure(envelope_plots.envelope, data))
    return blocks


#: The sections of the whole-storm results (`flaptui.operation_plots`,
#: `flaptui.envelope_plots`).
OPERATION_BLOCKS = {
    "schedule": schedule_blocks,
    "storm": storm_blocks,
    "envelope": envelope_blocks,
}


def notes_blocks(data: dict[str, Any]) -> list[Block]:
    """The engine's notes of a result, as one paragraph (none without notes)."""
    notes = data.get("notes") or []
    if not isinstance(notes, list | tuple) or not notes:
        return []
    return [Block("p", "Notes: " + "; ".join(str(n) for n in notes) + ".")]


_DEG = math.degrees(1.0)  # the result holds pitch in rad

#: The buffeting table's columns (the CLI's and the report's): header, loop, key,
#: and the scale from the result's unit to the one shown.
BUFFETING_OPEN = (
    ("OL RMS heave (m)", "open_loop", "rms_heave", 1.0),
    ("OL RMS pitch (deg)", "open_loop", "rms_pitch", _DEG),
    ("OL peak pitch (deg)", "open_loop", "peak_pitch", _DEG),
)
BUFFETING_CLOSED = (
    ("CL RMS heave (m)", "closed_loop", "rms_heave", 1.0),
    ("CL RMS pitch (deg)", "closed_loop", "rms_pitch", _DEG),
    ("CL RMS flap (deg)", "closed_loop", "rms_flap_deg", 1.0),
    ("CL peak flap (deg)", "closed_loop", "peak_flap_deg", 1.0),
    ("CL RMS flap rate (deg / s)", "closed_loop", "rms_flap_rate_deg_s", 1.0),
)


def buffeting_table(data: dict[str, Any]) -> tuple[tuple[str, ...], ...]:
    """Header and one row per speed of a buffeting result (``to_dict()``).

    OL the open loop, CL the closed loop (its columns only when it was
    computed); "—" where a loop has no response at that speed (unstable).
    """
    columns = BUFFETING_OPEN + (BUFFETING_CLOSED if data.get("closed_loop") else ())
    rows = [("speed (m/s)", *(c[0] for c in columns))]
    for i, u in enumerate(data["speeds"]):
        cells = [f"{u:g}"]
        for _, loop, key, scale in columns:
            value = data[loop][key][i]
            cells.append("—" if value is None else f"{value * scale:.3g}")
        rows.append(tuple(cells))
    return tuple(rows)


def buffeting_words(data: dict[str, Any]) -> str:
    """How a buffeting result was computed, in one sentence (model, wind, band, peaks)."""
    wind = data.get("wind") or {}
    where = "the section" if data["model"] == "section" else data["where"]
    closed = (
        "open loop only"
        if data.get("closed_loop") is None
        else f"open and closed loop ({data['design']} design"
        + ("" if data.get("flaps") is None else f", {data['flaps']} flapped elements")
        + ")"
    )
    low, high = data["frequency_band_hz"]
    return (
        f"{data['model']} model, response at {where}, {closed}; wind: "
        f"{wind.get('spectrum')} spectrum, I_u {_fmt(wind.get('intensity_u'))}, "
        f"I_w {_fmt(wind.get('intensity_w'))}, L_u {_fmt(wind.get('length_u'))} m, "
        f"L_w {_fmt(wind.get('length_w'))} m, {wind.get('admittance')} admittance; "
        f"spectra over {low:g}-{high:g} Hz; peaks by the {data['peak']['method']} over "
        f"{data['peak']['duration_s']:g} s. Heave positive down, pitch nose-up; OL open "
        "loop, CL closed loop; — : no response there (the loop is unstable)."
    )


def buffeting_blocks(data: dict[str, Any]) -> list[Block]:
    """The buffeting section: how it was computed, the RMS table and figure, the notes."""
    blocks = [Block("p", buffeting_words(data)), Block("table", rows=buffeting_table(data))]
    blocks.append(_figure(buffeting_plots.rms_vs_speed, data, "pitch"))
    return blocks + notes_blocks(data)


# --------------------------------------------------------------------------
# Rendering
# --------------------------------------------------------------------------


def _md(text: str) -> str:
    """Text in Markdown: control characters escaped, HTML shown as text, and ``](``
    escaped: a session's text makes no link, nor an image a viewer would load."""
    return html.escape(printable(text), quote=False).replace("](", "]\\(")


def _fence(text: str) -> str:
    """A code fence longer than any run of backticks in `text`."""
    longest = max((len(run) for run in re.findall("`+", text)), default=0)
    return "`" * max(3, longest + 1)


def _table_markdown(rows: tuple[tuple[str, ...], ...]) -> str:
    header, *body = rows

    def line(cells: tuple[str, ...]) -> str:
        return "| " + " | ".join(_md(cell).replace("|", "\\|") for cell in cells) + " |"

    return "\n".join(
        [line(header), "| " + " | ".join("---" for _ in header) + " |", *map(line, body)]
    )


def _block_markdown(b: Block) -> str:
    """One block as Markdown (a figure as its terminal plot in a code fence)."""
    if b.kind in ("h1", "h2", "h3"):
        return "#" * int(b.kind[1]) + " " + _md(b.text)
    if b.kind == "p":
        return _md(b.text)
    if b.kind == "md":  # flaptui's own documentation
        return printable(b.text, lines=True)
    if b.kind == "pre":
        text = printable(b.text.rstrip(), lines=True)
        fence = _fence(text)
        return f"{fence}text\n{text}\n{fence}"
    return _table_markdown(b.rows)


def to_markdown(blocks: list[Block]) -> str:
    """The report as Markdown, its figures as terminal plots (readable on stdout)."""
    return "\n\n".join(_block_markdown(b) for b in blocks) + "\n"


def _markdown_it() -> Any:
    """CommonMark with tables; no raw HTML, links or images (user text loads nothing)."""
    from markdown_it import MarkdownIt

    parser = MarkdownIt("commonmark", {"html": False}).enable("table")
    return parser.disable(["link", "image", "autolink", "reference"])


def _svg(panel: tuple[Any, tuple[Any, ...]]) -> str:
    """A figure as inline SVG (`flaptui.figures.svg_text`)."""
    from flaptui.figures import svg_text

    return svg_text([panel])


def _not_drawn(exc: Exception) -> str:
    return f"(This figure cannot be drawn as SVG: {type(exc).__name__}: {one_line(exc)}.)"


def _figure_html(b: Block) -> str:
    """A figure as inline SVG; one that cannot be drawn so says, with its terminal plot."""
    try:
        return f'<figure class="plot">\n{_svg(b.panel)}</figure>'
    except Exception as exc:  # a stored result the figure cannot read: the report goes on
        return f"<p>{_h(_not_drawn(exc))}</p>\n<pre>{_h(b.text, lines=True)}</pre>"


_STYLE = (
    "body{font-family:sans-serif;max-width:72em;margin:auto;padding:0 1em}"
    "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #999;padding:2px 6px}"
    "th{background:#eee}pre{background:#f4f4f4;padding:6px;overflow-x:auto}"
    "code{background:#f4f4f4}figure.plot{margin:1em 0}figure.plot svg{max-width:100%;height:auto}"
)


def to_html(blocks: list[Block]) -> str:
    """The report as one self-contained HTML page: rendered Markdown, inline SVG figures."""
    parser = _markdown_it()
    parts = [
        "<!DOCTYPE html>",
        '<html><head><meta charset="utf-8"><title>flaptui design review</title>',
        f"<style>{_STYLE}</style></head><body>",
    ]
    for b in blocks:
        if b.kind == "pre" and b.panel is not None:
            parts.append(_figure_html(b))
        elif b.kind == "pre":
            parts.append(f"<pre>{_h(b.text, lines=True)}</pre>")
        else:
            parts.append(parser.render(_block_markdown(b)).strip())
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def _h(text: str, *, lines: bool = False) -> str:
    """Text in HTML: control characters escaped, then HTML-escaped."""
    return html.escape(printable(text, lines=lines))


def figures_folder(out_path: str | os.PathLike[str]) -> Path:
    """Where the figures of a Markdown report FILE.md go: FILE_figures/ beside it."""
    out = Path(out_path)
    return out.with_name(f"{out.stem}_figures")


def _figure_markdown(b: Block, index: int, folder: Path) -> tuple[str, tuple[Path, str] | None]:
    """A figure block as a Markdown image of its SVG file in `folder` (and that file)."""
    from flaptui.figures import panel_title

    draw, _ = b.panel
    name = f"{index:02d}-{getattr(draw, '__name__', 'figure')}.svg"
    try:
        svg = '<?xml version="1.0" encoding="utf-8" standalone="no"?>\n' + _svg(b.panel)
    except Exception as exc:  # a stored result the figure cannot read: its terminal plot
        return _md(_not_drawn(exc)) + "\n\n" + _block_markdown(b), None
    alt = _md(panel_title(b.panel))
    return f"![{alt}]({quote(folder.name)}/{quote(name)})", (folder / name, svg)


def write_report(
    blocks: list[Block],
    out_path: str | os.PathLike[str],
    *,
    inputs: Mapping[str | os.PathLike[str], str] | Iterable[str | os.PathLike[str]] = (),
    name: str = "--out",
) -> list[Path]:
    """Write the report to `out_path`; return the files written, the report first.

    ``.html`` / ``.htm``: one self-contained page (`to_html`).  Anything else:
    Markdown, each figure an SVG file in FILE_figures/ beside it
    (`figures_folder`) linked by a relative image link.  Every file is written
    atomically, the report last; none may be one of `inputs` (the session file,
    a table it reads: `core.session.check_output`, an `InputError` naming
    `name`).  Figure files of an earlier report that this one no longer has
    are left as they are.  Raises `InputError` or `WriteFailed`.
    """
    out = Path(out_path)
    check_output(out, inputs, name)
    if out.suffix.lower() in (".html", ".htm"):
        return [write_atomic(out, to_html(blocks))]
    folder = figures_folder(out)
    parts, files = [], []
    for b in blocks:
        if b.kind == "pre" and b.panel is not None:
            text, written = _figure_markdown(b, len(files) + 1, folder)
            parts.append(text)
            files += [written] if written else []
        else:
            parts.append(_block_markdown(b))
    for path, _ in files:
        check_output(path, inputs, name)
    if files:
        try:
            folder.mkdir(exist_ok=True)
        except OSError as exc:
            raise WriteFailed(str(folder), exc.strerror or str(exc), existed=False) from None
    paths = [write_atomic(path, svg) for path, svg in files]
    return [write_atomic(out, "\n\n".join(parts) + "\n"), *paths]
