"""Editing in the forms: fast typing, what is validated when, error texts, keys.

Keys are sent the way the terminal driver sends them: from another thread,
one every 20 ms, whatever the app is doing (`type_keys`).  Pilot's own
`press` waits for the app to be idle after each key, which hides the
reordering this guards against.
"""

from __future__ import annotations

import asyncio
import re
import shutil
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
from textual import events
from textual.keys import _character_to_key
from textual.widgets import Input, Static

from core.session import Session, field_specs
from core.session.files import bundled_path
from flaptui import forms
from flaptui.app import FlaptuiApp
from flaptui.forms import (
    FormEditing,
    ParamField,
    allowed_characters,
    error_text,
    field_marks,
)

SIZE = (80, 24)
ROOT = Path(__file__).parents[2]
SPECS = field_specs(Session)


def field(app, key: str) -> ParamField:
    """A field already built (the first form, or one `focus_field` or `app.show_field` showed)."""
    return app.query_one("#field-" + key.replace(".", "-"), ParamField)


def error_of(app, key: str) -> str:
    return str(field(app, key).query_one(".field-error", Static).render())


def key_event(name: str) -> events.Key:
    """A key as the terminal driver makes it: a name, or one character typed.

    ``alt+2`` carries the character ``2``, as the driver makes it of ESC 2.
    """
    if len(name) == 1:
        return events.Key(_character_to_key(name), name)
    if name.startswith("alt+"):
        return events.Key(name, name[-1])
    return events.Key(name, None)


async def type_keys(app, keys: list[str], interval: float = 0.02) -> None:
    """Send `keys` through the app's driver from a thread, one every `interval` s."""
    driver = app._driver

    def send() -> None:
        for name in keys:
            driver.process_message(key_event(name))
            time.sleep(interval)

    await asyncio.to_thread(send)


async def settle(pilot, editor: Input) -> None:
    """Wait until every key sent is handled (the app idle, the value unchanged)."""
    last = None
    for _ in range(50):
        await pilot.pause()
        if editor.value == last:
            return
        last = editor.value


async def focus_field(app, pilot, key: str) -> Input:
    editor = (await app.show_field(key)).query_one(Input)  # its form tab shown and built
    await pilot.pause()
    editor.focus()
    await pilot.pause()
    return editor


async def retype(app, pilot, key: str, text: str) -> str:
    """Clear the field with backspace and type `text` at 20 ms a key; the value left."""
    editor = await focus_field(app, pilot, key)
    keys = ["end"] + ["backspace"] * (len(editor.value) + 2) + list(text)
    await type_keys(app, keys)
    await settle(pilot, editor)
    return editor.value


#: (key, text typed, busy) in the order of the form tabs (a tab switch costs a redraw);
#: busy: each validation takes 30 ms more, as on a loaded machine.
CASES = [
    ("bridge.sag", "inf", False),
    ("bridge.sag", "123456789", False),
    ("bridge.sag", "123456789", True),
    ("bridge.spans", "535, 1624, 535", False),
    ("aero.derivatives_table", "seven", True),
    ("control.order", "none", False),
]


async def test_fast_typing_keeps_every_character(session_file, monkeypatch):
    """Typed at 20 ms a key after backspaces, every field keeps exactly what was typed.

    Also when the app is slow (busy): the backspaces used to run after the
    characters typed behind them (``inf`` became ``f``), because a key
    binding ran only once the key had bubbled up to the app, behind whatever
    waited in the app's queue.
    """
    busy = False
    revalidate = FormEditing.revalidate

    def slow(self):
        if busy:
            time.sleep(0.03)
        return revalidate(self)

    monkeypatch.setattr(FormEditing, "revalidate", slow)
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        for key, text, busy in CASES:  # (`busy` is read by `slow`)
            assert await retype(app, pilot, key, text) == text, (key, busy)


async def test_results_follow_when_typing_pauses_or_the_value_is_committed(
    session_file, monkeypatch
):
    """Typing validates at once; the result views are redrawn after a pause or a commit."""
    monkeypatch.setattr(forms, "RESULTS_DELAY_S", 2.0)  # longer than any pause of a busy CI
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        calls: list[float] = []
        app.show_results = lambda: calls.append(time.monotonic())  # type: ignore[method-assign]
        editor = await focus_field(app, pilot, "bridge.sag")
        await type_keys(app, ["end", "backspace", "backspace", "backspace", "-", "1"])
        await pilot.pause()
        assert field(app, "bridge.sag").has_class("-invalid")  # validated as typed
        assert app.data["bridge"]["sag"] == -1.0
        assert calls == []  # no redraw of tables and plots while typing
        await pilot.pause(2.5)
        assert len(calls) == 1  # once, when typing paused

        editor.insert_text_at_cursor("0")
        await pilot.pause()
        assert len(calls) == 1 and app._results_timer is not None
        await pilot.press("enter")  # committed: at once, and not again later
        assert len(calls) == 2 and app._results_timer is None

        editor.insert_text_at_cursor("0")
        await pilot.pause()
        await pilot.press("tab")  # leaving the field commits it
        assert len(calls) == 3 and app._results_timer is None
        assert app.data["bridge"]["sag"] == -100.0


async def test_a_keystroke_marks_only_the_fields_whose_problem_changed(session_file):
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        redrawn: list[str] = []
        for each in app.query(ParamField):
            shown = each.query_one(".field-error", Static)
            original = shown.update
            shown.update = lambda text="", _k=each.key, _o=original: (  # type: ignore[method-assign]
                redrawn.append(_k),
                _o(text),
            )
        editor = await focus_field(app, pilot, "bridge.sag")
        editor.value = "-1"
        await pilot.pause()
        assert redrawn == ["bridge.sag"]
        editor.value = "-2"  # still invalid, the same problem key: only its text changes
        await pilot.pause()
        editor.value = "200"
        await pilot.pause()
        assert set(redrawn) == {"bridge.sag"}
        for text in ("inf", "-1", "20000"):  # the range is stated once
            editor.value = text
            await pilot.pause()
            shown = error_of(app, "bridge.sag")
            assert shown.count("> 0 and <= 10000") == 1, shown  # the range, once
            assert shown.count("allowed") <= 1, shown
        editor.value = "200"
        started = time.perf_counter()
        for _ in range(20):
            app.revalidate()
        print(f"revalidate(): {(time.perf_counter() - started) / 20 * 1e3:.1f} ms")  # ~1 ms


async def test_the_form_refuses_what_the_engine_refuses(session_file):
    """flaps.count beyond the main-span elements is marked and F7 is refused.

    The engine's message names the element length too: that field is marked
    as well, with the key the problem is reported on.
    """
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        editor = await focus_field(app, pilot, "flaps.count")
        editor.value = "1999"
        await pilot.pause()
        assert field(app, "flaps.count").has_class("-invalid")
        assert "flaps.count" in str(app.query_one("#validity", Static).render())
        assert "(allowed: integer >= 1 and <= 2000)" not in error_of(app, "flaps.count")
        assert error_of(app, "bridge.element_length").startswith("flaps.count: must be <= 41")
        await pilot.press("escape", "f7")
        await pilot.pause()
        assert app.job is None
        assert "plant" not in (app.data.get("results") or {})


def test_cross_field_problems_mark_every_field_they_name():
    keys = {"flaps.count", "bridge.element_length", "bridge.sag", "analysis.speeds.start"}
    problems = {
        "flaps.count": "must be <= 41 main-span elements (bridge.element_length 40 m)",
        "analysis.speeds": "start must be below stop",
    }
    marks = field_marks(problems, keys)
    assert marks["flaps.count"] == problems["flaps.count"]
    assert marks["bridge.element_length"].startswith("flaps.count: must be <= 41")
    assert marks["analysis.speeds.start"] == "analysis.speeds: start must be below stop"
    assert "bridge.sag" not in marks
    # a key that only starts like another is not named by it
    assert "bridge.sag" not in field_marks({"x": "see bridge.sagging"}, keys)


def test_error_text_states_the_range_once_and_never_against_the_real_limit():
    sag, count = SPECS["bridge.sag"], SPECS["flaps.count"]
    for value in (-1.0, float("inf"), 20000.0):
        own = sag.check(value)[1]
        text = error_text("bridge.sag", sag, value, own)
        assert text.count("> 0 and <= 10000") == 1, text  # the range, once
        assert text.startswith(own)
    # a one-sided range stated by the message is not repeated
    area = SPECS["bridge.cables.area"]
    assert error_text("bridge.cables.area", area, "", area.check("")[1]).count("<= 100") == 1
    # a cross-field limit is shown as it is, not with the declared range
    real = "must be <= 41 main-span elements, got 1999"
    assert error_text("flaps.count", count, 1999, real) == real
    # the path is not repeated: the field is labelled
    assert error_text("flaps.count", count, 1999, f"flaps.count: {real}") == real


async def test_escape_leaves_the_field_and_keys_type_only_what_the_field_takes(session_file):
    """Escape moves the focus off the editor; alt-keys and stray characters type nothing."""
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        editor = await focus_field(app, pilot, "bridge.sag")
        await pilot.press("escape")
        assert not isinstance(app.focused, Input)
        assert app.focused is not None and app.focused.has_class("form")
        await pilot.press("tab")  # into the form's first editor (bridge.model's choice)
        assert app.focused.has_class("field-editor") and app.focused is not editor
        editor = await focus_field(app, pilot, "bridge.spans")
        await type_keys(app, ["end", "alt+2", "™", "x", "s"])
        await settle(pilot, editor)
        assert editor.value == "535, 1624, 535"
        assert app.data["bridge"]["spans"] == [535.0, 1624.0, 535.0]
        # what the parser reads can be typed (or pasted: the same check)
        for key, text in (
            ("bridge.sag", "-1.5e+2"),
            ("bridge.sag", "INF"),
            ("control.order", "null"),
        ):
            each = (await app.show_field(key)).query_one(Input)
            each.value = ""
            each.insert_text_at_cursor(text)
            assert each.value == text
        # a text field takes any character
        table = (await app.show_field("aero.derivatives_table")).query_one(Input)
        table.insert_text_at_cursor("Tabelle™.csv")
        assert table.value.endswith("Tabelle™.csv")
        # an invalid value read from a file can still be deleted character by character
        editor = await focus_field(app, pilot, "bridge.sag")
        editor.value = "18x0"
        editor.cursor_position = 3
        await pilot.press("backspace")
        assert editor.value == "180"
        await pilot.press("escape", "f1")  # F-keys work off the field
        assert type(app.screen).__name__ == "HelpScreen"


def test_allowed_characters_follow_the_parser():
    for key, spec in SPECS.items():
        allowed = allowed_characters(spec)
        if spec.kind not in ("float", "int", "floats"):
            assert allowed is None, key
            continue
        for text in ("12", "-1.5e-3", "+2E4", "inf", "Infinity", "nan", "1_000"):
            assert set(text) <= allowed, (key, text)
        if spec.nullable:
            assert set("nonenull") <= allowed, key
        assert not {"™", "x", "s", "v"} & allowed, key
        assert ("," in allowed) == (spec.kind == "floats"), key


# ---- the acceptance check, in a real terminal


@pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux not installed")
def test_tmux_typing_at_20_ms_a_key_keeps_the_value(tmp_path):
    """In tmux at 80x24, `123456789` typed at 20 ms a key into a numeric field stays."""
    target = tmp_path / "gb.json"
    shutil.copy(bundled_path("great-belt"), target)
    name = f"flaptui-edit-{uuid.uuid4().hex[:8]}"
    env = (
        f"XDG_CONFIG_HOME={tmp_path}/config XDG_CACHE_HOME={tmp_path}/cache "
        "OPENBLAS_NUM_THREADS=1 TERM=xterm-256color"
    )
    command = f"cd {ROOT} && {env} {sys.executable} -m flaptui tui {target}"

    def tmux(*args: str) -> str:
        return subprocess.run(["tmux", *args], check=True, capture_output=True, text=True).stdout

    def sag_line(screen: str) -> tuple[int, str] | None:
        """The row and text of the sag field (rows move as banners grow and shrink)."""
        found = [(n, ln) for n, ln in enumerate(screen.splitlines()) if ln.startswith(" sag (m)")]
        return found[0] if found else None

    def screen_now() -> str:
        return tmux("capture-pane", "-p", "-t", name)

    def cursor_row() -> int:
        return int(tmux("display", "-p", "-t", name, "#{cursor_y}").strip())

    tmux("new-session", "-d", "-s", name, "-x", "80", "-y", "24", command)
    try:
        deadline, screen = time.monotonic() + 30, ""
        while time.monotonic() < deadline and sag_line(screen) is None:
            time.sleep(0.3)
            screen = screen_now()
        assert sag_line(screen) is not None, screen
        time.sleep(1.0)  # (the first notifications come and go)
        for _ in range(12):  # tab until the terminal cursor is in the sag field
            screen = screen_now()
            row = sag_line(screen)[0]
            before = cursor_row()
            if before == row:
                break
            tmux("send-keys", "-t", name, "Tab")
            # On the tab bars the terminal cursor does not move; in the form it
            # does, and a loaded machine may take a while to move the focus.
            deadline = time.monotonic() + (1.0 if before < row - 3 else 5.0)
            while cursor_row() == before and time.monotonic() < deadline:
                time.sleep(0.1)
        else:
            raise AssertionError(f"the sag field never got the focus:\n{screen}")
        tmux("send-keys", "-t", name, "End")
        for key in ["BSpace"] * 6 + list("123456789"):
            tmux("send-keys", "-t", name, *(["-l", key] if len(key) == 1 else [key]))
            time.sleep(0.02)
        value = ""
        for _ in range(30):
            time.sleep(0.3)
            screen = screen_now()
            value = re.split(r"main span\s+", sag_line(screen)[1])[-1].strip()
            if value == "123456789":
                break
        assert value == "123456789", screen
    finally:
        subprocess.run(["tmux", "kill-session", "-t", name], check=False)


def test_every_session_parameter_has_a_form():
    from core.review import parameter_keys

    assert [key for key in parameter_keys() if forms.form_of(key) is None] == []


async def test_the_actuator_block_is_edited_in_its_form(session_file):
    """The actuator keys (issue 14) have a form tab: a value typed there reaches the
    session, and one the engine refuses (damping without a servo) is marked."""
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        editor = await focus_field(app, pilot, "actuator.delay_s")
        editor.value = "0.1"
        await pilot.press("enter")
        await pilot.pause()
        assert app.data["actuator"]["delay_s"] == 0.1
        editor = await focus_field(app, pilot, "actuator.damping")
        editor.value = "0.7"
        await pilot.pause()
        assert field(app, "actuator.damping").has_class("-invalid")
        assert "needs a servo" in error_of(app, "actuator.damping")
