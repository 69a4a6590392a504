"""The assessment commands of the `flaptui` command line: ``margins`` and ``faults``.

Thin wrappers over the jobs of the same names (`core.jobs.assessment`),
registered on the one typer app of `flaptui.cli` (which imports this module),
with its guards, options and printing.  The tables and figures are the
plotting layer's (`flaptui.assessment_plots`), shared with the app and the
report.
"""

from __future__ import annotations

from typing import Annotated

import typer

from core.jobs import FaultsRequest, MarginsRequest
from core.session import inputs_of
from flaptui import assessment_plots
from flaptui.cli import (
    Panel,
    app,
    check_figure,
    design_choices,
    evaluated,
    fail,
    figures,
    open_session_file,
    out,
    print_json,
    rich_table,
    run,
    say,
    tell,
    with_controller,
)
from flaptui.cli_control import design_option
from flaptui.cli_options import (
    ControllerOpt,
    CoverageOpt,
    FeedbackOpt,
    FigureOpt,
    FlapsOpt,
    GammaFactorOpt,
    JsonOpt,
    OrderOpt,
    PlotOpt,
    SessionArg,
    SetOpt,
    WorkersOpt,
    speeds_option,
)


@app.command()
def margins(
    session: SessionArg,
    design: Annotated[str | None, design_option(MarginsRequest, "control.design")] = None,
    flaps: FlapsOpt = None,
    coverage: CoverageOpt = None,
    gamma_factor: GammaFactorOpt = None,
    order: OrderOpt = None,
    speeds: Annotated[str | None, speeds_option("control.speeds")] = None,
    controller: ControllerOpt = None,
    feedback: FeedbackOpt = None,
    workers: WorkersOpt = None,
    json_out: JsonOpt = False,
    plot: PlotOpt = True,
    figure: FigureOpt = None,
    set_: SetOpt = None,
) -> None:
    """Delay and disk margins of the designed loop against wind speed.

    delay_margin_s: the largest extra delay common to every flap channel that
    the closed loop stands (on top of actuator.delay_s, which the plant
    holds), exact from the loop's frequency response; disk_margin: the
    symmetric multiloop disk margin at the flap inputs (all channels at once)
    with its gain (dB) and phase (deg) equivalents.  null in the JSON ("—"
    in the table) where the loop is not stabilised; delay_unbounded marks a
    loop that stands any delay.
    """
    params, path = open_session_file(session, set_)
    check_figure(figure, with_controller(inputs_of(params, path), controller))
    request = MarginsRequest(
        design=design,
        speeds=speeds,
        workers=workers,
        **design_choices(flaps, coverage, gamma_factor, order),
        **evaluated(MarginsRequest, controller, feedback),
    )
    data = run("margins", params, request).to_dict()
    title = f"{params.name}: {assessment_plots.margins_title(data)}"
    panels: list[Panel] = [
        (assessment_plots.margins, (data, "delay")),
        (assessment_plots.margins, (data, "disk")),
    ]
    if json_out:
        figures(panels, plot=False, figure=figure, title=title)
        tell(data)
        print_json(data)
        return
    header, *rows = assessment_plots.margins_table(data)
    out.print(rich_table(title, header, rows))
    say(assessment_plots.margins_words(data))
    for note in data["notes"]:
        say(f"note: {note}")
    figures(panels, plot=plot, figure=figure, title=title)


@app.command()
def faults(
    session: SessionArg,
    speed: Annotated[
        float | None,
        typer.Option(help="Wind speed (m/s); default control.plant_speed.", metavar="M/S"),
    ] = None,
    design: Annotated[str | None, design_option(FaultsRequest, "control.design")] = None,
    flaps: FlapsOpt = None,
    coverage: CoverageOpt = None,
    gamma_factor: GammaFactorOpt = None,
    order: OrderOpt = None,
    double: Annotated[
        bool,
        typer.Option(
            "--double",
            help="Every pair of two failures instead of the single ones (counted first; "
            "refused beyond 1000 cases).",
        ),
    ] = False,
    controller: ControllerOpt = None,
    feedback: FeedbackOpt = None,
    json_out: JsonOpt = False,
    plot: PlotOpt = True,
    figure: FigureOpt = None,
    set_: SetOpt = None,
) -> None:
    """Every single failure of the designed system at one speed: each flap pair stuck
    (at zero, or frozen at its angle: the same linear stability) and each pitch sensor
    lost (read as zero), with the closed loop's verdict and robustness index.

    The nominal loop and the open loop (no control) are given for comparison;
    worst is the failure with the largest gamma (an unstable one first).  With
    --double there is no figure.
    """
    params, path = open_session_file(session, set_)
    check_figure(figure, with_controller(inputs_of(params, path), controller))
    if double and figure is not None:
        raise fail("--figure: the pairs of --double have no figure", 2)
    request = FaultsRequest(
        speed=speed,
        design=design,
        double=double or None,
        **design_choices(flaps, coverage, gamma_factor, order),
        **evaluated(FaultsRequest, controller, feedback),
    )
    data = run("faults", params, request).to_dict()
    title = f"{params.name}: {assessment_plots.faults_title(data)}"
    panels: list[Panel] = [] if data["double"] else [(assessment_plots.faults, (data,))]
    if json_out:
        figures(panels, plot=False, figure=figure, title=title)
        tell(data)
        print_json(data)
        return
    header, *rows = assessment_plots.faults_table(data)
    out.print(rich_table(title, header, rows))
    for line in assessment_plots.faults_words(data):
        say(line)
    for note in data["notes"]:
        say(f"note: {note}")
    figures(panels, plot=plot, figure=figure, title=title)


__all__ = ["faults", "margins"]
