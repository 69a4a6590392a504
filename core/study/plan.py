"""The plan of a study: its grid and settings checked, and every point's fingerprint.

`plan_study` is the first step of running (`core.study.runner.run_study`)
or reading (`core.study.store.load_study`) a study: nothing runs unless every
point is valid.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from core.study.grid import Point, check_grid, expand_grid, grid_error, normalize_varies
from core.study.provenance import point_fingerprint, study_fingerprint
from core.study.settings import normalize_settings, resolve_settings


@dataclass
class StudyPlan:
    """A checked study (`plan_study`).

    Attributes
    ----------
    points : list of Point
        Every grid point, all valid, in grid order.
    varied : list of str
        The varied keys, in the order of the variations.
    settings : dict
        The normalised study settings (`normalize_settings`).
    fingerprints : list of str
        `point_fingerprint` of each point, in grid order.
    fingerprint : str
        `study_fingerprint`.
    """

    points: list[Point]
    varied: list[str]
    settings: dict[str, Any]
    fingerprints: list[str]
    fingerprint: str


def plan_study(
    base_data: Mapping[str, Any],
    varies: Iterable[str | tuple[str, Sequence[Any]]],
    settings: Mapping[str, Any] | None = None,
) -> StudyPlan:
    """Grid, settings and fingerprints of a study; `InputError` listing every bad point."""
    pairs = normalize_varies(varies)
    varied = [k for k, _ in pairs]
    normalized = normalize_settings(settings, varied)
    points = expand_grid(base_data, pairs)
    problems = check_grid(points, normalized)
    if problems:
        raise grid_error(problems)
    fingerprints = []
    for p in points:
        assert p.session is not None
        fingerprints.append(point_fingerprint(p.session, resolve_settings(p.session, normalized)))
    return StudyPlan(
        points=points,
        varied=varied,
        settings=normalized,
        fingerprints=fingerprints,
        fingerprint=study_fingerprint(base_data, pairs, normalized),
    )
