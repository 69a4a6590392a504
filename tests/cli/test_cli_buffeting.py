"""`flaptui buffeting`, the turbulence options of `simulate` and the report's buffeting
section (issue 13).

The published values are those of the IABSE TG3.1 benchmark, step 1.1a (2-DOF
flat plate in vertical turbulence), as listed by the open-source wawi tests
(tests/test_IABSE_step11a.py); the flutter speed the nulls must start at is
the stability command's own, an independent eigenvalue analysis.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math

import pytest
from typer.testing import CliRunner

from core.jobs import BuffetingRequest, run_job
from core.review import result_record
from core.session import bundled_path, load_session, save_session
from flaptui.cli import app, key_overrides

runner = CliRunner()

#: The IABSE TG3.1 wind and air of step 1.1a.
IABSE = (
    "wind.intensity_w=0.05",
    "wind.length_w=20",
    "wind.intensity_u=0",
    "wind.admittance=davenport",
    "wind.spectrum=von-karman",
    "aero.rho=1.22",
)
#: Step 1.1a at 15, 30, 45, 60, 75 m/s: RMS heave (m) and RMS torsion times B/2 (m).
IABSE_HEAVE = [0.2603, 0.778, 1.3404, 2.1601, 4.4848]
IABSE_TORSION_HALF_B = [0.0419, 0.2027, 0.4792, 0.9306, 2.8414]

TOP_KEYS = {
    "model",
    "speeds",
    "design",
    "flaps",
    "open_loop",
    "closed_loop",
    "along_span",
    "spectra",
    "frequency_band_hz",
    "peak",
    "units",
    "where",
    "wind",
    "coefficients",
    "notes",
}
CLOSED_KEYS = {
    "rms_heave",
    "rms_pitch",
    "peak_heave",
    "peak_pitch",
    "rms_flap_deg",
    "peak_flap_deg",
    "rms_flap_trail_deg",
    "rms_flap_lead_deg",
    "peak_flap_trail_deg",
    "peak_flap_lead_deg",
    "rms_flap_rate_deg_s",
    "gamma_design",
}


def invoke(*args: str):
    return runner.invoke(app, list(args))


def as_json(*args: str) -> dict:
    result = invoke(*args, "--json")
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_json_keys_and_nulls_from_the_flutter_speed_on():
    stability = as_json("stability", "great-belt", "--model", "section", "--speeds", "74:80:2")
    flutter = min(c["speed"] for c in stability["critical"])
    assert 70 < flutter < 80  # the section's open-loop flutter, ~77 m/s

    data = as_json("buffeting", "great-belt", "--model", "section", "--speeds", "70:90:10")
    assert set(data) == TOP_KEYS
    assert data["model"] == "section" and data["speeds"] == [70.0, 80.0, 90.0]
    assert set(data["open_loop"]) == {"rms_heave", "rms_pitch", "peak_heave", "peak_pitch"}
    for column in data["open_loop"].values():
        assert [v is None for v in column] == [u >= flutter for u in data["speeds"]]
    assert data["closed_loop"] is None and data["along_span"] is None
    assert data["design"] is None and data["flaps"] is None
    low, high = data["frequency_band_hz"]
    assert 0 < low < high
    # Davenport's peak factor lies between 3 and 4.5 for a 600 s record of these modes
    ratio = data["open_loop"]["peak_pitch"][0] / data["open_loop"]["rms_pitch"][0]
    assert 3 < ratio < 4.5
    assert len(data["notes"]) == 2 and all("unstable" in n for n in data["notes"])

    closed = as_json(
        "buffeting", "great-belt", "--model", "section", "--speeds", "70:90:10", "--closed-loop"
    )
    assert set(closed["closed_loop"]) == CLOSED_KEYS
    # above flutter only the controlled deck exists, and it is finite
    for column in closed["closed_loop"].values():
        assert all(v is not None and math.isfinite(v) and v >= 0 for v in column)
    assert closed["closed_loop"]["rms_pitch"][0] < closed["open_loop"]["rms_pitch"][0]
    assert closed["open_loop"]["rms_pitch"][1:] == [None, None]


def test_table_shows_dashes_and_notes():
    result = invoke(
        "buffeting", "great-belt", "--model", "section", "--speeds", "70:90:10", "--closed-loop"
    )
    assert result.exit_code == 0, result.output
    assert "buffeting" in result.stdout and "—" in result.stdout
    assert "note: 80 m/s: the open loop is unstable" in result.stdout
    assert "section design" in result.stdout
    assert "null" in invoke("buffeting", "--help").stdout


def test_iabse_step_11a_acceptance_command():
    sets = [arg for pair in IABSE for arg in ("--set", pair)]
    data = as_json("buffeting", "great-belt", "--model", "section", "--speeds", "15:75:15", *sets)
    assert data["speeds"] == [15.0, 30.0, 45.0, 60.0, 75.0]
    half_b = 15.5  # the benchmark's B = 31 m
    for got, want in zip(data["open_loop"]["rms_heave"], IABSE_HEAVE, strict=True):
        assert got == pytest.approx(want, rel=0.10)  # the benchmark's heave tolerance
    for got, want in zip(data["open_loop"]["rms_pitch"], IABSE_TORSION_HALF_B, strict=True):
        assert got * half_b == pytest.approx(want, rel=0.20)  # its torsion tolerance
    assert data["wind"]["admittance"] == "davenport" and data["wind"]["intensity_u"] == 0


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (("--set", "wind.intensity_w=-1"), "wind.intensity_w"),
        (("--speeds", "0:10:5"), "--speeds (buffeting.speeds.start)"),
        (("--model", "wing"), "--model (buffeting.model)"),
        (("--closed-loop", "--design", "section"), "--design (buffeting.design)"),
        (("--flaps", "3", "--coverage", "0.5"), "coverage"),
    ],
)
def test_bad_values_exit_2_naming_the_key(args, named):
    result = invoke("buffeting", "great-belt", "--model", "section", *args)
    assert result.exit_code == 2, result.output
    assert named in result.stderr
    assert result.stdout == ""


def test_csv_one_row_per_speed_and_never_over_the_session(tmp_path):
    out = tmp_path / "rms.csv"
    args = ("buffeting", "great-belt", "--model", "section", "--speeds", "70:90:10")
    result = invoke(*args, "--closed-loop", "--out", str(out), "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    rows = list(csv.DictReader(out.read_text().splitlines()))
    assert [float(r["speed"]) for r in rows] == data["speeds"]
    for row, heave, pitch in zip(
        rows, data["closed_loop"]["rms_heave"], data["closed_loop"]["rms_pitch"], strict=True
    ):
        assert float(row["closed_rms_heave"]) == pytest.approx(heave, rel=1e-6)
        assert float(row["closed_rms_pitch"]) == pytest.approx(pitch, rel=1e-6)
    assert [r["open_rms_pitch"] == "" for r in rows] == [False, True, True]  # null: empty

    session = tmp_path / "gb.json"
    data_text = bundled_path("great-belt").read_text()
    session.write_text(data_text)
    refused = invoke("buffeting", str(session), "--model", "section", "--out", str(session))
    assert refused.exit_code == 2 and "--out" in refused.stderr
    assert session.read_text() == data_text


def test_bridge_rms_is_the_mid_main_span_value_of_the_span():
    data = as_json("buffeting", "great-belt", "--model", "fe", "--speeds", "40:60:20")
    assert data["where"] == "mid-main-span" and data["closed_loop"] is None
    span = data["along_span"]
    x = span["x"]
    mid = (min(x) + max(x)) / 2  # the Great Belt is symmetric: mid-main-span is mid-bridge
    near = sorted(range(len(x)), key=lambda k: abs(x[k] - mid))[:2]
    for key in ("rms_heave", "rms_pitch"):
        for i, value in enumerate(data["open_loop"][key]):
            nodes = [span["open_loop"][key][i][k] for k in near]
            assert value == pytest.approx(sum(nodes) / 2, rel=0.01)
    assert data["open_loop"]["rms_pitch"][1] > data["open_loop"]["rms_pitch"][0] > 0


def stored_session(tmp_path, *extra: str):
    """A session file holding a current section buffeting result (and stand-in modes and
    stability records, current by their fingerprints, so that --compute adds only what the
    buffeting section needs)."""
    s, _ = load_session(
        "great-belt", ("buffeting.model=section", "buffeting.speeds=60:90:30", *extra)
    )
    result = run_job("buffeting", s, BuffetingRequest())
    results = {"buffeting": result_record(s, "buffeting", result.to_dict())}
    path = tmp_path / "stored.json"
    save_session(dataclasses.replace(s, results=results), path)
    return path, s


def test_report_has_the_buffeting_section(tmp_path):
    path, _ = stored_session(tmp_path)
    result = invoke("report", str(path))
    assert result.exit_code == 0, result.output
    page = result.stdout
    assert "### Buffeting (current)" in page
    assert "| speed (m/s) | OL RMS heave (m) | OL RMS pitch (deg) | OL peak pitch (deg) |" in page
    assert "| 90 | — | — | — |" in page  # above the section's flutter speed
    assert "von-karman spectrum" in page and "sears admittance" in page  # the session's wind
    stale = invoke("report", str(path), "--set", "wind.intensity_w=0.1")
    assert "Buffeting (OUT OF DATE)" in stale.stdout


def test_report_compute_runs_the_buffeting_result(tmp_path):
    s, _ = load_session("great-belt", ("buffeting.model=section", "buffeting.speeds=60:90:30"))
    stand_ins = {
        kind: result_record(s, kind, {"stand_in": True}) for kind in ("modes", "stability")
    }
    path = tmp_path / "compute.json"
    save_session(dataclasses.replace(s, results=stand_ins), path)
    out = tmp_path / "review.md"
    result = invoke("report", str(path), "--compute", "-o", str(out))
    assert result.exit_code == 0, result.output
    assert "computed: buffeting)" in result.stderr
    page = out.read_text()
    assert "### Buffeting (current)" in page and "| 60 |" in page


def test_simulate_turbulence_options_set_the_session_keys():
    assert key_overrides({"simulation.turbulence": True, "simulation.seed": 7, "x": None}) == [
        "simulation.turbulence=true",
        "simulation.seed=7",
    ]
    s, _ = load_session("great-belt", key_overrides({"simulation.turbulence": True}))
    assert s.simulation.turbulence is True
    bad = invoke("simulate", "great-belt", "--turbulence", "--seed", "-1")
    assert bad.exit_code == 2 and "simulation.seed" in bad.stderr
    # the option wins over --set: only the other bad value is reported
    later = invoke(
        "simulate",
        "great-belt",
        "--set",
        "simulation.seed=-1",
        "--seed",
        "4",
        "--set",
        "simulation.duration=-1",
    )
    assert later.exit_code == 2
    assert "simulation.duration" in later.stderr and "simulation.seed" not in later.stderr


def test_simulate_turbulence_prints_the_rms_of_each_loop():
    result = invoke(
        "simulate",
        "long-span-2400",
        "--speed",
        "45",
        "--turbulence",
        "--seed",
        "3",
        "--duration",
        "120",
        "--design",
        "diagonal",
        "--no-plot",
    )
    assert result.exit_code == 0, result.output
    assert "turbulent wind: seed 3" in result.stdout
    assert "open loop RMS after" in result.stdout and "closed loop RMS after" in result.stdout
    assert "deg/s" in result.stdout  # the flaps' RMS rate
