"""Design review: what a saved session's results are and how sessions compare.

Modules:

* `records` -- provenance of stored results (`result_record`,
  `method_choices`), whether each is current (`result_status`, over
  `RESULT_KINDS`) and what a report lacks (`missing_results`);
* `dependencies` -- the parameter keys each stored result depends on
  (`DEPENDENCIES`), their fingerprint (`result_fingerprint`) and whether a
  stored result is current (`result_is_current`);
* `compare` -- every parameter against the reference session
  (`parameter_rows`, `reference_values`), the diff of two sessions
  (`diff_sessions`) and the flat headline numbers of the stored results
  (`result_summary`).
"""

from core.review.compare import diff_sessions, parameter_rows, reference_values, result_summary
from core.review.dependencies import (
    DEPENDENCIES,
    dependency_keys,
    parameter_keys,
    result_fingerprint,
    result_is_current,
)
from core.review.records import (
    RESULT_KINDS,
    method_choices,
    missing_results,
    result_record,
    result_status,
)

__all__ = [
    "DEPENDENCIES",
    "RESULT_KINDS",
    "dependency_keys",
    "diff_sessions",
    "method_choices",
    "missing_results",
    "parameter_keys",
    "parameter_rows",
    "reference_values",
    "result_fingerprint",
    "result_is_current",
    "result_record",
    "result_status",
    "result_summary",
]
