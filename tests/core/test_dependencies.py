"""What each stored result depends on (`core.jobs.dependencies`), checked independently.

The table is correct when no key it leaves out changes the job's result: for
the jobs that are cheap on a coarse Great Belt (modes, stability, plant, and
the section design's robust sweep and controller map), each key a job does
not declare is perturbed on its own, to another valid value generated from
its `Spec`, and the job's ``to_dict()`` must not change (timings aside).  A
sample of the keys of every top-level block is perturbed (all of them with
``FLAPTUI_DEPENDENCIES_FULL=1``, which also covers the simulation and the
layout study: several minutes).  Perturbing a declared key changes the
fingerprint, and every stored job has an entry.
"""

from __future__ import annotations

import math
import os
from typing import Any

import pytest

from core.errors import InputError
from core.jobs import (
    DEPENDENCIES,
    JOBS,
    job_dependencies,
    result_fingerprint,
    result_is_current,
    run_job,
    undeclared_jobs,
)
from core.review import missing_results, parameter_keys, result_record, result_status
from core.session import Session, fingerprint, get_path, key_spec, validate, with_values
from core.session.spec import Spec

FULL = bool(os.environ.get("FLAPTUI_DEPENDENCIES_FULL"))

#: A coarse Great Belt: 35 elements, 3 modes of each kind, a few speeds.
COARSE = {
    "bridge.element_length": 80.0,
    "analysis.aero_modes": 3,
    "analysis.mode_count": 3,
    "analysis.speeds": "0:100:25",
    "control.speeds": "60:62:2",
    "control.layout_counts": [5.0],
    "flaps.count": 5,
    "simulation.speeds": [60.0],
    "simulation.duration": 2.0,
    "simulation.time_step": 0.1,
}

#: The jobs checked here (every stored job with FLAPTUI_DEPENDENCIES_FULL).
CHECKED = ("modes", "stability", "plant", "controller", "robust")
if FULL:
    CHECKED = tuple(name for name, job in JOBS.items() if job.stored and name != "study")

#: The user compensator is valid only with its four polynomials: they move together.
COMPENSATOR = {
    "control.trail_num": [1.0],
    "control.trail_den": [1.0, 2.0],
    "control.lead_num": [0.5],
    "control.lead_den": [1.0, 3.0],
}


@pytest.fixture(scope="module")
def coarse(great_belt) -> Session:
    return with_values(great_belt, COARSE)


def _inside(spec: Spec, value: float) -> bool:
    return not (
        (spec.gt is not None and value <= spec.gt)
        or (spec.ge is not None and value < spec.ge)
        or (spec.lt is not None and value >= spec.lt)
        or (spec.le is not None and value > spec.le)
    )


def _numbers(spec: Spec, current: float | None) -> list[float]:
    """Other numbers `spec` allows, nearest the current value first."""
    if current is None:
        low = spec.gt if spec.gt is not None else spec.ge if spec.ge is not None else 0.0
        current = max(low, 0.0) + 1.0
        tried = [current, current + 1.0, 0.5, 0.1]
    elif current == 0:
        tried = [1.0, 0.5, 0.01]
    else:
        tried = [current + 1.0, current - 1.0, current * 1.1, current * 0.9]
    if spec.kind == "int":
        tried = [float(round(t)) for t in tried]
    return [t for t in tried if _inside(spec, t) and t != current]


def candidates(key: str, current: Any) -> list[Any]:
    """Valid values for `key` other than `current`, most likely valid first."""
    spec = key_spec(key)
    if spec.kind == "bool":
        return [not current]
    if spec.kind == "choice":
        return [c for c in spec.choices if c != current]
    if spec.kind == "str":
        return ["elsewhere.csv"]
    if spec.kind == "floats":
        if current is None:
            length = spec.lengths[0] if spec.lengths else 2  # a schedule needs two speeds
            return [[0.1 * 2**i for i in range(length)], [1.0 + i for i in range(length)]]
        return [[n, *current[1:]] for n in _numbers(spec, current[0])] or [[*current, 1.0]]
    values: list[Any] = _numbers(spec, current)
    return [int(v) for v in values] if spec.kind == "int" else values


def perturbed(session: Session, key: str) -> Session:
    """`session` with `key` changed to another valid value (`InputError` when none is)."""
    if key in COMPENSATOR:
        return with_values(session, COMPENSATOR)
    if key == "bridge.model":  # a modal bridge needs its file (not read by a fingerprint)
        return with_values(session, {"bridge.model": "modal", "bridge.modal_file": "m.json"})
    if key == "actuator.damping":  # a damping needs a servo bandwidth
        return with_values(session, {"actuator.bandwidth_hz": 2.0, "actuator.damping": 0.7})
    current = get_path(session.to_dict(), key)
    last: InputError | None = None
    for value in candidates(key, current):
        try:
            return with_values(session, {key: value})
        except InputError as exc:
            last = exc
    raise last or InputError(f"{key}: no other valid value")


def without_timings(data: Any) -> Any:
    if isinstance(data, dict):
        return {k: without_timings(v) for k, v in data.items() if k != "timings"}
    if isinstance(data, list):
        return [without_timings(v) for v in data]
    return data


def assert_close(a: Any, b: Any, where: str = "") -> None:
    """Equal, numbers to 1e-6 (ARPACK's random start moves the last digits)."""
    if isinstance(a, float) and isinstance(b, float):
        assert math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-9), f"{where}: {a} != {b}"
    elif isinstance(a, dict) and isinstance(b, dict):
        assert a.keys() == b.keys(), f"{where}: keys {sorted(a)} != {sorted(b)}"
        for k in a:
            assert_close(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list) and isinstance(b, list):
        assert len(a) == len(b), f"{where}: {len(a)} != {len(b)} items"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_close(x, y, f"{where}[{i}]")
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def sample(keys: list[str]) -> list[str]:
    """Every key in full mode; else the first, middle and last key of each top-level block."""
    if FULL:
        return keys
    picked: list[str] = []
    for block in dict.fromkeys(k.split(".")[0] for k in keys):
        inside = [k for k in keys if k.split(".")[0] == block]
        picked += list(dict.fromkeys([inside[0], inside[len(inside) // 2], inside[-1]]))
    return picked


def result(job: str, session: Session) -> Any:
    if job in ("robust", "controller"):  # the default section design: fast
        assert session.control.design == "section"
    return without_timings(run_job(job, session).to_dict())


def undeclared(job: str) -> list[str]:
    declared = set(job_dependencies(job))
    return [k for k in parameter_keys() if k not in declared]


@pytest.mark.parametrize("job", CHECKED)
def test_keys_a_job_does_not_declare_leave_its_result_unchanged(coarse, job):
    base = result(job, coarse)
    keys = sample(undeclared(job))
    if job in ("modes", "stability"):  # the case: a flap count changes neither
        keys = list(dict.fromkeys(["flaps.count", *keys]))
    blocks = {k.split(".")[0] for k in undeclared(job)}
    assert blocks <= {k.split(".")[0] for k in keys}  # every top-level block is sampled
    for key in keys:
        changed = perturbed(coarse, key)
        assert get_path(changed.to_dict(), key) != get_path(coarse.to_dict(), key)
        assert result_fingerprint(job, changed) == result_fingerprint(job, coarse), key
        assert_close(result(job, changed), base, f"{job} after changing {key}")


@pytest.mark.parametrize("job", sorted(DEPENDENCIES))
def test_changing_a_declared_key_changes_the_fingerprint(coarse, job):
    before = result_fingerprint(job, coarse)
    for key in job_dependencies(job):
        assert result_fingerprint(job, perturbed(coarse, key)) != before, key


def test_every_stored_job_has_an_entry():
    stored = {name for name, job in JOBS.items() if job.stored}
    assert undeclared_jobs() == []
    assert set(DEPENDENCIES) == stored
    keys = parameter_keys()
    for job, prefixes in DEPENDENCIES.items():
        for prefix in prefixes:  # no misspelt key: each names a key or a block of keys
            assert any(k == prefix or k.startswith(prefix + ".") for k in keys), (job, prefix)
    assert job_dependencies("study") == keys  # a study point may vary any key
    with pytest.raises(InputError) as info:
        job_dependencies("report")  # not stored
    assert info.value.paths == ["job"]


def test_a_flap_count_leaves_modes_and_stability_current(great_belt):
    records = {job: result_record(great_belt, job, {"x": 1}) for job in DEPENDENCIES}
    changed = with_values(great_belt, {"flaps.count": 13})
    current = {job: result_is_current(job, records[job], changed) for job in records}
    assert current == {
        "modes": True,
        "stability": True,
        "plant": False,
        "robust": False,
        "controller": False,
        "layout": True,  # its own counts replace flaps.count
        "simulation": False,
        "buffeting": False,  # the closed loop's flaps
        "margins": False,
        "faults": False,
        "schedule": False,  # the scheduled controller is designed for the flaps
        "storm": False,
        "envelope": False,
        "study": False,
    }
    stored = validate(changed.to_dict() | {"results": records})
    status = {s.kind: s.current for s in result_status(stored)}
    assert status["modes"] and status["stability"] and not status["plant"]
    assert missing_results(stored) == []  # the report needs modes and stability only


def test_records_of_the_whole_parameters_are_current_until_any_change(great_belt):
    legacy = {"fingerprint": fingerprint(great_belt), "data": {}}
    assert result_is_current("modes", legacy, great_belt)
    assert not result_is_current("modes", legacy, with_values(great_belt, {"flaps.count": 13}))
    assert not result_is_current("modes", {"data": {}}, great_belt)
    assert not result_is_current("modes", None, great_belt)
    renamed = with_values(great_belt, {"name": "another name"})
    assert result_is_current("modes", result_record(great_belt, "modes", {}), renamed)
