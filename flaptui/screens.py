"""The app's dialogs: help, a yes/no question, a choice of actions, a path, a figure file.

Every text that may hold user data (paths, session names, messages) is shown
without markup interpretation and with control characters escaped (`plain`).
`OrderedInput` is the text editor of the dialogs and the forms: its editing
keys keep their order with the characters typed, however busy the app is.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from textual import events, on
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.content import Content
from textual.screen import ModalScreen
from textual.widgets import Button, DirectoryTree, Input, Static


def plain(text: object) -> str:
    """`text` with control characters (ESC, ...) escaped; newlines and tabs kept."""
    return "".join(c if c in "\n\t" or c.isprintable() else repr(c)[1:-1] for c in str(text))


#: Key modifiers that make a key a command, never a character typed (``alt+2``).
MODIFIERS = frozenset({"alt", "ctrl", "super", "hyper", "meta"})


class OrderedInput(Input):
    """An `Input` whose editing keys (backspace, arrows, ...) act in the order typed.

    Textual types a printable key in the focused `Input` at once, but runs a
    key binding such as backspace only after the key has bubbled up to the
    app and back.  While the app's queue is busy (redrawing results, a job's
    messages), the characters typed after a backspace overtake it: clearing a
    field and typing ``inf`` left ``f``.  Here the editor's own bindings run
    when the key reaches it, so no key is lost or reordered; keys it does not
    bind (F-keys, tab, ...) go on as before.  A key with a modifier (``alt+2``,
    which a terminal sends as ESC 2) types nothing.
    """

    async def _on_key(self, event: events.Key) -> None:
        if event.is_printable:
            if MODIFIERS.intersection(event.key.split("+")[:-1]):
                event.prevent_default()  # alt+2 (ESC 2) is a key, not a "2" to type
            return  # else typed by `Input._on_key`, next in the method resolution order
        for binding in self._bindings.key_to_bindings.get(event.key, ()):
            if not binding.priority and await self.app.run_action(binding.action, self):
                event.stop()
                event.prevent_default()  # handled: `Input` and the app must not run it again
                return


HELP_KEYS = (
    ("F5", "Run modal analysis"),
    ("F6", "Run stability analysis"),
    ("F7", "Build the control plant (flaps in, deck pitch out)"),
    ("F9", "Run robust design (control.design over control.speeds)"),
    ("F10", "Run time simulation at simulation.speeds"),
    ("palette", "Run buffeting analysis: RMS response to the wind block (no key)"),
    ("palette", "Run margin analysis: delay and disk margins over control.speeds (no key)"),
    ("palette", "Run failure analysis: every flap and sensor failure at control.plant_speed"),
    ("palette", "Run controller schedule: one controller for every speed, checked (Storm tab)"),
    ("palette", "Run storm simulation: the storm block's ramp of the mean wind (Storm tab)"),
    ("palette", "Run operating envelope: the speed limit and what sets it (Storm tab)"),
    ("[ ]", "Buffeting tab: the previous / next wind speed of the spectra and span plots"),
    ("F8", "Cancel the running analysis (in the footer while one runs)"),
    ("ctrl+s F2", "Save session"),
    ("F3", "Save session as"),
    ("ctrl+o F4", "Open session"),
    ("ctrl+n", "New session (from the Great Belt template)"),
    ("ctrl+p", "Command palette: every action by name"),
    ("F1", "This help"),
    ("ctrl+q", "Quit"),
    ("z F11", "Zoom the plot shown (or focused) to the full screen; escape closes"),
    ("ctrl+g", "Save the figures of the view shown as SVG or PNG (for a report)"),
    ("F12", "Messages: recent status texts and notifications in full (or click the status)"),
    (
        "tab",
        "Next field or pane; arrows/page keys scroll a pane or move in a table, as the"
        " mouse wheel does",
    ),
    ("escape", "Leave the field being edited; in a dialog: the answer that loses nothing"),
    ("y / n", "Answer a yes/no dialog; left/right move between its buttons"),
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


def initial_keys(labels: dict[str, str]) -> dict[str, str]:
    """Answer id by the first letter of its label (lower case), where no other label shares it."""
    firsts = [label[:1].lower() for label in labels.values()]
    return {
        label[:1].lower(): answer
        for answer, label in labels.items()
        if label[:1].isalpha() and firsts.count(label[:1].lower()) == 1
    }


def key_label(label: str, keyed: bool) -> Content:
    """A button label, its first letter underlined when that letter answers."""
    content = Content(label)
    return content.stylize("underline", 0, 1) if keyed else content


class ChoiceScreen(ModalScreen[str]):
    """A question with one button per answer; the result is the answer's id.

    ``escape`` gives the ``escape`` answer: always the one that loses nothing.
    Left and right move between the buttons; the underlined first letter of an
    answer (where no other answer starts with it) gives that answer.
    """

    BINDINGS = [
        Binding("escape", "escape", "Cancel"),
        Binding("left", "app.focus_previous", "Previous answer", show=False),
        Binding("right", "app.focus_next", "Next answer", show=False),
    ]
    DEFAULT_CSS = """
    ChoiceScreen { align: center middle; }
    ChoiceScreen > Vertical { width: 76; height: auto; border: thick $warning; padding: 1; }
    ChoiceScreen Horizontal { height: auto; margin: 1 0 0 0; }
    ChoiceScreen Button { margin: 0 1 0 0; }
    ChoiceScreen .dialog-hint { color: $text-muted; }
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
        self.keys = initial_keys({answer: label for answer, label, _ in self.answers})

    def hint(self) -> str:
        """The line under the question that says which keys answer."""
        labels = {answer: label for answer, label, _ in self.answers}
        return (
            "underlined letter or enter answers; left/right move; "
            f"escape: {labels.get(self.escape, self.escape)}"
        )

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Static(plain(self.question), markup=False)
            yield Static(self.hint(), classes="dialog-hint", markup=False)
            with Horizontal():
                for answer, label, variant in self.answers:
                    keyed = self.keys.get(label[:1].lower()) == answer
                    shown = key_label(plain(label), keyed)
                    yield Button(shown, variant=variant, id=answer)  # type: ignore[arg-type]

    def on_mount(self) -> None:
        self.query_one(f"#{self.first}", Button).focus()

    def on_key(self, event: events.Key) -> None:
        answer = self.keys.get(event.key)
        if answer is not None:
            event.stop()
            self.dismiss(answer)

    @on(Button.Pressed)
    def answer(self, event: Button.Pressed) -> None:
        event.stop()
        self.dismiss(str(event.button.id))

    def action_escape(self) -> None:
        self.dismiss(self.escape)


class ConfirmScreen(ChoiceScreen):
    """A yes/no question (``#yes``, ``#no``); the result is True for yes.

    The buttons say the action (``Discard`` / ``Cancel``, ``Overwrite`` /
    ``Cancel``); ``y`` and ``n`` answer, as do the labels' first letters.
    """

    def __init__(self, question: str, yes: str = "Discard", no: str = "Cancel") -> None:
        super().__init__(question, [("yes", yes, "error"), ("no", no, "primary")], escape="no")
        self.keys.update(y="yes", n="no")  # over a label's own letter
        self.labels = (yes, no)

    def hint(self) -> str:
        yes, no = self.labels
        return f"y: {yes}; n or escape: {no}; left/right move, enter answers"

    def dismiss(self, result=None):  # type: ignore[override]
        return super().dismiss(result == "yes")


class SessionTree(DirectoryTree):
    """A directory tree of folders and session files (``*.json``) only."""

    def filter_paths(self, paths: Iterable[Path]) -> Iterable[Path]:
        return [path for path in paths if path.suffix.lower() == ".json" or is_folder(path)]


def is_folder(path: Path) -> bool:
    try:
        return path.is_dir()
    except OSError:  # unreadable, a loop of links: nothing to open in it
        return False


class PathScreen(ModalScreen[Path | None]):
    """Pick a file (open) or type a path (save as), starting in the folder `start`."""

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
            yield SessionTree(self.start)
            yield OrderedInput(value=self.default, placeholder="path/to/session.json", id="path")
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


class FigureScreen(ModalScreen[Path | None]):
    """Type the file of a figure (.svg or .png); the result is that path, checked.

    `check(path)` raises `InputError` (or `OSError`) for a path that may not be
    written (a suffix other than .svg or .png, an input of the session, no such
    folder): its message is shown under the field and the dialog stays open.
    """

    BINDINGS = [Binding("escape", "cancel", "Cancel")]
    DEFAULT_CSS = """
    FigureScreen { align: center middle; }
    FigureScreen > Vertical { width: 90%; height: auto; border: thick $primary; padding: 0 1; }
    FigureScreen Horizontal { height: auto; }
    FigureScreen #figure-error { color: $error; height: auto; }
    """

    def __init__(self, default: str, check: Callable[[Path], None], what: str = "") -> None:
        super().__init__()
        self.default, self.check, self.what = default, check, what

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Static(
                f"Save figure{': ' + self.what if self.what else ''}  (.svg or .png; "
                "escape cancels)",
                markup=False,
            )
            yield OrderedInput(value=self.default, placeholder="figure.svg", id="figure-path")
            yield Static("", id="figure-error", markup=False)
            with Horizontal():
                yield Button("Save", variant="primary", id="ok")
                yield Button("Cancel", id="cancel")

    def on_mount(self) -> None:
        self.query_one("#figure-path", Input).focus()

    @on(Input.Submitted, "#figure-path")
    @on(Button.Pressed, "#ok")
    def accept(self) -> None:
        text = self.query_one("#figure-path", Input).value.strip()
        if not text:
            self.query_one("#figure-error", Static).update("Type a file name (.svg or .png).")
            return
        path = Path(text).expanduser()
        try:
            self.check(path)
        except (ValueError, OSError) as exc:  # InputError is a ValueError: said here
            self.query_one("#figure-error", Static).update(plain(exc))
            return
        self.dismiss(path)

    @on(Button.Pressed, "#cancel")
    def action_cancel(self) -> None:
        self.dismiss(None)
