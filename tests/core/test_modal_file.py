"""The deck-line modal-model file (core.structure.modal_file, issue 16's format): the
built-in model's export, reading it back, CSV shapes, and every bad file refused
naming its field."""

from __future__ import annotations

import copy
import csv
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from core.errors import InputError
from core.session import bundled_folder
from core.structure.modal_file import (
    MODAL_FORMAT,
    deck_modes,
    generalised_mass,
    modal_model,
    modal_schema,
    parse_modal,
    read_modal_file,
    write_modal_file,
)
from flaptui.cli import app

runner = CliRunner()

IABSE_FILE = bundled_folder() / "modal" / "great-belt-iabse.modal.json"


@pytest.fixture(scope="module")
def exported(great_belt):
    return modal_model(great_belt)


@pytest.fixture(scope="module")
def data(exported):
    return exported.to_dict()


def test_the_export_reads_back_the_same_model(exported, tmp_path):
    path = write_modal_file(exported, tmp_path / "gb.json")
    back = read_modal_file(path)
    assert back.warnings == ()
    assert [m.label for m in back.modes] == [m.label for m in exported.modes]
    for a, b in zip(back.modes, exported.modes, strict=True):
        assert a.frequency_hz == b.frequency_hz and a.kind == b.kind
        for key in ("vertical", "slope", "torsion", "lateral"):
            assert np.array_equal(getattr(a, key), getattr(b, key))
    assert np.array_equal(back.x, exported.x) and back.main_span == exported.main_span


def test_the_deck_modes_are_mass_normalised_with_the_stated_masses(exported, great_belt):
    """The finite-element model normalises with its assembled mass matrix; the file's
    deck-line integral (girder and cables per length, girder inertia, Hermitian heave)
    must give the identity: an independent check of the export and of the integral."""
    G = generalised_mass(exported)
    assert G is not None and G.shape[0] == len(deck_modes(exported))
    assert np.abs(G - np.eye(G.shape[0])).max() < 1e-10
    counts = {k: sum(m.kind == k for m in exported.modes) for k in ("vertical", "torsional")}
    assert counts == {"vertical": great_belt.analysis.aero_modes} | {
        "torsional": great_belt.analysis.aero_modes
    }
    # the same modes as the modal analysis's (another path through the structure)
    from core.structure import run_modes

    shown = run_modes(great_belt, great_belt.analysis.aero_modes).to_dict()["modes"]
    frequencies = {m["label"]: m["frequency_hz"] for m in shown}
    for mode in exported.modes:
        assert mode.frequency_hz == pytest.approx(frequencies[mode.label], rel=1e-12)
    assert frequencies["T1 symmetric torsion"] == pytest.approx(0.2487, abs=1e-4)


def test_the_shapes_may_come_from_a_csv(exported, data, tmp_path):
    header = ["x"] + [f"{m.label}:{c}" for m in exported.modes for c in ("vertical", "torsion")]
    rows = [
        [x] + [getattr(m, c)[i] for m in exported.modes for c in ("vertical", "torsion")]
        for i, x in enumerate(exported.x)
    ]
    with (tmp_path / "shapes.csv").open("w", newline="") as handle:
        csv.writer(handle).writerows([header, *[[repr(float(v)) for v in r] for r in rows]])
    light = copy.deepcopy(data)
    light["shapes_file"] = "shapes.csv"
    for mode in light["modes"]:
        for key in ("vertical", "torsion", "slope", "lateral"):
            mode.pop(key)
    (tmp_path / "m.json").write_text(json.dumps(light))
    back = read_modal_file(tmp_path / "m.json")
    for a, b in zip(back.modes, exported.modes, strict=True):
        assert np.array_equal(a.vertical, b.vertical) and np.array_equal(a.torsion, b.torsion)
        assert a.slope is None  # linear heave then (the format says so)


def broken(data, change):
    out = copy.deepcopy(data)
    change(out)
    return out


def _set(path, value):
    def change(d):
        target = d
        for part in path[:-1]:
            target = target[part]
        target[path[-1]] = value

    return change


BAD = [
    ("wrong length", _set(["modes", 0, "vertical"], [0.0, 1.0]), "modes[0].vertical"),
    ("NaN", lambda d: d["modes"][2]["torsion"].__setitem__(3, float("nan")), "modes[2].torsion"),
    ("x not increasing", lambda d: d["x"].__setitem__(5, d["x"][4]), "x"),
    ("zero frequency", _set(["modes", 1, "frequency_hz"], 0.0), "modes[1].frequency_hz"),
    ("negative frequency", _set(["modes", 1, "frequency_hz"], -1.0), "modes[1].frequency_hz"),
    ("duplicate", lambda d: d["modes"].append(copy.deepcopy(d["modes"][3])), "modes[36]"),
    (
        "no torsion",
        lambda d: [m.__setitem__("torsion", [0.0] * len(d["x"])) for m in d["modes"]],
        "modes",
    ),
    ("missing torsion", lambda d: d["modes"][4].pop("torsion"), "modes[4].torsion"),
    ("wrong format", _set(["format"], "other"), "format"),
    ("newer version", _set(["version"], 99), "version"),
    ("bad kind", _set(["modes", 0, "kind"], "wobble"), "modes[0].kind"),
    ("damping 1", _set(["modes", 0, "damping_ratio"], 1.0), "modes[0].damping_ratio"),
    (
        "spans short",
        lambda d: d["span_bounds"][-1].__setitem__(1, d["x"][-1] - 100),
        "span_bounds",
    ),
    ("main span", _set(["main_span"], 7), "main_span"),
    ("half chord", _set(["half_chord"], -2), "half_chord"),
    (
        "given mass missing",
        lambda d: (
            d.__setitem__("normalisation", "given"),
            d["modes"][0].__setitem__("modal_mass", None),
        ),
        "modes[0].modal_mass",
    ),
]


@pytest.mark.parametrize(("what", "change", "key"), BAD, ids=[b[0] for b in BAD])
def test_a_bad_file_is_refused_naming_its_field(data, what, change, key):
    with pytest.raises(InputError) as caught:
        parse_modal(broken(data, change))
    assert key in [p.path for p in caught.value.problems], caught.value


def test_modes_that_are_not_orthogonal_give_a_warning(data):
    skewed = broken(data, lambda d: None)
    deck = [m for m in skewed["modes"] if m["kind"] != "lateral"]
    a, b = deck[0], deck[1]
    for key in ("vertical", "slope", "torsion"):
        a[key] = list(np.add(a[key], 0.5 * np.asarray(b[key])))
    model = parse_modal(skewed)
    assert len(model.warnings) == 1
    assert a["label"] in model.warnings[0] and b["label"] in model.warnings[0]


def test_the_schema_holds_what_the_reader_needs():
    schema = modal_schema()
    assert schema["properties"]["format"]["const"] == MODAL_FORMAT
    mode = schema["properties"]["modes"]["items"]
    assert set(mode["required"]) == {"label", "kind", "frequency_hz", "vertical", "torsion"}


def test_the_cli_exports_and_refuses_to_overwrite_the_session(tmp_path):
    from core.session import bundled_path

    target = tmp_path / "gb-modes.json"
    result = runner.invoke(app, ["modes", "great-belt", "--export", str(target), "--no-plot"])
    assert result.exit_code == 0, result.output
    assert read_modal_file(target).modes
    session = tmp_path / "s.json"
    session.write_bytes(bundled_path("great-belt").read_bytes())
    before = session.read_bytes()
    same = runner.invoke(app, ["modes", str(session), "--export", str(session), "--no-plot"])
    assert same.exit_code == 2 and "--export" in same.stderr and "Traceback" not in same.output
    assert session.read_bytes() == before
    schema = runner.invoke(app, ["schema", "--modal"])
    assert schema.exit_code == 0 and json.loads(schema.stdout)["title"].endswith("modal model")


def test_the_converted_iabse_model_reads_with_the_published_frequencies():
    """sessions/modal/great-belt-iabse.modal.json (scripts/convert_iabse_great_belt.py from the
    IABSE TG3.1 step-2a model): 12 modes, the benchmark's first symmetric torsion at
    0.278 Hz and vertical modes from 0.084 Hz; its deck-line masses are the section's,
    so the check warns that heave modes are not orthogonal to them (the cables' mass)."""

    model = read_modal_file(IABSE_FILE)
    assert len(model.modes) == 12 and model.normalisation == "given"
    torsion = [m for m in model.modes if m.kind == "torsional"]
    assert [m.label for m in torsion] == ["T1 symmetric torsion", "T2 antisymmetric torsion"]
    assert torsion[0].frequency_hz == pytest.approx(0.2784, abs=5e-5)
    first = min(m.frequency_hz for m in model.modes if m.kind == "vertical")
    assert first == pytest.approx(0.0839, abs=5e-5)
    assert all(m.slope is None for m in model.modes)  # the source gives no rotations
    assert len(model.warnings) == 1 and "not orthogonal" in model.warnings[0]


# ---- the aeroelastic basis of a modal model (core.aero.modal_basis_file)


def first_crossing(basis, aero, low: float, high: float, step: float = 0.5):
    """The lowest speed (m/s) in [low, high] where an eigenvalue of the thin-aerofoil
    state matrix crosses into the right half plane, and its frequency there (Hz)."""
    from scipy.optimize import brentq

    from core.aero import state_matrix

    def growth(U):
        return float(np.linalg.eigvals(state_matrix(basis, aero, U)).real.max())

    speeds = np.arange(low, high + step / 2, step)
    values = [growth(U) for U in speeds]
    i = next(i for i, g in enumerate(values) if g > 0)
    U = brentq(growth, speeds[i - 1], speeds[i], xtol=1e-6)
    lam = np.linalg.eigvals(state_matrix(basis, aero, U + 1e-4))
    return U, abs(lam[np.argmax(lam.real)].imag) / (2 * np.pi)


def test_the_basis_of_the_export_is_the_built_in_basis(exported, great_belt):
    """The file's basis (Hermitian heave with the exported slopes) is the built-in
    model's own: the same Gram, stiffness and damping matrices, hence the same
    critical speeds at any tolerance."""
    from core.aero import modal_basis
    from core.aero.modal_basis_file import basis_from_modal

    ours = basis_from_modal(exported)
    theirs = modal_basis(great_belt, great_belt.analysis.aero_modes)
    assert ours.labels == theirs.labels
    for key in ("hh", "ha", "ah", "aa"):
        scale = np.abs(theirs.gram[key]).max()
        assert np.abs(ours.gram[key] - theirs.gram[key]).max() <= 1e-12 * scale
    assert np.allclose(ours.K, theirs.K, rtol=1e-13) and np.allclose(ours.C, theirs.C, rtol=1e-12)


def test_without_slopes_the_spline_keeps_the_critical_speed(exported, great_belt):
    """Nodal heave alone (a program that exports no rotations): the spline's slopes put
    the Great Belt's flutter speed within 0.01 m/s of the built-in model's."""
    import dataclasses

    from core.aero import aero_model, modal_basis
    from core.aero.modal_basis_file import basis_from_modal

    bare = dataclasses.replace(
        exported, modes=tuple(dataclasses.replace(m, slope=None) for m in exported.modes)
    )
    aero = aero_model(great_belt, "thin-aerofoil")
    reference, f_ref = first_crossing(modal_basis(great_belt, 12), aero, 74.0, 80.0)
    estimated, f_est = first_crossing(basis_from_modal(bare), aero, 74.0, 80.0)
    assert reference == pytest.approx(77.43, abs=0.02)  # docs/validation.md section 2
    assert abs(estimated - reference) < 0.01 and abs(f_est - f_ref) < 1e-4


def test_the_iabse_model_flutters_near_the_paper_speed(great_belt):
    """The IABSE TG3.1 modes (no slopes: the spline), thin aerofoil at the session's
    rho and circulation: the first crossing is a flutter of T1 near 82 m/s (the paper's
    82 m/s; the built-in model's 77.4 m/s with its T1 at 0.249 Hz against 0.278 Hz)."""

    from core.aero import aero_model
    from core.aero.modal_basis_file import basis_from_modal

    model = read_modal_file(IABSE_FILE)
    basis = basis_from_modal(model)
    assert "cubic spline" in basis.extra["notes"][0]
    speed, frequency = first_crossing(basis, aero_model(great_belt, "thin-aerofoil"), 70, 95)
    print(f"IABSE Great Belt, thin aerofoil: flutter {speed:.2f} m/s at {frequency:.4f} Hz")
    assert 80.0 < speed < 84.5 and 0.15 < frequency < 0.25
