"""Parts of the main screen shown at full size: a figure, the messages.

`ZoomScreen` draws the figure of one of the result views again, with the
same function of the plotting layer and the same result, over the whole
terminal (``z`` or F11 on the main screen; escape closes it).
`MessagesScreen` shows the status line's recent messages and the
notifications in full (F12): the status line has one line, which a long
message overflows.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.screen import ModalScreen, Screen
from textual.widgets import Static

from flaptui.text import printable
from flaptui.views import ResultPlot, draw_figure


class ZoomScreen(Screen[None]):
    """One figure over the whole terminal."""

    BINDINGS = [Binding("escape,z,f11,q", "close", "Close")]
    DEFAULT_CSS = """
    ZoomScreen #zoom-plot { height: 1fr; width: 1fr; }
    ZoomScreen #zoom-help { height: 1; background: $panel; padding: 0 1; }
    """

    def __init__(self, draw: Callable[..., None], args: tuple[Any, ...], color: bool) -> None:
        super().__init__()
        self.draw, self.args, self.color = draw, args, color

    def compose(self) -> ComposeResult:
        yield ResultPlot(id="zoom-plot")
        yield Static("escape closes the zoom", id="zoom-help", markup=False)

    def on_mount(self) -> None:
        plot = self.query_one("#zoom-plot", ResultPlot)
        draw_figure(plot, self.draw, self.args, self.color)
        plot.focus()

    def action_close(self) -> None:
        self.dismiss(None)


class MessagesScreen(ModalScreen[None]):
    """The recent messages of the status line and the notifications, newest last."""

    BINDINGS = [Binding("escape,f12,q", "close", "Close")]
    DEFAULT_CSS = """
    MessagesScreen { align: center middle; }
    MessagesScreen > VerticalScroll {
        width: 90%; height: 80%; border: thick $primary; padding: 0 1;
    }
    """

    def __init__(self, messages: Sequence[str]) -> None:
        super().__init__()
        self.messages = list(messages)

    def compose(self) -> ComposeResult:
        shown = "\n".join(f"- {printable(m)}" for m in self.messages) or "No messages yet."
        with VerticalScroll(id="messages"):
            yield Static("Messages, newest last (escape closes)\n", markup=False)
            yield Static(shown, id="messages-text", markup=False)

    def on_mount(self) -> None:
        scroll = self.query_one("#messages", VerticalScroll)
        scroll.focus()
        scroll.scroll_end(animate=False)

    def action_close(self) -> None:
        self.dismiss(None)
