"""Design-space studies: a grid of session variants run as independent points on Dask.

A study varies session keys over lists or ranges of values
(``flaps.count=5,11,19``), takes the cartesian product of the variations, and
runs at every grid point the open-loop stability of the bridge (flutter and
divergence speeds) and the search for the highest wind speed up to which the
robustness index stays at or below a target (`core.control.LimitSearch`; the
flap-layout question, paper Fig. 16c).  Method, results file, cluster use and costs:
``docs/studies.md``.

Modules, lowest first:

- `settings`: the study settings, checked by their session keys and resolved
  against each point's session; `design_problems`.
- `grid`: variations (`parse_vary`), the grid (`expand_grid`) and its checks
  (`check_grid`, `grid_error`).
- `provenance`: point and study fingerprints, `engine_version`.
- one BLAS thread per point (`blas_threads`, from `core.threads`, through threadpoolctl).
- `point`: one grid point, `run_point` (what a Dask worker runs).
- `plan`: a checked study with its fingerprints (`plan_study`).
- `store`: the JSON-lines results file (`ResultsFile`, `read_records`),
  resume (`is_final`) and `load_study`.
- `cluster`: local clusters, scheduler addresses, live workers.
- `runner`: `run_study` on a local cluster (`local_cluster`), an existing
  scheduler or a plain loop.

Importing `core.study` pulls in neither Dask nor ``click``.
"""

from core.study.cluster import local_cluster, worker_info
from core.study.grid import (
    MAX_POINTS,
    MAX_VALUES,
    GridProblem,
    Point,
    check_grid,
    expand_grid,
    grid_error,
    normalize_varies,
    parse_vary,
    vary_spec,
)
from core.study.plan import StudyPlan, plan_study
from core.study.point import FAILURE_KINDS, RETRY_KINDS, run_point
from core.study.provenance import (
    STUDY_FORMAT,
    engine_version,
    point_fingerprint,
    study_fingerprint,
)
from core.study.runner import StudyProgress, run_study
from core.study.settings import SETTINGS, design_problems, normalize_settings, resolve_settings
from core.study.store import (
    ResultsFile,
    StudyResult,
    append_record,
    default_results_path,
    is_final,
    latest_records,
    load_study,
    read_records,
    record_line,
)
from core.threads import BLAS_ENV, blas_threads, current_blas_threads

__all__ = [
    "BLAS_ENV",
    "FAILURE_KINDS",
    "MAX_POINTS",
    "MAX_VALUES",
    "RETRY_KINDS",
    "SETTINGS",
    "STUDY_FORMAT",
    "GridProblem",
    "Point",
    "ResultsFile",
    "StudyPlan",
    "StudyProgress",
    "StudyResult",
    "append_record",
    "blas_threads",
    "check_grid",
    "current_blas_threads",
    "default_results_path",
    "design_problems",
    "engine_version",
    "expand_grid",
    "grid_error",
    "is_final",
    "latest_records",
    "load_study",
    "local_cluster",
    "normalize_settings",
    "normalize_varies",
    "parse_vary",
    "plan_study",
    "point_fingerprint",
    "read_records",
    "record_line",
    "resolve_settings",
    "run_point",
    "run_study",
    "study_fingerprint",
    "vary_spec",
    "worker_info",
]
