"""Session parameters: frozen dataclasses, their validation and their schema.

Every parameter is declared once, as a dataclass field whose metadata holds a
`Spec` (unit, description, allowed range).  From that one declaration come the
validation of loaded sessions and of direct construction, the JSON Schema
(`flaptui schema`), the reference table in `docs/sessions.md`, the typing of
`--set key=value` overrides and the form fields of the app.

Validation reports every problem with its dotted key path and the allowed
range, e.g. ``bridge.cables.area: must be > 0, got -1``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import MISSING, dataclass, field
from typing import Any, ClassVar

from core.errors import InputError, Problem

FORMAT_NAME = "flaptui-session"
FORMAT_VERSION = 1

#: Standard gravity (m/s^2), used for dead loads and hanger pendulum stiffness.
GRAVITY = 9.81


# --------------------------------------------------------------------------
# Field specifications
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Spec:
    """What one parameter may hold.

    ``kind`` is one of ``"float"``, ``"int"``, ``"bool"``, ``"choice"``,
    ``"floats"`` (a list of numbers), ``"str"``.
    """

    kind: str
    unit: str = ""
    doc: str = ""
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple[str, ...] = ()
    nullable: bool = False
    lengths: tuple[int, ...] = ()  # allowed list lengths for "floats"
    null_means: str = ""

    def range_text(self) -> str:
        """Human-readable allowed range, e.g. ``> 0`` or ``0 <= x < 1``."""
        if self.kind == "choice":
            text = " | ".join(f'"{c}"' for c in self.choices)
        elif self.kind == "bool":
            text = "true | false"
        elif self.kind == "str":
            text = "text"
        else:
            lo = f"> {_fmt(self.gt)}" if self.gt is not None else None
            lo = f">= {_fmt(self.ge)}" if self.ge is not None else lo
            hi = f"< {_fmt(self.lt)}" if self.lt is not None else None
            hi = f"<= {_fmt(self.le)}" if self.le is not None else hi
            parts = [p for p in (lo, hi) if p]
            text = " and ".join(parts) if parts else "any number"
            if self.kind == "int":
                text = f"integer {text}" if parts else "integer"
            if self.kind == "floats":
                count = " or ".join(str(n) for n in self.lengths) if self.lengths else "any"
                text = f"list of {count} numbers, each {text}"
        if self.nullable:
            text += " or null"
        return text

    def check(self, value: Any) -> tuple[Any, str | None]:
        """Return ``(converted value, None)`` or ``(None, error message)``."""
        if value is None:
            if self.nullable:
                return None, None
            return None, f"must not be null (allowed: {self.range_text()})"
        if self.kind == "bool":
            if isinstance(value, bool):
                return value, None
            return None, f"must be true or false, got {_show(value)}"
        if self.kind == "choice":
            if isinstance(value, str) and value in self.choices:
                return value, None
            return None, f"must be one of {self.range_text()}, got {_show(value)}"
        if self.kind == "str":
            if isinstance(value, str) and value.strip():
                return value, None
            return None, f"must be a non-empty text, got {_show(value)}"
        if self.kind == "floats":
            if not isinstance(value, list | tuple):
                return None, f"must be a {self.range_text()}, got {_show(value)}"
            if self.lengths and len(value) not in self.lengths:
                return None, f"must be a {self.range_text()}, got {len(value)} numbers"
            out = []
            for item in value:
                number, error = self._number(item)
                if error:
                    return None, f"must be a {self.range_text()}, got {_show(item)}"
                out.append(number)
            return tuple(out), None
        return self._number(value)

    def _number(self, value: Any) -> tuple[Any, str | None]:
        integer = self.kind == "int"
        if isinstance(value, bool) or not isinstance(value, int | float):
            want = "an integer" if integer else "a number"
            return None, f"must be {want} ({self.range_text()}), got {_show(value)}"
        if integer and isinstance(value, float):
            if not value.is_integer():
                return None, f"must be an integer ({self.range_text()}), got {_show(value)}"
            value = int(value)
        if not integer:
            value = float(value)
            if not math.isfinite(value):
                return None, f"must be a finite number ({self.range_text()}), got {value}"
        bad = (
            (self.gt is not None and not value > self.gt)
            or (self.ge is not None and not value >= self.ge)
            or (self.lt is not None and not value < self.lt)
            or (self.le is not None and not value <= self.le)
        )
        if bad:
            return None, f"must be {self.range_text()}, got {_fmt(value)}"
        return value, None

    def parse_text(self, text: str) -> Any:
        """Turn command-line text into a JSON-like value of this kind.

        The result is validated afterwards by `check`; this step only decides
        the type, so ``"-1"`` becomes ``-1.0`` and is then rejected by range.
        """
        stripped = text.strip()
        if self.nullable and stripped.lower() in ("null", "none", ""):
            return None
        if self.kind in ("float", "int"):
            try:
                return json.loads(stripped) if self.kind == "int" else float(stripped)
            except ValueError:
                return stripped  # check() reports the wrong type with the key
        if self.kind == "bool":
            lowered = stripped.lower()
            if lowered in ("true", "yes", "on", "1"):
                return True
            if lowered in ("false", "no", "off", "0"):
                return False
            return stripped
        if self.kind == "floats":
            if stripped.startswith("["):
                try:
                    return json.loads(stripped)
                except ValueError:
                    return stripped
            items = [s for s in stripped.split(",") if s.strip()]
            try:
                return [float(s) for s in items]
            except ValueError:
                return stripped
        return stripped


def _fmt(value: float | int | None) -> str:
    if value is None:
        return ""
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return f"{value:g}"


def _show(value: Any) -> str:
    try:
        text = json.dumps(value)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) < 60 else text[:57] + "..."


def param(default: Any = MISSING, **spec: Any) -> Any:
    """A dataclass field carrying its `Spec` in the metadata."""
    if isinstance(default, list):
        default = tuple(default)
    return field(default=default, metadata={"spec": Spec(**spec)})


def _has_default(f: dataclasses.Field) -> bool:
    return f.default is not MISSING or f.default_factory is not MISSING


def block(cls: type, *, optional: bool = False) -> Any:
    """A nested parameter block; required unless it has all defaults."""
    if optional:
        return field(default=None, metadata={"block": cls, "optional": True})
    if all(_has_default(f) for f in dataclasses.fields(cls)):
        return field(default_factory=cls, metadata={"block": cls})
    return field(metadata={"block": cls})


# --------------------------------------------------------------------------
# Generic validation over the declared fields
# --------------------------------------------------------------------------


class Params:
    """Base of every parameter block: validates itself on construction."""

    path: ClassVar[str] = ""

    def __post_init__(self) -> None:
        problems: list[Problem] = []
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            spec = f.metadata.get("spec")
            if spec is None:
                continue
            value, error = spec.check(getattr(self, f.name))
            if error:
                problems.append(Problem(_join(self.path, f.name), error))
            else:
                object.__setattr__(self, f.name, value)
        if not problems:
            problems = self.cross_checks()
        if problems:
            raise InputError(problems)

    def cross_checks(self) -> list[Problem]:
        """Checks that involve several fields of this block (override)."""
        return []

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dictionary (tuples become lists)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            if isinstance(value, Params):
                value = value.to_dict()
            elif isinstance(value, tuple):
                value = list(value)
            out[f.name] = value
        return out

    @classmethod
    def from_dict(cls, data: Any, problems: list[Problem]) -> Any:
        """Build the block from plain data, appending every problem found.

        Returns the block, or ``None`` when any problem was found in it.
        """
        if not isinstance(data, dict):
            problems.append(Problem(cls.path, f"must be an object, got {_show(data)}"))
            return None
        before = len(problems)
        names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        for key in data:
            if key not in names:
                problems.append(
                    Problem(
                        _join(cls.path, str(key)),
                        f"unknown key (allowed: {', '.join(sorted(names))})",
                    )
                )
        values: dict[str, Any] = {}
        for f in dataclasses.fields(cls):  # type: ignore[arg-type]
            path = _join(cls.path, f.name)
            spec: Spec | None = f.metadata.get("spec")
            sub: type[Params] | None = f.metadata.get("block")
            if f.name not in data:
                if f.default is MISSING and f.default_factory is MISSING:
                    what = spec.range_text() if spec else "object"
                    unit = f", {spec.unit}" if spec and spec.unit else ""
                    problems.append(Problem(path, f"missing (required: {what}{unit})"))
                continue
            raw = data[f.name]
            if sub is not None:
                if raw is None and f.metadata.get("optional"):
                    values[f.name] = None
                    continue
                raw = sub.coerce(raw)
                built = sub.from_dict(raw, problems)
                if built is not None:
                    values[f.name] = built
                continue
            if spec is None:  # free-form block (stored results)
                values[f.name] = raw
                continue
            value, error = spec.check(raw)
            if error:
                problems.append(Problem(path, error))
            else:
                values[f.name] = value
        if len(problems) > before:
            return None
        try:
            return cls(**values)
        except InputError as exc:
            problems.extend(exc.problems)
            return None

    @classmethod
    def coerce(cls, raw: Any) -> Any:
        """Hook for blocks that accept a shorthand (e.g. ``"0:100:1"``)."""
        return raw


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def field_specs(cls: type[Params]) -> dict[str, Spec]:
    """Every leaf parameter below `cls`, keyed by its dotted path."""
    out: dict[str, Spec] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if "spec" in f.metadata:
            out[_join(cls.path, f.name)] = f.metadata["spec"]
        elif "block" in f.metadata:
            out.update(field_specs(f.metadata["block"]))
    return out


def field_default(cls: type[Params], name: str) -> Any:
    f = next(f for f in dataclasses.fields(cls) if f.name == name)  # type: ignore[arg-type]
    if f.default is not MISSING:
        return list(f.default) if isinstance(f.default, tuple) else f.default
    if f.default_factory is not MISSING:
        value = f.default_factory()
        return value.to_dict() if isinstance(value, Params) else value
    return MISSING


# --------------------------------------------------------------------------
# The parameter blocks
# --------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Girder(Params):
    """The stiffening girder (deck), per unit length of bridge."""

    path: ClassVar[str] = "bridge.girder"

    E: float = param(kind="float", unit="Pa", doc="Young's modulus", gt=0)
    G: float = param(kind="float", unit="Pa", doc="shear modulus", gt=0)
    I_vertical: float = param(
        kind="float", unit="m^4", doc="second moment of area for vertical bending", gt=0
    )
    I_lateral: float = param(
        kind="float", unit="m^4", doc="second moment of area for lateral bending", gt=0
    )
    J: float = param(kind="float", unit="m^4", doc="St Venant torsion constant", gt=0)
    mass: float = param(
        kind="float", unit="kg/m", doc="girder mass per unit length, without cables", gt=0
    )
    mass_inertia: float = param(
        kind="float",
        unit="kg m^2/m",
        doc="mass moment of inertia per unit length about the shear centre, cables included",
        gt=0,
    )
    half_chord: float = param(kind="float", unit="m", doc="half the deck width, b = B/2", gt=0)


@dataclass(frozen=True, kw_only=True)
class Cables(Params):
    """The two main cables (values per cable unless stated)."""

    path: ClassVar[str] = "bridge.cables"

    E: float = param(kind="float", unit="Pa", doc="Young's modulus of the cable", gt=0)
    area: float = param(kind="float", unit="m^2", doc="steel cross-section of one cable", gt=0)
    half_spacing: float = param(
        kind="float", unit="m", doc="half the transverse distance between the two cables", gt=0
    )
    diameter: float = param(
        kind="float",
        unit="m",
        doc="cable diameter (recorded for reports; no current model uses it)",
        gt=0,
    )
    mass: float = param(kind="float", unit="kg/m", doc="mass of one cable per unit length", gt=0)
    horizontal_tension: float | None = param(
        kind="float",
        unit="N",
        doc="dead-load horizontal tension of one cable",
        gt=0,
        nullable=True,
        null_means="from the dead load: H = w L^2 / (8 f) with w the weight per cable",
    )
    min_hanger: float = param(
        kind="float", unit="m", doc="shortest hanger (cable low point above the girder)", ge=0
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


@dataclass(frozen=True, kw_only=True)
class Bridge(Params):
    """Geometry, supports and damping of the bridge."""

    path: ClassVar[str] = "bridge"

    spans: tuple[float, ...] = param(
        kind="floats",
        unit="m",
        doc="span lengths: side, main, side (or a single span)",
        gt=0,
        lengths=(1, 3),
    )
    sag: float = param(kind="float", unit="m", doc="cable sag of the main span", gt=0)
    element_length: float = param(
        kind="float", unit="m", doc="target finite-element length (spans are divided evenly)", gt=0
    )
    girder: Girder = block(Girder)
    cables: Cables = block(Cables)
    supports: Supports = block(Supports)
    damping_ratio: float = param(
        0.01,
        kind="float",
        doc="Rayleigh damping ratio on the first vertical and first torsional modes",
        ge=0,
        lt=1,
    )

    @property
    def main_span(self) -> float:
        return self.spans[len(self.spans) // 2]

    def cross_checks(self) -> list[Problem]:
        problems = []
        if self.sag >= self.main_span:
            problems.append(
                Problem(
                    "bridge.sag",
                    f"must be smaller than the main span ({_fmt(self.main_span)} m), "
                    f"got {_fmt(self.sag)}",
                )
            )
        shortest = min(self.spans)
        if self.element_length > shortest:
            problems.append(
                Problem(
                    "bridge.element_length",
                    f"must be <= the shortest span ({_fmt(shortest)} m), "
                    f"got {_fmt(self.element_length)}",
                )
            )
        elif shortest / self.element_length > 2000:
            problems.append(
                Problem(
                    "bridge.element_length",
                    f"gives more than 2000 elements in a span; must be >= "
                    f"{_fmt(shortest / 2000)} m, got {_fmt(self.element_length)}",
                )
            )
        if self.cables.half_spacing > 2 * self.girder.half_chord:
            problems.append(
                Problem(
                    "bridge.cables.half_spacing",
                    f"must be <= twice the half chord ({_fmt(2 * self.girder.half_chord)} m), "
                    f"got {_fmt(self.cables.half_spacing)}",
                )
            )
        return problems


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
        nullable=True,
        null_means="bridge.girder.half_chord",
    )
    mass: float | None = param(
        None,
        kind="float",
        unit="kg/m",
        doc="mass per unit length",
        gt=0,
        nullable=True,
        null_means="girder plus both cables",
    )
    inertia: float | None = param(
        None,
        kind="float",
        unit="kg m^2/m",
        doc="mass moment of inertia per unit length",
        gt=0,
        nullable=True,
        null_means="bridge.girder.mass_inertia",
    )
    f_heave: float | None = param(
        None,
        kind="float",
        unit="Hz",
        doc="heave natural frequency",
        gt=0,
        nullable=True,
        null_means="first symmetric vertical mode of the bridge",
    )
    f_pitch: float | None = param(
        None,
        kind="float",
        unit="Hz",
        doc="pitch natural frequency",
        gt=0,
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


@dataclass(frozen=True, kw_only=True)
class Aero(Params):
    """Air and aerodynamic model choices."""

    path: ClassVar[str] = "aero"

    rho: float = param(1.225, kind="float", unit="kg/m^3", doc="air density", gt=0, le=10)
    theory: str = param(
        "thin-aerofoil",
        kind="choice",
        choices=("thin-aerofoil", "flutter-derivatives"),
        doc="aerodynamic load model",
    )
    circulation: str = param(
        "quartic",
        kind="choice",
        choices=("quartic", "jones", "fit"),
        doc="rational approximation of Theodorsen's C(k) used in the state space",
    )
    fit_order: int = param(
        4, kind="int", doc="order of flaptui's own least-squares fit of C(k)", ge=1, le=8
    )
    derivatives_table: str | None = param(
        None,
        kind="str",
        doc="CSV of measured flutter derivatives (path relative to the session file)",
        nullable=True,
        null_means="thin-plate derivatives from C(k)",
    )
    roger_optimise: bool = param(
        True,
        kind="bool",
        doc="optimise the Roger lag poles by nonlinear least squares after the placement rule",
    )
    roger_poles: tuple[float, ...] | None = param(
        None,
        kind="floats",
        doc="the four lag poles of Roger's approximation, in units of K = omega B / U",
        gt=0,
        lengths=(4,),
        nullable=True,
        null_means="placed by flaptui's rule (docs/method-flutter-derivatives.md)",
    )


@dataclass(frozen=True, kw_only=True)
class Actuator(Params):
    """Optional second-order servo model of each flap drive."""

    path: ClassVar[str] = "flaps.actuator"

    enabled: bool = param(False, kind="bool", doc="model the flap servo dynamics")
    bandwidth_hz: float = param(
        2.0, kind="float", unit="Hz", doc="servo natural frequency", gt=0, le=1000
    )
    damping: float = param(0.7, kind="float", doc="servo damping ratio", gt=0, le=10)


@dataclass(frozen=True, kw_only=True)
class Flaps(Params):
    """Leading- and trailing-edge flaps on the deck."""

    path: ClassVar[str] = "flaps"

    count: int = param(
        11, kind="int", doc="number of flapped elements, centred on mid-span", ge=1, le=2000
    )
    coverage: float | None = param(
        None,
        kind="float",
        doc="fraction of the main span fitted with flaps; overrides count when set",
        gt=0,
        le=1,
        nullable=True,
        null_means="use count",
    )
    lead_width: float = param(3.0, kind="float", unit="m", doc="leading flap chord", gt=0)
    trail_width: float = param(3.0, kind="float", unit="m", doc="trailing flap chord", gt=0)
    integral: bool = param(
        True,
        kind="bool",
        doc="flaps are part of the deck chord (true) or extend it (false)",
    )
    actuator: Actuator = block(Actuator)


@dataclass(frozen=True, kw_only=True)
class SpeedRange(Params):
    """An inclusive range of wind speeds, start:stop:step."""

    path: ClassVar[str] = "analysis.speeds"

    start: float = param(0.0, kind="float", unit="m/s", doc="first wind speed", ge=0)
    stop: float = param(100.0, kind="float", unit="m/s", doc="last wind speed", ge=0, le=1000)
    step: float = param(1.0, kind="float", unit="m/s", doc="speed step", gt=0)

    def cross_checks(self) -> list[Problem]:
        if self.stop < self.start:
            return [
                Problem(
                    f"{self.path}.stop",
                    f"must be >= start ({_fmt(self.start)}), got {_fmt(self.stop)}",
                )
            ]
        if (self.stop - self.start) / self.step > 5000:
            return [Problem(f"{self.path}.step", "gives more than 5000 speeds; use a larger step")]
        return []

    @classmethod
    def coerce(cls, raw: Any) -> Any:
        return parse_speed_range(raw) if isinstance(raw, str | list | tuple) else raw

    def values(self) -> list[float]:
        """The speeds, stop included (to within a thousandth of a step)."""
        count = math.floor((self.stop - self.start) / self.step + 1e-3) + 1
        return [round(self.start + i * self.step, 10) for i in range(count)]

    def text(self) -> str:
        return f"{_fmt(self.start)}:{_fmt(self.stop)}:{_fmt(self.step)}"


def parse_speed_range(raw: Any) -> Any:
    """``"0:100:1"`` or ``[0, 100, 1]`` into a speeds object (else unchanged)."""
    parts = raw.split(":") if isinstance(raw, str) else list(raw)
    if len(parts) == 2:
        parts = [*parts, 1.0]
    if len(parts) != 3:
        return raw
    try:
        start, stop, step = (float(p) for p in parts)
    except (TypeError, ValueError):
        return raw
    return {"start": start, "stop": stop, "step": step}


@dataclass(frozen=True, kw_only=True)
class ControlSpeeds(SpeedRange):
    """Wind speeds of the robust design sweeps (default 50:80:2, paper Figs 15-16)."""

    path: ClassVar[str] = "control.speeds"

    start: float = param(50.0, kind="float", unit="m/s", doc="first wind speed", ge=0)
    stop: float = param(80.0, kind="float", unit="m/s", doc="last wind speed", ge=0, le=1000)
    step: float = param(2.0, kind="float", unit="m/s", doc="speed step", gt=0)


@dataclass(frozen=True, kw_only=True)
class Analysis(Params):
    """Settings of the modal and stability analyses."""

    path: ClassVar[str] = "analysis"

    speeds: SpeedRange = block(SpeedRange)
    model: str = param(
        "fe", kind="choice", choices=("fe", "section"), doc="model for the stability analysis"
    )
    mode_count: int = param(
        6,
        kind="int",
        doc="natural modes reported of each kind (vertical, torsional, lateral)",
        ge=1,
        le=500,
    )
    aero_modes: int = param(
        12,
        kind="int",
        doc="vertical and torsional modes (of each kind) in the aeroelastic bridge model",
        ge=1,
        le=500,
    )
    refine_tol: float = param(
        0.01,
        kind="float",
        unit="m/s",
        doc="tolerance of the critical-speed refinement",
        gt=0,
        le=10,
    )


@dataclass(frozen=True, kw_only=True)
class Control(Params):
    """Robust flap-control design settings."""

    path: ClassVar[str] = "control"

    design: str = param(
        "section",
        kind="choice",
        choices=("section", "diagonal", "fe"),
        doc="where the controller is designed and how it is applied",
    )
    gamma_factor: float = param(
        1.1, kind="float", doc="gamma = factor * gamma_min (1 = optimal)", ge=1, le=100
    )
    order: int | None = param(
        None,
        kind="int",
        doc="reduced controller order",
        ge=1,
        le=5000,
        nullable=True,
        null_means="no reduction",
    )
    target_gamma: float = param(
        6.0, kind="float", doc="robustness target for layout studies", gt=1, le=1e6
    )
    layout_design: str = param(
        "fe",
        kind="choice",
        choices=("fe", "diagonal"),
        doc="design used by the flap-layout study (a bridge design: the flap count matters)",
    )
    speeds: ControlSpeeds = block(ControlSpeeds)
    plant_speed: float = param(
        60.0,
        kind="float",
        unit="m/s",
        doc="wind speed of the plant and controller views",
        gt=0,
        le=1000,
    )
    layout_counts: tuple[float, ...] = param(
        (5.0, 7.0, 9.0, 11.0, 15.0, 19.0),
        kind="floats",
        doc="flap counts compared by the flap-layout study",
        ge=1,
    )
    trail_num: tuple[float, ...] | None = param(
        None,
        kind="floats",
        doc="user compensator beta_t = K_t(s) alpha: numerator, highest power first",
        nullable=True,
        null_means="no user compensator",
    )
    trail_den: tuple[float, ...] | None = param(
        None,
        kind="floats",
        doc="user compensator K_t(s): denominator, highest power first",
        nullable=True,
        null_means="no user compensator",
    )
    lead_num: tuple[float, ...] | None = param(
        None,
        kind="floats",
        doc="user compensator beta_l = K_l(s) alpha: numerator, highest power first",
        nullable=True,
        null_means="no user compensator",
    )
    lead_den: tuple[float, ...] | None = param(
        None,
        kind="floats",
        doc="user compensator K_l(s): denominator, highest power first",
        nullable=True,
        null_means="no user compensator",
    )


@dataclass(frozen=True, kw_only=True)
class Simulation(Params):
    """Time-simulation settings."""

    path: ClassVar[str] = "simulation"

    speeds: tuple[float, ...] = param(
        (55.0, 62.0, 70.0, 77.0), kind="floats", unit="m/s", doc="wind speeds simulated", ge=0
    )
    design: str = param(
        "fe",
        kind="choice",
        choices=("section", "diagonal", "fe"),
        doc="controller design closed around the bridge in the simulation",
    )
    duration: float = param(60.0, kind="float", unit="s", doc="simulated time", gt=0, le=3600)
    time_step: float = param(0.05, kind="float", unit="s", doc="output time step", gt=0, le=10)
    twist_deg: float = param(
        2.0, kind="float", unit="deg", doc="initial sinusoidal twist at mid-span", gt=-45, lt=45
    )


@dataclass(frozen=True, kw_only=True)
class Session(Params):
    """A whole flaptui session: parameters plus stored results."""

    path: ClassVar[str] = ""

    format: str = param(FORMAT_NAME, kind="choice", choices=(FORMAT_NAME,), doc="file format")
    version: int = param(FORMAT_VERSION, kind="int", doc="format version", ge=1, le=FORMAT_VERSION)
    name: str = param(kind="str", doc="session name")
    bridge: Bridge = block(Bridge)
    section: Section | None = block(Section, optional=True)
    aero: Aero = block(Aero)
    flaps: Flaps = block(Flaps)
    analysis: Analysis = block(Analysis)
    control: Control = block(Control)
    simulation: Simulation = block(Simulation)
    results: dict = field(default_factory=dict, metadata={"results": True})

    def cross_checks(self) -> list[Problem]:
        problems = []
        chord = 2 * self.bridge.girder.half_chord
        flaps = self.flaps.lead_width + self.flaps.trail_width
        if self.flaps.integral and flaps >= chord:
            problems.append(
                Problem(
                    "flaps.trail_width",
                    f"flaps of {_fmt(flaps)} m leave no deck in a {_fmt(chord)} m chord; "
                    f"lead_width + trail_width must be < {_fmt(chord)}",
                )
            )
        if not isinstance(self.results, dict):
            problems.append(Problem("results", "must be an object"))
        return problems

    def to_dict(self) -> dict[str, Any]:
        out = super().to_dict()
        out["results"] = dict(self.results)
        return out

    def params_dict(self) -> dict[str, Any]:
        """The parameters alone (no name, no results): what results depend on."""
        out = self.to_dict()
        for key in ("format", "version", "name", "results"):
            out.pop(key)
        return out

    @classmethod
    def from_dict(cls, data: Any, problems: list[Problem]) -> Session | None:
        if isinstance(data, dict):
            version = data.get("version")
            newer = isinstance(version, int) and not isinstance(version, bool)
            if newer and version > FORMAT_VERSION:
                problems.append(
                    Problem(
                        "version",
                        f"format version {version} is newer than this flaptui reads "
                        f"({FORMAT_VERSION}); upgrade flaptui",
                    )
                )
                return None
            results = data.get("results", {})
            if not isinstance(results, dict):
                problems.append(Problem("results", f"must be an object, got {_show(results)}"))
                return None
        return super().from_dict(data, problems)


def validate(data: Any) -> Session:
    """Validate plain session data; raise `InputError` listing every problem."""
    problems: list[Problem] = []
    session = Session.from_dict(data, problems)
    if problems or session is None:
        raise InputError(problems or [Problem("", "invalid session")])
    return session


# --------------------------------------------------------------------------
# JSON Schema
# --------------------------------------------------------------------------


def _spec_schema(spec: Spec, default: Any) -> dict[str, Any]:
    bounds = {
        "exclusiveMinimum": spec.gt,
        "minimum": spec.ge,
        "exclusiveMaximum": spec.lt,
        "maximum": spec.le,
    }
    bounds = {k: v for k, v in bounds.items() if v is not None}
    if spec.kind in ("float", "int"):
        schema: dict[str, Any] = {
            "type": "number" if spec.kind == "float" else "integer",
            **bounds,
        }
    elif spec.kind == "bool":
        schema = {"type": "boolean"}
    elif spec.kind == "choice":
        schema = {"type": "string", "enum": list(spec.choices)}
    elif spec.kind == "str":
        schema = {"type": "string", "minLength": 1}
    else:
        schema = {"type": "array", "items": {"type": "number", **bounds}}
        if spec.lengths:
            schema["minItems"] = min(spec.lengths)
            schema["maxItems"] = max(spec.lengths)
    if spec.nullable:
        schema = {"anyOf": [schema, {"type": "null"}]}
    description = spec.doc + (f" [{spec.unit}]" if spec.unit else "")
    if spec.null_means:
        description += f"; null: {spec.null_means}"
    schema["description"] = description
    if default is not MISSING:
        schema["default"] = default
    return schema


def _block_schema(cls: type[Params]) -> dict[str, Any]:
    properties: dict[str, Any] = {}
    required: list[str] = []
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        default = field_default(cls, f.name)
        if "spec" in f.metadata:
            properties[f.name] = _spec_schema(f.metadata["spec"], default)
        elif "block" in f.metadata:
            sub = _block_schema(f.metadata["block"])
            if f.metadata.get("optional"):
                sub = {"anyOf": [sub, {"type": "null"}], "description": sub["description"]}
            properties[f.name] = sub
        else:
            properties[f.name] = {
                "type": "object",
                "description": "stored results, one entry per action, with their fingerprint",
            }
        if default is MISSING:
            required.append(f.name)
    doc = (cls.__doc__ or "").strip().splitlines()[0]
    schema: dict[str, Any] = {
        "type": "object",
        "description": doc,
        "properties": properties,
        "additionalProperties": False,
    }
    if required:
        schema["required"] = required
    return schema


def json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a session file."""
    schema = _block_schema(Session)
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": f"{FORMAT_NAME} version {FORMAT_VERSION}",
        **schema,
    }


# --------------------------------------------------------------------------
# Reference table (docs/sessions.md)
# --------------------------------------------------------------------------


def reference_rows(cls: type[Params] = Session) -> list[tuple[str, str, str, str, str]]:
    """Rows ``(key, unit, default, allowed, description)`` of every leaf key."""
    rows = []
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if "block" in f.metadata:
            rows.extend(reference_rows(f.metadata["block"]))
            continue
        key = _join(cls.path, f.name)
        if "spec" not in f.metadata:
            rows.append((key, "", "{}", "object", "stored results (see below)"))
            continue
        spec: Spec = f.metadata["spec"]
        default = field_default(cls, f.name)
        shown = "required" if default is MISSING else json.dumps(default)
        doc = spec.doc + (f"; null: {spec.null_means}" if spec.null_means else "")
        rows.append((key, spec.unit, shown, spec.range_text(), doc))
    return rows


def reference_markdown() -> str:
    """The key table of `docs/sessions.md`, generated from the declarations."""
    lines = [
        "| key | unit | default | allowed | meaning |",
        "| --- | --- | --- | --- | --- |",
    ]
    for key, unit, default, allowed, doc in reference_rows():
        lines.append(f"| `{key}` | {unit} | {default} | {allowed} | {doc} |")
    return "\n".join(lines) + "\n"


def resolve_block_type(path: str) -> Spec | type[Params] | None:
    """The `Spec` (leaf) or block class at a dotted path, or None if unknown."""
    cls: type[Params] = Session
    parts = path.split(".")
    for i, part in enumerate(parts):
        fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        f = fields.get(part)
        if f is None:
            return None
        if "spec" in f.metadata:
            return f.metadata["spec"] if i == len(parts) - 1 else None
        if "block" in f.metadata:
            cls = f.metadata["block"]
            continue
        return None
    return cls


__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "GRAVITY",
    "Actuator",
    "Aero",
    "Analysis",
    "Bridge",
    "Cables",
    "Control",
    "Flaps",
    "Girder",
    "Params",
    "Section",
    "Session",
    "Simulation",
    "Spec",
    "SpeedRange",
    "Supports",
    "field_specs",
    "json_schema",
    "reference_markdown",
    "resolve_block_type",
    "validate",
]


if __name__ == "__main__":  # regenerate the key table of docs/sessions.md
    print(reference_markdown(), end="")
