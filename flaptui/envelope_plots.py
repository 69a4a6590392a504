"""Figures, table rows and words of the operating envelope (``envelope``,
`core.jobs.operation`: its ``to_dict()``): the criteria against speed with their
limits, the speed limit and what sets it, the gain over the open loop.

Shared by the CLI (`flaptui.cli_operation`), the app (`flaptui.operation_views`)
and the report, like `flaptui.operation_plots` (the schedule's and the storm's),
whose readers of results of any shape it uses: every value may be ``null`` (a
criterion that cannot be evaluated there), tables show "—" then, and a result of
another shape never makes a table, a text or a figure raise.
"""

from __future__ import annotations

import math
from typing import Any

from flaptui.assessment_plots import _general, _speed_list
from flaptui.operation_plots import (
    _at,
    _block,
    _design_words,
    _list,
    _numbers,
    _speed,
    _speeds_words,
)
from flaptui.plots import _limits, _number, _series, _speed_marks, _style, _title
from flaptui.text import printable

#: The mark of an envelope cell whose criterion fails there (or cannot be evaluated).
FAIL = "✗"

#: ``limited_by`` of an envelope whose every criterion holds at every speed assessed
#: (`core.envelope.criteria.RANGE`).
RANGE = "range"

#: The envelope's criteria in the order the engine defines them, with their short words.
CRITERIA = {
    "stable": "stable",
    "gamma": "gamma",
    "delay_margin": "delay margin",
    "flap_angle": "flap angle",
    "flap_rate": "flap rate",
    "single_failure": "single failure",
}

#: The criteria's shortest words (the figure's legend, which has a margin of its own,
#: and the verdict column).
_FIGURE_WORDS = {
    "stable": "stable",
    "gamma": "gamma",
    "delay_margin": "delay",
    "flap_angle": "flap",
    "flap_rate": "rate",
    "single_failure": "failure",
}

#: The normalised margins drawn beyond this are drawn at it (a criterion far inside
#: its limit, a delay margin of seconds, would flatten the ones near zero).
MARGIN_CLIP = 2.0

_RULES = {"at most": "≤", "at least": "≥"}


def _criteria(data: dict) -> list[tuple[str, dict]]:
    """The criteria of an envelope result, the engine's ones first in their order."""
    criteria = _block(data, "criteria")
    names = [n for n in CRITERIA if n in criteria] + [n for n in criteria if n not in CRITERIA]
    return [(name, criteria[name]) for name in names if isinstance(criteria[name], dict)]


def _label(name: str) -> str:
    return CRITERIA.get(name, printable(name).replace("_", " "))


def _short(name: str) -> str:
    return _FIGURE_WORDS.get(name, _label(name))


def criterion_words(name: str, criterion: dict, unit: bool = True) -> str:
    """``"gamma ≤ 4"``, ``"delay margin ≥ 0.12 s"``, ``"stable"``: a criterion and its limit."""
    limit = _number(criterion.get("limit"))
    rule = _RULES.get(criterion.get("rule"), "")
    units = printable(criterion.get("unit") or "") if unit else ""
    if limit is None or not rule:
        return _label(name)
    return f"{_label(name)} {rule} {limit:.3g}" + (f" {units}" if units else "")


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    return _general(value)


def envelope_title(data: dict) -> str:
    """``"operating envelope of the fe design, 11 flaps"``."""
    return "operating envelope" + _design_words(data)


def envelope_failures(data: dict) -> list[list[str]]:
    """For each speed of an envelope result: the names of the criteria that fail there."""
    failing: list[list[str]] = [[] for _ in _list(data, "speeds")]
    for name, criterion in _criteria(data):
        ok = _list(criterion, "ok")
        for i in range(len(failing)):
            if _at(ok, i) is not True:  # one that cannot be evaluated fails there
                failing[i].append(name)
    return failing


def _verdict_words(failing: list[str]) -> str:
    """``"ok"``, ``"✗ flap, failure"`` or ``"✗ 4 criteria"`` (the cells say which)."""
    if not failing:
        return "ok"
    if len(failing) > 2:
        return f"{FAIL} {len(failing)} criteria"
    return f"{FAIL} " + ", ".join(_short(n) for n in failing)


def envelope_table(data: dict) -> tuple[tuple[str, ...], ...]:
    """Header and one row per speed of an envelope result.

    After the speed, the verdict (``ok`` or the criteria that fail), then one
    column per criterion, headed with its limit (``gamma ≤ 4``): its value
    (``yes``/``no`` for a verdict), `FAIL` after it where it fails, "—" where
    it has no value and fails (it cannot be evaluated there: the reasons are in
    `envelope_reasons`), "any" where it has none and holds (an unbounded delay
    margin).
    """
    criteria = _criteria(data)
    header = ("speed (m/s)", "verdict", *(criterion_words(n, c) for n, c in criteria))
    rows = []
    for i, (speed, failing) in enumerate(
        zip(_list(data, "speeds"), envelope_failures(data), strict=True)
    ):
        cells = [_speed(speed), _verdict_words(failing)]
        for _, criterion in criteria:
            value, ok = _at(_list(criterion, "values"), i), _at(_list(criterion, "ok"), i)
            # a criterion met without a value: unbounded (a delay margin with no crossing)
            text = "any" if value is None and ok is True else _value(value)
            cells.append(text if ok is True else f"{text} {FAIL}")
        rows.append(tuple(cells))
    return (header, *rows)


def _gain_words(data: dict) -> str:
    """What the design gains in wind speed over the open loop, said as it is."""
    limit = _number(data.get("speed_limit"))
    open_limit = _number(data.get("open_loop_limit"))
    kind = printable(data.get("open_loop_kind") or "flutter or divergence")
    if open_limit is None:
        return f"the open loop's {kind} speed is not in this result: no gain over it can be stated"
    base = f"open loop: {kind} at {open_limit:.1f} m/s"
    if limit is None:
        return f"{base}; the design has no safe speed to compare with it"
    gain = limit - open_limit
    if gain <= 0 and data.get("limited_by") == RANGE:
        return (
            f"{base}; the speeds assessed end {-gain:.1f} m/s below it with every criterion "
            "met: assess higher speeds (envelope.speeds) to compare"
        )
    if gain > 0:
        return (
            f"{base}; the design gains {gain:.1f} m/s ({100 * gain / open_limit:+.0f} %) over it"
        )
    if gain == 0:
        return f"{base}; no gain: the envelope ends at the open loop's {kind} speed"
    return (
        f"{base}; NO GAIN: the envelope ends {-gain:.1f} m/s below the open loop's {kind} "
        "speed (the design is safe over less than the bridge alone would stand)"
    )


def envelope_words(data: dict) -> list[str]:
    """The envelope in lines: the speed limit and the criterion that sets it, the gain over
    the open loop, why (the engine's sentence), the criteria and their limits.

    The first two lines are the verdict (the app's summary), the others how
    it was reached.
    """
    speeds = _numbers(_list(data, "speeds"))
    limit = _number(data.get("speed_limit"))
    by = data.get("limited_by")
    why = printable(data.get("limited_by_text") or "")
    failing = envelope_failures(data)
    name = f", limited by {_label(by)}" if isinstance(by, str) and by != RANGE else ""
    if limit is None:
        head = f"not safe at any speed assessed ({_speeds_words(speeds)}){name}"
    elif by == RANGE or (speeds and limit >= max(speeds) and failing and not failing[-1]):
        head = (
            f"safe at every speed assessed, up to {limit:g} m/s: the limit may lie higher "
            "(envelope.speeds sets the speeds)"
        )
        why = ""  # the engine's sentence says the same
    else:
        head = f"safe up to {limit:g} m/s mean wind{name}"
    lines = [head, _gain_words(data)]
    if why:
        lines.append(f"why: {why}")
    method = search_words(data)
    if method:
        lines.append(method)
    criteria = _criteria(data)
    if criteria:
        lines.append(
            "criteria: "
            + "; ".join(criterion_words(n, c) for n, c in criteria)
            + f" ({FAIL}: fails, or cannot be evaluated, at that speed)"
        )
    return lines


def search_words(data: dict) -> str:
    """How the speeds were chosen by the search: ``""`` for a full grid (``--full-grid``)
    or a grid of one speed, where there was nothing to choose."""
    grid, speeds = _numbers(_list(data, "grid")), _numbers(_list(data, "speeds"))
    resolution = _number(data.get("resolution"))
    if data.get("method") != "bisection" or len(grid) < 2:
        return ""
    on_grid = [u for u in speeds if u in grid]
    between = len(speeds) - len(on_grid)
    words = f"searched: {len(on_grid)} of the {len(grid)} grid speeds assessed"
    if between:
        words += f", and {between} between them by bisection"
        if resolution is not None:
            words += f" to {resolution:g} m/s"
    return words + " (full_grid assesses every grid speed)"


def _failure_words(criterion: dict, value: Any) -> str:
    """Why a criterion without a stated reason fails: ``"2.4 against ≤ 2 deg"``."""
    if isinstance(value, bool):
        return "not met"
    if _number(value) is None:
        return "no value"
    limit = _number(criterion.get("limit"))
    rule = _RULES.get(criterion.get("rule"))
    if limit is None or rule is None:
        return f"{_value(value)}: not met"
    unit = printable(criterion.get("unit") or "")
    return f"{_value(value)} against {rule} {limit:.3g}" + (f" {unit}" if unit else "")


def _grouped_reasons(data: dict, failing: bool) -> list[tuple[str, str, list[Any]]]:
    """(criterion, reason, speeds) of the failing readings (or of the others that have a
    reason), a reason shared by several speeds once."""
    speeds = _list(data, "speeds")
    out = []
    for name, criterion in _criteria(data):
        ok, reasons, values = (_list(criterion, k) for k in ("ok", "reasons", "values"))
        grouped: dict[str, list[Any]] = {}
        for i, speed in enumerate(speeds):
            if (_at(ok, i) is not True) != failing:
                continue
            reason = _at(reasons, i)
            if reason is None and failing:
                reason = _failure_words(criterion, _at(values, i))
            if reason is not None:
                grouped.setdefault(printable(reason), []).append(speed)
        out += [(name, reason, at) for reason, at in grouped.items()]
    return out


def envelope_reasons(data: dict) -> list[str]:
    """Why each criterion fails where it does: one line per criterion and reason."""
    return [
        f"{_label(name)} fails at {_speed_list(at)} m/s: {reason}"
        for name, reason, at in _grouped_reasons(data, failing=True)
    ]


def envelope_remarks(data: dict) -> list[str]:
    """What the engine says of the criteria where they hold ("any delay", "no rate
    limit"): one line per criterion and remark."""
    return [
        f"{_label(name)} at {_speed_list(at)} m/s: {reason}"
        for name, reason, at in _grouped_reasons(data, failing=False)
    ]


#: Columns of the narrowest figure's canvas (the app's 80 columns, less its axes).
_NARROW_CANVAS = 68


def envelope(plt: Any, data: dict) -> None:
    """Every criterion's normalised margin against the mean wind speed (+ inside its limit).

    The zero line is each limit; the speed limit of the envelope and the open
    loop's flutter or divergence speed are vertical lines.  A criterion that
    cannot be evaluated at a speed (no margin, and failed there) is marked
    ``!`` on the zero line.  Margins beyond `MARGIN_CLIP` are drawn at it.

    Up to seven legend rows would cover the low speeds, where every margin is
    largest: the speed axis starts early enough to leave the legend a margin
    of its own (at the app's 80 columns), so the data keep the full height.
    """
    speeds = _list(data, "speeds")
    entries, clipped, missing, widest = 0, False, [], 0
    for name, criterion in _criteria(data):
        margins = _list(criterion, "margin")
        shown = []
        for value in margins:
            number = _number(value)
            if number is not None and abs(number) > MARGIN_CLIP:
                clipped = True
                number = math.copysign(MARGIN_CLIP, number)
            shown.append(number)
        words = _short(name)
        if _series(plt, speeds, shown, words):
            entries, widest = entries + 1, max(widest, len(words))
        ok = _list(criterion, "ok")
        missing += [
            s
            for i, s in enumerate(speeds)
            if _at(ok, i) is not True and _number(_at(margins, i)) is None
        ]
    style = _style()
    if missing:
        _series(plt, missing, [0.0] * len(missing), "no value", scatter=True, marker="!",
                fixed=True, color="red")  # fmt: skip
        widest = max(widest, len("no value"))
    marks = []
    limit = _number(data.get("speed_limit"))
    if limit is not None:
        marks.append((limit, f"envelope {limit:.1f}"))
    open_limit = _number(data.get("open_loop_limit"))
    if open_limit is not None:
        kind = printable(data.get("open_loop_kind") or "open loop")
        marks.append((open_limit, f"{kind} {open_limit:.1f}"))
    if not style.empty:
        plt.hline(0.0, "gray")
        xs = [*_numbers(speeds), *(m for m, _ in marks)]
        low, high = min(xs), max(xs)
        legend = (widest + 5) / _NARROW_CANVAS  # marker, side and spaces: 5 columns
        room = (high - low or 1.0) * legend / (1 - legend)
        _limits(plt, x=[low - room, high], y=(0.0,), pad_x=False)
        _speed_marks(plt, marks)
    clip = f" (clipped at ±{MARGIN_CLIP:g})" if clipped else ""
    _title(plt, f"Envelope: margin of each criterion, + inside{clip}")
    plt.xlabel("mean wind speed (m/s)")
    plt.ylabel("normalised margin")


__all__ = [
    "CRITERIA",
    "FAIL",
    "MARGIN_CLIP",
    "criterion_words",
    "envelope",
    "envelope_failures",
    "envelope_reasons",
    "envelope_remarks",
    "envelope_table",
    "envelope_title",
    "envelope_words",
]
