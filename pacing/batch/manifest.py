"""Batch manifests: a TOML file that lists cases, or products of courses x riders x methods x options.

A manifest (paths are relative to the manifest's folder)::

    [batch]
    name = "squad"              # optional label
    chunk_size = 10             # optional: cases per worker task (default 10)

    [[product]]                 # every combination of the lists below
    courses = ["../tracks/ecmi2009-proxy.csv", {path = "hilly.gpx", segment_length_m = 200}]
    riders = ["ecmi2009", "riders/anna.toml", {preset = "ecmi2009", cp_w = 400, name = "ben"}]
    methods = ["constant", "nlp"]

    [product.sweep]             # applied to every rider of the product
    cp_w = {start = 300, stop = 450, step = 10}   # stop included: 16 values
    mass_kg = [70, 75, 80]                        # or a list, or one number, or {start, stop, num}

    [product.options]           # solver options per method; a list of tables multiplies the cases
    nlp = {tol = 1e-8}

    [product.model]             # the physics (default: the manifest's [model], else the report's);
    preset = "realistic"        # a list of tables multiplies the cases
    wind_speed_ms = 4.0
    wind_from_deg = 270.0

    [[case]]                    # one case, listed explicitly
    course = "../tracks/ecmi2009-proxy.csv"
    rider = {preset = "ecmi2009", mass_kg = 72}
    method = "heuristic"
    options = {loops = 20, rng = 2009}
    model = {preset = "report", efficiency = 0.976}

    [model]                     # optional: the model of every product and case that names none
    preset = "report"

Two kinds of error.  A manifest whose *shape* is wrong (TOML syntax, an
unknown key, a sweep without a step, an unknown method, option or model
field, an option or model value out of its bounds) raises `InputError`
with one line naming the manifest and the table: nothing runs.  Options
and model fields are those of the dataclasses (`pacing.solvers.OPTIONS`,
`pacing.model.Model`), checked by their own rules; a manifest adds only
the NLP's ``warm_start = "neighbour"`` (the default in a batch).  A case that cannot be solved although the
manifest is well formed (a course file that is missing or malformed, a
rider file that is missing, a rider whose critical power is above its
maximum power) becomes an error row of the results table and the batch
goes on.

Every case gets a stable id, the first 12 hex digits of the SHA-256 of
its inputs: the course (path as written, the file's SHA-256 and the
reading options), the rider's resolved parameters, the model, the method
and the options.  A rerun of the same manifest computes the same ids and so
recognises the cases that are already finished; editing a course file or
a rider changes the ids of the affected cases only.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path

from .. import limits
from ..errors import InputError
from ..io import read_bytes, read_toml
from ..cleaning import CourseOptions
from ..model import make_model
from ..rider import Rider, resolve_rider
from ..solvers import METHODS, OPTIONS

#: Numeric rider fields a manifest may set or sweep.
RIDER_FIELDS = tuple(f.name for f in fields(Rider) if f.name != "name")
#: Options of `pacing.io.read_course` a course table may give.
COURSE_OPTIONS = tuple(k for k in CourseOptions.specs() if k != "grade_method")
#: A batch's own warm start of an NLP case: the plan of the case before it in its chunk.
NEIGHBOUR = "neighbour"
DEFAULT_CHUNK_SIZE = 10
#: A guard against a sweep with a typo (step 0.001 instead of 10).
MAX_CASES = limits.MAX_CASES
ID_LENGTH = 12


@dataclass(frozen=True)
class CourseSpec:
    """A course as the manifest names it: the path as written, resolved, and read options."""

    label: str
    path: Path
    options: tuple = ()

    def read(self):
        from ..io import read_course

        return read_course(self.path, **dict(self.options))


@dataclass
class Case:
    """One case of a batch: course, rider, method and options.

    `rider` holds the rider's fields (None when the rider could not be
    resolved); `error` says why the case cannot run (None if it can).
    """

    id: str
    source: str
    course: CourseSpec
    rider_label: str
    rider: dict | None
    method: str
    options: dict
    model: dict = field(default_factory=dict)
    error: str | None = None
    order: int = 0

    def group_key(self) -> tuple:
        """Cases with the same key share a built NLP and may warm-start from each other."""
        return (self.course, self.method, canonical(self.options), canonical(self.model))


@dataclass
class Manifest:
    path: Path
    name: str
    chunk_size: int
    cases: list[Case]
    courses: dict = field(default_factory=dict)  # CourseSpec -> Course or the error message (str)


def canonical(obj) -> str:
    """Compact JSON with sorted keys: the form every hash and the options column use."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"))


# ---------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------
def load_manifest(path: str | Path) -> Manifest:
    """Read, validate and expand a manifest; read each course once.

    Raises
    ------
    InputError
        One line naming the manifest and the table, for a manifest whose
        shape is wrong.
    """
    path = Path(path)
    data = read_toml(path, "manifest")
    return expand(data, path)


def expand(data: dict, path: str | Path = "manifest.toml") -> Manifest:
    """Expand a parsed manifest into cases with ids (see the module docstring)."""
    path = Path(path)
    base = path.parent
    where = str(path)
    _check_keys(data, {"batch", "product", "case", "model"}, where)
    default_model = _model(data["model"], f"{where}: [model]") if "model" in data else {}
    settings = _table(data.get("batch", {}), f"{where}: [batch]")
    _check_keys(settings, {"name", "chunk_size"}, f"{where}: [batch]")
    name = settings.get("name", path.stem)
    if not isinstance(name, str):
        raise InputError(f"{where}: [batch]: name must be a string, got {name!r}")
    chunk_size = settings.get("chunk_size", DEFAULT_CHUNK_SIZE)
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
        raise InputError(f"{where}: [batch]: chunk_size must be a positive integer, got {chunk_size!r}")

    specs = []  # (source, course spec, rider label, rider params | None, rider error, method, options)
    for i, prod in enumerate(_tables(data, "product", where), start=1):
        specs.extend(_expand_product(prod, f"{where}: product {i}", base, default_model))
        if len(specs) > MAX_CASES:
            raise InputError(f"{where}: more than {MAX_CASES} cases; check the sweeps")
    for i, case in enumerate(_tables(data, "case", where), start=1):
        specs.append(_expand_case(case, f"{where}: case {i}", base, default_model))
    if not specs:
        raise InputError(f"{where}: no cases; add [[product]] or [[case]] tables")
    if len(specs) > MAX_CASES:
        raise InputError(f"{where}: more than {MAX_CASES} cases; check the sweeps")

    courses, digests = {}, {}
    for spec in dict.fromkeys(s[1] for s in specs):
        courses[spec], digests[spec] = _read_course(spec)
    cases, seen = [], {}
    for order, (source, course, rider_label, rider, rider_error, method, options, model) in enumerate(specs):
        inputs = {"course": {"path": course.label, "sha256": digests[course], "options": dict(course.options)},
                  "rider": rider if rider is not None else {"unresolved": rider_label},
                  "model": model, "method": method, "options": options}
        case_id = hashlib.sha256(canonical(inputs).encode()).hexdigest()[:ID_LENGTH]
        if case_id in seen:
            raise InputError(f"{source}: the same case as {seen[case_id]} (same course, rider, method and options)")
        seen[case_id] = source
        error = rider_error
        if error is None and isinstance(courses[course], str):
            error = courses[course]
        cases.append(Case(id=case_id, source=source, course=course, rider_label=rider_label, rider=rider,
                          method=method, options=options, model=model, error=error, order=order))
    return Manifest(path=path, name=name, chunk_size=chunk_size, cases=cases, courses=courses)


def _read_course(spec: CourseSpec):
    """The course (or its error message) and the SHA-256 of the file's bytes."""
    try:  # within the file limit, never a device or a pipe without end (pacing.io.read_bytes)
        digest = hashlib.sha256(read_bytes(spec.path, gunzip=False)).hexdigest()
    except InputError:
        digest = "unreadable"
    try:
        return spec.read(), digest
    except InputError as exc:
        return str(exc), digest


# ---------------------------------------------------------------------------
# products and explicit cases
# ---------------------------------------------------------------------------
def _expand_product(prod, where: str, base: Path, default_model: dict) -> list:
    prod = _table(prod, where)
    _check_keys(prod, {"courses", "riders", "methods", "sweep", "options", "model"}, where)
    for key in ("courses", "riders", "methods"):
        if key not in prod:
            raise InputError(f"{where}: missing {key} (a list)")
    courses = [_course_spec(c, f"{where}: courses", base) for c in _list(prod["courses"], f"{where}: courses")]
    riders = [_rider_spec(r, f"{where}: riders", base) for r in _list(prod["riders"], f"{where}: riders")]
    methods = [_method(m, f"{where}: methods") for m in _list(prod["methods"], f"{where}: methods")]
    if len(set(methods)) != len(methods):
        raise InputError(f"{where}: methods lists a method twice")
    option_sets = _product_options(prod.get("options", {}), methods, f"{where}: options")
    models = _models(prod["model"], f"{where}: model") if "model" in prod else [default_model]
    sweep = _sweep(prod.get("sweep", {}), f"{where}: sweep")
    keys = list(sweep)
    count = len(courses) * len(riders) * sum(len(option_sets[m]) for m in methods) * len(models)
    for values in sweep.values():
        count *= len(values)
    if count > MAX_CASES:  # before the product is built
        raise InputError(f"{where}: {count} cases, more than the limit of {MAX_CASES}; check the sweeps")
    points = [dict(zip(keys, values)) for values in snake([sweep[k] for k in keys])]
    out = []
    for course in courses:
        for label, params, error in riders:
            for model in models:
                for method in methods:
                    for options in option_sets[method]:
                        for point in points:
                            r_label, r_params, r_error = _apply_sweep(label, params, error, point)
                            out.append((where, course, r_label, r_params, r_error, method, options, model))
    return out


def _expand_case(case, where: str, base: Path, default_model: dict):
    case = _table(case, where)
    _check_keys(case, {"course", "rider", "method", "options", "model"}, where)
    for key in ("course", "rider", "method"):
        if key not in case:
            raise InputError(f"{where}: missing {key}")
    course = _course_spec(case["course"], f"{where}: course", base)
    label, params, error = _rider_spec(case["rider"], f"{where}: rider", base)
    method = _method(case["method"], f"{where}: method")
    options = _options(case.get("options", {}), method, f"{where}: options")
    model = _model(case["model"], f"{where}: model") if "model" in case else default_model
    label, params, error = _apply_sweep(label, params, error, {})
    return (where, course, label, params, error, method, options, model)


def _model(value, where: str) -> dict:
    """A model table as written (``preset`` and fields), checked by `pacing.model.make_model`."""
    value = dict(_table(value, where))
    preset = value.pop("preset", "report")
    try:
        make_model(preset, **value)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    return {"preset": preset, **value} if (value or preset != "report") else {}


def _models(value, where: str) -> list[dict]:
    tables = value if isinstance(value, list) else [value]
    if not tables:
        raise InputError(f"{where}: a table or a non-empty list of tables")
    out = [_model(t, f"{where} {i}" if len(tables) > 1 else where) for i, t in enumerate(tables, start=1)]
    if len({canonical(m) for m in out}) != len(out):
        raise InputError(f"{where}: the same model listed twice")
    return out


def build_model(model: dict):
    """The `pacing.model.Model` of a case's model table."""
    values = dict(model)
    return make_model(values.pop("preset", "report"), **values)


def snake(axes: list[list]) -> list[tuple]:
    """The product of `axes` in serpentine (reflected Gray) order.

    Consecutive points differ in one coordinate by one step, so in a sweep
    every case has its neighbour just before it: the warm start is always
    from a neighbour, never from the far end of the previous row.
    """
    if not axes:
        return [()]
    inner = snake(axes[1:])
    out = []
    for i, value in enumerate(axes[0]):
        for rest in (inner if i % 2 == 0 else inner[::-1]):
            out.append((value,) + rest)
    return out


def _apply_sweep(label, params, error, point):
    """The rider of one sweep point: its fields, its name and whether it is valid."""
    suffix = ",".join(f"{k}={_fmt(v)}" for k, v in point.items())
    if params is None:  # named after the point too, so that each point is its own (error) case
        return (f"{label}[{suffix}]" if point else label), None, error
    params = dict(params, **{k: float(v) for k, v in point.items()})
    if point:
        params["name"] = f"{params['name']}[{suffix}]"
    try:
        Rider(**params)
    except InputError as exc:
        return params["name"], params, str(exc)
    return params["name"], params, None


def _fmt(x: float) -> str:
    return f"{x:.12g}"


# ---------------------------------------------------------------------------
# the pieces
# ---------------------------------------------------------------------------
def _course_spec(value, where: str, base: Path) -> CourseSpec:
    if isinstance(value, str):
        label, options = value, {}
    elif isinstance(value, dict):
        _check_keys(value, {"path", *COURSE_OPTIONS}, where)
        if "path" not in value or not isinstance(value["path"], str):
            raise InputError(f"{where}: a course table needs path = \"FILE\"")
        label = value["path"]
        options = {k: value[k] for k in COURSE_OPTIONS if k in value}
        try:  # checked by the dataclass's own rules (bounds, choices), at load
            CourseOptions(**options)
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from None
    else:
        raise InputError(f"{where}: a course is a path or a table {{path = ..., segment_length_m = ...}}, "
                         f"got {value!r}")
    if not label.strip():
        raise InputError(f"{where}: empty course path")
    return CourseSpec(label=label, path=base / label, options=tuple(sorted(options.items())))


def _rider_spec(value, where: str, base: Path):
    """(label, fields or None, error or None) of a rider entry.

    An unknown field or a preset that does not exist is the manifest's
    error; a rider file that is missing or bad is the case's (an error row).
    """
    if isinstance(value, dict):
        Rider.check_keys([k for k in value if k not in ("preset", "file")], where)
        if "preset" in value and "file" in value:
            raise InputError(f"{where}: give preset or file, not both")
        for key in RIDER_FIELDS:
            if key in value:
                _number(value[key], f"{where}: {key}")
        if "name" in value and not isinstance(value["name"], str):
            raise InputError(f"{where}: name must be a string, got {value['name']!r}")
        start = value.get("file", value.get("preset"))
        changed = ",".join(f"{k}={_fmt(v)}" for k, v in value.items() if k in RIDER_FIELDS)
        label = value.get("name") or (f"{start or 'ecmi2009'}[{changed}]" if changed else start or "ecmi2009")
    elif isinstance(value, str):
        start, label = value, value
    else:
        raise InputError(f"{where}: a rider is a preset name, a TOML file or a table, got {value!r}")
    if start is not None and not isinstance(start, str):
        raise InputError(f"{where}: preset and file are strings, got {start!r}")
    is_file = start is not None and (start.endswith(".toml") or (base / start).exists() or
                                     (isinstance(value, dict) and "file" in value))
    from ..rider import PRESETS

    if start is not None and not is_file and start not in PRESETS:
        raise InputError(f"{where}: unknown rider preset {start!r}; expected one of "
                         f"{', '.join(sorted(PRESETS))} or a .toml file")
    try:
        rider = resolve_rider(value, base_dir=base, where=where)
    except InputError as exc:
        return label, None, str(exc)
    return rider.name, _floats(rider.to_dict()), None


def _method(value, where: str) -> str:
    if not isinstance(value, str) or value not in METHODS:
        raise InputError(f"{where}: unknown method {value!r}; expected one of {', '.join(METHODS)}")
    return value


def _product_options(value, methods, where: str) -> dict:
    value = _table(value, where)
    for key in value:
        if key not in METHODS:
            raise InputError(f"{where}: {key!r} is not a method; options are tables per method, "
                             f"e.g. [product.options.nlp] tol = 1e-8")
        if key not in methods:
            raise InputError(f"{where}: options for {key!r}, which is not among the methods {', '.join(methods)}")
    out = {}
    for method in methods:
        sets = value.get(method, {})
        if isinstance(sets, dict):
            sets = [sets]
        if not isinstance(sets, list) or not sets:
            raise InputError(f"{where}: {method}: a table of options or a non-empty list of tables")
        out[method] = [_options(s, method, f"{where}: {method}") for s in sets]
        if len({canonical(o) for o in out[method]}) != len(out[method]):
            raise InputError(f"{where}: {method}: the same options listed twice")
    return out


def _options(value, method: str, where: str) -> dict:
    """The options as written, checked by the method's dataclass (`pacing.solvers.OPTIONS`)."""
    value = dict(_table(value, where))
    check = {k: v for k, v in value.items() if not (method == "nlp" and k == "warm_start" and v == NEIGHBOUR)}
    for key in ("reuse", "progress"):
        if key in check:
            raise InputError(f"{where}: {key} is set by pacing batch (--no-reuse), not by the manifest")
    OPTIONS[method].from_mapping(check, where)
    return value


def _sweep(value, where: str) -> dict[str, list[float]]:
    value = _table(value, where)
    out = {}
    for key, spec in value.items():
        if key not in RIDER_FIELDS:
            raise InputError(f"{where}: {key!r} is not a rider field; expected one of {', '.join(RIDER_FIELDS)}")
        out[key] = sweep_values(spec, f"{where}: {key}")
    return out


def sweep_values(spec, where: str = "sweep") -> list[float]:
    """The values of one swept parameter.

    `spec` is a number, a list of numbers, ``{start, stop, step}`` (stop
    included when it lies on the grid) or ``{start, stop, num}`` (evenly
    spaced, both ends included).  Values are rounded to 12 significant
    digits so that 0.1 steps give 0.3, not 0.30000000000000004.
    """
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        return [float(_number(spec, where))]
    if isinstance(spec, list):
        if not spec:
            raise InputError(f"{where}: an empty list")
        values = [float(_number(x, where)) for x in spec]
        if len(set(values)) != len(values):
            raise InputError(f"{where}: a value is listed twice")
        return values
    if not isinstance(spec, dict):
        raise InputError(f"{where}: a number, a list, {{start, stop, step}} or {{start, stop, num}}, got {spec!r}")
    keys = set(spec)
    if keys not in ({"start", "stop", "step"}, {"start", "stop", "num"}):
        raise InputError(f"{where}: a range needs start, stop and either step or num, got keys {', '.join(sorted(keys))}")
    start, stop = _number(spec["start"], f"{where}: start"), _number(spec["stop"], f"{where}: stop")
    if stop < start:
        raise InputError(f"{where}: stop {stop:g} is below start {start:g}")
    if "step" in spec:
        step = _number(spec["step"], f"{where}: step")
        if step <= 0:
            raise InputError(f"{where}: step must be positive, got {step:g}")
        count = math.floor((stop - start) / step * (1 + 1e-12) + 1e-9) + 1
        if count > MAX_CASES:
            raise InputError(f"{where}: {count} values; check the step")
        return [float(_fmt(start + i * step)) for i in range(count)]
    num = spec["num"]
    if isinstance(num, bool) or not isinstance(num, int) or num < 1:
        raise InputError(f"{where}: num must be a positive integer, got {num!r}")
    if num > MAX_CASES:
        raise InputError(f"{where}: {num} values; check num")
    if num == 1:
        return [float(start)]
    if start == stop:
        raise InputError(f"{where}: num = {num} values between equal start and stop")
    return [float(_fmt(start + (stop - start) * i / (num - 1))) for i in range(num)]


def _number(x, where: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise InputError(f"{where}: must be a finite number, got {x!r}")
    return x


def _floats(params: dict) -> dict:
    return {k: (v if k == "name" else float(v)) for k, v in params.items()}


def _tables(data: dict, key: str, where: str) -> list:
    """``data[key]`` as a list of tables: one table ([key]) or an array of tables ([[key]])."""
    value = data.get(key, [])
    if isinstance(value, dict):
        value = [value]
    if not isinstance(value, list):
        raise InputError(f"{where}: {key} must be a table or an array of tables ([[{key}]])")
    return value


def _table(value, where: str) -> dict:
    if not isinstance(value, dict):
        raise InputError(f"{where}: must be a table, got {value!r}")
    return value


def _list(value, where: str) -> list:
    if isinstance(value, (str, dict)):
        value = [value]
    if not isinstance(value, list) or not value:
        raise InputError(f"{where}: must be a non-empty list")
    return value


def _check_keys(table: dict, allowed: set, where: str) -> None:
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(unknown)}; expected some of {', '.join(sorted(allowed))}")
