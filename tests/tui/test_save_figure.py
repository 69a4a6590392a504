"""Save figure (ctrl+g) and the overrides of `FlaptuiApp(..., overrides=...)`.

The analyses run for real, at coarse settings given as overrides (a few
seconds): the overrides are tested on the way.
"""

from __future__ import annotations

import asyncio
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from pilot_steps import settle
from textual.widgets import Input, Static, TabbedContent

from flaptui.app import FlaptuiApp
from flaptui.screens import FigureScreen

SIZE = (120, 40)
COARSE = [
    "bridge.element_length=130",
    "analysis.aero_modes=6",
    "analysis.speeds=40:100:4",
    "control.layout_counts=[3,5]",  # (19 flaps do not fit 130 m elements)
]


async def show(app, pilot, main: str, inner: tuple[str, str] | None = None) -> None:
    app.base.query_one("#main", TabbedContent).active = main
    if inner:
        app.base.query_one(inner[0], TabbedContent).active = inner[1]
    await pilot.pause()


def status(app) -> str:
    return str(app.base.query_one("#status", Static).render())


def dialog_error(app) -> str:
    return str(app.screen.query_one("#figure-error", Static).render())


async def save_as(app, pilot, path: Path | str) -> None:
    """Open the dialog (ctrl+g), type `path` over the default, press enter."""
    await pilot.press("ctrl+g")
    await pilot.pause()
    assert isinstance(app.screen, FigureScreen)
    app.screen.query_one("#figure-path", Input).value = str(path)
    await pilot.press("enter")
    await settle(app, pilot)


async def test_save_the_figures_of_the_view_shown(session_file, tmp_path):
    app = FlaptuiApp(session_file, overrides=COARSE)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await pilot.press("f5")
        await settle(app, pilot)
        await pilot.press("f6")
        await settle(app, pilot)
        critical = app.data["results"]["stability"]["data"]["critical"]
        assert critical and critical[0]["kind"] == "flutter"

        await show(app, pilot, "stability", ("#stability-plots", "plot-damping"))
        await pilot.press("ctrl+g")
        await pilot.pause()
        assert isinstance(app.screen, FigureScreen)
        default = app.screen.query_one("#figure-path", Input).value
        assert default == str(tmp_path / "great-belt-east-bridge-damping.svg")
        await pilot.press("enter")
        await settle(app, pilot)
        assert app.screen is app.base
        target = Path(default)
        root = ET.parse(target).getroot()  # valid XML: an SVG
        assert root.tag.endswith("svg")
        text = target.read_text(encoding="utf-8")
        assert f"flutter {critical[0]['speed']:.1f} m/s" in text
        assert "damping ratio" in text and "Great Belt East Bridge" in text
        assert status(app) == f"saved figure to {target}"

        # the Modes tab: its mode shape, as a PNG
        await show(app, pilot, "modes")
        await save_as(app, pilot, tmp_path / "modes.png")
        assert (tmp_path / "modes.png").read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
        assert "saved figure to" in status(app) and "modes.png" in status(app)


async def test_a_path_that_cannot_be_written_is_said_in_the_dialog(session_file, tmp_path):
    app = FlaptuiApp(session_file, overrides=COARSE)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await pilot.press("f5")
        await settle(app, pilot)
        await show(app, pilot, "modes")
        await save_as(app, pilot, tmp_path / "modes.pdf")
        assert isinstance(app.screen, FigureScreen)  # still open, the reason under the field
        assert "must end in .svg or .png" in dialog_error(app)
        assert not (tmp_path / "modes.pdf").exists()

        app.screen.query_one("#figure-path", Input).value = str(tmp_path / "no" / "m.svg")
        await pilot.press("enter")
        await pilot.pause()
        assert "no such folder" in dialog_error(app)

        # a file the session reads is never written over
        table = tmp_path / "table.svg"
        table.write_text("<svg/>")
        app.figure_inputs = lambda: {table: "the flutter-derivative table"}
        app.screen.query_one("#figure-path", Input).value = str(table)
        await pilot.press("enter")
        await pilot.pause()
        assert "never replaces an input" in dialog_error(app)
        assert table.read_text() == "<svg/>"

        await pilot.press("escape")
        await pilot.pause()
        assert app.screen is app.base and app.is_running


async def test_no_figure_shown_says_so(session_file):
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()  # the Parameters tab: no figure
        await pilot.press("ctrl+g")
        await pilot.pause()
        assert app.screen is app.base
        assert "No figure shown to save" in app.messages[-1]


async def test_a_figure_that_cannot_be_drawn_is_said_not_saved(session_file, tmp_path):
    def broken(plt, data):
        raise ValueError("a figure that fails")

    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        panels = [(broken, ({},))]
        await asyncio.to_thread(app.write_figure, tmp_path / "x.svg", panels, "title")
        await pilot.pause()
        assert "Figure not saved" in app.messages[-1] and "a figure that fails" in app.messages[-1]
        assert not (tmp_path / "x.svg").exists()


async def test_overrides_show_in_the_form(session_file):
    app = FlaptuiApp(session_file, overrides=["flaps.count=5", "bridge.sag=170"])
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        assert app.data["flaps"]["count"] == 5 and app.data["bridge"]["sag"] == 170.0
        field = await app.show_field("bridge.sag")
        assert field.query_one(Input).value == "170"
        assert "*" in app.title  # not saved: the file is as it was
        assert '"sag": 180' in session_file.read_text().replace("180.0", "180")
        assert any("--set applied" in m and "flaps.count" in m for m in app.messages)


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("nonsense.key=1", "nonsense.key"),
        ("flaps.count", "flaps.count"),
        ("bridge.girder=[", "bridge.girder"),
    ],
)
async def test_an_override_that_cannot_be_read_names_its_key(session_file, override, key):
    app = FlaptuiApp(session_file, overrides=[override])
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        assert app.is_running and app.path == session_file
        message = next(m for m in app.messages if "--set not applied" in m)
        assert key in message
        assert "*" not in app.title  # nothing applied


async def test_an_invalid_override_value_is_marked_in_the_form(session_file):
    app = FlaptuiApp(session_file, overrides=["bridge.sag=-5"])
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        assert "bridge.sag" in app.problems
        assert any("bridge.sag: " in m for m in app.messages)
