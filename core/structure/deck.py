"""The deck line an analysis loads: the built-in model's, or a modal file's.

Every analysis that puts loads on the deck needs the same few facts about it:
where its nodes and spans are (the flapped elements, the buffeting's points,
the simulation's sensors), its half chord ``b`` and its mass and inertia per
length.  `deck_line` gives them for either structural model of a session
(``bridge.model``):

* ``"fe"``: the built-in finite-element model's mesh (`build_mesh`) and the
  girder's values (mass: girder plus both cables);
* ``"modal"``: the file of ``bridge.modal_file`` (``docs/modal-format.md``),
  read once per content (`session_modal_model`); the mass and inertia per
  length are the file's, else the session's ``section.mass`` and
  ``section.inertia``: one of them must give each, explicitly.

`deck_structure` is a modal file's deck as a `StructuralModel` with the
built-in model's DOF numbering (``v, v', theta`` free at every node, the
lateral ones absent) and the deck's consistent mass, so that everything
written for the built-in model's modal basis (the load Gram matrices, the
flap loads, the nodal-load map of the buffeting, the deck's sensors and its
initial twist) reads a file's modes the same way.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from core.errors import InputError, Problem
from core.session import Session, resolve_relative
from core.structure.assembly import (
    DOFS_PER_NODE,
    RV,
    Mesh,
    StructuralModel,
    T,
    V,
    build_mesh,
    hermite_mass,
    linear_mass,
)
from core.structure.modal_file import ModalModel, modal_model, read_modal_file


@dataclass(frozen=True, eq=False)
class DeckLine:
    """The deck of a session's structural model (module docstring).

    Attributes
    ----------
    kind : str
        ``"fe"`` or ``"modal"`` (``bridge.model``).
    mesh : Mesh
        Nodes and spans along the deck (m).
    half_chord : float
        ``b`` (m).
    mass, inertia : float
        Mass (kg/m) and mass moment of inertia (kg m^2/m) per length.
    modal : ModalModel or None
        The modal file's model (``kind == "modal"``).
    digest : str
        Content hash of the modal file (and its shapes CSV); ``""`` for ``"fe"``.
    """

    kind: str
    mesh: Mesh
    half_chord: float
    mass: float
    inertia: float
    modal: ModalModel | None = None
    digest: str = ""


def deck_line(session: Session) -> DeckLine:
    """The deck of `session`'s structural model (module docstring).

    Raises
    ------
    InputError
        The modal file cannot be read or is malformed (each problem named as
        ``bridge.modal_file: modes[2].torsion: ...``), or neither the file nor
        the session gives the mass or the inertia per length.
    """
    bridge = session.bridge
    if bridge.model != "modal":
        return DeckLine(
            kind="fe",
            mesh=build_mesh(bridge),
            half_chord=float(bridge.girder.half_chord),
            mass=float(bridge.girder.mass + 2 * bridge.cables.mass),
            inertia=float(bridge.girder.mass_inertia),
        )
    model, digest = _session_modal(session)
    section = session.section
    mass = model.mass_per_length
    inertia = model.inertia_per_length
    if mass is None and section is not None:
        mass = section.mass
    if inertia is None and section is not None:
        inertia = section.inertia
    missing = [
        Problem(
            f"section.{key}",
            f"the modal file gives no {name} (kg{unit}/m): give it in the file "
            f"({name}) or as section.{key}",
        )
        for key, name, unit, value in (
            ("mass", "mass_per_length", "", mass),
            ("inertia", "inertia_per_length", " m^2", inertia),
        )
        if value is None
    ]
    if missing:
        raise InputError(missing)
    return DeckLine(
        kind="modal",
        mesh=modal_mesh(model),
        half_chord=float(model.half_chord),
        mass=float(mass),
        inertia=float(inertia),
        modal=model,
        digest=digest,
    )


def modal_file_path(session: Session) -> Path:
    """The modal file of a modal session, resolved against the session's folder."""
    return resolve_relative(session, session.bridge.modal_file)


def session_modal_model(session: Session) -> ModalModel:
    """The checked `ModalModel` of ``bridge.modal_file`` (read once per content).

    Raises
    ------
    InputError
        As `read_modal_file`, each problem's field prefixed ``bridge.modal_file:``.
    """
    return _session_modal(session)[0]


def _session_modal(session: Session) -> tuple[ModalModel, str]:
    if session.bridge.model != "modal":
        raise InputError(Problem("bridge.model", 'is not "modal": the session has no modal file'))
    path = modal_file_path(session)
    try:
        return _read(path)
    except InputError as exc:
        raise InputError(
            [
                Problem(
                    "bridge.modal_file"
                    if p.path == "modal_file"
                    else f"bridge.modal_file: {p.path}",
                    p.message,
                )
                for p in exc.problems
            ]
        ) from None


def _stamp(path: str | Path) -> tuple[int, ...] | None:
    """What changes when `path` is written or replaced, None when it cannot be read.

    The modification time and size, and the change time and inode: a copy
    that keeps the old time and size (``cp -p``, ``rsync -t``) still changes
    those two.
    """
    try:
        stat = Path(path).stat()
    except OSError:
        return None
    return stat.st_mtime_ns, stat.st_size, stat.st_ctime_ns, stat.st_ino


#: The last few files read: resolved path -> (stamps of its files, model, digest).
_CACHE: dict[str, tuple[tuple, ModalModel, str]] = {}
_CACHE_SIZE = 8


def _read(path: Path) -> tuple[ModalModel, str]:
    """The model and digest of a modal file, read again when any of its files changed."""
    key = str(path.resolve())
    cached = _CACHE.get(key)
    if cached is not None and cached[0] == tuple(_stamp(f) for f in cached[1].files):
        return cached[1], cached[2]
    if _stamp(path) is None:
        raise InputError(Problem("modal_file", f"{path}: file not found"))
    model = read_modal_file(path)
    stamps = tuple(_stamp(f) for f in model.files)
    entry = (stamps, model, file_digest(model.files))
    _CACHE.pop(key, None)
    while len(_CACHE) >= _CACHE_SIZE:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = entry
    return entry[1], entry[2]


def read_cached(path: str, digest: str) -> ModalModel:
    """The model of the resolved modal file `path` whose content hash is `digest`
    (for caches keyed by path and content, `core.aero.modal_basis`)."""
    model, found = _read(Path(path))
    if found != digest:
        raise InputError(Problem("modal_file", f"{path}: changed while it was read; run again"))
    return model


def file_digest(paths) -> str:
    """Short SHA-256 of the bytes of `paths` (a missing file counts as empty)."""
    h = hashlib.sha256()
    for path in paths:
        try:
            h.update(Path(path).read_bytes())
        except OSError:
            h.update(b"<missing>")
        h.update(b"\0")
    return h.hexdigest()[:16]


def modal_file_digest(session: Session) -> str:
    """Content hash of a modal session's file (and shapes CSV), for result fingerprints.

    ``"unreadable"`` when the file cannot be read or checked: a result then
    never looks current.
    """
    try:
        return _session_modal(session)[1]
    except InputError:
        return "unreadable"


def exported_model(session: Session) -> ModalModel:
    """The modal model ``flaptui modes --export`` writes for `session`.

    The built-in model's lowest ``analysis.aero_modes`` of each kind
    (`core.structure.modal_file.modal_model`); a modal bridge's file as the
    analyses read it: every mode, with the session's damping ratio where the
    file gives none and the deck's mass and inertia (`deck_line`) filled in,
    so that the file written stands alone.
    """
    if session.bridge.model != "modal":
        return modal_model(session)
    deck = deck_line(session)
    model = deck.modal
    zeta = session.bridge.damping_ratio
    modes = tuple(
        dataclasses.replace(m, damping_ratio=zeta) if m.damping_ratio is None else m
        for m in model.modes
    )
    return dataclasses.replace(
        model,
        modes=modes,
        mass_per_length=deck.mass,
        inertia_per_length=deck.inertia,
        warnings=(),
        files=(),
    )


def modal_mesh(model: ModalModel) -> Mesh:
    """The nodes and spans of a modal file as a `Mesh` (each element in the span of its middle)."""
    x = np.asarray(model.x, dtype=float)
    middle = 0.5 * (x[:-1] + x[1:])
    starts = np.array([a for a, _ in model.span_bounds])
    element_span = np.clip(np.searchsorted(starts, middle, side="right") - 1, 0, None)
    return Mesh(
        x=x,
        span_bounds=[(float(a), float(b)) for a, b in model.span_bounds],
        element_span=element_span.astype(int),
        main=int(model.main_span),
    )


def deck_structure(model: ModalModel, mass: float, inertia: float) -> StructuralModel:
    """A modal file's deck as a `StructuralModel` (module docstring).

    ``v``, ``v'`` and ``theta`` are free at every node (a support is where the
    file's shapes vanish); ``M`` is the consistent mass of the deck line,
    ``mass`` on the Hermitian heave and ``inertia`` on the linear twist.  The
    stiffness is not known (the file gives frequencies): ``K`` is empty.
    """
    mesh = modal_mesh(model)
    nodes = np.arange(mesh.n_nodes)
    free = np.sort(np.concatenate([DOFS_PER_NODE * nodes + d for d in (V, RV, T)]))
    row = {int(g): i for i, g in enumerate(free)}
    rows, cols, vals = [], [], []
    for e, length in enumerate(mesh.lengths):
        heave = [row[DOFS_PER_NODE * n + d] for n in (e, e + 1) for d in (V, RV)]
        twist = [row[DOFS_PER_NODE * n + T] for n in (e, e + 1)]
        for index, block in (
            (heave, mass * hermite_mass(length)),
            (twist, inertia * linear_mass(length)),
        ):
            rows.extend(np.repeat(index, len(index)))
            cols.extend(np.tile(index, len(index)))
            vals.extend(block.ravel())
    n = len(free)
    M = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
    return StructuralModel(
        bridge=None, mesh=mesh, cable=None, M=M, K=sp.csr_matrix((n, n)), free=free
    )


__all__ = [
    "DeckLine",
    "deck_line",
    "deck_structure",
    "exported_model",
    "file_digest",
    "modal_file_digest",
    "modal_file_path",
    "modal_mesh",
    "read_cached",
    "session_modal_model",
]
