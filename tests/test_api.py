"""The Python API: docs/api.md runs as a doctest, results have a short repr, JSON-safe
to_dict and tables that become DataFrames when pandas is there (and a clear message
when it is not), and the entry points name a wrong argument."""

from __future__ import annotations

import dataclasses
import doctest
import json
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import core
from core.errors import InputError
from core.plant import run_plant
from core.result import PANDAS_MISSING, Result, check_type, render, short, tables_of

ROOT = Path(__file__).parents[1]


@pytest.fixture(scope="module")
def session():
    return core.load_session("great-belt")[0]


@pytest.fixture(scope="module")
def stability(session):
    return core.run_stability(session, speeds="70:84:2", cross_check=False)


def test_the_api_document_runs():
    """Every example of docs/api.md gives the output shown."""
    result = doctest.testfile(
        str(ROOT / "docs" / "api.md"),
        module_relative=False,
        optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
        verbose=False,
        report=True,
    )
    assert result.attempted > 40
    assert result.failed == 0


def test_import_core_loads_no_numerics():
    code = "import sys, core; print(' '.join(sorted(sys.modules)))"
    loaded = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    heavy = {m.split(".")[0] for m in loaded} & {"numpy", "scipy", "control", "pandas"}
    assert not heavy


# -- repr -------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class Sample(Result):
    speed: float
    matrix: np.ndarray
    speeds: list[float]
    rows: list[dict]
    note: str = "x" * 500

    def to_dict(self):
        return {"speed": self.speed, "rows": self.rows, "speeds": self.speeds}


def sample(n: int = 10_000) -> Sample:
    rows = [{"speed": float(u), "gamma": 1.0 + u / 100, "curve": [1.0, 2.0]} for u in range(n)]
    return Sample(1 / 3, np.zeros((300, 400)), [float(u) for u in range(n)], rows)


def test_repr_is_short_and_names_the_class():
    text = repr(sample())
    assert text.startswith("Sample(")
    assert "speed=0.333333" in text
    assert "<array (300, 400) float64>" in text
    assert "(10000 values)" in text and "<10000 rows: speed, gamma, curve, ...>" in text
    assert len(text) < 600 and len(text.splitlines()) <= 24
    assert "xxxxxxxxxx..." in text and "x" * 100 not in text


def test_repr_of_a_long_dataclass_is_one_screen():
    fields = [(f"f{i}", float, dataclasses.field(default=float(i))) for i in range(60)]
    wide = dataclasses.make_dataclass("Wide", fields, bases=(Result,), frozen=True)
    lines = repr(wide()).splitlines()
    assert len(lines) <= 24 and "more" in lines[-2]


def test_a_repr_the_class_writes_stays():
    @dataclasses.dataclass
    class Own(Result):
        x: int = 1

        def __repr__(self) -> str:
            return "own"

    assert repr(Own()) == "own"


def test_results_of_the_engine_have_short_reprs(session, stability):
    modes = core.run_modes(session)
    plant_result = core.run_job("plant", session)
    for result in (stability, plant_result, modes, modes.modes[0], stability.critical[0]):
        text = repr(result)
        assert text.startswith(type(result).__name__ + "(")
        assert len(text.splitlines()) <= 24 and len(text) < 2500
    assert "flutter 77.4 m/s" in repr(stability)
    assert "(70 values)" in repr(modes.modes[0])  # the mode shape, not 70 numbers
    for result in (modes, plant_result):
        json.dumps(result.to_dict(), allow_nan=False)
    assert [r["label"] for r in modes.tables()["modes"]] == [m.label for m in modes.modes]


def test_short_values():
    assert short(np.float64(2.5)) == "2.5"
    assert short([1, 2, 3]) == "[1, 2, 3]"
    assert short(("a",)) == "('a',)"
    assert short({"a": 1}) == "{a: 1}"
    assert short(None) == "None"
    assert render("R", {"a": 1}) == "R(a=1)"


# -- to_dict and tables -----------------------------------------------------


def test_to_dict_is_json_safe(stability):
    text = json.dumps(stability.to_dict(), allow_nan=False)
    assert json.loads(text)["critical"][0]["kind"] == "flutter"


def test_tables_of_a_stability_result(stability):
    tables = stability.tables()
    assert list(tables) == ["critical", "branches"]
    first = tables["critical"][0]
    assert first["kind"] == "flutter" and first["speed"] == pytest.approx(77.43, abs=0.02)
    # rows hold scalars only; one row per branch and speed
    assert all(not isinstance(v, list | dict) for row in tables["critical"] for v in row.values())
    assert len(tables["branches"]) == len(stability.branches) * len(stability.speeds)


def test_tables_found_in_a_dict():
    data = {
        "time": [0.0, 0.1, 0.2],
        "pitch": [1.0, 2.0, 3.0],
        "notes": ["not a column of the series"],
        "rows": [{"a": 1, "b": {"c": 2}, "skip": [1]}],
        "loop": {"x": [1, 2], "y": [3, 4], "name": "open"},
        "ragged": {"x": [1, 2], "y": [3]},
        "single": {"x": [1, 2]},
    }
    tables = tables_of(data)
    assert tables["series"] == [
        {"time": 0.0, "pitch": 1.0},
        {"time": 0.1, "pitch": 2.0},
        {"time": 0.2, "pitch": 3.0},
    ]
    assert tables["rows"] == [{"a": 1, "b.c": 2}]
    assert tables["loop"] == [{"x": 1, "y": 3}, {"x": 2, "y": 4}]
    assert "ragged" not in tables and "single" not in tables


class FakeFrame:
    """Stands for pandas.DataFrame: keeps the records it was given."""

    def __init__(self, records):
        self.records = list(records)

    @classmethod
    def from_records(cls, records):
        return cls(records)


def test_to_frame_with_pandas(monkeypatch, stability):
    fake = types.ModuleType("pandas")
    fake.DataFrame = FakeFrame
    monkeypatch.setitem(sys.modules, "pandas", fake)
    frame = stability.to_frame()
    assert isinstance(frame, FakeFrame)
    assert frame.records == stability.tables()["critical"]
    assert len(stability.to_frame("branches").records) == len(stability.tables()["branches"])


def test_to_frame_without_pandas(monkeypatch, stability):
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas raises ImportError
    with pytest.raises(ImportError, match="pandas is optional: pip install pandas"):
        stability.to_frame()
    assert PANDAS_MISSING == "pandas is optional: pip install pandas"
    assert stability.tables()  # everything else works


def test_to_frame_with_real_pandas(stability):
    pd = pytest.importorskip("pandas")
    frame = stability.to_frame()
    assert isinstance(frame, pd.DataFrame)
    assert list(frame["kind"]) == [c.kind for c in stability.critical]


def test_to_frame_names_an_unknown_table(stability):
    with pytest.raises(InputError) as err:
        stability.to_frame("nothing")
    assert err.value.paths == ["table"]
    assert "critical, branches" in str(err.value)


# -- wrong arguments --------------------------------------------------------


def test_check_type():
    assert check_type("x", 1, int) == 1
    with pytest.raises(InputError, match=r"x: must be a int or float, got str 'a'"):
        check_type("x", "a", (int, float))


@pytest.mark.parametrize(
    "call",
    [
        lambda s: core.run_modes("great-belt"),
        lambda s: core.run_stability("great-belt"),
        lambda s: core.simulate("great-belt", 60.0),
        lambda s: core.run_buffeting("great-belt"),
        lambda s: core.run_envelope("great-belt"),
        lambda s: run_plant("great-belt"),
    ],
)
def test_a_session_of_the_wrong_type_is_named(session, call):
    with pytest.raises(InputError) as err:
        call(session)
    assert err.value.paths == ["session"]
    assert "core.load_session" in str(err.value)


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda s: core.run_modes(s, "3"), "count"),
        (lambda s: core.run_stability(s, model=3), "model"),
        (lambda s: core.run_stability(s, theory="fast"), "theory"),
        (lambda s: core.run_stability(s, speeds=60), "speeds"),
        (lambda s: core.run_stability(s, speeds=["a"]), "speeds"),
        (lambda s: core.run_stability(s, speeds=[70.0], cross_check="yes"), "cross_check"),
        (lambda s: core.build_plant(s, 60.0, flaps="3"), "flaps"),
        (lambda s: core.run_buffeting(s, speeds="fast"), "speeds"),
        (lambda s: core.run_buffeting(s, speeds=[-1.0]), "speeds"),
        (lambda s: core.run_envelope(s, speeds=70.0), "envelope.speeds"),
    ],
)
def test_a_wrong_argument_is_named(session, call, name):
    with pytest.raises(InputError) as err:
        call(session)
    assert err.value.paths == [name]


def test_speeds_as_an_array(session):
    swept = core.run_stability(session, speeds=np.arange(76.0, 80.0, 1.0), cross_check=False)
    assert swept.speeds == [76.0, 77.0, 78.0, 79.0]
    assert swept.first("flutter").speed == pytest.approx(77.43, abs=0.02)
