"""The analysis commands of the `flaptui` command line: ``modes``, ``stability``,
``plant``, ``report`` and ``diff``.

Thin wrappers over the jobs (`core.jobs`), registered on the one typer app of
`flaptui.cli` (which imports this module) with its guards and printing.  Each
command's figures are one list of panels (`*_panels`), drawn in the terminal
and written by ``--figure``.
"""

from __future__ import annotations

import sys
from typing import Annotated, Any

import typer
from rich.table import Table
from rich.text import Text

from core.jobs import ModesRequest, PlantRequest, ReportRequest, StabilityRequest
from core.session import Session, inputs_of
from flaptui import plots
from flaptui.cli import (
    Panel,
    app,
    check_figure,
    err,
    figures,
    guarded,
    open_session,
    open_session_file,
    out,
    print_json,
    refuse_input,
    rich_table,
    run,
    say,
    tell,
    warn,
)
from flaptui.cli_options import (
    CsvOutOpt,
    FigureOpt,
    JsonOpt,
    PlotOpt,
    SessionArg,
    SetOpt,
    choice_option,
    speeds_option,
)
from flaptui.text import printable


@app.command()
def modes(
    session: SessionArg,
    count: Annotated[
        int | None,
        typer.Option(help="Modes of each kind (default analysis.mode_count).", min=1, metavar="N"),
    ] = None,
    export: Annotated[
        str | None,
        typer.Option(
            help="Also write the modal model (the analysis.aero_modes lowest modes of each "
            "kind, docs/modal-format.md) to this JSON file, for another program or a review.",
            metavar="FILE",
        ),
    ] = None,
    json_out: JsonOpt = False,
    plot: PlotOpt = True,
    figure: FigureOpt = None,
    set_: SetOpt = None,
) -> None:
    """Natural modes of the bridge: frequency, period, kind and symmetry."""
    params, path = open_session_file(session, set_)
    inputs = inputs_of(params, path)
    refuse_input(export, inputs, "--export")
    check_figure(figure, inputs)
    result = run("modes", params, ModesRequest(count=count, export=export), bar=False)
    if export is not None:
        say(f"wrote the modal model to {export}", console=err)
    panels = modes_panels(result)
    if json_out:
        figures(panels, plot=False, figure=figure, title=f"{params.name}: natural modes")
        tell(result.to_dict())
        print_json(result.to_dict())
        return
    show_modes(params, result)
    figures(panels, plot=plot, figure=figure, title=f"{params.name}: natural modes")


def modes_panels(result: Any) -> list[Panel]:
    """The shapes of the three lowest modes of each kind, one figure per kind."""
    data = result.to_dict()
    panels: list[Panel] = []
    for kind in ("vertical", "torsional", "lateral"):
        picked = [m.index for m in result.modes if m.kind == kind][:3]
        if picked:
            panels.append((plots.mode_shapes, (data, picked)))
    return panels


def show_modes(params: Session, result: Any) -> None:
    where = f"from {result.source}" if result.source else f"{result.dof} structural DOF"
    table = rich_table(
        f"{params.name}: natural modes ({where})",
        plots.MODE_COLUMNS,
        plots.mode_rows(result.to_dict()),
    )
    out.print(table)
    cable = result.cable
    if not cable:  # a modal file's modes: no cable, damping per mode
        for note in result.notes:
            say(note, console=out)
    else:
        out.print(
            f"cable: H = {cable['horizontal_tension_N']:.4g} N per cable"
            f"{' (from dead load)' if cable['tension_from_dead_load'] else ''}, "
            f"stretch {cable['stretch']}, L_E = "
            + ", ".join(f"{v:.1f}" for v in cable["virtual_lengths_m"])
            + " m; Rayleigh damping "
            f"{result.rayleigh['ratio']:.2%} at "
            + " and ".join(f"{f:.3f}" for f in result.rayleigh["fitted_on_hz"])
            + " Hz",
            highlight=False,
        )


@app.command()
def stability(
    session: SessionArg,
    model: Annotated[
        str | None,
        choice_option(StabilityRequest, "model", "The bridge model (default analysis.model)."),
    ] = None,
    aero: Annotated[
        str | None,
        choice_option(StabilityRequest, "theory", "The aerodynamic theory (default aero.theory)."),
    ] = None,
    speeds: Annotated[str | None, speeds_option("analysis.speeds")] = None,
    json_out: JsonOpt = False,
    plot: PlotOpt = True,
    figure: FigureOpt = None,
    csv: CsvOutOpt = None,
    set_: SetOpt = None,
) -> None:
    """Flutter and divergence speeds, root locus, frequency and damping against wind speed.

    --out FILE.csv writes the branches (speed, frequency, damping).
    """
    params, path = open_session_file(session, set_)
    inputs = inputs_of(params, path)
    refuse_input(csv, inputs, "--out")
    check_figure(figure, inputs)
    request = StabilityRequest(model=model, theory=aero, speeds=speeds)
    result = run("stability", params, request)
    if csv:
        guarded(lambda: write_branches_csv(result, csv))
        say(f"wrote {csv}", console=err)
    data = result.to_dict()
    title = f"{params.name}: stability ({result.model} model)"
    panels: list[Panel] = [
        (plots.root_locus, (data,)),
        (plots.frequency_vs_speed, (data,)),
        (plots.damping_vs_speed, (data,)),
    ]
    if result.critical:
        panels.append((plots.crossing_shape, (data, 0)))
    if json_out:
        figures(panels, plot=False, figure=figure, title=title)
        tell(data)
        print_json(data)
        return
    show_stability(params, result)
    figures(panels, plot=plot, figure=figure, title=title)


def write_branches_csv(result: Any, path: str) -> None:
    from core.session import write_atomic

    lines = ["branch,speed_m_s,frequency_hz,damping_ratio,real,imag"]
    for b in result.branches:
        for row in zip(
            b["speeds"], b["frequency_hz"], b["damping_ratio"], b["real"], b["imag"], strict=True
        ):
            lines.append(f"{b['label']}," + ",".join(f"{v:.8g}" for v in row))
    write_atomic(path, "\n".join(lines) + "\n")


def show_stability(params: Session, result: Any) -> None:
    table = rich_table(
        f"{params.name}: critical speeds ({result.model}, {result.aero['theory']}, "
        f"{result.states} states)",
        plots.CRITICAL_COLUMNS,
        plots.critical_rows(result.to_dict()),
    )
    out.print(table)
    for warning in result.aero.get("warnings", []):
        warn(warning)
    if result.critical:
        say("; ".join(c.words() for c in result.critical))
        say(
            f"p-k with the exact C(k) beside each speed; modal model of {result.states} states",
            style="dim",
        )
    else:
        say(f"no flutter or divergence between {result.speeds[0]:g} and {result.speeds[-1]:g} m/s")


#: The plant command's own names of its request fields (a signal, not a file).
PLANT_FLAGS = {"input": "--input-signal", "output": "--output-signal"}


@app.command()
def plant(
    session: SessionArg,
    speed: Annotated[
        float | None,
        typer.Option(help="Wind speed (m/s; default control.plant_speed).", metavar="M/S"),
    ] = None,
    model: Annotated[
        str | None, choice_option(PlantRequest, "model", "The bridge model (default fe).")
    ] = None,
    export: Annotated[
        str | None,
        typer.Option(help="Write A, B, C, D and names to FILE.npz or FILE.mat.", metavar="FILE"),
    ] = None,
    input_signal: Annotated[
        str,
        typer.Option(
            "--input-signal", help="Input of the plotted response (name or index).", metavar="NAME"
        ),
    ] = "0",
    output_signal: Annotated[
        str,
        typer.Option(
            "--output-signal",
            help="Output of the plotted response (name or index).",
            metavar="NAME",
        ),
    ] = "0",
    json_out: JsonOpt = False,
    plot: PlotOpt = True,
    figure: FigureOpt = None,
    set_: SetOpt = None,
) -> None:
    """The open-loop flap control plant: order, signals, poles, a frequency response."""
    params, path = open_session_file(session, set_)
    inputs = inputs_of(params, path)
    refuse_input(export, inputs, "--export")
    check_figure(figure, inputs)
    request = PlantRequest(
        speed=speed, model=model, input=input_signal, output=output_signal, export=export
    )
    result = run("plant", params, request, bar=False, flags=PLANT_FLAGS)
    data = result.to_dict()
    title = f"{params.name}: {data['model']} plant at {data['speed']:g} m/s"
    panels: list[Panel] = [(plots.plant_poles, (data,)), (plots.plant_response, (data,))]
    if json_out:
        figures(panels, plot=False, figure=figure, title=title)
        tell(data)
        print_json(data)
        return
    show_plant(params, result, data)
    figures(panels, plot=plot, figure=figure, title=title)


def show_plant(params: Session, result: Any, data: dict[str, Any]) -> None:
    """The plant's order and signals, its least damped poles, the export and the notes."""
    unstable = data["unstable"]
    out.print(
        Text.assemble(
            (printable(params.name), "bold"),
            f": {data['model']} plant at {data['speed']:g} m/s, order {data['order']}, "
            f"{len(data['inputs'])} inputs, {len(data['outputs'])} outputs, ",
            (f"{unstable} unstable pole(s)", "red") if unstable else "stable",
        ),
        highlight=False,
    )
    say("inputs: " + ", ".join(data["inputs"]))
    say("outputs: " + ", ".join(data["outputs"]))
    table = Table(title="least damped poles")
    for column in ("real (1/s)", "imag (rad/s)", "frequency (Hz)", "damping", ""):
        table.add_column(column)
    poles = sorted(
        zip(data["poles"]["real"], data["poles"]["imag"], strict=True), key=lambda p: -p[0]
    )
    for re_, im in [p for p in poles if p[1] >= 0][:12]:
        magnitude = (re_**2 + im**2) ** 0.5
        table.add_row(
            f"{re_:+.4f}",
            f"{im:.4f}",
            f"{im / 6.283185307179586:.4f}",
            f"{-re_ / magnitude:.4f}" if magnitude else "",
            Text("UNSTABLE", style="red") if re_ > 0 else "",
        )
    out.print(table)
    if result.export:
        say(f"exported to {result.export} (A, B, C, D, names; positive feedback u = K y)")
    for note in data["notes"]:
        say(f"note: {note}")


@app.command()
def report(
    session: SessionArg,
    out_file: Annotated[
        str | None,
        typer.Option(
            "-o",
            "--out",
            help="Write to FILE.md or FILE.html (default: Markdown on stdout).",
            metavar="FILE",
        ),
    ] = None,
    compute: Annotated[
        bool, typer.Option("--compute", help="Run the missing or out-of-date results first.")
    ] = False,
    set_: SetOpt = None,
) -> None:
    """A design-review document of a saved session: Markdown on stdout, or a file.

    -o FILE.html is one self-contained page (its figures inline as SVG, real
    tables); -o FILE.md is Markdown with its figures as SVG files in
    FILE_figures/ beside it.
    """
    from flaptui.report import build_report, figures_folder, to_markdown, write_report

    params, path = open_session_file(session, set_)
    inputs = inputs_of(params, path)
    refuse_input(out_file, inputs, "--out")
    outcome = run("report", params, ReportRequest(compute=compute))
    params, computed = outcome.session, outcome.computed
    blocks = build_report(params, str(path), computed)
    if out_file is None:
        sys.stdout.write(to_markdown(blocks))
        return
    try:
        written = guarded(lambda: write_report(blocks, out_file, inputs=inputs, name="--out"))
    except typer.Exit:
        if computed:  # the error is printed; say what else was lost
            say(f"the computed results ({', '.join(computed)}) were not saved", console=err)
        raise
    figure_words = (
        f" and {len(written) - 1} figures in {figures_folder(out_file)}"
        if len(written) > 1
        else ""
    )
    say(
        f"wrote {written[0]}{figure_words}"
        + (f" (computed: {', '.join(computed)})" if computed else ""),
        console=err,
    )


@app.command()
def diff(
    a: Annotated[str, typer.Argument(help="First session (file or bundled name).", metavar="A")],
    b: Annotated[str, typer.Argument(help="Second session.", metavar="B")],
    json_out: JsonOpt = False,
    set_: SetOpt = None,
) -> None:
    """Parameters that differ between two sessions, and their results side by side.

    --set applies to both sessions (what a change does to two variants).
    """
    from core.review import diff_sessions

    first, second = open_session(a, set_), open_session(b, set_)
    result = diff_sessions(first, second)
    if json_out:
        print_json(result.to_dict())
        return
    if result.empty:
        say("no differences")
        return
    for title, changes in (("parameters", result.parameters), ("results", result.results)):
        if not changes:
            continue
        rows = [
            (c.key, str(c.a), str(c.b), c.unit, "" if c.change is None else f"{c.change:+.4g}")
            for c in changes
        ]
        out.print(rich_table(f"{title}: {a} -> {b}", ("key", a, b, "unit", "change"), rows))
