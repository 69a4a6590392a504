"""The table of every job's request fields, for ``docs/architecture.md``.

``python -m core.jobs.reference`` prints it; a test fails when the page is stale.
"""

from __future__ import annotations

from core.jobs.registry import JOBS
from core.session import Spec, resolve_block_type


def _allowed(key: str | None, spec: Spec | None) -> str:
    if key is None:
        return spec.range_text()
    target = resolve_block_type(key)
    return target.range_text() if isinstance(target, Spec) else target.shorthand


def request_rows() -> list[tuple[str, str, str, str, str]]:
    """``(command, field, session key, allowed values, meaning)`` for every request field."""
    rows = []
    for job in JOBS.values():
        for name, meta in job.request.fields().items():
            key = meta["key"]
            allowed = _allowed(key, meta["spec"])
            rows.append((job.command, name, f"`{key}`" if key else "", allowed, meta["doc"]))
    return rows


def request_markdown() -> str:
    """The Markdown table of `request_rows` (``|`` in a cell escaped)."""
    lines = [
        "| command | request field | session key | allowed | meaning |",
        "| --- | --- | --- | --- | --- |",
    ]
    for row in request_rows():
        lines.append("| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(request_markdown(), end="")
