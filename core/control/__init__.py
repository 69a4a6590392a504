"""Robust control of the flapped deck.

* `systems` -- the state-space input of every function here
  (`SystemLike`: a python-control system or raw ``(A, B, C, D)``).
* `coprime` -- Glover-McFarlane synthesis: the normalised coprime factor
  Riccati equations, `gamma_min`, the coprime factors and `ncfsyn`.
* `robustness` -- the closed loop and the robustness index (`closed_loop`,
  `hinf_norm`, `robustness_index`, `robustness_blocks`, `generalised_plant`).
* `reduction` -- balanced truncation of possibly unstable systems.
* `request` -- a design request resolved against the session
  (`design_request`, `resolve_speeds`).
* `design` -- the controller designed at one wind speed
  (`design_controller`, `DesignedController`).
* `open_loop` -- the open-loop critical speeds of a design's model.
* `costs` -- the measured costs that size the progress of the control jobs
  (`design_cost`, `open_loop_cost`, `model_states`, `size_scale`).
* `compensators` -- a user's low-order compensator and its index along the
  speed (`compensator_sweep`).
* `sweep` -- designs along the wind speed (`robust_sweep`, `RobustResult`).
* `responses` -- controller frequency responses and magnitude maps.
* `layout` -- the flap-layout study (`layout_study`, `limit_speed`).
* `loop_frequency` -- fast frequency responses through the eigendecomposition
  (`ModalResponse`), the loop's frequency grid and the peak of a gain.
* `margins` -- the delay margin and the multiloop disk margin of a loop
  (`loop_margins`).
* `faults` -- every single or double failure of a flap pair or a pitch sensor
  (`fault_cases`).
* `nominal` -- the robustness index of one loop by the failure analysis's fast
  method (`loop_index`).
* `observer` -- the central controller in observer form, whose gains can be
  interpolated along the speed (`observer_gains`, `separation_spectra`).
* `schedule` -- one controller for every wind speed: the central controllers in
  observer form, their gains interpolated, checked at frozen speeds
  (`design_schedule`, `ScheduledController`).
* `pool` -- independent designs in parallel processes (`DesignPool`).
* `limit_search` -- the speed up to which a design meets a target, by
  bracketing and bisection (`LimitSearch`, `search_limits`).
* `controller_file` -- controller files: the ``.npz``/``.mat`` export of a
  design and a controller designed elsewhere read back, matched to a plant
  by signal name (`given_controller`, `GivenController`).
* `assessment` -- the margins along the speed and the failures at one speed of
  a designed controller (`run_margins`, `run_faults`).

Every controller follows the positive feedback convention ``u = K y``
(``docs/conventions.md``, "Feedback convention").
"""

from core.control.assessment import FaultsResult, MarginsResult, run_faults, run_margins
from core.control.compensators import (
    Compensator,
    CompensatorResult,
    compensator_sweep,
    resolve_compensator,
)
from core.control.controller_file import (
    FEEDBACK_SIGNS,
    ControllerFile,
    GivenController,
    given_controller,
    read_controller_file,
)
from core.control.coprime import gamma_min, ncf_riccati, ncfsyn, normalized_left_coprime
from core.control.costs import design_cost, model_states, open_loop_cost, size_scale
from core.control.design import (
    EXPORT_KINDS,
    FEEDBACK,
    DesignedController,
    design_at,
    design_controller,
)
from core.control.faults import FaultCase, FaultResult, count_cases, fault_cases
from core.control.layout import LayoutResult, LayoutRow, layout_study, limit_speed
from core.control.limit_search import RESOLUTION, LimitSearch, Probe, search_limits
from core.control.loop_frequency import ModalResponse, loop_grid, peak_gain
from core.control.margins import DelayMargin, DiskMargin, LoopMargins, loop_margins
from core.control.nominal import loop_index
from core.control.open_loop import OpenLoopCritical, open_loop_critical
from core.control.pool import DesignPool, default_workers
from core.control.reduction import ReductionReport, balanced_truncation, hankel_singular_values
from core.control.request import DESIGNS, DesignRequest, design_request, resolve_speeds
from core.control.responses import (
    FrequencyResponse,
    MagnitudeMap,
    controller_frequency_response,
    default_pairs,
    magnitude_map,
)
from core.control.robustness import (
    RobustnessBlocks,
    closed_loop,
    generalised_plant,
    hinf_norm,
    robustness_blocks,
    robustness_index,
)
from core.control.schedule import ScheduledController, design_schedule
from core.control.sweep import RobustResult, robust_sweep
from core.control.systems import SystemLike, as_abcd, as_statespace

__all__ = [
    "DESIGNS",
    "EXPORT_KINDS",
    "FEEDBACK",
    "FEEDBACK_SIGNS",
    "RESOLUTION",
    "Compensator",
    "CompensatorResult",
    "ControllerFile",
    "DelayMargin",
    "DesignPool",
    "DesignRequest",
    "DesignedController",
    "DiskMargin",
    "FaultCase",
    "FaultResult",
    "FaultsResult",
    "FrequencyResponse",
    "GivenController",
    "LayoutResult",
    "LayoutRow",
    "LimitSearch",
    "LoopMargins",
    "MagnitudeMap",
    "MarginsResult",
    "ModalResponse",
    "OpenLoopCritical",
    "Probe",
    "ReductionReport",
    "RobustResult",
    "RobustnessBlocks",
    "ScheduledController",
    "SystemLike",
    "as_abcd",
    "as_statespace",
    "balanced_truncation",
    "closed_loop",
    "compensator_sweep",
    "controller_frequency_response",
    "count_cases",
    "default_pairs",
    "default_workers",
    "design_at",
    "design_controller",
    "design_cost",
    "design_request",
    "design_schedule",
    "fault_cases",
    "gamma_min",
    "generalised_plant",
    "given_controller",
    "hankel_singular_values",
    "hinf_norm",
    "layout_study",
    "limit_speed",
    "loop_grid",
    "loop_index",
    "loop_margins",
    "magnitude_map",
    "model_states",
    "ncf_riccati",
    "ncfsyn",
    "normalized_left_coprime",
    "open_loop_cost",
    "open_loop_critical",
    "peak_gain",
    "read_controller_file",
    "resolve_compensator",
    "resolve_speeds",
    "robust_sweep",
    "robustness_blocks",
    "robustness_index",
    "run_faults",
    "run_margins",
    "search_limits",
    "size_scale",
]
