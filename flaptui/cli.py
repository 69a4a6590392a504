"""The `flaptui` command line: thin typer wrappers over the job layer (`core.jobs`).

This module is the frame: the typer app, its guard, the printing, progress
and figures every command shares, the global options (``--version``,
``--quiet``, ``--debug``, shell completion) and the tui and schema commands.
The shared option declarations are `flaptui.cli_options`; the commands live
in `flaptui.cli_analyses` (modes, stability, plant, report, diff),
`flaptui.cli_control` (robust, controller, layout, simulate, buffeting),
`flaptui.cli_assessment` (margins, faults), `flaptui.cli_operation`
(schedule, storm, envelope) and `flaptui.cli_study` (study, import-modes),
which register themselves on the app when this module imports them.
docs/cli.md states the conventions.

Each command loads the session (path or bundled name, with ``--set``
overrides), builds the job's request from its options, runs it with
`core.jobs.run_job` (the same call the app makes), and prints a rich table
and plotext figures, or only JSON with ``--json`` (its notes and warnings
then on stderr); ``--figure FILE.svg|.png`` writes the same figures.

Every command runs inside one guard (`top_guard`): invalid input exits with
code 2 and a message naming the flag and the session key it sets; a
numerical failure exits with code 1 and says what failed; anything
unexpected exits with code 1 and one line naming the exception (``--debug``
shows the traceback instead); a cancelled run exits with code 130.  An
output path (report, CSV, export, figure, study results) that is the session
file or another input is refused before any work runs
(`core.session.check_output`).  Everything printed that comes from a user or
a session is printed without rich markup or emoji and with control
characters escaped (`flaptui.text`).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import re
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Annotated, Any, TypeVar

import click
import typer
from rich.console import Console
from rich.table import Table
from rich.text import Text
from typer.core import TyperCommand

from core.errors import Cancelled, InputError, NumericalError, Problem, WriteFailed
from core.jobs import JOBS, Request, run_job
from core.session import Session, check_output, json_schema, load_session, load_warnings
from core.version import __version__
from flaptui import plots
from flaptui.cli_options import RENAMED, SetOpt, deprecation, renamed_args
from flaptui.figures import Panel, check_figure_path
from flaptui.text import one_line, printable

T = TypeVar("T")

#: Set by the global options of every invocation (`default`).
STATE = {"debug": False, "quiet": False}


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


class RenamingCommand(TyperCommand):
    """A command that still reads the old spellings of its renamed options (`RENAMED`),
    saying on stderr that each is deprecated."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        renamed = RENAMED.get(self.name or "", {})
        if renamed:
            args, met = renamed_args(args, renamed)
            for old in dict.fromkeys(met):
                say(deprecation(old, renamed[old]), console=err)
        return super().parse_args(ctx, args)


class GuardedTyper(typer.Typer):
    """A Typer app whose every command and callback runs inside `top_guard`."""

    def command(self, *args: Any, **kwargs: Any) -> Callable[[Callable[..., T]], Callable[..., T]]:
        kwargs.setdefault("cls", RenamingCommand)
        register = super().command(*args, **kwargs)
        return lambda work: register(top_guard(work))

    def callback(
        self, *args: Any, **kwargs: Any
    ) -> Callable[[Callable[..., T]], Callable[..., T]]:
        register = super().callback(*args, **kwargs)
        return lambda work: register(top_guard(work))


app = GuardedTyper(
    add_completion=True,  # --install-completion, --show-completion [bash|zsh|fish|...]
    help="Aeroelastic stability and active flap control of long-span suspension bridges.",
    pretty_exceptions_enable=False,
    # Help is plain text: rich would read "a:b:c" as an emoji code and "[...]" as markup.
    rich_markup_mode=None,
)
# No markup, no emoji: "[/x]" or ":smile:" in a name or a path is printed as it is.
out = Console(markup=False, emoji=False)
err = Console(stderr=True, markup=False, emoji=False)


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


def tell(data: Any) -> None:
    """The notes and warnings of a result on stderr (with ``--json``: they stay in it too).

    They are found under the keys ``notes`` and ``warnings`` of the result
    and of the blocks and runs inside it (``aero.warnings``, ``runs[i].warnings``).
    """
    for kind, text in dict.fromkeys(messages(data)):
        if kind == "warnings":
            warn(text)
        else:
            say(f"note: {text}", console=err)


def messages(data: Any, depth: int = 0) -> list[tuple[str, str]]:
    """``(notes|warnings, text)`` of a result dict, three levels deep, in order."""
    found: list[tuple[str, str]] = []
    items = data.items() if isinstance(data, dict) else enumerate(data)
    for key, value in items:
        if key in ("notes", "warnings") and isinstance(value, list):
            found += [(key, text) for text in value if isinstance(text, str)]
        elif depth < 3 and (
            isinstance(value, dict)
            or (isinstance(value, list) and value and isinstance(value[0], dict))
        ):
            found += messages(value, depth + 1)
    return found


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


def open_session(ref: str, overrides: Sequence[str] | None) -> Session:
    return open_session_file(ref, overrides)[0]


def open_session_file(ref: str, overrides: Sequence[str] | None) -> tuple[Session, Path]:
    """The session and its file; the stored results dropped on load are warned about."""
    session, path = guarded(lambda: load_session(ref, overrides or ()))
    for warning in load_warnings(session):
        warn(warning)
    return session, path


def refuse_input(output: str | None, inputs: dict[Path, str], flag_name: str) -> None:
    """Exit 2 when `output` is one of the `inputs` (the session file, a table it reads)."""
    if output is not None:
        guarded(lambda: check_output(output, inputs, flag_name))


def check_figure(figure: str | None, inputs: dict[Path, str]) -> None:
    """Before any work: ``--figure`` is an .svg or .png file and none of the `inputs`."""
    if figure is None:
        return
    refuse_input(figure, inputs, "--figure")  # first: an input is the worse mistake
    figure_guard(lambda: check_figure_path(figure))


def figures(panels: Sequence[Panel], *, plot: bool, figure: str | None, title: str) -> None:
    """The command's figures: drawn in the terminal (`plot`) and written to `figure`.

    One list of panels serves both, so the file holds what the terminal shows.
    """
    if plot:
        for draw, args in panels:
            show_figure(draw, *args)
    if figure is not None:
        save_panels(figure, panels, title)


def save_panels(figure: str, panels: Sequence[Panel], title: str) -> None:
    """Write `panels` to `figure` (SVG or PNG by its suffix) and say so on stderr."""
    from flaptui.figures import save_figure  # matplotlib is imported only when drawing

    written = figure_guard(lambda: save_figure(figure, panels, title=title))
    say(f"wrote {written}", console=err)


def figure_guard(work: Callable[[], T]) -> T:
    """`guarded` for the figure writer, whose problems name ``figure``: ``--figure`` here."""
    try:
        return work()
    except InputError as exc:
        raise fail("\n".join(f"--figure: {p.message}" for p in exc.problems), 2) from None
    except WriteFailed as exc:
        raise fail(failure_text(exc), 1) from None


def show_figure(draw: Callable[..., None], *args: Any) -> None:
    """Print a plotext figure straight to stdout (rich would mangle its escapes)."""
    width = max(60, min(shutil.get_terminal_size((100, 24)).columns, 140))
    color = sys.stdout.isatty() and "NO_COLOR" not in os.environ
    sys.stdout.write(plots.render(draw, *args, width=width, color=color) + "\n")


def print_json(data: Any) -> None:
    sys.stdout.write(json.dumps(data, indent=2, allow_nan=False) + "\n")


def run(
    name: str,
    params: Any,
    request: Request,
    *,
    bar: bool = True,
    flags: dict[str, str] | None = None,
    **options: Any,
) -> Any:
    """Run a job of the registry with progress on stderr; errors become exit codes.

    ``flags`` names the options of this command that differ from the field
    names (``simulate --speed`` sets the field ``speeds``); ``options`` go to
    `run_job` (``cancel``).
    """
    if not bar:
        return guarded(lambda: run_job(name, params, request, **options), request, flags)
    job = JOBS.get(name)
    return guarded(
        lambda: with_progress(
            lambda p: run_job(name, params, request, progress=p, **options),
            job.command if job else name,
        ),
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


class StageLog:
    """Progress for a log or a pipe: one line per stage of the job, then the time it took.

    A stage is the engine's message with its numbers left out ("U = 45 m/s"
    and "U = 50 m/s" are one stage): a line is printed the first time a stage
    is met, and again when `HEARTBEAT` seconds have passed without a line
    (the text then is new), so a log shows where a long run is without a
    line per tick.
    """

    HEARTBEAT = 10.0  # s

    def __init__(self, command: str) -> None:
        self.command = command
        self.start = self.printed = time.monotonic()
        self.stages: set[str] = set()
        self.text: str | None = None
        self.lines = 0

    def __call__(self, done: int, total: int, message: str) -> None:
        text = one_line(message)
        if not text or text == self.text:
            return
        stage = re.sub(r"\d+(\.\d+)?", "#", text)
        now = time.monotonic()
        if stage not in self.stages or now - self.printed >= self.HEARTBEAT:
            say(f"{self.command}: {text}", console=err)
            self.printed, self.lines = now, self.lines + 1
        self.stages.add(stage)
        self.text = text

    def close(self) -> None:
        if self.lines:
            say(f"{self.command}: done in {time.monotonic() - self.start:.1f} s", console=err)


def with_progress(work: Callable[[Callable[[int, int, str], None]], T], command: str) -> T:
    """Run `work(progress)` with progress on stderr, unless ``--quiet``.

    A terminal gets a transient rich bar; a log or a pipe gets a line per
    stage (`StageLog`, each line led by `command`): a bar there would leave
    an empty line behind, and an error must stay one line.
    """
    if STATE["quiet"]:
        return work(lambda done, total, message: None)
    if not err.is_terminal:
        log = StageLog(command)
        result = work(log)
        log.close()
        return result
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    # The description is the engine's message: shown as text, never read as markup.
    columns = (TextColumn("{task.description}", markup=False), BarColumn(), TimeElapsedColumn())
    with Progress(*columns, console=err, transient=True) as bar:
        task = bar.add_task("sweep", total=None)

        def progress(done: int, total: int, message: str) -> None:
            bar.update(task, completed=done, total=total, description=printable(message))

        return work(progress)


def order_value(order: str | None) -> str | None:
    """``--order``: a number or ``none``; the old ``0`` still means none, with a warning."""
    if order is not None and order.strip() == "0":
        say(
            "warning: --order 0 is deprecated; use --order none for the full controller",
            console=err,
        )
        return "none"
    return order


def design_choices(
    flaps: int | None, coverage: float | None, gamma_factor: float | None, order: str | None
) -> dict[str, Any]:
    """The request fields every control command shares (`core.jobs.DesignChoices`)."""
    return {
        "flaps": flaps,
        "coverage": coverage,
        "gamma_factor": gamma_factor,
        "order": order_value(order),
    }


def evaluated(request: type[Request], controller: str | None, feedback: str | None) -> dict:
    """The request fields of ``--controller FILE`` and ``--feedback`` (a controller
    designed elsewhere, evaluated instead of designed), where the request has them."""
    given = {"controller": controller, "feedback": feedback}
    fields = request.fields()
    for name, value in given.items():
        if value is not None and name not in fields:
            raise fail(
                f"{flag(name)}: not available yet (the {request.__name__} has no {name})", 2
            )
    return {name: value for name, value in given.items() if name in fields}


def with_controller(inputs: dict[Path, str], controller: str | None) -> dict[Path, str]:
    """The inputs of a command, with the ``--controller`` file: no output may replace it."""
    return inputs if controller is None else {**inputs, Path(controller): "the --controller file"}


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
from flaptui import cli_study  # noqa: E402, F401


def show_version(value: bool) -> None:
    if value:
        sys.stdout.write(f"flaptui {__version__}\n")
        raise typer.Exit()


def need_terminal() -> None:
    """Exit 2 at once when the app could not be used: stdin or stdout is not a terminal
    (piped, cron, CI), where it would wait for keys nobody types."""
    from flaptui.entry import NO_TERMINAL, has_terminal

    if not has_terminal():
        raise fail(NO_TERMINAL, 2)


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
    quiet: Annotated[
        bool,
        typer.Option("--quiet", "-q", help="No progress on stderr (warnings and errors stay)."),
    ] = False,
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=show_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """Without a command: open the app on the last session (Great Belt the first time)."""
    STATE["debug"], STATE["quiet"] = debug, quiet
    if ctx.invoked_subcommand is None:
        need_terminal()
        run_app(None)


@app.command()
def tui(
    session: Annotated[
        str | None,
        typer.Argument(
            help="Session file or bundled name (default: the last one).", metavar="SESSION"
        ),
    ] = None,
    set_: SetOpt = None,
) -> None:
    """Open the interactive design assistant."""
    need_terminal()
    path = None
    if session is not None:
        # Loaded once here so a wrong path or --set exits 2 before the app starts.
        path = open_session_file(session, set_)[1]
    run_app(path, set_)


def run_app(path: Any, overrides: Sequence[str] | None = None) -> None:
    """Run the app on `path` (None: the last session) with the ``--set`` `overrides`."""
    from flaptui.app import FlaptuiApp

    FlaptuiApp(path, overrides=tuple(overrides or ())).run()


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


def main() -> None:
    app()


if __name__ == "__main__":
    main()
