"""The JSON Schema (`json_schema`, ``flaptui schema``) and the loader (`validate`) agree.

Every bundled session is mutated key by key (wrong types, values at and past
each declared bound, wrong list lengths, non-integers, null, missing and
unknown keys, the text forms of a speed range, stored results of every
shape) and both must give the same verdict: a document the schema accepts
loads, one it refuses does not.  "Loads" means `validate` returns a session
and drops no stored result (a dropped result is the loader's repair of an
invalid file, not a verdict that the file is valid).

What a JSON Schema cannot state is listed in `EXCEPTIONS`, each with the
reason (also in ``docs/sessions.md``, "What the schema cannot say"): the
loader refuses such a document with a problem of that key and message while
the schema accepts it.  Each exception must occur in the mutations (a rule
that became expressible, or a mutation that no longer reaches it, fails).
The mutations are a fixed list (no randomness): the test is deterministic.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from collections.abc import Iterator
from typing import Any

import pytest
from jsonschema import Draft202012Validator

from core.errors import InputError
from core.session import (
    FORMAT_VERSION,
    Session,
    bundled_path,
    json_schema,
    load_warnings,
    set_path,
    validate,
)
from core.session.files import bundled_names
from core.session.spec import Params, Spec, field_specs

#: (key, a fragment of the loader's message) -> why the schema cannot say it.
EXCEPTIONS: dict[tuple[str, str], str] = {
    ("bridge.sag", "smaller than the main span"): "compares two keys (sag < the middle span)",
    ("bridge.element_length", "shortest span"): "compares two keys (element <= shortest span)",
    ("bridge.element_length", "elements in all"): "the element count is computed from spans",
    ("bridge.cables.half_spacing", "twice the half chord"): "compares two keys",
    ("flaps.count", "elements"): "the main span's element count is computed from the mesh",
    ("control.layout_counts", "elements"): "the main span's element count is computed",
    ("flaps.trail_width", "leave no deck"): "compares the widths with the half chord",
    ("flaps.lead_width", "past mid-chord"): "compares the widths with the half chord",
    ("flaps.trail_width", "past mid-chord"): "compares the widths with the half chord",
    ("simulation.time_step", "simulation.duration"): "compares two keys",
    ("simulation.time_step", "steps"): "a quotient of two keys",
    ("buffeting.band_hz", "high > low"): "compares two items of one list",
    ("control.schedule.speeds", "ascending"): "the order of the items of a list",
    ("envelope.speeds", "ascending"): "the order of the items of a list",
    ("analysis.speeds.stop", ">= start"): "compares two keys",
    ("control.speeds.stop", ">= start"): "compares two keys",
    ("buffeting.speeds.stop", ">= start"): "compares two keys",
    ("analysis.speeds.step", "more than 5000"): "a quotient of three keys",
    ("control.speeds.step", "more than 5000"): "a quotient of three keys",
    ("buffeting.speeds.step", "more than 5000"): "a quotient of three keys",
    ("control.trail_num", "proper"): "compares the lengths of two lists",
    ("control.lead_num", "proper"): "compares the lengths of two lists",
    # NaN and infinity are no JSON (RFC 8259): a schema validator given one
    # (Python's json reads them) has no keyword that refuses it within bounds.
    ("", "finite number"): "NaN and Infinity are not JSON numbers",
}

#: A speeds block given as text: the schema checks the text's form (a pattern),
#: the loader also the numbers in it (bounds, order, count), as for the object.
TEXT_EXCEPTION = "the numbers inside a text are not JSON numbers"

#: Problems of the loader that name a key below a speeds block given as text.
_TEXT_BLOCKS = ("analysis.speeds", "control.speeds", "buffeting.speeds")

SCHEMA = json_schema()
VALIDATOR = Draft202012Validator(SCHEMA)

#: Stands for a key that no declaration has.
_UNKNOWN = "bogus_key"


def _remove(data: dict, key: str) -> None:
    *parents, last = key.split(".")
    node: Any = data
    for part in parents:
        node = node.get(part) if isinstance(node, dict) else None
    if isinstance(node, dict):
        node.pop(last, None)


def _inside(spec: Spec) -> float:
    """A value inside the declared range (the middle of a bounded one)."""
    lo = spec.gt if spec.gt is not None else spec.ge
    hi = spec.lt if spec.lt is not None else spec.le
    if lo is not None and hi is not None:
        value = lo + (hi - lo) / 2 if hi - lo < 1e6 else lo + 1
    else:
        value = (lo + 1) if lo is not None else (hi - 1 if hi is not None else 1.0)
    return float(round(value)) if spec.kind == "int" or spec.whole else value


def _edges(spec: Spec) -> list[Any]:
    """Values at, just inside and just outside each declared bound."""
    out: list[Any] = []
    for bound in (spec.gt, spec.ge, spec.lt, spec.le):
        if bound is None:
            continue
        if spec.kind == "int" or spec.whole:
            out += [int(bound) - 1, int(bound), int(bound) + 1]
        else:
            delta = max(abs(bound) * 1e-9, 1e-9)
            out += [bound, bound - delta, bound + delta, bound * 10 + 1, bound - 1e6]
    return out


def _leaf_values(spec: Spec) -> Iterator[tuple[str, Any]]:
    yield "null", None
    yield from (("text", "abc"), ("bool", True), ("object", {}), ("nan", math.nan))
    if spec.kind in ("float", "int"):
        yield "inside", _inside(spec)
        yield "half", 2.5
        yield "list", [_inside(spec)]
        for value in _edges(spec):
            yield f"edge {value!r}", value
    elif spec.kind == "floats":
        good = _inside(spec)
        for n in range(6):
            yield f"length {n}", [good + i for i in range(n)]
        yield "equal items", [good] * max(spec.lengths or (2,))
        yield "text item", ["a"] * max(spec.lengths or (1,))
        yield "half item", [2.5] * max(spec.lengths or (1,))
        yield "big", 10**400
        for value in _edges(spec):
            count = max(spec.lengths or (1,))
            yield f"edge item {value!r}", [value] * count
        yield "comma text", "60,65,70"
        yield "range text", "40:80:1"
    elif spec.kind == "choice":
        for choice in spec.choices:
            yield f"choice {choice}", choice
        yield "other choice", "nope"
        yield "number", 1
    elif spec.kind == "str":
        for text in ("", "   ", "x", "a name"):
            yield f"text {text!r}", text
        yield "number", 1
    elif spec.kind == "bool":
        yield "false", False
        yield "one", 1
        yield "yes", "yes"


#: Whole values given to a speeds block (the object, its text forms, a list).
_SPEEDS_FORMS: list[Any] = [
    "40:80:1",
    "40:80",
    " 40 : 80 : 2 ",
    "60,65,70",
    "60, 65",
    "60",
    "62.5",
    "1e1:2e1:5",
    "a:b:c",
    "80:40:1",
    "0:2000:1",
    "1:2:0",
    "-5:10:1",
    "10:20:30:40",
    "",
    "60,,70",
    "60,abc",
    "60;65",
    "1_0:20:1",
    "nan:20:1",
    "0:10000:0.001",
    [60, 65, 70],
    [70, 60],
    [60, 60],
    [60],
    [],
    [0, 10],
    [2000],
    ["a"],
    [True],
    {"start": 40, "stop": 80, "step": 1},
    {"list": [60, 65]},
    {"start": 40, "stop": 80, "step": 1, "list": [60, 65]},
    {"list": []},
    {"list": None},
    {"start": 40, "stop": 80, "step": 1, "bogus_key": 1},
    5,
    None,
    True,
]

#: Whole values given to ``results`` and to one stored result.
_RESULTS_FORMS: list[Any] = [
    {},
    5,
    [],
    None,
    {"modes": {"data": {}}},
    {"modes": {"data": {"x": [1, 2]}, "fingerprint": "abc", "seconds": 1.5}},
    {"modes": {"data": {}, "extra": 1}},
    {"modes": 5},
    {"modes": {}},
    {"modes": {"data": 5}},
    {"modes": {"data": {}, "fingerprint": 5}},
    {"modes": {"data": {}, "seconds": "slow"}},
    {"modes": {"data": {}, "seconds": True}},
    {"modes": {"data": {}, "method": []}},
    {"modes": {"data": {}, "computed": None}},
    {"modes": {"data": {"x": math.inf}}},
]


_ONE = [1.0]
_COMPENSATOR = ("trail_num", "trail_den", "lead_num", "lead_den")

#: Mutations of several keys at once, for the rules between keys.
_COMBINED: list[dict[str, Any]] = [
    dict(zip([f"control.{k}" for k in _COMPENSATOR], ([1, 0], _ONE, _ONE, _ONE), strict=True)),
    dict(zip([f"control.{k}" for k in _COMPENSATOR], (_ONE, _ONE, [1, 0], _ONE), strict=True)),
    dict(zip([f"control.{k}" for k in _COMPENSATOR], (_ONE, [1, 2], _ONE, [1, 3]), strict=True)),
    dict(zip([f"control.{k}" for k in _COMPENSATOR], ([0], [0, 0], _ONE, _ONE), strict=True)),
    dict(zip([f"control.{k}" for k in _COMPENSATOR], (_ONE, _ONE, [], _ONE), strict=True)),
    dict(zip([f"control.{k}" for k in _COMPENSATOR], (_ONE, _ONE, _ONE, None), strict=True)),
    {"flaps.integral": False, "flaps.lead_width": 900.0, "flaps.trail_width": 1.0},
    {"flaps.integral": False, "flaps.lead_width": 1.0, "flaps.trail_width": 900.0},
    {"flaps.integral": False, "flaps.lead_width": 20.0, "flaps.trail_width": 20.0},
    {"actuator.bandwidth_hz": 2.0, "actuator.damping": 0.7},
    {"storm.ramp_s": 0, "storm.duration_s": 100.0},
    {"bridge.model": "modal", "bridge.modal_file": "modes.json"},
    {"bridge.model": "modal", "bridge.modal_file": None},
    {"bridge.model": "modal", "bridge.spans": None, "bridge.modal_file": "m.json"},
    {"bridge.model": "fe", "bridge.modal_file": "m.json"},
    {"analysis.speeds.start": 50.0, "analysis.speeds.stop": 40.0},
    {"simulation.duration": 1.0, "simulation.time_step": 2.0},
    {"buffeting.band_hz": [2.0, 1.0]},
    {"control.schedule.speeds": [60.0, 50.0]},
    {"envelope.speeds": [60.0, 60.0]},
    {"flaps.count": 2000, "flaps.coverage": 0.5},
]


def _blocks(cls: type[Params] = Session) -> Iterator[tuple[str, type[Params], bool]]:
    """Every block below `cls`: ``(dotted key, class, optional)``."""
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if "block" in f.metadata:
            sub = f.metadata["block"]
            yield sub.path, sub, bool(f.metadata.get("optional"))
            yield from _blocks(sub)


def mutations(data: dict) -> Iterator[tuple[str, dict]]:
    """``(what, mutated copy of data)`` for each mutation of the session `data`."""

    def with_value(key: str, value: Any) -> dict:
        out = copy.deepcopy(data)
        set_path(out, key, copy.deepcopy(value))
        return out

    def without(key: str) -> dict:
        out = copy.deepcopy(data)
        _remove(out, key)
        return out

    for key, spec in field_specs(Session).items():
        for name, value in _leaf_values(spec):
            yield f"{key} = {name}", with_value(key, value)
        yield f"{key} missing", without(key)
    for key, _cls, _optional in _blocks():
        for value in (None, [], "text", 5):
            yield f"{key} = {value!r}", with_value(key, value)
        yield f"{key} missing", without(key)
        yield f"{key} with an unknown key", with_value(f"{key}.{_UNKNOWN}", 1)
        if key in _TEXT_BLOCKS:
            for value in _SPEEDS_FORMS:
                yield f"{key} = {value!r}", with_value(key, value)
    for values in _COMBINED:
        out = copy.deepcopy(data)
        for key, value in values.items():
            set_path(out, key, copy.deepcopy(value))
        yield f"{sorted(values)[0]} with {values}", out
    yield "unknown top key", with_value(_UNKNOWN, 1)
    for value in _RESULTS_FORMS:
        yield f"results = {value!r}", with_value("results", value)
    for version in (0, 1, 2, FORMAT_VERSION, FORMAT_VERSION + 1, 1.0, True, "2"):
        yield f"version = {version!r}", with_value("version", version)


def loader_verdict(data: dict) -> tuple[bool, list[tuple[str, str]]]:
    """Whether the loader accepts `data` unrepaired, and its problems ``(key, message)``."""
    try:
        session = validate(data)
    except InputError as exc:
        return False, [(p.path, p.message) for p in exc.problems]
    dropped = [w for w in load_warnings(session) if "dropped" in w]
    return not dropped, [("results", w) for w in dropped]


def _excepted(problems: list[tuple[str, str]], what: str) -> set[tuple[str, str]]:
    """The exceptions that explain every problem, or the empty set if one is unexplained.

    `what` names the mutation: a speeds block set to a text (`TEXT_EXCEPTION`)
    explains every problem below that block.
    """
    found = set()
    text_block = next((b for b in _TEXT_BLOCKS if what.startswith(f"{b} = '")), None)
    for path, message in problems:
        if text_block and (path == text_block or path.startswith(f"{text_block}.")):
            found.add((text_block, TEXT_EXCEPTION))
            continue
        match = next(
            (
                (key, fragment)
                for key, fragment in EXCEPTIONS
                if (not key or path == key or path.startswith(f"{key}.")) and fragment in message
            ),
            None,
        )
        if match is None:
            return set()
        found.add(match)
    return found


def _cases() -> list[tuple[str, str, dict]]:
    cases = []
    for name in bundled_names():
        data = json.loads(bundled_path(name).read_text())
        cases += [(name, what, mutated) for what, mutated in mutations(data)]
    return cases


CASES = _cases()


def test_the_schema_and_the_loader_give_the_same_verdict():
    disagreements = []
    used: set[tuple[str, str]] = set()
    for name, what, data in CASES:
        schema_ok = VALIDATOR.is_valid(data)
        loader_ok, problems = loader_verdict(data)
        if schema_ok == loader_ok:
            continue
        excepted = _excepted(problems, what) if schema_ok and not loader_ok else set()
        if excepted:
            used |= excepted
            continue
        disagreements.append(f"{name}: {what}: schema {schema_ok}, loader {loader_ok} {problems}")
    assert not disagreements, "\n".join(disagreements[:40]) + f"\n({len(disagreements)} in all)"
    assert set(EXCEPTIONS) - used == set(), "exceptions no mutation reaches"
    assert {(b, TEXT_EXCEPTION) for b in _TEXT_BLOCKS} <= used


def test_the_mutations_cover_every_key_and_both_verdicts():
    """Every declared key is mutated, and both verdicts occur (the test can fail)."""
    keys = {what.split(" ")[0] for _, what, _ in CASES}
    assert set(field_specs(Session)) <= keys
    verdicts = {VALIDATOR.is_valid(data) for _, _, data in CASES[:400]}
    assert verdicts == {True, False}
    assert len(CASES) > 3000


@pytest.mark.parametrize("name", bundled_names())
def test_every_bundled_session_is_valid_under_both(name):
    data = json.loads(bundled_path(name).read_text())
    assert VALIDATOR.is_valid(data)
    assert loader_verdict(data) == (True, [])
