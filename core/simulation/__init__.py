"""Time simulation: the open- and closed-loop response to an initial twist (`response`)."""

from core.simulation.response import simulate

__all__ = [
    "simulate",
]
