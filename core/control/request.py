"""A design request: the design, the flaps and the synthesis settings resolved
against the session, and the wind speeds of a sweep.

Every value that stands for a session key is checked with that key's own
`Spec` (`core.session.checks`), so a request accepts exactly what a session
file accepts and its errors name the key: ``design`` -> ``control.design``,
``gamma_factor`` -> ``control.gamma_factor``, ``order`` -> ``control.order``,
``flaps`` -> ``flaps.count``, ``coverage`` -> ``flaps.coverage``, ``speeds``
-> ``control.speeds``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from core.control.controller_file import GivenController
from core.errors import InputError, Problem
from core.plant import flapped_elements
from core.result import Result
from core.session import Flaps, Session, check_key, key_spec, speed_list

#: The designs: where the controller is synthesised and how it is applied
#: (the choices of ``control.design``: ``section``, ``diagonal``, ``fe``).
DESIGNS: tuple[str, ...] = key_spec("control.design").choices


@dataclass(frozen=True)
class DesignRequest(Result):
    """A validated design request (what `design_controller` needs besides the speed).

    Attributes
    ----------
    design : str
        One of `DESIGNS`.
    flaps : Flaps
        The flaps block used for the bridge plant (count or coverage) and for
        the flap widths of the section plant.
    factor : float
        ``gamma_factor``: the synthesis level is ``factor * gamma_min`` (>= 1).
    order : int or None
        Reduced controller order (per-element compensator for ``"diagonal"``),
        ``None`` for no reduction.
    controller : GivenController or None
        A controller from a file that replaces the synthesis
        (`core.control.controller_file`); the design then only chooses the
        plant it is closed around (the section for ``"section"``, the bridge
        otherwise), and ``factor`` and ``order`` are not used.
    """

    design: str
    flaps: Flaps
    factor: float
    order: int | None
    controller: GivenController | None = None

    @property
    def title(self) -> str:
        """The controller in words: ``"fe design"`` or ``"controller K.mat"``."""
        if self.controller is None:
            return f"{self.design} design"
        return f"controller {self.controller.name}"

    @property
    def model(self) -> str:
        """The plant the index is measured on: ``"section"`` or ``"fe"``."""
        return "section" if self.design == "section" else "fe"

    def to_dict(self) -> dict[str, Any]:
        return {
            "design": self.design,
            "model": self.model,
            "gamma_factor": self.factor,
            "order": self.order,
            "flaps": {"count": self.flaps.count, "coverage": self.flaps.coverage},
            "controller": None if self.controller is None else self.controller.to_dict(),
        }


def _flaps_block(session: Session, flaps: int | None, coverage: float | None) -> Flaps:
    """The session's flaps block with an explicit count or coverage applied."""
    if flaps is not None and coverage is not None:
        raise InputError(Problem("flaps.coverage", "give a flap count or a coverage, not both"))
    spec = session.flaps
    if flaps is not None:
        return dataclasses.replace(spec, count=check_key("flaps.count", flaps), coverage=None)
    if coverage is not None:
        return dataclasses.replace(spec, coverage=check_key("flaps.coverage", coverage))
    return spec


def design_request(
    session: Session,
    *,
    design: str | None = None,
    flaps: int | None = None,
    coverage: float | None = None,
    gamma_factor: float | None = None,
    order: int | None = None,
    controller: GivenController | None = None,
) -> DesignRequest:
    """Resolve a design request against the session's ``control`` and ``flaps`` blocks.

    ``None`` takes the session's value (``control.design``,
    ``control.gamma_factor``, ``control.order``, ``flaps``).  A given value is
    checked as its session key, so it accepts exactly what a session file
    accepts: ``gamma_factor`` in ``[1, 100]``, ``order`` an integer ``>= 1``,
    ``flaps`` an integer ``>= 1``, ``coverage`` in ``(0, 1]``.  The controller
    is not reduced when the resolved order is ``None`` (``control.order``
    null); ``order=0`` is an error, not "no reduction".  ``controller`` (a
    controller from a file, `core.control.controller_file.given_controller`)
    replaces the synthesis.

    Raises
    ------
    InputError
        Naming ``control.design``, ``control.gamma_factor``,
        ``control.order``, ``flaps.count`` or ``flaps.coverage``.
    """
    control = session.control
    design = control.design if design is None else check_key("control.design", design)
    factor = (
        control.gamma_factor
        if gamma_factor is None
        else check_key("control.gamma_factor", gamma_factor)
    )
    order = control.order if order is None else check_key("control.order", order)
    spec = _flaps_block(session, flaps, coverage)
    if design != "section":
        flapped_elements(session, spec)  # too many flaps: InputError naming flaps.count
    return DesignRequest(
        design=design, flaps=spec, factor=float(factor), order=order, controller=controller
    )


def resolve_speeds(
    session: Session, speeds: Sequence[float] | str | Mapping[str, Any] | None
) -> list[float]:
    """Wind speeds of a sweep (m/s), ascending without repeats.

    ``None`` gives ``control.speeds``; ``"start:stop:step"`` or a mapping is
    a range checked as the ``control.speeds`` block; a sequence lists the
    speeds.  Every speed is checked with the bounds of ``control.speeds``
    (``<= 1000``) and must be ``> 0`` for a design (``InputError`` naming
    ``control.speeds``).
    """
    raw = session.control.speeds.values() if speeds is None else speeds
    return speed_list("control.speeds", raw, positive=True)


__all__ = ["DESIGNS", "DesignRequest", "design_request", "resolve_speeds"]
