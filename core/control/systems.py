"""State-space input of the control stage: a python-control system or raw
``(A, B, C, D)``.

``A`` (n, n), ``B`` (n, m), ``C`` (p, n), ``D`` (p, m): ``m`` inputs, ``p``
outputs, time in s, continuous time only.  Every function of
`core.control` that takes a plant or a controller accepts both forms (and a
`core.plant.Plant`); anything else is an `InputError` naming the argument.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from core.errors import InputError, Problem
from core.plant import Plant

#: A plant or controller: a python-control system or raw ``(A, B, C, D)``
#: (our `core.plant.Plant` is accepted too).
SystemLike = ct.StateSpace | Plant | Sequence[ArrayLike]


def _kind(value: object) -> str:
    """A value's type in words, for an error message."""
    if isinstance(value, np.ndarray):
        return f"a numpy array of shape {value.shape}"
    if isinstance(value, (list, tuple)):
        return f"a {type(value).__name__} of {len(value)} items"
    return f"a {type(value).__name__}"


def as_abcd(
    system: SystemLike, name: str = "plant"
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return the four state-space matrices of a system as 2-D float arrays.

    Parameters
    ----------
    system : control.StateSpace, control.LTI, core.plant.Plant or sequence of 4 array_like
        A continuous-time system, or raw ``(A, B, C, D)`` (a tuple or list)
        with shapes (n, n), (n, m), (p, n), (p, m).
    name : str, default "plant"
        The argument the problems name.

    Returns
    -------
    A, B, C, D : ndarray
        Float copies with consistent shapes (n may be 0).

    Raises
    ------
    InputError
        Naming ``name``: another type (a bare numpy array, a number, text),
        discrete-time systems, wrong number of matrices, entries that are not
        real numbers, inconsistent shapes, non-finite entries.
    """
    if isinstance(system, Plant):
        mats: tuple = (system.A, system.B, system.C, system.D)
    elif isinstance(system, ct.LTI):
        if ct.isdtime(system, strict=True):
            raise InputError(Problem(name, "must be continuous-time, got a discrete-time system"))
        try:
            ss = system if isinstance(system, ct.StateSpace) else ct.ss(system)
        except (ValueError, TypeError) as exc:  # an improper transfer function
            raise InputError(Problem(name, f"has no state-space realisation: {exc}")) from exc
        mats = (ss.A, ss.B, ss.C, ss.D)
    elif isinstance(system, (tuple, list)):
        if len(system) != 4:
            raise InputError(Problem(name, f"expected (A, B, C, D), got {len(system)} matrices"))
        mats = tuple(system)
    else:
        raise InputError(
            Problem(
                name,
                "must be a control.StateSpace, a core.plant.Plant or a tuple (A, B, C, D), "
                f"got {_kind(system)}",
            )
        )
    try:
        A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in mats)
    except (TypeError, ValueError) as exc:
        raise InputError(Problem(name, f"the matrices must hold real numbers: {exc}")) from exc
    # np.atleast_2d turns an empty A into shape (1, 0); normalise the n = 0 case.
    p, m = D.shape[-2:] if D.ndim == 2 else (0, 0)
    n = A.shape[0] if A.size else 0
    try:
        A = A.reshape(n, n)
        B = B.reshape(n, m)
        C = C.reshape(p, n)
    except ValueError:
        pass  # reported just below with the shapes as given
    if A.shape != (n, n) or B.shape != (n, m) or C.shape != (p, n) or D.ndim != 2:
        raise InputError(
            Problem(name, f"inconsistent shapes A{A.shape}, B{B.shape}, C{C.shape}, D{D.shape}")
        )
    if not all(np.all(np.isfinite(M)) for M in (A, B, C, D)):
        raise InputError(Problem(name, "matrices contain NaN or inf"))
    return A, B, C, D


def as_statespace(system: SystemLike) -> ct.StateSpace:
    """Return ``system`` as a continuous-time ``control.StateSpace``.

    Accepts the same inputs as :func:`as_abcd`.
    """
    return continuous_ss(*as_abcd(system))


def continuous_ss(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> ct.StateSpace:
    """A continuous-time StateSpace (``dt = 0`` also for static gains)."""
    return ct.ss(A, B, C, D, dt=0)


@dataclass(frozen=True)
class SystemData:
    """A ``control.StateSpace`` as plain data, to send between processes.

    python-control's systems cannot be pickled (they hold a lambda), and a
    design process (`core.control.pool`) sends its controllers back: the
    matrices and the signal names go instead, and `system` rebuilds the same
    system.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    states: tuple[str, ...]

    @classmethod
    def of(cls, system: ct.StateSpace) -> SystemData:
        return cls(
            *(np.asarray(M) for M in (system.A, system.B, system.C, system.D)),
            inputs=tuple(system.input_labels),
            outputs=tuple(system.output_labels),
            states=tuple(system.state_labels),
        )

    def system(self) -> ct.StateSpace:
        """The continuous-time system, with its signal names."""
        return ct.ss(
            self.A,
            self.B,
            self.C,
            self.D,
            dt=0,
            inputs=list(self.inputs),
            outputs=list(self.outputs),
            states=list(self.states),
        )


__all__ = ["SystemData", "SystemLike", "as_abcd", "as_statespace", "continuous_ss"]
