"""How many finite elements a bridge's parameters give, and the model-size limit.

The one place the mesh is counted: `span_elements` divides each span evenly
into elements no longer than ``bridge.element_length``;
`core.structure.build_mesh` builds its nodes from these counts, and the
session's cross-checks use them to refuse, before anything runs, a model too
large (`model_size_problem`) or more flapped elements than the main span has
(`flap_count_problem`, also used by `core.plant.flapped_elements`).

The limit, `MAX_ELEMENTS`, comes from what the modal analysis costs.  The
cables' stretching couples every vertical (and every torsional) degree of
freedom, so the stiffness matrix is dense in those blocks: memory grows with
the square of the element count and time faster still.  Measured with
``flaptui modes sessions/great-belt.json --set bridge.element_length=...`` on
a 2-core machine (the counts are elements in all three spans):

==========  ========  ==============  ==========  ===========
length (m)  elements  wall time (s)   CPU (s)     peak memory
==========  ========  ==============  ==========  ===========
40          69        2-4             1.6         0.08 GB
2           1348      12                          0.35 GB
1.348       1999      14-27           8-9         0.85 GB
1           2694      46              32          0.96 GB
0.75        3594      58              34          2.7 GB
0.3         8982      95, then a MemoryError (issue 12's report)
==========  ========  ==============  ==========  ===========

Beyond about 2000 elements the modal analysis stops being interactive and
its memory heads for what a laptop or a CI machine has; the limit keeps it
at about 10 s of CPU and under 1 GB.  Every other analysis builds on
the same modes, and some cost far more on a fine mesh: the stability
analysis of six speeds with its full-order cross-check took 19 s at 40 m
(69 elements), 27 s at 20 m, 91 s at 10 m and 610 s at 5 m (539 elements).
So the limit is an upper bound, not a recommendation: 40 m elements (69 on
Great Belt) are the paper's and converge the modes the analyses use.  (The
machine was loaded by other work: wall times vary by a factor of 2.)
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from core.errors import Problem
from core.session.spec import format_number

#: Largest number of finite elements (all spans together) a session may give.
MAX_ELEMENTS = 2000

#: What the limit buys, as the messages state it (see the module docstring).
LIMIT_REASON = (
    f"the limit is {MAX_ELEMENTS} elements in all (the modal analysis takes about 10 s "
    "of CPU and 0.85 GB at that size, and its memory grows with the square of the count)"
)


def span_elements(spans: Sequence[float], element_length: float) -> tuple[int, ...]:
    """The number of elements in each span (at least 1), spans divided evenly.

    Parameters
    ----------
    spans
        Span lengths (m), as ``bridge.spans``.
    element_length
        Target element length (m), ``bridge.element_length``: no element is
        longer (to within 1e-9 of a span's count, so a span that is a whole
        number of element lengths is not split once more by rounding).
    """
    return tuple(max(1, math.ceil(length / element_length - 1e-9)) for length in spans)


def main_span_index(spans: Sequence[float]) -> int:
    """Index of the main span: the middle one (the only one of a single span)."""
    return len(spans) // 2


def main_span_elements(spans: Sequence[float], element_length: float) -> int:
    """The number of elements of the main span."""
    return span_elements(spans, element_length)[main_span_index(spans)]


def shortest_allowed_length(spans: Sequence[float], limit: int = MAX_ELEMENTS) -> float:
    """The smallest element length (m) that gives at most `limit` elements in all.

    The count only changes where an element length divides a span a whole
    number of times, so the answer is one of ``span / k``; the smallest of
    those within the limit is found by bisection (the count falls as the
    length grows).
    """
    candidates = sorted({length / k for length in spans for k in range(1, limit + 1)})
    low, high = 0, len(candidates) - 1  # the longest candidate always fits
    while low < high:
        middle = (low + high) // 2
        if sum(span_elements(spans, candidates[middle])) <= limit:
            high = middle
        else:
            low = middle + 1
    return candidates[low]


def _rounded_up(value: float) -> float:
    """`value` rounded up to 4 significant digits (a bound that still holds when shown)."""
    scale = 10.0 ** (math.floor(math.log10(value)) - 3)
    return math.ceil(value / scale - 1e-9) * scale


def model_size_problem(spans: Sequence[float], element_length: float) -> Problem | None:
    """A `Problem` on ``bridge.element_length`` when the model exceeds `MAX_ELEMENTS`."""
    counts = span_elements(spans, element_length)
    total = sum(counts)
    if total <= MAX_ELEMENTS:
        return None
    shortest = _rounded_up(shortest_allowed_length(spans))
    split = f" ({' + '.join(str(n) for n in counts)} in the spans)" if len(counts) > 1 else ""
    return Problem(
        "bridge.element_length",
        f"must be >= {format_number(shortest)} m for these spans, got "
        f"{format_number(element_length)}: it gives {total} elements{split}, and "
        f"{LIMIT_REASON}",
    )


def flap_count_problem(
    key: str, count: int, spans: Sequence[float], element_length: float
) -> Problem | None:
    """A `Problem` on `key` when `count` flapped elements do not fit in the main span.

    The flapped elements are main-span elements (`core.plant.flapped_elements`),
    so there can be no more of them than the main span has.  The message
    states the limit and where it comes from, so it needs no allowed range
    after it.
    """
    n_main = main_span_elements(spans, element_length)
    if count <= n_main:
        return None
    main = spans[main_span_index(spans)]
    return Problem(
        key,
        f"must be <= {n_main}, the elements of the main span ({format_number(main)} m "
        f"in elements of at most {format_number(element_length)} m, bridge.element_length), "
        f"got {format_number(count)}",
    )


__all__ = [
    "LIMIT_REASON",
    "MAX_ELEMENTS",
    "flap_count_problem",
    "main_span_elements",
    "main_span_index",
    "model_size_problem",
    "shortest_allowed_length",
    "span_elements",
]
