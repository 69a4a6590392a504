"""The control commands of the `flaptui` command line: ``robust``, ``controller``,
``layout``, ``simulate`` and ``buffeting``.

Thin wrappers over the jobs (`core.jobs`), registered on the one typer app of
`flaptui.cli` (which imports this module) with its guards, options and
printing.  Each command's figures are one list of panels, drawn in the
terminal and written by ``--figure``.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

import typer

from core.jobs import (
    BuffetingRequest,
    ControllerRequest,
    LayoutRequest,
    RobustRequest,
    SimulationRequest,
    robust_export_names,
)
from core.session import Session, check_outputs_in, inputs_of
from flaptui import buffeting_plots, plots
from flaptui.cli import (
    Panel,
    app,
    check_figure,
    design_choices,
    err,
    evaluated,
    fail,
    figures,
    guarded,
    key_overrides,
    open_session_file,
    order_value,
    out,
    print_json,
    refuse_input,
    rich_table,
    run,
    say,
    tell,
    warn,
    with_controller,
    words_gamma,
)
from flaptui.cli_options import (
    ControllerOpt,
    CoverageOpt,
    CsvOutOpt,
    FeedbackOpt,
    FigureOpt,
    FlapsOpt,
    GammaFactorOpt,
    JsonOpt,
    OrderOpt,
    PlotOpt,
    ResolutionOpt,
    SessionArg,
    SetOpt,
    SpeedOpt,
    TargetGammaOpt,
    WorkersOpt,
    choice_option,
    speeds_option,
)


def design_option(request: type, default: str) -> Any:
    """``--design`` of a command whose request field ``design`` sets session key `default`."""
    return choice_option(request, "design", f"The controller design (default {default}).")


@app.command()
def robust(
    session: SessionArg,
    design: Annotated[str | None, design_option(RobustRequest, "control.design")] = None,
    flaps: FlapsOpt = None,
    coverage: CoverageOpt = None,
    gamma_factor: GammaFactorOpt = None,
    order: OrderOpt = None,
    speeds: Annotated[str | None, speeds_option("control.speeds")] = None,
    controller: ControllerOpt = None,
    feedback: FeedbackOpt = None,
    json_out: JsonOpt = False,
    plot: PlotOpt = True,
    figure: FigureOpt = None,
    export: Annotated[
        str | None,
        typer.Option(
            help="Folder for plant_U{speed} and controller_U{speed} (.npz and .mat).",
            metavar="DIR",
        ),
    ] = None,
    workers: WorkersOpt = None,
    set_: SetOpt = None,
) -> None:
    """Robust (Glover-McFarlane) flap controllers against wind speed.

    Positive feedback, as in the paper: u = K y, gamma = ||[K; I](I - P K)^-1 [P I]||.
    """
    params, path = open_session_file(session, set_)
    inputs = with_controller(inputs_of(params, path), controller)
    check_figure(figure, inputs)
    request = RobustRequest(
        design=design,
        speeds=speeds,
        export_dir=export,
        workers=workers,
        **design_choices(flaps, coverage, gamma_factor, order),
        **evaluated(RobustRequest, controller, feedback),
    )
    if export is not None:
        names = guarded(lambda: robust_export_names(params, request), request)
        guarded(lambda: check_outputs_in(export, names, inputs, "--export"))
    data = run("robust", params, request).to_dict()
    title = f"{params.name}: robustness against wind speed"
    panels: list[Panel] = [(plots.robustness, ([data],))]
    if json_out:
        figures(panels, plot=False, figure=figure, title=title)
        tell(data)
        print_json(data)
        return
    show_robust(params, data, export)
    figures(panels, plot=plot, figure=figure, title=title)


def show_robust(params: Session, data: dict[str, Any], export: str | None) -> None:
    """The table of gamma against speed, the open loop's speeds, the notes, the export."""
    columns = ["speed (m/s)", "gamma", "gamma_min", "gamma (design level)", "controller order"]
    reduced = data["gamma_reduced"]
    if reduced is not None:
        columns.insert(3, f"gamma, order {data['order']}")
    rows = []
    for i, u in enumerate(data["speeds"]):
        row = [f"{u:g}", words_gamma(data["gamma"][i]), words_gamma(data["gamma_min"][i])]
        if reduced is not None:
            row.append(words_gamma(reduced[i]))
        row += [words_gamma(data["gamma_design"][i]), str(data["controller_order"][i])]
        rows.append(tuple(row))
    flaps_text = "" if data["flap_count"] is None else f", {data['flap_count']} flapped elements"
    out.print(
        rich_table(f"{params.name}: {data['design']} design{flaps_text}", tuple(columns), rows)
    )
    open_loop = data.get("open_loop") or {}
    found = [f"{k} {open_loop[k]:.2f} m/s" for k in ("flutter", "divergence") if open_loop.get(k)]
    say(
        f"open loop ({data['model']} model): {', '.join(found) or 'stable over the range'}; "
        "controllers in positive feedback u = K y"
    )
    for note in data["notes"]:
        say(f"note: {note}")
    if export:
        say(f"exported {len(data['exported'])} files to {export}")


@app.command()
def controller(
    session: SessionArg,
    speed: SpeedOpt = None,
    design: Annotated[str | None, design_option(ControllerRequest, "control.design")] = None,
    flaps: FlapsOpt = None,
    coverage: CoverageOpt = None,
    gamma_factor: GammaFactorOpt = None,
    order: OrderOpt = None,
    json_out: JsonOpt = False,
    plot: PlotOpt = True,
    figure: FigureOpt = None,
    set_: SetOpt = None,
) -> None:
    """The controller designed at one speed: its magnitude map and main entries."""
    params, path = open_session_file(session, set_)
    check_figure(figure, inputs_of(params, path))
    request = ControllerRequest(
        speed=speed, design=design, **design_choices(flaps, coverage, gamma_factor, order)
    )
    data = run("controller", params, request).to_dict()
    title = f"{params.name}: controller at {data['speed']:g} m/s"
    panels: list[Panel] = [(plots.magnitude_map, (data,)), (plots.controller_entries, (data,))]
    if json_out:
        figures(panels, plot=False, figure=figure, title=title)
        tell(data)
        print_json(data)
        return
    designed = data["design"]
    say(
        f"{params.name}: {designed['design']} controller at {data['speed']:g} m/s, order "
        f"{designed['controller_order']}, gamma {words_gamma(designed['gamma'])}; "
        "positive feedback u = K y"
    )
    figures(panels, plot=plot, figure=figure, title=title)


@app.command()
def layout(
    session: SessionArg,
    counts: Annotated[
        str | None,
        typer.Option(
            "--flaps",
            help="Flap counts to compare, e.g. 5,11,19 (default control.layout_counts).",
            metavar="N,N,...",
        ),
    ] = None,
    speeds: Annotated[str | None, speeds_option("control.speeds")] = None,
    target_gamma: TargetGammaOpt = None,
    design: Annotated[
        str | None, design_option(LayoutRequest, "control.layout_design, fe")
    ] = None,
    gamma_factor: GammaFactorOpt = None,
    order: OrderOpt = None,
    resolution: ResolutionOpt = None,
    full_grid: Annotated[
        bool,
        typer.Option(
            "--full-grid",
            help="Design at every speed of the grid and interpolate (slower; the "
            "method before the search).",
        ),
    ] = False,
    workers: WorkersOpt = None,
    json_out: JsonOpt = False,
    plot: PlotOpt = True,
    figure: FigureOpt = None,
    set_: SetOpt = None,
) -> None:
    """Flap-layout study: up to which wind speed each flap count keeps gamma below a target.

    The limit is searched, not swept: the grid of --speeds brackets each
    crossing and bisection resolves it to --resolution, designing only the
    speeds the answer needs (listed in the output), in parallel processes.
    """
    params, path = open_session_file(session, set_)
    check_figure(figure, inputs_of(params, path))
    request = LayoutRequest(
        counts=counts,
        speeds=speeds,
        target_gamma=target_gamma,
        design=design,
        gamma_factor=gamma_factor,
        order=order_value(order),
        resolution=resolution,
        full_grid=full_grid or None,
        workers=workers,
    )
    data = run("layout", params, request, flags={"counts": "--flaps"}).to_dict()
    title = f"{params.name}: flap layout"
    panels: list[Panel] = [(plots.layout, (data,))]
    if json_out:
        figures(panels, plot=False, figure=figure, title=title)
        tell(data)
        print_json(data)
        return
    rows = [
        (
            str(r["count"]),
            f"{r['coverage']:.0%}",
            "none" if r["limit_speed"] is None else f"{r['limit_speed']:.2f}",
            r["limit_kind"],
            ", ".join(f"{u:g}" for u in r["evaluated"]),
            str(len(r["evaluated"]) + len(r["probes"])),
        )
        for r in data["rows"]
    ]
    out.print(
        rich_table(
            f"{params.name}: speed up to which gamma < {data['target_gamma']:g}",
            (
                "flaps",
                "coverage",
                "limit speed (m/s)",
                "how read",
                "grid speeds designed",
                "designs",
            ),
            rows,
        )
    )
    for r in data["rows"]:
        say(f"{r['count']} flaps: {r['note']}")
    figures(panels, plot=plot, figure=figure, title=title)


@app.command()
def simulate(
    session: SessionArg,
    speed: Annotated[
        float | None,
        typer.Option(
            help="Wind speed (m/s); default every speed of simulation.speeds.", metavar="M/S"
        ),
    ] = None,
    design: Annotated[
        str | None, design_option(SimulationRequest, "simulation.design, fe")
    ] = None,
    flaps: FlapsOpt = None,
    coverage: CoverageOpt = None,
    order: OrderOpt = None,
    duration: Annotated[
        float | None, typer.Option(help="Simulated time (s).", metavar="SECONDS")
    ] = None,
    turbulence: Annotated[
        bool | None,
        typer.Option(
            "--turbulence/--no-turbulence",
            help="Under the turbulent wind of the wind block instead of from the initial twist "
            "(default simulation.turbulence).",
        ),
    ] = None,
    seed: Annotated[
        int | None,
        typer.Option(
            help="Seed of the turbulent wind field: same seed, same wind "
            "(default simulation.seed).",
            metavar="N",
        ),
    ] = None,
    storm: Annotated[
        str | None,
        typer.Option(
            "--storm",
            help="U0:U1:T: a storm whose mean wind ramps from U0 to U1 (m/s) over T s "
            "(then holds), with the scheduled controller (as `flaptui storm`).",
            metavar="U0:U1:T",
        ),
    ] = None,
    scheduled: Annotated[
        bool | None,
        typer.Option(
            "--scheduled/--fixed",
            help="With --storm: the scheduled controller, or one designed at the storm's "
            "highest mean wind (default storm.scheduled).",
        ),
    ] = None,
    controller: ControllerOpt = None,
    feedback: FeedbackOpt = None,
    json_out: JsonOpt = False,
    csv: Annotated[
        str | None,
        typer.Option("--out", help="Write the histories to FILE.csv (one speed).", metavar="FILE"),
    ] = None,
    plot: PlotOpt = True,
    figure: FigureOpt = None,
    set_: SetOpt = None,
) -> None:
    """Open- and closed-loop response from an initial twist (2 deg at mid-span), or under
    turbulent wind with --turbulence; with --storm U0:U1:T a storm's ramp of the mean
    wind with the scheduled controller (`flaptui storm --help`).

    With --speed the JSON is that run's; without, ``{"speeds", "runs"}`` over
    simulation.speeds.
    """
    if storm is not None or scheduled is not None:
        from flaptui.cli_operation import storm_command

        if storm is None:
            raise fail("--scheduled/--fixed: give --storm U0:U1:T (or use flaptui storm)", 2)
        for given, name in (
            (speed, "--speed"),
            (design, "--design"),
            (order, "--order"),
            (csv, "--out"),
            (controller, "--controller"),
            (feedback, "--feedback"),
        ):
            if given is not None:
                raise fail(f"{name}: not for a storm (--storm simulates the scheduled design)", 2)
        storm_command(
            session,
            storm=storm,
            duration=duration,
            scheduled=scheduled,
            turbulence=turbulence,
            seed=seed,
            flaps=flaps,
            coverage=coverage,
            gamma_factor=None,
            json_out=json_out,
            plot=plot,
            figure=figure,
            set_=set_,
        )
        return
    keys = {"simulation.turbulence": turbulence, "simulation.seed": seed}
    params, path = open_session_file(session, [*(set_ or ()), *key_overrides(keys)])
    inputs = with_controller(inputs_of(params, path), controller)
    refuse_input(csv, inputs, "--out")
    check_figure(figure, inputs)
    request = SimulationRequest(
        speeds=None if speed is None else [speed],
        design=design,
        duration=duration,
        **design_choices(flaps, coverage, None, order),
        **evaluated(SimulationRequest, controller, feedback),
    )
    if csv and speed is None and len(params.simulation.speeds) != 1:
        raise fail("--out: give one --speed (the file holds one run)", 2)
    result = run("simulation", params, request, flags={"speeds": "--speed"}).to_dict()
    runs = result["runs"]
    if csv:
        guarded(lambda: write_histories_csv(runs[0], csv))
        say(f"wrote {csv}", console=err)
    title = f"{params.name}: response at " + ", ".join(f"{r['speed']:g}" for r in runs) + " m/s"
    panels: list[Panel] = []
    for data in runs:
        panels += [
            (plots.time_histories, (data, "pitch_mid_deg")),
            (plots.time_histories, (data, "heave_mid")),
            (plots.flap_histories, (data,)),
        ]
    if json_out:
        figures(panels, plot=False, figure=figure, title=title)
        tell(result)
        print_json(runs[0] if speed is not None else result)
        return
    for data in runs:
        for warning in data["warnings"]:
            warn(warning)
        say(
            f"{params.name}: {data['design']} controller of order {data['controller_order']} "
            f"at {data['speed']:g} m/s (gamma {words_gamma(data['gamma'])}); largest flap "
            f"angle {data['flap_max_deg_overall']:.2f} deg"
        )
        for key, value in (data.get("rates") or {}).items():
            say(f"  {key}: {value}")
        say_actuator(data)
        say_turbulence(data.get("turbulence"))
    figures(panels, plot=plot, figure=figure, title=title)


def say_actuator(data: dict[str, Any]) -> None:
    """The drives of a run: servo, how often the limits acted, delay, noise, the march."""
    actuator = data.get("actuator")
    if not actuator:
        return
    servo = actuator["servo"] + (
        f" {actuator['bandwidth_hz']:g} Hz" if actuator.get("bandwidth_hz") else ""
    )
    fraction = data.get("saturated_fraction") or 0.0
    first = data.get("saturated_first_s")
    reached = (
        f"reached {100 * fraction:.1f} % of the time (first at {first:.2f} s)"
        if fraction and first is not None
        else "never reached"
    )
    parts = [
        f"  actuator: {servo} drives; flap limit +-{actuator['max_angle_deg']:g} deg {reached}"
    ]
    rate = f"largest flap rate {data.get('max_rate_deg_s') or 0.0:.3g} deg/s"
    if actuator.get("max_rate_deg_s"):
        held = 100 * (data.get("rate_limited_fraction") or 0.0)
        rate += f" (limit {actuator['max_rate_deg_s']:g} deg/s, held back {held:.1f} %)"
    parts.append(rate)
    if actuator.get("delay_s"):
        parts.append(f"delay {actuator['delay_s']:g} s (exact)")
    if actuator.get("sensor_noise_rad"):
        parts.append(f"sensor noise {actuator['sensor_noise_rad']:g} rad RMS")
    parts.append(f"{actuator['march']} march, step {actuator['internal_step_s']:g} s")
    say("; ".join(parts))


def say_turbulence(turbulence: dict[str, Any] | None) -> None:
    """The RMS of a turbulent run, one line per loop (nothing for an initial-twist run)."""
    if not turbulence:
        return
    say(
        f"  turbulent wind: seed {turbulence['seed']}, up to {turbulence['f_max_hz']:g} Hz, "
        f"RMS w at mid-span {turbulence['rms_wind_w_mid']:.3g} m/s"
    )
    for loop in ("open_loop", "closed_loop"):
        rms = turbulence["rms"].get(loop)
        name = loop.replace("_", " ")
        if rms is None:
            say(f"  {name}: unstable, no RMS")
            continue
        line = (
            f"  {name} RMS after {rms['window_start_s']:.0f} s: "
            f"heave {rms['rms_heave_mid']:.3g} m, "
            f"pitch {math.degrees(rms['rms_pitch_mid']):.3g} deg at mid-span"
        )
        if "rms_flap_deg_max" in rms:
            line += (
                f"; flaps up to {rms['rms_flap_deg_max']:.3g} deg, "
                f"{rms['rms_flap_rate_deg_s_max']:.3g} deg/s"
            )
        say(line)


@app.command()
def buffeting(
    session: SessionArg,
    model: Annotated[
        str | None,
        choice_option(BuffetingRequest, "model", "The bridge model (default buffeting.model)."),
    ] = None,
    speeds: Annotated[str | None, speeds_option("buffeting.speeds")] = None,
    closed_loop: Annotated[
        bool | None,
        typer.Option(
            "--closed-loop/--no-closed-loop",
            help="Also the deck with the robust controller at each speed "
            "(default buffeting.closed_loop).",
        ),
    ] = None,
    design: Annotated[
        str | None,
        design_option(BuffetingRequest, "buffeting.design; the section model uses its own"),
    ] = None,
    flaps: FlapsOpt = None,
    coverage: CoverageOpt = None,
    gamma_factor: GammaFactorOpt = None,
    order: OrderOpt = None,
    controller: ControllerOpt = None,
    feedback: FeedbackOpt = None,
    json_out: JsonOpt = False,
    plot: PlotOpt = True,
    figure: FigureOpt = None,
    csv: CsvOutOpt = None,
    set_: SetOpt = None,
) -> None:
    """RMS and peak response of the deck to turbulence (the wind block), open and closed loop.

    Heave in m (positive down), pitch in deg in the table and rad in the
    JSON (nose-up), at mid-main-span for the fe model; peaks by Davenport's
    peak factor.  null in the JSON (and "—" in the table) marks a value that
    does not exist: the open loop at and above its flutter or divergence
    speed, the closed loop where no stabilising controller was found;
    closed_loop is null without --closed-loop, along_span for the section.
    --out FILE.csv writes one row per speed (RMS and peaks; heave m, pitch
    rad, flaps deg).
    """
    params, path = open_session_file(session, set_)
    inputs = with_controller(inputs_of(params, path), controller)
    refuse_input(csv, inputs, "--out")
    check_figure(figure, inputs)
    request = BuffetingRequest(
        model=model,
        speeds=speeds,
        closed_loop=closed_loop,
        design=design,
        **design_choices(flaps, coverage, gamma_factor, order),
        **evaluated(BuffetingRequest, controller, feedback),
    )
    result = run("buffeting", params, request)
    if csv:
        guarded(lambda: write_rows_csv(result.summary_rows(), csv))
        say(f"wrote {csv}", console=err)
    data = result.to_dict()
    title = f"{params.name}: buffeting"
    panels = buffeting_panels(data)
    if json_out:
        figures(panels, plot=False, figure=figure, title=title)
        tell(data)
        print_json(data)
        return
    show_buffeting(params, data)
    figures(panels, plot=plot, figure=figure, title=title)


def buffeting_panels(data: dict[str, Any]) -> list[Panel]:
    """As the app's buffeting tab: RMS pitch and heave against speed, the flap demand of
    the closed loop, and the spectra and RMS along the span at the highest open-loop speed."""
    panels: list[Panel] = [
        (buffeting_plots.rms_vs_speed, (data, "pitch")),
        (buffeting_plots.rms_vs_speed, (data, "heave")),
    ]
    if isinstance(data.get("closed_loop"), dict):
        panels.append((buffeting_plots.flap_demand, (data,)))
    if (data.get("spectra") or {}).get("speeds"):
        index = buffeting_plots.spectrum_speed_index(data)
        panels += [
            (buffeting_plots.response_spectra, (data, index, "pitch")),
            (buffeting_plots.response_spectra, (data, index, "heave")),
        ]
        if isinstance(data.get("along_span"), dict):
            panels.append((buffeting_plots.rms_along_span, (data, index)))
    return panels


def show_buffeting(params: Session, data: dict[str, Any]) -> None:
    """The buffeting table (one row per speed, "—" where a value does not exist), then notes."""
    from flaptui.report import buffeting_table, buffeting_words  # the report's own

    header, *rows = buffeting_table(data)
    out.print(rich_table(f"{params.name}: buffeting", header, rows))
    say(buffeting_words(data))
    for note in data["notes"]:
        say(f"note: {note}")


def write_rows_csv(rows: list[dict[str, Any]], path: str) -> None:
    """Rows of one shape as CSV, atomically; a missing value (``None``) is an empty cell."""
    from core.session import write_atomic

    header = list(rows[0]) if rows else []
    lines = [",".join(header)]
    for row in rows:
        lines.append(",".join("" if row.get(k) is None else f"{row[k]:.8g}" for k in header))
    write_atomic(path, "\n".join(lines) + "\n")


def write_histories_csv(data: dict, path: str) -> None:
    from core.session import write_atomic

    closed, opened = data["closed_loop"], data["open_loop"]
    names = ["pitch_mid", "heave_mid", "pitch_third", "heave_third"]
    flaps = list(closed.get("flaps", {}))
    header = ["time"] + [f"open_{n}" for n in names] + [f"closed_{n}" for n in names] + flaps
    lines = [",".join(header)]
    for i, t in enumerate(closed["time"]):
        row = [t] + [opened[n][i] for n in names] + [closed[n][i] for n in names]
        row += [closed["flaps"][f][i] for f in flaps]
        lines.append(",".join(f"{v:.8g}" for v in row))
    write_atomic(path, "\n".join(lines) + "\n")
