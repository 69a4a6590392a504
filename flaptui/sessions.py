"""Session files in the app: open, save, save as, new, and the recovery copy.

`SessionFiles` is the part of `flaptui.app.FlaptuiApp` that reads and
writes session files.  It never loses what the user has: a save that fails
says why and keeps the edits; a save over a file another program changed
asks first (`flaptui.files.FileStamp`); a recovery copy is written while
editing, and one newer than the file being opened is offered (Restore /
Discard / Keep both) before it is ever written over.
"""

from __future__ import annotations

import copy
import json
import time
from dataclasses import dataclass
from pathlib import Path

from core.errors import InputError
from core.session import (
    bundled_folder,
    bundled_path,
    clean_results,
    inputs_of,
    read_session_data,
    resolve_session_path,
    save_session,
    validate,
    write_atomic,
)
from flaptui.files import (
    FileStamp,
    full_path,
    is_recovery_copy,
    keep_copy,
    recovery_path,
    remember_session,
    same_file,
    target_problem,
    write_kept,
)
from flaptui.screens import ChoiceScreen, ConfirmScreen, PathScreen


@dataclass(frozen=True)
class OpenedFile:
    """A session file read and validated, not shown yet."""

    data: dict
    path: Path  # the file read (the name given, resolved)
    stamp: FileStamp | None  # the file as it was when read


class SessionFiles:
    """Reading and writing session files (mixed into the app)."""

    # ---- recovery copy while editing

    def recovery_path(self) -> Path:
        return recovery_path(self.path, self.instance)

    def schedule_recovery(self) -> None:
        if self._recovery_timer is not None:
            self._recovery_timer.stop()
        self._recovery_timer = self.set_timer(1.0, self.write_recovery)

    def write_recovery(self) -> None:
        """Write the recovery copy, unless one from before waits for the user's choice."""
        if self.recovery_held:
            return
        target = self.recovery_path()
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(target, json.dumps(self.data, indent=2) + "\n")
        except Exception as exc:
            self.notify(f"could not write the recovery copy: {exc}", severity="warning")

    def drop_recovery(self, target: Path | None = None) -> None:
        """Remove a recovery copy whose content is saved or was discarded by the user."""
        if self._recovery_timer is not None:
            self._recovery_timer.stop()
        try:
            (target or self.recovery_path()).unlink(missing_ok=True)
        except OSError as exc:
            self.notify(f"could not remove the recovery copy: {exc}", severity="warning")

    def offer_recovery(self, recovery: Path, on_disk: dict) -> None:
        """Ask what to do with a recovery copy newer than the file just opened.

        Until the user answers, the copy is never written (`recovery_held`).
        Restore loads it as an unsaved session, Discard deletes it, Keep both
        (also escape) renames it to a kept name and leaves the file's session open.
        """
        try:
            recovered = json.loads(recovery.read_text(encoding="utf-8"))
            if not isinstance(recovered, dict):
                raise ValueError("not a JSON object")
        except Exception as exc:  # unreadable, not JSON, nested too deep: keep it as it is
            self.keep_recovery(recovery, f"it cannot be read ({exc})")
            return
        if recovered == on_disk:  # nothing in it that the file lacks
            self.recovery_held = False
            self.drop_recovery(recovery)
            return
        when = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(recovery.stat().st_mtime))
        generation = self.generation

        async def chosen(answer: str | None) -> None:
            if generation != self.generation:
                return  # another session was opened meanwhile (cannot happen under a dialog)
            if answer == "restore":
                try:
                    await self.load_data(recovered, self.path, stamp=self.stamp, dirty=True)
                except Exception as exc:
                    self.recovery_held = True  # (load_data may have lifted it)
                    self.keep_recovery(recovery, f"it cannot be restored ({exc!r})")
                    return
                self.notify(f"Restored the recovery copy of {when}; not saved yet.")
            elif answer == "discard":
                self.recovery_held = False
                self.drop_recovery(recovery)
                self.notify("Recovery copy discarded.")
            else:
                self.keep_recovery(recovery, "you chose to keep both")

        self.push_screen(
            ChoiceScreen(
                f"A recovery copy of this session ({when}) is newer than the file "
                f"{self.path}: it holds unsaved edits.\n\nRestore: open the recovery copy "
                "(unsaved). Discard: delete it. Keep both: open the file and keep the copy "
                "under its own name.",
                [
                    ("restore", "Restore", "primary"),
                    ("discard", "Discard", "error"),
                    ("keep", "Keep both", "default"),
                ],
                escape="keep",
                focus="restore",
            ),
            chosen,
        )

    def keep_recovery(self, recovery: Path, why: str) -> None:
        """Rename a recovery copy out of the way; recovery stays held if that fails."""
        try:
            kept = keep_copy(recovery)
        except OSError as exc:
            self.recovery_held = True
            self.notify(
                f"The recovery copy {recovery} could not be renamed ({exc}); no recovery "
                "copy is written for this session, so it stays as it is.",
                severity="error",
                timeout=20,
            )
            return
        self.recovery_held = False
        self.notify(
            f"The recovery copy is kept as {kept} ({why}); ctrl+o opens it as a new session.",
            timeout=15,
        )

    # ---- sessions

    def sessions_folder(self) -> Path:
        local = Path("sessions")
        return local if local.is_dir() else bundled_folder()

    def other_inputs(self) -> dict[str, Path]:
        """The files the open session reads besides itself, by what they are."""
        inputs = {"the study results file": self.study_file()}
        for path, words in inputs_of(self.data, self.path).items():
            if self.path is None or path != self.path:  # the session itself may be saved
                inputs[words] = path
        return inputs

    def is_open_file(self, path: Path) -> bool:
        return self.path is not None and same_file(path, self.path)

    def action_save(self) -> None:
        if self.path is None or full_path(self.path).parent == full_path(bundled_folder()):
            self.action_save_as()
            return
        self.save_to(self.path)

    def save_to(self, path: Path, *, overwrite: bool = False) -> bool:
        """Write the session to `path`; on any failure say why and keep the edits.

        Over the open file that another program changed since it was read or
        written, nothing is written unless `overwrite`: the user is asked.
        """
        problem = target_problem(path, self.other_inputs())
        if problem:
            self.notify(f"Not saved: {problem}", severity="error", timeout=15)
            return False
        try:
            session = validate(self.data)
        except InputError as exc:
            self.notify(
                f"Not saved: the session has invalid fields:\n{exc}", severity="error", timeout=15
            )
            return False
        if not overwrite and self.stamp is not None and self.is_open_file(path):
            now = self.stamp.changed(path)
            if now is not None:
                self.ask_conflict(path, now)
                return False
        try:
            # relative file paths re-pointed from the folder it was read from
            save_session(session, path, origin=self.path.parent if self.path else None)
        except Exception as exc:
            reason = str(exc) if isinstance(exc, OSError | InputError) else f"{exc!r}"
            self.notify(
                f"Not saved to {path}: {reason}\nYour changes are kept in the app.",
                severity="error",
                timeout=20,
            )
            return False
        written = self.recovery_path()
        self.path, self.dirty = path, False
        try:
            self.stamp = FileStamp.of(path)
        except OSError:
            self.stamp = None
        self.drop_recovery(written)
        other = self.recovery_path()  # the file saved over may have had a copy of its own
        if other != written and other.exists():
            self.keep_recovery(other, "it was the recovery copy of the file saved over")
        remember_session(path)
        self.update_title()
        self.notify(f"Saved {path}")
        return True

    def ask_conflict(self, path: Path, now: FileStamp) -> None:
        """The open file changed on disk: Overwrite / Save as / Reload (escape: nothing)."""
        when = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(now.mtime_ns / 1e9))

        async def chosen(answer: str | None) -> None:
            if answer == "overwrite":
                self.save_to(path, overwrite=True)
            elif answer == "save-as":
                self.action_save_as()
            elif answer == "reload":
                await self.reload(path)

        self.push_screen(
            ChoiceScreen(
                f"{path} was changed by another program ({when}) since this session read or "
                "wrote it. Nothing is saved yet.\n\nOverwrite: replace that version with "
                "yours. Save as: write yours to another file. Reload: open that version (yours "
                "is kept as a recovery copy).",
                [
                    ("overwrite", "Overwrite", "error"),
                    ("save-as", "Save as", "primary"),
                    ("reload", "Reload", "warning"),
                    ("cancel", "Cancel", "default"),
                ],
                escape="cancel",
                focus="save-as",
            ),
            chosen,
        )

    async def reload(self, path: Path) -> None:
        """Open `path` again; the edits in memory go to a kept recovery copy first."""
        try:
            kept = write_kept(self.recovery_path(), json.dumps(self.data, indent=2) + "\n")
        except Exception as exc:
            self.notify(f"Not reloaded: your changes could not be kept ({exc}).", severity="error")
            return
        self.drop_recovery()
        if await self.open_file(path):
            self.notify(f"Your changes are kept in {kept} (ctrl+o opens it).", timeout=15)

    def action_save_as(self) -> None:
        name = str(self.data.get("name", "session")).lower().replace(" ", "-")
        default = str(self.sessions_folder() / f"{name}.json")

        def chosen(path: Path | None) -> None:
            if path is None:
                return
            problem = target_problem(path, self.other_inputs())
            if problem:
                self.notify(f"Not saved: {problem}", severity="error", timeout=15)
                return
            if path.exists() and not self.is_open_file(path):

                def overwrite(ok: bool | None) -> None:
                    if ok:
                        self.save_to(path)

                self.push_screen(
                    ConfirmScreen(f"{path} exists. Overwrite it?", yes="Overwrite", no="Cancel"),
                    overwrite,
                )
                return
            self.save_to(path)

        self.push_screen(PathScreen("Save session as", self.sessions_folder(), default), chosen)

    def confirm_discard(self, then) -> None:
        """Run `then()` now, or after the user agrees to lose unsaved changes."""
        if not self.dirty:
            then()
            return

        def answered(ok: bool | None) -> None:
            if ok:
                if not self.recovery_held:
                    self.drop_recovery()  # the user discarded what it holds
                then()

        self.push_screen(
            ConfirmScreen(
                "The session has unsaved changes. Discard them?", yes="Discard", no="Cancel"
            ),
            answered,
        )

    def open_folder(self) -> Path:
        """Where Open starts: the open file's folder, else `sessions/`, else the bundled one."""
        if self.path is not None and self.path.parent.is_dir():
            return self.path.parent
        return self.sessions_folder()

    def action_open(self) -> None:
        """Pick a file; read and check it, then ask about unsaved changes, then show it.

        A file that cannot be opened is reported and nothing is asked; the
        data shown is the data read (a change on disk in between is seen at
        save time, through the stamp taken when it was read).
        """

        def chosen(path: Path | None) -> None:
            if path is None:
                return
            opened = self.read_file(path)
            if opened is not None:
                self.confirm_discard(lambda: self.run_worker(self.show_file(opened)))

        self.push_screen(PathScreen("Open session", self.open_folder()), chosen)

    async def open_path(self, path: Path) -> bool:
        return await self.open_file(path)

    async def open_file(self, path: Path, *, quiet: bool = False) -> bool:
        """Open a session file; nothing changes when it cannot be read (False).

        A recovery copy newer than the file is offered (`offer_recovery`);
        a recovery copy opened itself becomes a new, unsaved session.
        """
        opened = self.read_file(path)
        if opened is None:
            return False
        await self.show_file(opened, quiet=quiet)
        return True

    def read_file(self, path: Path) -> OpenedFile | None:
        """Read and validate a session file; None (and a notification) if it cannot be opened."""
        try:
            # stamped before it is read: a change in between is seen as one at save time
            source = resolve_session_path(path)
            stamp = FileStamp.of(source) if source.is_file() else None
            data, resolved = read_session_data(source)
            checked, _ = clean_results(copy.deepcopy(data))
            validate(checked)
        except InputError as exc:
            self.notify(f"Cannot open {path}:\n{exc}", severity="error", timeout=20)
            return None
        except Exception as exc:
            self.notify(f"Cannot open {path}: {exc!r}", severity="error", timeout=20)
            return None
        return OpenedFile(data, resolved, stamp)

    async def show_file(self, opened: OpenedFile, *, quiet: bool = False) -> None:
        """Show a session file already read (`read_file`); offer a newer recovery copy."""
        data, resolved, stamp = opened.data, opened.path, opened.stamp
        if is_recovery_copy(resolved):
            await self.load_data(data, None, dirty=True)
            self.notify(f"Opened the recovery copy {resolved} as a new, unsaved session.")
            return
        recovery = recovery_path(resolved, self.instance)
        try:
            newer = stamp is not None and recovery.stat().st_mtime_ns > stamp.mtime_ns
        except OSError:
            newer = False
        await self.load_data(data, resolved, stamp=stamp, held=newer)
        if not quiet:
            self.notify(f"Opened {resolved}")
        if newer:
            self.offer_recovery(recovery, data)

    async def open_template(self, name: str | None = None, *, dirty: bool = False) -> None:
        """The bundled Great Belt as an untitled session (ctrl+s asks where to save it)."""
        data, _ = read_session_data(bundled_path("great-belt"))
        if name is not None:
            data["name"] = name
        data["results"] = {}
        await self.load_data(data, None, dirty=dirty)

    def action_new(self) -> None:
        self.confirm_discard(lambda: self.run_worker(self.open_template("untitled", dirty=True)))
