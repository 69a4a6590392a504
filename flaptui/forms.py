"""The parameter forms: one field per declared parameter, validated as you type.

`ParamField` is one parameter (label with unit, editor, inline error);
`FormEditing` is the part of `flaptui.app.FlaptuiApp` that turns edits in
the forms into session data and marks every field with its problem.
"""

from __future__ import annotations

import copy
from typing import Any

from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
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
    set_origin,
    set_path,
    validate,
)
from flaptui.screens import plain

#: Form tabs: title and the key prefixes they hold.
FORM_GROUPS = [
    ("Bridge", "bridge", ("bridge.girder.", "bridge.cables.")),
    ("Girder", "bridge.girder", ()),
    ("Cables", "bridge.cables", ()),
    ("Section", "section", ()),
    ("Aero", "aero", ()),
    ("Flaps", "flaps", ()),
    ("Analysis", "analysis", ()),
    ("Control", "control", ()),
    ("Simulation", "simulation", ()),
]


# --------------------------------------------------------------------------
# Form fields
# --------------------------------------------------------------------------


def value_text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, list | tuple):
        return ", ".join(f"{v:g}" for v in value)
    if isinstance(value, float):
        return f"{value:g}"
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


class ParamField(Vertical):
    """One parameter: label with unit, an editor and its inline error."""

    DEFAULT_CSS = """
    ParamField { height: auto; margin: 0 0 0 0; }
    ParamField > Horizontal { height: auto; }
    ParamField .field-label { width: 2fr; color: $text-muted; }
    ParamField .field-editor { width: 1fr; }
    ParamField .field-error { color: $error; height: auto; }
    ParamField.-invalid Input { background: $error 40%; }
    """

    def __init__(self, key: str, spec: Spec, value: Any) -> None:
        super().__init__(id="field-" + key.replace(".", "-"))
        self.key, self.spec, self.value = key, spec, value

    def compose(self) -> ComposeResult:
        name = self.key.split(".")[-1]
        unit = f" ({self.spec.unit})" if self.spec.unit else ""
        with Horizontal():
            yield Label(f"{name}{unit}: {self.spec.doc}", classes="field-label", markup=False)
            yield self.editor()
        yield Static("", classes="field-error", markup=False)

    def editor(self) -> Input | Select | Checkbox:
        if self.spec.kind == "choice":
            return Select(
                [(c, c) for c in self.spec.choices],
                value=self.value if self.value in self.spec.choices else self.spec.choices[0],
                allow_blank=False,
                compact=True,
                classes="field-editor",
            )
        if self.spec.kind == "bool":
            return Checkbox("", value=bool(self.value), compact=True, classes="field-editor")
        hint = self.spec.range_text()
        if self.spec.nullable and self.spec.null_means:
            hint = f"empty: {self.spec.null_means}"
        return Input(
            value=value_text(self.value), placeholder=hint, compact=True, classes="field-editor"
        )

    def show_error(self, message: str) -> None:
        self.set_class(bool(message), "-invalid")
        text = f"{message} (allowed: {self.spec.range_text()})" if message else ""
        error = self.query_one(".field-error", Static)
        error.update(text)
        error.display = bool(message)


class FormEditing:
    """Editing the session in the forms (mixed into the app)."""

    # ---- editing and validation

    def on_input_changed(self, event: Input.Changed) -> None:
        self.edited(event)

    def on_select_changed(self, event: Select.Changed) -> None:
        self.edited(event)

    def on_checkbox_changed(self, event: Checkbox.Changed) -> None:
        self.edited(event)

    def edited(self, event: Input.Changed | Select.Changed | Checkbox.Changed) -> None:
        field = next((a for a in event.control.ancestors if isinstance(a, ParamField)), None)
        if field is None:
            return
        raw = event.value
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
        self.dirty = True
        self.revalidate()
        self.show_results()
        self.schedule_recovery()

    def revalidate(self) -> Session | None:
        """Validate the whole session and mark every field with its problem."""
        try:
            session = validate(self.data)
            if self.path is not None:
                set_origin(session, self.path.parent)
            self.problems = {}
        except InputError as exc:
            session = None
            self.problems = {p.path: p.message for p in exc.problems}
        for field in self.base.query(ParamField):
            field.show_error(self.problems.get(field.key, ""))
        banner = self.base.query_one("#validity", Static)
        if self.problems:
            listed = "; ".join(f"{k}: {m}" for k, m in list(self.problems.items())[:3])
            banner.update(f"{len(self.problems)} invalid field(s), analyses blocked: {listed}")
            banner.add_class("-stale")
        else:
            banner.update("All parameters valid.")
            banner.remove_class("-stale")
        self.update_title()
        return session

    def update_title(self) -> None:
        name = plain(self.data.get("name", "untitled"))
        self.title = f"flaptui - {name}{' *' if self.dirty else ''}"
        self.sub_title = plain(self.path) if self.path else "not saved yet"
