"""The migration chain: every earlier format version loads, a newer one is refused.

Version 0 below is synthetic: flaptui never wrote it.  It stands for a future
format change (a renamed key and a renamed block key), registered as a step
for the test only, to show that a step added to the chain is applied on load
and that the result validates and saves as the current version.
"""

from __future__ import annotations

import copy
import json

import pytest

from core.errors import InputError
from core.session import (
    FORMAT_VERSION,
    load_session,
    load_warnings,
    migration,
    save_session,
    validate,
)
from core.session.migration import STEPS, migrate


def current_data() -> dict:
    return load_session("great-belt")[0].to_dict()


def synthetic_v0_step(data: dict) -> tuple[dict, list[str]]:
    """Synthetic version 0 -> 1: ``session_name`` became ``name`` and
    ``bridge.span_lengths`` became ``bridge.spans``."""
    data["name"] = data.pop("session_name")
    bridge = dict(data["bridge"])
    bridge["spans"] = bridge.pop("span_lengths")
    data["bridge"] = bridge
    return data, ["session_name renamed name, bridge.span_lengths renamed bridge.spans"]


def synthetic_v0_file() -> dict:
    """The Great Belt session in the synthetic version-0 layout."""
    data = current_data()
    data["version"] = 0
    data["session_name"] = data.pop("name")
    data["bridge"]["span_lengths"] = data["bridge"].pop("spans")
    data.pop("actuator")  # written before the actuator block (the 1 -> 2 step runs too)
    return data


def test_the_chain_has_one_step_per_version_in_order():
    assert sorted(STEPS) == list(range(1, FORMAT_VERSION))
    assert migration.CURRENT_VERSION == FORMAT_VERSION
    for function in STEPS.values():
        assert (function.__doc__ or "").strip(), "each step says what changed"
    with pytest.raises(ValueError, match="expected the step of"):
        migration.step(1)(synthetic_v0_step)  # out of order: refused when registered


def test_a_synthetic_version_zero_file_migrates_loads_and_saves_current(tmp_path, monkeypatch):
    monkeypatch.setitem(STEPS, 0, synthetic_v0_step)
    path = tmp_path / "old.json"
    path.write_text(json.dumps(synthetic_v0_file()))
    session, _ = load_session(path)
    reference = load_session("great-belt")[0]
    assert session.version == FORMAT_VERSION
    assert session.name == reference.name
    assert session.params_dict() == reference.params_dict()
    assert any("span_lengths" in w for w in load_warnings(session))
    saved = json.loads(save_session(session, tmp_path / "new.json").read_text())
    assert saved["version"] == FORMAT_VERSION and "session_name" not in saved
    assert load_warnings(validate(saved)) == ()


def test_version_zero_without_its_step_names_the_version():
    with pytest.raises(InputError) as info:
        validate(synthetic_v0_file())
    assert "version" in info.value.paths


def test_a_newer_version_is_refused_clearly():
    data = current_data()
    data["version"] = FORMAT_VERSION + 1
    with pytest.raises(InputError, match="written by a newer flaptui") as info:
        validate(data)
    assert info.value.paths == ["version"]


def test_migration_never_changes_the_data_given():
    data = current_data()
    data["version"] = 2
    data["analysis"]["speeds"] = [40, 80, 2]
    before = copy.deepcopy(data)
    migrated, warnings = migrate(data)
    assert data == before
    assert migrated["version"] == FORMAT_VERSION and warnings


@pytest.mark.parametrize("block", ["analysis", "control", "buffeting"])
def test_a_version_two_speeds_list_was_a_range(block):
    data = current_data()
    data["version"] = 2
    data[block]["speeds"] = [40, 60, 10]
    session = validate(data)
    assert getattr(session, block).speeds.values() == [40.0, 50.0, 60.0]
    assert any(
        f"{block}.speeds [40, 60, 10] read as the range 40:60:10" in w
        for w in load_warnings(session)
    )
    data[block]["speeds"] = [40, 60]  # step 1 m/s
    assert len(getattr(validate(data), block).speeds.values()) == 21


def test_a_current_speeds_list_is_the_speeds():
    data = current_data()
    data["control"]["speeds"] = [40, 60, 10]
    session = validate(data)
    assert session.control.speeds.values() == [10.0, 40.0, 60.0]
    assert session.control.speeds.to_dict() == [10.0, 40.0, 60.0]  # saved as the list
    assert load_warnings(session) == ()


def test_overrides_on_an_old_file_are_of_the_current_format():
    # great-belt.json is version 1: a typed list is a list of speeds all the same
    session, _ = load_session("great-belt", ["control.speeds=60,65,70"])
    assert session.control.speeds.values() == [60.0, 65.0, 70.0]
    session, _ = load_session("great-belt", ["control.speeds=[60, 70, 80]"])
    assert session.control.speeds.values() == [60.0, 70.0, 80.0]


def test_an_integral_float_version_is_that_version():
    data = current_data()
    data["version"] = 1.0
    data.pop("actuator")
    data["flaps"]["actuator"] = {"enabled": True}
    session = validate(data)
    assert session.version == FORMAT_VERSION
    assert session.actuator.bandwidth_hz == 2.0
