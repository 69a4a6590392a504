"""The app never loses a session, an edit or a recovery copy (issue 11, items 3-6).

Stored results that are NaN or garbage, a save that fails, a recovery copy
newer than its file, a file changed by another program, opening a second
session, a study over a results file that already holds records, and save
targets that cannot take a session.
"""

from __future__ import annotations

import copy
import json
import os
import shutil
import time
from pathlib import Path

import pytest
from app_notes import listen
from textual.widgets import DataTable, Input, Static
from textual_plotext import PlotextPlot

from core.errors import Cancelled
from core.session.files import bundled_path
from flaptui import running as running_module
from flaptui import sessions as sessions_module
from flaptui.app import FlaptuiApp
from flaptui.files import recovery_folder, recovery_path

SIZE = (120, 40)


def session_data(name: str = "great-belt") -> dict:
    return json.loads(bundled_path(name).read_text())


@pytest.fixture
def session_file(tmp_path) -> Path:
    target = tmp_path / "gb.json"
    shutil.copy(bundled_path("great-belt"), target)
    return target


@pytest.fixture
def second_file(tmp_path) -> Path:
    target = tmp_path / "ls.json"
    shutil.copy(bundled_path("long-span-2400"), target)
    return target


def strict_json(text: str):
    def refuse(name):
        raise ValueError(f"{name} in JSON")

    return json.loads(text, parse_constant=refuse)


async def settle(app, pilot) -> None:
    await app.workers.wait_for_complete()
    await pilot.pause()
    await pilot.pause()


async def edit(pilot, app, key: str, text: str) -> None:
    (await app.show_field(key)).query_one(Input).value = text
    await pilot.pause()


def dialog(app) -> str:
    return app.screen.__class__.__name__


def texts_shown(app) -> str:
    """Everything the main screen's views and status line show, as one text."""
    parts = [str(w.render()) for w in app.base.query(Static)]
    for table in app.base.query(DataTable):
        parts += [" ".join(map(str, table.get_row_at(i))) for i in range(table.row_count)]
        parts += [str(c.label) for c in table.columns.values()]
    for plot in app.base.query(PlotextPlot):
        figure = copy.deepcopy(plot.plt)  # plotext changes a log-axis figure as it builds it
        figure.plotsize(100, 30)
        parts.append(figure.build())
    return "\n".join(parts)


# ---- item 3: invalid stored results, failing saves


async def test_nan_and_garbage_results_are_dropped_and_the_parameters_load(tmp_path):
    data = session_data()
    data["bridge"]["sag"] = 190.0
    data["results"] = {
        "stability": {"fingerprint": "x", "data": {"critical": [{"speed": float("nan")}]}},
        "modes": "garbage",
    }
    path = tmp_path / "nan.json"
    path.write_text(json.dumps(data))  # writes NaN, as a hostile or broken file would
    app = FlaptuiApp(path)
    notes = listen(app)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        assert app.path == path and app.data["bridge"]["sag"] == 190.0
        assert "stability" not in app.data["results"] and "modes" not in app.data["results"]
        dropped = [t for t, s in notes if s == "warning" and "stability" in t]
        assert dropped and "modes" in dropped[0], notes
        assert app.save_to(path)
        saved = strict_json(path.read_text())
        assert saved["bridge"]["sag"] == 190.0 and saved["results"] == {}


@pytest.mark.parametrize(
    "error",
    [
        ValueError("Out of range float values are not JSON compliant"),
        RuntimeError("disk on fire"),
        RecursionError("maximum recursion depth exceeded"),
    ],
)
async def test_any_exception_in_save_is_shown_and_the_edit_stays(session_file, monkeypatch, error):
    def broken(session, path, **_):
        raise error

    original = session_file.read_text()
    monkeypatch.setattr(sessions_module, "save_session", broken)
    app = FlaptuiApp(session_file)
    notes = listen(app)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await edit(pilot, app, "bridge.sag", "191")
        await pilot.press("ctrl+s")
        await pilot.pause()
        assert app.is_running and app.dirty and "*" in app.title
        assert app.data["bridge"]["sag"] == 191.0
        assert any(s == "error" and str(error) in t for t, s in notes), notes
        assert session_file.read_text() == original


# ---- item 4: the recovery copy


def test_recovery_copies_are_keyed_by_the_full_path(tmp_path):
    (tmp_path / "a").mkdir()
    flat, nested = tmp_path / "a_b.json", tmp_path / "a" / "b.json"
    assert recovery_path(flat, "i1") != recovery_path(nested, "i1")
    assert recovery_path(flat, "i1") == recovery_path(flat, "i2")
    assert FlaptuiApp().recovery_path() != FlaptuiApp().recovery_path()  # untitled


def test_config_and_cache_folders_follow_xdg_then_platformdirs(tmp_path, monkeypatch):
    import platformdirs

    from flaptui import files

    # the conftest's XDG folders (a test's temporary folder) win
    assert files.state_file() == tmp_path / "config" / "flaptui" / "state.json"
    assert recovery_folder() == tmp_path / "cache" / "flaptui" / "recovery"
    # unset (or empty): the platform's folders, e.g. macOS's
    monkeypatch.delenv("XDG_CONFIG_HOME")
    monkeypatch.setenv("XDG_CACHE_HOME", "")
    mac = {"user_config_dir": "Library/Application Support", "user_cache_dir": "Library/Caches"}
    for name, folder in mac.items():
        monkeypatch.setattr(
            platformdirs, name, lambda app, appauthor, f=folder: str(tmp_path / f / app)
        )
    assert files.state_file() == tmp_path / mac["user_config_dir"] / "flaptui" / "state.json"
    assert recovery_folder() == tmp_path / mac["user_cache_dir"] / "flaptui" / "recovery"


def newer_recovery(path: Path, sag: float) -> Path:
    """A recovery copy of `path` with an unsaved sag, written after the file."""
    data = json.loads(path.read_text())
    data["bridge"]["sag"] = sag
    copy_path = recovery_path(path, "any")
    copy_path.parent.mkdir(parents=True, exist_ok=True)
    copy_path.write_text(json.dumps(data))
    later = path.stat().st_mtime + 60
    os.utime(copy_path, (later, later))
    return copy_path


async def test_restore_a_newer_recovery_copy(session_file):
    recovery = newer_recovery(session_file, 185.0)
    held = recovery.read_text()
    original = session_file.read_text()
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        assert dialog(app) == "ChoiceScreen"
        assert app.data["bridge"]["sag"] == 180.0
        app.write_recovery()  # the copy timer firing before the choice
        await pilot.pause()
        assert recovery.read_text() == held
        await pilot.click("#restore")
        await settle(app, pilot)
        assert app.data["bridge"]["sag"] == 185.0
        assert app.dirty and "*" in app.title and app.path == session_file
        assert session_file.read_text() == original


async def test_restore_a_recovery_copy_with_an_invalid_value(session_file):
    newer_recovery(session_file, -3.0)  # a half-typed value when the app died
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await pilot.click("#restore")
        await settle(app, pilot)
        assert app.data["bridge"]["sag"] == -3.0 and app.dirty
        assert "bridge.sag" in app.problems
        field = app.query_one("#field-bridge-sag")
        assert field.has_class("-invalid") and field.query_one(Input).value == "-3"


async def test_keep_both_keeps_the_recovery_copy_under_its_own_name(session_file):
    recovery = newer_recovery(session_file, 185.0)
    held = recovery.read_text()
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await pilot.click("#keep")
        await pilot.pause()
        assert app.data["bridge"]["sag"] == 180.0 and not app.dirty
        kept = [p for p in recovery_folder().iterdir() if ".kept-" in p.name]
        assert len(kept) == 1 and kept[0].read_text() == held
        await edit(pilot, app, "bridge.sag", "186")
        app.write_recovery()
        assert json.loads(recovery.read_text())["bridge"]["sag"] == 186.0
        assert kept[0].read_text() == held
        await app.open_path(kept[0])  # a kept copy opens as a new, unsaved session
        await pilot.pause()
        assert app.data["bridge"]["sag"] == 185.0 and app.path is None and app.dirty


async def test_discard_deletes_the_recovery_copy(session_file):
    recovery = newer_recovery(session_file, 185.0)
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await pilot.click("#discard")
        await pilot.pause()
        assert not recovery.exists() and app.data["bridge"]["sag"] == 180.0


async def test_escape_keeps_both(session_file):
    recovery = newer_recovery(session_file, 185.0)
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await pilot.press("escape")
        await pilot.pause()
        assert not recovery.exists()
        assert any(".kept-" in p.name for p in recovery_folder().iterdir())


async def test_save_as_of_an_untitled_session_removes_its_recovery_copy(tmp_path):
    app = FlaptuiApp(bundled_path("great-belt"))
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        app.action_new()
        await settle(app, pilot)
        untitled = app.recovery_path()
        app.write_recovery()
        assert untitled.exists()
        assert app.save_to(tmp_path / "new.json")
        assert not untitled.exists()


# ---- item 5: a file changed by another program


def change_outside(path: Path, j: float) -> None:
    data = json.loads(path.read_text())
    data["bridge"]["girder"]["J"] = j
    path.write_text(json.dumps(data, indent=2))
    later = time.time() + 5
    os.utime(path, (later, later))


@pytest.mark.parametrize("answer", ["overwrite", "reload", "save-as", "cancel"])
async def test_saving_over_an_external_change_asks(session_file, answer):
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await edit(pilot, app, "bridge.sag", "190")
        change_outside(session_file, 9.9)
        await pilot.press("ctrl+s")
        await pilot.pause()
        assert dialog(app) == "ChoiceScreen"
        assert json.loads(session_file.read_text())["bridge"]["girder"]["J"] == 9.9
        await pilot.click(f"#{answer}")
        if answer == "save-as":  # the file picker's loader worker never completes
            await pilot.pause(0.2)
        else:
            await settle(app, pilot)
        on_disk = json.loads(session_file.read_text())
        if answer == "overwrite":
            assert on_disk["bridge"]["sag"] == 190.0 and on_disk["bridge"]["girder"]["J"] == 7.6
            assert not app.dirty
        elif answer == "reload":
            assert app.data["bridge"]["girder"]["J"] == 9.9 and app.data["bridge"]["sag"] == 180
            kept = [p for p in recovery_folder().iterdir() if ".kept-" in p.name]
            assert len(kept) == 1 and json.loads(kept[0].read_text())["bridge"]["sag"] == 190.0
        else:
            assert dialog(app) == ("PathScreen" if answer == "save-as" else "Screen")
            assert on_disk["bridge"]["girder"]["J"] == 9.9 and app.dirty


async def test_a_file_touched_but_not_changed_saves_without_asking(session_file):
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await edit(pilot, app, "bridge.sag", "190")
        later = time.time() + 5
        os.utime(session_file, (later, later))
        assert app.save_to(session_file)
        await edit(pilot, app, "bridge.sag", "191")  # the save's own write is no change
        assert app.save_to(session_file)
        assert json.loads(session_file.read_text())["bridge"]["sag"] == 191.0


# ---- item 6: opening another session shows its results and nothing else


async def test_opening_a_second_session_clears_every_view(session_file, second_file):
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await pilot.press("f5")
        await settle(app, pilot)
        await pilot.press("f6")
        await settle(app, pilot)
        shown = texts_shown(app)
        assert "flutter 77.4" in shown and "flutter 77.4" in str(app.query_one("#status").render())
        app.robust_history = [{"design": "section"}]
        await app.open_path(second_file)
        await pilot.pause()
        assert app.path == second_file
        shown = texts_shown(app)
        assert "77.4" not in shown
        assert "No stability analysis yet" in str(app.query_one("#stability-banner").render())
        assert app.query_one("#modes-table", DataTable).row_count == 0
        assert app.robust_history == [] and app.data["results"] == {}


@pytest.fixture(scope="module")
def stability_record() -> dict:
    """A stored stability result of the Great Belt (flutter 77.4 m/s), computed once."""
    from core.jobs import run_job
    from core.review import result_record
    from core.session import validate

    session = validate(session_data())
    return result_record(session, "stability", run_job("stability", session).to_dict(), 1.0)


@pytest.mark.parametrize("how", ["new session", "study point"])
async def test_a_new_session_or_study_point_shows_no_old_results(tmp_path, stability_record, how):
    data = session_data()
    data["results"] = {"stability": stability_record}
    path = tmp_path / "gb.json"
    path.write_text(json.dumps(data))
    app = FlaptuiApp(path)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        assert "flutter 77.4" in texts_shown(app)
        if how == "new session":
            app.action_new()
        else:
            app.query_one("#study-vary", Input).value = "flaps.count=5,7"
            app.open_study_point(0)
        await settle(app, pilot)
        assert app.path is None and app.data["results"] == {}
        assert "77.4" not in texts_shown(app)


async def test_a_job_of_the_previous_session_never_reaches_the_next(session_file, second_file):
    app = FlaptuiApp(session_file)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await pilot.press("f6")
        await app.open_path(second_file)
        await settle(app, pilot)
        assert app.path == second_file
        assert app.job is None and app.data["results"] == {}
        assert "77.4" not in texts_shown(app)
        app.start("modes")  # the app runs jobs again
        await settle(app, pilot)
        assert "modes" in app.data["results"]


# ---- the Study tab: records in the results file


async def test_a_study_over_records_asks_resume_overwrite_or_cancel(session_file, monkeypatch):
    requests = []

    def fake_run_job(job, session, request, progress=None, cancel=None):
        requests.append(request)
        with open(request.out_path, "a") as handle:  # one point done, then cancelled
            handle.write(json.dumps({"fingerprint": "p1", "status": "ok"}) + "\n")
        raise Cancelled("study cancelled")

    monkeypatch.setattr(running_module, "run_job", fake_run_job)
    app = FlaptuiApp(session_file)
    app.job_backend = "thread"  # the fake engine runs in this process
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        app.action_run_study()  # no records yet: runs without asking
        await settle(app, pilot)
        assert len(requests) == 1 and not requests[0].resume and not requests[0].overwrite
        assert "cancelled" in str(app.query_one("#status").render())
        for answer in ("cancel", "resume", "overwrite"):
            app.action_run_study()
            await pilot.pause()
            assert dialog(app) == "ChoiceScreen"
            await pilot.click(f"#{answer}")
            await settle(app, pilot)
        assert len(requests) == 3
        assert requests[1].resume is True and not requests[1].overwrite
        assert requests[2].overwrite is True and not requests[2].resume


# ---- save targets


async def test_save_as_refuses_a_folder_an_input_and_a_missing_folder(session_file, tmp_path):
    app = FlaptuiApp(session_file)
    notes = listen(app)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        study = app.study_file()
        study.write_text('{"fingerprint": "p1", "status": "ok"}\n')
        for target, words in (
            (tmp_path, "is a folder"),
            (study, "study results file"),
            (tmp_path / "nowhere" / "x.json", "no such folder"),
        ):
            assert not app.save_to(target)
            assert any(s == "error" and words in t for t, s in notes[-1:]), notes
        assert study.read_text() == '{"fingerprint": "p1", "status": "ok"}\n'
        if os.geteuid() != 0:  # root may write anything
            locked = tmp_path / "locked.json"
            locked.write_text("{}")
            locked.chmod(0o444)
            assert not app.save_to(locked) and "read-only" in notes[-1][0]


async def test_paths_and_messages_with_markup_and_control_characters_are_shown_plainly(tmp_path):
    folder = tmp_path / "x[" / "]"  # the path holds "[/]", a closing tag of nothing
    folder.mkdir(parents=True)
    path = folder / "gb.json"
    data = session_data()
    data["name"] = "[/x] \x1b[31mred"
    path.write_text(json.dumps(data))
    app = FlaptuiApp(path)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        await app.open_path(path)
        app.set_status("stability failed: bridge.sag: got '[/x] \x1b[31m'")
        await pilot.pause(0.2)
        assert app.is_running and app.path == path
        status = str(app.query_one("#status").render())
        assert "[/x]" in status and "\\x1b" in status and "\x1b" not in status


async def test_an_unopenable_file_falls_back_to_an_untitled_template(tmp_path):
    """The bundled session is never the file a save goes to, whatever failed to open."""
    from core.session import bundled_path

    bundled = bundled_path("great-belt")
    before = bundled.read_bytes()
    app = FlaptuiApp(tmp_path / "missing.json")
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.pause()
        assert app.path is None
        assert "Great Belt" in app.title
        assert app.data["results"] == {}
    assert bundled.read_bytes() == before
