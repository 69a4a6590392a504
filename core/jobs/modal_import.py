"""Creating a session around a modal file (``flaptui import-modes FILE --session NEW.json``).

`import_modes` checks a deck-line modal file (``docs/modal-format.md``) as the
analyses will read it and writes a new session whose bridge is that file
(``bridge.model = "modal"``), every other block at its default.  Nothing is
written unless everything checks: the file, the deck's mass and inertia (from
the file or the options), the modes the aerodynamics acts on, and a target
that is neither an existing file (without ``overwrite``) nor the modal file.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from core.errors import InputError, Problem
from core.session import (
    FORMAT_NAME,
    FORMAT_VERSION,
    same_file,
    save_session,
    set_origin,
    validate,
)


def import_modes(
    modal_file: str | os.PathLike[str],
    session_path: str | os.PathLike[str],
    *,
    name: str | None = None,
    mass: float | None = None,
    inertia: float | None = None,
    damping_ratio: float | None = None,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Check `modal_file` and write a session around it to `session_path`.

    Parameters
    ----------
    modal_file
        A ``flaptui-modal`` JSON file.
    session_path
        The session to create; its ``bridge.modal_file`` is the modal file's
        path relative to the session's folder.
    name
        The session's name (default: the modal file's name without suffixes).
    mass, inertia
        ``section.mass`` (kg/m) and ``section.inertia`` (kg m^2/m): required
        when the file gives no ``mass_per_length`` / ``inertia_per_length``.
    damping_ratio
        ``bridge.damping_ratio``, the ratio of the modes the file gives none
        (default the session's default).
    overwrite
        Replace an existing `session_path`.

    Returns
    -------
    dict
        ``session``, ``modal_file``, ``modes`` (label, kind, symmetry,
        frequency_hz, damping_ratio, used), ``deck`` (half chord, mass,
        inertia, nodes, spans, main span), ``warnings`` and ``notes``.

    Raises
    ------
    InputError
        The file's problems (each naming its field), a missing mass or
        inertia, or a refused target (keyed ``--session``).
    """
    from core.aero import modal_basis
    from core.structure import deck_line

    source = Path(modal_file)
    target = Path(session_path)
    if target.exists() and not overwrite:
        raise InputError(
            Problem("--session", f"{target} exists: give another file name, or --force")
        )
    if same_file(source, target):
        raise InputError(Problem("--session", f"{target} is the modal file: give another name"))
    folder = target.parent if str(target.parent) else Path(".")
    try:
        relative = os.path.relpath(source.resolve(), folder.resolve())
    except ValueError:  # another drive
        relative = str(source.resolve())
    bridge: dict[str, Any] = {"model": "modal", "modal_file": Path(relative).as_posix()}
    if damping_ratio is not None:
        bridge["damping_ratio"] = damping_ratio
    data: dict[str, Any] = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "name": name or source.name.split(".")[0],
        "bridge": bridge,
    }
    section = {k: v for k, v in (("mass", mass), ("inertia", inertia)) if v is not None}
    if section:
        data["section"] = section
    session = validate(data)
    set_origin(session, folder)
    deck = deck_line(session)  # reads and checks the file; mass and inertia given
    basis = modal_basis(session, session.analysis.aero_modes)
    model = deck.modal
    used = set(basis.labels)
    save_session(session, target, origin=folder)
    notes = list(basis.extra.get("notes", ()))
    notes.append(
        f"the analyses use {len(used)} deck modes (the lowest analysis.aero_modes = "
        f"{session.analysis.aero_modes} of each kind; lateral modes carry no deck load)"
    )
    return {
        "session": str(target),
        "modal_file": bridge["modal_file"],
        "source": model.source,
        "deck": {
            "half_chord": deck.half_chord,
            "mass_per_length": deck.mass,
            "inertia_per_length": deck.inertia,
            "nodes": int(deck.mesh.n_nodes),
            "span_bounds": [list(b) for b in deck.mesh.span_bounds],
            "main_span": int(deck.mesh.main),
        },
        "modes": [
            {
                "label": m.label,
                "kind": m.kind,
                "symmetry": m.symmetry,
                "frequency_hz": m.frequency_hz,
                "damping_ratio": (
                    m.damping_ratio
                    if m.damping_ratio is not None
                    else session.bridge.damping_ratio
                ),
                "used": m.label in used,
            }
            for m in sorted(model.modes, key=lambda m: m.frequency_hz)
        ],
        "warnings": list(model.warnings),
        "notes": notes,
    }


__all__ = ["import_modes"]
