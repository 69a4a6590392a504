"""Steps the app's tests share while driving it with Textual's Pilot."""

from __future__ import annotations


async def settle(app, pilot) -> None:
    """Wait until the app's workers are done and the screen has caught up."""
    await app.workers.wait_for_complete()
    await pilot.pause()
    await pilot.pause()
