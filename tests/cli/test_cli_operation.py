"""`flaptui schedule`, `flaptui envelope`, `flaptui storm` / `simulate --storm` (issue 15):
bad requests exit 2 naming what is wrong, a small real run of each gives the issue's
JSON, and the study records a point's operating envelope."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from core.study import run_point
from flaptui.cli import app

runner = CliRunner()

#: A small Great Belt: three flaps, design speeds 8 m/s apart around its flutter speed
#: (77.4 m/s), three envelope speeds.
SMALL = [
    "--set",
    "flaps.count=3",
    "--set",
    "control.schedule.speeds=64,72,80",
    "--set",
    "envelope.speeds=64,72,80",
]


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["storm", "great-belt", "--storm", "40:abc"], "--storm"),
        (["simulate", "great-belt", "--fixed"], "--storm"),
        (["simulate", "great-belt", "--storm", "40:60:100", "--speed", "50"], "--speed"),
        (["storm", "great-belt", "--storm", "40:60:-5"], "--storm"),
        (["envelope", "great-belt", "--design", "section"], "design"),
        (["schedule", "great-belt", "--speeds", "70,60"], "control.schedule.speeds"),
        (["envelope", "great-belt", "--speeds", "80:70:1"], "envelope.speeds"),
    ],
)
def test_bad_requests_exit_2_naming_the_option(args, words):
    result = runner.invoke(app, args)
    assert result.exit_code == 2, result.output
    assert words in result.stderr and "Traceback" not in result.output


def test_schedule_json_and_text():
    args = ["schedule", "great-belt", *SMALL, "--no-pointwise"]
    result = runner.invoke(app, [*args, "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["speeds"][0] == 64.0 and data["speeds"][-1] == 80.0
    assert data["checks"] and all(c["gamma_pointwise"] is None for c in data["checks"])
    assert data["open_loop"]["flutter"] == pytest.approx(77.43, abs=0.05)


def test_envelope_json_has_the_issue_keys_and_says_what_limits_it():
    """A flap limit no design meets at these speeds: the limit is the flap angle (that a
    tighter limit never raises the speed limit is tests/core/test_envelope.py's)."""
    args = ["envelope", "great-belt", *SMALL, "--set", "actuator.max_angle_deg=0.01"]
    result = runner.invoke(app, [*args, "--resolution", "1", "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    for key in ("speeds", "criteria", "speed_limit", "limited_by", "open_loop_limit"):
        assert key in data
    for name in ("stable", "gamma", "delay_margin", "flap_angle", "flap_rate", "single_failure"):
        entry = data["criteria"][name]
        assert set(entry) >= {"values", "limit", "ok"}
        assert len(entry["values"]) == len(entry["ok"]) == len(data["speeds"])
    assert len(data["grid"]) == 3 and set(data["speeds"]) >= {data["grid"][0]}
    assert data["method"] == "bisection" and data["resolution"] == 1.0
    assert data["open_loop_limit"] == pytest.approx(77.43, abs=0.05)
    # the grid's bracket is [64, 72): the search resolves it to --resolution
    assert 64.0 <= data["speed_limit"] < 72.0 and data["limited_by"] == "flap_angle"
    above = next(u for u in data["speeds"] if u > data["speed_limit"])
    assert above - data["speed_limit"] <= 1.0
    assert "flap_angle" in data["limited_by_text"]


def test_a_study_point_records_its_operating_envelope(great_belt):
    data = great_belt.to_dict()
    data["flaps"]["count"] = 3
    data["control"]["schedule"]["speeds"] = [64.0, 72.0, 80.0]
    data["envelope"]["speeds"] = [64.0, 72.0]
    settings = {"design": "section", "speeds": [70.0], "envelope": True}
    record = run_point(data, settings, params={"flaps.count": 3})
    assert record["status"] == "ok", record["error"]
    assert record["speed_limit"] in (None, 64.0, 72.0)
    assert isinstance(record["limited_by"], str) and record["limited_by_text"]
    assert record["open_loop_limit"] == pytest.approx(77.43, abs=0.05)
    without = run_point(data, {"design": "section", "speeds": [70.0]})
    assert without["speed_limit"] is None and without["limited_by"] is None
