"""The parameter forms: one field per declared parameter, validated as you type.

`ParamField` is one parameter (label with unit, editor, inline error);
`FormEditing` is the part of `flaptui.app.FlaptuiApp` that turns edits in
the forms into session data and marks every field with its problem.

Each keystroke validates the whole session (about 1 ms) and marks only the
fields whose problem changed; the result views, whose tables and plots take
far longer to redraw, follow when typing pauses (`RESULTS_DELAY_S`) or the
value is committed (enter, leaving the field, a choice or a checkbox).

A key that the session's ``bridge.model`` does not read (a modal bridge's FE
keys, a built-in bridge's ``bridge.modal_file``) is shown as such: its editor
is disabled under a one-line note (`unused_note`), following the model as it
is switched; a null value reads "none".
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import re
from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.timer import Timer
from textual.widgets import (
    Checkbox,
    Input,
    Label,
    Select,
    Static,
)

from core.errors import InputError
from core.session import (
    Session,
    Spec,
    get_path,
    key_applies,
    set_origin,
    set_path,
    validate,
)
from core.session.bridge import Bridge
from flaptui.screens import OrderedInput, plain

#: Form tabs: title and the key prefixes they hold.
FORM_GROUPS = [
    ("Bridge", "bridge", ("bridge.girder.", "bridge.cables.")),
    ("Girder", "bridge.girder", ()),
    ("Cables", "bridge.cables", ()),
    ("Section", "section", ()),
    ("Aero", "aero", ()),
    ("Flaps", "flaps", ()),
    ("Actuator", "actuator", ()),
    ("Analysis", "analysis", ()),
    ("Control", "control", ("control.schedule.",)),
    ("Schedule", "control.schedule", ()),
    ("Simulation", "simulation", ()),
    ("Wind", "wind", ()),
    ("Buffeting", "buffeting", ()),
    ("Storm", "storm", ()),
    ("Envelope", "envelope", ()),
]


def form_id(title: str) -> str:
    """The id of the form tab titled `title`."""
    return f"form-{title.lower()}"


def form_of(key: str) -> str | None:
    """The id of the form tab that holds session key `key` (None: no form has it)."""
    for title, prefix, exclude in FORM_GROUPS:
        if key.startswith(prefix + ".") and not any(key.startswith(e) for e in exclude):
            return form_id(title)
    return None


#: Seconds without a keystroke after which the result views follow an edit.
RESULTS_DELAY_S = 0.3

#: What a field of a key the bridge's model does not use says, by ``bridge.model``.
UNUSED_NOTES = {
    "modal": 'not used: bridge.model is "modal" (the modes come from bridge.modal_file)',
    "fe": 'not used: bridge.model is "fe" (the built-in finite-element model)',
}

#: The blocks of ``bridge`` a session may leave out (a modal bridge's girder and cables).
OPTIONAL_BLOCKS = tuple(
    f"bridge.{f.name}" for f in dataclasses.fields(Bridge) if f.metadata.get("optional")
)


def drop_emptied_block(data: dict[str, Any], key: str) -> None:
    """Take out of `data` the optional block of `key` if an edit left it holding nothing.

    A block of `OPTIONAL_BLOCKS` that exists at all must be whole, also where
    it is not used: a value typed into one field of a modal bridge's absent
    girder (allowed while bridge.model was "fe") would leave the session
    invalid until every other girder key was filled.  Emptying that field
    again (an empty text, or "none" for a choice) removes the block.
    """
    block, _, _ = key.rpartition(".")
    if block not in OPTIONAL_BLOCKS:
        return
    values = get_path(data, block)
    if isinstance(values, dict) and all(v is None or v == "" for v in values.values()):
        parent, _, name = block.rpartition(".")
        get_path(data, parent).pop(name, None)


def unused_note(key: str, data: dict[str, Any]) -> str:
    """Why session key `key` does not apply to the session `data` (empty: it applies).

    With ``bridge.model = "modal"`` the FE keys and ``bridge.supports`` are
    not read (the modes come from the file); with ``"fe"`` (also when the key
    is left out: the default) ``bridge.modal_file`` is not.  A model that is
    neither is an invalid value, marked as such: then every key is shown as used.
    """
    model = get_path(data, "bridge.model", "fe")
    return _unused_note(key, model) if isinstance(model, str) else ""


@functools.lru_cache(maxsize=2048)
def _unused_note(key: str, model: str) -> str:
    # (cached: every keystroke asks it for each field built, up to ~540)
    if model not in UNUSED_NOTES:  # an invalid model, marked as such
        return ""
    return "" if key_applies(key, model) else UNUSED_NOTES[model]


# --------------------------------------------------------------------------
# Form fields
# --------------------------------------------------------------------------


def number_text(value: float | int) -> str:
    """A number as a field shows it: ``%g`` when that reads back as the same
    number, else every digit (a field's text is parsed back into the session,
    so a rounded 2 pi would change the value just by being shown)."""
    short = f"{value:g}"
    if isinstance(value, bool) or not isinstance(value, float) or float(short) == value:
        return short
    return repr(value)


def value_text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, list | tuple):
        return ", ".join(number_text(v) for v in value)
    if isinstance(value, float):
        return number_text(value)
    return str(value)


def display_values(data: dict[str, Any]) -> dict[str, Any]:
    """The values the forms show: defaults filled in, invalid values as they are.

    Invalid data (a restored recovery copy with a half-typed value) is shown
    too: the invalid keys keep their raw values and are marked by `revalidate`.
    """
    try:
        return validate(data).to_dict()
    except InputError as exc:
        bad = [p.path for p in exc.problems if p.path]
    trimmed = copy.deepcopy(data)
    for key in bad:
        *parents, leaf = key.split(".")
        node = get_path(trimmed, ".".join(parents)) if parents else trimmed
        if isinstance(node, dict):
            node.pop(leaf, None)
    try:
        shown = validate(trimmed).to_dict()
    except InputError:
        shown = copy.deepcopy(data)
    missing = object()
    for key in bad:
        value = get_path(data, key, missing)
        if value is not missing:
            set_path(shown, key, value)
    return shown


def allowed_characters(spec: Spec) -> frozenset[str] | None:
    """The characters a value of `spec`'s kind can be typed with (None: any).

    What `Spec.parse_text` reads: digits, sign, point, exponent and Python's
    underscores; the words ``inf``, ``infinity`` and ``nan`` (rejected with a
    message, not refused); ``none`` and ``null`` where the key is nullable;
    commas, brackets and spaces in lists.  Anything else (``™`` from alt+2)
    cannot be typed.
    """
    if spec.kind not in ("float", "int", "floats"):
        return None
    words = ["inf", "infinity", "nan"] + (["none", "null"] if spec.nullable else [])
    letters = "".join(words)
    chars = "0123456789+-._ eE" + letters + letters.upper()
    if spec.kind == "floats":
        chars += ",[]"
    return frozenset(chars)


class FieldInput(OrderedInput):
    """The text editor of a form field: escape leaves it, refused characters are not typed."""

    BINDINGS = [Binding("escape", "leave", "Leave the field", show=False)]

    def __init__(self, *args: Any, allowed: frozenset[str] | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.allowed = allowed

    def replace(self, text: str, start: int, end: int) -> None:
        # Only what is inserted is checked (not the whole value, as `restrict`
        # would): an invalid value read from a file can still be deleted.
        if self.allowed is not None and any(c not in self.allowed for c in text):
            self.restricted()
            return
        super().replace(text, start, end)

    def action_leave(self) -> None:
        """Move the focus off the editor to the form around it (F-keys, tab work there)."""
        holder = next((a for a in self.ancestors if getattr(a, "can_focus", False)), None)
        if holder is not None:
            holder.focus()
        else:
            self.screen.set_focus(None)


def error_text(key: str, spec: Spec, value: Any, message: str) -> str:
    """What a field shows under its editor for the problem `message` of `key`.

    The allowed range is added only to the field's own check that does not
    state it already; a cross-field message (``must be <= 41 main-span
    elements``) states the real limit, which the declared range would
    contradict.  A leading ``key: `` is dropped: the field is labelled.
    """
    if not message:
        return ""
    message = message.removeprefix(f"{key}: ")
    allowed = spec.range_text()
    core = allowed.removesuffix(" or null")
    own = spec.check(value)[1] == message
    if own and "allowed" not in message and core not in message:
        return f"{message} (allowed: {allowed})"
    return message


class ParamField(Vertical):
    """One parameter: label with unit, an editor and its inline error."""

    DEFAULT_CSS = """
    ParamField { height: auto; margin: 0 0 0 0; }
    ParamField > Horizontal { height: auto; }
    ParamField .field-label { width: 1fr; padding: 0 2 0 0; color: $text-muted; }
    ParamField .field-editor { width: 24; min-width: 16; }
    ParamField .field-error { color: $error; height: auto; display: none; }
    ParamField .field-note { color: $text-muted; text-style: italic; display: none; }
    ParamField.-invalid Input { background: $error 40%; }
    ParamField.-unused .field-label { color: $text-disabled; }
    """

    def __init__(self, key: str, spec: Spec, value: Any) -> None:
        super().__init__(id="field-" + key.replace(".", "-"))
        self.key, self.spec, self.value = key, spec, value
        self.error = ""  # the problem shown now: redrawn only when it changes
        self.note = ""  # why the key does not apply now (empty: it does)
        self.fixable = False  # another key of its block is wrong: it stays editable

    def compose(self) -> ComposeResult:
        name = self.key.split(".")[-1]
        unit = f" ({self.spec.unit})" if self.spec.unit else ""
        with Horizontal():
            yield Label(f"{name}{unit}: {self.spec.doc}", classes="field-label", markup=False)
            yield self.editor()
        yield Static("", classes="field-error", markup=False)
        yield Static("", classes="field-note", markup=False)

    def editor(self) -> Input | Select | Checkbox:
        if self.spec.kind == "choice":
            # A choice of a block the session leaves out (a modal bridge's cables)
            # has no value: it shows "none" rather than a choice it does not hold,
            # and a Select that showed one would announce it, an edit nobody made.
            absent = self.value is None
            fallback = Select.NULL if absent else self.spec.choices[0]
            return Select(
                [(c, c) for c in self.spec.choices],
                value=self.value if self.value in self.spec.choices else fallback,
                allow_blank=absent,
                prompt="none",
                compact=True,
                classes="field-editor",
            )
        if self.spec.kind == "bool":
            return Checkbox("", value=bool(self.value), compact=True, classes="field-editor")
        return FieldInput(
            value=value_text(self.value),
            placeholder=self.hint(),
            compact=True,
            classes="field-editor",
            allowed=allowed_characters(self.spec),
        )

    def hint(self) -> str:
        """The editor's placeholder: what an empty value means, else the allowed range.

        A key that does not apply and holds nothing reads "none".  A key that
        only one bridge.model reads is nullable for the other model's sake
        alone: where it applies it is required, so it shows what it takes.
        """
        if self.note and self.value in (None, ""):
            return "none"
        if key_applies(self.key, "fe") != key_applies(self.key, "modal"):
            return self.spec.range_text().removesuffix(" or null")
        if self.spec.nullable and self.spec.null_means:
            return f"empty: {self.spec.null_means}"
        return self.spec.range_text()

    def show_error(self, message: str) -> None:
        """Mark the field with `message` (empty: valid); nothing is redrawn if it is shown."""
        if message == self.error:
            return
        self.error = message
        self.set_class(bool(message), "-invalid")
        error = self.query_one(".field-error", Static)
        error.update(error_text(self.key, self.spec, self.value, message))
        error.display = bool(message)
        self.set_editable()

    def show_unused(self, note: str, fixable: bool = False) -> None:
        """Mark the field as not applying, saying why (`note`; empty: it applies).

        `fixable`: its block holds a wrong value, so that the field stays editable
        (`set_editable`).
        """
        if (note, fixable) == (self.note, self.fixable):
            return
        self.fixable = fixable
        if note != self.note:
            self.note = note
            self.set_class(bool(note), "-unused")
            shown = self.query_one(".field-note", Static)
            shown.update(note)
            shown.display = bool(note)
        self.set_editable()

    def set_editable(self) -> None:
        """Disable the editor of a key that does not apply, unless a value is wrong.

        A wrong value of an unused key still blocks the analyses (the session
        is validated whole): it stays editable, so that it can be put right;
        so do the other keys of its block (`fixable`), which may be the ones to
        empty (`drop_emptied_block`).
        """
        wrong = bool(self.error) or self.fixable
        editor = self.query_one(".field-editor")
        editor.disabled = bool(self.note) and not wrong
        if isinstance(editor, Input):
            editor.placeholder = self.hint()


def field_marks(problems: dict[str, str], keys: set[str]) -> dict[str, str]:
    """The message each form field shows, from the session's problems by key path.

    A problem on a block (``section``) marks the fields of the block; a
    cross-field problem also marks every other field whose key its message
    names (``flaps.count`` ... ``bridge.element_length``), with the key it is
    reported on.  Every problem also stays in the #validity banner.
    """
    marks: dict[str, str] = {}
    for path, message in problems.items():
        if path in keys:
            marks.setdefault(path, message)
        elif path:
            for key in keys:
                if key.startswith(path + "."):
                    marks.setdefault(key, f"{path}: {message}")
        for key in keys:
            if key != path and re.search(rf"(?<![\w.]){re.escape(key)}(?![\w])", message):
                marks.setdefault(key, f"{path}: {message}" if path else message)
    return marks


class FormEditing:
    """Editing the session in the forms (mixed into the app)."""

    _results_timer: Timer | None = None  # the result views follow when it fires
    _validity_text: str | None = None  # the #validity banner's text now

    # ---- editing and validation

    def on_input_changed(self, event: Input.Changed) -> None:
        self.edited(event, committed=False)

    def on_select_changed(self, event: Select.Changed) -> None:
        self.edited(event)

    def on_checkbox_changed(self, event: Checkbox.Changed) -> None:
        self.edited(event)

    def on_input_submitted(self, event: Input.Submitted) -> None:
        if field_of(event.input) is not None:
            self.results_now()

    def on_input_blurred(self, event: Input.Blurred) -> None:
        if field_of(event.input) is not None and self._results_timer is not None:
            self.results_now()

    def edited(
        self, event: Input.Changed | Select.Changed | Checkbox.Changed, committed: bool = True
    ) -> None:
        """Put an edit into the session, mark the fields; the result views follow.

        `committed`: a choice or a checkbox; typed text is not committed until
        enter, leaving the field or a pause (`RESULTS_DELAY_S`).
        """
        field = field_of(event.control)
        if field is None:
            return
        raw = event.value
        if isinstance(event, Select.Changed) and raw is Select.NULL:
            raw = None  # "none": the choice of a block left out (`ParamField.editor`)
        value = (
            field.spec.parse_text(raw)
            if isinstance(raw, str)
            and field.spec.kind
            not in (
                "choice",
                "str",
            )
            else raw
        )
        if field.spec.kind == "str" and field.spec.nullable and not str(raw).strip():
            value = None
        shown = list(field.value) if isinstance(field.value, tuple) else field.value
        if value == shown:
            return  # the editor announcing its own initial value, not an edit
        field.value = value
        if field.key.startswith("section.") and not isinstance(self.data.get("section"), dict):
            self.data["section"] = {}
        set_path(self.data, field.key, value)
        drop_emptied_block(self.data, field.key)
        self.dirty = True
        self.revalidate()
        if committed:
            self.results_now()
        else:
            self.results_later()
        self.schedule_recovery()

    def results_later(self) -> None:
        """Redraw the result views once typing has paused for `RESULTS_DELAY_S`."""
        if self._results_timer is not None:
            self._results_timer.stop()
        self._results_timer = self.set_timer(RESULTS_DELAY_S, self.results_now)

    def results_now(self) -> None:
        """Redraw the result views (their OUT OF DATE marks) for the session as it is."""
        if self._results_timer is not None:
            self._results_timer.stop()
            self._results_timer = None
        if self.screen_stack:  # (not while the app is closing: its views are gone)
            self.show_results()

    def revalidate(self) -> Session | None:
        """Validate the whole session and mark the fields whose problem changed."""
        try:
            session = validate(self.data)
            if self.path is not None:
                set_origin(session, self.path.parent)
            self.problems = {}
        except InputError as exc:
            session = None
            self.problems = {p.path: p.message for p in exc.problems}
        # (a walk by type: a CSS query over the whole app costs about 20 ms)
        fields = {field.key: field for field in self.base.walk_children(ParamField)}
        marks = field_marks(self.problems, set(fields))
        # The optional blocks with a wrong value: only valid whole (`drop_emptied_block`).
        troubled = {
            block
            for block in OPTIONAL_BLOCKS
            for path in self.problems
            if path == block or path.startswith(block + ".")
        }
        for key, field in fields.items():
            field.show_error(marks.get(key, ""))
            field.show_unused(unused_note(key, self.data), key.rpartition(".")[0] in troubled)
        banner = self.base.query_one("#validity", Static)
        if self.problems:
            listed = "; ".join(
                f"{k}: {m.removeprefix(f'{k}: ')}" if k else m
                for k, m in list(self.problems.items())[:3]
            )
            text = f"{len(self.problems)} invalid field(s), analyses blocked: {listed}"
        else:
            text = "All parameters valid."
        if text != self._validity_text:  # an update lays the tab out again
            self._validity_text = text
            banner.update(text)
            banner.set_class(bool(self.problems), "-stale")
        self.update_title()
        return session

    def update_title(self) -> None:
        name = plain(self.data.get("name", "untitled"))
        self.title = f"flaptui - {name}{' *' if self.dirty else ''}"
        self.sub_title = plain(self.path) if self.path else "not saved yet"


def field_of(widget: Any) -> ParamField | None:
    """The form field an editor belongs to (None: another input, e.g. the Study tab's)."""
    return next((a for a in widget.ancestors if isinstance(a, ParamField)), None)
