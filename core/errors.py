"""Exceptions the engine raises; every face turns them into a clear message.

`InputError` covers bad parameters and bad files (the CLI exits with code 2);
`NumericalError` covers a computation that has no valid answer (no stabilising
controller, Riccati failure, no crossing found); `Cancelled` ends a long run on
request.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Problem:
    """One thing wrong with an input, located by its dotted key path."""

    path: str
    message: str

    def __str__(self) -> str:
        return f"{self.path}: {self.message}" if self.path else self.message


class InputError(ValueError):
    """Invalid parameters or an unreadable session; lists every problem found."""

    def __init__(self, problems: list[Problem] | Problem | str):
        if isinstance(problems, str):
            problems = [Problem("", problems)]
        elif isinstance(problems, Problem):
            problems = [problems]
        self.problems: list[Problem] = list(problems)
        super().__init__("\n".join(str(p) for p in self.problems))

    @property
    def paths(self) -> list[str]:
        return [p.path for p in self.problems]


class NumericalError(RuntimeError):
    """A computation that has no valid answer; the message says which and why."""


class Cancelled(RuntimeError):
    """A long run stopped because its cancel event was set."""


class WriteFailed(RuntimeError, OSError):
    """The file was not written; the old one is intact.

    Raised by the atomic writer (`core.atomic`) when the operating system
    refuses the write (disk full, quota, read-only folder or file system):
    the temporary file is removed and the previous file, if any, is left as
    it was. The message is one line that names the path and the cause; the
    faces report it with exit code 1. It is also an `OSError`, so callers
    that already catch `OSError` around a write keep working.
    """

    def __init__(self, path: str, cause: str, existed: bool = True):
        self.path = path
        self.cause = cause
        tail = "; the previous file is unchanged" if existed else ""
        self.existed = existed
        super().__init__(f"{path}: not written ({cause}){tail}")

    def __reduce__(self):  # picklable (Dask workers send exceptions back)
        return (type(self), (self.path, self.cause, self.existed))
