"""The control plant as a state space: `Plant` (one wind speed), its frequency
response and its files.

`state_space_response` is the one frequency-response evaluation of the engine
(plants here, controllers in `core.control.responses`), and `channel_index` the
one rule for picking a signal by name or index.
"""

from __future__ import annotations

import numbers
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.errors import InputError, Problem
from core.plant.elements import FlappedElement
from core.result import Result
from core.session import write_atomic_with

#: Frequencies solved together in `state_space_response` (bounds the memory).
_BATCH = 64


def state_space_response(
    A: ArrayLike, B: ArrayLike, C: ArrayLike, D: ArrayLike, omega: ArrayLike
) -> NDArray[np.complex128]:
    """``C (i w I - A)^-1 B + D`` at every circular frequency ``w`` of ``omega`` (rad/s).

    Parameters
    ----------
    A, B, C, D : array_like
        Shapes (n, n), (n, m), (p, n), (p, m); ``n`` may be 0 (a static gain).
    omega : array_like, shape (k,)
        Circular frequencies (rad/s).

    Returns
    -------
    ndarray, shape (k, p, m)
        Complex; solved in batches of 64 frequencies (bounded memory).
    """
    A = np.asarray(A, dtype=float)
    B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (B, C, D))
    flat = np.asarray(omega, dtype=float).ravel()
    n = A.shape[0] if A.size else 0
    out = np.empty((len(flat), D.shape[0], D.shape[1]), dtype=complex)
    if n == 0:
        out[:] = D
        return out
    for start in range(0, len(flat), _BATCH):
        w = flat[start : start + _BATCH]
        pencil = 1j * w[:, None, None] * np.eye(n) - A
        X = np.linalg.solve(pencil, np.broadcast_to(B, (len(w), *B.shape)))
        out[start : start + len(w)] = C @ X + D
    return out


def channel_index(which: int | str, names: Sequence[str], argument: str) -> int:
    """The index of one signal of ``names``, given by its name or by an index ``0..len - 1``.

    Raises
    ------
    InputError
        Naming ``argument`` (e.g. ``input`` or ``output``): an unknown name, an
        index out of range, or neither a name nor an integer.
    """
    if isinstance(which, str):
        if which not in names:
            raise InputError(
                Problem(argument, f"unknown channel {which!r}; one of {', '.join(names)}")
            )
        return list(names).index(which)
    if isinstance(which, bool) or not isinstance(which, numbers.Integral):
        raise InputError(Problem(argument, f"must be a channel name or index, got {which!r}"))
    index = int(which)
    if not 0 <= index < len(names):
        raise InputError(Problem(argument, f"index must be 0..{len(names) - 1}, got {index}"))
    return index


#: Our name lists and the MATLAB ``ss`` properties a ``.mat`` file repeats them as.
MATLAB_NAMES = {
    "input_names": "InputName",
    "output_names": "OutputName",
    "state_names": "StateName",
}

#: The suffixes `write_state_space` writes.
STATE_SPACE_SUFFIXES = (".npz", ".mat")


def cell_column(names: Sequence[str]) -> NDArray[np.object_]:
    """``names`` as an ``(n, 1)`` object array: a column cell array of char in ``.mat``."""
    column = np.empty((len(names), 1), dtype=object)
    for i, name in enumerate(names):
        column[i, 0] = str(name)
    return column


def mat_variables(data: dict[str, Any]) -> dict[str, Any]:
    """`data` (the ``.npz`` arrays of a system) as ``scipy.io.savemat`` variables.

    The name lists become column cell arrays of char, under our names and
    MATLAB's (`MATLAB_NAMES`), so that in MATLAB
    ``ss(S.A, S.B, S.C, S.D, 'InputName', S.InputName, 'OutputName',
    S.OutputName, 'StateName', S.StateName)`` works as it is; texts become
    char arrays.
    """
    out: dict[str, Any] = {}
    for key, value in data.items():
        array = np.asarray(value)
        if key in MATLAB_NAMES:
            out[key] = out[MATLAB_NAMES[key]] = cell_column([str(v) for v in array.ravel()])
        elif array.dtype.kind == "U":
            # a 0-d text: savemat would store a char matrix of one row anyway
            out[key] = str(array) if array.ndim == 0 else cell_column(list(array.ravel()))
        else:
            out[key] = array
    return out


def write_state_space(path: str | os.PathLike[str], data: dict[str, Any]) -> Path:
    """Write a system's arrays to ``.npz`` or ``.mat`` (by the suffix) atomically.

    ``.npz`` holds `data` as it is; ``.mat`` holds `mat_variables` of it
    (MATLAB 5 format, compressed).  A temporary file in the same folder is
    renamed over the target, so a failed write never leaves a half-written
    file.

    Raises
    ------
    InputError
        A suffix other than ``.npz`` or ``.mat``, naming ``path``.
    """
    target = Path(path)
    suffix = target.suffix.lower()
    if suffix not in STATE_SPACE_SUFFIXES:
        raise InputError(Problem("path", f"must end in .npz or .mat, got {target.name!r}"))

    def write(handle) -> None:
        if suffix == ".npz":
            np.savez(handle, **data)
            return
        import scipy.io

        scipy.io.savemat(handle, mat_variables(data), do_compression=True)

    return write_atomic_with(target, write)


@dataclass(frozen=True, eq=False)  # eq=False: arrays have no single truth value
class Plant(Result):
    """Open-loop plant ``x' = A x + B u``, ``z = C x + D u`` at one wind speed.

    Attributes
    ----------
    A, B, C, D : ndarray
        Real state-space matrices; time in s, inputs the flap angles (rad) in
        the order ``beta_t1, beta_l1, ..., beta_tk, beta_lk`` (or the servo
        commands with an actuator), outputs the deck pitch of each flapped
        element ``alpha_1 .. alpha_k`` (rad; mean of its two nodal twists).
        Angles as in ``docs/conventions.md`` ("Coordinates and signs"):
        ``alpha`` nose-up, flaps relative to the deck in the same rotational
        sense.  Read-only.
    state_names, input_names, output_names : tuple of str
    speed : float
        Wind speed (m/s).
    model : str
        ``"fe"`` (modal bridge model) or ``"section"`` (2-DOF section).
    flapped_elements : tuple of FlappedElement
        The flapped elements of the bridge, left to right (empty for the
        section).
    info : dict
        JSON-ready description: hinges, half chords, circulation model,
        actuator, state counts.
    notes : tuple of str
        What the user should know about this plant (centring, conventions).
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    D: NDArray[np.float64]
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    speed: float
    model: str
    flapped_elements: tuple[FlappedElement, ...] = ()
    info: dict[str, Any] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for name in ("A", "B", "C", "D"):
            array = np.array(getattr(self, name), dtype=float)
            array.flags.writeable = False
            object.__setattr__(self, name, array)
        n, m, p = self.A.shape[0], self.B.shape[1], self.C.shape[0]
        shapes = {"A": (n, n), "B": (n, m), "C": (p, n), "D": (p, m)}
        for name, shape in shapes.items():
            if getattr(self, name).shape != shape:
                raise ValueError(f"Plant.{name}: shape {getattr(self, name).shape}, not {shape}")
        if (len(self.state_names), len(self.input_names), len(self.output_names)) != (n, m, p):
            raise ValueError("Plant: the name lists do not match the matrix sizes")

    # -- sizes and poles ------------------------------------------------------

    @property
    def order(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    def poles(self) -> NDArray[np.complex128]:
        """Eigenvalues of ``A`` (1/s), sorted by imaginary then real part."""
        values = np.linalg.eigvals(self.A)
        return values[np.lexsort((values.real, values.imag))]

    def unstable_poles(self) -> NDArray[np.complex128]:
        """The poles with a positive real part (1/s)."""
        values = self.poles()
        return values[values.real > 0.0]

    # -- frequency response ---------------------------------------------------

    def frequency_response(
        self,
        omega: ArrayLike,
        input: int | str | None = None,
        output: int | str | None = None,
    ) -> NDArray[np.complex128]:
        """``C (i omega I - A)^-1 B + D`` at the circular frequencies ``omega`` (rad/s).

        ``input`` and ``output`` pick one channel by name or index (`channel_index`);
        ``None`` keeps all.  The result has shape ``omega.shape + (outputs, inputs)``
        with the ``None`` axes only (a scalar per frequency for one pair).
        """
        omega = np.asarray(omega, dtype=float)
        j = slice(None) if input is None else channel_index(input, self.input_names, "input")
        i = slice(None) if output is None else channel_index(output, self.output_names, "output")
        B = self.B[:, j].reshape(self.order, -1)
        C = self.C[i].reshape(-1, self.order)
        D = np.reshape(self.D[i, j], (C.shape[0], B.shape[1]))
        out = state_space_response(self.A, B, C, D, omega.ravel())
        keep = (C.shape[0],) * (not isinstance(i, int)) + (B.shape[1],) * (not isinstance(j, int))
        return out.reshape(omega.shape + keep)

    # -- python-control, files, JSON ------------------------------------------

    def to_statespace(self):
        """The plant as a ``control.StateSpace`` with named signals."""
        import control as ct

        return ct.ss(
            self.A,
            self.B,
            self.C,
            self.D,
            inputs=list(self.input_names),
            outputs=list(self.output_names),
            states=list(self.state_names),
        )

    def arrays(self) -> dict[str, Any]:
        """Everything `export` writes, as arrays."""
        return {
            "A": np.asarray(self.A),
            "B": np.asarray(self.B),
            "C": np.asarray(self.C),
            "D": np.asarray(self.D),
            "state_names": np.array(self.state_names, dtype=str),
            "input_names": np.array(self.input_names, dtype=str),
            "output_names": np.array(self.output_names, dtype=str),
            "speed": np.array(self.speed),
            "model": np.array(self.model),
            "flapped_elements": np.array([e.index for e in self.flapped_elements], dtype=int),
            "flapped_x_mid": np.array([e.x_mid for e in self.flapped_elements], dtype=float),
        }

    def export(self, path: str | os.PathLike[str]) -> Path:
        """Write the plant to ``.npz`` (numpy) or ``.mat`` (MATLAB) atomically.

        The file holds ``A, B, C, D``, the state, input and output names
        (string arrays; cell arrays in ``.mat``, there also as MATLAB's
        ``StateName``, ``InputName``, ``OutputName``), ``speed``, ``model``
        and the flapped elements (`write_state_space`).
        """
        return write_state_space(path, self.arrays())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no matrices): order, signals, poles, flapped elements."""
        poles = self.poles()
        unstable = poles[poles.real > 0.0]
        return {
            "model": self.model,
            "speed": float(self.speed),
            "order": self.order,
            "inputs": list(self.input_names),
            "outputs": list(self.output_names),
            "states": list(self.state_names),
            "biproper": bool(np.any(self.D != 0.0)),
            "poles": {
                "real": [float(v.real) for v in poles],
                "imag": [float(v.imag) for v in poles],
            },
            "unstable": len(unstable),
            "unstable_poles": {
                "real": [float(v.real) for v in unstable],
                "imag": [float(v.imag) for v in unstable],
            },
            "flapped_elements": [e.to_dict() for e in self.flapped_elements],
            "info": self.info,
            "notes": list(self.notes),
        }


__all__ = [
    "MATLAB_NAMES",
    "STATE_SPACE_SUFFIXES",
    "Plant",
    "cell_column",
    "channel_index",
    "mat_variables",
    "state_space_response",
    "write_state_space",
]
