"""Progress reports and cancellation, shared by every long computation.

A long engine function takes ``progress`` (a callable
``progress(done, total, message)``, or ``None``) and ``cancel`` (a
`threading.Event`, or ``None``); it calls `check_cancel` between steps so a
face can stop it and keep what was done before.

Progress is honest: ``total`` is the whole job's, the same in every call,
``done`` never decreases and reaches ``total`` only in the last call.  A job
of several phases (a sweep, then a refinement; an open-loop analysis, then a
design per speed) reports through `Phases`: each phase gets a share of the
total in proportion to its estimated cost (the modules state the measured
costs their estimates come from), and a phase's own ``progress(done, total,
text)`` is mapped into its share by `Phases.part`.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable

from core.errors import Cancelled

#: ``progress(done, total, message)``: called after each step of a long run.
Progress = Callable[[int, int, str], None]

#: Units of a `Phases` total per second of estimated cost (1 unit = 1 ms).
UNITS_PER_SECOND = 1000


def check_cancel(cancel: threading.Event | None, message: str = "cancelled") -> None:
    """Raise `Cancelled` (with `message`) if the run was asked to stop."""
    if cancel is not None and cancel.is_set():
        raise Cancelled(message)


class Phases:
    """One job's progress over phases of estimated cost.

    Parameters
    ----------
    progress
        The job's callback, or ``None`` (then every method does nothing).
    costs
        ``(name, seconds)`` of each phase in the order they run: the estimated
        cost that sizes the phase's share of the total.  A phase of cost 0
        (skipped work) gets no share.

    The total, ``sum(costs) * UNITS_PER_SECOND`` rounded, is the same in every
    call; ``done`` never decreases and stays below the total until `finish`,
    which the job calls once, last.
    """

    def __init__(self, progress: Progress | None, costs: Iterable[tuple[str, float]]):
        self.progress = progress
        self._start: dict[str, int] = {}
        self._width: dict[str, int] = {}
        at = 0
        for name, seconds in costs:
            width = max(1, round(seconds * UNITS_PER_SECOND)) if seconds > 0 else 0
            self._start[name], self._width[name] = at, width
            at += width
        self.total = max(at, 1)
        self.done = 0
        self._finished = False

    def report(self, name: str, done: float, steps: float, text: str) -> None:
        """Phase `name` has done `done` of its `steps` (any positive scale)."""
        if self.progress is None:
            return
        share = min(max(done / steps, 0.0), 1.0) if steps > 0 else 1.0
        value = self._start[name] + int(self._width[name] * share)
        # below the total until finish(): "full" means the whole job is done
        self.done = max(self.done, min(value, self.total - 1))
        self.progress(self.done, self.total, text)

    def part(self, name: str, prefix: str = "") -> Progress | None:
        """A callback for phase `name`'s own ``progress(done, total, text)``: its
        counts are mapped into the phase's share, its text gets `prefix`."""
        if self.progress is None:
            return None

        def report(done: int, total: int, text: str) -> None:
            self.report(name, done, total, prefix + text)

        return report

    def finish(self, text: str = "done") -> None:
        """The job is done: report ``(total, total, text)`` (once)."""
        if self.progress is None or self._finished:
            return
        self._finished = True
        self.done = self.total
        self.progress(self.total, self.total, text)
