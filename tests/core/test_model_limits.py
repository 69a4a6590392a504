"""Cross-field checks in the one validation path (`core.session.validate`).

What the engine would refuse only when a job runs (too many flaps for the
main span, a model too large for the modal analysis, a compensator given in
part, ...) is refused on load, naming the key, with a message that states
its own limit; the CLI exits with code 2 naming the flag or key.
"""

from __future__ import annotations

import json
import time

import pytest
from typer.testing import CliRunner

from core.errors import InputError
from core.plant import flapped_elements
from core.session import (
    MAX_ELEMENTS,
    bundled_path,
    main_span_elements,
    span_elements,
    validate,
    with_values,
)
from core.session.model_size import shortest_allowed_length
from core.structure import build_mesh
from flaptui.cli import app

runner = CliRunner()


@pytest.fixture(scope="module")
def long_span():
    return validate(json.loads(bundled_path("long-span-2400").read_text()))


def problems(session, values):
    with pytest.raises(InputError) as info:
        with_values(session, values)
    return info.value.problems


def test_more_flaps_than_main_span_elements_are_refused_on_load(great_belt):
    assert main_span_elements(great_belt.bridge.spans, great_belt.bridge.element_length) == 41
    (problem,) = problems(great_belt, {"flaps.count": 1999})
    assert problem.path == "flaps.count"
    assert problem.message.startswith("must be <= 41, the elements of the main span")
    assert "got 1999" in problem.message and "allowed" not in problem.message
    assert with_values(great_belt, {"flaps.count": 41}).flaps.count == 41
    # a coverage replaces the count: a fraction of the main span always fits
    assert with_values(great_belt, {"flaps.count": 1999, "flaps.coverage": 0.5})
    # finer elements give the main span more of them
    assert with_values(great_belt, {"flaps.count": 60, "bridge.element_length": 20.0})


def test_the_engine_refuses_an_explicit_count_with_the_same_message(great_belt):
    (expected,) = problems(great_belt, {"flaps.count": 50})
    with pytest.raises(InputError) as info:
        flapped_elements(great_belt, 50)
    assert info.value.problems == [expected]


def test_layout_counts_fit_the_main_span(great_belt):
    (problem,) = problems(great_belt, {"control.layout_counts": [5, 50, 60]})
    assert problem.path == "control.layout_counts"
    assert problem.message.startswith("each count must be <= 41") and "got 60" in problem.message
    (whole,) = problems(great_belt, {"control.layout_counts": [5, 7.5]})
    assert whole.path == "control.layout_counts" and "whole" in whole.message
    assert problems(great_belt, {"control.layout_counts": []})[0].path == "control.layout_counts"


def test_a_model_beyond_the_size_limit_is_refused_with_its_reason(great_belt):
    (problem,) = problems(great_belt, {"bridge.element_length": 0.3})
    assert problem.path == "bridge.element_length"
    text = problem.message
    assert text.startswith("must be >= 1.348 m for these spans, got 0.3: it gives 8982")
    assert "8982 elements (1784 + 5414 + 1784 in the spans)" in text
    assert f"the limit is {MAX_ELEMENTS} elements" in text and "modal analysis" in text
    assert "allowed" not in text


def test_the_suggested_length_is_the_shortest_within_the_limit(great_belt):
    for spans in [(535.0, 1624.0, 535.0), (535.0, 2400.0, 535.0), (1000.0,), (3.0, 7.0, 3.0)]:
        shortest = shortest_allowed_length(spans)
        assert sum(span_elements(spans, shortest)) <= MAX_ELEMENTS
        assert sum(span_elements(spans, shortest * (1 - 1e-6))) > MAX_ELEMENTS
    assert with_values(great_belt, {"bridge.element_length": 1.348})
    assert sum(span_elements(great_belt.bridge.spans, 1.348)) <= MAX_ELEMENTS


def test_the_mesh_is_divided_as_the_session_counts(great_belt, long_span):
    for session in (great_belt, long_span):
        bridge = session.bridge
        mesh = build_mesh(bridge)
        counts = [int((mesh.element_span == i).sum()) for i in range(len(bridge.spans))]
        assert tuple(counts) == span_elements(bridge.spans, bridge.element_length)
        assert len(mesh.main_elements()) == main_span_elements(bridge.spans, bridge.element_length)
    assert span_elements((100.0, 300.0), 100.0) == (1, 3)  # a whole number is not split again


@pytest.mark.parametrize(
    ("values", "path", "words"),
    [
        ({"flaps.trail_width": 16.0}, "flaps.trail_width", "hinge past mid-chord"),
        ({"flaps.trail_width": 30.0}, "flaps.trail_width", "leave no deck"),
        (
            {"flaps.integral": False, "flaps.trail_width": 40.0},
            "flaps.trail_width",
            "hinge past mid-chord",
        ),
        ({"section.half_chord": 2.5}, "flaps.trail_width", "section.half_chord"),
        (
            {"simulation.time_step": 5.0, "simulation.duration": 2.0},
            "simulation.time_step",
            "must be <= simulation.duration (2 s)",
        ),
        ({"simulation.time_step": 1e-4}, "simulation.time_step", "at most 200,000"),
        ({"simulation.speeds": []}, "simulation.speeds", "at least one"),
        ({"control.trail_num": [1.0]}, "control.trail_den", "all four polynomials"),
        (
            {
                "control.trail_num": [1.0, 2.0, 3.0],
                "control.trail_den": [1.0, 1.0],
                "control.lead_num": [1.0],
                "control.lead_den": [1.0, 1.0],
            },
            "control.trail_num",
            "proper",
        ),
        (
            {
                "control.trail_num": [1.0],
                "control.trail_den": [1.0, 1.0],
                "control.lead_num": [1.0],
                "control.lead_den": [0.0],
            },
            "control.lead_den",
            "non-zero",
        ),
        ({"aero.roger_poles": [0.1, 0.1, 0.5, 1.0]}, "aero.roger_poles", "distinct"),
        ({"control.speeds.start": 0.0}, "control.speeds.start", "> 0"),
    ],
)
def test_parameter_only_engine_refusals_are_made_on_load(great_belt, values, path, words):
    found = problems(great_belt, values)
    assert [p.path for p in found] == [path]
    assert words in found[0].message


def test_a_valid_compensator_and_flap_widths_still_load(great_belt):
    compensator = {
        "control.trail_num": [0.0, 1.0],  # a leading zero carries no degree
        "control.trail_den": [1.0, 1.0],
        "control.lead_num": [2.0],
        "control.lead_den": [1.0, 3.0],
    }
    assert with_values(great_belt, compensator).control.lead_num == (2.0,)
    assert with_values(great_belt, {"flaps.integral": False, "flaps.trail_width": 30.0})


def test_the_cli_refuses_them_before_running(tmp_path):
    started = time.perf_counter()
    bad = runner.invoke(app, ["modes", "great-belt", "--set", "bridge.element_length=0.3"])
    assert bad.exit_code == 2
    assert "bridge.element_length" in bad.stderr and "the limit is 2000" in bad.stderr
    flaps = runner.invoke(app, ["modes", "great-belt", "--set", "flaps.count=1999"])
    assert flaps.exit_code == 2 and "flaps.count" in flaps.stderr
    robust = runner.invoke(app, ["robust", "great-belt", "--flaps", "1999", "--design", "fe"])
    assert robust.exit_code == 2 and "--flaps (flaps.count)" in robust.stderr
    print(f"three refusals in {time.perf_counter() - started:.2f} s")
    assert time.perf_counter() - started < 30  # nothing was computed (a run takes minutes)


def test_bundled_sessions_are_within_every_limit(great_belt, long_span):
    for session in (great_belt, long_span):
        assert validate(session.to_dict()) == session
