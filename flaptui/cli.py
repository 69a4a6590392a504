"""The `flaptui` command line: thin typer wrappers over the job layer (`core.jobs`).

This module is the frame: the typer app, its guard, the options and the
printing every command shares, and the study, tui and schema commands.  The
other commands live in `flaptui.cli_analyses` (modes, stability, plant,
report, diff), `flaptui.cli_control` (robust, controller, layout, simulate,
buffeting), `flaptui.cli_assessment` (margins, faults) and `flaptui.cli_operation`
(schedule, storm, envelope), which register
themselves on the app when this module imports them.

Each command loads the session (path or bundled name, with ``--set``
overrides), builds the job's request from its options, runs it with
`core.jobs.run_job` (the same call the app makes), and prints a rich table
and plotext figures, or only JSON with ``--json``.

Every command runs inside one guard (`top_guard`): invalid input exits with
code 2 and a message naming the flag and the session key it sets; a
numerical failure exits with code 1 and says what failed; anything
unexpected exits with code 1 and one line naming the exception (``--debug``
shows the traceback instead); a cancelled run exits with code 130.  An
output path (report, CSV, export, study results) that is the session file
or another input is refused before any work runs (`core.session.check_output`).
Everything printed that comes from a user or a session is printed without
rich markup or emoji and with control characters escaped (`flaptui.text`).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import re
import shutil
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import click
import typer
from rich.console import Console
from rich.table import Table
from rich.text import Text

from core.errors import Cancelled, InputError, NumericalError, Problem, WriteFailed
from core.jobs import (
    Request,
    StudyRequest,
    run_job,
)
from core.session import (
    Session,
    check_output,
    clean_results,
    inputs_of,
    json_schema,
    load_session,
    load_warnings,
)
from flaptui import plots
from flaptui.text import one_line, printable

T = TypeVar("T")

#: Set by the ``--debug`` option of every invocation (`default`).
STATE = {"debug": False}


def top_guard(work: Callable[..., T]) -> Callable[..., T]:
    """A command (or the callback) that ends every failure with a message and an exit code.

    `InputError` exits 2 with its problems; `NumericalError` 1; `Cancelled`
    or ctrl-c 130; any other exception 1 with one line naming it and a hint
    to ``--debug``, which re-raises it for the traceback.  Click's own exits
    and usage errors pass through.
    """

    @functools.wraps(work)
    def guarded_command(*args: Any, **kwargs: Any) -> T:
        try:
            return work(*args, **kwargs)
        except (typer.Exit, click.exceptions.Exit, click.ClickException, click.Abort):
            raise
        except InputError as exc:
            raise fail("\n".join(str(p) for p in exc.problems), 2) from None
        except (NumericalError, WriteFailed) as exc:
            raise fail(failure_text(exc), 1) from None
        except (Cancelled, KeyboardInterrupt):
            raise fail("cancelled", 130) from None
        except OSError as exc:
            if STATE["debug"]:
                raise
            where = f"{exc.filename}: " if exc.filename else ""
            raise fail(one_line(f"{where}{exc.strerror or exc}"), 1) from None
        except Exception as exc:
            if STATE["debug"]:
                raise
            message = one_line(exc)
            raise fail(
                f"{type(exc).__name__}{': ' + message if message else ''} "
                "(run with --debug for the traceback)",
                1,
            ) from None

    guarded_command.guarded = True  # type: ignore[attr-defined]
    return guarded_command


class GuardedTyper(typer.Typer):
    """A Typer app whose every command and callback runs inside `top_guard`."""

    def command(self, *args: Any, **kwargs: Any) -> Callable[[Callable[..., T]], Callable[..., T]]:
        register = super().command(*args, **kwargs)
        return lambda work: register(top_guard(work))

    def callback(
        self, *args: Any, **kwargs: Any
    ) -> Callable[[Callable[..., T]], Callable[..., T]]:
        register = super().callback(*args, **kwargs)
        return lambda work: register(top_guard(work))


app = GuardedTyper(
    add_completion=False,
    help="Aeroelastic stability and active flap control of long-span suspension bridges.",
    pretty_exceptions_enable=False,
    # Help is plain text: rich would read "a:b:c" as an emoji code and "[...]" as markup.
    rich_markup_mode=None,
)
# No markup, no emoji: "[/x]" or ":smile:" in a name or a path is printed as it is.
out = Console(markup=False, emoji=False)
err = Console(stderr=True, markup=False, emoji=False)

SessionArg = Annotated[
    str, typer.Argument(help="Session file, or the name of a bundled session (great-belt).")
]
SetOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        help="Override a session value, e.g. --set bridge.cables.area=0.5 (repeatable).",
        metavar="KEY=VALUE",
    ),
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print only JSON on stdout.")]
PlotOpt = Annotated[bool, typer.Option("--plot/--no-plot", help="Draw terminal plots.")]


def fail(message: str, code: int) -> typer.Exit:
    """Print ``error: message`` (each line escaped) and return the exit to raise."""
    text = "\n".join(printable(line) for line in message.splitlines() or [""])
    err.print(Text.assemble(("error:", "bold red"), " ", text), highlight=False, soft_wrap=True)
    return typer.Exit(code)


def warn(message: str) -> None:
    """Print ``warning: message`` on stderr, escaped."""
    err.print(
        Text.assemble(("warning:", "yellow"), " ", one_line(message)),
        highlight=False,
        soft_wrap=True,
    )


def say(message: str, *, console: Console | None = None, style: str = "") -> None:
    """Print one line of text (escaped, no markup) on stdout or `console`."""
    (console or out).print(Text(printable(message), style=style), highlight=False, soft_wrap=True)


#: Request fields whose flag is not ``--field-name``.
FLAG_NAMES = {
    "theory": "--aero",
    "out_path": "--out",
    "export_dir": "--export",
    "varies": "--vary",
}


def flag(field: str, flags: dict[str, str] | None = None) -> str:
    """The option of a request field: this command's own name for it, else the usual one."""
    if flags and field in flags:
        return flags[field]
    return FLAG_NAMES.get(field, "--" + field.replace("_", "-"))


def switches(message: str, request: Request) -> str:
    """The on/off options a message names (``resume``, ``overwrite``) as their flags."""
    for name, meta in type(request).fields().items():
        spec = meta["spec"]
        if spec is not None and spec.kind == "bool":
            message = re.sub(rf"(?<![\w-]){name}\b", flag(name), message)
    return message


def flag_problem(
    problem: Problem, request: Request | None, flags: dict[str, str] | None = None
) -> str:
    """A problem in the words of this command: the flag, then the session key it set.

    Only the command's given options are named; a problem with a key the
    user set otherwise (``--set``, the session file) is shown with its key.
    """
    if request is not None:
        given = request.given()
        names = {f.name for f in dataclasses.fields(request)}
        if problem.path in names:
            return f"{flag(problem.path, flags)}: {switches(problem.message, request)}"
        field = type(request).field_of_key(problem.path)
        if field in given:
            return f"{flag(field, flags)} ({problem.path}): {problem.message}"
    return str(problem)


def guarded(
    work: Callable[[], T], request: Request | None = None, flags: dict[str, str] | None = None
) -> T:
    """Run `work`, turning engine errors into messages and exit codes.

    Problems with a session key or a request field set by one of the
    command's flags are reported under that flag.
    """
    try:
        return work()
    except InputError as exc:
        raise fail("\n".join(flag_problem(p, request, flags) for p in exc.problems), 2) from None
    except (NumericalError, WriteFailed) as exc:
        raise fail(failure_text(exc), 1) from None
    except Cancelled:
        raise fail("cancelled", 130) from None


def failure_text(exc: NumericalError | WriteFailed) -> str:
    """One line for a computation without an answer, or a file that was not written."""
    if isinstance(exc, WriteFailed):
        return one_line(exc)  # names the path and the cause; the old file is intact
    return f"numerical failure: {one_line(exc)}"


def open_session(ref: str, overrides: list[str] | None) -> Session:
    return open_session_file(ref, overrides)[0]


def open_session_file(ref: str, overrides: list[str] | None) -> tuple[Session, Path]:
    """The session and its file; the stored results dropped on load are warned about."""
    session, path = guarded(lambda: load_session(ref, overrides or ()))
    for warning in load_warnings(session):
        warn(warning)
    return session, path


def refuse_input(output: str | None, inputs: dict[Path, str], flag_name: str) -> None:
    """Exit 2 when `output` is one of the `inputs` (the session file, a table it reads)."""
    if output is not None:
        guarded(lambda: check_output(output, inputs, flag_name))


def show_figure(draw: Callable[..., None], *args: Any) -> None:
    """Print a plotext figure straight to stdout (rich would mangle its escapes)."""
    width = max(60, min(shutil.get_terminal_size((100, 24)).columns, 140))
    color = sys.stdout.isatty() and "NO_COLOR" not in os.environ
    sys.stdout.write(plots.render(draw, *args, width=width, color=color) + "\n")


def print_json(data: Any) -> None:
    sys.stdout.write(json.dumps(data, indent=2, allow_nan=False) + "\n")


def run(
    name: str,
    params: Session,
    request: Request,
    *,
    bar: bool = True,
    flags: dict[str, str] | None = None,
) -> Any:
    """Run a job of the registry with a progress bar; errors become exit codes.

    ``flags`` names the options of this command that differ from the field
    names (``simulate --speed`` sets the field ``speeds``).
    """
    if not bar:
        return guarded(lambda: run_job(name, params, request), request, flags)
    return guarded(
        lambda: with_progress(lambda p: run_job(name, params, request, progress=p)),
        request,
        flags,
    )


def rich_table(title: str, columns: tuple[str, ...], rows: list[tuple[str, ...]]) -> Table:
    """A table whose title, headers and cells are escaped text (the consoles read no markup)."""
    table = Table(title=printable(title))
    for column in columns:
        table.add_column(printable(column))
    for row in rows:
        table.add_row(*(printable(cell) for cell in row))
    return table


def with_progress(work: Callable[[Callable[[int, int, str], None]], T]) -> T:
    """Run `work(progress)` with a progress bar on stderr (only when it is a terminal).

    A log or a pipe gets no bar: a transient bar leaves an empty line behind
    there, and an error must be one line.
    """
    if not err.is_terminal:
        return work(lambda done, total, message: None)
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    # The description is the engine's message: shown as text, never read as markup.
    columns = (TextColumn("{task.description}", markup=False), BarColumn(), TimeElapsedColumn())
    with Progress(*columns, console=err, transient=True) as bar:
        task = bar.add_task("sweep", total=None)

        def progress(done: int, total: int, message: str) -> None:
            bar.update(task, completed=done, total=total, description=printable(message))

        return work(progress)


DesignOpt = Annotated[
    str | None, typer.Option(help="section | diagonal | fe (default control.design).")
]
FlapsOpt = Annotated[
    int | None, typer.Option("--flaps", help="Number of flapped elements (overrides flaps.count).")
]
CoverageOpt = Annotated[
    float | None, typer.Option(help="Fraction of the main span fitted with flaps.")
]
GammaFactorOpt = Annotated[
    float | None,
    typer.Option(help="Design level gamma = factor * gamma_min (default control.gamma_factor)."),
]
OrderOpt = Annotated[
    str | None,
    typer.Option(
        help="Reduce the controller to this order (balanced truncation), or none for the "
        "full controller (default control.order).",
        metavar="N|none",
    ),
]


def order_value(order: str | None) -> str | None:
    """``--order``: a number or ``none``; the old ``0`` still means none, with a warning."""
    if order is not None and order.strip() == "0":
        err.print(
            "warning: --order 0 is deprecated; use --order none for the full controller",
            highlight=False,
        )
        return "none"
    return order


def words_gamma(value: float | None) -> str:
    return "inf (no stabilising controller)" if value is None else f"{value:.3f}"


def key_overrides(values: dict[str, Any]) -> list[str]:
    """``--set`` texts for the given options that stand for a session key with no request field.

    They are applied after the user's own ``--set`` (an option wins, as a
    request field does) and checked by the same session rules, naming the key.
    """
    return [f"{key}={json.dumps(value)}" for key, value in values.items() if value is not None]


# The commands live in modules of their own, one per family; importing them
# registers them on `app` in this order (the order of `flaptui --help`).
from flaptui import cli_analyses, cli_control, cli_assessment, cli_operation  # noqa: E402, F401, I001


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
    design: DesignOpt = None,
    speeds: Annotated[
        str | None, typer.Option(help="Design speeds start:stop:step (m/s).")
    ] = None,
    target_gamma: Annotated[
        float | None, typer.Option(help="Robustness target (default control.target_gamma).")
    ] = None,
    envelope: Annotated[
        bool,
        typer.Option(
            "--envelope",
            help="Each point also runs the operating envelope: its speed_limit and "
            "limited_by join the record (a minute or two per point on a long bridge).",
        ),
    ] = False,
    workers: Annotated[
        int | None, typer.Option(help="Local worker processes (default: one per core).", min=1)
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(help="Dask scheduler address tcp://host:port (or DASK_SCHEDULER_ADDRESS)."),
    ] = None,
    out_file: Annotated[
        str | None, typer.Option("--out", help="Results file (default: SESSION.study.jsonl).")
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
    refuse_input(target, inputs_of(base, path), "--out")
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
        result = guarded(
            lambda: with_progress(
                lambda p: run_job("study", base, request, progress=p, cancel=cancel)
            ),
            request,
        )
    finally:
        signal.signal(signal.SIGINT, previous)
    data_out = result.to_dict()
    for note in data_out.get("notes") or []:
        say(f"note: {note}", console=err)
    if json_out:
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
    if plot:
        show_figure(plots.study_targets, data_out)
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


@app.callback(invoke_without_command=True)
def default(
    ctx: typer.Context,
    debug: Annotated[
        bool,
        typer.Option(
            "--debug",
            envvar="FLAPTUI_DEBUG",
            help="Show the traceback of an unexpected error (for a bug report).",
        ),
    ] = False,
) -> None:
    """Without a command: open the app on the last session (Great Belt the first time)."""
    STATE["debug"] = debug
    if ctx.invoked_subcommand is None:
        run_app(None)


@app.command()
def tui(
    session: Annotated[
        str | None, typer.Argument(help="Session file or bundled name (default: the last one).")
    ] = None,
) -> None:
    """Open the interactive design assistant."""
    path = None
    if session is not None:
        from core.session import resolve_session_path

        path = guarded(lambda: resolve_session_path(session))
    run_app(path)


def run_app(path: Any) -> None:
    from flaptui.app import FlaptuiApp

    FlaptuiApp(path).run()


@app.command()
def schema(
    modal: Annotated[
        bool,
        typer.Option("--modal", help="The schema of a modal-model file (docs/modal-format.md)."),
    ] = False,
) -> None:
    """Print the JSON Schema of a session file (or, with --modal, of a modal-model file)."""
    if modal:
        from core.jobs import modal_file_schema

        print_json(modal_file_schema())
        return
    print_json(json_schema())


@app.command("import-modes")
def import_modes_command(
    modal_file: Annotated[
        str, typer.Argument(help="A flaptui-modal JSON file (docs/modal-format.md).")
    ],
    session: Annotated[str, typer.Option("--session", help="The session file to create.")],
    name: Annotated[
        str | None, typer.Option(help="The session's name (default: the file's).")
    ] = None,
    mass: Annotated[
        float | None,
        typer.Option(help="Deck mass per length, kg/m (section.mass), if the file gives none."),
    ] = None,
    inertia: Annotated[
        float | None,
        typer.Option(
            help="Deck mass moment of inertia per length, kg m^2/m (section.inertia), "
            "if the file gives none."
        ),
    ] = None,
    damping: Annotated[
        float | None,
        typer.Option(
            help="Damping ratio of the modes the file gives none (bridge.damping_ratio)."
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


def main() -> None:
    app()


if __name__ == "__main__":
    main()
