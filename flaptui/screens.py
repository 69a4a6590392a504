"""The app's dialogs: help, a yes/no question, a choice of actions, a path.

Every text that may hold user data (paths, session names, messages) is shown
without markup interpretation and with control characters escaped (`plain`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from textual import on
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Button, DirectoryTree, Input, Static


def plain(text: object) -> str:
    """`text` with control characters (ESC, ...) escaped; newlines and tabs kept."""
    return "".join(c if c in "\n\t" or c.isprintable() else repr(c)[1:-1] for c in str(text))


HELP_KEYS = (
    ("F5", "Run modal analysis"),
    ("F6", "Run stability analysis"),
    ("F7", "Build the control plant (flaps in, deck pitch out)"),
    ("F9", "Run robust design (control.design over control.speeds)"),
    ("F10", "Run time simulation at simulation.speeds"),
    ("F8", "Cancel the running analysis"),
    ("ctrl+s F2", "Save session"),
    ("F3", "Save session as"),
    ("ctrl+o F4", "Open session"),
    ("ctrl+n", "New session (from the Great Belt template)"),
    ("ctrl+p", "Command palette: every action by name"),
    ("F1", "This help"),
    ("ctrl+q", "Quit"),
    ("tab", "Next field; arrows move in tables and tabs"),
)


class HelpScreen(ModalScreen[None]):
    BINDINGS = [Binding("escape,f1,q", "dismiss", "Close")]
    DEFAULT_CSS = """
    HelpScreen { align: center middle; }
    HelpScreen > VerticalScroll { width: 76; height: 22; border: thick $primary; padding: 0 1; }
    """

    def compose(self) -> ComposeResult:
        rows = "\n".join(f"  {key:<10} {text}" for key, text in HELP_KEYS)
        yield VerticalScroll(
            Static(
                "[b]flaptui keys[/b]\n\n" + rows + "\n\nEdit a field: invalid values are marked"
                " with the reason and the allowed range; analyses start only when every"
                " field is valid. Results show OUT OF DATE after a parameter changes.\n\n"
                "A recovery copy is written while you edit; when one is newer than the file"
                " you open, you choose to restore it, discard it or keep both. Saving over a"
                " file another program changed asks first.\n\n"
                "escape closes this help."
            )
        )


class ChoiceScreen(ModalScreen[str]):
    """A question with one button per answer; the result is the answer's id.

    ``escape`` gives the ``escape`` answer: always the one that loses nothing.
    """

    BINDINGS = [Binding("escape", "escape", "Cancel")]
    DEFAULT_CSS = """
    ChoiceScreen { align: center middle; }
    ChoiceScreen > Vertical { width: 76; height: auto; border: thick $warning; padding: 1; }
    ChoiceScreen Horizontal { height: auto; margin: 1 0 0 0; }
    ChoiceScreen Button { margin: 0 1 0 0; }
    """

    def __init__(
        self,
        question: str,
        answers: Sequence[tuple[str, str, str]],
        *,
        escape: str,
        focus: str | None = None,
    ) -> None:
        """`answers`: (id, button label, variant) each; `focus`: the answer focused first."""
        super().__init__()
        self.question, self.answers = question, tuple(answers)
        self.escape, self.first = escape, focus or escape

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Static(plain(self.question), markup=False)
            with Horizontal():
                for answer, label, variant in self.answers:
                    yield Button(label, variant=variant, id=answer)  # type: ignore[arg-type]

    def on_mount(self) -> None:
        self.query_one(f"#{self.first}", Button).focus()

    @on(Button.Pressed)
    def answer(self, event: Button.Pressed) -> None:
        event.stop()
        self.dismiss(str(event.button.id))

    def action_escape(self) -> None:
        self.dismiss(self.escape)


class ConfirmScreen(ChoiceScreen):
    """A yes/no question (``#yes``, ``#no``); the result is True for yes."""

    def __init__(self, question: str, yes: str = "Yes, discard") -> None:
        super().__init__(question, [("yes", yes, "error"), ("no", "No", "primary")], escape="no")

    def dismiss(self, result=None):  # type: ignore[override]
        return super().dismiss(result == "yes")


class PathScreen(ModalScreen[Path | None]):
    """Pick a file (open) or type a path (save as), starting in `sessions/`."""

    BINDINGS = [Binding("escape", "cancel", "Cancel")]
    DEFAULT_CSS = """
    PathScreen { align: center middle; }
    PathScreen > Vertical { width: 90%; height: 80%; border: thick $primary; padding: 0 1; }
    PathScreen DirectoryTree { height: 1fr; }
    PathScreen Horizontal { height: auto; }
    """

    def __init__(self, title: str, start: Path, default: str = "") -> None:
        super().__init__()
        self.title_text, self.start, self.default = title, start, default

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Static(
                f"{self.title_text}  (type a path or pick a file; escape cancels)", markup=False
            )
            yield DirectoryTree(self.start)
            yield Input(value=self.default, placeholder="path/to/session.json", id="path")
            with Horizontal():
                yield Button("OK", variant="primary", id="ok")
                yield Button("Cancel", id="cancel")

    def on_mount(self) -> None:
        self.query_one("#path", Input).focus()

    @on(DirectoryTree.FileSelected)
    def picked(self, event: DirectoryTree.FileSelected) -> None:
        self.query_one("#path", Input).value = str(event.path)

    @on(Input.Submitted, "#path")
    @on(Button.Pressed, "#ok")
    def accept(self) -> None:
        text = self.query_one("#path", Input).value.strip()
        self.dismiss(Path(text).expanduser() if text else None)

    @on(Button.Pressed, "#cancel")
    def action_cancel(self) -> None:
        self.dismiss(None)
