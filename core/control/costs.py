"""Estimated costs of the control jobs' steps: they size the phases of the progress.

A job's progress bar (`core.progress.Phases`) gives each phase a share in
proportion to its estimated cost, so that the bar is full when the job ends
and not before.  The estimates are CPU times measured on the Great Belt
session (one BLAS thread), at ``analysis.aero_modes`` 12, 8 and 4 (144-, 96-
and 48-state bridge plants); a bridge design's cost grows about as the square
of the state count (`DESIGN_EXPONENT`):

=====================================  =====  =====  =====
step (CPU s)                            144     96     48
=====================================  =====  =====  =====
``"section"`` design at one speed      0.006
``"diagonal"`` design at one speed     0.45   0.34   0.13
``"fe"`` design at one speed           0.29   0.12   0.037
open-loop sweep, bridge, 0..80 m/s     1.03   0.53   0.26
open-loop sweep, section, 0..80 m/s    0.11
=====================================  =====  =====  =====

The design costs are those after issue 18 (the balanced Riccati solver and
the central controller's index on n states: an ``"fe"`` design was 1.60 s
at 144 states before).  A bridge design's cost grows a little with the flap
count (the inputs and outputs of the plant; measured before issue 18: 1.38,
1.52, 1.57, 1.60, 1.80 and 1.89 s for 5, 7, 9, 11, 15 and 19 flaps;
`FLAP_COST`, per flap, about the 11 flaps of the table).
Only the ratios matter: a machine twice as fast makes every phase twice as
short.
"""

from __future__ import annotations

from core.aero import aero_model
from core.session import Session
from core.stability import sweep_cost

#: CPU cost (s) of one design at the reference size (144 plant states).
DESIGN_COST = {"section": 0.006, "diagonal": 0.45, "fe": 0.29}

#: How a bridge design's cost grows with the state count (fitted on the table).
DESIGN_EXPONENT = {"diagonal": 1.2, "fe": 2.0}

#: A bridge design's cost per flapped element, relative to the 11-flap cost
#: of the table (fitted: 1.2 s + 0.036 s per flap).
FLAP_COST = 0.0226
REFERENCE_FLAPS = 11

#: Plant states of the reference measurements.
REFERENCE_STATES = 144


def model_states(session: Session, model: str) -> int:
    """The state count of the ``"fe"`` or ``"section"`` plant (estimate).

    ``coordinates * (2 + lags)``: the bridge's ``2 * analysis.aero_modes``
    modal coordinates (the section's 2) with their rates and the lag states
    of the rational circulation function; plus the servo's and the Padé
    delay's states of the ``actuator`` block for ``flaps.count`` elements
    (one for the section).
    """
    lags = aero_model(session, "thin-aerofoil").lags
    coordinates = 2 if model == "section" else 2 * session.analysis.aero_modes
    elements = 1 if model == "section" else session.flaps.count
    actuator = session.actuator
    servo = 0 if actuator.bandwidth_hz is None else (2 if actuator.damping is None else 4)
    delay = actuator.pade_order if actuator.delay_s > 0 else 0
    return coordinates * (2 + lags) + elements * (servo + delay)


def size_scale(session: Session) -> float:
    """How a cost measured on the reference bridge plant (`REFERENCE_STATES`) scales to
    this session's: the square of the state count (the dense matrix products and
    eigenvalue problems that dominate the measured steps)."""
    return (model_states(session, "fe") / REFERENCE_STATES) ** 2


def design_cost(session: Session, design: str, flaps: int | None = None) -> float:
    """Estimated CPU cost (s) of one design of kind `design` at one speed.

    `flaps` is the flapped-element count of a bridge design (default 11).
    """
    if design == "section":
        return DESIGN_COST["section"]
    scale = (model_states(session, "fe") / REFERENCE_STATES) ** DESIGN_EXPONENT[design]
    per_flap = 1 + FLAP_COST * ((REFERENCE_FLAPS if flaps is None else flaps) - REFERENCE_FLAPS)
    return max(DESIGN_COST["section"], DESIGN_COST[design] * scale * per_flap)


def open_loop_cost(session: Session, model: str, speeds: int) -> float:
    """Estimated CPU cost (s) of the open-loop stability sweep over `speeds` speeds."""
    kind = "section" if model == "section" else "modal"
    return sweep_cost(kind, model_states(session, model), speeds)


__all__ = ["DESIGN_COST", "design_cost", "model_states", "open_loop_cost", "size_scale"]
