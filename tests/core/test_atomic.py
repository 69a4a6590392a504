"""The atomic writer: modes kept, symlinks written through, odd targets refused,
stale temporary files cleaned, OS failures reported as `WriteFailed`, the old
file intact on every failure and after `kill -9` at any moment."""

from __future__ import annotations

import contextlib
import errno
import os
import pickle
import random
import re
import shutil
import signal
import socket
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from core.atomic import write_atomic, write_atomic_with
from core.errors import InputError, WriteFailed

IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0
OUR_TEMP = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)\.[0-9a-f]+\.tmp$")


def temps(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def mode_of(path: Path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@contextlib.contextmanager
def umask(mask: int):
    old = os.umask(mask)
    try:
        yield
    finally:
        os.umask(old)


@contextlib.contextmanager
def alarm(seconds: int):
    """Fail instead of hanging (a FIFO opened for writing blocks forever)."""

    def ring(signum, frame):
        raise TimeoutError("the writer hung")

    old = signal.signal(signal.SIGALRM, ring)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", ""])
    child.wait()
    try:
        os.kill(child.pid, 0)
    except ProcessLookupError:
        return child.pid
    pytest.skip("the pid of a finished child was reused at once")


# ---- the basics


def test_writes_and_returns_the_target(tmp_path):
    target = tmp_path / "s.json"
    assert write_atomic(target, "one\n") == target
    assert target.read_text() == "one\n"
    assert write_atomic(str(target), "two\n") == target
    assert target.read_text() == "two\n"
    assert temps(tmp_path) == []


def test_temporary_file_is_named_with_our_pid(tmp_path):
    target = tmp_path / "s.json"
    seen = []

    def write(handle):
        seen.extend(temps(tmp_path))
        handle.write(b"x")

    write_atomic_with(target, write)
    assert len(seen) == 1
    match = OUR_TEMP.match(seen[0])
    assert match and match["name"] == "s.json" and int(match["pid"]) == os.getpid()


# ---- 1. file modes


@pytest.mark.parametrize("mode", [0o644, 0o600, 0o640, 0o664])
def test_the_existing_mode_is_kept(tmp_path, mode):
    target = tmp_path / "s.json"
    target.write_text("old\n")
    os.chmod(target, mode)
    write_atomic(target, "new\n")
    assert target.read_text() == "new\n"
    assert mode_of(target) == mode


@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002])
def test_a_new_file_gets_the_mode_of_a_plain_open(tmp_path, mask):
    with umask(mask):
        write_atomic(tmp_path / "new.json", "x")
        with open(tmp_path / "plain.json", "w") as handle:
            handle.write("x")
    assert mode_of(tmp_path / "new.json") == 0o666 & ~mask
    assert mode_of(tmp_path / "new.json") == mode_of(tmp_path / "plain.json")


# ---- 2. symlinks


def test_a_symlink_is_written_through(tmp_path):
    real = tmp_path / "real.json"
    real.write_text("old\n")
    os.chmod(real, 0o644)
    link = tmp_path / "link.json"
    link.symlink_to(real)
    assert write_atomic(link, "new\n") == link
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert real.read_text() == "new\n"
    assert mode_of(real) == 0o644
    assert temps(tmp_path) == []


def test_a_chain_of_relative_symlinks_is_written_through(tmp_path):
    (tmp_path / "data").mkdir()
    real = tmp_path / "data" / "real.json"
    real.write_text("old\n")
    os.chmod(real, 0o640)
    (tmp_path / "b.json").symlink_to("data/real.json")
    (tmp_path / "links").mkdir()
    (tmp_path / "links" / "a.json").symlink_to("../b.json")
    seen = []

    def write(handle):
        seen.extend(temps(tmp_path / "data"))
        handle.write(b"new\n")

    write_atomic_with(tmp_path / "links" / "a.json", write)
    assert seen, "the temporary file belongs next to the link's final target"
    assert os.readlink(tmp_path / "links" / "a.json") == "../b.json"
    assert os.readlink(tmp_path / "b.json") == "data/real.json"
    assert real.read_text() == "new\n"
    assert mode_of(real) == 0o640
    for folder in (tmp_path, tmp_path / "data", tmp_path / "links"):
        assert temps(folder) == []


def test_a_dangling_symlink_creates_its_target(tmp_path):
    link = tmp_path / "link.json"
    link.symlink_to("made.json")
    write_atomic(link, "new\n")
    assert link.is_symlink()
    assert (tmp_path / "made.json").read_text() == "new\n"


def test_a_symlink_loop_is_refused(tmp_path):
    (tmp_path / "a.json").symlink_to("b.json")
    (tmp_path / "b.json").symlink_to("a.json")
    with pytest.raises(InputError, match="symlink"):
        write_atomic(tmp_path / "a.json", "x")
    assert (tmp_path / "a.json").is_symlink() and (tmp_path / "b.json").is_symlink()


# ---- 3. targets that are not regular files


def test_a_directory_is_refused(tmp_path):
    folder = tmp_path / "d.json"
    folder.mkdir()
    with pytest.raises(InputError, match="is a directory") as info:
        write_atomic(folder, "x")
    assert info.value.paths == [str(folder)]
    link = tmp_path / "to-dir.json"
    link.symlink_to(folder)
    with pytest.raises(InputError, match="is a directory"):
        write_atomic(link, "x")
    assert folder.is_dir() and link.is_symlink() and temps(tmp_path) == []


def test_a_missing_folder_is_refused(tmp_path):
    with pytest.raises(InputError, match="no such folder"):
        write_atomic(tmp_path / "nowhere" / "s.json", "x")


def test_a_fifo_is_refused_without_opening_it(tmp_path):
    fifo = tmp_path / "s.json"
    os.mkfifo(fifo)
    with alarm(5), pytest.raises(InputError, match=r"is not a regular file \(FIFO") as info:
        write_atomic(fifo, "x")
    assert info.value.paths == [str(fifo)]
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert temps(tmp_path) == []
    link = tmp_path / "link.json"
    link.symlink_to(fifo)
    with alarm(5), pytest.raises(InputError, match="is not a regular file"):
        write_atomic(link, "x")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode) and link.is_symlink()


def test_a_socket_is_refused():
    folder = Path(tempfile.mkdtemp(prefix="fl-", dir="/tmp"))  # AF_UNIX paths are short
    try:
        path = folder / "s.json"
        server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            server.bind(str(path))
            with alarm(5), pytest.raises(InputError, match=r"is not a regular file \(socket"):
                write_atomic(path, "x")
            assert stat.S_ISSOCK(os.lstat(path).st_mode)
            assert temps(folder) == []
        finally:
            server.close()
    finally:
        shutil.rmtree(folder)


def test_a_device_node_is_refused(monkeypatch, tmp_path):
    # Simulated: a real device node needs root and a writable /dev; the writer
    # must refuse it on its stat alone, before any temporary file exists.
    target = tmp_path / "null"
    target.write_text("old\n")
    real_stat = os.stat

    def device_stat(path, *args, **kwargs):
        result = real_stat(path, *args, **kwargs)
        if Path(path) == target:
            fields = list(result)
            fields[stat.ST_MODE] = stat.S_IFCHR | 0o666
            return os.stat_result(fields)
        return result

    monkeypatch.setattr(os, "stat", device_stat)
    with pytest.raises(InputError, match=r"is not a regular file \(character device"):
        write_atomic(target, "x")
    monkeypatch.undo()
    assert target.read_text() == "old\n" and temps(tmp_path) == []


# ---- 4. stale temporary files


def test_stale_temporary_files_of_dead_runs_are_removed(tmp_path):
    target = tmp_path / "s.json"
    target.write_text("old\n")
    dead = dead_pid()
    stale = tmp_path / f".s.json.{dead}.0a1b2c3d.tmp"
    live = tmp_path / f".s.json.{os.getpid()}.0a1b2c3d.tmp"
    others = [
        tmp_path / ".s.json.abc_xyz.tmp",  # not our naming (no pid)
        tmp_path / f".other.json.{dead}.0a1b2c3d.tmp",  # another file's temp
        tmp_path / f".s.json.{dead}.0a1b2c3d.tmp.keep",  # not a .tmp
        tmp_path / f"s.json.{dead}.0a1b2c3d.tmp",  # not hidden
        tmp_path / f".s.json.x.{dead}.0a1b2c3d.tmp",  # the temp of ".s.json.x"
    ]
    for path in [stale, live, *others]:
        path.write_text("partial")
    stale_folder = tmp_path / f".s.json.{dead}.deadbeef.tmp"
    stale_folder.mkdir()  # not a regular file: never ours
    write_atomic(target, "new\n")
    assert target.read_text() == "new\n"
    assert not stale.exists()
    assert live.exists()
    assert all(p.exists() for p in others)
    assert stale_folder.is_dir()


# ---- 5. OS failures: WriteFailed, the old file intact, no temporary file left


def assert_intact(folder: Path, target: Path, content: str) -> None:
    assert target.read_text() == content
    assert temps(folder) == []


def test_disk_full_in_fsync(tmp_path, monkeypatch):
    target = tmp_path / "s.json"
    target.write_text("old\n")

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(WriteFailed) as info:
        write_atomic(target, "new\n")
    message = str(info.value)
    assert message.startswith(f"{target}: not written (")
    assert os.strerror(errno.ENOSPC) in message
    assert "previous file is unchanged" in message
    assert "\n" not in message
    assert info.value.path == str(target)
    assert isinstance(info.value.__cause__, OSError)
    assert isinstance(info.value, OSError)  # callers catching OSError still catch it
    copy = pickle.loads(pickle.dumps(info.value))  # it may cross from a Dask worker
    assert type(copy) is WriteFailed and str(copy) == message and copy.path == str(target)
    monkeypatch.undo()
    assert_intact(tmp_path, target, "old\n")


def test_disk_full_while_writing(tmp_path):
    target = tmp_path / "s.json"
    target.write_text("old\n")

    def write(handle):
        handle.write(b"half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    with pytest.raises(WriteFailed, match="No space left on device"):
        write_atomic_with(target, write)
    assert_intact(tmp_path, target, "old\n")


def test_a_new_file_that_fails_leaves_nothing(tmp_path, monkeypatch):
    def full(fd):
        raise OSError(errno.EDQUOT, os.strerror(errno.EDQUOT))

    monkeypatch.setattr(os, "fsync", full)
    target = tmp_path / "new.json"
    with pytest.raises(WriteFailed, match=r"new\.json: not written \(") as info:
        write_atomic(target, "x")
    assert "previous file" not in str(info.value)
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == []


def test_a_read_only_folder(tmp_path, monkeypatch):
    target = tmp_path / "s.json"
    target.write_text("old\n")
    if IS_ROOT:  # root ignores the mode bits: simulate the refusal

        def refuse(*args, **kwargs):
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES))

        monkeypatch.setattr(os, "replace", refuse)
    else:
        os.chmod(tmp_path, 0o555)
    try:
        with pytest.raises(WriteFailed, match=r"s\.json: not written \(Permission denied\)"):
            write_atomic(target, "new\n")
    finally:
        os.chmod(tmp_path, 0o755)
        monkeypatch.undo()
    assert_intact(tmp_path, target, "old\n")


def as_plain_user(work) -> None:
    """Run `work()` as an unprivileged user: here, or (when root) in a child as nobody."""
    if not IS_ROOT:
        work()
        return
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: drop root, report a failure through the pipe
        os.close(read)
        code = 0
        try:
            os.setgroups([])
            os.setgid(65534)
            os.setuid(65534)
            work()
        except BaseException as exc:
            os.write(write, repr(exc).encode())
            code = 1
        os._exit(code)
    os.close(write)
    with os.fdopen(read, "rb") as pipe:
        report = pipe.read().decode()
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0, report


@pytest.fixture
def shared_folder():
    """A folder an unprivileged user may write in (tmp_path is root's only)."""
    folder = Path(tempfile.mkdtemp(prefix="fl-", dir="/tmp"))
    os.chmod(folder, 0o777)
    try:
        yield folder
    finally:
        os.chmod(folder, 0o777)
        shutil.rmtree(folder)


def own(path: Path) -> None:
    if IS_ROOT:
        os.chown(path, 65534, 65534)


def test_a_read_only_file_is_not_replaced(shared_folder):
    target = shared_folder / "s.json"
    target.write_text("old\n")
    own(target)
    os.chmod(target, 0o444)

    def work():
        with pytest.raises(WriteFailed, match=r"not written \(Permission denied: the file is"):
            write_atomic(target, "new\n")

    as_plain_user(work)
    assert mode_of(target) == 0o444
    assert_intact(shared_folder, target, "old\n")


def test_a_really_read_only_folder(shared_folder):
    folder = shared_folder / "ro"
    folder.mkdir()
    target = folder / "s.json"
    target.write_text("old\n")
    own(target)
    own(folder)
    os.chmod(folder, 0o555)

    def work():
        with pytest.raises(WriteFailed, match=r"s\.json: not written \(Permission denied\)"):
            write_atomic(target, "new\n")
        with pytest.raises(WriteFailed, match=r"new\.json: not written \(Permission denied\)$"):
            write_atomic(folder / "new.json", "x")

    as_plain_user(work)
    os.chmod(folder, 0o755)
    assert_intact(folder, target, "old\n")
    assert sorted(os.listdir(folder)) == ["s.json"]


def test_a_read_only_file_is_not_replaced_simulated(tmp_path, monkeypatch):
    # What a plain open(path, "w") refuses is refused (root: os.access says yes).
    target = tmp_path / "s.json"
    target.write_text("old\n")
    os.chmod(target, 0o444)
    real_access = os.access
    monkeypatch.setattr(
        os, "access", lambda p, m, **k: False if Path(p) == target else real_access(p, m, **k)
    )
    with pytest.raises(WriteFailed, match=r"s\.json: not written \(Permission denied"):
        write_atomic(target, "new\n")
    monkeypatch.undo()
    assert_intact(tmp_path, target, "old\n")


@pytest.fixture
def small_tmpfs():
    """A 64 KiB tmpfs, where the machine allows mounting one (root, no sandbox)."""
    mount = shutil.which("mount")
    if not IS_ROOT or mount is None:
        pytest.skip("mounting a tmpfs needs root")
    folder = Path(tempfile.mkdtemp(prefix="fl-tmpfs-"))
    done = subprocess.run(
        [mount, "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(folder)],
        capture_output=True,
        check=False,
    )
    if done.returncode != 0:
        folder.rmdir()
        pytest.skip("this machine does not allow mounting a tmpfs")
    try:
        yield folder
    finally:
        if subprocess.run(["umount", str(folder)], check=False).returncode != 0:
            subprocess.run(["umount", "-l", str(folder)], check=False)
        folder.rmdir()


def test_a_really_full_disk(small_tmpfs):
    target = small_tmpfs / "s.json"
    write_atomic(target, "old\n")
    with pytest.raises(WriteFailed, match=r"s\.json: not written \(No space left on device\)"):
        write_atomic(target, "x" * 200_000)
    assert_intact(small_tmpfs, target, "old\n")


def test_a_really_read_only_filesystem(small_tmpfs):
    target = small_tmpfs / "s.json"
    write_atomic(target, "old\n")
    subprocess.run(["mount", "-o", "remount,ro", str(small_tmpfs)], check=True)
    with pytest.raises(WriteFailed, match=r"s\.json: not written \(Read-only file system\)"):
        write_atomic(target, "new\n")
    assert_intact(small_tmpfs, target, "old\n")


# ---- 6. errors of the caller's `write` propagate after cleanup


@pytest.mark.parametrize("error", [ValueError("bad data"), KeyboardInterrupt()])
def test_errors_in_write_propagate(tmp_path, error):
    target = tmp_path / "s.json"
    target.write_text("old\n")

    def write(handle):
        handle.write(b"half")
        raise error

    with pytest.raises(type(error)):
        write_atomic_with(target, write)
    assert_intact(tmp_path, target, "old\n")


# ---- kill -9 at any moment


CHILD = """
import sys
from core.atomic import write_atomic_with
target, size = sys.argv[1], int(sys.argv[2])
n = 0
while True:
    n += 1
    line = (b"%09d\\n" % n)

    def write(handle, line=line):
        for _ in range(size // len(line)):
            handle.write(line)

    write_atomic_with(target, write)
"""


def test_kill_9_during_writes_keeps_a_whole_file_and_the_next_write_cleans_up(tmp_path):
    target = tmp_path / "s.dat"
    size = 2_000_000
    write_atomic_with(target, lambda handle: handle.write(b"%09d\n" % 0 * (size // 10)))
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": str(root)}
    rng = random.Random(11)
    for _ in range(8):
        child = subprocess.Popen(
            [sys.executable, "-c", CHILD, str(target), str(size)], env=env, cwd=root
        )
        time.sleep(rng.uniform(0.08, 0.3))
        child.send_signal(signal.SIGKILL)
        child.wait()
        data = target.read_bytes()
        assert len(data) == size // 10 * 10
        assert data == data[:10] * (size // 10), "a half-written file"
    write_atomic(target, "final\n")
    assert target.read_text() == "final\n"
    assert temps(tmp_path) == [], "stale temporary files of killed writers were left"
