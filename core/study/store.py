"""The results file of a study: one JSON record per line, appended as points finish.

Each record is appended with one ``os.write`` to a file opened with
``O_APPEND`` and fsynced (`append_record`), so a killed study loses only the
points that were running; a truncated last line is skipped by `read_records`
and cut off by a resume.  `ResultsFile` holds the file locked (``flock``)
against a second study and, asked to overwrite, keeps the old file as a dated
backup (`backup_path`) before it starts afresh; `survey` says what a file
holds (finished points, lines that are no records) so that `run_study` never
empties finished records without being told to.  `load_study` reads a
study's records back, running nothing; `is_final` says which records a resume
keeps.  Format: ``docs/studies.md``, "The results file".
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import stat
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from core.errors import InputError, WriteFailed
from core.result import Result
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


def is_record(item: Any) -> bool:
    """Whether a parsed line is a study record (an object with a text ``fingerprint``)."""
    return isinstance(item, dict) and isinstance(item.get("fingerprint"), str)


@dataclass(frozen=True)
class FileSurvey:
    """What a results file holds (`survey`).

    Attributes
    ----------
    size : int
        Bytes (0 for a missing file).
    records : list of dict
        Every study record, in file order.
    finished : int
        Points with a final record (`is_final`, latest record of each
        fingerprint): what a fresh start would lose.
    foreign : int
        Complete lines that are neither blank nor a study record (the file
        is something else: a session, notes); a torn last line is not counted.
    """

    size: int
    records: list[dict[str, Any]]
    finished: int
    foreign: int


def survey(path: str | os.PathLike[str]) -> FileSurvey:
    """What the file at ``path`` holds: its records, finished points and foreign lines."""
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        return FileSurvey(0, [], 0, 0)
    lines = raw.split(b"\n")[:-1]  # the last piece is b"" or a torn line
    records: list[dict[str, Any]] = []
    foreign = 0
    for line in lines:
        if not line.strip():
            continue
        try:
            item = json.loads(line)
        except (UnicodeDecodeError, ValueError, RecursionError):
            item = None
        if is_record(item):
            records.append(item)
        else:
            foreign += 1
    finished = sum(1 for r in latest_records(records).values() if is_final(r))
    return FileSurvey(len(raw), records, finished, foreign)


def utc_stamp() -> str:
    """The current UTC time as ``20260101T120000Z`` (backup names)."""
    return time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())


def backup_path(path: str | os.PathLike[str], stamp: str, attempt: int = 0) -> Path:
    """``<name>.<stamp>.bak`` next to ``path``; ``<name>.<stamp>-<attempt>.bak`` after it."""
    path = Path(path)
    tail = stamp if attempt == 0 else f"{stamp}-{attempt}"
    return path.with_name(f"{path.name}.{tail}.bak")


class ResultsFile:
    """A results file held open for appending, locked against a second study."""

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        fresh: bool,
        backup: bool = False,
        check: Callable[[Path], None] | None = None,
    ):
        """Open and lock ``path``; a ``fresh`` file is emptied by `begin`, not here.

        So a study that fails before it starts (an unreachable scheduler)
        leaves the previous results in place.  With ``backup`` a fresh file
        that is not empty is first copied to a dated backup (`begin`).
        ``check(path)`` runs once the file is locked and before anything
        changes it (a resume cuts a torn last line): it may raise to refuse
        the file, which is then left exactly as it was.
        """
        self.path = Path(path)
        self.fresh = fresh
        self.backup = backup
        self.backup_file: Path | None = None
        if self.path.is_dir():
            raise InputError(f"{self.path}: is a directory")
        if not self.path.parent.is_dir():
            raise InputError(f"{self.path.parent}: no such folder")
        self.fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            self._lock()
            if check is not None:
                check(self.path)
            if not fresh:
                self._cut_partial_line()
                os.fsync(self.fd)
        except BaseException:
            os.close(self.fd)
            raise

    def begin(self) -> None:
        """Empty a fresh file (once), just before the first point runs.

        With ``backup`` and a file that is not empty, its bytes go first to a
        new dated backup next to it (`backup_path`, never over an existing
        file), fsynced, with the file's mode and modification time; the file
        itself then starts afresh (same file: its lock, mode and any symlink
        to it stay).  A crash during the copy leaves the file intact.
        """
        if self.fresh:
            if self.backup and os.fstat(self.fd).st_size > 0:
                self.backup_file = self._copy_to_backup()
            os.ftruncate(self.fd, 0)
            os.fsync(self.fd)
            self.fresh = False

    def _copy_to_backup(self) -> Path:
        info = os.fstat(self.fd)
        mode = stat.S_IMODE(info.st_mode)
        stamp = utc_stamp()
        target = backup_path(self.path, stamp)
        try:
            for attempt in range(1000):
                target = backup_path(self.path, stamp, attempt)
                try:
                    out = os.open(target, os.O_WRONLY | os.O_CREAT | os.O_EXCL, mode)
                except FileExistsError:
                    continue
                break
            else:  # pragma: no cover - a thousand backups in one second
                raise FileExistsError(f"a thousand backups named {target.name}")
        except OSError as exc:
            raise WriteFailed(str(target), _unchanged(exc, self.path), existed=False) from exc
        try:
            with open(self.path, "rb") as source:
                while chunk := source.read(1 << 20):
                    view = memoryview(chunk)
                    while view:
                        view = view[os.write(out, view) :]
            with contextlib.suppress(OSError):
                os.fchmod(out, mode)  # the old file's mode, whatever the umask
            os.fsync(out)
        except BaseException as exc:
            os.close(out)
            with contextlib.suppress(OSError):
                os.unlink(target)
            if isinstance(exc, OSError):
                raise WriteFailed(str(target), _unchanged(exc, self.path), existed=False) from exc
            raise
        os.close(out)
        with contextlib.suppress(OSError):
            os.utime(target, ns=(info.st_atime_ns, info.st_mtime_ns))
        _fsync_folder(target.parent)
        return target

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


def _unchanged(exc: OSError, path: Path) -> str:
    """The cause of a failed backup, and that the results file was left as it was."""
    return f"{exc.strerror or exc}; {path} is unchanged and nothing ran"


def _fsync_folder(folder: Path) -> None:
    """Make a new file's name durable (POSIX; a no-op where folders cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        with contextlib.suppress(OSError):
            os.fsync(fd)
    finally:
        os.close(fd)


@dataclass
class StudyResult(Result):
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
    workers_lost : bool
        The run stopped because no worker was alive for `WORKER_WAIT`
        seconds (all died, or the scheduler was lost): the finished records
        are kept, the others are ``pending`` and a resume continues.
    elapsed_s : float
        Wall time of the run (s).
    mode : str
        ``"direct"`` (a loop in this process), ``"dask"`` or ``"file"`` (`load_study`).
    scheduler : str or None
        Address of the Dask scheduler used.
    workers : int
        Worker threads of the cluster when the study started.
    notes : list of str
        What the user should know about the run, one line each: the workers
        (another engine version, BLAS threads, more workers than cores, all
        lost), the results file (the backup an overwrite made) and a resume
        (records set aside: another engine version, other parameters).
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
    workers_lost: bool = False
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
            "workers_lost": self.workers_lost,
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
