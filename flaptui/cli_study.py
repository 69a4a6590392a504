"""The commands of the `flaptui` command line that write sessions and result files
rather than run one analysis: ``study`` (a grid of design variants on Dask) and
``import-modes`` (a session around another FE program's modes).

Registered on the one typer app of `flaptui.cli` (which imports this module),
with its guards, options and printing.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from core.jobs import StudyRequest
from core.session import clean_results, inputs_of
from flaptui import plots
from flaptui.cli import (
    app,
    check_figure,
    err,
    figures,
    guarded,
    out,
    print_json,
    refuse_input,
    rich_table,
    run,
    say,
    warn,
)
from flaptui.cli_options import (
    FigureOpt,
    JsonOpt,
    PlotOpt,
    SessionArg,
    SetOpt,
    TargetGammaOpt,
    WorkersOpt,
    choice_option,
    speeds_option,
)


@app.command()
def study(
    session: SessionArg,
    vary: Annotated[
        list[str] | None,
        typer.Option(
            "--vary",
            help="KEY=V1,V2,... or KEY=a:b:c (repeatable; the grid is their product).",
            metavar="KEY=VALUES",
        ),
    ] = None,
    design: Annotated[
        str | None,
        choice_option(StudyRequest, "design", "The controller design (default control.design)."),
    ] = None,
    speeds: Annotated[str | None, speeds_option("control.speeds")] = None,
    target_gamma: TargetGammaOpt = None,
    envelope: Annotated[
        bool,
        typer.Option(
            "--envelope",
            help="Each point also runs the operating envelope: its speed_limit and "
            "limited_by join the record (a minute or two per point on a long bridge).",
        ),
    ] = False,
    workers: WorkersOpt = None,
    scheduler: Annotated[
        str | None,
        typer.Option(
            help="Dask scheduler address tcp://host:port (or DASK_SCHEDULER_ADDRESS).",
            metavar="ADDRESS",
        ),
    ] = None,
    out_file: Annotated[
        str | None,
        typer.Option("--out", help="Results file (default: SESSION.study.jsonl).", metavar="FILE"),
    ] = None,
    resume: Annotated[
        bool, typer.Option(help="Skip the points already in the results file.")
    ] = False,
    overwrite: Annotated[
        bool,
        typer.Option(
            help="Start afresh over the finished points of the results file (the old file "
            "is kept as a dated backup)."
        ),
    ] = False,
    json_out: JsonOpt = False,
    plot: PlotOpt = True,
    figure: FigureOpt = None,
    set_: SetOpt = None,
) -> None:
    """A grid of design variants run as independent tasks on Dask (local or a cluster)."""
    import signal
    import threading

    from core.session import absolute_file_paths, apply_overrides, read_session_data
    from core.study import default_results_path

    # Raw data: a base that only becomes valid through --vary is a study too.
    data, path = guarded(lambda: read_session_data(session))
    base = guarded(lambda: apply_overrides(data, set_ or ()))
    base = absolute_file_paths(base, path.parent)  # a point is validated on a worker
    base, warnings = clean_results(base)
    for warning in warnings:
        warn(warning)
    target = out_file or str(default_results_path(path))
    inputs = inputs_of(base, path)
    refuse_input(target, inputs, "--out")
    check_figure(figure, {**inputs, Path(target): "the results file (--out)"})
    request = StudyRequest(
        varies=tuple(vary or ()),
        design=design,
        speeds=speeds,
        target_gamma=target_gamma,
        envelope=envelope or None,
        out_path=target,
        workers=workers,
        scheduler=scheduler,
        resume=resume,
        overwrite=overwrite,
    )
    cancel = threading.Event()
    previous = signal.signal(signal.SIGINT, lambda *_: cancel.set())
    try:
        result = run("study", base, request, cancel=cancel)
    finally:
        signal.signal(signal.SIGINT, previous)
    data_out = result.to_dict()
    for note in data_out.get("notes") or []:
        say(f"note: {note}", console=err)
    panels = [(plots.study_targets, (data_out,))]
    if json_out:
        figures(panels, plot=False, figure=figure, title=f"study of {path.stem}")
        print_json(data_out)
        stopped(data_out)
        return
    varied = data_out["varied"]
    rows = []
    for point in data_out["points"]:
        values = [str(point["params"].get(k)) for k in varied]
        rows.append(
            (
                *values,
                "" if point.get("flutter") is None else f"{point['flutter']:.2f}",
                "" if point.get("divergence") is None else f"{point['divergence']:.2f}",
                "none" if point.get("target_speed") is None else f"{point['target_speed']:.2f}",
                *(envelope_cells(point) if envelope else ()),
                point.get("status", "pending"),
                (point.get("error") or "")[:60],
            )
        )
    out.print(
        rich_table(
            f"{data_out['done']} of {data_out['total']} points, results in {target}",
            (
                *varied,
                "flutter",
                "divergence",
                "target speed",
                *(("speed limit", "limited by") if envelope else ()),
                "status",
                "error",
            ),
            rows,
        )
    )
    figures(panels, plot=plot, figure=figure, title=f"study of {path.stem}")
    stopped(data_out)


def envelope_cells(point: dict[str, Any]) -> tuple[str, str]:
    """A study point's operating envelope: its speed limit (m/s) and what limits it."""
    limit = point.get("speed_limit")
    return ("none" if limit is None else f"{limit:.2f}", str(point.get("limited_by") or ""))


def stopped(study_data: dict[str, Any]) -> None:
    """A cancelled study exits 130 and one whose workers all died 1, after what it kept."""
    if study_data.get("cancelled"):
        say("stopped: the finished points are kept; --resume continues", console=err)
        raise typer.Exit(130)
    if study_data.get("workers_lost"):
        say(
            "error: every worker died; the finished points are kept; --resume continues",
            console=err,
        )
        raise typer.Exit(1)


@app.command("import-modes")
def import_modes_command(
    modal_file: Annotated[
        str, typer.Argument(help="A flaptui-modal JSON file (docs/modal-format.md).")
    ],
    session: Annotated[
        str, typer.Option("--session", help="The session file to create.", metavar="FILE")
    ],
    name: Annotated[
        str | None, typer.Option(help="The session's name (default: the file's).", metavar="NAME")
    ] = None,
    mass: Annotated[
        float | None,
        typer.Option(
            help="Deck mass per length, kg/m (section.mass), if the file gives none.",
            metavar="KG/M",
        ),
    ] = None,
    inertia: Annotated[
        float | None,
        typer.Option(
            help="Deck mass moment of inertia per length, kg m^2/m (section.inertia), "
            "if the file gives none.",
            metavar="KG*M^2/M",
        ),
    ] = None,
    damping: Annotated[
        float | None,
        typer.Option(
            help="Damping ratio of the modes the file gives none (bridge.damping_ratio).",
            metavar="RATIO",
        ),
    ] = None,
    force: Annotated[
        bool, typer.Option("--force", help="Replace an existing session file.")
    ] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
) -> None:
    """Check a modal file from another FE program and create a session around it."""
    from core.jobs import import_modes

    result = guarded(
        lambda: import_modes(
            modal_file,
            session,
            name=name,
            mass=mass,
            inertia=inertia,
            damping_ratio=damping,
            overwrite=force,
        )
    )
    for text in result["warnings"]:
        warn(text)
    if json_out:
        print_json(result)
        return
    deck = result["deck"]
    say(
        f"{modal_file}: {len(result['modes'])} modes on {deck['nodes']} nodes, "
        f"{len(deck['span_bounds'])} spans, b = {deck['half_chord']:g} m, "
        f"m = {deck['mass_per_length']:g} kg/m, I = {deck['inertia_per_length']:g} kg m^2/m"
    )
    rows = [
        [
            m["label"],
            m["kind"],
            m["symmetry"] or "",
            f"{m['frequency_hz']:.4f}",
            f"{m['damping_ratio']:.2%}",
            "yes" if m["used"] else "no",
        ]
        for m in result["modes"]
    ]
    out.print(
        rich_table("modes", ("mode", "kind", "symmetry", "f (Hz)", "damping", "deck load"), rows)
    )
    for note in result["notes"]:
        say(note)
    say(f"wrote {result['session']} (bridge.modal_file = {result['modal_file']})")
