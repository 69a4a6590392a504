"""A deck-line modal model in a file: the format, its check, and the built-in model's export.

A bridge's modes computed by another finite-element program (SOFiSTiK, ANSYS,
OpenSees, ...) reach flaptui as a *modal model* of the deck line: the node
positions along the deck, the spans, and for each mode its frequency, damping,
modal mass and its shape at the nodes.  The format (``docs/modal-format.md``)
is JSON, version `MODAL_VERSION`; the shapes may instead be in a CSV file next
to it (one row per node, so a spreadsheet export works).  Signs and units are
those of ``docs/conventions.md`` ("Coordinates and signs"): vertical ``v`` (m,
positive down), its slope ``dv/dx``, twist ``theta`` (rad, positive nose-up),
lateral ``l`` (m).

* `read_modal_file` reads and checks a file: every problem names its field
  (``modes[3].vertical``) and the allowed values, all of them at once
  (`core.errors.InputError`); modes that are not orthogonal with respect to the
  stated masses beyond `ORTHOGONALITY_TOL` give a warning with the largest
  off-diagonal term.
* `modal_model` is the built-in finite-element model's modes in this form
  (``flaptui modes SESSION --export FILE``), with the heave slopes of its
  Hermitian elements, so that a file written here and read back gives the same
  loads exactly (``docs/modal-format.md``, "How the shapes are integrated").
* `write_modal_file` writes one atomically; `modal_schema` is its JSON Schema
  (``flaptui schema --modal``).

A session reads a file with ``bridge.model = "modal"`` (`core.structure.deck`).
"""

from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from core.atomic import write_atomic
from core.errors import InputError, Problem
from core.result import Result
from core.structure.assembly import RV, L, T, V, assemble, hermite_mass, linear_mass
from core.structure.modes import natural_modes, rayleigh_damping

MODAL_FORMAT = "flaptui-modal"
MODAL_VERSION = 1

#: The shape components of a mode: key, unit, whether a file must give it.
COMPONENTS = (
    ("vertical", "m", True),
    ("slope", "m/m", False),
    ("torsion", "rad", True),
    ("lateral", "m", False),
)

#: Largest off-diagonal generalised mass, relative to the diagonal's geometric mean,
#: before a warning says the modes are not orthogonal with respect to the stated masses.
ORTHOGONALITY_TOL = 0.05

#: Relative difference of two frequencies (and of two unit shapes) that makes a
#: mode a duplicate of another.
DUPLICATE_TOL = 1e-9

_KINDS = ("vertical", "torsional", "lateral", "coupled")
_SYMMETRY = ("symmetric", "antisymmetric")


@dataclass(frozen=True)
class ModalMode(Result):
    """One mode of a deck-line modal model (shapes at the nodes, shape (n_nodes,))."""

    label: str
    kind: str
    frequency_hz: float
    vertical: NDArray[np.float64]
    torsion: NDArray[np.float64]
    slope: NDArray[np.float64] | None = None
    lateral: NDArray[np.float64] | None = None
    symmetry: str | None = None
    damping_ratio: float | None = None
    modal_mass: float | None = None


@dataclass(frozen=True)
class ModalModel(Result):
    """A deck-line modal model (see the module docstring and ``docs/modal-format.md``).

    Attributes
    ----------
    x : ndarray, shape (n_nodes,)
        Node positions along the deck (m), strictly increasing.
    span_bounds : list of (float, float)
        Start and end of each span (m), contiguous, from ``x[0]`` to ``x[-1]``.
    main_span : int
        Index of the main span in `span_bounds`.
    half_chord : float
        The deck's half chord ``b`` (m).
    modes : tuple of ModalMode
    normalisation : str
        ``"mass"`` (every modal mass is 1) or ``"given"`` (each mode states it).
    mass_per_length, inertia_per_length : float or None
        The deck's mass (kg/m) and mass moment of inertia (kg m^2/m), when given.
    source : str
    warnings : tuple of str
    """

    x: NDArray[np.float64]
    span_bounds: list[tuple[float, float]]
    main_span: int
    half_chord: float
    modes: tuple[ModalMode, ...]
    normalisation: str = "mass"
    mass_per_length: float | None = None
    inertia_per_length: float | None = None
    source: str = ""
    warnings: tuple[str, ...] = field(default_factory=tuple)
    #: The files it was read from (the JSON, and the CSV of ``shapes_file``), if any.
    files: tuple[str, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict[str, Any]:
        """The file's JSON form (shapes inline)."""

        def listed(values):
            return None if values is None else [float(v) for v in values]

        return {
            "format": MODAL_FORMAT,
            "version": MODAL_VERSION,
            "source": self.source,
            "half_chord": self.half_chord,
            "mass_per_length": self.mass_per_length,
            "inertia_per_length": self.inertia_per_length,
            "x": listed(self.x),
            "span_bounds": [[float(a), float(b)] for a, b in self.span_bounds],
            "main_span": self.main_span,
            "normalisation": self.normalisation,
            "modes": [
                {
                    "label": m.label,
                    "kind": m.kind,
                    "symmetry": m.symmetry,
                    "frequency_hz": m.frequency_hz,
                    "damping_ratio": m.damping_ratio,
                    "modal_mass": m.modal_mass,
                    **{key: listed(getattr(m, key)) for key, _, _ in COMPONENTS},
                }
                for m in self.modes
            ],
        }


# --------------------------------------------------------------------------
# The built-in model's modes
# --------------------------------------------------------------------------


def modal_model(session, modes_per_kind: int | None = None) -> ModalModel:
    """The built-in finite-element model's lowest modes of each kind as a `ModalModel`.

    Mass-normalised with the full mass matrix (girder, cables, hangers); the
    nodal values are the free DOFs' (zero where supported), ``slope`` the
    Hermitian heave slope ``dv/dx``; damping is the session's Rayleigh damping
    at each mode's frequency; the mass per length is the girder's and the two
    cables' (the section's), the inertia the girder's.
    """
    bridge = session.bridge
    count = session.analysis.aero_modes if modes_per_kind is None else modes_per_kind
    model = assemble(bridge)
    modes = natural_modes(model, count)
    damping = rayleigh_damping(modes, bridge.damping_ratio)
    zeta = damping.ratio_at(modes.omega)
    mesh = model.mesh
    full = np.zeros((6 * mesh.n_nodes, modes.shapes.shape[1]))
    full[model.free] = modes.shapes
    nodal = full.reshape(mesh.n_nodes, 6, -1)
    out = []
    for i, label in enumerate(modes.labels):
        out.append(
            ModalMode(
                label=label,
                kind=modes.kinds[i],
                symmetry=modes.symmetry[i],
                frequency_hz=float(modes.frequency_hz[i]),
                damping_ratio=float(zeta[i]),
                modal_mass=1.0,
                vertical=nodal[:, V, i].copy(),
                slope=nodal[:, RV, i].copy(),
                torsion=nodal[:, T, i].copy(),
                lateral=nodal[:, L, i].copy(),
            )
        )
    girder = bridge.girder
    return ModalModel(
        x=np.asarray(mesh.x, dtype=float),
        span_bounds=[(float(a), float(b)) for a, b in mesh.span_bounds],
        main_span=int(mesh.main),
        half_chord=float(girder.half_chord),
        modes=tuple(out),
        normalisation="mass",
        mass_per_length=float(girder.mass + 2 * bridge.cables.mass),
        inertia_per_length=float(girder.mass_inertia),
        source=f"flaptui built-in finite-element model of {session.name!r}",
    )


def write_modal_file(model: ModalModel, path: str | os.PathLike[str]) -> Path:
    """Write `model` as JSON to `path` atomically (a failed write leaves the old file)."""
    return write_atomic(path, json.dumps(model.to_dict(), indent=1, allow_nan=False) + "\n")


# --------------------------------------------------------------------------
# Reading and checking a file
# --------------------------------------------------------------------------


class _Problems:
    """Problems found while reading, each naming its field."""

    def __init__(self) -> None:
        self.items: list[Problem] = []

    def add(self, key: str, message: str) -> None:
        self.items.append(Problem(key, message))

    def number(self, key: str, value: Any, *, gt=None, ge=None, lt=None, nullable=False):
        """``value`` as a float within the bounds, or ``None`` with the problem noted."""
        if value is None and nullable:
            return None
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.add(key, f"must be a number, got {value!r}")
            return None
        value = float(value)
        if not math.isfinite(value):
            self.add(key, f"must be a finite number, got {value!r}")
            return None
        for ok, text in (
            (gt is None or value > gt, f"> {gt}"),
            (ge is None or value >= ge, f">= {ge}"),
            (lt is None or value < lt, f"< {lt}"),
        ):
            if not ok:
                self.add(key, f"must be {text}, got {value:g}")
                return None
        return value

    def vector(self, key: str, value: Any, length: int | None) -> NDArray[np.float64] | None:
        if not isinstance(value, list | tuple) or not value:
            self.add(key, f"must be a list of numbers, got {type(value).__name__}")
            return None
        if any(isinstance(v, bool) or not isinstance(v, int | float) for v in value):
            self.add(key, "must hold numbers only")
            return None
        array = np.asarray(value, dtype=float)
        bad = np.flatnonzero(~np.isfinite(array))
        if bad.size:
            self.add(key, f"must be finite numbers: entry {int(bad[0])} is {array[bad[0]]!r}")
            return None
        if length is not None and array.size != length:
            self.add(key, f"must have one value per node ({length}), got {array.size}")
            return None
        return array


def _shapes_from_csv(path: Path, problems: _Problems) -> dict[str, dict[str, list[float]]]:
    """``{label: {component: values}}`` from a CSV with columns ``x, LABEL:component, ...``."""
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            rows = list(csv.reader(handle))
    except (OSError, UnicodeDecodeError) as exc:
        problems.add("shapes_file", f"cannot be read: {exc}")
        return {}
    if len(rows) < 2:
        problems.add("shapes_file", "needs a header row and one row per node")
        return {}
    header, body = rows[0], rows[1:]
    out: dict[str, dict[str, list[float]]] = {}
    for j, name in enumerate(header[1:], start=1):
        label, _, component = name.strip().rpartition(":")
        if not label or component not in {c for c, _, _ in COMPONENTS}:
            names = ", ".join(c for c, _, _ in COMPONENTS)
            problems.add("shapes_file", f"column {name!r} must be LABEL:component ({names})")
            continue
        try:
            values = [float(row[j]) for row in body]
        except (IndexError, ValueError):
            problems.add("shapes_file", f"column {name!r} must hold a number on every row")
            continue
        out.setdefault(label, {})[component] = values
    return out


def read_modal_file(path: str | os.PathLike[str]) -> ModalModel:
    """Read and check a modal file (JSON; shapes inline or in ``shapes_file``, a CSV).

    Raises
    ------
    InputError
        Every problem found, each naming its field (``x``, ``modes[2].torsion``,
        ...) and what it must hold.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(Problem("modal_file", f"cannot be read: {exc}")) from None
    except (ValueError, RecursionError) as exc:
        raise InputError(Problem("modal_file", f"is not valid JSON: {exc}")) from None
    model = parse_modal(data, folder=path.parent)
    return ModalModel(**{**model.__dict__, "files": (str(path), *model.files)})


def parse_modal(data: Any, folder: str | os.PathLike[str] | None = None) -> ModalModel:
    """`read_modal_file` on data already parsed; ``folder`` resolves ``shapes_file``."""
    p = _Problems()
    if not isinstance(data, dict):
        raise InputError(Problem("modal_file", "must be a JSON object"))
    if data.get("format") != MODAL_FORMAT:
        p.add("format", f'must be "{MODAL_FORMAT}", got {data.get("format")!r}')
    version = data.get("version")
    if not (_integer(version) and 1 <= version <= MODAL_VERSION):
        p.add("version", f"must be an integer from 1 to {MODAL_VERSION}, got {version!r}")
    x = p.vector("x", data.get("x"), None)
    if x is not None and (x.size < 2 or np.any(np.diff(x) <= 0)):
        where = int(np.flatnonzero(np.diff(x) <= 0)[0]) + 1 if x.size >= 2 else 0
        p.add("x", f"must be at least two strictly increasing positions (m); entry {where} is not")
        x = None
    half_chord = p.number("half_chord", data.get("half_chord"), gt=0)
    mass = p.number("mass_per_length", data.get("mass_per_length"), gt=0, nullable=True)
    inertia = p.number("inertia_per_length", data.get("inertia_per_length"), gt=0, nullable=True)
    spans = _spans(data, x, p)
    main = data.get("main_span")
    if spans and not (_integer(main) and 0 <= main < len(spans)):
        p.add("main_span", f"must be the index of a span (0 to {len(spans) - 1}), got {main!r}")
    normalisation = data.get("normalisation", "mass")
    if normalisation not in ("mass", "given"):
        p.add("normalisation", f'must be "mass" or "given", got {normalisation!r}')
    csv_shapes: dict[str, dict[str, list[float]]] = {}
    csv_path = None
    if data.get("shapes_file") is not None:
        name = data["shapes_file"]
        if not isinstance(name, str) or not name:
            p.add("shapes_file", "must be a file name (relative to the modal file)")
        else:
            csv_path = Path(folder or ".") / name
            csv_shapes = _shapes_from_csv(csv_path, p)
    modes = _modes(data.get("modes"), x, normalisation, csv_shapes, p)
    if p.items:
        raise InputError(p.items)
    model = ModalModel(
        x=x,
        span_bounds=spans,
        main_span=int(main),
        half_chord=float(half_chord),
        modes=tuple(modes),
        normalisation=normalisation,
        mass_per_length=mass,
        inertia_per_length=inertia,
        source=str(data.get("source") or ""),
    )
    warnings = orthogonality_warnings(model)
    files = () if csv_path is None else (str(csv_path),)
    return ModalModel(**{**model.__dict__, "warnings": tuple(warnings), "files": files})


def _integer(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _spans(data: dict, x, p: _Problems) -> list[tuple[float, float]]:
    raw = data.get("span_bounds")
    if not isinstance(raw, list) or not raw:
        p.add("span_bounds", "must be a list of [start, end] per span (m)")
        return []
    spans = []
    for i, item in enumerate(raw):
        if not (isinstance(item, list | tuple) and len(item) == 2):
            p.add(f"span_bounds[{i}]", "must be [start, end] (m)")
            return []
        a = p.number(f"span_bounds[{i}][0]", item[0])
        b = p.number(f"span_bounds[{i}][1]", item[1])
        if a is None or b is None:
            return []
        if b <= a or (spans and not _same(a, spans[-1][1])):
            p.add(f"span_bounds[{i}]", "must end after it starts, where the next one starts")
            return []
        spans.append((a, b))
    if x is not None and not (_same(spans[0][0], x[0]) and _same(spans[-1][1], x[-1])):
        p.add(
            "span_bounds", f"must run from the first node ({x[0]:g} m) to the last ({x[-1]:g} m)"
        )
    return spans


def _same(a: float, b: float) -> bool:
    """Two positions (m) that are the same point (to a micrometre a metre)."""
    return abs(a - b) <= 1e-6 * max(1.0, abs(a), abs(b))


def _modes(raw, x, normalisation: str, csv_shapes, p: _Problems) -> list[ModalMode]:
    if not isinstance(raw, list) or not raw:
        p.add("modes", "must be a non-empty list of modes")
        return []
    n = None if x is None else x.size
    modes: list[ModalMode] = []
    for i, item in enumerate(raw):
        key = f"modes[{i}]"
        if not isinstance(item, dict):
            p.add(key, "must be an object")
            continue
        label = item.get("label")
        if not isinstance(label, str) or not label.strip():
            p.add(f"{key}.label", "must be a non-empty text")
            continue
        kind = item.get("kind")
        if kind not in _KINDS:
            p.add(f"{key}.kind", f"must be one of {', '.join(_KINDS)}, got {kind!r}")
        symmetry = item.get("symmetry")
        if symmetry is not None and symmetry not in _SYMMETRY:
            p.add(f"{key}.symmetry", f"must be symmetric, antisymmetric or null, got {symmetry!r}")
        frequency = p.number(f"{key}.frequency_hz", item.get("frequency_hz"), gt=0)
        zeta = p.number(
            f"{key}.damping_ratio", item.get("damping_ratio"), ge=0, lt=1, nullable=True
        )
        mass = p.number(f"{key}.modal_mass", item.get("modal_mass"), gt=0, nullable=True)
        if normalisation == "given" and item.get("modal_mass") is None:
            p.add(f"{key}.modal_mass", 'must be given when normalisation is "given"')
        shapes = {}
        for component, unit, required in COMPONENTS:
            value = csv_shapes.get(label, {}).get(component, item.get(component))
            if value is None:
                if required:
                    p.add(f"{key}.{component}", f"is required (one value per node, {unit})")
                shapes[component] = None
                continue
            shapes[component] = p.vector(f"{key}.{component}", value, n)
        complete = shapes["vertical"] is not None and shapes["torsion"] is not None
        if frequency is None or kind not in _KINDS or not complete:
            continue
        modes.append(
            ModalMode(
                label=label,
                kind=kind,
                frequency_hz=frequency,
                symmetry=symmetry,
                damping_ratio=zeta,
                modal_mass=mass,
                **shapes,
            )
        )
    if modes and not any(np.any(m.torsion != 0) for m in modes):
        p.add(
            "modes", "no mode twists the deck (every torsion is zero): the aerodynamics needs it"
        )
    _duplicates(modes, p)
    return modes


def _unit(mode: ModalMode) -> NDArray[np.float64]:
    parts = [mode.vertical, mode.torsion] + ([mode.lateral] if mode.lateral is not None else [])
    v = np.concatenate(parts)
    size = np.linalg.norm(v)
    return v / size if size > 0 else v


def _duplicates(modes: list[ModalMode], p: _Problems) -> None:
    for j, b in enumerate(modes):
        for i, a in enumerate(modes[:j]):
            close = abs(a.frequency_hz - b.frequency_hz) <= DUPLICATE_TOL * a.frequency_hz
            ua, ub = _unit(a), _unit(b)
            if close and ua.size == ub.size and abs(abs(ua @ ub) - 1) <= DUPLICATE_TOL:
                p.add(f"modes[{j}]", f"duplicates modes[{i}] ({a.label!r}): same frequency, shape")


def deck_modes(model: ModalModel) -> list[ModalMode]:
    """The modes the deck's loads act on: every one but the ``"lateral"`` ones."""
    return [mode for mode in model.modes if mode.kind != "lateral"]


def generalised_mass(model: ModalModel) -> NDArray[np.float64] | None:
    """``Phi^T M Phi`` of the deck modes (`deck_modes`) with the stated mass and inertia
    per length, integrated element by element as the built-in model does (Hermitian
    heave with the slopes, else linear; linear twist); ``None`` without both masses.

    Lateral modes are left out: they move the cables sideways apart from the
    girder (the built-in model's ``u`` and ``l``), which a deck line does not hold.
    """
    m, inertia = model.mass_per_length, model.inertia_per_length
    modes = deck_modes(model)
    if m is None or inertia is None or not modes:
        return None
    hermite = all(md.slope is not None for md in modes)
    G = np.zeros((len(modes), len(modes)))
    for e, h in enumerate(np.diff(model.x)):
        ends = slice(e, e + 2)
        twist = np.array([md.torsion[ends] for md in modes])
        G += inertia * twist @ linear_mass(h) @ twist.T
        if hermite:
            heave = np.array(
                [
                    [md.vertical[e], md.slope[e], md.vertical[e + 1], md.slope[e + 1]]
                    for md in modes
                ]
            )
            G += m * heave @ hermite_mass(h) @ heave.T
        else:
            heave = np.array([md.vertical[ends] for md in modes])
            G += m * heave @ linear_mass(h) @ heave.T
    return G


def orthogonality_warnings(model: ModalModel) -> list[str]:
    """A warning when the modes are not orthogonal with respect to the stated deck masses
    beyond `ORTHOGONALITY_TOL` (the largest off-diagonal term, relative).

    Only a warning: the deck's masses are not the whole structure's (cables,
    hangers, towers), so the deck-line integral of a correct model is orthogonal
    only approximately.
    """
    G = generalised_mass(model)
    if G is None or G.shape[0] < 2:
        return []
    modes = deck_modes(model)
    d = np.sqrt(np.abs(np.diag(G)))
    scale = np.outer(d, d)
    relative = np.where(scale > 0, np.abs(G) / np.where(scale > 0, scale, 1), 0.0)
    np.fill_diagonal(relative, 0.0)
    i, j = np.unravel_index(int(np.argmax(relative)), relative.shape)
    worst = float(relative[i, j])
    if worst <= ORTHOGONALITY_TOL:
        return []
    a, b = modes[i].label, modes[j].label
    return [
        f"modes {a!r} and {b!r} are not orthogonal with respect to the stated deck masses: "
        f"off-diagonal generalised mass {worst:.3g} of the diagonal (tolerance "
        f"{ORTHOGONALITY_TOL:g})"
    ]


def modal_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a modal file."""
    number_list = {"type": "array", "items": {"type": "number"}, "minItems": 1}
    nullable_list = {"oneOf": [number_list, {"type": "null"}]}
    positive = {"type": ["number", "null"], "exclusiveMinimum": 0}
    pair = {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
    mode = {
        "type": "object",
        "required": ["label", "kind", "frequency_hz", "vertical", "torsion"],
        "properties": {
            "label": {"type": "string", "minLength": 1},
            "kind": {"enum": list(_KINDS)},
            "symmetry": {"enum": [*_SYMMETRY, None]},
            "frequency_hz": {"type": "number", "exclusiveMinimum": 0},
            "damping_ratio": {"type": ["number", "null"], "minimum": 0, "exclusiveMaximum": 1},
            "modal_mass": {"type": ["number", "null"], "exclusiveMinimum": 0},
            **{
                c: {**(number_list if needed else nullable_list), "description": f"{u} per node"}
                for c, u, needed in COMPONENTS
            },
        },
    }
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "flaptui deck-line modal model",
        "type": "object",
        "required": ["format", "version", "x", "span_bounds", "main_span", "half_chord", "modes"],
        "properties": {
            "format": {"const": MODAL_FORMAT},
            "version": {"type": "integer", "minimum": 1, "maximum": MODAL_VERSION},
            "source": {"type": "string"},
            "half_chord": {"type": "number", "exclusiveMinimum": 0, "description": "m"},
            "mass_per_length": {**positive, "description": "kg/m"},
            "inertia_per_length": {**positive, "description": "kg m^2/m"},
            "x": {**number_list, "minItems": 2, "description": "node positions (m), increasing"},
            "span_bounds": {"type": "array", "items": pair, "minItems": 1},
            "main_span": {"type": "integer", "minimum": 0},
            "normalisation": {"enum": ["mass", "given"]},
            "shapes_file": {"type": "string", "description": "CSV: x, LABEL:component, ..."},
            "modes": {"type": "array", "items": mode, "minItems": 1},
        },
    }


__all__ = [
    "COMPONENTS",
    "MODAL_FORMAT",
    "MODAL_VERSION",
    "ORTHOGONALITY_TOL",
    "ModalMode",
    "ModalModel",
    "deck_modes",
    "generalised_mass",
    "modal_model",
    "modal_schema",
    "orthogonality_warnings",
    "parse_modal",
    "read_modal_file",
    "write_modal_file",
]
