"""The bridge blocks of a session: `Bridge` (spans, sag, mesh, damping) with its
`Girder`, `Cables` and `Supports`, and the optional explicit 2-DOF `Section`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

from core.errors import Problem
from core.session.model_size import MAX_ELEMENTS, main_span_index, model_size_problem
from core.session.spec import Params, block, format_number, param

#: Standard gravity (m/s^2), used for dead loads and hanger pendulum stiffness.
GRAVITY = 9.81


@dataclass(frozen=True, kw_only=True)
class Girder(Params):
    """The stiffening girder (deck), per unit length of bridge."""

    path: ClassVar[str] = "bridge.girder"

    E: float = param(kind="float", unit="Pa", doc="Young's modulus", gt=0, le=1e13)
    G: float = param(kind="float", unit="Pa", doc="shear modulus", gt=0, le=1e13)
    I_vertical: float = param(
        kind="float", unit="m^4", doc="second moment of area for vertical bending", gt=0, le=1e13
    )
    I_lateral: float = param(
        kind="float", unit="m^4", doc="second moment of area for lateral bending", gt=0, le=1e13
    )
    J: float = param(kind="float", unit="m^4", doc="St Venant torsion constant", gt=0, le=1e13)
    mass: float = param(
        kind="float", unit="kg/m", doc="girder mass per unit length, without cables", gt=0, le=1e7
    )
    mass_inertia: float = param(
        kind="float",
        unit="kg m^2/m",
        doc="mass moment of inertia per unit length about the shear centre, cables included",
        gt=0,
        le=1e10,
    )
    half_chord: float = param(
        kind="float", unit="m", doc="half the deck width, b = B/2", gt=0, le=1000
    )


@dataclass(frozen=True, kw_only=True)
class Cables(Params):
    """The two main cables (values per cable unless stated)."""

    path: ClassVar[str] = "bridge.cables"

    E: float = param(kind="float", unit="Pa", doc="Young's modulus of the cable", gt=0, le=1e13)
    area: float = param(
        kind="float", unit="m^2", doc="steel cross-section of one cable", gt=0, le=100
    )
    half_spacing: float = param(
        kind="float",
        unit="m",
        doc="half the transverse distance between the two cables",
        gt=0,
        le=1000,
    )
    diameter: float = param(
        kind="float",
        unit="m",
        doc="cable diameter (recorded for reports; no current model uses it)",
        gt=0,
        le=100,
    )
    mass: float = param(
        kind="float", unit="kg/m", doc="mass of one cable per unit length", gt=0, le=1e7
    )
    horizontal_tension: float | None = param(
        kind="float",
        unit="N",
        doc="dead-load horizontal tension of one cable",
        gt=0,
        le=1e13,
        nullable=True,
        null_means="from the dead load: H = w L^2 / (8 f) with w the weight per cable",
    )
    min_hanger: float = param(
        kind="float",
        unit="m",
        doc="shortest hanger (cable low point above the girder)",
        ge=0,
        le=1e4,
    )
    stretch: str = param(
        "shared",
        kind="choice",
        choices=("shared", "per-span"),
        doc=(
            "additional cable tension: one increment over all spans (saddles free) "
            "or one per span (fixed saddles, rigid towers)"
        ),
    )
    anchor_height: float | None = param(
        None,
        kind="float",
        unit="m",
        doc="height of the side-span cable anchorages above the girder",
        ge=0,
        le=1e4,
        nullable=True,
        null_means="equal to min_hanger",
    )


@dataclass(frozen=True, kw_only=True)
class Supports(Params):
    """Girder bearings at the towers.

    The anchor piers restrain the girder vertically, laterally and in torsion.
    At the towers the vertical and torsional restraint comes with the model:
    the inextensible hangers tie the girder to the cables, which rest on fixed
    saddles.  A lateral bearing at the towers is optional.
    """

    path: ClassVar[str] = "bridge.supports"

    tower_lateral: bool = param(True, kind="bool", doc="lateral bearing at the towers")


#: The `Bridge` keys of the built-in finite-element model: required when
#: ``bridge.model`` is ``"fe"``, not used (and may be left out) when it is ``"modal"``.
FE_KEYS = ("spans", "sag", "element_length", "girder", "cables")

_NOT_MODAL = 'not used when bridge.model is "modal" (required when it is "fe")'


@dataclass(frozen=True, kw_only=True)
class Bridge(Params):
    """Geometry, supports and damping of the bridge, or the modal file that replaces them.

    With ``model = "fe"`` (the default) the bridge is the built-in
    Abdel-Ghaffar finite-element model of the keys below.  With
    ``model = "modal"`` it is the deck-line modal model of ``modal_file``
    (``docs/modal-format.md``), computed by another program: the FE keys
    (`FE_KEYS`) and ``supports`` do not apply, and ``damping_ratio`` is the
    ratio of the modes the file gives none.
    """

    path: ClassVar[str] = "bridge"

    model: str = param(
        "fe",
        kind="choice",
        choices=("fe", "modal"),
        doc=(
            "the structural model: the built-in finite-element model (fe) or the "
            "modes of another program in bridge.modal_file (modal)"
        ),
    )
    modal_file: str | None = param(
        None,
        kind="str",
        doc=(
            "the deck-line modal model (flaptui-modal JSON, docs/modal-format.md), "
            "relative to the session file"
        ),
        nullable=True,
        null_means='none (required when bridge.model is "modal")',
    )
    spans: tuple[float, ...] | None = param(
        None,
        kind="floats",
        unit="m",
        doc="span lengths: side, main, side (or a single span)",
        gt=0,
        le=1e5,
        lengths=(1, 3),
        nullable=True,
        null_means=_NOT_MODAL,
    )
    sag: float | None = param(
        None,
        kind="float",
        unit="m",
        doc="cable sag of the main span",
        gt=0,
        le=1e4,
        nullable=True,
        null_means=_NOT_MODAL,
    )
    element_length: float | None = param(
        None,
        kind="float",
        unit="m",
        doc=(
            "target finite-element length (spans are divided evenly; "
            f"at most {MAX_ELEMENTS} elements in all)"
        ),
        gt=0,
        le=1e4,
        nullable=True,
        null_means=_NOT_MODAL,
    )
    girder: Girder | None = block(Girder, optional=True)
    cables: Cables | None = block(Cables, optional=True)
    supports: Supports = block(Supports)
    damping_ratio: float = param(
        0.01,
        kind="float",
        doc=(
            "Rayleigh damping ratio on the first vertical and first torsional modes "
            "(modal model: the ratio of every mode the file gives none)"
        ),
        ge=0,
        lt=1,
    )

    @property
    def main_span(self) -> float:
        return self.spans[main_span_index(self.spans)]

    @classmethod
    def schema_conditions(cls) -> list[dict]:
        """The keys each ``model`` requires, for the JSON Schema (`core.session.schema`)."""
        return [
            {
                "if": {"properties": {"model": {"const": "modal"}}, "required": ["model"]},
                "then": {
                    "required": ["modal_file"],
                    "properties": {"modal_file": {"type": "string"}},
                },
                "else": {
                    "required": list(FE_KEYS),
                    "properties": {key: {"not": {"type": "null"}} for key in FE_KEYS},
                },
            }
        ]

    def cross_checks(self) -> list[Problem]:
        if self.model == "modal":
            if self.modal_file is None or not self.modal_file.strip():
                return [
                    Problem(
                        "bridge.modal_file",
                        'missing (required when bridge.model is "modal": the path of a '
                        "flaptui-modal file, relative to the session)",
                    )
                ]
            return []
        missing = [
            Problem(
                f"bridge.{key}",
                f'missing (required when bridge.model is "fe": {_required_text(key)})',
            )
            for key in FE_KEYS
            if getattr(self, key) is None
        ]
        if missing:
            return missing
        problems = []
        if self.sag >= self.main_span:
            problems.append(
                Problem(
                    "bridge.sag",
                    f"must be smaller than the main span ({format_number(self.main_span)} m), "
                    f"got {format_number(self.sag)}",
                )
            )
        shortest = min(self.spans)
        if self.element_length > shortest:
            problems.append(
                Problem(
                    "bridge.element_length",
                    f"must be <= the shortest span ({format_number(shortest)} m), "
                    f"got {format_number(self.element_length)}",
                )
            )
        else:
            too_large = model_size_problem(self.spans, self.element_length)
            if too_large is not None:
                problems.append(too_large)
        if self.cables.half_spacing > 2 * self.girder.half_chord:
            problems.append(
                Problem(
                    "bridge.cables.half_spacing",
                    "must be <= twice the half chord "
                    f"({format_number(2 * self.girder.half_chord)} m), "
                    f"got {format_number(self.cables.half_spacing)}",
                )
            )
        return problems


def key_applies(key: str, model: str) -> bool:
    """Whether the session key `key` (dotted) is used when ``bridge.model`` is `model`.

    A modal bridge does not use the built-in model's keys (`FE_KEYS` and
    ``bridge.supports``); the built-in model does not use ``bridge.modal_file``.
    """
    if model == "modal":
        return not any(
            key == f"bridge.{name}" or key.startswith(f"bridge.{name}.")
            for name in (*FE_KEYS, "supports")
        )
    return key != "bridge.modal_file"


def _required_text(key: str) -> str:
    """What an FE key holds, for the message that says it is missing."""
    f = next(f for f in dataclasses.fields(Bridge) if f.name == key)
    spec = f.metadata.get("spec")
    if spec is None:
        return "object"
    text = spec.range_text().removesuffix(" or null")
    return f"{text}, {spec.unit}" if spec.unit else text


@dataclass(frozen=True, kw_only=True)
class Section(Params):
    """An explicit 2-DOF section; a null value is derived from the bridge.

    Derived values: half chord and mass (girder plus both cables) and mass
    moment of inertia from `bridge`, frequencies from the first symmetric
    vertical and torsional modes, damping ratios from `bridge.damping_ratio`.
    """

    path: ClassVar[str] = "section"

    half_chord: float | None = param(
        None,
        kind="float",
        unit="m",
        doc="half chord b",
        gt=0,
        le=1000,
        nullable=True,
        null_means="bridge.girder.half_chord",
    )
    mass: float | None = param(
        None,
        kind="float",
        unit="kg/m",
        doc="mass per unit length",
        gt=0,
        le=1e7,
        nullable=True,
        null_means="girder plus both cables",
    )
    inertia: float | None = param(
        None,
        kind="float",
        unit="kg m^2/m",
        doc="mass moment of inertia per unit length",
        gt=0,
        le=1e10,
        nullable=True,
        null_means="bridge.girder.mass_inertia",
    )
    f_heave: float | None = param(
        None,
        kind="float",
        unit="Hz",
        doc="heave natural frequency",
        gt=0,
        le=1000,
        nullable=True,
        null_means="first symmetric vertical mode of the bridge",
    )
    f_pitch: float | None = param(
        None,
        kind="float",
        unit="Hz",
        doc="pitch natural frequency",
        gt=0,
        le=1000,
        nullable=True,
        null_means="first symmetric torsional mode of the bridge",
    )
    zeta_heave: float | None = param(
        None,
        kind="float",
        doc="heave damping ratio",
        ge=0,
        lt=1,
        nullable=True,
        null_means="bridge.damping_ratio",
    )
    zeta_pitch: float | None = param(
        None,
        kind="float",
        doc="pitch damping ratio",
        ge=0,
        lt=1,
        nullable=True,
        null_means="bridge.damping_ratio",
    )


__all__ = [
    "FE_KEYS",
    "GRAVITY",
    "Bridge",
    "Cables",
    "Girder",
    "Section",
    "Supports",
    "key_applies",
]
