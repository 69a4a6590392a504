"""The options the `flaptui` commands share: one declaration each, one name per concept.

An output file is ``--out``, an export folder or file ``--export``, a figure
``--figure``, a flap count ``--flaps``, wind speeds ``--speeds`` (``a:b:c``
or a list ``60,65,70``).  A choice (``--model``, ``--design``, ``--aero``)
shows and completes the values its session key allows (read from the
session's own spec, so the two never disagree) but passes the text on as it
is: the request checks it by that key, and a wrong value is reported as
``--design (control.design): must be one of ...`` like every other value.

Nothing here prints or runs: the frame (`flaptui.cli`) does.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, Any

import typer

from core.jobs import Request
from core.session import key_spec

SessionArg = Annotated[
    str,
    typer.Argument(
        help="Session file, or the name of a bundled session (great-belt).", metavar="SESSION"
    ),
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
FigureOpt = Annotated[
    str | None,
    typer.Option(
        "--figure",
        help="Also write the figures drawn in the terminal to FILE.svg or FILE.png "
        "(with --no-plot and --json too).",
        metavar="FILE",
    ),
]
CsvOutOpt = Annotated[
    str | None,
    typer.Option(
        "--out", help="Write the table to FILE.csv (--csv is the old name).", metavar="FILE"
    ),
]
FlapsOpt = Annotated[
    int | None,
    typer.Option(
        "--flaps", help="Number of flapped elements (overrides flaps.count).", metavar="N"
    ),
]
CoverageOpt = Annotated[
    float | None,
    typer.Option(help="Fraction of the main span fitted with flaps.", metavar="FRACTION"),
]
GammaFactorOpt = Annotated[
    float | None,
    typer.Option(
        help="Design level gamma = factor * gamma_min (default control.gamma_factor).",
        metavar="FACTOR",
    ),
]
OrderOpt = Annotated[
    str | None,
    typer.Option(
        help="Reduce the controller to this order (balanced truncation), or none for the "
        "full controller (default control.order).",
        metavar="N|none",
    ),
]
SpeedOpt = Annotated[
    float | None,
    typer.Option(help="Wind speed (m/s; default control.plant_speed).", metavar="M/S"),
]
WorkersOpt = Annotated[
    int | None,
    typer.Option(help="Worker processes (default: one per core).", min=1, metavar="N"),
]
ResolutionOpt = Annotated[
    float | None,
    typer.Option(
        help="Resolve each limit speed to this by bisection inside the grid's bracket "
        "(m/s; default 0.1).",
        metavar="M/S",
    ),
]
TargetGammaOpt = Annotated[
    float | None,
    typer.Option(help="Robustness target (default control.target_gamma).", metavar="GAMMA"),
]
ControllerOpt = Annotated[
    str | None,
    typer.Option(
        "--controller",
        help="Evaluate this controller instead of designing one: .mat or .npz with A, B, C, D "
        "and signal names (as robust --export writes).",
        metavar="FILE",
    ),
]
FeedbackOpt = Annotated[
    str | None,
    typer.Option(
        "--feedback",
        help="The sign of --controller's loop, when its file does not state it "
        "(ours: positive, u = K y).",
        metavar="positive|negative",
        autocompletion=lambda incomplete: completions(("positive", "negative"), incomplete),
    ),
]


def completions(choices: tuple[str, ...], incomplete: str) -> list[str]:
    """The choices that start with what was typed (the shell completes to them)."""
    return [c for c in choices if c.startswith(incomplete)]


def choices_of(request: type[Request], field: str) -> tuple[str, ...]:
    """The values a request field allows: its session key's choices, or its own spec's."""
    meta = request.fields()[field]
    spec = key_spec(meta["key"]) if meta["key"] else meta["spec"]
    if not spec.choices:
        raise TypeError(f"{request.__name__}.{field} is not a choice")
    return tuple(spec.choices)


def choice_option(request: type[Request], field: str, help: str, *names: str) -> Any:
    """An option for a choice field: its values as metavar and shell completions.

    The value is passed on as text, unchecked: the request checks it by its
    session key (so the message names the flag and the key).
    """
    choices = choices_of(request, field)
    complete: Callable[[str], list[str]] = lambda incomplete: completions(choices, incomplete)  # noqa: E731
    return typer.Option(*names, help=help, metavar="|".join(choices), autocompletion=complete)


def speeds_option(default: str) -> Any:
    """``--speeds`` of a command whose default is `default` (a session key, or words)."""
    return typer.Option(
        "--speeds",
        help="Wind speeds (m/s): a:b:c for start:stop:step with the stop included, or a list "
        f"60,65,70 (default {default}).",
        metavar="A:B:C|LIST",
    )


#: The old spellings of renamed options, per command: still read, with a warning.
RENAMED: dict[str, dict[str, str]] = {
    "report": {"--output": "--out"},
    "stability": {"--csv": "--out"},
    "simulate": {"--csv": "--out"},
    "buffeting": {"--csv": "--out"},
    "plant": {"--input": "--input-signal", "--output": "--output-signal"},
    "layout": {"--counts": "--flaps"},
}


def renamed_args(args: list[str], renamed: dict[str, str]) -> tuple[list[str], list[str]]:
    """`args` with each old spelling replaced by its new one, and the old ones met.

    ``--old VALUE`` and ``--old=VALUE`` are both read; nothing after ``--``
    (the end of the options) is touched.
    """
    out: list[str] = []
    met: list[str] = []
    for i, arg in enumerate(args):
        if arg == "--":
            out.extend(args[i:])
            break
        name, equals, value = arg.partition("=")
        if name in renamed:
            met.append(name)
            arg = renamed[name] + equals + value
        out.append(arg)
    return out, met


def deprecation(old: str, new: str) -> str:
    """The one warning of an old spelling."""
    return f"warning: {old} is deprecated; use {new}"
