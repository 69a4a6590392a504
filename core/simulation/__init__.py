"""Time simulation: the open- and closed-loop response of the bridge to an initial twist.

- `response`: `simulate` and `simulate_designed` (settings, the exact march,
  the flap-angle warnings beyond `FLAP_LIMIT_DEG`);
- `deck`: the deck on the plant's modal coordinates (`ModalDeck`) and the
  initial twist projected on the modes (`initial_modal_twist`);
- `results`: `LoopHistory` and `SimulationResult`, with their JSON form.
"""

from core.simulation.deck import ModalDeck, initial_modal_twist
from core.simulation.response import FLAP_LIMIT_DEG, MAX_STEPS, simulate, simulate_designed
from core.simulation.results import LoopHistory, SimulationResult

__all__ = [
    "FLAP_LIMIT_DEG",
    "MAX_STEPS",
    "LoopHistory",
    "ModalDeck",
    "SimulationResult",
    "initial_modal_twist",
    "simulate",
    "simulate_designed",
]
