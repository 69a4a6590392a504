"""Controller frequency responses (paper Figs 17-18): chosen entries of
``K(i omega)`` and the largest gain of every entry over a frequency grid.

``K`` maps the deck pitches ``alpha_i`` (rad) to the flap angles ``beta_ti``,
``beta_li`` (rad) with positive feedback ``u = K y`` (``docs/conventions.md``,
"Feedback convention"); gains are in rad/rad, frequencies in rad/s.  The
response is evaluated by `core.plant.state_space_response`, the same
evaluation as the plant's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import control as ct
import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.control.design import FEEDBACK, DesignedController
from core.control.systems import SystemLike, as_abcd
from core.errors import InputError, Problem
from core.plant import channel_index, state_space_response
from core.result import Result


def _controller_system(controller: DesignedController | SystemLike) -> ct.StateSpace:
    if isinstance(controller, DesignedController):
        return controller.active
    if isinstance(controller, ct.StateSpace):
        return controller
    return ct.ss(*as_abcd(controller), dt=0)


def _omega(omega: ArrayLike) -> NDArray[np.float64]:
    values = np.atleast_1d(np.asarray(omega, dtype=float)).ravel()
    if values.size == 0 or not np.all(np.isfinite(values)) or np.any(values < 0):
        raise InputError(Problem("omega", "must be finite circular frequencies >= 0 (rad/s)"))
    return values


def _response(system: ct.StateSpace, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
    """``K(i w)`` at every ``w``, shape (len(omega), outputs, inputs)."""
    return state_space_response(*as_abcd(system), omega)


def default_pairs(system: ct.StateSpace) -> list[tuple[str, str]]:
    """Paper Fig. 17's four entries: leftmost and middle element, leading and trailing flap.

    ``(output, input)`` pairs ``(beta_l1, alpha_1), (beta_t1, alpha_1),
    (beta_lm, alpha_m), (beta_tm, alpha_m)`` with ``m`` the middle element;
    for a section controller ``(beta_t, alpha), (beta_l, alpha)``.
    """
    inputs, outputs = list(system.input_labels), list(system.output_labels)
    if len(inputs) == 1:
        return [(outputs[0], inputs[0]), (outputs[-1], inputs[0])]
    mid = len(inputs) // 2
    pairs = []
    for i in (0, mid):
        pairs += [(outputs[2 * i + 1], inputs[i]), (outputs[2 * i], inputs[i])]
    return pairs


@dataclass(frozen=True)
class FrequencyResponse(Result):
    """Selected entries of a controller's frequency response.

    Attributes
    ----------
    omega : list of float
        Circular frequencies (rad/s).
    pairs : list of (str, str)
        ``(output, input)``: flap angle from deck pitch.
    magnitude : list of list of float
        ``|K_ij(i omega)|`` (rad/rad), one list per pair.
    phase_deg : list of list of float
        Phase (degrees, unwrapped along omega), one list per pair.
    """

    omega: list[float]
    pairs: list[tuple[str, str]]
    magnitude: list[list[float]]
    phase_deg: list[list[float]]

    def to_dict(self) -> dict[str, Any]:
        return {
            "omega": self.omega,
            "frequency_hz": [w / (2 * math.pi) for w in self.omega],
            "feedback": FEEDBACK,
            "pairs": [
                {"output": o, "input": i, "magnitude": m, "phase_deg": p}
                for (o, i), m, p in zip(self.pairs, self.magnitude, self.phase_deg, strict=True)
            ],
        }


def controller_frequency_response(
    controller: DesignedController | SystemLike,
    omega: ArrayLike,
    pairs: Sequence[tuple[int | str, int | str]] | None = None,
) -> FrequencyResponse:
    """Frequency response of chosen controller entries (paper Fig. 17).

    Parameters
    ----------
    controller
        A `DesignedController` (its reduced controller when it has one, else
        the full one), a ``control.StateSpace`` or ``(A, B, C, D)``.
    omega
        Circular frequencies (rad/s), >= 0.
    pairs
        ``(output, input)`` by name (``"beta_t6"``, ``"alpha_6"``) or index
        ``0..n - 1`` (`core.plant.channel_index`; errors name ``output`` or
        ``input``); default `default_pairs`.
    """
    system = _controller_system(controller)
    w = _omega(omega)
    outputs, inputs = list(system.output_labels), list(system.input_labels)
    chosen = default_pairs(system) if pairs is None else list(pairs)
    index = [
        (channel_index(o, outputs, "output"), channel_index(i, inputs, "input")) for o, i in chosen
    ]
    h = _response(system, w)
    mags, phases = [], []
    for o, i in index:
        values = h[:, o, i]
        mags.append([float(v) for v in np.abs(values)])
        phases.append([float(v) for v in np.degrees(np.unwrap(np.angle(values)))])
    return FrequencyResponse(
        omega=[float(v) for v in w],
        pairs=[(outputs[o], inputs[i]) for o, i in index],
        magnitude=mags,
        phase_deg=phases,
    )


@dataclass(frozen=True)
class MagnitudeMap(Result):
    """Largest gain of every controller entry over a frequency grid (paper Fig. 18).

    Attributes
    ----------
    outputs : list of str
        Rows: the flaps ``beta_t1, beta_l1, ...`` (the plant's inputs, 2k).
    inputs : list of str
        Columns: the pitches ``alpha_1 .. alpha_k``.
    magnitude : list of list of float
        ``max_w |K_ij(i w)|`` (rad/rad), shape (2k, k).
    peak_omega : list of list of float
        Where each maximum is reached (rad/s).
    omega_range : (float, float)
        The grid's ends (rad/s); the maximum is the grid's, a lower bound of
        the true supremum.
    """

    outputs: list[str]
    inputs: list[str]
    magnitude: list[list[float]]
    peak_omega: list[list[float]]
    omega_range: tuple[float, float]

    @property
    def max_gain(self) -> float:
        """The largest entry (rad/rad): flap angle per unit deck pitch."""
        return max(max(row) for row in self.magnitude)

    def array(self) -> NDArray[np.float64]:
        return np.array(self.magnitude)

    def to_dict(self) -> dict[str, Any]:
        return {
            "outputs": self.outputs,
            "inputs": self.inputs,
            "magnitude": self.magnitude,
            "peak_omega": self.peak_omega,
            "omega_range": list(self.omega_range),
            "max_gain": self.max_gain,
        }


def magnitude_map(
    controller: DesignedController | SystemLike, omega: ArrayLike | None = None
) -> MagnitudeMap:
    """``max_w |K_ij(i w)|`` for every entry of a controller, shape (2k, k).

    ``omega`` defaults to 600 log-spaced points over 0.01-100 rad/s.  With a
    2 degree deck pitch, an entry of ``g`` means up to ``2 g`` degrees of flap
    (paper section 5: at most 15 degrees below 80 m/s).
    """
    system = _controller_system(controller)
    w = _omega(np.geomspace(1e-2, 1e2, 600) if omega is None else omega)
    h = np.abs(_response(system, w))
    peak = np.argmax(h, axis=0)
    return MagnitudeMap(
        outputs=list(system.output_labels),
        inputs=list(system.input_labels),
        magnitude=h.max(axis=0).tolist(),
        peak_omega=w[peak].tolist(),
        omega_range=(float(w.min()), float(w.max())),
    )


__all__ = [
    "FrequencyResponse",
    "MagnitudeMap",
    "controller_frequency_response",
    "default_pairs",
    "magnitude_map",
]
