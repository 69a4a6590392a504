"""The results file of a study: one JSON record per line, appended as points finish.

Each record is appended with one ``os.write`` to a file opened with
``O_APPEND`` and fsynced (`append_record`), so a killed study loses only the
points that were running; a truncated last line is skipped by `read_records`
and cut off by a resume.  `ResultsFile` holds the file locked (``flock``)
against a second study.  `load_study` reads a study's records back, running
nothing; `is_final` says which records a resume keeps.  Format:
``docs/studies.md``, "The results file".
"""

from __future__ import annotations

import json
import logging
import os
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from core.errors import InputError
from core.study.grid import Point
from core.study.plan import plan_study
from core.study.point import RETRY_KINDS

log = logging.getLogger(__name__)


def default_results_path(session_path: str | os.PathLike[str]) -> Path:
    """``<session stem>.study.jsonl`` next to the session file.

    A bundled session (``great-belt``) lives inside the installed package,
    which may not be writable: its results go to the current folder instead.
    """
    from core.session import bundled_folder

    path = Path(session_path)
    folder = path.parent
    try:
        if folder.resolve() == bundled_folder().resolve():
            folder = Path.cwd()
    except OSError:
        pass
    return folder / f"{path.stem}.study.jsonl"


def record_line(record: Mapping[str, Any]) -> bytes:
    """One record as one line of JSON (no NaN), newline-terminated."""
    return (json.dumps(record, allow_nan=False, separators=(",", ":")) + "\n").encode()


def append_record(fd: int, record: Mapping[str, Any]) -> None:
    """Append one record to a results file opened with ``O_APPEND``, then fsync.

    The whole line goes in one ``os.write`` (the rest, in the rare case of a
    short write, in further writes); a crash mid-line leaves a truncated last
    line, which `read_records` ignores and a resume cuts off.
    """
    data = record_line(record)
    written = os.write(fd, data)
    while written < len(data):  # short write (disk full, signal): finish the line
        written += os.write(fd, data[written:])
    os.fsync(fd)


def read_records(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Every complete record of a results file, in file order.

    A missing file has no records.  A truncated last line (no newline: the
    writer was killed mid-write) and any line that is not a JSON object are
    skipped.  Several records may share a fingerprint (a retried point); see
    `latest_records`.
    """
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        return []
    lines = raw.split(b"\n")
    if lines and lines[-1] != b"":
        lines = lines[:-1]  # no newline at the end: an interrupted write
    out = []
    for line in lines:
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except (UnicodeDecodeError, ValueError):
            log.warning("%s: skipped a line that is not JSON", path)
            continue
        if isinstance(record, dict):
            out.append(record)
    return out


def latest_records(records: Iterable[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """The last record of each fingerprint (file order): a retry replaces a failure."""
    out: dict[str, dict[str, Any]] = {}
    for record in records:
        fp = record.get("fingerprint")
        if isinstance(fp, str):
            out[fp] = dict(record)
    return out


def is_final(record: Mapping[str, Any], *, retry_failed: bool = False) -> bool:
    """Whether a resume keeps this record (ok, or failed for a reason of the point)."""
    if record.get("status") == "ok":
        return True
    if record.get("status") != "failed" or retry_failed:
        return False
    return record.get("error_kind") not in RETRY_KINDS


class ResultsFile:
    """A results file held open for appending, locked against a second study."""

    def __init__(self, path: str | os.PathLike[str], *, fresh: bool):
        """Open and lock ``path``; a ``fresh`` file is emptied by `begin`, not here.

        So a study that fails before it starts (an unreachable scheduler)
        leaves the previous results in place.
        """
        self.path = Path(path)
        self.fresh = fresh
        if self.path.is_dir():
            raise InputError(f"{self.path}: is a directory")
        if not self.path.parent.is_dir():
            raise InputError(f"{self.path.parent}: no such folder")
        self.fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            self._lock()
            if not fresh:
                self._cut_partial_line()
                os.fsync(self.fd)
        except BaseException:
            os.close(self.fd)
            raise

    def begin(self) -> None:
        """Empty a fresh file (once), just before the first point runs."""
        if self.fresh:
            os.ftruncate(self.fd, 0)
            os.fsync(self.fd)
            self.fresh = False

    def _lock(self) -> None:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise InputError(
                f"{self.path}: in use by another running study (use another out_path)"
            ) from None

    def _cut_partial_line(self) -> None:
        """Drop an unterminated last line so the next record starts on its own line."""
        size = os.fstat(self.fd).st_size
        if size == 0:
            return
        with open(self.path, "rb") as handle:
            end = size
            while end > 0:
                start = max(0, end - 65536)
                handle.seek(start)
                chunk = handle.read(end - start)
                if start + len(chunk) == size and chunk.endswith(b"\n"):
                    return
                cut = chunk.rfind(b"\n")
                if cut >= 0:
                    os.ftruncate(self.fd, start + cut + 1)
                    return
                end = start
        os.ftruncate(self.fd, 0)

    def append(self, record: Mapping[str, Any]) -> None:
        self.begin()
        append_record(self.fd, record)

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)  # releases the lock
            self.fd = -1

    def __enter__(self) -> ResultsFile:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass
class StudyResult:
    """A study's records (`run_study`, `load_study`).

    Attributes
    ----------
    points : list of dict
        One record per grid point that has one, in grid order, each with its
        ``index`` and ``params`` in this grid (see `run_point`).
    varied : list of str
        The varied keys, in the order of the variations.
    fingerprint : str
        `study_fingerprint`.
    total : int
        Grid points.
    settings : dict
        The normalised study settings.
    results_file : str or None
        The results file.
    pending : list of dict
        ``params`` of the points without a record (cancelled study).
    reused : int
        Records taken from the results file (resume).
    computed : int
        Records computed by this run.
    cancelled : bool
        The run stopped on ``cancel`` before every point was done.
    elapsed_s : float
        Wall time of the run (s).
    mode : str
        ``"direct"`` (a loop in this process), ``"dask"`` or ``"file"`` (`load_study`).
    scheduler : str or None
        Address of the Dask scheduler used.
    workers : int
        Worker threads of the cluster when the study started.
    notes : list of str
        Warnings about the workers (another engine version, BLAS threads).
    """

    points: list[dict[str, Any]]
    varied: list[str]
    fingerprint: str
    total: int
    settings: dict[str, Any]
    results_file: str | None = None
    pending: list[dict[str, Any]] = field(default_factory=list)
    reused: int = 0
    computed: int = 0
    cancelled: bool = False
    elapsed_s: float = 0.0
    mode: str = "direct"
    scheduler: str | None = None
    workers: int = 0
    notes: list[str] = field(default_factory=list)

    @property
    def done(self) -> int:
        return len(self.points)

    @property
    def failed(self) -> int:
        return sum(1 for p in self.points if p.get("status") != "ok")

    @property
    def complete(self) -> bool:
        return not self.pending

    def to_dict(self) -> dict[str, Any]:
        return {
            "points": self.points,
            "varied": self.varied,
            "fingerprint": self.fingerprint,
            "total": self.total,
            "done": self.done,
            "failed": self.failed,
            "complete": self.complete,
            "cancelled": self.cancelled,
            "pending": self.pending,
            "reused": self.reused,
            "computed": self.computed,
            "settings": self.settings,
            "results_file": self.results_file,
            "elapsed_s": round(self.elapsed_s, 3),
            "mode": self.mode,
            "scheduler": self.scheduler,
            "workers": self.workers,
            "notes": self.notes,
        }


def placed(record: Mapping[str, Any], point: Point) -> dict[str, Any]:
    """A record with its position in this grid (a reused record may come from another)."""
    rest = {k: v for k, v in record.items() if k not in ("index", "params")}
    return {"index": point.index, "params": dict(point.params), **rest}


def load_study(
    base_data: Mapping[str, Any],
    varies: Iterable[str | tuple[str, Sequence[Any]]],
    settings: Mapping[str, Any] | None = None,
    *,
    out_path: str | os.PathLike[str],
) -> StudyResult:
    """The records a results file holds for a study, running nothing."""
    start = time.perf_counter()
    plan = plan_study(base_data, varies, settings)
    known = latest_records(read_records(out_path))
    result = StudyResult(
        points=[],
        varied=plan.varied,
        fingerprint=plan.fingerprint,
        total=len(plan.points),
        settings=plan.settings,
        results_file=str(out_path),
        mode="file",
    )
    for point, fp in zip(plan.points, plan.fingerprints, strict=True):
        if fp in known:
            result.points.append(placed(known[fp], point))
        else:
            result.pending.append(dict(point.params))
    result.reused = len(result.points)
    result.elapsed_s = time.perf_counter() - start
    return result
