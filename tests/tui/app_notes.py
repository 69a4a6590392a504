"""What the app tells the user, recorded for the tests (shared by the app's test files)."""

from __future__ import annotations


def listen(app) -> list[tuple[str, str]]:
    """Every notification the app shows, as (text, severity)."""
    notes: list[tuple[str, str]] = []
    show = app.notify

    def record(message, **options):
        notes.append((str(message), options.get("severity", "information")))
        show(message, **options)

    app.notify = record
    return notes
