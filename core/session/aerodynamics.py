"""The aerodynamic blocks of a session: the air and load model (`Aero`) and the deck
flaps (`Flaps`); their drives are the ``actuator`` block (`core.session.actuator`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from core.session.spec import Params, block, param
from core.session.wind import Coefficients


@dataclass(frozen=True, kw_only=True)
class Aero(Params):
    """Air and aerodynamic model choices."""

    path: ClassVar[str] = "aero"

    rho: float = param(1.225, kind="float", unit="kg/m^3", doc="air density", gt=0, le=10)
    theory: str = param(
        "thin-aerofoil",
        kind="choice",
        choices=("thin-aerofoil", "flutter-derivatives"),
        doc="aerodynamic load model",
    )
    circulation: str = param(
        "quartic",
        kind="choice",
        choices=("quartic", "jones", "fit"),
        doc="rational approximation of Theodorsen's C(k) used in the state space",
    )
    fit_order: int = param(
        4, kind="int", doc="order of flaptui's own least-squares fit of C(k)", ge=1, le=8
    )
    derivatives_table: str | None = param(
        None,
        kind="str",
        doc="CSV of measured flutter derivatives (path relative to the session file)",
        nullable=True,
        null_means="thin-plate derivatives from C(k)",
    )
    roger_optimise: bool = param(
        True,
        kind="bool",
        doc="optimise the Roger lag poles by nonlinear least squares after the placement rule",
    )
    roger_poles: tuple[float, ...] | None = param(
        None,
        kind="floats",
        doc="the four lag poles of Roger's approximation, in units of K = omega B / U",
        gt=0,
        le=1000,
        lengths=(4,),
        unique=True,  # two equal lag rates make Roger's least-squares fit singular
        nullable=True,
        null_means="placed by flaptui's rule (docs/method-flutter-derivatives.md)",
    )
    coefficients: Coefficients = block(Coefficients)


@dataclass(frozen=True, kw_only=True)
class Flaps(Params):
    """Leading- and trailing-edge flaps on the deck."""

    path: ClassVar[str] = "flaps"

    count: int = param(
        11, kind="int", doc="number of flapped elements, centred on mid-span", ge=1, le=2000
    )
    coverage: float | None = param(
        None,
        kind="float",
        doc="fraction of the main span fitted with flaps; overrides count when set",
        gt=0,
        le=1,
        nullable=True,
        null_means="use count",
    )
    lead_width: float = param(3.0, kind="float", unit="m", doc="leading flap chord", gt=0, le=1000)
    trail_width: float = param(
        3.0, kind="float", unit="m", doc="trailing flap chord", gt=0, le=1000
    )
    integral: bool = param(
        True,
        kind="bool",
        doc="flaps are part of the deck chord (true) or extend it (false)",
    )


__all__ = [
    "Aero",
    "Flaps",
]
