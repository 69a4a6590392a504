"""flaptui's engine: structure, aerodynamics, stability and control (no terminal code).

The engine is a stack of stages; each imports only from the ones below it
(an import-linter *layers* contract in ``pyproject.toml`` enforces this):

=================  ==========================================================
stage              what it holds
=================  ==========================================================
`core.jobs`        one function per user action with a typed request; the CLI
                   and the app call these and nothing else (`run_job`, `JOBS`)
`core.review`      provenance records of stored results, their status, diffs
`core.study`       design-space studies: a grid of variants on Dask workers
`core.buffeting`   RMS and peak response to turbulence in the frequency
                   domain, open and closed loop
`core.simulation`  open- and closed-loop time response from an initial twist
                   or under a turbulent wind field, with the flap limits,
                   the exact delay and sensor noise
`core.control`     Glover-McFarlane synthesis, robustness index, controller
                   reduction, designs over wind speed, the flap-layout study,
                   delay and disk margins, flap and sensor failures
`core.plant`       control plants: the deck with flap inputs, proper form,
                   the servo and the Padé delay of the actuator
`core.stability`   eigenvalue tracking over wind speed, critical speeds, p-k
`core.aero`        Theodorsen's function, flap loads, flutter derivatives and
                   the aeroelastic state-space model
`core.structure`   the Abdel-Ghaffar finite-element bridge and its modes
`core.wind`        turbulence spectra, coherence, admittance, peak factor,
                   the turbulent wind field
`core.session`     the declared parameters, session files, validation
base               `core.errors`, `core.progress`, `core.jsonsafe`,
                   `core.version`, `core.atomic` (atomic file writes),
                   `core.result` (the results' repr and tables)
=================  ==========================================================

Units, signs and the feedback convention are in ``docs/conventions.md``.

The workflow of a notebook is importable from here (``docs/api.md`` is a
worked example, run as a doctest); the names are loaded on first use
(PEP 562), so ``import core`` loads neither numpy nor scipy::

    import core
    session, path = core.load_session("great-belt")       # or a path; overrides
    modes = core.run_modes(session)                        # ModesResult
    stability = core.run_stability(session, speeds=[70, 72, 74])  # StabilityResult
    plant = core.build_plant(session, 80.0)                # Plant at 80 m/s
    P = plant.to_statespace()                              # control.StateSpace, named
    K, gamma, gamma_min = core.ncfsyn(P, 1.1)              # u = K y (positive feedback)
    designed = core.design_controller(session, 80.0, design="fe")
    run = core.simulate(session, 80.0, duration=10.0)     # SimulationResult
    buffeting = core.run_buffeting(session, speeds=[60])  # BuffetingResult
    envelope = core.run_envelope(session, speeds=[70, 80])  # EnvelopeResult
    result = core.run_job("stability", session)            # any action, as the CLI

Every result has ``to_dict()`` (JSON-ready), a short ``repr``, and
``tables()`` / ``to_frame()`` (a pandas DataFrame when pandas is installed;
`core.result`).  A wrong argument raises `InputError` naming it.
"""

from __future__ import annotations

import importlib
from typing import Any

from core.version import __version__

#: Public name -> the package that defines it.
_EXPORTS = {
    # sessions and errors
    "load_session": "core.session",
    "validate": "core.session",
    "Session": "core.session",
    "InputError": "core.errors",
    "NumericalError": "core.errors",
    # the stages, in the order of the workflow
    "run_modes": "core.structure",
    "run_stability": "core.stability",
    "build_plant": "core.plant",
    "ncfsyn": "core.control",
    "robustness_index": "core.control",
    "design_controller": "core.control",
    "robust_sweep": "core.control",
    "simulate": "core.simulation",
    "run_buffeting": "core.buffeting",
    "run_envelope": "core.envelope",
    # every user action as the CLI and the app run it
    "run_job": "core.jobs",
    "JOBS": "core.jobs",
    # aerodynamic building blocks
    "circulation": "core.aero",
    "theodorsen": "core.aero",
    "section_loads": "core.aero",
}

__all__ = ["__version__", *sorted(_EXPORTS)]


def __getattr__(name: str) -> Any:
    package = _EXPORTS.get(name)
    if package is None:
        raise AttributeError(f"module 'core' has no attribute {name!r}")
    value = getattr(importlib.import_module(package), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
