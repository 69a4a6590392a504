"""Parameter studies: a grid of variations over one base session, run on Dask.

A study varies session keys over lists or ranges of values (``--vary
flaps.count=5,11,19``), takes the cartesian product of the variations, and
runs at every grid point the open-loop stability of the bridge (flutter and
divergence speeds) and a robust design along the wind speed (`core.control.robust`),
from which it reads the highest wind speed up to which the robustness index
stays at or below a target (the flap-layout question, paper Fig. 16c).

The pieces, each usable on its own:

- `parse_vary`, `expand_grid`, `check_grid`: the grid, typed and validated
  by the session schema; every invalid point is reported before anything runs.
- `run_point`: one grid point, a pure function of plain data (the session
  dictionary and the study settings).  This is what a Dask worker runs; it
  is top-level here so that workers import it by name.
- `run_study`: every point of the grid on a Dask cluster (a local one by
  default, or an existing scheduler), or in a plain loop (``direct=True``).
  Records are appended to a results file as they arrive (`append_record`,
  `read_records`), so a killed study loses only the points that were running,
  and ``resume=True`` skips the points already done.

Dask (``distributed``) is imported inside the functions that use it: importing
`core.study.study` pulls in neither Dask nor ``click``.  Method notes, the results
file format, cluster use and measured costs: ``docs/studies.md``.
"""

from __future__ import annotations

import contextlib
import copy
import ctypes
import functools
import hashlib
import itertools
import json
import logging
import math
import os
import socket
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from core.errors import Cancelled, InputError, NumericalError, Problem
from core.jsonsafe import finite_or_none as _finite
from core.session import (
    ControlSpeeds,
    Params,
    Session,
    Spec,
    field_specs,
    parse_speed_range,
    resolve_block_type,
    set_path,
    validate,
)

#: Version of the record layout (part of every point fingerprint).
STUDY_FORMAT = 1

#: Largest number of values one ``--vary`` may give, and of grid points.
MAX_VALUES = 10_000
MAX_POINTS = 100_000

#: How long to try to reach a scheduler, and to wait for its first worker (s).
CONNECT_TIMEOUT = 10.0
WORKER_WAIT = 60.0

#: Keys that identify a session rather than parametrise it.
FIXED_KEYS = ("format", "version", "name")

#: Environment that limits BLAS/OpenMP to one thread (set in every local worker).
BLAS_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

#: Failure kinds of a record: ``input`` and ``numerical`` come from the point
#: itself (the same parameters fail again), ``error`` is an unexpected
#: exception, ``worker`` is the infrastructure (a worker died, the scheduler
#: cancelled or lost the task).  `RETRY_KINDS` are run again by a resume.
FAILURE_KINDS = ("input", "numerical", "error", "worker")
RETRY_KINDS = ("worker",)

#: ``progress(done, running, failed, total)``: ``done`` counts every point with
#: a record (ok or failed, resumed ones included), ``failed`` those that failed,
#: ``running`` the points in flight (at most one per worker thread).
StudyProgress = Callable[[int, int, int, int], None]

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------
# The grid
# --------------------------------------------------------------------------


def vary_spec(key: str) -> Spec:
    """The `Spec` of a key that may be varied; `InputError` naming the key otherwise."""
    key = key.strip()
    if not key:
        raise InputError(Problem("--vary", "missing key: use KEY=V1,V2,... or KEY=a:b:c"))
    if key in FIXED_KEYS:
        raise InputError(Problem(key, "identifies the session and cannot be varied"))
    target = resolve_block_type(key)
    if target is None:
        raise InputError(Problem(key, "unknown key (see `flaptui schema`)"))
    if isinstance(target, type) and issubclass(target, Params):
        leaves = ", ".join(sorted(field_specs(target)))
        raise InputError(Problem(key, f"is a block; vary one of its keys ({leaves})"))
    assert isinstance(target, Spec)
    return target


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _range_values(key: str, spec: Spec, text: str) -> list[Any]:
    """``a:b:c`` (or ``a:b``, step 1): inclusive, like `SpeedRange.values`."""
    parts = [p.strip() for p in text.split(":")]
    if len(parts) == 2:
        parts.append("1")
    if len(parts) != 3:
        raise InputError(Problem(key, f"a range is start:stop:step, got {text!r}"))
    try:
        start, stop, step = (float(p) for p in parts)
    except ValueError:
        raise InputError(Problem(key, f"a range needs numbers, got {text!r}")) from None
    if not all(math.isfinite(v) for v in (start, stop, step)):
        raise InputError(Problem(key, f"a range needs finite numbers, got {text!r}"))
    if step <= 0:
        raise InputError(Problem(key, f"range step must be > 0, got {parts[2]}"))
    if stop < start:
        raise InputError(Problem(key, f"range stop must be >= start, got {text!r}"))
    count = math.floor((stop - start) / step + 1e-3) + 1
    if count > MAX_VALUES:
        raise InputError(
            Problem(key, f"range {text!r} gives {count} values (at most {MAX_VALUES})")
        )
    if spec.kind == "int":
        if not all(v.is_integer() for v in (start, stop, step)):
            raise InputError(Problem(key, f"an integer range needs integers, got {text!r}"))
        return [int(start) + i * int(step) for i in range(count)]
    return [round(start + i * step, 10) for i in range(count)]


def parse_vary(text: str) -> tuple[str, list[Any]]:
    """Parse one ``--vary`` text into ``(key, values)``.

    Forms
    -----
    ``KEY=V1,V2,...``
        A list, each value typed by the key's schema (`Spec.parse_text`):
        ``flaps.count=5,11,19`` gives ints, ``bridge.cables.stretch=shared,per-span``
        strings, ``flaps.coverage=null,0.5`` ``None`` and a float.
    ``KEY=a:b:c``
        An inclusive range (numeric keys; ``a:b`` has step 1); ranges and
        single values mix: ``flaps.count=1:9:2,19``.
    List-valued keys (``bridge.spans``)
        Values are separated by ``;``: ``bridge.spans=500,1600,500;535,1624,535``.

    Values are converted by the schema where they pass its check (``5.0``
    for an integer key becomes ``5``); a value that fails the check is kept as
    typed, so that `check_grid` reports it with every point it makes invalid.

    Raises
    ------
    InputError
        An unknown key, a block or fixed key, no values, a malformed range or
        a value given twice, naming the key.
    """
    if "=" not in text:
        raise InputError(
            Problem(text.strip() or "--vary", "must look like KEY=V1,V2,... or KEY=a:b:c")
        )
    key, _, rest = text.partition("=")
    key = key.strip()
    spec = vary_spec(key)
    rest = rest.strip()
    if not rest:
        raise InputError(Problem(key, "no values given (KEY=V1,V2,... or KEY=a:b:c)"))
    separator = ";" if spec.kind == "floats" else ","
    items = [item.strip() for item in rest.split(separator)]
    if any(not item for item in items) and not spec.nullable:
        raise InputError(Problem(key, f"empty value in {rest!r}"))
    values: list[Any] = []
    for item in items:
        numeric = spec.kind in ("float", "int")
        if numeric and ":" in item:
            values.extend(_range_values(key, spec, item))
        else:
            values.append(spec.parse_text(item))
    out: list[Any] = []
    seen: set[str] = set()
    for raw in values:
        value, error = spec.check(raw)
        value = raw if error else (list(value) if isinstance(value, tuple) else value)
        token = _canonical(value)
        if token in seen:
            raise InputError(Problem(key, f"lists the value {token} twice"))
        seen.add(token)
        out.append(value)
    if len(out) > MAX_VALUES:
        raise InputError(Problem(key, f"gives {len(out)} values (at most {MAX_VALUES})"))
    return key, out


Vary = tuple[str, list[Any]]


def normalize_varies(varies: Iterable[str | tuple[str, Sequence[Any]]]) -> list[Vary]:
    """Texts (parsed by `parse_vary`) or ``(key, values)`` pairs, checked, in order."""
    out: list[Vary] = []
    keys: set[str] = set()
    for item in varies:
        if isinstance(item, str):
            key, values = parse_vary(item)
        else:
            key, raw = item
            key = str(key).strip()
            vary_spec(key)
            values = list(raw)
            if not values:
                raise InputError(Problem(key, "no values given"))
        if key in keys:
            raise InputError(Problem(key, "is varied twice; give all its values in one --vary"))
        keys.add(key)
        out.append((key, values))
    return out


@dataclass(frozen=True, eq=False)
class Point:
    """One grid point.

    Attributes
    ----------
    index : int
        Position in the grid (cartesian product, first ``--vary`` outermost).
    params : dict
        The varied keys and their values at this point, in ``--vary`` order.
    data : dict
        The full session as plain data (the base with the values set, no
        stored results): what a worker receives.
    problems : tuple of Problem
        Why the session is invalid (empty when it validates).
    session : Session or None
        The validated session (``None`` when invalid); not sent to workers.
    """

    index: int
    params: dict[str, Any]
    data: dict[str, Any]
    problems: tuple[Problem, ...] = ()
    session: Session | None = field(default=None, repr=False)

    @property
    def valid(self) -> bool:
        return not self.problems

    @property
    def label(self) -> str:
        """``flaps.count=5, bridge.cables.stretch=shared`` (``base`` without variations)."""
        if not self.params:
            return "base"
        return ", ".join(f"{k}={_canonical(v)}" for k, v in self.params.items())


def base_params_data(base_data: Mapping[str, Any]) -> dict[str, Any]:
    """A deep copy of the base session without its stored results."""
    if not isinstance(base_data, Mapping):
        raise InputError("a session must be a JSON object")
    data = copy.deepcopy(dict(base_data))
    data.pop("results", None)
    return data


def expand_grid(
    base_data: Mapping[str, Any], varies: Iterable[str | tuple[str, Sequence[Any]]]
) -> list[Point]:
    """Every point of the grid, validated, in a stable order.

    The cartesian product of the variations with the first one outermost and
    each key's values in the order given.  No variation gives one point, the
    base session.  Invalid points are kept, with their problems (see
    `check_grid`).

    Raises
    ------
    InputError
        A malformed ``--vary`` (see `parse_vary`), a key varied twice, or a
        grid of more than `MAX_POINTS` points.
    """
    base = base_params_data(base_data)
    pairs = normalize_varies(varies)
    total = math.prod(len(values) for _, values in pairs)
    if total > MAX_POINTS:
        raise InputError(Problem("--vary", f"the grid has {total} points (at most {MAX_POINTS})"))
    keys = [key for key, _ in pairs]
    points = []
    for index, combo in enumerate(itertools.product(*(values for _, values in pairs))):
        data = copy.deepcopy(base)
        for key, value in zip(keys, combo, strict=True):
            set_path(data, key, copy.deepcopy(value))
        try:
            session: Session | None = validate(data)
            problems: tuple[Problem, ...] = ()
        except InputError as exc:
            session, problems = None, tuple(exc.problems)
        points.append(
            Point(
                index=index,
                params=dict(zip(keys, combo, strict=True)),
                data=data,
                problems=problems,
                session=session,
            )
        )
    return points


@dataclass(frozen=True)
class GridProblem:
    """What is wrong with one grid point."""

    index: int
    params: dict[str, Any]
    problems: tuple[Problem, ...]

    @property
    def label(self) -> str:
        return Point(self.index, self.params, {}).label

    def __str__(self) -> str:
        return f"point {self.index} ({self.label}): " + "; ".join(str(p) for p in self.problems)


def check_grid(
    points: Sequence[Point], settings: Mapping[str, Any] | None = None
) -> list[GridProblem]:
    """The invalid points, each with every problem found, before anything runs.

    Besides the session's own validation (ranges, cross-checks), with
    ``settings`` each valid point is checked against the study's design: the
    design request (`core.control.robust.design_request`), the design speeds (> 0),
    thin-aerofoil theory (the flap loads need it) and, for the ``"fe"`` and
    ``"diagonal"`` designs, the flapped elements (``flaps.count`` or
    ``flaps.coverage`` within the main span).  Returns ``[]`` when every
    point can run.
    """
    normalized = None if settings is None else normalize_settings(settings)
    out = []
    for point in points:
        problems = list(point.problems)
        if point.session is not None and normalized is not None:
            problems.extend(design_problems(point.session, normalized))
        if problems:
            out.append(GridProblem(point.index, dict(point.params), tuple(problems)))
    return out


def grid_error(problems: Sequence[GridProblem]) -> InputError:
    """One `InputError` listing every problem of every bad point (key paths kept)."""
    listed = [
        Problem(p.path, f"{p.message} [point {g.index}: {g.label}]")
        for g in problems
        for p in g.problems
    ]
    return InputError(listed or [Problem("", "invalid study")])


# --------------------------------------------------------------------------
# Settings: what every point runs, resolved against its session
# --------------------------------------------------------------------------

#: Study settings, their session counterpart (``None``: the session's value).
SETTINGS = {
    "design": "control.design",
    "speeds": "control.speeds",
    "target_gamma": "control.target_gamma",
    "gamma_factor": "control.gamma_factor",
    "order": "control.order",
    "stability_speeds": "analysis.speeds",
    "model": None,
}

#: Model of the open-loop stability of every point: the bridge.
DEFAULT_MODEL = "fe"


def _speed_list(name: str, raw: Any) -> list[float]:
    """``"a:b:c"``, ``{"start":..}`` or a list of numbers into a list of speeds (m/s)."""
    if isinstance(raw, str | Mapping):
        problems: list[Problem] = []
        coerced = parse_speed_range(raw) if isinstance(raw, str) else dict(raw)
        block = ControlSpeeds.from_dict(coerced, problems) if isinstance(coerced, dict) else None
        if problems or block is None:
            why = "; ".join(p.message for p in problems) or f"got {raw!r}"
            raise InputError(Problem(name, f"must be start:stop:step or a list of speeds: {why}"))
        return block.values()
    if isinstance(raw, list | tuple):
        out = []
        for value in raw:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise InputError(Problem(name, f"must be numbers, got {value!r}"))
            value = float(value)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(Problem(name, f"speeds must be finite and >= 0, got {value:g}"))
            out.append(value)
        if not out:
            raise InputError(Problem(name, "no speeds given"))
        return sorted(set(out))
    raise InputError(Problem(name, f"must be start:stop:step or a list of speeds, got {raw!r}"))


def normalize_settings(
    settings: Mapping[str, Any] | None, varied: Iterable[str] = ()
) -> dict[str, Any]:
    """Check the study settings; every key of `SETTINGS` in the result.

    ``None`` (or a missing key) takes the point's session value:
    ``design`` -> ``control.design``, ``speeds`` -> ``control.speeds``,
    ``target_gamma`` -> ``control.target_gamma``, ``gamma_factor``,
    ``order`` -> ``control.*``, ``stability_speeds`` -> ``analysis.speeds``;
    ``model`` (the open-loop stability model) defaults to ``"fe"``, the
    bridge.  Speeds may be ``"a:b:c"`` or a list.  A setting that is also
    varied (``--design`` with ``--vary control.design=...``) is an error.
    """
    given = dict(settings or {})
    unknown = sorted(set(given) - set(SETTINGS))
    problems = [
        Problem(k, f"unknown study setting (known: {', '.join(SETTINGS)})") for k in unknown
    ]
    out: dict[str, Any] = {}
    for name, key in SETTINGS.items():
        raw = given.get(name)
        if raw is None:
            out[name] = None
            continue
        try:
            if name in ("speeds", "stability_speeds"):
                out[name] = _speed_list(name, raw)
                if name == "speeds" and out[name][0] <= 0:
                    raise InputError(
                        Problem(name, f"design speeds must be > 0, got {out[name][0]:g}")
                    )
            elif name == "model":
                if raw not in ("fe", "section"):
                    raise InputError(Problem(name, f"must be 'fe' or 'section', got {raw!r}"))
                out[name] = raw
            else:
                spec = resolve_block_type(key)
                assert isinstance(spec, Spec)
                value, error = spec.check(raw)
                if error:
                    raise InputError(Problem(name, error))
                out[name] = value
        except InputError as exc:
            problems.extend(exc.problems)
    for name, key in SETTINGS.items():
        if key is None or out.get(name) is None:
            continue
        for varied_key in varied:
            if varied_key == key or varied_key.startswith(key + "."):
                problems.append(
                    Problem(
                        name,
                        f"is set for the whole study and {varied_key} is varied; drop one",
                    )
                )
    if problems:
        raise InputError(problems)
    return out


def resolve_settings(session: Session, settings: Mapping[str, Any]) -> dict[str, Any]:
    """Concrete settings of one point (no ``None`` left but ``order``)."""
    control = session.control
    speeds = settings.get("speeds")
    stab = settings.get("stability_speeds")
    return {
        "design": settings.get("design") or control.design,
        "speeds": list(speeds) if speeds is not None else control.speeds.values(),
        "target_gamma": float(
            control.target_gamma
            if settings.get("target_gamma") is None
            else settings["target_gamma"]
        ),
        "gamma_factor": float(
            control.gamma_factor
            if settings.get("gamma_factor") is None
            else settings["gamma_factor"]
        ),
        "order": control.order if settings.get("order") is None else settings["order"],
        "model": settings.get("model") or DEFAULT_MODEL,
        "stability_speeds": list(stab) if stab is not None else session.analysis.speeds.values(),
    }


def design_problems(session: Session, settings: Mapping[str, Any]) -> list[Problem]:
    """Problems that would stop the design of a valid session (cheap checks only)."""
    from core.control import robust

    resolved = resolve_settings(session, settings)
    problems: list[Problem] = []
    if session.aero.theory != "thin-aerofoil":
        problems.append(
            Problem(
                "aero.theory",
                "the robust design needs thin-aerofoil theory (the flap loads come from "
                f"it), got {session.aero.theory!r}",
            )
        )
    try:
        request = robust.design_request(
            session,
            design=resolved["design"],
            gamma_factor=resolved["gamma_factor"],
            order=resolved["order"],
        )
        robust.resolve_speeds(session, resolved["speeds"])
        if request.design in ("fe", "diagonal"):
            from core.plant import flapped_elements

            flapped_elements(session, request.flaps)
    except InputError as exc:
        problems.extend(exc.problems)
    return problems


def point_fingerprint(session: Session, resolved: Mapping[str, Any]) -> str:
    """Short hash of everything a point's result depends on.

    The session parameters (`Session.params_dict`: no name, no results) and
    the resolved settings, with `STUDY_FORMAT`.  Two points with the same
    fingerprint give the same record, whatever study they belong to.
    """
    payload = {"format": STUDY_FORMAT, "params": session.params_dict(), "settings": resolved}
    return hashlib.sha256(_canonical(payload).encode()).hexdigest()[:16]


def _raw_fingerprint(data: Any, settings: Any) -> str:
    try:
        text = _canonical({"format": STUDY_FORMAT, "data": data, "settings": settings})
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
    return hashlib.sha256(_canonical(payload).encode()).hexdigest()[:16]


# --------------------------------------------------------------------------
# One point
# --------------------------------------------------------------------------


@functools.lru_cache(maxsize=1)
def engine_version() -> str:
    """``<flaptui version>+<hash of the engine sources>``: equal wherever the same code runs."""
    try:
        from importlib.metadata import PackageNotFoundError, version

        try:
            release = version("flaptui")
        except PackageNotFoundError:
            release = "source"
    except ImportError:  # pragma: no cover
        release = "source"
    digest = hashlib.sha256()
    engine = Path(__file__).resolve().parents[1]
    for path in sorted(engine.rglob("*.py")):
        digest.update(path.relative_to(engine).as_posix().encode())
        digest.update(path.read_bytes())
    return f"{release}+{digest.hexdigest()[:12]}"


@functools.lru_cache(maxsize=16)
def _openblas_library(path: str) -> tuple[Any, Any] | None:
    """``(get, set)`` thread functions of one OpenBLAS shared library, if it has them."""
    try:
        lib = ctypes.CDLL(path)
    except OSError:
        return None
    for prefix in ("scipy_openblas", "openblas"):
        for suffix in ("64_", ""):
            get = getattr(lib, f"{prefix}_get_num_threads{suffix}", None)
            put = getattr(lib, f"{prefix}_set_num_threads{suffix}", None)
            if get is not None and put is not None:
                get.restype = ctypes.c_int
                put.argtypes = [ctypes.c_int]
                return get, put
    return None


def _openblas_controls() -> list[tuple[Any, Any]]:
    """``(get, set)`` of every OpenBLAS loaded in this process now (Linux: /proc/self/maps)."""
    try:
        with open("/proc/self/maps", encoding="utf-8") as maps:
            paths = {line.split()[-1] for line in maps if "openblas" in line.lower()}
    except OSError:
        return []
    found = []
    for path in sorted(paths):
        if os.path.basename(path).startswith("lib"):
            control = _openblas_library(path)
            if control is not None:
                found.append(control)
    return found


def current_blas_threads() -> int | None:
    """The largest thread count of the OpenBLAS libraries loaded (``None``: none found)."""
    counts = []
    for get, _ in _openblas_controls():
        with contextlib.suppress(Exception):
            counts.append(int(get()))
    return max(counts, default=None)


@contextlib.contextmanager
def blas_threads(count: int = 1) -> Iterator[None]:
    """Limit BLAS to ``count`` threads for the block.

    Sets `BLAS_ENV`'s variables (read by a BLAS loaded later in this process
    and by child processes) and, through ``ctypes``, the thread count of every
    OpenBLAS already loaded (numpy's and scipy's), restored on exit.  Best
    effort: MKL or a library without these entry points keeps its own
    setting, so start workers with ``OPENBLAS_NUM_THREADS=1`` etc. anyway
    (``docs/studies.md``).  See `current_blas_threads`.
    """
    for name in BLAS_ENV:
        os.environ[name] = str(count)
    controls = _openblas_controls()
    before: list[int | None] = []
    for get, put in controls:
        try:
            before.append(get())
            put(count)
        except Exception:  # pragma: no cover - foreign library
            before.append(None)
    try:
        yield
    finally:
        for (_, put), previous in zip(controls, before, strict=True):
            if previous is not None and previous != count:
                with contextlib.suppress(Exception):
                    put(previous)


def target_speed(
    speeds: Sequence[float], gamma: Sequence[float | None], target: float
) -> tuple[float | None, str, str]:
    """Highest wind speed up to which ``gamma <= target``: ``(speed, kind, note)``.

    The layout rule of `core.control.robust.limit_speed` (read upward from the lowest
    speed; the last speed before gamma first exceeds the target or has no
    stabilising controller; a crossing to a finite gamma is interpolated
    linearly).  ``kind``: ``"interpolated"``, ``"last-speed"`` (the next speed
    has no stabilising controller), ``"whole-range"`` (met at every speed:
    the true limit is at least the last speed) or ``"none"`` (speed ``None``:
    the lowest speed already fails).
    """
    from core.control import limit_speed

    pairs = sorted(zip(speeds, gamma, strict=True), key=lambda p: p[0])
    if not pairs:
        return None, "none", "no speeds"
    return limit_speed([p[0] for p in pairs], [_finite(p[1]) for p in pairs], float(target))


def _blank_record(params: Mapping[str, Any] | None) -> dict[str, Any]:
    return {
        "fingerprint": None,
        "params": dict(params or {}),
        "status": "failed",
        "error": None,
        "error_kind": None,
        "flutter": None,
        "divergence": None,
        "speeds": [],
        "gamma": [],
        "gamma_min": [],
        "target_gamma": None,
        "target_speed": None,
        "target_kind": None,
        "target_note": None,
        "settings": None,
        "timings": {},
        "worker": f"{socket.gethostname()}:{os.getpid()}",
        "blas_threads": None,
        "engine": engine_version(),
    }


def _error_text(exc: BaseException) -> str:
    """The message of an engine error; other exceptions with their type."""
    text = str(exc).strip()
    if isinstance(exc, InputError | NumericalError) and text:
        return text
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _kind(exc: BaseException) -> str:
    if isinstance(exc, InputError):
        return "input"
    if isinstance(exc, NumericalError):
        return "numerical"
    return "error"


def run_point(
    data: Mapping[str, Any],
    settings: Mapping[str, Any] | None = None,
    *,
    params: Mapping[str, Any] | None = None,
    cancel: threading.Event | None = None,
) -> dict[str, Any]:
    """Run one grid point: open-loop stability and robust design of a session.

    A pure function of plain data, safe to ship to a Dask worker: it
    validates ``data``, limits BLAS to one thread (`blas_threads`), runs
    `core.stability.run_stability` (``settings["model"]``, default the bridge
    ``"fe"``; ``cross_check=False``) over ``stability_speeds`` (default
    ``analysis.speeds``) for the first flutter and divergence speeds, and
    `core.control.robust.robust_sweep` (``design``, ``speeds``, ``gamma_factor``,
    ``order``; defaults from ``control``) for the robustness index against the
    wind speed, and reads `target_speed` at ``target_gamma``.

    Parameters
    ----------
    data
        The session as plain data.
    settings
        Study settings (`normalize_settings`); ``None`` for the session's own.
    params
        The varied keys of this point, echoed in the record.
    cancel
        Passed to the computations (in-process runs only); when set, the
        `Cancelled` exception propagates instead of a record.

    Returns
    -------
    dict
        ``fingerprint`` (`point_fingerprint`), ``params``, ``status`` (``"ok"``
        or ``"failed"``), ``error`` (text or ``None``), ``error_kind`` (one of
        `FAILURE_KINDS` or ``None``), ``flutter``, ``divergence`` (m/s or
        ``None``: none found in the sweep), ``speeds`` (m/s), ``gamma`` (the
        implemented controller's index per speed, ``None``: no stabilising
        controller), ``gamma_min``, ``target_gamma``, ``target_speed`` (m/s or
        ``None``), ``target_kind``, ``target_note``, ``settings`` (resolved),
        ``timings`` (s), ``worker`` (host:pid), ``blas_threads``, ``engine``.
        Every exception but `Cancelled` becomes a failed record; a stage that
        fails does not stop the other (the stability values survive a failed
        design).
    """
    clock = time.perf_counter()
    record = _blank_record(params)
    errors: list[tuple[str, BaseException]] = []
    with blas_threads(1):
        try:
            session = validate(data)
            resolved = resolve_settings(session, normalize_settings(settings))
            record["fingerprint"] = point_fingerprint(session, resolved)
            record["settings"] = {k: v for k, v in resolved.items() if "speeds" not in k}
            sweep = resolved["stability_speeds"]
            record["settings"]["stability_speeds"] = {
                "start": sweep[0],
                "stop": sweep[-1],
                "count": len(sweep),
            }
            record["target_gamma"] = resolved["target_gamma"]
            problems = design_problems(session, resolved)
        except Cancelled:
            raise
        except Exception as exc:
            record["fingerprint"] = record["fingerprint"] or _raw_fingerprint(data, settings)
            errors.append(("", exc))
            session = None
        if session is not None:
            stage = time.perf_counter()
            try:
                _stability(record, session, resolved, cancel)
            except Cancelled:
                raise
            except Exception as exc:
                errors.append(("stability", exc))
            record["timings"]["stability_s"] = round(time.perf_counter() - stage, 4)
            stage = time.perf_counter()
            try:
                if problems:
                    raise InputError(problems)
                _robust(record, session, resolved, cancel)
            except Cancelled:
                raise
            except Exception as exc:
                errors.append(("design", exc))
            record["timings"]["design_s"] = round(time.perf_counter() - stage, 4)
        record["blas_threads"] = current_blas_threads()
    if errors:
        record["status"] = "failed"
        record["error_kind"] = _kind(errors[0][1])
        record["error"] = "; ".join(
            f"{stage}: {_error_text(exc)}" if stage else _error_text(exc) for stage, exc in errors
        )
        unexpected = [exc for _, exc in errors if _kind(exc) == "error"]
        if unexpected:
            trace = "".join(traceback.format_exception(unexpected[0]))
            record["traceback"] = trace[-2000:]
    else:
        record["status"] = "ok"
    record["timings"]["total_s"] = round(time.perf_counter() - clock, 4)
    return record


def _stability(
    record: dict[str, Any],
    session: Session,
    resolved: Mapping[str, Any],
    cancel: threading.Event | None,
) -> None:
    from core.stability import run_stability

    result = run_stability(
        session,
        model=resolved["model"],
        speeds=resolved["stability_speeds"],
        cancel=cancel,
        cross_check=False,
    )
    for kind in ("flutter", "divergence"):
        critical = result.first(kind)
        record[kind] = None if critical is None else _finite(critical.speed)


def _robust(
    record: dict[str, Any],
    session: Session,
    resolved: Mapping[str, Any],
    cancel: threading.Event | None,
) -> None:
    from core.control import robust_sweep

    result = robust_sweep(
        session,
        design=resolved["design"],
        speeds=resolved["speeds"],
        gamma_factor=resolved["gamma_factor"],
        order=0 if resolved["order"] is None else resolved["order"],
        cancel=cancel,
    )
    speeds = [float(u) for u in result.speeds]
    gamma = [_finite(g) for g in result.effective_gamma]
    record["speeds"] = speeds
    record["gamma"] = gamma
    record["gamma_min"] = [_finite(g) for g in result.gamma_min]
    limit, kind, note = target_speed(speeds, gamma, resolved["target_gamma"])
    record["target_speed"] = limit
    record["target_kind"] = kind
    record["target_note"] = note
    if gamma and all(g is None for g in gamma):
        raise NumericalError(
            f"no stabilising controller at any speed ({speeds[0]:g}-{speeds[-1]:g} m/s)"
        )


# --------------------------------------------------------------------------
# The results file
# --------------------------------------------------------------------------


def local_cluster(workers: int, *, processes: bool = True) -> Any:
    """A Dask LocalCluster on loopback: `workers` single-threaded workers, BLAS limited.

    ``processes=False`` gives thread workers in this process (for a caller that
    cannot fork, like the Textual app; LAPACK releases the GIL).
    """
    from distributed import LocalCluster

    if not processes:  # in-process workers talk over inproc://, no network at all
        return LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=False, dashboard_address=None
        )
    return LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=logging.CRITICAL,
        env=dict(BLAS_ENV),
    )


def default_results_path(session_path: str | os.PathLike[str]) -> Path:
    """``<session stem>.study.jsonl`` next to the session file.

    A bundled session (``great-belt``) lives inside the installed package,
    which may not be writable: its results go to the current folder instead.
    """
    from core.session import bundled_folder

    path = Path(session_path)
    folder = path.parent
    try:
        if folder.resolve() == bundled_folder().resolve():
            folder = Path.cwd()
    except OSError:
        pass
    return folder / f"{path.stem}.study.jsonl"


def record_line(record: Mapping[str, Any]) -> bytes:
    """One record as one line of JSON (no NaN), newline-terminated."""
    return (json.dumps(record, allow_nan=False, separators=(",", ":")) + "\n").encode()


def append_record(fd: int, record: Mapping[str, Any]) -> None:
    """Append one record to a results file opened with ``O_APPEND``, then fsync.

    The whole line goes in one ``os.write`` (the rest, in the rare case of a
    short write, in further writes); a crash mid-line leaves a truncated last
    line, which `read_records` ignores and a resume cuts off.
    """
    data = record_line(record)
    written = os.write(fd, data)
    while written < len(data):  # short write (disk full, signal): finish the line
        written += os.write(fd, data[written:])
    os.fsync(fd)


def read_records(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Every complete record of a results file, in file order.

    A missing file has no records.  A truncated last line (no newline: the
    writer was killed mid-write) and any line that is not a JSON object are
    skipped.  Several records may share a fingerprint (a retried point); see
    `latest_records`.
    """
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        return []
    lines = raw.split(b"\n")
    if lines and lines[-1] != b"":
        lines = lines[:-1]  # no newline at the end: an interrupted write
    out = []
    for line in lines:
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except (UnicodeDecodeError, ValueError):
            log.warning("%s: skipped a line that is not JSON", path)
            continue
        if isinstance(record, dict):
            out.append(record)
    return out


def latest_records(records: Iterable[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """The last record of each fingerprint (file order): a retry replaces a failure."""
    out: dict[str, dict[str, Any]] = {}
    for record in records:
        fp = record.get("fingerprint")
        if isinstance(fp, str):
            out[fp] = dict(record)
    return out


def is_final(record: Mapping[str, Any], *, retry_failed: bool = False) -> bool:
    """Whether a resume keeps this record (ok, or failed for a reason of the point)."""
    if record.get("status") == "ok":
        return True
    if record.get("status") != "failed" or retry_failed:
        return False
    return record.get("error_kind") not in RETRY_KINDS


class ResultsFile:
    """A results file held open for appending, locked against a second study."""

    def __init__(self, path: str | os.PathLike[str], *, fresh: bool):
        """Open and lock ``path``; a ``fresh`` file is emptied by `begin`, not here.

        So a study that fails before it starts (an unreachable scheduler)
        leaves the previous results in place.
        """
        self.path = Path(path)
        self.fresh = fresh
        if self.path.is_dir():
            raise InputError(f"{self.path}: is a directory")
        if not self.path.parent.is_dir():
            raise InputError(f"{self.path.parent}: no such folder")
        self.fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            self._lock()
            if not fresh:
                self._cut_partial_line()
                os.fsync(self.fd)
        except BaseException:
            os.close(self.fd)
            raise

    def begin(self) -> None:
        """Empty a fresh file (once), just before the first point runs."""
        if self.fresh:
            os.ftruncate(self.fd, 0)
            os.fsync(self.fd)
            self.fresh = False

    def _lock(self) -> None:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise InputError(
                f"{self.path}: in use by another running study (use another --out)"
            ) from None

    def _cut_partial_line(self) -> None:
        """Drop an unterminated last line so the next record starts on its own line."""
        size = os.fstat(self.fd).st_size
        if size == 0:
            return
        with open(self.path, "rb") as handle:
            end = size
            while end > 0:
                start = max(0, end - 65536)
                handle.seek(start)
                chunk = handle.read(end - start)
                if start + len(chunk) == size and chunk.endswith(b"\n"):
                    return
                cut = chunk.rfind(b"\n")
                if cut >= 0:
                    os.ftruncate(self.fd, start + cut + 1)
                    return
                end = start
        os.ftruncate(self.fd, 0)

    def append(self, record: Mapping[str, Any]) -> None:
        self.begin()
        append_record(self.fd, record)

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)  # releases the lock
            self.fd = -1

    def __enter__(self) -> ResultsFile:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --------------------------------------------------------------------------
# The study
# --------------------------------------------------------------------------


@dataclass
class StudyResult:
    """A study's records (`run_study`, `load_study`).

    Attributes
    ----------
    points : list of dict
        One record per grid point that has one, in grid order, each with its
        ``index`` and ``params`` in this grid (see `run_point`).
    varied : list of str
        The varied keys, in ``--vary`` order.
    fingerprint : str
        `study_fingerprint`.
    total : int
        Grid points.
    pending : list of dict
        ``params`` of the points without a record (cancelled study).
    reused : int
        Records taken from the results file (resume).
    cancelled : bool
        The run stopped on ``cancel`` before every point was done.
    """

    points: list[dict[str, Any]]
    varied: list[str]
    fingerprint: str
    total: int
    settings: dict[str, Any]
    results_file: str | None = None
    pending: list[dict[str, Any]] = field(default_factory=list)
    reused: int = 0
    computed: int = 0
    cancelled: bool = False
    elapsed_s: float = 0.0
    mode: str = "direct"
    scheduler: str | None = None
    workers: int = 0
    notes: list[str] = field(default_factory=list)

    @property
    def done(self) -> int:
        return len(self.points)

    @property
    def failed(self) -> int:
        return sum(1 for p in self.points if p.get("status") != "ok")

    @property
    def complete(self) -> bool:
        return not self.pending

    def to_dict(self) -> dict[str, Any]:
        return {
            "points": self.points,
            "varied": self.varied,
            "fingerprint": self.fingerprint,
            "total": self.total,
            "done": self.done,
            "failed": self.failed,
            "complete": self.complete,
            "cancelled": self.cancelled,
            "pending": self.pending,
            "reused": self.reused,
            "computed": self.computed,
            "settings": self.settings,
            "results_file": self.results_file,
            "elapsed_s": round(self.elapsed_s, 3),
            "mode": self.mode,
            "scheduler": self.scheduler,
            "workers": self.workers,
            "notes": self.notes,
        }


@dataclass
class StudyPlan:
    """A checked study: its points, settings and fingerprints (`plan_study`)."""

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


def _placed(record: Mapping[str, Any], point: Point) -> dict[str, Any]:
    """A record with its position in this grid (a reused record may come from another)."""
    rest = {k: v for k, v in record.items() if k not in ("index", "params")}
    return {"index": point.index, "params": dict(point.params), **rest}


def load_study(
    base_data: Mapping[str, Any],
    varies: Iterable[str | tuple[str, Sequence[Any]]],
    settings: Mapping[str, Any] | None = None,
    *,
    out_path: str | os.PathLike[str],
) -> StudyResult:
    """The records a results file holds for a study, running nothing."""
    start = time.perf_counter()
    plan = plan_study(base_data, varies, settings)
    known = latest_records(read_records(out_path))
    result = StudyResult(
        points=[],
        varied=plan.varied,
        fingerprint=plan.fingerprint,
        total=len(plan.points),
        settings=plan.settings,
        results_file=str(out_path),
        mode="file",
    )
    for point, fp in zip(plan.points, plan.fingerprints, strict=True):
        if fp in known:
            result.points.append(_placed(known[fp], point))
        else:
            result.pending.append(dict(point.params))
    result.reused = len(result.points)
    result.elapsed_s = time.perf_counter() - start
    return result


def _worker_failure(point: Point, fingerprint: str, reason: str) -> dict[str, Any]:
    record = _blank_record(point.params)
    record.update(
        fingerprint=fingerprint,
        status="failed",
        error=reason,
        error_kind="worker",
        worker=None,
    )
    return record


def run_study(
    base_data: Mapping[str, Any],
    varies: Iterable[str | tuple[str, Sequence[Any]]],
    settings: Mapping[str, Any] | None = None,
    *,
    out_path: str | os.PathLike[str],
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    retry_failed: bool = False,
    direct: bool = False,
    client: Any = None,
    progress: StudyProgress | None = None,
    cancel: threading.Event | None = None,
    task: Callable[..., dict[str, Any]] | None = None,
) -> StudyResult:
    """Run every point of a study and append its record to ``out_path``.

    Parameters
    ----------
    base_data
        The base session as plain data (stored results are ignored).
    varies
        ``--vary`` texts or ``(key, values)`` pairs (`parse_vary`).
    settings
        Study settings (`normalize_settings`): ``design``, ``speeds``,
        ``target_gamma``, ``gamma_factor``, ``order``, ``model``,
        ``stability_speeds``.
    out_path
        The results file (`default_results_path` gives the usual one): one JSON
        record per line, appended and fsynced as each point finishes.
        Without ``resume`` it is emptied first.
    workers
        Worker processes of the local Dask cluster (one thread each, BLAS
        limited to one thread); default ``os.cpu_count()``.
    scheduler
        Address of an existing Dask scheduler (``tcp://host:8786``); default
        ``$DASK_SCHEDULER_ADDRESS``; when neither is given a local cluster is
        started (and closed at the end).  Not together with ``workers``.
    resume
        Keep the records already in ``out_path`` whose fingerprint matches a
        point (ok, or failed for a reason of the point itself) and run only
        the others.  Points whose worker died are run again.
    retry_failed
        With ``resume``, also run again the points that failed.
    direct
        Run the points one after another in this process, no Dask (the
        reference of the tests and the benchmark baseline).
    client
        An existing ``distributed.Client`` to use (left open).
    progress
        ``progress(done, running, failed, total)`` whenever a count changes.
    cancel
        When set (ctrl-c), pending points are cancelled, the cluster is
        closed and the records done so far are returned (``cancelled=True``).
    task
        The function run per point, ``task(data, settings, params=...)``;
        default `run_point` (tests substitute one that kills its worker).

    Returns
    -------
    StudyResult

    Raises
    ------
    InputError
        Bad variations or settings, every invalid point listed (nothing has
        run), an unreachable scheduler, workers that cannot import flaptui's
        engine, or a results file in use by another study.
    """
    clock = time.perf_counter()
    if workers is not None and (scheduler is not None or client is not None):
        raise InputError(Problem("--workers", "give --workers or --scheduler, not both"))
    if workers is not None and (isinstance(workers, bool) or int(workers) < 1):
        raise InputError(Problem("--workers", f"must be >= 1, got {workers!r}"))
    plan = plan_study(base_data, varies, settings)
    total = len(plan.points)
    result = StudyResult(
        points=[],
        varied=plan.varied,
        fingerprint=plan.fingerprint,
        total=total,
        settings=plan.settings,
        results_file=str(out_path),
        mode="direct" if direct else "dask",
    )
    by_index: dict[int, dict[str, Any]] = {}
    with ResultsFile(out_path, fresh=not resume) as results:
        todo: list[tuple[Point, str]] = []
        known = latest_records(read_records(out_path)) if resume else {}
        for point, fp in zip(plan.points, plan.fingerprints, strict=True):
            record = known.get(fp)
            if record is not None and is_final(record, retry_failed=retry_failed):
                by_index[point.index] = _placed(record, point)
            else:
                todo.append((point, fp))
        result.reused = len(by_index)
        counts = _Counts(total, progress)
        counts.done = len(by_index)
        counts.failed = sum(1 for r in by_index.values() if r.get("status") != "ok")
        counts.report()

        def accept(point: Point, record: dict[str, Any], fp: str) -> None:
            if record.get("fingerprint") != fp:  # a worker with other code: key by the request
                record = {**record, "worker_fingerprint": record.get("fingerprint")}
                record["fingerprint"] = fp
            placed = _placed(record, point)
            results.append(placed)
            by_index[point.index] = placed
            result.computed += 1
            counts.done += 1
            counts.failed += placed.get("status") != "ok"

        if todo and direct:
            results.begin()
            _run_direct(todo, plan.settings, accept, counts, cancel, task or run_point)
        elif todo:
            _run_dask(
                todo,
                plan.settings,
                accept,
                results.begin,
                counts,
                cancel,
                task or run_point,
                result,
                workers=workers,
                scheduler=scheduler,
                client=client,
            )
    result.points = [by_index[i] for i in sorted(by_index)]
    result.pending = [dict(p.params) for p in plan.points if p.index not in by_index]
    result.cancelled = bool(result.pending) and cancel is not None and cancel.is_set()
    result.elapsed_s = time.perf_counter() - clock
    return result


class _Counts:
    """The progress counts, reported when they change."""

    def __init__(self, total: int, progress: StudyProgress | None):
        self.total = total
        self.progress = progress
        self.done = 0
        self.failed = 0
        self.running = 0
        self._last: tuple[int, int, int, int] | None = None

    def report(self) -> None:
        now = (self.done, self.running, self.failed, self.total)
        if self.progress is not None and now != self._last:
            self._last = now
            self.progress(*now)


def _run_direct(
    todo: list[tuple[Point, str]],
    settings: dict[str, Any],
    accept: Callable[[Point, dict[str, Any], str], None],
    counts: _Counts,
    cancel: threading.Event | None,
    task: Callable[..., dict[str, Any]],
) -> None:
    for point, fp in todo:
        if cancel is not None and cancel.is_set():
            return
        counts.running = 1
        counts.report()
        try:
            if task is run_point:
                record = run_point(point.data, settings, params=point.params, cancel=cancel)
            else:
                record = task(point.data, settings, params=point.params)
        except Cancelled:
            counts.running = 0
            counts.report()
            return
        counts.running = 0
        accept(point, record, fp)
        counts.report()


def _call(
    task: Callable[..., dict[str, Any]],
    data: dict[str, Any],
    settings: dict[str, Any],
    params: dict[str, Any],
) -> dict[str, Any]:
    """What a Dask task runs: ``task(data, settings, params=params)``."""
    return task(data, settings, params=params)


def _ignore_sigint() -> None:
    """In a local worker: ctrl-c at the terminal is the study's to handle, not the worker's."""
    import signal

    with contextlib.suppress(ValueError):  # not the main thread
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def worker_info() -> dict[str, Any]:
    """What a worker reports before a study: engine version, BLAS settings, process."""
    return {
        "engine": engine_version(),
        "blas_env": {name: os.environ.get(name) for name in BLAS_ENV},
        "host": socket.gethostname(),
        "pid": os.getpid(),
    }


def _connect(
    workers: int | None, scheduler: str | None, client: Any, result: StudyResult
) -> tuple[Any, contextlib.ExitStack]:
    """A Dask client (and what to close): given, remote or a new local cluster."""
    import dask
    from distributed import Client

    stack = contextlib.ExitStack()
    if client is not None:
        result.scheduler = getattr(client.scheduler, "address", None)
        return client, stack
    address = (
        scheduler
        or os.environ.get("DASK_SCHEDULER_ADDRESS")
        or dask.config.get("scheduler-address", None)
    )
    if address and workers is None:
        try:
            remote = Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise InputError(
                Problem("--scheduler", f"cannot connect to {address}: {exc}")
            ) from None
        stack.callback(remote.close)
        result.scheduler = address
        return remote, stack
    n = int(workers or os.cpu_count() or 1)
    try:
        cluster = local_cluster(n)
        stack.callback(cluster.close)
        local = Client(cluster, set_as_default=False)
        stack.callback(local.close)
    except BaseException:
        stack.close()
        raise
    with contextlib.suppress(Exception):
        local.run(_ignore_sigint)
    result.scheduler = cluster.scheduler_address
    return local, stack


def _wait_for_workers(client: Any, cancel: threading.Event | None) -> None:
    """Wait up to `WORKER_WAIT` seconds for a scheduler to have a worker."""
    deadline = time.monotonic() + WORKER_WAIT
    while not client.nthreads():
        if cancel is not None and cancel.is_set():
            return
        if time.monotonic() > deadline:
            raise InputError(
                Problem(
                    "--scheduler",
                    f"{client.scheduler.address} has no workers (waited {WORKER_WAIT:g} s); "
                    "start some with `dask worker ADDRESS --nthreads 1`",
                )
            )
        time.sleep(0.2)


def _check_workers(client: Any, result: StudyResult) -> None:
    """Workers must import this engine; different versions are noted."""
    try:
        info = client.run(worker_info)
    except Exception as exc:
        raise InputError(
            Problem(
                "--scheduler",
                "the workers cannot run flaptui's engine (install flaptui, the same "
                f"version, on every worker): {_error_text(exc)}",
            )
        ) from None
    result.workers = sum(client.nthreads().values()) if info else 0
    mine = engine_version()
    other = sorted({w["engine"] for w in info.values() if w.get("engine") != mine})
    if other:
        result.notes.append(
            f"workers run another engine version ({', '.join(other)}; here {mine}): "
            "install the same flaptui everywhere"
        )
    threaded = sorted(
        addr for addr, w in info.items() if w["blas_env"].get("OPENBLAS_NUM_THREADS") != "1"
    )
    if threaded:
        result.notes.append(
            f"{len(threaded)} worker(s) without OPENBLAS_NUM_THREADS=1; run_point limits "
            "OpenBLAS itself, but start workers with it set (docs/studies.md)"
        )


def _run_dask(
    todo: list[tuple[Point, str]],
    settings: dict[str, Any],
    accept: Callable[[Point, dict[str, Any], str], None],
    begin: Callable[[], None],
    counts: _Counts,
    cancel: threading.Event | None,
    task: Callable[..., dict[str, Any]],
    result: StudyResult,
    *,
    workers: int | None,
    scheduler: str | None,
    client: Any,
) -> None:
    from concurrent.futures import CancelledError

    from distributed import KilledWorker, as_completed

    if cancel is not None and cancel.is_set():
        return
    dask_client, stack = _connect(workers, scheduler, client, result)
    with stack:
        _wait_for_workers(dask_client, cancel)
        if cancel is not None and cancel.is_set():
            return
        _check_workers(dask_client, result)
        begin()
        token = os.urandom(4).hex()
        futures = dask_client.map(
            _call,
            [task] * len(todo),
            [point.data for point, _ in todo],
            [settings] * len(todo),
            [point.params for point, _ in todo],
            key=[f"flaptui-point-{point.index}-{fp}-{token}" for point, fp in todo],
        )
        pending: dict[Any, tuple[Point, str]] = dict(zip(futures, todo, strict=True))
        threads_at = 0.0
        threads = max(result.workers, 1)
        waiting = as_completed(list(pending), loop=dask_client.loop)
        try:
            while pending:
                if cancel is not None and cancel.is_set():
                    break
                batch = waiting.next_batch(block=False)
                if not batch:
                    now = time.monotonic()
                    if now - threads_at > 1.0:
                        threads_at = now
                        with contextlib.suppress(Exception):
                            threads = max(sum(dask_client.nthreads().values()), 1)
                    counts.running = min(len(pending), threads)
                    counts.report()
                    time.sleep(0.05)
                    continue
                for future in batch:
                    point, fp = pending.pop(future)
                    if cancel is not None and cancel.is_set() and future.status != "finished":
                        continue  # stopped by us: not a failure of the point
                    try:
                        record = future.result()
                    except KilledWorker as exc:
                        record = _worker_failure(point, fp, f"worker died: {exc}")
                    except CancelledError as exc:
                        reason = f"cancelled by the scheduler (worker or scheduler lost): {exc}"
                        record = _worker_failure(point, fp, reason)
                    except Exception as exc:
                        record = _worker_failure(point, fp, _error_text(exc))
                        record["error_kind"] = "error"
                    if not isinstance(record, dict):
                        record = _worker_failure(point, fp, f"task returned {type(record)}")
                        record["error_kind"] = "error"
                    counts.running = min(len(pending), threads)
                    accept(point, record, fp)
                    counts.report()
        finally:
            if pending:
                with contextlib.suppress(Exception):
                    dask_client.cancel(list(pending), force=True)
            counts.running = 0
            counts.report()


__all__ = [
    "BLAS_ENV",
    "FAILURE_KINDS",
    "MAX_POINTS",
    "MAX_VALUES",
    "RETRY_KINDS",
    "SETTINGS",
    "STUDY_FORMAT",
    "GridProblem",
    "Point",
    "ResultsFile",
    "StudyPlan",
    "StudyProgress",
    "StudyResult",
    "append_record",
    "blas_threads",
    "check_grid",
    "current_blas_threads",
    "default_results_path",
    "design_problems",
    "engine_version",
    "expand_grid",
    "grid_error",
    "is_final",
    "latest_records",
    "load_study",
    "normalize_settings",
    "parse_vary",
    "plan_study",
    "point_fingerprint",
    "read_records",
    "record_line",
    "resolve_settings",
    "run_point",
    "run_study",
    "study_fingerprint",
    "target_speed",
    "vary_spec",
    "worker_info",
]
