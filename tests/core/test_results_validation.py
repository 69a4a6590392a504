"""Stored results on load: an invalid one is dropped with a warning, the parameters load.

`clean_results` is the one check every face uses (`validate` and
`load_session` apply it); the warnings name each dropped result.  A
hypothesis strategy throws arbitrary JSON at ``results`` and at the
parameters: loading raises nothing but `InputError`, and what loads is
clean (finite numbers, valid text) and summarised and reported without error.
"""

from __future__ import annotations

import copy
import json
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core.errors import InputError
from core.review import result_summary
from core.session import (
    Session,
    clean_results,
    field_specs,
    load_session,
    load_warnings,
    validate,
)

GOOD = {
    "fingerprint": "abc",
    "flaptui": "0.1",
    "computed": "2026-01-01T00:00:00+00:00",
    "seconds": 1.5,
    "method": {"model": "fe"},
    "data": {"order": 4, "unstable": 0, "poles": {"real": [-0.1], "imag": [1.0]}},
}

BAD = {
    "not an object": 3,
    "a list": [GOOD],
    "no data": {"fingerprint": "abc"},
    "data not an object": {"data": [1, 2]},
    "NaN": {"data": {"x": [1.0, float("nan")]}},
    "infinity": {"data": {"x": {"y": float("inf")}}},
    "huge integer": {"data": {"x": 10**400}},
    "lone surrogate": {"data": {"label": "a\ud800b"}},
    "surrogate key": {"data": {"a\udc00": 1}},
    "method not an object": {"data": {}, "method": [1]},
    "fingerprint not text": {"data": {}, "fingerprint": 5},
    "computed not text": {"data": {}, "computed": {"a": 1}},
    "seconds not a number": {"data": {}, "seconds": "fast"},
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_an_invalid_result_is_dropped_with_a_warning(gb_data, case):
    data = {**gb_data, "results": {"plant": GOOD, "bad": BAD[case]}}
    cleaned, warnings = clean_results(data)
    assert list(cleaned["results"]) == ["plant"]
    assert len(warnings) == 1 and warnings[0].startswith("results.bad:"), warnings
    assert "dropped" in warnings[0]
    assert data["results"]["bad"] is BAD[case]  # the input is not changed
    session = validate(data)  # the parameters load
    assert list(session.results) == ["plant"]
    assert load_warnings(session) == tuple(warnings)


def test_valid_results_are_kept_as_they_are(gb_data):
    data = {**gb_data, "results": {"plant": GOOD, "other": {"data": {}}}}
    cleaned, warnings = clean_results(data)
    assert warnings == [] and cleaned["results"] == data["results"]
    assert load_warnings(validate(data)) == ()


def test_results_that_are_not_an_object(gb_data):
    for garbage in ([1], "x", 5, None):
        cleaned, warnings = clean_results({**gb_data, "results": garbage})
        assert cleaned["results"] == {} and warnings[0].startswith("results:")
        assert validate({**gb_data, "results": garbage}).results == {}


def test_no_results_and_not_a_session():
    assert clean_results({"name": "x"}) == ({"name": "x"}, [])
    assert clean_results([1, 2]) == ([1, 2], [])


def test_load_session_keeps_the_warnings(tmp_path, gb_data):
    path = tmp_path / "s.json"
    text = json.dumps({**gb_data, "results": {"modes": {"data": {"f": float("nan")}}}})
    path.write_text(text)  # json writes NaN, as a careless tool would
    session, _ = load_session(path)
    assert session.results == {}
    (warning,) = load_warnings(session)
    assert "results.modes" in warning and "non-finite" in warning


def test_a_lone_surrogate_in_text_is_refused(gb_data):
    with pytest.raises(InputError) as info:
        validate({**gb_data, "name": "x\udcff"})
    assert info.value.paths == ["name"]


def test_format_and_version_are_required(gb_data):
    for key in ("format", "version"):
        data = copy.deepcopy(gb_data)
        del data[key]
        with pytest.raises(InputError) as info:
            validate(data)
        assert info.value.paths == [key]


def test_huge_numbers_are_refused_by_key(gb_data):
    for key, value in (("bridge.sag", 10**4000), ("analysis.mode_count", 10**4000)):
        data = copy.deepcopy(gb_data)
        block, name = key.split(".")
        data.setdefault(block, {})[name] = value
        with pytest.raises(InputError) as info:
            validate(data)
        assert info.value.paths == [key]
        assert len(str(info.value)) < 300


# --------------------------------------------------------------------------
# Hypothesis: arbitrary JSON in the results and in the parameters
# --------------------------------------------------------------------------

scalars = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**400), max_value=10**400)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8)
)
json_values = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4)
    ),
    max_leaves=20,
)
kinds = st.sampled_from(["modes", "stability", "plant", "robust", "simulation", "study", "x"])
records = st.fixed_dictionaries(
    {},
    optional={
        "fingerprint": json_values,
        "computed": json_values,
        "flaptui": json_values,
        "method": json_values,
        "seconds": json_values,
        "data": st.dictionaries(
            st.sampled_from(
                [
                    "modes",
                    "critical",
                    "speeds",
                    "gamma",
                    "order",
                    "unstable",
                    "dof",
                    "controller_order",
                    "branches",
                    "model",
                    "aero",
                    "states",
                ]
            ),
            json_values,
            max_size=6,
        )
        | json_values,
    },
)
results = st.dictionaries(kinds, records | json_values, max_size=4) | json_values


def is_clean(value) -> bool:
    stack = [value]
    while stack:
        item = stack.pop()
        if isinstance(item, float) and not math.isfinite(item):
            return False
        if isinstance(item, dict):
            stack.extend(item.values())
        elif isinstance(item, list):
            stack.extend(item)
    return True


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(results=results)
def test_any_results_load_clean_and_are_summarised_and_reported(great_belt_data, results):
    from flaptui.report import build_report, to_html, to_markdown

    session = validate({**great_belt_data, "results": results})
    stored = session.to_dict()["results"]
    assert is_clean(stored)
    json.dumps(stored, allow_nan=False).encode("utf-8")
    assert clean_results(session.to_dict())[1] == []
    summary = result_summary(session)
    json.dumps(summary, allow_nan=False)
    blocks = build_report(session, "s.json")
    to_markdown(blocks).encode("utf-8")
    to_html(blocks).encode("utf-8")


SPECS = field_specs(Session)


@settings(max_examples=200, deadline=None)
@given(key=st.sampled_from(sorted(SPECS)), value=json_values)
def test_any_value_of_any_key_is_accepted_or_refused_by_key(great_belt_data, key, value):
    data = copy.deepcopy(great_belt_data)
    node = data
    *parents, last = key.split(".")
    for part in parents:
        if not isinstance(node.get(part), dict):
            node[part] = {}
        node = node[part]
    node[last] = value
    try:
        validate(data)
    except InputError as exc:
        assert exc.problems
        for problem in exc.problems:
            str(problem).encode("utf-8")
            assert len(problem.message) < 400
