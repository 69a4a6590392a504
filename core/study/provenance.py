"""Provenance of study records: point and study fingerprints, and the engine version.

A point's fingerprint is a hash of everything its record depends on (the
session parameters and the resolved settings), so a record is reused by any
study that asks for the same point (`docs/studies.md`, "Resume").  The engine
version says which code made a record.
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from core.errors import InputError
from core.session import Session, validate
from core.study.grid import FIXED_KEYS, base_params_data, canonical, normalize_varies
from core.study.settings import normalize_settings

#: Version of the record layout (part of every point fingerprint).
STUDY_FORMAT = 1


def point_fingerprint(session: Session, resolved: Mapping[str, Any]) -> str:
    """Short hash of everything a point's result depends on.

    The session parameters (`Session.params_dict`: no name, no results) and
    the resolved settings, with `STUDY_FORMAT`.  Two points with the same
    fingerprint give the same record, whatever study they belong to.
    """
    payload = {"format": STUDY_FORMAT, "params": session.params_dict(), "settings": resolved}
    return hashlib.sha256(canonical(payload).encode()).hexdigest()[:16]


def raw_fingerprint(data: Any, settings: Any) -> str:
    """Short hash of a point's raw data and settings (for a point that does not validate)."""
    try:
        text = canonical({"format": STUDY_FORMAT, "data": data, "settings": settings})
    except (TypeError, ValueError):
        text = repr((data, settings))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def study_fingerprint(
    base_data: Mapping[str, Any],
    varies: Iterable[str | tuple[str, Sequence[Any]]],
    settings: Mapping[str, Any] | None = None,
) -> str:
    """Short hash of a study: base parameters, the variations and the settings."""
    base = base_params_data(base_data)
    try:
        params: Any = validate(base).params_dict()
    except InputError:  # a base made valid only by its variations
        params = {k: v for k, v in base.items() if k not in FIXED_KEYS}
    pairs = normalize_varies(varies)
    normalized = normalize_settings(settings, [k for k, _ in pairs])
    payload = {
        "format": STUDY_FORMAT,
        "base": params,
        "varies": [[k, v] for k, v in pairs],
        "settings": normalized,
    }
    return hashlib.sha256(canonical(payload).encode()).hexdigest()[:16]


@functools.lru_cache(maxsize=1)
def engine_version() -> str:
    """``<flaptui version>+<hash of the engine sources>``: equal wherever the same code runs.

    The hash covers every ``.py`` file under ``core/``, recursively (path and
    contents), so any change to the engine gives another version.
    """
    try:
        from importlib.metadata import PackageNotFoundError, version

        try:
            release = version("flaptui")
        except PackageNotFoundError:
            release = "source"
    except ImportError:  # pragma: no cover
        release = "source"
    digest = hashlib.sha256()
    engine = Path(__file__).resolve().parents[1]  # core/
    for path in sorted(engine.rglob("*.py")):
        digest.update(path.relative_to(engine).as_posix().encode())
        digest.update(path.read_bytes())
    return f"{release}+{digest.hexdigest()[:12]}"
