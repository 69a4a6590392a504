"""`report` and `diff`: design review from saved sessions."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from core.review import result_record
from core.session import bundled_path, save_session, validate
from core.stability import run_stability
from flaptui.cli import app

runner = CliRunner()


def session_with_stability(tmp_path):
    data = json.loads(bundled_path("great-belt").read_text())
    session = validate(data)
    result = run_stability(session, speeds=[float(u) for u in range(70, 96)])
    data["results"] = {"stability": result_record(session, "stability", result.to_dict())}
    target = tmp_path / "gb.json"
    save_session(validate(data), target)
    return target


def test_report_holds_the_critical_speeds(tmp_path):
    target = session_with_stability(tmp_path)
    result = runner.invoke(app, ["report", str(target)])
    assert result.exit_code == 0, result.output
    text = result.stdout
    assert "# Design review: Great Belt East Bridge" in text
    assert "flutter 77.4 m/s" in text and "divergence 81.0 m/s" in text
    assert "Stability (current)" in text
    assert "## 2. Aeroelastic stability" in text  # the validation table of that model
    assert "OUT OF DATE" not in text


def test_changed_parameter_marks_results_out_of_date(tmp_path):
    target = session_with_stability(tmp_path)
    result = runner.invoke(app, ["report", str(target), "--set", "aero.rho=1.2"])
    assert result.exit_code == 0, result.output
    assert "Stability (OUT OF DATE)" in result.stdout
    assert "| aero.rho | 1.2 | kg/m^3 | 1.225 | differs |" in result.stdout


def test_report_html_and_compute(tmp_path):
    out = tmp_path / "r.html"
    result = runner.invoke(app, ["report", "great-belt", "--compute", "-o", str(out)])
    assert result.exit_code == 0, result.output
    page = out.read_text()
    assert page.startswith("<!DOCTYPE html>") and "flutter 77.4 m/s" in page
    assert "computed: modes, stability" in result.stderr


def test_diff(tmp_path):
    same = runner.invoke(app, ["diff", "great-belt", "great-belt", "--json"])
    assert same.exit_code == 0
    assert json.loads(same.stdout)["empty"] is True
    changed = tmp_path / "changed.json"
    data = json.loads(bundled_path("great-belt").read_text())
    data["bridge"]["sag"] = 170.0
    changed.write_text(json.dumps(data))
    result = runner.invoke(app, ["diff", "great-belt", str(changed), "--json"])
    assert result.exit_code == 0
    changes = json.loads(result.stdout)["parameters"]
    assert [c["key"] for c in changes] == ["bridge.sag"]
    assert changes[0]["change"] == -10.0 and changes[0]["unit"] == "m"


def test_diff_results_side_by_side(tmp_path):
    first = session_with_stability(tmp_path)
    result = runner.invoke(app, ["diff", str(first), "great-belt", "--json"])
    keys = [c["key"] for c in json.loads(result.stdout)["results"]]
    assert "stability.flutter_1" in keys


def test_report_keeps_the_valid_results_beside_a_dropped_one(tmp_path):
    target = session_with_stability(tmp_path)
    data = json.loads(target.read_text())
    data["results"]["modes"] = {"data": {"modes": [{"frequency_hz": float("nan")}]}}
    target.write_text(json.dumps(data))  # NaN, as json.dumps writes it by default
    result = runner.invoke(app, ["report", str(target)])
    assert result.exit_code == 0, result.output
    assert "Stability (current)" in result.stdout and "flutter 77.4 m/s" in result.stdout
    assert "Modes (" not in result.stdout
    assert "warning: results.modes" in result.stderr and "non-finite" in result.stderr
    other = runner.invoke(app, ["diff", str(target), "great-belt", "--json"])
    assert other.exit_code == 0
    assert "stability.flutter_1" in [c["key"] for c in json.loads(other.stdout)["results"]]
