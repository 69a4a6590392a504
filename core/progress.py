"""Progress reports and cancellation, shared by every long computation.

A long engine function takes ``progress`` (a callable
``progress(done, total, message)``, or ``None``) and ``cancel`` (a
`threading.Event`, or ``None``); it calls `check_cancel` between steps so a
face can stop it and keep what was done before.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from core.errors import Cancelled

#: ``progress(done, total, message)``: called after each step of a long run.
Progress = Callable[[int, int, str], None]


def check_cancel(cancel: threading.Event | None) -> None:
    """Raise `Cancelled` if the run was asked to stop."""
    if cancel is not None and cancel.is_set():
        raise Cancelled("cancelled")
