"""Design review: provenance records of stored results, their status, and the
parameter diff between sessions (`records`).
"""

from core.review.records import (
    diff_sessions,
    missing_results,
    parameter_rows,
    result_record,
    result_status,
)

__all__ = [
    "diff_sessions",
    "missing_results",
    "parameter_rows",
    "result_record",
    "result_status",
]
