"""A user's low-order compensator (paper Fig. 15): ``beta_t = K_t(s) alpha`` and
``beta_l = K_l(s) alpha`` from polynomial coefficients, and its robustness
index on the section plant along the wind speed.

The coefficients come from ``control.trail_num``, ``control.trail_den``,
``control.lead_num`` and ``control.lead_den`` (highest power of ``s`` first) or
from the call; ``K`` is connected with positive feedback ``u = K y``
(``docs/conventions.md``, "Feedback convention").
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import control as ct
import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from core.control.design import FEEDBACK, gamma_text, open_loop_index, plant_index
from core.control.request import resolve_speeds
from core.errors import InputError, Problem
from core.plant import build_plant
from core.progress import Progress
from core.progress import check_cancel as _check_cancel
from core.result import Result
from core.session import Session


@dataclass(frozen=True)
class Compensator(Result):
    """A user low-order compensator ``beta_t = K_t(s) alpha``, ``beta_l = K_l(s) alpha``.

    Coefficients are polynomial coefficients in ``s`` (1/s), highest power
    first; ``K`` is connected with positive feedback ``u = K y``.
    """

    trail_num: tuple[float, ...]
    trail_den: tuple[float, ...]
    lead_num: tuple[float, ...]
    lead_den: tuple[float, ...]

    def statespace(self) -> ct.StateSpace:
        """``[K_t; K_l]`` as one state space: input ``alpha``, outputs ``beta_t, beta_l``.

        Each transfer function in controllable canonical form (all its poles
        kept, no cancellation), stacked on the common input.
        """
        parts = [
            _canonical(self.trail_num, self.trail_den),
            _canonical(self.lead_num, self.lead_den),
        ]
        A = sla.block_diag(*[p[0] for p in parts])
        n = sum(p[0].shape[0] for p in parts)
        A = A.reshape(n, n)
        B = np.vstack([p[1] for p in parts]).reshape(n, 1)
        C = sla.block_diag(*[p[2] for p in parts]).reshape(2, n)
        D = np.vstack([p[3] for p in parts]).reshape(2, 1)
        return ct.ss(A, B, C, D, dt=0, inputs=["alpha"], outputs=["beta_t", "beta_l"])

    @property
    def order(self) -> int:
        return (len(self.trail_den) - 1) + (len(self.lead_den) - 1)

    def to_dict(self) -> dict[str, Any]:
        return {
            "trail": {"num": list(self.trail_num), "den": list(self.trail_den)},
            "lead": {"num": list(self.lead_num), "den": list(self.lead_den)},
            "order": self.order,
            "feedback": FEEDBACK,
        }


def _canonical(num: tuple[float, ...], den: tuple[float, ...]) -> tuple[NDArray, ...]:
    """Controllable canonical realisation of a proper SISO ``num/den``."""
    den_a = np.asarray(den, dtype=float)
    num_a = np.asarray(num, dtype=float)
    lead = den_a[0]
    den_a, num_a = den_a / lead, num_a / lead
    n = len(den_a) - 1
    b = np.concatenate([np.zeros(n + 1 - len(num_a)), num_a])
    A = np.zeros((n, n))
    if n:
        A[0] = -den_a[1:]
        A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    if n:
        B[0, 0] = 1.0
    C = (b[1:] - b[0] * den_a[1:]).reshape(1, n)
    return A, B, C, np.array([[b[0]]])


def _polynomial(key: str, raw: Sequence[float] | None, denominator: bool) -> tuple[float, ...]:
    if raw is None:
        raise InputError(
            Problem(
                key,
                "no user compensator: set control.trail_num, control.trail_den, "
                "control.lead_num and control.lead_den (highest power of s first)",
            )
        )
    try:
        values = [float(v) for v in raw]
    except (TypeError, ValueError):
        raise InputError(Problem(key, f"must be a list of numbers, got {raw!r}")) from None
    if not all(math.isfinite(v) for v in values):
        raise InputError(Problem(key, "must be finite numbers"))
    while len(values) > 1 and values[0] == 0.0:
        values.pop(0)  # leading zeros carry no degree
    if not values or (denominator and values[0] == 0.0):
        raise InputError(Problem(key, "must have a non-zero coefficient"))
    return tuple(values)


def resolve_compensator(
    session: Session,
    trail: tuple[Sequence[float], Sequence[float]] | None = None,
    lead: tuple[Sequence[float], Sequence[float]] | None = None,
) -> Compensator:
    """The user compensator: explicit ``(num, den)`` pairs or ``control.trail_num`` ...

    Raises
    ------
    InputError
        A missing polynomial (naming e.g. ``control.trail_num``), zero
        denominators, or an improper transfer function (numerator of higher
        degree than its denominator).
    """
    control = session.control
    trail = trail if trail is not None else (control.trail_num, control.trail_den)
    lead = lead if lead is not None else (control.lead_num, control.lead_den)
    polys = {}
    for name, (num, den) in (("trail", trail), ("lead", lead)):
        polys[f"{name}_num"] = _polynomial(f"control.{name}_num", num, False)
        polys[f"{name}_den"] = _polynomial(f"control.{name}_den", den, True)
        if len(polys[f"{name}_num"]) > len(polys[f"{name}_den"]):
            raise InputError(
                Problem(
                    f"control.{name}_num",
                    "the compensator must be proper (numerator degree <= denominator degree)",
                )
            )
    return Compensator(**polys)


def has_compensator(session: Session) -> bool:
    """Whether the session sets any of the user compensator's polynomials."""
    c = session.control
    return any(v is not None for v in (c.trail_num, c.trail_den, c.lead_num, c.lead_den))


@dataclass(frozen=True)
class CompensatorResult(Result):
    """Robustness index of a user compensator on the section plant along the speed.

    Attributes
    ----------
    speeds : list of float
        Wind speeds (m/s).
    gamma : list of float or None
        Achieved index on the section plant; ``None`` where the loop is unstable.
    gamma_open_loop : list of float or None
        Index with ``K = 0`` (``None`` above the open-loop flutter speed).
    compensator : Compensator
    notes : list of str
    timings : dict
    """

    speeds: list[float]
    gamma: list[float | None]
    gamma_open_loop: list[float | None]
    compensator: Compensator
    notes: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "model": "section",
            "speeds": self.speeds,
            "gamma": self.gamma,
            "gamma_open_loop": self.gamma_open_loop,
            "compensator": self.compensator.to_dict(),
            "notes": self.notes,
            "timings": self.timings,
        }


def compensator_sweep(
    session: Session,
    speeds: Sequence[float] | None = None,
    *,
    trail: tuple[Sequence[float], Sequence[float]] | None = None,
    lead: tuple[Sequence[float], Sequence[float]] | None = None,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> CompensatorResult:
    """Robustness index of a fixed low-order compensator on the section plant.

    Parameters
    ----------
    session
        Validated session.
    speeds
        Wind speeds (m/s); default ``control.speeds``.
    trail, lead
        ``(num, den)`` of ``K_t(s)`` and ``K_l(s)`` (highest power first,
        ``beta = K(s) alpha`` with positive feedback); default
        ``control.trail_num/trail_den`` and ``control.lead_num/lead_den``.
        Paper Fig. 15: a first-order leading and a second-order trailing
        compensator.

    Raises
    ------
    InputError
        A missing or improper compensator (naming ``control.trail_num`` etc.)
        or bad speeds.
    """
    compensator = resolve_compensator(session, trail, lead)
    values = resolve_speeds(session, speeds)
    system = compensator.statespace()
    gammas: list[float | None] = []
    open_loop: list[float | None] = []
    notes: list[str] = []
    start = time.perf_counter()
    for i, speed in enumerate(values):
        _check_cancel(cancel)
        plant = build_plant(session, speed, model="section")
        g = plant_index(plant, system)
        gammas.append(g)
        open_loop.append(open_loop_index(plant))
        if g is None:
            notes.append(f"{speed:g} m/s: the compensator does not stabilise the section")
        if progress:
            progress(i + 1, len(values), f"compensator at {speed:g} m/s: gamma {gamma_text(g)}")
    return CompensatorResult(
        speeds=values,
        gamma=gammas,
        gamma_open_loop=open_loop,
        compensator=compensator,
        notes=notes,
        timings={"total_s": round(time.perf_counter() - start, 4)},
    )


__all__ = [
    "Compensator",
    "CompensatorResult",
    "compensator_sweep",
    "has_compensator",
    "resolve_compensator",
]
