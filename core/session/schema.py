"""The JSON Schema of a session file (`json_schema`, shown by ``flaptui schema``) and
the look-up of a dotted key among the declarations (`resolve_block_type`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import MISSING
from typing import Any

from core.session.session import FORMAT_NAME, FORMAT_VERSION, Session
from core.session.spec import Params, Spec, field_default


def _spec_schema(spec: Spec, default: Any) -> dict[str, Any]:
    bounds = {
        "exclusiveMinimum": spec.gt,
        "minimum": spec.ge,
        "exclusiveMaximum": spec.lt,
        "maximum": spec.le,
    }
    bounds = {k: v for k, v in bounds.items() if v is not None}
    if spec.kind in ("float", "int"):
        schema: dict[str, Any] = {
            "type": "number" if spec.kind == "float" else "integer",
            **bounds,
        }
    elif spec.kind == "bool":
        schema = {"type": "boolean"}
    elif spec.kind == "choice":
        schema = {"type": "string", "enum": list(spec.choices)}
    elif spec.kind == "str":
        schema = {"type": "string", "minLength": 1}
    else:
        schema = {"type": "array", "items": {"type": "number", **bounds}}
        if spec.lengths:
            schema["minItems"] = min(spec.lengths)
            schema["maxItems"] = max(spec.lengths)
    if spec.nullable:
        schema = {"anyOf": [schema, {"type": "null"}]}
    description = spec.doc + (f" [{spec.unit}]" if spec.unit else "")
    if spec.null_means:
        description += f"; null: {spec.null_means}"
    schema["description"] = description
    if default is not MISSING:
        schema["default"] = default
    return schema


def _block_schema(cls: type[Params]) -> dict[str, Any]:
    properties: dict[str, Any] = {}
    required: list[str] = []
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        default = field_default(cls, f.name)
        if "spec" in f.metadata:
            properties[f.name] = _spec_schema(f.metadata["spec"], default)
        elif "block" in f.metadata:
            sub = _block_schema(f.metadata["block"])
            if f.metadata.get("optional"):
                sub = {"anyOf": [sub, {"type": "null"}], "description": sub["description"]}
            properties[f.name] = sub
        else:
            properties[f.name] = {
                "type": "object",
                "description": "stored results, one entry per action, with their fingerprint",
            }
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
    conditions = getattr(cls, "schema_conditions", None)
    if conditions is not None:  # keys required by the value of another (bridge.model)
        schema |= conditions()
    return schema


def json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a session file."""
    schema = _block_schema(Session)
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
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
    "json_schema",
    "resolve_block_type",
]
