"""The flap drives of a session (`Actuator`, the ``actuator`` block): servo, limits,
delay and sensor noise.

The servo and the delay belong to the plant every linear analysis designs on
and checks against (`core.plant.build_plant`: the servo's states after the
deck's, the delay as a Padé approximation of ``pade_order`` on the pitch
outputs).  The angle and rate limits and the sensor noise act in the time
simulation only (`core.simulation`), where the delay is exact.  Method and
conventions: ``docs/method-actuator.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from core.errors import Problem
from core.session.spec import Params, param


@dataclass(frozen=True, kw_only=True)
class Actuator(Params):
    """Flap drives and pitch sensors: servo, angle and rate limits, delay, noise."""

    path: ClassVar[str] = "actuator"

    bandwidth_hz: float | None = param(
        None,
        kind="float",
        unit="Hz",
        doc="servo bandwidth: the corner of a first-order servo, the natural frequency "
        "of a second-order one",
        gt=0,
        le=100,
        nullable=True,
        null_means="ideal drives (the flap is at its command)",
    )
    damping: float | None = param(
        None,
        kind="float",
        doc="damping ratio of a second-order servo",
        gt=0,
        le=10,
        nullable=True,
        null_means="a first-order servo",
    )
    max_angle_deg: float = param(
        15.0,
        kind="float",
        unit="deg",
        doc="flap angle limit in the time simulation (thin-aerofoil theory's range)",
        gt=0,
        le=90,
    )
    max_rate_deg_s: float | None = param(
        None,
        kind="float",
        unit="deg/s",
        doc="flap rate limit in the time simulation",
        gt=0,
        le=100000,
        nullable=True,
        null_means="unlimited",
    )
    delay_s: float = param(
        0.0,
        kind="float",
        unit="s",
        doc="sensing-computation-actuation delay, common to every flap channel",
        ge=0,
        le=10,
    )
    pade_order: int = param(
        6,
        kind="int",
        doc="order of the Padé approximation of the delay in the linear analyses",
        ge=1,
        le=12,
    )
    sensor_noise_rad: float = param(
        0.0,
        kind="float",
        unit="rad",
        doc="RMS noise of each pitch sensor in the time simulation (white, held over "
        "each simulation step)",
        ge=0,
        le=1,
    )

    @property
    def servo(self) -> str:
        """``"ideal"``, ``"first-order"`` or ``"second-order"``."""
        if self.bandwidth_hz is None:
            return "ideal"
        return "first-order" if self.damping is None else "second-order"

    @classmethod
    def schema_conditions(cls) -> list[dict[str, Any]]:
        """`cross_checks` as the JSON Schema states it: a damping needs a bandwidth."""
        return [
            {
                "if": {"properties": {"damping": {"type": "number"}}, "required": ["damping"]},
                "then": {
                    "required": ["bandwidth_hz"],
                    "properties": {"bandwidth_hz": {"type": "number"}},
                },
            }
        ]

    def cross_checks(self) -> list[Problem]:
        if self.damping is not None and self.bandwidth_hz is None:
            return [
                Problem(
                    f"{self.path}.damping",
                    "needs a servo: set actuator.bandwidth_hz, or damping to null",
                )
            ]
        return []


__all__ = ["Actuator"]
