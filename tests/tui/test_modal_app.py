"""The app on a modal bridge (``bridge.model = "modal"``): forms, modes, stability.

The modal session is the bundled Great Belt's own modes exported to a
``flaptui-modal`` file, so its results have an independent truth: the
built-in model's (the exported modes are the same modes).
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest
from pilot_steps import settle
from textual.widgets import DataTable, Input, Select, Static

from core.jobs import run_job
from core.session.files import bundled_path
from core.structure.deck import exported_model
from core.structure.modal_file import write_modal_file
from flaptui.app import FlaptuiApp
from flaptui.forms import UNUSED_NOTES, ParamField, unused_note
from flaptui.plots import modes_notes, modes_summary

SIZE = (80, 24)

#: The bridge block of the modal session (the rest is the bundled Great Belt's).
MODAL_BRIDGE = {"model": "modal", "modal_file": "gb.json", "damping_ratio": 0.01}

#: Keys on the Bridge form that only the built-in model reads.
FE_ON_BRIDGE_FORM = (
    "bridge.spans",
    "bridge.sag",
    "bridge.element_length",
    "bridge.supports.tower_lateral",
)


@pytest.fixture(scope="module")
def modal_folder(tmp_path_factory, great_belt) -> Path:
    """A folder with the Great Belt's modes (gb.json) and a session reading them."""
    folder = tmp_path_factory.mktemp("modal")
    write_modal_file(exported_model(great_belt), folder / "gb.json")
    return folder


@pytest.fixture
def modal_file(modal_folder, great_belt_data, tmp_path) -> Path:
    """A modal session of its own (each test edits and may save it), next to gb.json."""
    data = copy.deepcopy(great_belt_data)
    data["bridge"] = dict(MODAL_BRIDGE)
    data["name"] = "Great Belt, modal"
    target = modal_folder / f"gb-modal-{tmp_path.name}.json"
    target.write_text(json.dumps(data, indent=2))
    return target


def field(app, key: str) -> ParamField:
    return app.query_one("#field-" + key.replace(".", "-"), ParamField)


def note_of(app, key: str) -> str:
    shown = field(app, key).query_one(".field-note", Static)
    return str(shown.render()) if shown.display else ""


def error_of(app, key: str) -> str:
    shown = field(app, key).query_one(".field-error", Static)
    return str(shown.render()) if shown.display else ""


def locked(app, key: str) -> bool:
    return field(app, key).query_one(".field-editor").disabled


def text_of(app, selector: str) -> str:
    return str(app.query_one(selector, Static).render())


async def choose_model(app, pilot, model: str) -> None:
    """Pick `model` in the bridge.model field, as the Select's menu does."""
    (await app.show_field("bridge.model")).query_one(Select).value = model
    await pilot.pause()


def test_which_keys_apply_to_each_model():
    modal = {"bridge": dict(MODAL_BRIDGE)}
    fe = {"bridge": {"model": "fe"}}
    for key in (*FE_ON_BRIDGE_FORM, "bridge.girder.E", "bridge.cables.stretch"):
        assert unused_note(key, modal) == UNUSED_NOTES["modal"], key
        assert unused_note(key, fe) == "", key
    for key in ("bridge.model", "bridge.damping_ratio", "section.mass", "aero.rho"):
        assert unused_note(key, modal) == unused_note(key, fe) == "", key
    assert unused_note("bridge.modal_file", modal) == ""
    assert unused_note("bridge.modal_file", fe) == UNUSED_NOTES["fe"]
    assert unused_note("bridge.modal_file", {}) == UNUSED_NOTES["fe"]  # "fe" is the default
    # A key that merely starts like an FE key is not one.
    assert unused_note("bridge.span_count", modal) == ""


def test_the_modes_summary_names_where_the_modes_come_from():
    built_in = {
        "dof": 404,
        "elements": 69,
        "modes": [{}] * 3,
        "cable": {"horizontal_tension_N": 1.92e8, "tension_from_dead_load": False},
        "rayleigh": {"ratio": 0.01, "fitted_on_hz": [0.0957, 0.2777]},
        "notes": [],
        "source": "",
    }
    assert modes_summary(built_in) == (
        "3 modes of the built-in model: 404 structural DOF, 69 elements; cable H = 1.92e+08 N "
        "per cable; Rayleigh damping 1.00% at 0.096 and 0.278 Hz"
    )
    assert modes_notes(built_in) == ""
    older = {k: v for k, v in built_in.items() if k not in ("notes", "source")}
    assert modes_summary(older) == modes_summary(built_in)  # stored before modal bridges
    from_file = {
        **built_in,
        "dof": 0,
        "cable": {},
        "rayleigh": {},
        "source": "gb.json (ANSYS \x1b[2J model)",
        "notes": ["modes 1 and 2 are not orthogonal", "damping ratios from the file"],
    }
    assert modes_summary(from_file) == "3 modes from gb.json (ANSYS \\x1b[2J model)"
    assert modes_notes(from_file).splitlines() == [
        "Note: modes 1 and 2 are not orthogonal",
        "Note: damping ratios from the file",
    ]


async def test_the_forms_of_a_modal_session_say_what_does_not_apply(modal_file):
    app = FlaptuiApp(modal_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        before = copy.deepcopy(app.data)
        assert "All parameters valid" in text_of(app, "#validity")
        for key in FE_ON_BRIDGE_FORM:
            assert note_of(app, key) == UNUSED_NOTES["modal"], key
            assert locked(app, key), key
        for key in ("bridge.model", "bridge.modal_file", "bridge.damping_ratio"):
            assert note_of(app, key) == "" and not locked(app, key), key
        assert field(app, "bridge.modal_file").query_one(Input).value == "gb.json"
        # The absent FE keys show as nothing; building their forms is no edit.
        for key in ("bridge.girder.E", "bridge.cables.area", "bridge.cables.stretch"):
            shown = await app.show_field(key)
            await pilot.pause()
            assert locked(app, key) and note_of(app, key) == UNUSED_NOTES["modal"], key
            editor = shown.query_one(".field-editor")
            if isinstance(editor, Input):
                assert editor.value == "" and editor.placeholder == "none", key
            else:
                assert editor.is_blank() and shown.value is None, key
        assert app.data == before and not app.dirty
        assert "All parameters valid" in text_of(app, "#validity")


async def test_modes_and_stability_of_a_modal_session(modal_file, modal_folder, great_belt):
    # The truth: the built-in Great Belt's critical speeds (its modes are the file's).
    built_in = run_job("stability", great_belt).to_dict()
    flutter = next(c["speed"] for c in built_in["critical"] if c["kind"] == "flutter")
    source = json.loads((modal_folder / "gb.json").read_text())["source"]
    app = FlaptuiApp(modal_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await pilot.press("f5")
        await settle(app, pilot)
        assert "of the current parameters" in text_of(app, "#modes-banner")
        assert text_of(app, "#modes-summary").endswith(f"modes from gb.json ({source})")
        assert "structural DOF" not in text_of(app, "#modes-summary")
        assert "damping ratios from the file" in text_of(app, "#modes-notes")
        modes = app.data["results"]["modes"]["data"]
        assert app.query_one("#modes-table", DataTable).row_count == len(modes["modes"]) > 0
        plot = app.query_one("#modes-plot")
        assert plot.drawing is not None
        drawn = plot.plt.build()
        assert "Mode shapes" in drawn and "cannot draw" not in drawn
        await pilot.press("f6")
        await settle(app, pilot)
        summary = text_of(app, "#summary")
        assert f"flutter {flutter:.1f} m/s" in summary, (summary, flutter)
        assert f"{flutter:.1f}" == "77.4"  # the Great Belt's, as the brief and the paper say
        critical = app.data["results"]["stability"]["data"]["critical"]
        assert critical[0]["speed"] == pytest.approx(built_in["critical"][0]["speed"], abs=0.05)
        assert "of the current parameters" in text_of(app, "#stability-banner")


async def test_switching_the_model_in_the_form(modal_file):
    app = FlaptuiApp(modal_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await choose_model(app, pilot, "fe")
        # The FE keys apply now and are missing: each says so, bridge.model names them.
        assert app.data["bridge"]["model"] == "fe"
        assert "bridge.spans" in error_of(app, "bridge.model")
        assert 'missing (required when bridge.model is "fe"' in error_of(app, "bridge.spans")
        assert "bridge.spans" in text_of(app, "#validity")
        for key in FE_ON_BRIDGE_FORM:
            assert note_of(app, key) == "" and not locked(app, key), key
        # Required now: the empty sag shows what it takes, not what empty would mean.
        assert field(app, "bridge.sag").query_one(Input).placeholder == "> 0 and <= 10000"
        assert note_of(app, "bridge.modal_file") == UNUSED_NOTES["fe"]
        await app.show_field("bridge.girder.E")
        await pilot.pause()
        assert "bridge.girder: missing" in error_of(app, "bridge.girder.E")
        assert not locked(app, "bridge.girder.E")
        await pilot.press("f6")  # blocked while the session is invalid
        await pilot.pause()
        assert app.job is None and "stability" not in app.data["results"]
        # One girder value typed, then "modal" again: a girder given must be whole,
        # so its fields stay editable, and emptying the value takes the block out.
        field(app, "bridge.girder.E").query_one(Input).value = "2.1e11"
        await pilot.pause(0.5)
        await choose_model(app, pilot, "modal")
        await app.show_field("bridge.girder.E")
        await pilot.pause()
        assert "bridge.girder.G" in text_of(app, "#validity")
        assert note_of(app, "bridge.girder.E") == UNUSED_NOTES["modal"]
        assert not locked(app, "bridge.girder.E") and not locked(app, "bridge.girder.G")
        field(app, "bridge.girder.E").query_one(Input).value = ""
        await pilot.pause(0.5)
        # Nothing of the session is lost: it is valid as it was.
        assert app.data["bridge"] == MODAL_BRIDGE
        assert "All parameters valid" in text_of(app, "#validity")
        assert locked(app, "bridge.girder.E") and error_of(app, "bridge.girder.E") == ""
        assert field(app, "bridge.girder.E").query_one(Input).placeholder == "none"
        await app.show_field("bridge.spans")
        await pilot.pause()
        assert locked(app, "bridge.spans") and note_of(app, "bridge.spans")


async def test_an_fe_session_marks_the_modal_file_and_follows_the_model(tmp_path):
    target = tmp_path / "gb.json"
    target.write_text(bundled_path("great-belt").read_text())
    app = FlaptuiApp(target)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        assert note_of(app, "bridge.modal_file") == UNUSED_NOTES["fe"]
        assert locked(app, "bridge.modal_file")
        assert field(app, "bridge.modal_file").query_one(Input).placeholder == "none"
        assert not locked(app, "bridge.spans") and note_of(app, "bridge.spans") == ""
        await choose_model(app, pilot, "modal")
        assert not locked(app, "bridge.modal_file")
        assert "bridge.modal_file" in text_of(app, "#validity")  # required now, and empty
        for key in FE_ON_BRIDGE_FORM:
            assert locked(app, key) and note_of(app, key) == UNUSED_NOTES["modal"], key
        # The FE values stay in the session (not used), so "fe" again is as it was.
        assert app.data["bridge"]["spans"] == [535.0, 1624.0, 535.0]
        await choose_model(app, pilot, "fe")
        assert "All parameters valid" in text_of(app, "#validity")


async def test_an_unused_key_with_a_wrong_value_stays_editable(modal_file):
    # A modal session whose left-over sag is wrong (a recovery copy restored: a file
    # that wrong is not opened) is still invalid as a whole, so the sag must be fixable.
    data = json.loads(modal_file.read_text())
    data["bridge"]["sag"] = -1.0
    app = FlaptuiApp(modal_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await app.load_data(data, modal_file, dirty=True)
        await pilot.pause()
        assert note_of(app, "bridge.sag") == UNUSED_NOTES["modal"]
        assert "must be > 0" in error_of(app, "bridge.sag")
        assert not locked(app, "bridge.sag")
        field(app, "bridge.sag").query_one(Input).value = ""
        await pilot.pause(0.5)
        assert app.data["bridge"]["sag"] is None
        assert "All parameters valid" in text_of(app, "#validity")
        assert locked(app, "bridge.sag")


async def test_saving_never_replaces_the_modal_file_and_elsewhere_keeps_it_read(
    modal_file, modal_folder, tmp_path
):
    """The modal file is an input of the session: a save onto it is refused; a save into
    another folder re-points bridge.modal_file so that the copy still reads it."""
    modes = modal_folder / "gb.json"
    before = modes.read_bytes()
    app = FlaptuiApp(modal_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        assert "the modal file of the session (bridge.modal_file)" in app.other_inputs()
        assert not app.save_to(modes)
        assert modes.read_bytes() == before
        moved = tmp_path / "elsewhere" / "copy.json"
        moved.parent.mkdir()
        assert app.save_to(moved)
    saved = json.loads(moved.read_text())["bridge"]["modal_file"]
    assert (moved.parent / saved).resolve() == modes.resolve()
