"""State-space input of the control stage: a python-control system or raw
``(A, B, C, D)``.

``A`` (n, n), ``B`` (n, m), ``C`` (p, n), ``D`` (p, m): ``m`` inputs, ``p``
outputs, time in s, continuous time only.  Every function of
`core.control` that takes a plant or a controller accepts both forms.
"""

from __future__ import annotations

from collections.abc import Sequence

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from core.errors import InputError

#: A plant or controller: a python-control system or raw ``(A, B, C, D)``.
SystemLike = ct.StateSpace | Sequence[ArrayLike]


def as_abcd(system: SystemLike) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return the four state-space matrices of a system as 2-D float arrays.

    Parameters
    ----------
    system : control.StateSpace, control.LTI or sequence of 4 array_like
        A continuous-time system, or raw ``(A, B, C, D)`` with shapes
        (n, n), (n, m), (p, n), (p, m).

    Returns
    -------
    A, B, C, D : ndarray
        Float copies with consistent shapes (n may be 0).

    Raises
    ------
    InputError
        Discrete-time systems, wrong number of matrices, inconsistent shapes,
        non-finite entries.
    """
    if isinstance(system, ct.LTI):
        if ct.isdtime(system, strict=True):
            raise InputError("plant: must be continuous-time, got a discrete-time system")
        ss = system if isinstance(system, ct.StateSpace) else ct.ss(system)
        mats = (ss.A, ss.B, ss.C, ss.D)
    else:
        if len(system) != 4:
            raise InputError(f"plant: expected (A, B, C, D), got {len(system)} matrices")
        mats = tuple(system)
    A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in mats)
    # np.atleast_2d turns an empty A into shape (1, 0); normalise the n = 0 case.
    p, m = D.shape
    n = A.shape[0] if A.size else 0
    A = A.reshape(n, n)
    B = B.reshape(n, m)
    C = C.reshape(p, n)
    if A.shape != (n, n) or B.shape != (n, m) or C.shape != (p, n):
        raise InputError(
            f"plant: inconsistent shapes A{A.shape}, B{B.shape}, C{C.shape}, D{D.shape}"
        )
    if not all(np.all(np.isfinite(M)) for M in (A, B, C, D)):
        raise InputError("plant: matrices contain NaN or inf")
    return A, B, C, D


def as_statespace(system: SystemLike) -> ct.StateSpace:
    """Return ``system`` as a continuous-time ``control.StateSpace``.

    Accepts the same inputs as :func:`as_abcd`.
    """
    return continuous_ss(*as_abcd(system))


def continuous_ss(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> ct.StateSpace:
    """A continuous-time StateSpace (``dt = 0`` also for static gains)."""
    return ct.ss(A, B, C, D, dt=0)


__all__ = ["SystemLike", "as_abcd", "as_statespace", "continuous_ss"]
