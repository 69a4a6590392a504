"""Building the control plant: its second-order equations (`plant_equations`)
and the `Plant` at one wind speed (`build_plant`), for the bridge or the section.

The deck-and-flaps loads are thin-aerofoil theory's (`core.aero.flap_loads`);
the bridge is taken in its lowest ``analysis.aero_modes`` vertical and
torsional modes with the flapped elements of `core.plant.elements`, the
section is the 2-DOF section with one flap pair.  The equations and their
proper form are described in `core.plant.equations` and
``docs/method-plant.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from core.aero import (
    FlapGeometry,
    ThinAerofoil,
    aero_model,
    deck_flap_coefficients,
    flap_geometry,
    modal_basis,
    resolve_section,
    section_basis,
)
from core.errors import InputError, Problem
from core.plant.actuation import augment
from core.plant.elements import ElementMap, FlappedElement, flapped_elements
from core.plant.equations import PlantEquations, lag_filter, proper_form
from core.plant.statespace import Plant
from core.result import SESSION_HINT, check_type
from core.session import Flaps, Session, check_field, key_spec
from core.session.consistency import flap_width_problems
from core.structure import deck_line

#: The plant models: the bridge's modal model and the 2-DOF section.
MODELS = ("fe", "section")
_TRAIL, _LEAD = 2, 3  # flap columns of core.aero.flap_loads' q = [h, alpha, beta_t, beta_l]


def check_speed(speed: Any, name: str = "speed") -> float:
    """A wind speed of the control plant (m/s), or `InputError` naming ``name``.

    Checked with the `Spec` of ``control.plant_speed`` (a number ``> 0`` and
    ``<= 1000``), the session key of the plant's speed.
    """
    return check_field(name, key_spec("control.plant_speed"), speed)


def _check_request(session: Session, speed: float, model: str) -> float:
    problems = []
    value = 0.0
    try:
        value = check_speed(speed)
    except InputError as exc:
        problems.extend(exc.problems)
    if model not in MODELS:
        problems.append(Problem("model", f"must be 'fe' or 'section', got {model!r}"))
    if session.aero.theory != "thin-aerofoil":
        problems.append(
            Problem(
                "aero.theory",
                f"the control plant needs thin-aerofoil theory, got {session.aero.theory!r}: "
                "the flap loads come from thin-aerofoil theory only (no flutter "
                "derivatives of the flaps exist); set aero.theory=thin-aerofoil",
            )
        )
    if problems:
        raise InputError(problems)
    return value


def _flap_geometry(half_chord: float, flaps: Flaps) -> FlapGeometry:
    try:
        return flap_geometry(half_chord, flaps.lead_width, flaps.trail_width, flaps.integral)
    except InputError as exc:
        raise InputError(
            [Problem(f"flaps.{p.path}" if p.path else "flaps", p.message) for p in exc.problems]
        ) from None


def _flap_coefficients(geometry: FlapGeometry, rho: float, speed: float):
    return deck_flap_coefficients(rho=rho, speed=speed, **geometry.kwargs())


def _resolve_flaps(session: Session, flaps) -> Flaps:
    return flaps if isinstance(flaps, Flaps) else session.flaps


def plant_equations(
    session: Session,
    speed: float,
    *,
    model: str = "fe",
    flaps: Flaps | int | Sequence[int] | None = None,
) -> tuple[PlantEquations, dict[str, Any]]:
    """The plant's second-order equations and a description of what was built.

    Parameters as in :func:`build_plant`.  Returns ``(equations, meta)``;
    ``meta`` holds the labels, the basis, the flapped elements and the notes.
    """
    speed = _check_request(session, speed, model)
    spec = _resolve_flaps(session, flaps)
    rho = session.aero.rho
    if model == "section":
        props = resolve_section(session)
        basis = section_basis(props)
        deck_b = props.half_chord
        geometry = _flap_geometry(deck_b, spec)
        aero = aero_model(session, "thin-aerofoil", half_chord=geometry.half_chord)
        c = _flap_coefficients(geometry, rho, speed)
        # One scalar circulatory input: loads w * C{y}; the channel map is w.
        M = basis.M + c.M_nc[:, :2]
        C = basis.C + c.C_nc[:, :2]
        K = basis.K + c.K_nc[:, :2]
        eq = PlantEquations(
            M=M,
            C=C,
            K=K,
            Mb=c.M_nc[:, 2:].copy(),
            Cb=c.C_nc[:, 2:].copy(),
            Kb=c.K_nc[:, 2:].copy(),
            L=c.w[:, None].copy(),
            Y0=c.y0[None, :2].copy(),
            Y1=c.y1[None, :2].copy(),
            Yb0=c.y0[None, 2:].copy(),
            Yb1=c.y1[None, 2:].copy(),
            **lag_filter(aero.circulation, [(geometry.half_chord, 1)], speed),
            Cz=np.array([[0.0, 1.0]]),
            speed=speed,
            circulation=aero.circulation,
            groups=((geometry.half_chord, slice(0, 1)),),
        )
        meta = {
            "labels": ["h", "alpha"],
            "basis": basis,
            "geometry": geometry,
            "elements": (),
            "notes": [],
            "section": props,
            "circulation": aero.circulation,
        }
        return eq, meta

    chosen, mesh, notes = flapped_elements(session, flaps)
    basis = modal_basis(session, session.analysis.aero_modes)
    deck_b = deck_line(session).half_chord
    if session.bridge.model == "modal":  # the session's checks cannot see the file's chord
        wide = flap_width_problems([("the modal file's half_chord", deck_b)], session.flaps)
        if wide:
            raise InputError(wide)
    geometry = _flap_geometry(deck_b, spec)
    aero = aero_model(session, "thin-aerofoil")
    assert isinstance(aero, ThinAerofoil)
    blocks = aero.blocks(basis, speed)
    emap = ElementMap(basis)
    n, k = basis.size, len(chosen)
    p = 2 * k
    c = _flap_coefficients(geometry, rho, speed)
    M = np.asarray(basis.M + blocks["Ma"], dtype=float)
    C = np.asarray(basis.C + blocks["Ca"], dtype=float)
    K = np.asarray(basis.K + blocks["Ka"], dtype=float)
    Y0 = [np.asarray(blocks["W0"], dtype=float)]
    Y1 = [np.asarray(blocks["W1"], dtype=float)]
    groups = [(deck_b, n)]
    extended = not spec.integral
    if extended:
        # The flapped elements' aerofoil is the deck plus its flaps (half chord
        # b', deck centre at a != 0): replace the plain deck's loads there and
        # give them their own filter C(s b' / U).
        plain = deck_flap_coefficients(half_chord=deck_b, rho=rho, speed=speed)
        for e in chosen:
            M -= emap.square(e, plain.M_nc[:, :2]) - emap.square(e, c.M_nc[:, :2])
            C -= emap.square(e, plain.C_nc[:, :2]) - emap.square(e, c.C_nc[:, :2])
            K -= emap.square(e, plain.K_nc[:, :2]) - emap.square(e, c.K_nc[:, :2])
            Y0[0] = Y0[0] - emap.square(e, np.outer(plain.w, plain.y0[:2]))
            Y1[0] = Y1[0] - emap.square(e, np.outer(plain.w, plain.y1[:2]))
        Y0.append(sum(emap.square(e, np.outer(c.w, c.y0[:2])) for e in chosen))
        Y1.append(sum(emap.square(e, np.outer(c.w, c.y1[:2])) for e in chosen))
        groups.append((geometry.half_chord, n))
    Mb, Cb, Kb = (np.zeros((n, p)) for _ in range(3))
    Yb0 = [np.zeros((n, p)) for _ in groups]
    Yb1 = [np.zeros((n, p)) for _ in groups]
    Cz = np.zeros((k, n))
    g = len(groups) - 1  # the flaps' circulation runs in the last group's filter
    for i, e in enumerate(chosen):
        for col, j in ((_TRAIL, 2 * i), (_LEAD, 2 * i + 1)):
            Mb[:, j] = emap.column(e, c.M_nc[:, col])
            Cb[:, j] = emap.column(e, c.C_nc[:, col])
            Kb[:, j] = emap.column(e, c.K_nc[:, col])
            Yb0[g][:, j] = emap.column(e, c.w * c.y0[col])
            Yb1[g][:, j] = emap.column(e, c.w * c.y1[col])
        Cz[i] = emap.pitch(e)
    R = sum(r for _, r in groups)
    slices, start = [], 0
    for b, r in groups:
        slices.append((b, slice(start, start + r)))
        start += r
    eq = PlantEquations(
        M=M,
        C=C,
        K=K,
        Mb=Mb,
        Cb=Cb,
        Kb=Kb,
        L=np.hstack([np.eye(n)] * len(groups)) if R else np.zeros((n, 0)),
        Y0=np.vstack(Y0),
        Y1=np.vstack(Y1),
        Yb0=np.vstack(Yb0),
        Yb1=np.vstack(Yb1),
        **lag_filter(aero.circulation, groups, speed),
        Cz=Cz,
        speed=speed,
        circulation=aero.circulation,
        groups=tuple(slices),
    )
    x = mesh.x
    elements = tuple(FlappedElement(int(e), float(x[e]), float(x[e + 1])) for e in chosen)
    meta = {
        "labels": _unique([label.split()[0] for label in basis.labels]),
        "basis": basis,
        "geometry": geometry,
        "elements": elements,
        "notes": notes,
        "circulation": aero.circulation,
    }
    return eq, meta


def _unique(names: list[str]) -> list[str]:
    """Names made unique by a numeric suffix where they repeat."""
    seen: dict[str, int] = {}
    out = []
    for name in names:
        seen[name] = seen.get(name, 0) + 1
        out.append(name if seen[name] == 1 else f"{name}_{seen[name]}")
    return out


def build_plant(
    session: Session,
    speed: float,
    *,
    model: str = "fe",
    flaps: Flaps | int | Sequence[int] | None = None,
    delay: bool = True,
) -> Plant:
    """The open-loop control plant at wind speed ``speed`` (m/s).

    Parameters
    ----------
    session
        Validated session; ``aero.theory`` must be ``"thin-aerofoil"``
        (its ``aero.circulation`` is the rational ``C`` used).
    speed
        Wind speed (m/s), ``> 0`` (checked as ``control.plant_speed``; the
        error names ``speed``).
    model
        ``"fe"``: the bridge in its lowest ``analysis.aero_modes`` vertical and
        torsional modes with ``k`` flapped elements centred on mid-span;
        ``"section"``: the 2-DOF section (`resolve_section`) with one pair of
        flaps.
    flaps
        ``None``: the session's ``flaps`` block; a `core.session.Flaps` block;
        an ``int``: that many flapped elements (the session's widths); a
        sequence of mesh element indices: exactly those elements.
    delay
        Include ``actuator.delay_s`` as its Padé approximation on the outputs
        (default); ``False`` leaves it out, for an analysis that applies the
        exact delay itself (the time simulation, the margins).

    Returns
    -------
    Plant
        Inputs ``beta_t1, beta_l1, ..., beta_tk, beta_lk`` (rad; section:
        ``beta_t, beta_l``), or their servo commands ``..._cmd`` with a servo
        (``actuator.bandwidth_hz``); outputs ``alpha_1 .. alpha_k`` (section:
        ``alpha``), delayed by ``actuator.delay_s`` when it is set.  States:
        the deck's ``[q, dq, lag]``, then the servo's flap angles (and rates),
        then the delay's (`core.plant.actuation.augment`).

    Raises
    ------
    InputError
        ``speed`` not > 0, unknown ``model``, ``aero.theory`` not thin-aerofoil,
        more flaps than main-span elements (``flaps.count``), or flap widths
        that leave no deck (``flaps.trail_width`` / ``flaps.lead_width``).
    """
    check_type("session", session, Session, SESSION_HINT)
    eq, meta = plant_equations(session, speed, model=model, flaps=flaps)
    spec = _resolve_flaps(session, flaps)
    labels = meta["labels"]
    elements = meta["elements"]
    if model == "section":
        flap_names = ["beta_t", "beta_l"]
        output_names = ["alpha"]
    else:
        flap_names = [f"beta_{edge}{i + 1}" for i in range(len(elements)) for edge in "tl"]
        output_names = [f"alpha_{i + 1}" for i in range(len(elements))]
    order = eq.circulation.order
    channels = [f"{labels[j]}" for j in range(eq.n)] if model == "fe" else []
    lag_names = []
    for group, (_, chans) in enumerate(eq.groups):
        r = chans.stop - chans.start
        tag = "" if group == 0 else "x"  # second filter: extended-chord flapped elements
        for i in range(order):
            if model == "section":
                lag_names += [f"lag{i + 1}"]
            else:
                lag_names += [f"lag{i + 1}{tag}_{channels[j]}" for j in range(r)]
    notes = list(meta["notes"])
    notes.append(
        "states shifted by the input to remove beta' and beta'': q = eta - G beta, "
        "dq = eta' - G beta' - E1 beta, lag = z - E2 beta (docs/method-plant.md)"
    )
    actuator = session.actuator
    A, B, C, D = augment(proper_form(eq), actuator, delay=delay)
    state_names = [f"q_{s}" for s in labels] + [f"dq_{s}" for s in labels] + lag_names
    input_names = flap_names
    servo_states = delay_states = 0
    if actuator.bandwidth_hz is not None:
        state_names += flap_names
        servo_states = len(flap_names)
        if actuator.damping is not None:
            state_names += [f"d{name}" for name in flap_names]
            servo_states *= 2
        input_names = [f"{name}_cmd" for name in flap_names]
        kind = "first-order" if actuator.damping is None else f"damping {actuator.damping:g}"
        notes.append(
            f"servo per flap: {actuator.bandwidth_hz:g} Hz ({kind}); the inputs are the "
            "angle commands, the flap angles are states"
        )
    if delay and actuator.delay_s > 0:
        order = actuator.pade_order
        state_names += [f"pade{j + 1}_{out}" for out in output_names for j in range(order)]
        delay_states = order * len(output_names)
        notes.append(
            f"delay {actuator.delay_s:g} s on every pitch output: Padé approximation of "
            f"order {order}"
        )
    geometry = meta["geometry"]
    info = {
        "aero": "thin-aerofoil",
        "circulation": eq.circulation.name,
        "circulation_max_error": float(eq.circulation.max_error),
        "coordinates": list(labels),
        "structural_states": 2 * eq.n,
        "lag_states": eq.lag_states,
        "actuator_states": servo_states,
        "delay_states": delay_states,
        "half_chord": geometry.half_chord,
        "axis": geometry.axis,
        "trail_hinge": geometry.trail_hinge,
        "lead_hinge": geometry.lead_hinge,
        "integral": spec.integral,
        "actuator": {
            "servo": actuator.servo,
            "bandwidth_hz": actuator.bandwidth_hz,
            "damping": actuator.damping,
            "delay_s": actuator.delay_s,
            "delay_modelled": bool(delay and actuator.delay_s > 0),
            "pade_order": actuator.pade_order,
        },
    }
    return Plant(
        A=A,
        B=B,
        C=C,
        D=D,
        state_names=tuple(state_names),
        input_names=tuple(input_names),
        output_names=tuple(output_names),
        speed=eq.speed,
        model=model,
        flapped_elements=elements,
        info=info,
        notes=tuple(notes),
    )


__all__ = ["MODELS", "build_plant", "check_speed", "plant_equations"]
