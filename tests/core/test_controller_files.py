"""Controller files both ways (issue 17): the ``.mat``/``.npz`` export of a
design, and a controller from a file evaluated by the jobs in place of the
design (``controller``, ``feedback``).

Independent references:
- ``scipy.io.loadmat`` of the exported files (MATLAB's view: cell arrays
  come back as object arrays of char arrays);
- the designed controller's own closed loop: the job with the file must give
  the same time histories and index as the job with the design;
- python-control: ``control.ss`` of the loaded matrices and
  ``control.feedback(P, K, sign=+1)`` (its own loop assembly) has the poles
  of our closed loop;
- a hand-permuted / negated file, whose matched result must be the original.

All on the bundled 2400 m bridge, ``fe`` design, 11 flaps, 60 m/s.
"""

from __future__ import annotations

from pathlib import Path

import control as ct
import numpy as np
import pytest
import scipy.io

import core
from core.control import FEEDBACK_SIGNS, closed_loop, given_controller, read_controller_file
from core.errors import InputError
from core.jobs import run_job
from core.jobs.assessment import FaultsRequest, MarginsRequest
from core.jobs.buffeting import BuffetingRequest
from core.jobs.control import FEEDBACK_CHOICES, RobustRequest, SimulationRequest
from core.plant import build_plant
from core.session import load_session

SPEED = 60.0
CHOICES = {"design": "fe", "flaps": 11}
DURATION = 20.0  # s of simulated time: every step of the march is compared


@pytest.fixture(scope="module")
def session():
    return load_session("long-span-2400")[0]


@pytest.fixture(scope="module")
def exported(session, tmp_path_factory):
    """The robust job's export at 60 m/s: ``(folder, result)``."""
    folder = tmp_path_factory.mktemp("K")
    request = RobustRequest(**CHOICES, speeds="60:60:1", export_dir=str(folder))
    return folder, run_job("robust", session, request)


@pytest.fixture(scope="module")
def designed_run(session):
    """The simulation job with the designed controller."""
    request = SimulationRequest(**CHOICES, speeds="60", duration=DURATION)
    return run_job("simulation", session, request).runs[0]


@pytest.fixture(scope="module")
def section_plant(session):
    return build_plant(session, SPEED, model="section")


def _simulate(session, path, **extra):
    request = SimulationRequest(
        **CHOICES, speeds="60", duration=DURATION, controller=str(path), **extra
    )
    return run_job("simulation", session, request).runs[0]


def _same_histories(a, b, rtol=1e-9):
    """Every closed-loop history of ``b`` equals ``a``'s to ``rtol`` of its largest value."""
    for name in ("heave_mid", "pitch_mid", "heave_third", "pitch_third"):
        x, y = getattr(a.closed_loop, name), getattr(b.closed_loop, name)
        assert np.max(np.abs(x - y)) <= rtol * np.max(np.abs(x)), name
    assert a.closed_loop.flaps.keys() == b.closed_loop.flaps.keys()
    for name, x in a.closed_loop.flaps.items():
        y = b.closed_loop.flaps[name]
        assert np.max(np.abs(x - y)) <= rtol * max(np.max(np.abs(x)), 1e-30), name
    return max(
        float(np.max(np.abs(getattr(a.closed_loop, n) - getattr(b.closed_loop, n))))
        / float(np.max(np.abs(getattr(a.closed_loop, n))))
        for n in ("heave_mid", "pitch_mid", "heave_third", "pitch_third")
    )


def _texts(cell) -> list[str]:
    return [str(item[0]) for item in np.asarray(cell).ravel()]


def _write(path: Path, A, B, C, D, **extra) -> Path:
    data = {"A": A, "B": B, "C": C, "D": D, **extra}
    if path.suffix == ".npz":
        np.savez(path, **data)
    else:
        scipy.io.savemat(path, data)
    return path


# --------------------------------------------------------------------------
# The export, as MATLAB reads it
# --------------------------------------------------------------------------


def test_robust_export_writes_mat_files_with_matlab_names(exported):
    folder, result = exported
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        f"{kind}_U60{suffix}" for kind in ("plant", "controller") for suffix in (".npz", ".mat")
    )
    K = scipy.io.loadmat(folder / "controller_U60.mat")
    P = scipy.io.loadmat(folder / "plant_U60.mat")
    with np.load(folder / "controller_U60.npz") as npz:
        for key in "ABCD":
            assert np.array_equal(K[key], npz[key])
        assert str(npz["feedback"]) == "positive" and str(npz["feedback_law"]) == "u = K y"
    assert K["A"].shape == (144, 144) and K["D"].shape == (22, 11)
    plant_outputs, plant_inputs = _texts(P["output_names"]), _texts(P["input_names"])
    assert plant_outputs == [f"alpha_{i}" for i in range(1, 12)]
    for ours, matlab in (
        ("input_names", "InputName"),
        ("output_names", "OutputName"),
        ("state_names", "StateName"),
    ):
        assert K[matlab].shape[1] == 1  # a column cell array, as MATLAB's ss stores it
        assert _texts(K[matlab]) == _texts(K[ours])
        assert _texts(P[matlab]) == _texts(P[ours])
    assert _texts(K["InputName"]) == plant_outputs and _texts(K["OutputName"]) == plant_inputs
    assert _texts(K["StateName"])[:2] == ["xk1", "xk2"]
    assert str(K["feedback"][0]) == "positive" and str(K["feedback_law"][0]) == "u = K y"
    assert float(K["speed"][0, 0]) == SPEED
    assert float(K["gamma"][0, 0]) == pytest.approx(result.gamma[0], rel=1e-12)
    assert float(K["gamma_min"][0, 0]) == pytest.approx(result.gamma_min[0], rel=1e-12)
    assert float(K["gamma_design"][0, 0]) == pytest.approx(result.gamma_design[0], rel=1e-12)


def test_python_control_closes_the_same_loop_from_the_mat_files(exported):
    folder, _ = exported
    K = scipy.io.loadmat(folder / "controller_U60.mat")
    P = scipy.io.loadmat(folder / "plant_U60.mat")
    plant = ct.ss(P["A"], P["B"], P["C"], P["D"])
    controller = ct.ss(K["A"], K["B"], K["C"], K["D"])
    theirs = np.linalg.eigvals(ct.feedback(plant, controller, sign=+1).A)
    ours = np.linalg.eigvals(np.asarray(closed_loop(plant, controller).A))
    assert len(theirs) == len(ours) == 288
    scale = np.maximum(1.0, np.abs(ours))
    distance = np.min(np.abs(ours[:, None] - theirs[None, :]), axis=1)
    assert np.all(distance <= 1e-7 * scale)
    assert np.max(theirs.real) < 0  # the designed loop is stable


# --------------------------------------------------------------------------
# A controller from a file replaces the design
# --------------------------------------------------------------------------


@pytest.mark.parametrize("suffix", [".mat", ".npz"])
def test_simulate_with_the_exported_file_is_the_designed_loop(
    session, exported, designed_run, suffix
):
    folder, _ = exported
    run = _simulate(session, folder / f"controller_U60{suffix}")
    worst = _same_histories(designed_run, run)
    assert worst <= 1e-9
    assert run.gamma == pytest.approx(designed_run.gamma, rel=1e-9)
    assert any(f"controller from controller_U60{suffix}" in n for n in run.notes)


def test_robust_with_the_file_gives_the_design_gamma(session, exported):
    folder, designed = exported
    request = RobustRequest(
        **CHOICES, speeds="60:60:1", controller=str(folder / "controller_U60.mat")
    )
    result = run_job("robust", session, request)
    assert result.gamma[0] == pytest.approx(designed.gamma[0], rel=1e-9)
    assert result.gamma_min[0] == pytest.approx(designed.gamma_min[0], rel=1e-12)
    assert result.gamma_design == [None]
    data = result.to_dict()
    assert data["controller_file"] == str(folder / "controller_U60.mat")
    assert data["controller_order"] == [144]


def test_a_negative_feedback_file_gives_the_same_loop(session, exported, designed_run, tmp_path):
    folder, _ = exported
    K = read_controller_file(folder / "controller_U60.npz")
    names = {"input_names": np.array(K.input_names), "output_names": np.array(K.output_names)}
    stated = _write(tmp_path / "neg.mat", K.A, K.B, -K.C, -K.D, feedback="negative", **names)
    _same_histories(designed_run, _simulate(session, stated))
    # no sign in the file: the request states it
    unsigned = _write(tmp_path / "neg.npz", K.A, K.B, -K.C, -K.D, **names)
    _same_histories(designed_run, _simulate(session, unsigned, feedback="negative"))


def test_signals_are_matched_by_name_and_by_position_without_names(exported, session, tmp_path):
    folder, _ = exported
    K = read_controller_file(folder / "controller_U60.npz")
    plant = build_plant(session, SPEED, model="fe", flaps=11)
    reference, _ = given_controller(folder / "controller_U60.npz").for_plant(plant)
    rng = np.random.default_rng(3)
    i, o = rng.permutation(11), rng.permutation(22)
    shuffled = _write(
        tmp_path / "shuffled.mat",
        K.A,
        K.B[:, i],
        K.C[o],
        K.D[np.ix_(o, i)],
        InputName=np.array([K.input_names[j] for j in i], dtype=object).reshape(-1, 1),
        OutputName=np.array([K.output_names[j] for j in o], dtype=object).reshape(-1, 1),
        feedback="positive",
    )
    matched, notes = given_controller(shuffled).for_plant(plant)
    bare, bare_notes = given_controller(
        _write(tmp_path / "bare.npz", K.A, K.B, K.C, K.D), "positive"
    ).for_plant(plant)
    for system in (matched, bare):
        for key in "ABCD":
            assert np.array_equal(getattr(system, key), getattr(reference, key))
        assert list(system.input_labels) == list(plant.output_names)
        assert list(system.output_labels) == list(plant.input_names)
    assert notes == []
    assert any("inputs have no names" in n for n in bare_notes)


def test_margins_and_faults_with_the_file_are_the_designs(session, exported):
    folder, _ = exported
    path = str(folder / "controller_U60.mat")
    for job, make in (
        ("margins", lambda **kw: MarginsRequest(**CHOICES, speeds="60:60:1", **kw)),
        ("faults", lambda **kw: FaultsRequest(**CHOICES, speed=SPEED, **kw)),
    ):
        designed = run_job(job, session, make()).to_dict()
        given = run_job(job, session, make(controller=path)).to_dict()
        if job == "margins":
            for key in ("gamma", "delay_margin_s", "disk_margin"):
                assert given[key] == pytest.approx(designed[key], rel=1e-7), key
        else:
            assert [c["gamma"] for c in given["cases"]] == pytest.approx(
                [c["gamma"] for c in designed["cases"]], rel=1e-7
            )
            assert given["gamma_design"] is None
        assert any("controller from controller_U60.mat" in n for n in given["notes"])


def test_buffeting_with_the_file_is_the_designs(session, exported):
    folder, _ = exported
    extra = {"speeds": "60:60:1", "design": "fe", "flaps": 11}
    designed = run_job("buffeting", session, BuffetingRequest(**extra, closed_loop=True))
    given = run_job(
        "buffeting",
        session,
        BuffetingRequest(**extra, controller=str(folder / "controller_U60.mat")),
    )
    a, b = designed.to_dict()["closed_loop"], given.to_dict()["closed_loop"]
    for key in ("rms_heave", "rms_pitch", "rms_flap_deg"):
        assert b[key][0] is not None
        assert b[key] == pytest.approx(a[key], rel=1e-7), key
    assert b["gamma_design"] == [None]
    assert any("controller from controller_U60.mat" in n for n in given.notes)


# --------------------------------------------------------------------------
# Errors: each names the field
# --------------------------------------------------------------------------


def _problem(call) -> tuple[str, str]:
    with pytest.raises(InputError) as caught:
        call()
    (problem,) = caught.value.problems
    return problem.path, problem.message


def test_file_errors_name_the_controller(tmp_path, section_plant):
    A, B, C, D = np.zeros((1, 1)), np.ones((1, 1)), np.ones((2, 1)), np.zeros((2, 1))
    garbage = tmp_path / "garbage.mat"
    garbage.write_bytes(b"not a mat file at all" * 10)
    text = tmp_path / "k.txt"
    text.write_text("A = 1")
    cases = [
        (tmp_path / "missing.mat", "does not exist"),
        (text, "must be a .mat or .npz file"),
        (garbage, "cannot read garbage.mat"),
        (_write(tmp_path / "noD.npz", A, B, C, D[:0]), "inconsistent sizes"),
        (_write(tmp_path / "bad.npz", A, B, C[:, :0], D), "inconsistent sizes"),
        (_write(tmp_path / "nan.npz", A * np.nan, B, C, D), "NaN or inf"),
        (
            _write(tmp_path / "names.npz", A, B, C, D, input_names=np.array(["a", "b"])),
            "2 input names for 1 inputs",
        ),
        (
            _write(tmp_path / "sign.npz", A, B, C, D, feedback="sideways"),
            "neither positive nor negative",
        ),
    ]
    np.savez(tmp_path / "abc.npz", A=A, B=B, C=C)
    cases.append((tmp_path / "abc.npz", "has no matrix D"))
    for path, words in cases:
        field, message = _problem(lambda p=path: given_controller(p, "positive"))
        assert field == "controller" and words in message, (path.name, message)


def test_signals_that_do_not_fit_the_plant(tmp_path, section_plant):
    A, B, C, D = np.zeros((1, 1)), np.ones((1, 1)), np.ones((2, 1)), np.zeros((2, 1))
    wrong = _write(
        tmp_path / "wrong.npz",
        A,
        B,
        C,
        D,
        input_names=np.array(["theta"]),
        output_names=np.array(["beta_t", "beta_l"]),
        feedback="positive",
    )
    field, message = _problem(lambda: given_controller(wrong).for_plant(section_plant))
    assert field == "controller"
    assert "missing alpha" in message and "not in the plant: theta" in message
    small = _write(tmp_path / "small.npz", A, B, C[:1], D[:1], feedback="positive")
    field, message = _problem(lambda: given_controller(small).for_plant(section_plant))
    assert field == "controller" and "has 1 inputs and 1 outputs" in message
    assert "2 inputs (beta_t, beta_l)" in message


def test_feedback_errors_name_the_feedback(tmp_path):
    A, B, C, D = np.zeros((1, 1)), np.ones((1, 1)), np.ones((2, 1)), np.zeros((2, 1))
    unsigned = _write(tmp_path / "unsigned.mat", A, B, C, D)
    signed = _write(tmp_path / "signed.mat", A, B, C, D, feedback="positive")
    field, message = _problem(lambda: given_controller(unsigned))
    assert field == "feedback"
    assert message == (
        "the file does not state its feedback sign: give feedback positive or negative"
    )
    field, message = _problem(lambda: given_controller(signed, "negative"))
    assert field == "feedback" and "states positive feedback" in message
    assert _problem(lambda: given_controller(None, "negative"))[0] == "feedback"
    assert given_controller(signed, "positive").feedback == "positive"
    assert given_controller(unsigned, "negative").feedback == "negative"


def test_job_requests_check_the_fields(session, tmp_path):
    with pytest.raises(InputError) as caught:
        run_job(
            "faults", session, FaultsRequest(controller=str(tmp_path / "k.mat"), feedback="neg")
        )
    assert caught.value.paths == ["feedback"]
    with pytest.raises(InputError) as caught:
        run_job("margins", session, MarginsRequest(controller=str(tmp_path / "none.mat")))
    assert caught.value.paths == ["controller"]
    assert FEEDBACK_CHOICES == FEEDBACK_SIGNS


def test_the_controller_file_is_an_input_the_export_may_not_replace(session, exported):
    folder, _ = exported
    path = folder / "controller_U60.mat"
    request = RobustRequest(
        **CHOICES, speeds="60:60:1", controller=str(path), export_dir=str(folder)
    )
    assert request.input_files() == {path: "the controller file (controller)"}
    before = path.read_bytes()
    field, message = _problem(lambda: run_job("robust", session, request))
    assert field == "export_dir" and "is the controller file (controller)" in message
    assert path.read_bytes() == before


# --------------------------------------------------------------------------
# core.ncfsyn: named signals, wrong types
# --------------------------------------------------------------------------


def test_ncfsyn_names_the_controller_after_the_plant(section_plant):
    for plant in (section_plant, section_plant.to_statespace()):
        K, gamma, g_min = core.ncfsyn(plant, 1.1)
        assert list(K.input_labels) == ["alpha"]
        assert list(K.output_labels) == ["beta_t", "beta_l"]
        assert list(K.state_labels)[:2] == ["xk1", "xk2"]
        assert gamma == pytest.approx(1.1 * g_min)
        loop = ct.feedback(section_plant.to_statespace(), K, sign=+1)  # python-control's loop
        assert np.max(np.linalg.eigvals(loop.A).real) < 0
    raw, _, _ = core.ncfsyn(tuple(getattr(section_plant, k) for k in "ABCD"), 1.1)
    assert list(raw.input_labels) == ["y[0]"] and list(raw.output_labels) == ["u[0]", "u[1]"]


@pytest.mark.parametrize(
    ("plant", "factor", "field"),
    [
        ([1.0, 2.0], 1.1, "plant"),
        (np.eye(4), 1.1, "plant"),
        ("plant", 1.1, "plant"),
        (None, 1.1, "plant"),
        ([[1.0], ["a"], [1.0], [0.0]], 1.1, "plant"),
        ("section", "1.1", "factor"),
        ("section", 0.9, "factor"),
    ],
)
def test_ncfsyn_wrong_types_are_input_errors(section_plant, plant, factor, field):
    target = section_plant if isinstance(plant, str) and plant == "section" else plant
    with pytest.raises(InputError) as caught:
        core.ncfsyn(target, factor)
    assert caught.value.paths == [field]
