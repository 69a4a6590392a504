"""The key table of `docs/sessions.md`, generated from the declarations.

``python -m core.session.reference`` prints it (a test fails when the page is
stale).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import MISSING

from core.session.session import Session
from core.session.spec import Params, Spec, field_default, join_key


def reference_rows(cls: type[Params] = Session) -> list[tuple[str, str, str, str, str]]:
    """Rows ``(key, unit, default, allowed, description)`` of every leaf key."""
    rows = []
    listed = cls.list_spec()
    if listed is not None:  # the block as a whole also takes a list (or its texts)
        allowed = f"{cls.shorthand}, or the keys below"
        rows.append((cls.path, listed.unit, "", allowed, (cls.__doc__ or "").splitlines()[0]))
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if f.metadata.get("internal"):
            continue
        if "block" in f.metadata:
            rows.extend(reference_rows(f.metadata["block"]))
            continue
        key = join_key(cls.path, f.name)
        if "spec" not in f.metadata:
            rows.append((key, "", "{}", "object", "stored results (see below)"))
            continue
        spec: Spec = f.metadata["spec"]
        default = field_default(cls, f.name)
        shown = "required" if default is MISSING else json.dumps(default)
        doc = spec.doc + (f"; null: {spec.null_means}" if spec.null_means else "")
        rows.append((key, spec.unit, shown, spec.range_text(), doc))
    return rows


def reference_markdown() -> str:
    """The key table of `docs/sessions.md`, generated from the declarations."""
    lines = [
        "| key | unit | default | allowed | meaning |",
        "| --- | --- | --- | --- | --- |",
    ]
    for key, unit, default, allowed, doc in reference_rows():
        lines.append(f"| `{key}` | {unit} | {default} | {allowed} | {doc} |")
    return "\n".join(lines) + "\n"


__all__ = [
    "reference_markdown",
    "reference_rows",
]


if __name__ == "__main__":  # regenerate the key table of docs/sessions.md
    print(reference_markdown(), end="")
