"""The whole-storm commands of the `flaptui` command line: ``schedule``, ``storm``
(also ``simulate --storm``) and ``envelope``.

Thin wrappers over the jobs of the same names (`core.jobs.operation`),
registered on the one typer app of `flaptui.cli` (which imports this module),
with its guards, options and printing.  Tables, words and figures are the
plotting layer's (`flaptui.operation_plots`, `flaptui.envelope_plots`), shared with the
app and the report.
"""

from __future__ import annotations

from typing import Annotated, Any

import typer

from core.errors import InputError, Problem
from core.jobs import EnvelopeRequest, ScheduleRequest, StormRequest
from core.session import Session, inputs_of
from flaptui import envelope_plots, operation_plots
from flaptui.cli import (
    app,
    check_figure,
    figures,
    guarded,
    open_session_file,
    out,
    print_json,
    rich_table,
    run,
    say,
    tell,
)
from flaptui.cli_options import (
    CoverageOpt,
    FigureOpt,
    FlapsOpt,
    GammaFactorOpt,
    JsonOpt,
    PlotOpt,
    ResolutionOpt,
    SessionArg,
    SetOpt,
    WorkersOpt,
    choice_option,
    speeds_option,
)

FeDesignOpt = Annotated[
    str | None,
    choice_option(
        ScheduleRequest, "design", "The design (a schedule has one: the bridge's observer form)."
    ),
]
StormOpt = Annotated[
    str | None,
    typer.Option(
        "--storm",
        help="U0:U1:T: the mean wind ramps from U0 to U1 (m/s) over T s, then holds "
        "(default the storm block).",
        metavar="U0:U1:T",
    ),
]
ScheduledOpt = Annotated[
    bool | None,
    typer.Option(
        "--scheduled/--fixed",
        help="The scheduled controller, or one controller designed at the storm's highest "
        "mean wind (default storm.scheduled).",
    ),
]
TurbulenceOpt = Annotated[
    bool | None,
    typer.Option(
        "--turbulence/--no-turbulence",
        help="Turbulent wind on top of the mean (default simulation.turbulence).",
    ),
]
SeedOpt = Annotated[
    int | None,
    typer.Option(help="Seed of the wind field (default simulation.seed).", metavar="N"),
]
DurationOpt = Annotated[
    float | None,
    typer.Option(
        help="Simulated time (s); the mean holds after the ramp (default the ramp).",
        metavar="SECONDS",
    ),
]


def parse_storm(text: str | None) -> tuple[float | None, float | None, float | None]:
    """``"U0:U1:T"`` as ``(U0, U1, T)``; ``None`` gives three ``None`` (the session's).

    The values are checked afterwards by their session keys
    (``storm.start_speed``, ``storm.end_speed``, ``storm.ramp_s``).
    """
    if text is None:
        return None, None, None
    parts = text.split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        u0, u1, ramp = (float(p) for p in parts)
    except ValueError:
        raise InputError(
            Problem("--storm", f"expects U0:U1:T (m/s, m/s, s), e.g. 40:65:600, got {text!r}")
        ) from None
    return u0, u1, ramp


def show_result(
    params: Session,
    data: dict[str, Any],
    kind: str,
    title: str,
    *,
    json_out: bool,
    plot: bool,
    figure: str | None,
) -> None:
    """A result's table, words, notes and figure (or its JSON): ``{kind}_table``,
    ``{kind}_words`` and the figure ``{kind}`` of its plotting module (kind
    ``schedule``, ``storm``, ``envelope``)."""
    module = envelope_plots if kind == "envelope" else operation_plots
    panels = [(getattr(module, kind), (data,))]
    title = f"{params.name}: {title}"
    if json_out:
        figures(panels, plot=False, figure=figure, title=title)
        tell(data)
        print_json(data)
        return
    header, *rows = getattr(module, f"{kind}_table")(data)
    out.print(rich_table(title, header, rows))
    for line in getattr(module, f"{kind}_words")(data):
        say(line)
    for note in data.get("notes", []):
        say(f"note: {note}")
    figures(panels, plot=plot, figure=figure, title=title)


def shown(json_out: bool, plot: bool, figure: str | None) -> dict[str, Any]:
    """How `show_result` shows a result: the output options of the command."""
    return {"json_out": json_out, "plot": plot, "figure": figure}


def storm_command(
    session: str,
    *,
    storm: str | None,
    duration: float | None,
    scheduled: bool | None,
    turbulence: bool | None,
    seed: int | None,
    flaps: int | None,
    coverage: float | None,
    gamma_factor: float | None,
    json_out: bool,
    plot: bool,
    figure: str | None,
    set_: list[str] | None,
) -> None:
    """What ``storm`` and ``simulate --storm`` do."""
    start, end, ramp = guarded(lambda: parse_storm(storm))
    params, path = open_session_file(session, set_)
    check_figure(figure, inputs_of(params, path))
    request = StormRequest(
        start_speed=start,
        end_speed=end,
        ramp_s=ramp,
        duration=duration,
        scheduled=scheduled,
        turbulence=turbulence,
        seed=seed,
        flaps=flaps,
        coverage=coverage,
        gamma_factor=gamma_factor,
    )
    flags = {"start_speed": "--storm", "end_speed": "--storm", "ramp_s": "--storm"}
    data = run("storm", params, request, flags=flags).to_dict()
    show_result(params, data, "storm", "storm simulation", **shown(json_out, plot, figure))


@app.command("storm")
def storm_(
    session: SessionArg,
    storm: StormOpt = None,
    duration: DurationOpt = None,
    scheduled: ScheduledOpt = None,
    turbulence: TurbulenceOpt = None,
    seed: SeedOpt = None,
    flaps: FlapsOpt = None,
    coverage: CoverageOpt = None,
    gamma_factor: GammaFactorOpt = None,
    json_out: JsonOpt = False,
    plot: PlotOpt = True,
    figure: FigureOpt = None,
    set_: SetOpt = None,
) -> None:
    """A storm: the mean wind ramps up over minutes, turbulence on top, the aeroelastic
    plant following the mean wind (a parameter-varying model), open loop and with the
    scheduled controller through the actuator (servo, delay, angle and rate limits).

    The same as ``flaptui simulate SESSION --storm U0:U1:T``.  JSON: time,
    wind_mean, wind_estimate and, for each loop (open, closed), pitch_mid,
    heave_mid, flap_max_deg, saturated_fraction, max_rate_deg_s, diverged and
    diverged_time.
    """
    storm_command(
        session,
        storm=storm,
        duration=duration,
        scheduled=scheduled,
        turbulence=turbulence,
        seed=seed,
        flaps=flaps,
        coverage=coverage,
        gamma_factor=gamma_factor,
        json_out=json_out,
        plot=plot,
        figure=figure,
        set_=set_,
    )


@app.command()
def schedule(
    session: SessionArg,
    speeds: Annotated[
        str | None, speeds_option("control.schedule.speeds, else the default grid")
    ] = None,
    design: FeDesignOpt = None,
    flaps: FlapsOpt = None,
    coverage: CoverageOpt = None,
    gamma_factor: GammaFactorOpt = None,
    pointwise: Annotated[
        bool,
        typer.Option(
            "--pointwise/--no-pointwise",
            help="Beside each frozen check, the index of the controller designed at that "
            "very speed (one more design per check).",
        ),
    ] = True,
    workers: WorkersOpt = None,
    json_out: JsonOpt = False,
    plot: PlotOpt = True,
    figure: FigureOpt = None,
    set_: SetOpt = None,
) -> None:
    """One controller for every wind speed: the bridge's central controllers in observer
    form at the design speeds, their gains interpolated in the estimated mean wind, and
    the frozen-speed checks between the design speeds (stable, the robustness index,
    beside the pointwise design's: the cost of scheduling).
    """
    params, path = open_session_file(session, set_)
    check_figure(figure, inputs_of(params, path))
    request = ScheduleRequest(
        speeds=speeds,
        design=design,
        flaps=flaps,
        coverage=coverage,
        gamma_factor=gamma_factor,
        pointwise=pointwise,
        workers=workers,
    )
    data = run("schedule", params, request).to_dict()
    show_result(
        params,
        data,
        "schedule",
        "controller schedule",
        json_out=json_out,
        plot=plot,
        figure=figure,
    )


@app.command()
def envelope(
    session: SessionArg,
    design: FeDesignOpt = None,
    flaps: FlapsOpt = None,
    coverage: CoverageOpt = None,
    gamma_factor: GammaFactorOpt = None,
    speeds: Annotated[
        str | None,
        speeds_option("envelope.speeds, else 15 over the schedule's design speeds"),
    ] = None,
    resolution: ResolutionOpt = None,
    full_grid: Annotated[
        bool,
        typer.Option(
            "--full-grid",
            help="Assess every speed of the grid and nothing between (slower; no search).",
        ),
    ] = False,
    workers: WorkersOpt = None,
    json_out: JsonOpt = False,
    plot: PlotOpt = True,
    figure: FigureOpt = None,
    set_: SetOpt = None,
) -> None:
    """The operating envelope: at each mean wind speed every criterion against its limit
    (the envelope and actuator blocks): the scheduled loop stable, its robustness index,
    its delay margin, the peak flap angle and rate under the design turbulence, stable
    with any single flap or sensor failure; the highest speed up to which all hold
    (speed_limit), what stops it (limited_by), and the open-loop limit beside it.

    A criterion that cannot be evaluated at a speed counts as failed there, with
    its reason.  The limit is searched, not swept: the grid of --speeds brackets
    the first speed where a criterion fails and bisection resolves it to
    --resolution, assessing only the speeds the answer needs (listed in the output).
    """
    params, path = open_session_file(session, set_)
    check_figure(figure, inputs_of(params, path))
    request = EnvelopeRequest(
        design=design,
        flaps=flaps,
        coverage=coverage,
        gamma_factor=gamma_factor,
        speeds=speeds,
        resolution=resolution,
        full_grid=full_grid or None,
        workers=workers,
    )
    data = run("envelope", params, request).to_dict()
    show_result(
        params, data, "envelope", "operating envelope", json_out=json_out, plot=plot, figure=figure
    )


__all__ = ["parse_storm", "show_result", "storm_command"]
