"""A study never destroys finished results silently, and bad input or lost workers end clearly.

Issue 11: the results file is refused, backed up or resumed, never emptied
without a word; records of another engine or other parameters are set aside
with a note; bad variations and scheduler addresses are `InputError`s naming
their argument, at once; a study whose workers all died stops with a note
instead of waiting forever; more workers than cores is noted.

Most points here are a stand-in task (`quick`) that returns an ``ok`` record
at once; the Dask tests use in-process (thread) clusters, well under a second.
"""

from __future__ import annotations

import json
import os
import re
import threading
import time
from pathlib import Path

import pytest

from core.errors import InputError
from core.session import validate
from core.study import (
    engine_version,
    local_cluster,
    normalize_settings,
    parse_vary,
    point_fingerprint,
    read_records,
    resolve_settings,
    run_study,
)
from core.study.point import blank_record

#: Seconds that separate "refused at once" from waiting out CONNECT_TIMEOUT (10 s),
#: with room for a loaded CI machine.
HANG = 8.0
FAST = {"design": "section", "speeds": "50:80:5", "stability_speeds": "0:100:5"}
FAST.update(model="section", target_gamma=1.3)
THREE = ["flaps.trail_width=2,2.5,3"]
GRID = ["flaps.trail_width=2,3", "flaps.lead_width=2,3"]


def quick(data, settings, *, params):
    """A stand-in for `run_point`: the point's real fingerprint, ``ok``, nothing computed."""
    session = validate(data)
    resolved = resolve_settings(session, normalize_settings(settings))
    record = blank_record(params)
    record.update(fingerprint=point_fingerprint(session, resolved), status="ok", settings=resolved)
    return record


@pytest.fixture(scope="module")
def base(great_belt_data) -> dict:
    return json.loads(json.dumps(great_belt_data))


@pytest.fixture
def three(base, tmp_path) -> Path:
    """A results file holding the 3 finished points of THREE."""
    out = tmp_path / "s.jsonl"
    run_study(base, THREE, FAST, out_path=out, direct=True, task=quick)
    assert len(read_records(out)) == 3
    return out


def never(*args, **kwargs):
    raise AssertionError("no point may run")


# --------------------------------------------------------------------------
# Finished records are never destroyed silently
# --------------------------------------------------------------------------


def test_finished_records_are_not_wiped_without_resume_or_overwrite(base, three):
    before = three.read_bytes()
    stamp = three.stat().st_mtime_ns
    with pytest.raises(InputError) as info:
        run_study(base, GRID, FAST, out_path=three, direct=True, task=never)
    assert info.value.paths == ["out_path"]
    text = str(info.value)
    assert f"{three} holds 3 finished points" in text
    assert "resume to keep them" in text and "overwrite to start afresh" in text
    assert three.read_bytes() == before and three.stat().st_mtime_ns == stamp
    assert list(three.parent.iterdir()) == [three]  # no backup, no other file
    # the same on Dask: refused before any cluster starts
    with pytest.raises(InputError, match="holds 3 finished points"):
        run_study(base, GRID, FAST, out_path=three, workers=1, task=never)
    assert three.read_bytes() == before


def test_resume_and_overwrite_together_is_an_error(base, three):
    before = three.read_bytes()
    with pytest.raises(InputError) as info:
        run_study(base, THREE, FAST, out_path=three, direct=True, resume=True, overwrite=True)
    assert info.value.paths == ["overwrite"] and "resume" in str(info.value)
    assert three.read_bytes() == before


def test_overwrite_keeps_the_old_file_as_a_dated_backup(base, three):
    before = three.read_bytes()
    result = run_study(base, GRID, FAST, out_path=three, direct=True, overwrite=True, task=quick)
    assert result.complete and result.reused == 0 and result.computed == 4
    backups = [p for p in three.parent.iterdir() if p != three]
    assert len(backups) == 1
    backup = backups[0]
    assert re.fullmatch(r"s\.jsonl\.\d{8}T\d{6}Z\.bak", backup.name), backup.name
    assert backup.read_bytes() == before
    assert len(read_records(three)) == 4  # the file starts afresh
    assert any(str(backup) in note and "3 finished points" in note for note in result.notes)
    assert result.to_dict()["notes"] == result.notes


def test_a_backup_never_overwrites_another(base, three, monkeypatch):
    monkeypatch.setattr("core.study.store.utc_stamp", lambda: "20300101T000000Z")
    taken = three.parent / "s.jsonl.20300101T000000Z.bak"
    taken.write_bytes(b"an older backup\n")
    before = three.read_bytes()
    run_study(base, THREE, FAST, out_path=three, direct=True, overwrite=True, task=quick)
    assert taken.read_bytes() == b"an older backup\n"
    assert (three.parent / "s.jsonl.20300101T000000Z-1.bak").read_bytes() == before


def test_overwrite_backs_up_only_when_a_point_runs(base, three, monkeypatch):
    """A study that stops before its first point (no scheduler) leaves the file where it was."""
    monkeypatch.setattr("core.study.cluster.CONNECT_TIMEOUT", 0.5)
    before = three.read_bytes()
    with pytest.raises(InputError, match="cannot connect"):
        run_study(base, THREE, FAST, out_path=three, scheduler="tcp://127.0.0.1:9", overwrite=True)
    assert three.read_bytes() == before and list(three.parent.iterdir()) == [three]


@pytest.mark.parametrize("content", [None, b""])
def test_a_missing_or_empty_file_asks_nothing(base, tmp_path, content):
    out = tmp_path / "s.jsonl"
    if content is not None:
        out.write_bytes(content)
    result = run_study(base, THREE, FAST, out_path=out, direct=True, task=quick)
    assert result.complete and not result.notes
    assert list(tmp_path.iterdir()) == [out]


def test_a_file_that_is_not_a_results_file_is_refused(base, tmp_path):
    """Pointing the results at another file (a session, notes) never truncates or appends to it."""
    out = tmp_path / "notes.txt"
    out.write_bytes(b'{\n  "format": "flaptui-session"\n}\nno newline at the end')
    before = out.read_bytes()
    for resume in (False, True):
        with pytest.raises(InputError) as info:
            run_study(base, THREE, FAST, out_path=out, direct=True, resume=resume, task=never)
        assert info.value.paths == ["out_path"]
        assert "not a study results file" in str(info.value), str(info.value)
        assert out.read_bytes() == before
    # overwrite keeps it as a backup
    run_study(base, THREE, FAST, out_path=out, direct=True, overwrite=True, task=quick)
    (backup,) = [p for p in tmp_path.iterdir() if p != out]
    assert backup.read_bytes() == before


def test_records_without_a_finished_point_start_afresh(base, tmp_path):
    """Only worker failures (run again by any resume) and a torn line: nothing finished to lose."""
    out = tmp_path / "s.jsonl"
    lost = {"fingerprint": "x", "status": "failed", "error_kind": "worker", "engine": "e"}
    out.write_text(json.dumps(lost) + '\n{"fingerprint": "y", "sta')
    result = run_study(base, THREE, FAST, out_path=out, direct=True, task=quick)
    assert result.computed == 3 and len(read_records(out)) == 3


# --------------------------------------------------------------------------
# Resume sets aside records of another engine or other parameters, with a note
# --------------------------------------------------------------------------


def test_resume_runs_again_records_of_another_engine_version(base, three):
    records = read_records(three)
    records[0]["engine"] = "0.0.1+000000000000"
    records[2].pop("engine")
    three.write_text("".join(json.dumps(r) + "\n" for r in records))
    calls = []

    def task(data, settings, *, params):
        calls.append(params)
        return quick(data, settings, params=params)

    result = run_study(base, THREE, FAST, out_path=three, direct=True, resume=True, task=task)
    assert result.reused == 1 and result.computed == 2 and len(calls) == 2
    assert all(p["engine"] == engine_version() for p in result.points)
    (note,) = [n for n in result.notes if "engine version differs" in n]
    assert note.startswith("2 records set aside: engine version differs")
    assert "0.0.1+000000000000" in note and engine_version() in note
    assert "run again" in note


def test_resume_notes_records_for_other_parameters(base, three):
    other = {**FAST, "target_gamma": 1.4}  # another setting: every fingerprint differs
    result = run_study(base, THREE, other, out_path=three, direct=True, resume=True, task=quick)
    assert result.reused == 0 and result.computed == 3
    (note,) = [n for n in result.notes if "parameters differ" in n]
    assert note.startswith("3 records set aside: parameters differ")
    assert len(read_records(three)) == 6  # the other records stay in the file
    # a resume that finds everything it needs says nothing
    again = run_study(base, THREE, other, out_path=three, direct=True, resume=True, task=never)
    assert again.reused == 3 and not [n for n in again.notes if "engine" in n]


# --------------------------------------------------------------------------
# Variations: every bad value is an InputError naming the key
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("flaps.lead_width=nan,1", "flaps.lead_width"),
        ("flaps.lead_width=1,inf", "flaps.lead_width"),
        ("flaps.lead_width=-Infinity", "flaps.lead_width"),
        ("flaps.lead_width=1e999", "flaps.lead_width"),
        ("flaps.count=NaN", "flaps.count"),
        ("flaps.count=Infinity,3", "flaps.count"),
        ("flaps.coverage=null,nan", "flaps.coverage"),
        ("bridge.spans=500,nan,500", "bridge.spans"),
        ("bridge.spans=[500,Infinity,500]", "bridge.spans"),
    ],
)
def test_non_finite_vary_values_name_the_key(text, key):
    with pytest.raises(InputError) as info:
        parse_vary(text)
    assert info.value.paths == [key]
    assert "finite" in str(info.value)


def test_non_finite_or_unserialisable_pairs_name_the_key(base, tmp_path):
    for values in ([float("nan")], [1.0, float("inf")], [object()]):
        with pytest.raises(InputError) as info:
            run_study(
                base, [("flaps.lead_width", values)], FAST, out_path=tmp_path / "s", direct=True
            )
        assert info.value.paths == ["flaps.lead_width"], values
    assert not (tmp_path / "s").exists()


def test_a_huge_value_gives_a_short_message(base, tmp_path):
    with pytest.raises(InputError) as info:
        run_study(base, ["flaps.count=" + "9" * 5000], FAST, out_path=tmp_path / "s", direct=True)
    assert info.value.paths == ["flaps.count"]
    assert len(str(info.value)) < 400


# --------------------------------------------------------------------------
# The scheduler address: checked up front, connection failures are InputErrors
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "address",
    [
        "not a url",
        "",
        "   ",
        "http://host:8786",
        "tcp://host",
        "tcp://host:port",
        "tcp://:8786",
        "tcp://host:0",
        "tcp://host:99999",
        "host:8786/path",
        "inproc://",
        "tcp://[::1",
        "tcp://ho\x1b[31mst:1",
    ],
)
def test_a_bad_scheduler_address_is_refused_at_once(base, tmp_path, address):
    start = time.monotonic()
    with pytest.raises(InputError) as info:
        run_study(base, THREE, FAST, out_path=tmp_path / "s.jsonl", scheduler=address)
    assert time.monotonic() - start < HANG  # not a speed target: it must not wait out a timeout
    assert info.value.paths == ["scheduler"]
    assert "tcp://host:port" in str(info.value)
    assert "\x1b" not in str(info.value)
    assert not (tmp_path / "s.jsonl").exists()


def test_a_bad_scheduler_address_from_the_environment_is_refused(base, tmp_path, monkeypatch):
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "not a url")
    start = time.monotonic()
    with pytest.raises(InputError) as info:
        run_study(base, THREE, FAST, out_path=tmp_path / "s.jsonl")
    assert time.monotonic() - start < HANG  # not a speed target: it must not wait out a timeout
    assert info.value.paths == ["scheduler"] and "DASK_SCHEDULER_ADDRESS" in str(info.value)


def test_good_scheduler_addresses_pass_the_check():
    from core.study.cluster import scheduler_problem

    for address in (
        "tcp://10.0.0.1:8786",
        "tls://head-node.example.org:8786",
        "inproc://192.0.2.2/30752/1",
        "head-node:8786",
        "tcp://[::1]:8786",
        "ws://host:8786",
    ):
        assert scheduler_problem(address) is None, address


def test_an_unreachable_scheduler_fails_fast_with_the_address_and_cause(
    base, tmp_path, monkeypatch
):
    monkeypatch.setattr("core.study.cluster.CONNECT_TIMEOUT", 0.5)
    start = time.monotonic()
    with pytest.raises(InputError) as info:
        run_study(base, THREE, FAST, out_path=tmp_path / "s.jsonl", scheduler="nohost.invalid:1")
    assert time.monotonic() - start < 5
    assert info.value.paths == ["scheduler"]
    assert "cannot connect to nohost.invalid:1: " in str(info.value)


# --------------------------------------------------------------------------
# Workers: all of them lost, more of them than cores
# --------------------------------------------------------------------------

#: Released at the end of `test_a_study_whose_workers_all_died_stops`.
RELEASE = threading.Event()


def first_only(data, settings, *, params):
    """Point 0 at once; the others wait (a worker that no longer answers)."""
    if params != {"flaps.trail_width": 2.0}:
        RELEASE.wait(20)
    return quick(data, settings, params=params)


def test_a_study_whose_workers_all_died_stops(base, tmp_path, monkeypatch):
    """No worker alive for WORKER_WAIT seconds: stop, keep what is done, say so."""
    from distributed import Client

    import core.study.cluster as cluster

    monkeypatch.setattr(cluster, "WORKER_WAIT", 0.3)
    started = threading.Event()
    real = cluster.alive_threads
    monkeypatch.setattr(cluster, "alive_threads", lambda c: 0 if started.is_set() else real(c))

    def progress(done, running, failed, total):
        if done >= 1:
            started.set()  # from now on the scheduler reports no worker

    out = tmp_path / "s.jsonl"
    cluster = local_cluster(1, processes=False)
    try:
        with Client(cluster, set_as_default=False) as client:
            begin = time.monotonic()
            result = run_study(
                base, THREE, FAST, out_path=out, client=client, task=first_only, progress=progress
            )
            assert time.monotonic() - begin < 10
    finally:
        RELEASE.set()
        cluster.close()
    assert result.workers_lost and not result.cancelled and not result.complete
    assert [p["params"] for p in result.points] == [{"flaps.trail_width": 2.0}]
    assert result.pending == [{"flaps.trail_width": 2.5}, {"flaps.trail_width": 3.0}]
    assert "all workers died; 2 points not run (resume continues)" in result.notes
    data = result.to_dict()
    assert data["workers_lost"] is True and data["complete"] is False
    assert len(read_records(out)) == 1  # the finished point is kept, nothing else recorded
    # resume continues
    rest = run_study(base, THREE, FAST, out_path=out, direct=True, resume=True, task=quick)
    assert rest.reused == 1 and rest.computed == 2 and rest.complete


def test_more_workers_than_cores_is_noted(base, tmp_path, monkeypatch):
    import core.study.cluster as cluster

    monkeypatch.setattr(cluster, "local_cluster", lambda n: local_cluster(n, processes=False))
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    result = run_study(base, THREE, FAST, out_path=tmp_path / "a.jsonl", workers=2, task=quick)
    assert result.complete and result.workers == 2
    note = "2 workers on 1 core: each point runs slower; the study is not faster"
    assert note in result.notes
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    result = run_study(base, THREE, FAST, out_path=tmp_path / "b.jsonl", workers=2, task=quick)
    assert result.complete and not [n for n in result.notes if "core" in n]


def test_the_cores_note_names_the_counts():
    from core.study.cluster import cores_note

    assert (
        cores_note(12, 2)
        == "12 workers on 2 cores: each point runs slower; the study is not faster"
    )
    assert cores_note(2, 2) is None and cores_note(1, None) is None


def test_a_refused_connection_fails_at_once(base, tmp_path):
    """Nothing listens on the port: the cause at once, not after CONNECT_TIMEOUT (10 s)."""
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]  # nothing listens once closed
    start = time.monotonic()
    with pytest.raises(InputError) as info:
        run_study(base, THREE, FAST, out_path=tmp_path / "s.jsonl", scheduler=f"127.0.0.1:{port}")
    assert time.monotonic() - start < HANG  # not a speed target: it must not wait out a timeout
    assert info.value.paths == ["scheduler"]
    assert f"cannot connect to 127.0.0.1:{port}: Connection refused" in str(info.value)


def test_any_failure_to_connect_is_an_input_error(base, tmp_path, monkeypatch):
    """Whatever `distributed.Client` raises (a ValueError too) is an InputError (scheduler)."""
    import distributed

    def refuse(address, **kwargs):
        raise ValueError(f"unknown address scheme in {address!r}")

    monkeypatch.setattr(distributed, "Client", refuse)
    with pytest.raises(InputError) as info:
        run_study(base, THREE, FAST, out_path=tmp_path / "s.jsonl", scheduler="inproc://x/1")
    assert info.value.paths == ["scheduler"]
    assert "cannot connect to inproc://x/1: ValueError: unknown address scheme" in str(info.value)


def test_a_backup_that_cannot_be_written_stops_the_study_with_the_file_intact(
    base, three, monkeypatch
):
    import errno

    from core.errors import WriteFailed

    real_open = os.open

    def full_disk(path, flags, *args, **kwargs):
        if str(path).endswith(".bak"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return real_open(path, flags, *args, **kwargs)

    monkeypatch.setattr(os, "open", full_disk)
    before = three.read_bytes()
    with pytest.raises(WriteFailed) as info:
        run_study(base, THREE, FAST, out_path=three, direct=True, overwrite=True, task=never)
    monkeypatch.undo()
    text = str(info.value)
    assert "No space left on device" in text and f"{three} is unchanged" in text
    assert three.read_bytes() == before and list(three.parent.iterdir()) == [three]
