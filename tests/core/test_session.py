"""Loading, validating, overriding and saving sessions."""

from __future__ import annotations

import copy
import json
import math
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core.errors import InputError
from core.session.bridge import Cables
from core.session.files import (
    apply_overrides,
    bundled_names,
    fingerprint,
    load_session,
    save_session,
    set_path,
)
from core.session.reference import reference_markdown
from core.session.schema import json_schema
from core.session.session import FORMAT_VERSION, Session, validate
from core.session.spec import field_specs


def problems_of(data) -> list[str]:
    with pytest.raises(InputError) as info:
        validate(data)
    return [str(p) for p in info.value.problems]


def test_bundled_sessions_load(great_belt):
    assert {"great-belt", "long-span-2400"} <= set(bundled_names())
    for name in bundled_names():
        session, path = load_session(name)
        assert path.is_file()
        assert session.name


def test_round_trip_is_identical(great_belt, tmp_path):
    path = save_session(great_belt, tmp_path / "s.json")
    again, _ = load_session(path)
    assert again == great_belt
    assert fingerprint(again) == fingerprint(great_belt)


@pytest.mark.parametrize(
    ("key", "value", "fragment"),
    [
        ("bridge.cables.area", -1, "must be > 0, got -1"),
        ("bridge.cables.area", 0, "must be > 0"),
        ("bridge.girder.E", float("nan"), "finite"),
        ("bridge.element_length", 0.0, "must be > 0"),
        ("bridge.element_length", 600.0, "shortest span"),
        ("bridge.sag", 1624.0, "smaller than the main span"),
        ("bridge.spans", [535.0, 1624.0], "list of 1 or 3 numbers"),
        ("bridge.spans", [535.0, -1.0, 535.0], "list of 1 or 3"),
        ("bridge.girder.mass", "heavy", "must be a number"),
        ("bridge.supports.tower_lateral", "yes", "true or false"),
        ("bridge.cables.stretch", "fixed", '"shared" | "per-span"'),
        ("bridge.damping_ratio", 1.0, "< 1"),
        ("aero.rho", -1.225, "> 0"),
        ("flaps.count", 2.5, "integer"),
        ("analysis.speeds.step", 0, "> 0"),
    ],
)
def test_bad_values_name_the_key(gb_data, key, value, fragment):
    set_path(gb_data, key, value)
    problems = problems_of(gb_data)
    assert any(p.startswith(f"{key}:") and fragment in p for p in problems), problems


def test_every_problem_is_reported(gb_data):
    set_path(gb_data, "bridge.cables.area", -1)
    set_path(gb_data, "bridge.girder.J", 0)
    set_path(gb_data, "aero.rho", "air")
    paths = {p.split(":")[0] for p in problems_of(gb_data)}
    assert {"bridge.cables.area", "bridge.girder.J", "aero.rho"} <= paths


def test_unknown_and_missing_keys(gb_data):
    gb_data["bridge"]["girder"]["colour"] = "red"
    del gb_data["bridge"]["cables"]["area"]
    gb_data["extra"] = 1
    problems = problems_of(gb_data)
    assert any(p.startswith("bridge.girder.colour: unknown key") for p in problems)
    assert any(p.startswith("bridge.cables.area: missing") for p in problems)
    assert any(p.startswith("extra: unknown key") for p in problems)


def test_newer_version_is_refused(gb_data):
    gb_data["version"] = FORMAT_VERSION + 1
    assert any("newer" in p and p.startswith("version") for p in problems_of(gb_data))


def test_wrong_format_name(gb_data):
    gb_data["format"] = "something-else"
    assert any(p.startswith("format:") for p in problems_of(gb_data))


def test_file_errors(tmp_path, great_belt_data):
    truncated = tmp_path / "t.json"
    truncated.write_text(json.dumps(great_belt_data)[:200])
    with pytest.raises(InputError, match="invalid JSON at line"):
        load_session(truncated)
    with pytest.raises(InputError, match="is a directory"):
        load_session(tmp_path)
    with pytest.raises(InputError, match="no such file"):
        load_session(tmp_path / "missing.json")
    array = tmp_path / "a.json"
    array.write_text("[1, 2]")
    with pytest.raises(InputError, match="JSON object"):
        load_session(array)
    binary = tmp_path / "b.json"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(InputError, match="UTF-8"):
        load_session(binary)


def test_overrides_are_typed_by_the_schema(gb_data):
    data = apply_overrides(
        gb_data,
        [
            "bridge.cables.area=0.5",
            "bridge.spans=500,1600,500",
            "bridge.cables.stretch=per-span",
            "bridge.supports.tower_lateral=false",
            "analysis.speeds=10:60:5",
            "flaps.count=7",
            "bridge.cables.horizontal_tension=null",
        ],
    )
    session = validate(data)
    assert session.bridge.cables.area == 0.5
    assert session.bridge.spans == (500.0, 1600.0, 500.0)
    assert session.bridge.cables.stretch == "per-span"
    assert session.bridge.supports.tower_lateral is False
    assert session.analysis.speeds.values()[:2] == [10.0, 15.0]
    assert session.analysis.speeds.values()[-1] == 60.0
    assert session.flaps.count == 7
    assert session.bridge.cables.horizontal_tension is None


def test_bad_overrides_name_the_key(gb_data):
    with pytest.raises(InputError, match=r"^bridge\.cables\.colour: unknown key"):
        apply_overrides(gb_data, ["bridge.cables.colour=1"])
    with pytest.raises(InputError, match=r"dotted\.key=value"):
        apply_overrides(gb_data, ["bridge.cables.area"])
    data = apply_overrides(gb_data, ["bridge.cables.area=abc"])
    assert any(p.startswith("bridge.cables.area: must be a number") for p in problems_of(data))


def test_section_overrides_create_the_block(gb_data):
    gb_data["section"] = None
    session = validate(apply_overrides(gb_data, ["section.mass=20000"]))
    assert session.section.mass == 20000.0
    assert session.section.f_pitch is None  # still derived from the bridge


def test_save_is_atomic(great_belt, tmp_path, monkeypatch):
    path = tmp_path / "s.json"
    save_session(great_belt, path)
    before = path.read_bytes()

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        save_session(great_belt, path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["s.json"]  # no temp file left


def test_direct_construction_validates():
    with pytest.raises(InputError, match=r"bridge\.cables\.area: must be > 0, got -1"):
        Cables(
            E=2e11,
            area=-1,
            half_spacing=13.5,
            diameter=0.75,
            mass=3745,
            horizontal_tension=None,
            min_hanger=10,
        )


def test_schema_and_reference_cover_every_key():
    schema = json_schema()
    assert "bridge" in schema["required"]
    assert "spans" in schema["properties"]["bridge"]["else"]["required"]
    assert schema["properties"]["bridge"]["then"]["required"] == ["modal_file"]
    cables = schema["properties"]["bridge"]["properties"]["cables"]["anyOf"][0]["properties"]
    assert cables["area"]["exclusiveMinimum"] == 0
    table = reference_markdown()
    for key in field_specs(Session):
        assert f"`{key}`" in table


def test_schema_names_its_version_and_units():
    from jsonschema import Draft202012Validator

    schema = json_schema()
    Draft202012Validator.check_schema(schema)  # the extra "unit" keyword is allowed
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["$id"] == f"https://flaptui.example/schema/session-v{FORMAT_VERSION}.json"
    bridge = schema["properties"]["bridge"]["properties"]
    assert bridge["spans"]["unit"] == "m"
    assert bridge["girder"]["anyOf"][0]["properties"]["E"]["unit"] == "Pa"
    speeds = schema["properties"]["analysis"]["properties"]["speeds"]["anyOf"][0]
    assert speeds["properties"]["step"]["unit"] == "m/s"
    assert "unit" not in bridge["damping_ratio"]  # a ratio has no unit
    units = {spec.unit for spec in field_specs(Session).values()} - {""}
    assert {"m/s", "Hz", "kg/m", "deg", "s"} <= units


@pytest.mark.parametrize(
    ("text", "speeds"),
    [
        ("60:70:5", [60.0, 65.0, 70.0]),
        ("60:62", [60.0, 61.0, 62.0]),
        ("60,65,70", [60.0, 65.0, 70.0]),
        (" 70, 60 ,65", [60.0, 65.0, 70.0]),
        ("62.5", [62.5]),
        ("[65, 60]", [60.0, 65.0]),
        ('{"start": 60, "stop": 64, "step": 2}', [60.0, 62.0, 64.0]),
    ],
)
def test_every_speeds_form_on_every_face(gb_data, text, speeds):
    from core.session import speed_list

    for key in ("analysis.speeds", "control.speeds", "buffeting.speeds"):
        session = validate(apply_overrides(gb_data, [f"{key}={text}"]))
        block = session.analysis if key.startswith("analysis") else getattr(session, key[:-7])
        assert block.speeds.values() == speeds
        again = validate(json.loads(json.dumps(session.to_dict())))  # saved and read back
        assert again == session
        assert speed_list(key, text if not text.startswith(("[", "{")) else json.loads(text)) == (
            speeds
        )


@pytest.mark.parametrize("text", ["a:b:c", "60,,70", "60;65", "1_0:20:1", "nan:20:1", ""])
def test_a_bad_speeds_text_names_both_forms(gb_data, text):
    data = copy.deepcopy(gb_data)
    data["control"] = {"speeds": text}
    expected = "must be start:stop:step or a list of speeds like 60,65,70, got"
    assert any(p.startswith(f"control.speeds: {expected}") for p in problems_of(data))
    from core.session import speed_list

    with pytest.raises(InputError, match=expected):
        speed_list("control.speeds", text)


def test_a_listed_speeds_block_saves_as_its_list_and_a_range_as_before(great_belt):
    assert great_belt.to_dict()["analysis"]["speeds"] == {"start": 0.0, "stop": 100.0, "step": 1.0}
    session = validate(apply_overrides(great_belt.to_dict(), ["control.speeds=65,60"]))
    assert session.to_dict()["control"]["speeds"] == [60.0, 65.0]
    assert (session.control.speeds.start, session.control.speeds.stop) == (60.0, 65.0)
    assert session.control.speeds.text() == "60,65"


def test_docs_hold_the_current_reference_table():
    from pathlib import Path

    doc = Path(__file__).parents[2] / "docs" / "sessions.md"
    assert reference_markdown() in doc.read_text(), (
        "docs/sessions.md is out of date: regenerate with `python -m core.session.reference`"
    )


def test_fingerprint_ignores_name_and_results(great_belt):
    import dataclasses

    renamed = dataclasses.replace(great_belt, name="other", results={"modes": {}})
    assert fingerprint(renamed) == fingerprint(great_belt)
    changed = dataclasses.replace(great_belt, aero=dataclasses.replace(great_belt.aero, rho=1.2))
    assert fingerprint(changed) != fingerprint(great_belt)


# --- property-based: the loader only returns a valid session or raises InputError

json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**6), 10**6)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4)
    ),
    max_leaves=12,
)
leaf_keys = sorted(field_specs(Session))


def _check_loader(data) -> None:
    try:
        session = validate(data)
    except InputError as exc:
        assert exc.problems and all(str(p) for p in exc.problems)
        return
    assert isinstance(session, Session)
    assert session.bridge.sag < session.bridge.main_span
    for value in (session.bridge.sag, session.bridge.cables.area, session.aero.rho):
        assert math.isfinite(value) and value > 0


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=json_values)
def test_random_documents(data):
    _check_loader(data)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    mutations=st.lists(
        st.tuples(
            st.sampled_from([*leaf_keys, "bridge", "aero", "bridge.cables", "junk"]), json_values
        ),
        min_size=1,
        max_size=4,
    )
)
def test_mutated_sessions(great_belt_data, mutations):
    import copy

    data = copy.deepcopy(great_belt_data)
    for key, value in mutations:
        set_path(data, key, value)
    _check_loader(data)
