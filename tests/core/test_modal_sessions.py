"""Modal sessions end to end (issue 16, ``bridge.model = "modal"``) against independent truths.

* The bundled Great Belt's own modes, exported to a file and read back through a
  session, must give the built-in model's results: frequencies, critical speeds,
  the section model derived from it, the bridge plant and the robust design.
* One uniform (or half-sine) torsion mode: the torsional-divergence speed in
  closed form, and no flutter (one degree of freedom cannot flutter).
* ``analysis.aero_modes`` selects the lowest modes of each kind from a file.
* The results follow the file's content, not its name (two bridges at the same
  relative path; a file rewritten in place); with every frequency scaled by
  ``s`` the critical speeds scale by ``s`` exactly (the thin-aerofoil loads are
  homogeneous in ``U`` and the time scale).
* Bad files and bad sessions are refused naming their field.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from core.aero import aeroelastic as ae
from core.aero.modal_basis_file import select_modes
from core.errors import InputError
from core.jobs import run_job
from core.jobs.control import RobustRequest
from core.plant.build import build_plant
from core.review.dependencies import result_fingerprint
from core.session import Session, load_session, validate
from core.stability.analysis import StabilityResult, run_stability
from core.structure.deck import exported_model
from core.structure.modal_file import ModalModel, parse_modal, write_modal_file

#: The bridge block of a modal session (the file's modes give their own damping).
MODAL_BRIDGE = {"model": "modal", "modal_file": "gb.json", "damping_ratio": 0.01}

#: Frequencies (Hz) at which the bridge plants' frequency responses are compared.
PLANT_HZ = np.array([0.05, 0.15, 0.3, 1.0])

#: The flutter and divergence speeds of two models agree to this (m/s): the
#: sweep's refinement tolerance (``analysis.refine_tol``).
SPEED_TOL = 0.01


def write_session(
    folder: Path,
    base: dict[str, Any],
    bridge: dict[str, Any],
    *,
    section: Any = "keep",
    name: str = "session.json",
) -> Path:
    """Write a copy of the session data `base` with its bridge block replaced.

    Parameters
    ----------
    folder
        Where the session file goes (its ``bridge.modal_file`` is relative to it).
    base
        Plain session data (the bundled Great Belt's).
    bridge
        The new ``bridge`` block.
    section
        The new ``section`` block (None: every section value derived), or
        ``"keep"`` for the base's.
    name
        File name of the session.

    Returns
    -------
    Path
        The session file.
    """
    data = copy.deepcopy(base)
    data["bridge"] = copy.deepcopy(bridge)
    if section != "keep":
        data["section"] = section
    path = folder / name
    path.write_text(json.dumps(data))
    return path


def scaled(model: ModalModel, factor: float) -> ModalModel:
    """`model` with every frequency multiplied by `factor` (shapes and damping kept)."""
    modes = tuple(
        dataclasses.replace(m, frequency_hz=m.frequency_hz * factor) for m in model.modes
    )
    return dataclasses.replace(model, modes=modes)


def speeds_of(result: StabilityResult) -> list[tuple[str, float]]:
    """The (kind, speed) of each critical speed found, in order."""
    return [(c.kind, c.speed) for c in result.critical]


def assert_same_critical(ours: StabilityResult, theirs: StabilityResult) -> float:
    """The same kinds of crossing at the same speeds (`SPEED_TOL`); the largest difference."""
    assert [c.kind for c in ours.critical] == [c.kind for c in theirs.critical]
    assert ours.critical, "no critical speed to compare"
    pairs = zip(ours.critical, theirs.critical, strict=True)
    worst = max(abs(a.speed - b.speed) for a, b in pairs)
    assert worst < SPEED_TOL, (speeds_of(ours), speeds_of(theirs))
    return worst


def frequencies(session: Session, modes_per_kind: int) -> tuple[list[str], np.ndarray]:
    """Labels and natural frequencies (Hz) of a session's aeroelastic basis (its K diagonal)."""
    basis = ae.modal_basis(session, modes_per_kind)
    K = np.asarray(basis.K)
    assert np.array_equal(K, np.diag(np.diag(K)))  # modal coordinates: K is diagonal
    return list(basis.labels), np.sqrt(np.diag(K)) / (2 * math.pi)


# --------------------------------------------------------------------------
# The bundled Great Belt and its export as a modal session
# --------------------------------------------------------------------------


@pytest.fixture(scope="session")
def gb_fe() -> Session:
    return load_session("great-belt")[0]


@pytest.fixture(scope="session")
def gb_export(gb_fe) -> ModalModel:
    """The built-in model's ``analysis.aero_modes`` lowest modes of each kind."""
    return exported_model(gb_fe)


@pytest.fixture(scope="session")
def gb_folder(tmp_path_factory, gb_export, great_belt_data) -> Path:
    """A folder holding ``gb.json`` (the export) and ``session.json`` (a modal session)."""
    folder = tmp_path_factory.mktemp("great-belt-modal")
    write_modal_file(gb_export, folder / "gb.json")
    write_session(folder, great_belt_data, MODAL_BRIDGE)
    return folder


@pytest.fixture(scope="session")
def gb_modal(gb_folder) -> Session:
    return load_session(gb_folder / "session.json")[0]


@pytest.fixture(scope="module")
def stability_pair(gb_fe, gb_modal) -> tuple[StabilityResult, StabilityResult]:
    """The stability job on the built-in model and on its modal session (cross-checks on)."""
    return run_job("stability", gb_fe), run_job("stability", gb_modal)


def test_the_modal_session_has_the_built_in_frequencies(gb_fe, gb_modal):
    n = gb_fe.analysis.aero_modes
    fe_labels, fe_hz = frequencies(gb_fe, n)
    modal_labels, modal_hz = frequencies(gb_modal, n)
    assert modal_labels == fe_labels and len(fe_labels) == 2 * n
    worst = float(np.max(np.abs(modal_hz / fe_hz - 1)))
    print(f"deck-mode frequencies: largest relative difference {worst:.2e}")
    assert worst < 1e-9


def test_the_modal_session_has_the_built_in_critical_speeds(stability_pair):
    fe, modal = stability_pair
    assert [c.kind for c in fe.critical] == ["flutter", "divergence", "flutter"]
    worst = assert_same_critical(modal, fe)
    print(f"critical speeds {speeds_of(fe)}: largest difference {worst:.2e} m/s")
    for a, b in zip(modal.critical, fe.critical, strict=True):
        assert a.pk_speed == pytest.approx(b.pk_speed, abs=SPEED_TOL)  # the exact-C(k) check
        assert a.branch == b.branch
    assert any("modal file gb.json" in note for note in modal.notes)


SECTION_KEYS = ("half_chord", "mass", "inertia", "f_heave", "f_pitch")


def section_sessions(
    folder: Path, base: dict[str, Any], section: dict[str, Any] | None
) -> tuple[Session, Session]:
    """The built-in and the modal Great Belt (file ``gb.json`` in `folder`) with `section`
    as their section block, both analysed with the 2-DOF section model."""
    sessions = []
    for bridge, name in ((base["bridge"], "fe.json"), (MODAL_BRIDGE, "modal.json")):
        path = write_session(folder, base, bridge, section=section, name=name)
        sessions.append(load_session(path, ["analysis.model=section"])[0])
    return sessions[0], sessions[1]


@pytest.fixture(scope="module")
def derived_sections(gb_folder, great_belt_data) -> tuple[Session, Session]:
    """Built-in and modal sessions whose section values are all derived from the bridge."""
    return section_sessions(gb_folder, great_belt_data, None)


def test_the_section_derived_from_the_file_is_the_built_in_one(derived_sections):
    fe, modal = (ae.resolve_section(s) for s in derived_sections)
    assert set(SECTION_KEYS) <= set(fe.derived) and set(SECTION_KEYS) <= set(modal.derived)
    for key in SECTION_KEYS:
        assert getattr(modal, key) == pytest.approx(getattr(fe, key), rel=1e-12), key


def test_the_section_stability_from_the_file_with_the_section_damping(gb_folder, great_belt_data):
    """The frequencies, masses and chord derived from the file, the damping ratios given:
    the 2-DOF model's flutter and divergence speeds are the built-in model's."""
    fe, modal = section_sessions(
        gb_folder, great_belt_data, {"zeta_heave": 0.01, "zeta_pitch": 0.01}
    )
    worst = assert_same_critical(run_stability(modal), run_stability(fe))
    print(f"section model (damping given): largest difference {worst:.2e} m/s")


def test_the_fully_derived_section_stability_is_the_built_in_one(derived_sections):
    fe, modal = derived_sections
    assert ae.resolve_section(modal).zeta_heave == pytest.approx(
        ae.resolve_section(fe).zeta_heave, rel=1e-9
    )
    assert_same_critical(run_stability(modal), run_stability(fe))


def relative_difference(a: np.ndarray, b: np.ndarray) -> float:
    """Largest entry of ``|a - b|`` relative to the largest of ``|b|``."""
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def test_the_modal_plant_has_the_built_in_frequency_response(gb_fe, gb_modal):
    fe, modal = (build_plant(s, 60.0, model="fe") for s in (gb_fe, gb_modal))
    assert modal.input_names == fe.input_names and modal.output_names == fe.output_names
    assert [e.index for e in modal.flapped_elements] == [e.index for e in fe.flapped_elements]
    omega = 2 * math.pi * PLANT_HZ
    worst = relative_difference(modal.frequency_response(omega), fe.frequency_response(omega))
    print(f"plant at 60 m/s, {PLANT_HZ.tolist()} Hz: relative difference {worst:.2e}")
    assert worst < 1e-3


def test_the_modal_robust_design_has_the_built_in_gamma(gb_fe, gb_modal):
    request = RobustRequest(design="fe", speeds="50:60:10")
    fe, modal = (run_job("robust", s, request) for s in (gb_fe, gb_modal))
    assert fe.speeds == modal.speeds == [50.0, 60.0]
    gamma_fe, gamma_modal = np.asarray(fe.gamma), np.asarray(modal.gamma)
    assert np.all(np.isfinite(gamma_fe)) and np.all(gamma_fe > 1)
    worst = float(np.max(np.abs(gamma_modal / gamma_fe - 1)))
    print(f"robust fe design, gamma {gamma_fe.tolist()}: relative difference {worst:.2e}")
    assert worst < 1e-3


# --------------------------------------------------------------------------
# One torsion mode: divergence in closed form, no flutter
# --------------------------------------------------------------------------

#: The one-mode deck: span (m), nodes, half chord (m), inertia (kg m^2/m), mass (kg/m),
#: torsion frequency (Hz), the Great Belt's values.
SPAN, NODES, HALF_CHORD, INERTIA, MASS, F_TORSION = 1000.0, 101, 15.5, 2.47e6, 22740.0, 0.25


def divergence_closed_form(rho: float) -> float:
    """``U_D = omega_T sqrt(I / (pi rho b^2))`` (m/s), the exact steady loads (C(0) = 1).

    Thin aerofoil about mid-chord: the steady lift ``2 pi rho U^2 b alpha`` acts at the
    quarter chord, ``b / 2`` ahead, so the nose-up moment per length is
    ``pi rho U^2 b^2 alpha`` (``docs/conventions.md``).  For a twist ``theta(x) phi``
    its generalised stiffness is ``pi rho U^2 b^2 int phi^2`` against the structure's
    ``omega_T^2 I int phi^2``: the shape cancels, and divergence is where they are equal.
    """
    return 2 * math.pi * F_TORSION * math.sqrt(INERTIA / (math.pi * rho * HALF_CHORD**2))


def piecewise_linear_square(x: np.ndarray, phi: np.ndarray) -> float:
    """``int phi^2 dx`` of the piecewise-linear interpolant of nodal values `phi` (exact)."""
    a, b = phi[:-1], phi[1:]
    return float(np.sum(np.diff(x) * (a * a + a * b + b * b) / 3))


TWISTS = {
    # shape at the nodes, its exact int phi^2 over the span
    "uniform": (lambda x: np.ones_like(x), SPAN),
    "half-sine": (lambda x: np.sin(math.pi * x / SPAN), SPAN / 2),
}


def one_mode_data(phi: np.ndarray, modal_mass: float) -> dict[str, Any]:
    """A flaptui-modal file's data: one torsion mode `phi` on a single span."""
    x = np.linspace(0.0, SPAN, NODES)
    return {
        "format": "flaptui-modal",
        "version": 1,
        "source": "test: one torsion mode",
        "half_chord": HALF_CHORD,
        "mass_per_length": MASS,
        "inertia_per_length": INERTIA,
        "x": x.tolist(),
        "span_bounds": [[0.0, SPAN]],
        "main_span": 0,
        "normalisation": "given",
        "modes": [
            {
                "label": "T1 symmetric torsion",
                "kind": "torsional",
                "symmetry": "symmetric",
                "frequency_hz": F_TORSION,
                "damping_ratio": 0.005,
                "modal_mass": modal_mass,
                "vertical": [0.0] * NODES,
                "torsion": phi.tolist(),
            }
        ],
    }


def one_mode_session(
    folder: Path, base: dict[str, Any], twist: str, section: Any = "keep"
) -> Session:
    """A modal session of the one-mode file of `twist` (`TWISTS`), written in `folder`."""
    shape, exact_square = TWISTS[twist]
    x = np.linspace(0.0, SPAN, NODES)
    model = parse_modal(one_mode_data(shape(x), INERTIA * exact_square))
    assert model.warnings == () and len(model.modes) == 1
    write_modal_file(model, folder / "one.json")
    bridge = MODAL_BRIDGE | {"modal_file": "one.json"}
    return load_session(write_session(folder, base, bridge, section=section))[0]


@pytest.mark.parametrize("twist", list(TWISTS))
def test_one_torsion_mode_diverges_at_the_closed_form_speed(twist, tmp_path, great_belt_data):
    session = one_mode_session(tmp_path, great_belt_data, twist)
    result = run_stability(session)
    exact = divergence_closed_form(session.aero.rho)
    # a single degree of freedom has no coupling to flutter with: divergence alone
    assert [c.kind for c in result.critical] == ["divergence"], speeds_of(result)
    divergence = result.critical[0]
    # the static check uses the exact steady loads; the sweep the rational C(0)
    c0 = ae.aero_model(session).circulation.steady
    print(
        f"{twist}: closed form {exact:.4f} m/s, static {divergence.pk_speed:.4f} m/s, "
        f"sweep {divergence.speed:.4f} m/s (closed form / sqrt(C(0)) {exact / math.sqrt(c0):.4f})"
    )
    assert divergence.pk_speed == pytest.approx(exact, rel=1e-3)
    assert divergence.speed == pytest.approx(exact / math.sqrt(c0), rel=1e-3)
    # sharper: the file's loads are integrated on the piecewise-linear twist, whose
    # int phi^2 differs from the continuous one by O(h^2) for the sine (not at all for 1)
    shape, exact_square = TWISTS[twist]
    x = np.linspace(0.0, SPAN, NODES)
    discrete = exact * math.sqrt(exact_square / piecewise_linear_square(x, shape(x)))
    assert divergence.pk_speed == pytest.approx(discrete, rel=1e-9)


def test_the_closed_form_is_the_section_models_divergence(tmp_path, great_belt_data):
    """The derivation checked on the code's 2-DOF section (built-in bridge, explicit section
    with the one-mode deck's values): the same static divergence speed."""
    section = {
        "half_chord": HALF_CHORD,
        "mass": MASS,
        "inertia": INERTIA,
        "f_heave": 0.1,
        "f_pitch": F_TORSION,
        "zeta_heave": 0.005,
        "zeta_pitch": 0.005,
    }
    path = write_session(tmp_path, great_belt_data, great_belt_data["bridge"], section=section)
    session = load_session(path, ["analysis.model=section"])[0]
    divergence = run_stability(session).first("divergence")
    assert divergence.pk_speed == pytest.approx(divergence_closed_form(session.aero.rho), rel=1e-9)


def test_a_one_mode_file_runs_the_section_model_with_the_heave_given(tmp_path, great_belt_data):
    session = one_mode_session(tmp_path, great_belt_data, "uniform", section={"f_heave": 0.1})
    divergence = run_stability(session, model="section").first("divergence")
    assert divergence.pk_speed == pytest.approx(divergence_closed_form(session.aero.rho), rel=1e-9)


# --------------------------------------------------------------------------
# Mode selection (analysis.aero_modes)
# --------------------------------------------------------------------------


def test_aero_modes_keeps_the_lowest_of_each_kind(gb_export, gb_folder):
    """The file holds 12 of each kind; ``aero_modes = 2`` keeps the lowest two vertical and
    two torsional modes, as the built-in model does, with its critical speeds."""
    chosen = select_modes(gb_export, 2)
    expected = []
    for kind in ("vertical", "torsional"):
        of_kind = sorted(
            (m for m in gb_export.modes if m.kind == kind), key=lambda m: m.frequency_hz
        )
        assert len(of_kind) == 12
        expected += [m.label for m in of_kind[:2]]
    assert sorted(m.label for m in chosen) == sorted(expected)
    assert [m.frequency_hz for m in chosen] == sorted(m.frequency_hz for m in chosen)

    fe = load_session("great-belt", ["analysis.aero_modes=2"])[0]
    modal = load_session(gb_folder / "session.json", ["analysis.aero_modes=2"])[0]
    fe_labels, fe_hz = frequencies(fe, 2)
    modal_labels, modal_hz = frequencies(modal, 2)
    assert modal_labels == fe_labels and sorted(modal_labels) == sorted(expected)
    assert np.allclose(modal_hz, fe_hz, rtol=1e-9, atol=0)
    few, few_fe = (run_stability(s, cross_check=False) for s in (modal, fe))
    worst = assert_same_critical(few, few_fe)
    print(f"aero_modes = 2: {speeds_of(few)}, largest difference {worst:.2e} m/s")
    # two modes of each kind are not twelve: the selection did take effect
    assert abs(few.first("flutter").speed - 77.43) > 1.0


# --------------------------------------------------------------------------
# Results follow the file's content ("never one bridge's results on another")
# --------------------------------------------------------------------------

#: Every frequency of the second bridge is this factor times the first's.
FACTOR = 1.1

#: Wide enough for the scaled bridge's first two crossings (about 85 and 89 m/s).
CACHE_SPEEDS = ["analysis.speeds=70:100:1"]


def modal_folder(folder: Path, model: ModalModel, base: dict[str, Any]) -> Session:
    """`model` as ``gb.json`` and a modal session beside it, in `folder` (created)."""
    folder.mkdir(parents=True, exist_ok=True)
    write_modal_file(model, folder / "gb.json")
    return load_session(write_session(folder, base, MODAL_BRIDGE), CACHE_SPEEDS)[0]


def assert_scaled(ours: StabilityResult, theirs: StabilityResult, factor: float) -> None:
    """`ours` has the first two crossings of `theirs` at `factor` times their speeds:
    frequencies scaled by ``s`` scale the critical speeds by ``s`` exactly (the
    structure's eigenvalues and the thin-aerofoil loads at ``s U`` are those at ``U``
    with time scaled by ``1 / s``)."""
    assert [c.kind for c in ours.critical[:2]] == [c.kind for c in theirs.critical[:2]]
    for a, b in zip(ours.critical[:2], theirs.critical[:2], strict=True):
        assert a.speed == pytest.approx(factor * b.speed, abs=2 * SPEED_TOL)


def test_two_bridges_at_the_same_relative_path_give_their_own_results(
    tmp_path, gb_export, great_belt_data
):
    first = modal_folder(tmp_path / "a", gb_export, great_belt_data)
    second = modal_folder(tmp_path / "b", scaled(gb_export, FACTOR), great_belt_data)
    assert first.to_dict() == second.to_dict()  # the same session, another file
    one = run_stability(first, cross_check=False)
    two = run_stability(second, cross_check=False)
    again = run_stability(first, cross_check=False)
    assert speeds_of(again) == speeds_of(one)
    assert_scaled(two, one, FACTOR)
    assert one.first("flutter").speed == pytest.approx(77.43, abs=0.02)
    print(f"same name, other bridge: {speeds_of(one)[:2]} -> {speeds_of(two)[:2]}")
    assert result_fingerprint("stability", first) != result_fingerprint("stability", second)


def test_a_file_rewritten_in_place_changes_the_next_result(tmp_path, gb_export, great_belt_data):
    session = modal_folder(tmp_path, gb_export, great_belt_data)
    before = run_stability(session, cross_check=False)
    fingerprint = result_fingerprint("stability", session)
    # the same session object (the app keeps it), the file overwritten in place
    path = tmp_path / "gb.json"
    path.write_text(json.dumps(scaled(gb_export, FACTOR).to_dict()))
    after = run_stability(session, cross_check=False)
    assert_scaled(after, before, FACTOR)
    assert result_fingerprint("stability", session) != fingerprint


def test_a_same_size_rewrite_with_the_old_time_changes_the_next_result(
    tmp_path, gb_export, great_belt_data
):
    session = modal_folder(tmp_path, gb_export, great_belt_data)
    before = run_stability(session, cross_check=False)
    fingerprint = result_fingerprint("stability", session)
    path = tmp_path / "gb.json"
    stamp = path.stat()
    text = path.read_text()
    # T1 (the mode that diverges) made stiffer by one digit: the same number of bytes
    t1 = next(m for m in gb_export.modes if m.label == "T1 symmetric torsion")
    old = json.dumps(t1.frequency_hz)
    new = "0.3" + old[3:]
    assert old.startswith("0.2") and text.count(old) == 1
    path.write_text(text.replace(old, new))
    os.utime(path, ns=(stamp.st_atime_ns, stamp.st_mtime_ns))
    assert path.stat().st_size == stamp.st_size
    assert result_fingerprint("stability", session) != fingerprint
    after = run_stability(session, cross_check=False)
    assert speeds_of(after) != speeds_of(before)


# --------------------------------------------------------------------------
# Bad files and bad sessions, each named
# --------------------------------------------------------------------------


def modal_problems(session: Session) -> InputError:
    """The InputError a stability analysis of `session` raises, every problem under
    ``bridge.modal_file`` (the key the user can change)."""
    with pytest.raises(InputError) as caught:
        run_stability(session, speeds=[0.0, 10.0], cross_check=False)
    paths = caught.value.paths
    assert paths and all(p.startswith("bridge.modal_file") for p in paths), caught.value
    return caught.value


def test_a_missing_modal_file_is_named(tmp_path, great_belt_data):
    bridge = MODAL_BRIDGE | {"modal_file": "absent.json"}
    session = load_session(write_session(tmp_path, great_belt_data, bridge))[0]
    error = modal_problems(session)
    assert "absent.json" in str(error) and "not found" in str(error)
    with pytest.raises(InputError, match=r"absent\.json: file not found"):
        build_plant(session, 60.0)


def test_a_nan_in_a_shape_is_named_with_its_field(tmp_path, gb_export, great_belt_data):
    data = gb_export.to_dict()
    data["modes"][0]["torsion"][3] = float("nan")
    (tmp_path / "gb.json").write_text(json.dumps(data))  # NaN: JSON's extension, as written
    session = load_session(write_session(tmp_path, great_belt_data, MODAL_BRIDGE))[0]
    assert modal_problems(session).paths == ["bridge.modal_file: modes[0].torsion"]


def test_a_modal_bridge_without_a_file_is_refused(great_belt_data):
    data = copy.deepcopy(great_belt_data)
    data["bridge"] = {"model": "modal", "damping_ratio": 0.01}
    with pytest.raises(InputError) as caught:
        validate(data)
    assert caught.value.paths == ["bridge.modal_file"]


def test_a_built_in_bridge_without_spans_is_refused(great_belt_data):
    data = copy.deepcopy(great_belt_data)
    del data["bridge"]["spans"]
    with pytest.raises(InputError) as caught:
        validate(data)
    assert "bridge.spans" in caught.value.paths


def main_span_elements(model: ModalModel) -> int:
    """Elements of the main span of a modal file: its nodes in the main span, less one."""
    start, end = model.span_bounds[model.main_span]
    x = np.asarray(model.x)
    return int(np.count_nonzero((x >= start - 1e-6) & (x <= end + 1e-6)) - 1)


def test_more_flaps_than_the_files_main_span_elements_are_refused(gb_folder, gb_export):
    n_main = main_span_elements(gb_export)
    assert n_main == math.ceil(1624.0 / 40.0)  # the Great Belt's main span, 40 m elements
    path = gb_folder / "session.json"
    fits = load_session(path, [f"flaps.count={n_main}"])[0]
    assert len(build_plant(fits, 60.0).flapped_elements) == n_main
    # one more: valid as a session (its check cannot read the file), refused by the plant
    too_many = load_session(path, [f"flaps.count={n_main + 1}"])[0]
    with pytest.raises(InputError) as caught:
        build_plant(too_many, 60.0)
    assert caught.value.paths == ["flaps.count"]
    assert f"<= {n_main}" in str(caught.value)
    # the built-in model refuses the same count when the session is read
    with pytest.raises(InputError) as built_in:
        load_session("great-belt", [f"flaps.count={n_main + 1}"])
    assert "flaps.count" in built_in.value.paths and f"<= {n_main}" in str(built_in.value)


def test_a_session_saved_elsewhere_still_reads_its_modal_file(tmp_path):
    """save_session re-points the relative bridge.modal_file to the new folder."""
    from core.session import load_session, save_session
    from core.structure import deck_line

    session, _ = load_session("great-belt-iabse")
    moved = tmp_path / "deeper" / "copy.json"
    moved.parent.mkdir()
    save_session(session, moved)
    again, _ = load_session(moved)
    assert again.bridge.modal_file != session.bridge.modal_file
    assert not Path(again.bridge.modal_file).is_absolute()
    assert deck_line(again).digest == deck_line(session).digest
