"""Sessions: the declared parameters, their schema, and reading, overriding and
saving session files.

- `spec`: `Spec` (what one parameter may hold), the `param` and `block`
  fields and the `Params` base that validates every block on construction;
- `bridge`: the `Bridge` blocks (`Girder`, `Cables`, `Supports`) and the
  optional explicit `Section`; `GRAVITY`;
- `aerodynamics`: the `Aero` and `Flaps` blocks;
- `actuator`: the `Actuator` block (servo, limits, delay, sensor noise);
- `migration`: reading files of an earlier format version (`migrate`, a chain
  of one step per version, `STEPS`; a newer version is refused);
- `settings`: `SpeedRange` (a range or a list of speeds, `parse_speeds`),
  `ControlSpeeds`, `Analysis`, `Control`, `Simulation`;
- `operation`: the whole-storm blocks: `Schedule` (``control.schedule``), `Storm`
  and `Envelope`;
- `wind`: the `Wind`, `Coefficients` (``aero.coefficients``) and `Buffeting` blocks;
- `session`: the whole `Session`, `validate`, and `clean_results` (invalid stored
  results dropped with a warning, `load_warnings`);
- `schema`: `json_schema` (draft 2020-12, ``$id`` with the format version, a
  ``unit`` keyword per key) and `resolve_block_type` (a dotted key's declaration);
- `reference`: the key table of `docs/sessions.md`
  (``python -m core.session.reference`` prints it);
- `files`: reading, overriding, fingerprinting and saving session files;
- `model_size`: the elements each span is divided into (`span_elements`, the
  one count `core.structure.build_mesh` uses), the model-size limit
  `MAX_ELEMENTS` and the flap-count check against the main span;
- `consistency`: checks across blocks (the flaps against the deck and mesh);
- `paths`: outputs that must not be inputs (`inputs_of`, `check_output`);
- `checks`: one validation path for values that override a session key
  (`speed_range`, `speed_list`: every form of a speeds value).

The lowest stage: every other stage takes a validated `Session`.
"""

from core.atomic import write_atomic, write_atomic_with
from core.session.actuator import Actuator
from core.session.aerodynamics import Aero, Flaps
from core.session.bridge import (
    FE_KEYS,
    GRAVITY,
    Bridge,
    Cables,
    Girder,
    Section,
    Supports,
    key_applies,
)
from core.session.checks import (
    check_field,
    check_key,
    check_value,
    key_spec,
    speed_list,
    speed_range,
    with_values,
)
from core.session.files import (
    absolute_file_paths,
    apply_overrides,
    bundled_folder,
    bundled_path,
    fingerprint,
    get_path,
    keep_origin,
    load_session,
    read_session_data,
    resolve_relative,
    resolve_session_path,
    save_session,
    set_origin,
    set_path,
    type_text,
    with_absolute_paths,
)
from core.session.model_size import (
    MAX_ELEMENTS,
    flap_count_problem,
    main_span_elements,
    main_span_index,
    span_elements,
)
from core.session.operation import Envelope, Schedule, Storm
from core.session.paths import check_output, check_outputs_in, inputs_of, same_file
from core.session.schema import json_schema, resolve_block_type
from core.session.session import (
    FORMAT_NAME,
    FORMAT_VERSION,
    Session,
    clean_results,
    load_warnings,
    validate,
)
from core.session.settings import (
    MAX_SIMULATION_STEPS,
    SPEEDS_FORMS,
    Analysis,
    Control,
    ControlSpeeds,
    Simulation,
    SpeedRange,
    compensator_problem,
    parse_speeds,
)
from core.session.spec import Params, Spec, field_specs
from core.session.wind import Buffeting, BuffetingSpeeds, Coefficients, Wind

__all__ = [
    "FE_KEYS",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "GRAVITY",
    "MAX_ELEMENTS",
    "MAX_SIMULATION_STEPS",
    "SPEEDS_FORMS",
    "Actuator",
    "Aero",
    "Analysis",
    "Bridge",
    "Buffeting",
    "BuffetingSpeeds",
    "Cables",
    "Coefficients",
    "Control",
    "ControlSpeeds",
    "Envelope",
    "Flaps",
    "Girder",
    "Params",
    "Schedule",
    "Section",
    "Session",
    "Simulation",
    "Spec",
    "SpeedRange",
    "Storm",
    "Supports",
    "Wind",
    "absolute_file_paths",
    "apply_overrides",
    "bundled_folder",
    "bundled_path",
    "check_field",
    "check_key",
    "check_output",
    "check_outputs_in",
    "check_value",
    "clean_results",
    "compensator_problem",
    "field_specs",
    "fingerprint",
    "flap_count_problem",
    "get_path",
    "inputs_of",
    "json_schema",
    "keep_origin",
    "key_applies",
    "key_spec",
    "load_session",
    "load_warnings",
    "main_span_elements",
    "main_span_index",
    "parse_speeds",
    "read_session_data",
    "resolve_block_type",
    "resolve_relative",
    "resolve_session_path",
    "same_file",
    "save_session",
    "set_origin",
    "set_path",
    "span_elements",
    "speed_list",
    "speed_range",
    "type_text",
    "validate",
    "with_absolute_paths",
    "with_values",
    "write_atomic",
    "write_atomic_with",
]
