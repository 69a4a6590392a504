"""Numbers for JSON results: a finite float, or ``None`` for a missing or infinite one.

Results never carry NaN or infinity (``json.dumps(..., allow_nan=False)``
must accept them): "no stabilising controller" is ``None`` and said in words.
"""

from __future__ import annotations

import math
from typing import Any


def finite_or_none(value: Any) -> float | None:
    """``value`` as a float, or ``None`` when missing, not a number or not finite."""
    if value is None:
        return None
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None
