"""The flapped deck elements: which bridge elements carry flaps, and how a load on
one element enters the modal coordinates.

Every flapped element carries a trailing and a leading flap.  By default the
``flaps.count`` elements (or ``flaps.coverage`` of the main span) are centred on
mid-span (``docs/method-plant.md`` section 5); a layout study may name the
elements itself.  `ElementMap` integrates element loads with the beam's
Hermite (heave) and linear (twist) shape functions, as
`core.aero.aeroelastic`'s modal model does.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from core.aero import Basis
from core.errors import InputError, Problem
from core.result import Result
from core.session import Flaps, Session, check_key, flap_count_problem
from core.structure import (
    DOFS_PER_NODE,
    RV,
    T,
    V,
    deck_line,
    hermite_integral,
    hermite_linear_mass,
    hermite_mass,
    linear_mass,
)


@dataclass(frozen=True)
class FlappedElement(Result):
    """One deck element carrying a trailing and a leading flap.

    ``index`` is the element's index in the bridge mesh (0 = leftmost);
    ``x_start``, ``x_end`` its ends (m from the left end of the first span).
    """

    index: int
    x_start: float
    x_end: float

    @property
    def x_mid(self) -> float:
        return 0.5 * (self.x_start + self.x_end)

    def to_dict(self) -> dict[str, float | int]:
        return {
            "index": self.index,
            "x_start": self.x_start,
            "x_end": self.x_end,
            "x_mid": self.x_mid,
        }


def _indices(value: object) -> bool:
    """Whether ``value`` is a list (or array) of integers, not a text."""
    if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
        return False
    return all(isinstance(i, numbers.Integral) and not isinstance(i, bool) for i in value)


def flapped_elements(session: Session, flaps: Flaps | int | Sequence[int] | None = None):
    """The flapped elements of the bridge mesh: ``(indices, mesh, notes)``.

    ``flaps.count`` elements (or ``round(flaps.coverage * n_main)``, at least
    1) centred on mid-span: the window starts ``(n_main - k) // 2`` elements
    into the main span, so when ``n_main - k`` is odd the extra element lies
    on the right and the window's centre is half an element left of
    mid-span.  An explicit sequence of element indices is used as given.
    """
    deck = deck_line(session)
    mesh = deck.mesh
    main = mesh.main_elements()
    notes: list[str] = []
    integer = isinstance(flaps, numbers.Integral) and not isinstance(flaps, bool)
    if flaps is not None and not (integer or isinstance(flaps, Flaps)):
        if not _indices(flaps):  # a text is a sequence too: "3" is not element 3
            raise InputError(
                Problem(
                    "flaps",
                    "must be a flap count, a Flaps block or a list of element indices, "
                    f"got {type(flaps).__name__} {flaps!r:.60}",
                )
            )
        chosen = sorted(int(i) for i in flaps)
        if not chosen:
            raise InputError(Problem("flaps", "the list of flapped elements is empty"))
        if len(set(chosen)) != len(chosen):
            raise InputError(Problem("flaps", "lists an element twice"))
        if chosen[0] < 0 or chosen[-1] >= mesh.n_elements:
            raise InputError(
                Problem("flaps", f"element indices must be in 0..{mesh.n_elements - 1}")
            )
        return np.array(chosen), mesh, notes
    spec = flaps if isinstance(flaps, Flaps) else session.flaps
    if integer:
        count, key = check_key("flaps.count", int(flaps)), "flaps.count"
    elif spec.coverage is not None:
        count, key = max(1, math.floor(spec.coverage * len(main) + 0.5)), "flaps.coverage"
        notes.append(
            f"flaps.coverage {spec.coverage:g} of {len(main)} main-span elements: {count} flapped"
        )
    else:
        count, key = spec.count, "flaps.count"
    # The session's own check (validate) with the same count and message; here
    # it also covers a count given explicitly.
    if deck.kind == "modal":
        too_many = None
        if count > len(main):
            too_many = Problem(
                key,
                f"must be <= {len(main)}, the elements of the main span in the modal file "
                f"({session.bridge.modal_file}), got {count}",
            )
    else:
        too_many = flap_count_problem(
            key, count, session.bridge.spans, session.bridge.element_length
        )
    if too_many is not None:
        raise InputError(too_many)
    start = (len(main) - count) // 2
    chosen = main[start : start + count]
    if (len(main) - count) % 2:
        notes.append(
            f"{count} flapped elements of {len(main)}: the window is centred to half an "
            "element (its centre lies half an element left of mid-span)"
        )
    return np.asarray(chosen), mesh, notes


class ElementMap:
    """Consistent loads of one deck element on the modal coordinates.

    The element's heave and twist DOFs are read from the modal shapes as
    `core.aero.aeroelastic.bridge_dofs` maps them (constrained DOFs are zero).
    """

    def __init__(self, basis: Basis):
        dofs = basis.extra["dofs"]
        self.model = dofs.model
        self.shapes = np.asarray(basis.shapes)
        self.row = {int(g): i for i, g in enumerate(dofs.model.free[dofs.index])}
        self.n = basis.size

    def _rows(self, dofs: list[int]) -> NDArray:
        """Modal values at element DOFs (constrained DOFs are zero), shape (len, n)."""
        out = np.zeros((len(dofs), self.n))
        for i, g in enumerate(dofs):
            if g in self.row:
                out[i] = self.shapes[self.row[g]]
        return out

    def element(self, e: int) -> tuple[NDArray, NDArray, float]:
        heave = [DOFS_PER_NODE * node + d for node in (e, e + 1) for d in (V, RV)]
        pitch = [DOFS_PER_NODE * node + T for node in (e, e + 1)]
        return self._rows(heave), self._rows(pitch), float(self.model.mesh.lengths[e])

    def square(self, e: int, X: NDArray) -> NDArray:
        """``Phi^T int N^T X N dx Phi`` for 2x2 local coefficients ``X`` on one element."""
        Ph, Pa, length = self.element(e)
        ha = hermite_linear_mass(length)
        return (
            X[0, 0] * Ph.T @ hermite_mass(length) @ Ph
            + X[0, 1] * Ph.T @ ha @ Pa
            + X[1, 0] * Pa.T @ ha.T @ Ph
            + X[1, 1] * Pa.T @ linear_mass(length) @ Pa
        )

    def column(self, e: int, x: NDArray) -> NDArray:
        """``Phi^T int N^T x dx`` for a load ``x = [P, M]`` per unit length, uniform on ``e``."""
        Ph, Pa, length = self.element(e)
        return x[0] * Ph.T @ hermite_integral(length) + x[1] * Pa.T @ np.full(2, length / 2)

    def pitch(self, e: int) -> NDArray:
        """Mean twist of element ``e`` (its two nodal values), a row on the coordinates."""
        _, Pa, _ = self.element(e)
        return Pa.mean(axis=0)


__all__ = ["ElementMap", "FlappedElement", "flapped_elements"]
