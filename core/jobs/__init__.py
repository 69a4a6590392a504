"""The job layer: one function per user action, shared by the CLI and the app (`actions`)."""

from core.jobs.actions import run_controller_map, run_layout, run_simulations

__all__ = [
    "run_controller_map",
    "run_layout",
    "run_simulations",
]
