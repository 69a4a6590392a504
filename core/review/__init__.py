"""Design review: what a saved session's results are and how sessions compare.

Modules:

* `records` -- provenance of stored results (`result_record`,
  `method_choices`), whether each is current (`result_status`, over
  `RESULT_KINDS`) and what a report lacks (`missing_results`);
* `compare` -- every parameter against the reference session
  (`parameter_rows`, `reference_values`), the diff of two sessions
  (`diff_sessions`) and the flat headline numbers of the stored results
  (`result_summary`).
"""

from core.review.compare import diff_sessions, parameter_rows, reference_values, result_summary
from core.review.records import (
    RESULT_KINDS,
    method_choices,
    missing_results,
    result_record,
    result_status,
)

__all__ = [
    "RESULT_KINDS",
    "diff_sessions",
    "method_choices",
    "missing_results",
    "parameter_rows",
    "reference_values",
    "result_record",
    "result_status",
    "result_summary",
]
