"""Design-space studies: a grid of session variants run as independent points on Dask (`study`)."""

from core.study.study import (
    default_results_path,
    expand_grid,
    load_study,
    local_cluster,
    normalize_settings,
    plan_study,
    run_point,
    run_study,
)

__all__ = [
    "default_results_path",
    "expand_grid",
    "load_study",
    "local_cluster",
    "normalize_settings",
    "plan_study",
    "run_point",
    "run_study",
]
