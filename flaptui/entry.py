"""The ``flaptui`` program's entry point: refuses the app without a terminal before any import.

``flaptui`` with no command opens the app, which would wait for keys nobody
types when it runs piped, from cron or in CI.  That case is decided here from
the arguments alone, so it exits 2 at once instead of after the second it
takes to import the engine; everything else is `flaptui.cli`.
"""

from __future__ import annotations

import os
import sys

#: What a bare ``flaptui`` (or ``flaptui tui``) says without a terminal.
NO_TERMINAL = "no terminal: use a subcommand (flaptui --help)"

#: The options of the program itself that still leave the app to run.
_APP_OPTIONS = {"--debug", "--quiet", "-q"}


def has_terminal() -> bool:
    """Whether someone can use the app: both stdin and stdout are terminals."""
    return sys.stdin.isatty() and sys.stdout.isatty()


def opens_app(args: list[str]) -> bool:
    """Whether these arguments open the app (no command, or ``tui``), as the CLI reads them."""
    words = [a for a in args if a not in _APP_OPTIONS]
    return not words or (words[0] == "tui" and "--help" not in words)


def main() -> None:
    """Run the command line; a bare ``flaptui`` without a terminal exits 2 at once."""
    completing = "_FLAPTUI_COMPLETE" in os.environ  # the shell asks for completions: no app
    if not completing and opens_app(sys.argv[1:]) and not has_terminal():
        sys.stderr.write(f"error: {NO_TERMINAL}\n")
        raise SystemExit(2)
    from flaptui.cli import main as cli_main

    cli_main()
