"""The analysis commands of the `flaptui` command line: ``modes``, ``stability``,
``plant``, ``report`` and ``diff``.

Thin wrappers over the jobs (`core.jobs`), registered on the one typer app of
`flaptui.cli` (which imports this module) with its guards and printing.
"""

from __future__ import annotations

import sys
from typing import (
    Annotated,
    Any,
)

import typer
from rich.table import (
    Table,
)
from rich.text import (
    Text,
)

from core.errors import (
    WriteFailed,
)
from core.jobs import (
    ModesRequest,
    PlantRequest,
    ReportRequest,
    StabilityRequest,
)
from core.session import (
    Session,
    inputs_of,
)
from flaptui import (
    plots,
)
from flaptui.cli import (
    JsonOpt,
    PlotOpt,
    SessionArg,
    SetOpt,
    app,
    err,
    fail,
    guarded,
    open_session,
    open_session_file,
    out,
    print_json,
    refuse_input,
    rich_table,
    run,
    say,
    show_figure,
    warn,
)
from flaptui.text import (
    one_line,
    printable,
)


@app.command()
def modes(
    session: SessionArg,
    count: Annotated[
        int | None, typer.Option(help="Modes of each kind (default analysis.mode_count).", min=1)
    ] = None,
    export: Annotated[
        str | None,
        typer.Option(
            help="Also write the modal model (the analysis.aero_modes lowest modes of each "
            "kind, docs/modal-format.md) to this JSON file, for another program or a review.",
        ),
    ] = None,
    json_out: JsonOpt = False,
    plot: PlotOpt = True,
    set_: SetOpt = None,
) -> None:
    """Natural modes of the bridge: frequency, period, kind and symmetry."""
    params, path = open_session_file(session, set_)
    refuse_input(export, inputs_of(params, path), "--export")
    result = run("modes", params, ModesRequest(count=count, export=export), bar=False)
    if export is not None:
        say(f"wrote the modal model to {export}", console=err)
    if json_out:
        print_json(result.to_dict())
        return
    show_modes(params, result, plot)


def show_modes(params: Session, result: Any, plot: bool) -> None:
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
    if plot:
        for kind in ("vertical", "torsional", "lateral"):
            picked = [m.index for m in result.modes if m.kind == kind][:3]
            if picked:
                show_figure(plots.mode_shapes, result.to_dict(), picked)


@app.command()
def stability(
    session: SessionArg,
    model: Annotated[
        str | None, typer.Option(help="section | fe (default analysis.model).")
    ] = None,
    aero: Annotated[
        str | None,
        typer.Option(help="thin-aerofoil | flutter-derivatives (default aero.theory)."),
    ] = None,
    speeds: Annotated[
        str | None,
        typer.Option(help="start:stop:step in m/s, stop included (default analysis.speeds)."),
    ] = None,
    json_out: JsonOpt = False,
    plot: PlotOpt = True,
    csv: Annotated[
        str | None, typer.Option(help="Write the branches (speed, frequency, damping) to CSV.")
    ] = None,
    set_: SetOpt = None,
) -> None:
    """Flutter and divergence speeds, root locus, frequency and damping against wind speed."""
    params, path = open_session_file(session, set_)
    refuse_input(csv, inputs_of(params, path), "--csv")
    request = StabilityRequest(model=model, theory=aero, speeds=speeds)
    result = run("stability", params, request)
    if csv:
        guarded(lambda: write_branches_csv(result, csv))
    if json_out:
        print_json(result.to_dict())
        return
    show_stability(params, result, plot)


def write_branches_csv(result: Any, path: str) -> None:
    from core.session import write_atomic

    lines = ["branch,speed_m_s,frequency_hz,damping_ratio,real,imag"]
    for b in result.branches:
        for row in zip(
            b["speeds"], b["frequency_hz"], b["damping_ratio"], b["real"], b["imag"], strict=True
        ):
            lines.append(f"{b['label']}," + ",".join(f"{v:.8g}" for v in row))
    write_atomic(path, "\n".join(lines) + "\n")


def show_stability(params: Session, result: Any, plot: bool) -> None:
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
    if plot:
        data = result.to_dict()
        show_figure(plots.root_locus, data)
        show_figure(plots.frequency_vs_speed, data)
        show_figure(plots.damping_vs_speed, data)
        if result.critical:
            show_figure(plots.crossing_shape, data, 0)


@app.command()
def plant(
    session: SessionArg,
    speed: Annotated[
        float | None, typer.Option(help="Wind speed (m/s; default control.plant_speed).")
    ] = None,
    model: Annotated[str | None, typer.Option(help="fe (default) | section.")] = None,
    export: Annotated[
        str | None, typer.Option(help="Write A, B, C, D and names to FILE.npz or FILE.mat.")
    ] = None,
    input_: Annotated[
        str, typer.Option("--input", help="Input of the plotted response (name or index).")
    ] = "0",
    output: Annotated[
        str, typer.Option(help="Output of the plotted response (name or index).")
    ] = "0",
    json_out: JsonOpt = False,
    plot: PlotOpt = True,
    set_: SetOpt = None,
) -> None:
    """The open-loop flap control plant: order, signals, poles, a frequency response."""
    params, path = open_session_file(session, set_)
    refuse_input(export, inputs_of(params, path), "--export")
    request = PlantRequest(speed=speed, model=model, input=input_, output=output, export=export)
    result = run("plant", params, request, bar=False)
    if json_out:
        print_json(result.to_dict())
        return
    data = result.to_dict()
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
    if plot:
        show_figure(plots.plant_poles, data)
        show_figure(plots.plant_response, data)


@app.command()
def report(
    session: SessionArg,
    output: Annotated[
        str | None,
        typer.Option("-o", "--output", help="Write to FILE.md or FILE.html (default: stdout)."),
    ] = None,
    compute: Annotated[
        bool, typer.Option("--compute", help="Run the missing or out-of-date results first.")
    ] = False,
    set_: SetOpt = None,
) -> None:
    """A design-review document of a saved session (Markdown, or HTML)."""
    from core.session import write_atomic
    from flaptui.report import build_report, to_html, to_markdown

    params, path = open_session_file(session, set_)
    refuse_input(output, inputs_of(params, path), "--output")
    outcome = run("report", params, ReportRequest(compute=compute))
    params, computed = outcome.session, outcome.computed
    blocks = build_report(params, str(path), computed)
    as_html = output is not None and output.lower().endswith((".html", ".htm"))
    text = to_html(blocks) if as_html else to_markdown(blocks)
    if output is None:
        sys.stdout.write(text)
        return
    try:
        write_atomic(output, text)
    except WriteFailed as exc:
        lost = f"; the computed results ({', '.join(computed)}) were not saved" if computed else ""
        raise fail(f"{one_line(exc)}{lost}", 1) from None
    say(
        f"wrote {output}" + (f" (computed: {', '.join(computed)})" if computed else ""),
        console=err,
    )


@app.command()
def diff(
    a: Annotated[str, typer.Argument(help="First session (file or bundled name).")],
    b: Annotated[str, typer.Argument(help="Second session.")],
    json_out: JsonOpt = False,
) -> None:
    """Parameters that differ between two sessions, and their results side by side."""
    from core.review import diff_sessions

    first, second = open_session(a, None), open_session(b, None)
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
