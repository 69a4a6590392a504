"""Sessions: the declared parameters (`params`), reading, overriding and saving
session files (`files`).

The lowest stage: every other stage takes a validated `Session`.
"""

from core.session.files import (
    apply_overrides,
    bundled_folder,
    bundled_path,
    fingerprint,
    get_path,
    load_session,
    read_session_data,
    resolve_relative,
    resolve_session_path,
    save_session,
    set_origin,
    set_path,
    write_atomic,
    write_atomic_with,
)
from core.session.params import (
    GRAVITY,
    Bridge,
    ControlSpeeds,
    Flaps,
    Params,
    Session,
    Spec,
    SpeedRange,
    field_specs,
    json_schema,
    parse_speed_range,
    resolve_block_type,
    validate,
)

__all__ = [
    "GRAVITY",
    "Bridge",
    "ControlSpeeds",
    "Flaps",
    "Params",
    "Session",
    "Spec",
    "SpeedRange",
    "apply_overrides",
    "bundled_folder",
    "bundled_path",
    "field_specs",
    "fingerprint",
    "get_path",
    "json_schema",
    "load_session",
    "parse_speed_range",
    "read_session_data",
    "resolve_block_type",
    "resolve_relative",
    "resolve_session_path",
    "save_session",
    "set_origin",
    "set_path",
    "validate",
    "write_atomic",
    "write_atomic_with",
]
