"""The job layer: requests resolve every default from the session, checked by its schema."""

from __future__ import annotations

import pytest

from core.errors import InputError
from core.jobs import (
    JOBS,
    LayoutRequest,
    ModesRequest,
    PlantRequest,
    RobustRequest,
    SimulationRequest,
    StabilityRequest,
    StudyRequest,
    run_job,
)
from core.session import load_session, validate
from core.session.checks import check_key, speed_range, with_values


@pytest.fixture(scope="module")
def long_span():
    return load_session("long-span-2400")[0]


def schema_message(session, key, value) -> str:
    """What the session file itself says about `value` at `key`."""
    data = session.to_dict()
    node = data
    *parents, leaf = key.split(".")
    for part in parents:
        node = node[part]
    node[leaf] = value
    with pytest.raises(InputError) as info:
        validate(data)
    return str(info.value)


@pytest.mark.parametrize(
    ("request_type", "field", "key", "value"),
    [
        (RobustRequest, "gamma_factor", "control.gamma_factor", 0.5),
        (RobustRequest, "gamma_factor", "control.gamma_factor", float("nan")),
        (RobustRequest, "order", "control.order", 0),
        (RobustRequest, "order", "control.order", 2.5),
        (RobustRequest, "design", "control.design", "wing"),
        (RobustRequest, "flaps", "flaps.count", 0),
        (RobustRequest, "coverage", "flaps.coverage", 1.5),
        (LayoutRequest, "target_gamma", "control.target_gamma", 1.0),
        (LayoutRequest, "design", "control.layout_design", "section"),
        (SimulationRequest, "duration", "simulation.duration", -1.0),
        (StabilityRequest, "model", "analysis.model", "beam"),
        (ModesRequest, "count", "analysis.mode_count", 0),
        (PlantRequest, "speed", "control.plant_speed", 0.0),
    ],
)
def test_a_request_accepts_exactly_what_the_session_key_accepts(
    long_span, request_type, field, key, value
):
    with pytest.raises(InputError) as info:
        request_type(**{field: value}).resolve(long_span)
    assert info.value.paths == [key]
    assert str(info.value) == schema_message(long_span, key, value)


def test_speeds_are_checked_by_the_speed_range_block(long_span):
    with pytest.raises(InputError) as info:
        RobustRequest(speeds="70:60:2").resolve(long_span)
    assert info.value.paths == ["control.speeds.stop"]
    assert speed_range("control.speeds", "47:65:3") == [47, 50, 53, 56, 59, 62, 65]
    resolved = RobustRequest(speeds="47:65:3").resolve(long_span)
    assert resolved.session.control.speeds.values() == [47, 50, 53, 56, 59, 62, 65]


def test_text_is_typed_by_the_key_and_none_means_null(long_span):
    session = with_values(long_span, {"control.order": 20})
    resolved = RobustRequest(order="none", gamma_factor="1.3").resolve(session)
    assert resolved.session.control.order is None
    assert resolved.session.control.gamma_factor == 1.3
    assert RobustRequest().resolve(session).session.control.order == 20  # not given: the session's


def test_a_flap_count_replaces_a_coverage_and_not_both(long_span):
    covered = with_values(long_span, {"flaps.coverage": 0.5})
    resolved = RobustRequest(flaps=7).resolve(covered).session
    assert resolved.flaps.count == 7 and resolved.flaps.coverage is None
    with pytest.raises(InputError) as info:
        RobustRequest(flaps=7, coverage=0.5).resolve(long_span)
    assert info.value.paths == ["coverage"]


def test_fields_without_a_key_are_checked_by_their_own_spec(long_span):
    with pytest.raises(InputError) as info:
        StudyRequest(varies=("flaps.count=5,7",), workers=0, out_path="x").resolve(long_span)
    assert info.value.paths == ["workers"]
    with pytest.raises(InputError) as info:
        PlantRequest(model="wing").resolve(long_span)
    assert info.value.paths == ["model"]


def test_every_problem_is_reported_at_once(long_span):
    with pytest.raises(InputError) as info:
        RobustRequest(gamma_factor=0.1, order=-3, design="x").resolve(long_span)
    assert sorted(info.value.paths) == ["control.design", "control.gamma_factor", "control.order"]


def test_the_session_is_not_changed_and_keeps_its_folder(long_span):
    resolved = RobustRequest(gamma_factor=2.0).resolve(long_span)
    assert long_span.control.gamma_factor == 1.1
    assert getattr(resolved.session, "_origin", None) == getattr(long_span, "_origin", None)


def test_check_key_names_the_key():
    with pytest.raises(InputError) as info:
        check_key("control.gamma_factor", "x")
    assert info.value.paths == ["control.gamma_factor"]
    with pytest.raises(InputError):
        check_key("control.speeds", 1.0)  # a block, not a parameter


def test_run_job_checks_the_name_and_the_request(long_span):
    with pytest.raises(InputError):
        run_job("flutter", long_span)
    with pytest.raises(InputError) as info:
        run_job("modes", long_span, RobustRequest())
    assert info.value.problems[0].path == "request" and "ModesRequest" in str(info.value)


def test_registry_names_are_result_kinds():
    from core.review import RESULT_KINDS

    stored = {name for name, job in JOBS.items() if job.stored}
    assert set(RESULT_KINDS) <= stored


def test_modes_job_equals_the_stage_function(long_span):
    from core.structure import run_modes

    assert run_job("modes", long_span).to_dict() == run_modes(long_span, 6).to_dict()
    counted = run_job("modes", long_span, ModesRequest(count=2)).to_dict()
    assert counted == run_modes(long_span, 2).to_dict()


def test_layout_counts_must_be_whole(long_span):
    with pytest.raises(InputError) as info:
        run_job("layout", long_span, LayoutRequest(counts="5,7.5"))
    assert info.value.paths == ["control.layout_counts"]


def test_one_speed_list_rule_for_ranges_and_lists():
    from core.session import speed_list

    assert speed_list("control.speeds", "50:54:2") == [50, 52, 54]
    assert speed_list("control.speeds", [54, 50, 54]) == [50, 54]
    assert speed_list("analysis.speeds", [0.0, 10.0]) == [0.0, 10.0]
    for raw, positive in (([0.0], True), ([1001.0], False), ([float("inf")], False), ([], False)):
        with pytest.raises(InputError) as info:
            speed_list("control.speeds", raw, positive=positive, name="speeds")
        assert info.value.paths == ["speeds"]


def test_a_misspelt_key_fails_when_the_request_is_declared():
    from dataclasses import dataclass

    from core.jobs import Request, option

    with pytest.raises(TypeError, match=r"control\.gama_factor"):

        @dataclass(frozen=True, kw_only=True)
        class Broken(Request):
            gamma_factor: float | None = option(key="control.gama_factor")


def test_docs_hold_the_current_request_table():
    from pathlib import Path

    from core.jobs.reference import request_markdown

    doc = Path(__file__).parents[2] / "docs" / "architecture.md"
    assert request_markdown() in doc.read_text(), (
        "docs/architecture.md is out of date: regenerate with `python -m core.jobs.reference`"
    )
