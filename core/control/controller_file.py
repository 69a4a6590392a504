"""Controller files: the ``.npz`` and ``.mat`` files a design exports, and a
controller designed elsewhere (MATLAB's ``ncfsyn``, python-control, a user's
own) read back to replace the design in a job.

Format (``docs/controller-files.md``): ``A, B, C, D`` of ``x' = A x + B y``,
``u = C x + D y`` with ``y`` the deck pitches (rad) and ``u`` the flap angles
(rad); the signal names under ours (``input_names``, ``output_names``,
``state_names``) or MATLAB's (``InputName``, ``OutputName``, ``StateName``),
and the feedback sign, ``feedback = "positive"`` (``u = K y``, the engine's
convention, ``docs/conventions.md``) or ``"negative"`` (``u = -K y``).

`read_controller_file` reads such a file; `given_controller` adds the sign
the user states; `GivenController.for_plant` matches it to a plant by signal
name and converts it to positive feedback.  Every problem is an `InputError`
naming ``controller`` (the file) or ``feedback`` (the sign).
"""

from __future__ import annotations

import math
import os
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import control as ct
import numpy as np
from numpy.typing import NDArray

from core.control.systems import SystemLike, as_abcd
from core.errors import InputError, Problem
from core.jsonsafe import finite_or_none
from core.plant import Plant
from core.plant.statespace import MATLAB_NAMES, STATE_SPACE_SUFFIXES
from core.result import Result

#: The feedback signs a file or a request may state.
FEEDBACK_SIGNS = ("positive", "negative")

#: The law each sign stands for (``y`` the pitches, ``u`` the flap angles).
FEEDBACK_LAWS = {"positive": "u = K y", "negative": "u = -K y"}

#: The files a design exports at each speed (the reduced controller only with a
#: reduction), each as ``.npz`` and ``.mat`` (`EXPORT_SUFFIXES`).
EXPORT_KINDS = ("plant", "controller", "controller_reduced")
EXPORT_SUFFIXES = STATE_SPACE_SUFFIXES


def _problem(message: str) -> InputError:
    return InputError(Problem("controller", message))


def controller_names(states: int) -> list[str]:
    """The state names of a controller: ``xk1, xk2, ...``."""
    return [f"xk{i + 1}" for i in range(states)]


# --------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------


def controller_arrays(
    system: SystemLike, plant: Plant, values: Mapping[str, Any]
) -> dict[str, Any]:
    """The arrays of a controller file for ``system``, a controller of ``plant``.

    Inputs are the plant's outputs, outputs its inputs, states ``xk1 ...``;
    ``feedback = "positive"`` with ``feedback_law = "u = K y"``.  ``values``
    (speed, gamma, ...) are added where they are finite numbers or texts;
    ``None`` or a non-finite number is left out.
    """
    A, B, C, D = as_abcd(system)
    data: dict[str, Any] = {
        "A": A,
        "B": B,
        "C": C,
        "D": D,
        "state_names": np.array(controller_names(A.shape[0]), dtype=str),
        "input_names": np.array(plant.output_names, dtype=str),
        "output_names": np.array(plant.input_names, dtype=str),
        "feedback": np.array("positive"),
        "feedback_law": np.array(FEEDBACK_LAWS["positive"]),
        "model": np.array(plant.model),
    }
    for key, value in values.items():
        if isinstance(value, str):
            data[key] = np.array(value)
        elif finite_or_none(value) is not None:
            data[key] = np.array(float(value))
    return data


def export_name(kind: str, speed: float, suffix: str = ".npz") -> str:
    """The file a design exports for ``kind`` (one of `EXPORT_KINDS`) at ``speed`` (m/s)."""
    return f"{kind}_U{speed:g}{suffix}"


# --------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ControllerFile:
    """A state-space controller read from a file, as the file holds it.

    Attributes
    ----------
    path : Path
    A, B, C, D : ndarray
        Shapes (n, n), (n, p), (m, n), (m, p): ``p`` inputs (measurements),
        ``m`` outputs (commands).
    input_names, output_names : tuple of str or None
        ``None`` when the file names no signals (or only empty names, as
        MATLAB's default ``InputName``).
    state_names : tuple of str
        The file's, else ``xk1 ...``.
    feedback : str or None
        ``"positive"`` or ``"negative"``; ``None`` when the file does not say.
    speed : float or None
        The wind speed (m/s) the file says it was designed at.
    """

    path: Path
    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    D: NDArray[np.float64]
    input_names: tuple[str, ...] | None
    output_names: tuple[str, ...] | None
    state_names: tuple[str, ...]
    feedback: str | None
    speed: float | None


def _load(path: Path) -> dict[str, Any]:
    """The variables of a ``.npz`` or ``.mat`` file (InputError naming ``controller``)."""
    suffix = path.suffix.lower()
    if suffix not in STATE_SPACE_SUFFIXES:
        raise _problem(f"{path.name!r} must be a .mat or .npz file")
    if not path.is_file():
        raise _problem(f"{path} does not exist or is not a file")
    try:
        if suffix == ".npz":
            with np.load(path, allow_pickle=False) as archive:
                return {key: archive[key] for key in archive.files}
        import scipy.io

        return {k: v for k, v in scipy.io.loadmat(path).items() if not k.startswith("__")}
    except NotImplementedError as exc:  # scipy: "Please use HDF reader for matlab v7.3 files"
        raise _problem(
            f"{path.name} is a MATLAB v7.3 (HDF5) file: save it with save(..., '-v7')"
        ) from exc
    except (OSError, ValueError, TypeError, zipfile.BadZipFile) as exc:
        raise _problem(f"cannot read {path.name}: {exc}") from exc


def _texts(value: Any) -> list[str]:
    """A list of texts from a string array (``.npz``), a cell array or a char matrix (``.mat``)."""
    array = np.asarray(value)
    if array.dtype == object:
        out: list[str] = []
        for item in array.ravel():
            inner = np.asarray(item)
            out.append("".join(str(x) for x in inner.ravel()) if inner.size else "")
        return out
    if array.dtype.kind == "U":
        return [str(x).rstrip() for x in np.atleast_1d(array).ravel()]
    raise _problem(f"signal names must be texts, got {array.dtype} values")


def _text(value: Any) -> str:
    texts = _texts(value)
    return texts[0].strip() if len(texts) == 1 else " ".join(texts).strip()


def _names(data: Mapping[str, Any], ours: str) -> tuple[str, ...] | None:
    """The names under ``ours`` or MATLAB's key; ``None`` when absent or all empty."""
    found = {}
    for key in (ours, MATLAB_NAMES[ours]):
        if key in data:
            names = tuple(name.strip() for name in _texts(data[key]))
            found[key] = names if any(names) else None
    values = [v for v in found.values() if v is not None]
    if len(values) == 2 and values[0] != values[1]:
        raise _problem(
            f"{ours} {list(values[0])} and {MATLAB_NAMES[ours]} {list(values[1])} disagree"
        )
    if values and "" in values[0]:
        raise _problem(f"{ours}: some signals are named and some are not: {list(values[0])}")
    if values and len(set(values[0])) != len(values[0]):
        raise _problem(f"{ours}: a signal name appears twice: {list(values[0])}")
    return values[0] if values else None


def _sign(data: Mapping[str, Any]) -> str | None:
    """The file's feedback sign: a text starting with positive/negative, or +1 / -1."""
    if "feedback" not in data:
        return None
    value = np.asarray(data["feedback"])
    if value.dtype.kind in "fi" and value.size == 1:
        number = float(value.ravel()[0])
        if number in (1.0, -1.0):
            return "positive" if number > 0 else "negative"
        raise _problem(f"its feedback {number:g} is neither +1 (positive) nor -1 (negative)")
    text = _text(value)
    word = text.split(":")[0].split()[0].lower() if text.split() else ""
    if word not in FEEDBACK_SIGNS:
        raise _problem(f"its feedback {text!r} is neither positive nor negative")
    return word


def _matrices(data: Mapping[str, Any], name: str) -> tuple[NDArray[np.float64], ...]:
    missing = [k for k in "ABCD" if k not in data]
    if missing:
        held = ", ".join(sorted(data)) or "nothing"
        raise _problem(
            f"{name} has no matrix {', '.join(missing)} (it holds {held}); a controller file "
            "holds A, B, C, D as variables (docs/controller-files.md)"
        )
    mats = []
    for key in "ABCD":
        array = np.asarray(data[key])
        if array.dtype.kind not in "fiub" or array.ndim > 2:
            raise _problem(
                f"{key} must be a real 2-D matrix, got {array.dtype} of shape {array.shape}"
            )
        mats.append(np.atleast_2d(array.astype(float)) if array.size else array.astype(float))
    A, B, C, D = mats
    D = D.reshape(D.shape if D.ndim == 2 else (0, 0))
    m, p = D.shape
    n = A.shape[0] if A.size else 0
    shapes = {"A": (n, n), "B": (n, p), "C": (m, n)}
    fixed = {}
    for key, M in zip("ABC", (A, B, C), strict=True):
        if M.size == 0 and math.prod(shapes[key]) == 0:
            M = M.reshape(shapes[key])
        if M.shape != shapes[key]:
            raise _problem(
                f"inconsistent sizes A{A.shape}, B{B.shape}, C{C.shape}, D{D.shape}: with "
                f"{n} states, {p} inputs and {m} outputs {key} must be {shapes[key]}"
            )
        fixed[key] = M
    if not all(np.all(np.isfinite(M)) for M in (*fixed.values(), D)):
        raise _problem(f"{name}: the matrices contain NaN or inf")
    return fixed["A"], fixed["B"], fixed["C"], D


def read_controller_file(path: str | os.PathLike[str]) -> ControllerFile:
    """Read a state-space controller from a ``.mat`` or ``.npz`` file.

    Raises
    ------
    InputError
        Naming ``controller``: the file is missing or unreadable, not
        ``.mat``/``.npz``, lacks a matrix, has inconsistent sizes, names that
        do not fit the sizes, or a feedback that is neither sign.
    """
    target = Path(path).expanduser()
    data = _load(target)
    A, B, C, D = _matrices(data, target.name)
    inputs, outputs = _names(data, "input_names"), _names(data, "output_names")
    states = _names(data, "state_names")
    for what, names, size in (("input", inputs, B.shape[1]), ("output", outputs, C.shape[0])):
        if names is not None and len(names) != size:
            raise _problem(f"{len(names)} {what} names for {size} {what}s: {list(names)}")
    if states is None or len(states) != A.shape[0]:
        states = tuple(controller_names(A.shape[0]))
    speed = (
        finite_or_none(float(np.asarray(data["speed"]).ravel()[0])) if "speed" in data else None
    )
    return ControllerFile(target, A, B, C, D, inputs, outputs, states, _sign(data), speed)


# --------------------------------------------------------------------------
# A controller given to a job
# --------------------------------------------------------------------------


def _order(names: tuple[str, ...], wanted: Sequence[str], what: str, plant_what: str) -> list[int]:
    """Positions in ``names`` of each of ``wanted``; an error listing what is missing/extra."""
    missing = [n for n in wanted if n not in names]
    extra = [n for n in names if n not in wanted]
    if missing or extra:
        parts = [f"missing {', '.join(missing)}"] if missing else []
        parts += [f"not in the plant: {', '.join(extra)}"] if extra else []
        raise _problem(
            f"its {what} do not match the plant's {plant_what} ({'; '.join(parts)}); "
            f"the plant's {plant_what}: {', '.join(wanted)}"
        )
    return [names.index(n) for n in wanted]


@dataclass(frozen=True, eq=False)
class GivenController(Result):
    """A controller from a file with its feedback sign settled, to replace a design.

    Attributes
    ----------
    file : ControllerFile
    feedback : str
        ``"positive"`` (``u = K y``) or ``"negative"`` (``u = -K y``).
    """

    file: ControllerFile
    feedback: str

    @property
    def path(self) -> str:
        """The file, as text."""
        return str(self.file.path)

    @property
    def name(self) -> str:
        """The file's name."""
        return self.file.path.name

    def to_dict(self) -> dict[str, Any]:
        f = self.file
        return {
            "path": self.path,
            "feedback": self.feedback,
            "states": int(f.A.shape[0]),
            "inputs": int(f.B.shape[1]),
            "outputs": int(f.C.shape[0]),
            "named": f.input_names is not None and f.output_names is not None,
            "speed": f.speed,
        }

    def for_plant(self, plant: Plant) -> tuple[ct.StateSpace, list[str]]:
        """The controller for ``plant`` in positive feedback, and notes.

        Its inputs are matched by name to the plant's outputs, its outputs to
        the plant's inputs (reordered); without names in the file, by
        position when the sizes agree (with a note).  A negative-feedback
        ``K`` becomes ``-K``.  The result is named as a design's controller.

        Raises
        ------
        InputError
            Naming ``controller``: names or sizes that do not match the plant.
        """
        f = self.file
        notes: list[str] = []
        p, m = len(plant.output_names), len(plant.input_names)
        rows, cols = list(range(f.C.shape[0])), list(range(f.B.shape[1]))
        for kind, names, count, wanted, what in (
            ("inputs", f.input_names, f.B.shape[1], plant.output_names, "outputs"),
            ("outputs", f.output_names, f.C.shape[0], plant.input_names, "inputs"),
        ):
            if names is None:
                if count != len(wanted):
                    raise _problem(
                        f"{self.name} has {f.B.shape[1]} inputs and {f.C.shape[0]} outputs; the "
                        f"{plant.model} plant has {p} outputs ({', '.join(plant.output_names)}) "
                        f"and {m} inputs ({', '.join(plant.input_names)})"
                    )
                notes.append(
                    f"controller {self.name}: its {kind} have no names: taken in the order of "
                    f"the plant's {what} ({', '.join(wanted)})"
                )
                continue
            order = _order(names, wanted, kind, what)
            if kind == "inputs":
                cols = order
            else:
                rows = order
        sign = 1.0 if self.feedback == "positive" else -1.0
        B = f.B[:, cols]
        C = sign * f.C[rows]
        D = sign * f.D[np.ix_(rows, cols)]
        if self.feedback == "negative":
            notes.append(f"controller {self.name}: negative feedback u = -K y, applied as -K")
        if f.speed is not None and not math.isclose(f.speed, plant.speed, rel_tol=1e-9):
            notes.append(
                f"controller {self.name} (for {f.speed:g} m/s) applied at {plant.speed:g} m/s"
            )
        system = ct.ss(
            f.A,
            B,
            C,
            D,
            dt=0,
            inputs=list(plant.output_names),
            outputs=list(plant.input_names),
            states=list(f.state_names),
        )
        return system, notes


def given_controller(
    path: str | os.PathLike[str] | None, feedback: str | None = None
) -> GivenController | None:
    """The controller of file ``path`` with its feedback sign settled (``None`` without a path).

    ``feedback`` (``"positive"`` or ``"negative"``) is required when the file
    does not state its sign and must agree with it when it does.

    Raises
    ------
    InputError
        Naming ``controller`` (see `read_controller_file`) or ``feedback``
        (no sign anywhere, a sign contradicting the file's, a sign without a
        file, or a value other than `FEEDBACK_SIGNS`).
    """
    if feedback is not None and feedback not in FEEDBACK_SIGNS:
        raise InputError(Problem("feedback", f"must be positive or negative, got {feedback!r}"))
    if path is None:
        if feedback is not None:
            raise InputError(Problem("feedback", "the sign of a controller file: give controller"))
        return None
    read = read_controller_file(path)
    if read.feedback is None and feedback is None:
        raise InputError(
            Problem(
                "feedback",
                "the file does not state its feedback sign: give feedback positive or negative",
            )
        )
    if read.feedback is not None and feedback is not None and feedback != read.feedback:
        raise InputError(
            Problem(
                "feedback",
                f"{read.path.name} states {read.feedback} feedback "
                f"({FEEDBACK_LAWS[read.feedback]}), not {feedback}: leave feedback out or fix "
                "the file",
            )
        )
    return GivenController(read, feedback or read.feedback or "positive")


__all__ = [
    "EXPORT_KINDS",
    "EXPORT_SUFFIXES",
    "FEEDBACK_LAWS",
    "FEEDBACK_SIGNS",
    "ControllerFile",
    "GivenController",
    "controller_arrays",
    "controller_names",
    "export_name",
    "given_controller",
    "read_controller_file",
]
