"""The JSON Schema of a session file (`json_schema`, shown by ``flaptui schema``) and
the look-up of a dotted key among the declarations (`resolve_block_type`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import MISSING
from typing import Any

from core.session.session import FORMAT_NAME, FORMAT_VERSION, PROVENANCE_TYPES, Session
from core.session.spec import Params, Spec, field_default

#: The stable address of the schema of one format version (``$id``).
SCHEMA_ID = "https://flaptui.example/schema/session-v{version}.json"

#: The JSON type of each Python type a stored result's provenance may hold.
_JSON_TYPES = {str: "string", int: "number", float: "number", dict: "object"}


def _bounds(spec: Spec) -> dict[str, Any]:
    bounds = {
        "exclusiveMinimum": spec.gt,
        "minimum": spec.ge,
        "exclusiveMaximum": spec.lt,
        "maximum": spec.le,
    }
    return {k: v for k, v in bounds.items() if v is not None}


def _list_schema(spec: Spec) -> dict[str, Any]:
    """A ``"floats"`` `Spec` as an array schema: item type and bounds, counts, distinctness."""
    item = "integer" if spec.whole else "number"  # 5.0 is an integer to JSON Schema too
    schema: dict[str, Any] = {"type": "array", "items": {"type": item, **_bounds(spec)}}
    if len(spec.lengths) == 1:
        schema["minItems"] = schema["maxItems"] = spec.lengths[0]
    elif spec.lengths:  # e.g. 1 or 3 spans: each length exactly, not the interval
        schema["anyOf"] = [{"minItems": n, "maxItems": n} for n in spec.lengths]
    if spec.min_items:
        schema["minItems"] = spec.min_items
    if spec.max_items is not None:
        schema["maxItems"] = spec.max_items
    if spec.unique:
        schema["uniqueItems"] = True
    return schema


def _spec_schema(spec: Spec, default: Any) -> dict[str, Any]:
    """One leaf key's schema: the same rules as `Spec.check`, the unit as ``"unit"``."""
    if spec.kind in ("float", "int"):
        schema: dict[str, Any] = {
            "type": "number" if spec.kind == "float" else "integer",
            **_bounds(spec),
        }
    elif spec.kind == "bool":
        schema = {"type": "boolean"}
    elif spec.kind == "choice":
        schema = {"type": "string", "enum": list(spec.choices)}
    elif spec.kind == "str":
        schema = {"type": "string", "pattern": r"\S"}  # not blank, as Spec.check's strip()
    else:
        schema = _list_schema(spec)
    if spec.nullable:
        schema = {"anyOf": [schema, {"type": "null"}]}
    description = spec.doc + (f" [{spec.unit}]" if spec.unit else "")
    if spec.null_means:
        description += f"; null: {spec.null_means}"
    schema["description"] = description
    if spec.unit:
        schema["unit"] = spec.unit  # machine-readable; validators ignore unknown keywords
    if default is not MISSING:
        schema["default"] = default
    return schema


def _results_schema() -> dict[str, Any]:
    """``results``: what `clean_results` keeps (a record with a ``data`` object and
    typed provenance, `PROVENANCE_TYPES`); a record the schema refuses is dropped on load."""
    provenance = {
        key: {"type": [_JSON_TYPES[types[0]], "null"]} for key, types in PROVENANCE_TYPES.items()
    }
    return {
        "type": "object",
        "description": "stored results, one entry per action, with their fingerprint",
        "additionalProperties": {
            "type": "object",
            "required": ["data"],
            "properties": {"data": {"type": "object"}, **provenance},
        },
        "default": {},
    }


def _block_schema(cls: type[Params]) -> dict[str, Any]:
    properties: dict[str, Any] = {}
    required: list[str] = []
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if f.metadata.get("internal"):
            continue
        default = field_default(cls, f.name)
        if "spec" in f.metadata:
            properties[f.name] = _spec_schema(f.metadata["spec"], default)
        elif "block" in f.metadata:
            sub = _block_schema(f.metadata["block"])
            if f.metadata.get("optional"):
                sub = {"anyOf": [sub, {"type": "null"}], "description": sub["description"]}
            properties[f.name] = sub
        else:
            properties[f.name] = _results_schema()
        if default is MISSING:
            required.append(f.name)
    doc = (cls.__doc__ or "").strip().splitlines()[0]
    schema: dict[str, Any] = {
        "type": "object",
        "description": doc,
        "properties": properties,
        "additionalProperties": False,
    }
    if required:
        schema["required"] = required
    conditions = cls.schema_conditions()  # keys one value requires (bridge.model, ...)
    if len(conditions) == 1:
        schema |= conditions[0]
    elif conditions:
        schema["allOf"] = conditions
    return _with_other_forms(cls, schema)


def _with_other_forms(cls: type[Params], schema: dict[str, Any]) -> dict[str, Any]:
    """The block's object schema, or it and the texts and list the block also takes."""
    forms = [{"type": "string", "pattern": pattern} for pattern in cls.text_patterns]
    listed = cls.list_spec()
    if listed is not None:
        forms.append(_list_schema(listed))
    if not forms:
        return schema
    return {"anyOf": [schema, *forms], "description": schema["description"]}


def json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a session file of the current format version.

    Each leaf key with a unit carries it as the keyword ``"unit"`` (``"m/s"``);
    ``$id`` names the format version (`SCHEMA_ID`).
    """
    schema = _block_schema(Session)
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": SCHEMA_ID.format(version=FORMAT_VERSION),
        "title": f"{FORMAT_NAME} version {FORMAT_VERSION}",
        **schema,
    }


def resolve_block_type(path: str) -> Spec | type[Params] | None:
    """The `Spec` (leaf) or block class at a dotted path, or None if unknown."""
    cls: type[Params] = Session
    parts = path.split(".")
    for i, part in enumerate(parts):
        fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        f = fields.get(part)
        if f is None:
            return None
        if "spec" in f.metadata:
            return f.metadata["spec"] if i == len(parts) - 1 else None
        if "block" in f.metadata:
            cls = f.metadata["block"]
            continue
        return None
    return cls


__all__ = [
    "SCHEMA_ID",
    "json_schema",
    "resolve_block_type",
]
