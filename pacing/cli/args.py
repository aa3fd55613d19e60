"""Flags derived from the option dataclasses, and what every command shares.

`add_options` turns the fields of a `pacing.options.Options` class into
argparse flags (help, unit, choices and bounds from each field's
`pacing.options.Spec`); `read_options` turns the parsed flags back into the
changed fields, each checked by its own rules.  Only two flags are not a
field: ``--wind SPEED@FROM`` and ``--wind-csv FILE`` (both set the model's
``wind_speed_ms`` and ``wind_from_deg``), and ``--no-smooth`` (smoothing
and dead band 0).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..cleaning import CourseOptions
from ..errors import InputError
from ..model import PRESETS as MODEL_PRESETS
from ..model import Model, make_model

#: Where each option class keeps its flags in the parsed namespace.
_PREFIX = "opt__"


def flag_of(name: str, spec) -> str:
    """The CLI flag of a field (``--field-name`` unless the field says otherwise; "" for none)."""
    return spec.flag if spec.flag is not None else "--" + name.replace("_", "-")


def add_options(group, cls, *, group_name: str, show_defaults: bool = True) -> None:
    """A flag for every field of `cls` that has one, into `group`.

    Every flag's default is None ("not given"), so that `read_options`
    knows what the user changed; the help shows the field's own default.
    """
    default = cls()
    for name, spec in cls.specs().items():
        flag = flag_of(name, spec)
        if not flag:
            continue
        unit = spec.cli_unit or spec.unit
        unit_text = f" [{unit}]" if unit and unit != "-" else ""
        value = getattr(default, name)
        shown = value / spec.cli_scale if isinstance(value, float) and spec.cli_scale != 1 else value
        help_text = spec.help + unit_text
        if show_defaults and value is not None and spec.kind != "bool" and "default" not in spec.help:
            help_text += f" (default {shown:g})" if isinstance(shown, float) else f" (default {shown})"
        help_text = help_text.replace("%", "%%")  # argparse formats help with %
        dest = f"{_PREFIX}{group_name}__{name}"
        kind = spec.cli_kind or spec.kind
        if kind == "bool":
            group.add_argument(flag, dest=dest, action=argparse.BooleanOptionalAction, default=None, help=help_text)
        elif kind == "choice":
            group.add_argument(flag, dest=dest, choices=spec.choices, default=None, help=help_text)
        elif kind in ("int", "float"):
            group.add_argument(flag, dest=dest, type=_number(int if kind == "int" else float, flag), default=None,
                               metavar=(unit or "N").upper().replace("/", "_PER_").replace(" ", "_") if unit != "-" else "X",
                               help=help_text)
        else:
            raise TypeError(f"{cls.__name__}.{name}: no CLI kind for {spec.kind!r}")


def _number(kind, flag):
    def parse(text: str):
        try:
            return kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {'an integer' if kind is int else 'a number'}, "
                                             f"got {text!r}") from None
    parse.__name__ = kind.__name__
    return parse


def read_options(args, cls, *, group_name: str) -> dict:
    """The fields the user set with flags, scaled to the field's unit and checked, naming the flag."""
    out = {}
    for name, spec in cls.specs().items():
        value = getattr(args, f"{_PREFIX}{group_name}__{name}", None)
        if value is None:
            continue
        if spec.cli_scale != 1:
            value = value * spec.cli_scale
        flag = flag_of(name, spec)
        try:
            out[name] = spec.check(value, flag)
        except InputError:
            if spec.cli_scale != 1:  # say it in the flag's unit
                lo = None if spec.low is None else spec.low / spec.cli_scale
                hi = None if spec.high is None else spec.high / spec.cli_scale
                raise InputError(f"{flag} must be in [{lo:g}, {hi:g}] {spec.cli_unit}, "
                                 f"got {value / spec.cli_scale!r}") from None
            raise
    return out


# -- the course -----------------------------------------------------------------
def add_course_args(p: argparse.ArgumentParser, *, positional: str = "track") -> None:
    p.add_argument(positional, help="course file: CSV (x_m,y_m,z_m or distance_m,elevation_m), GPX, TCX, FIT, "
                                    "optionally .gz")
    g = p.add_argument_group("course cleaning (GPS files always; CSV only when an option is given; "
                             "0 switches a step off)")
    add_options(g, CourseOptions, group_name="course", show_defaults=False)
    g.add_argument("--no-smooth", action="store_true", help="neither smoothing nor dead band")


def course_options(args) -> CourseOptions:
    values = read_options(args, CourseOptions, group_name="course")
    if getattr(args, "no_smooth", False):
        if values.get("smooth_m") or values.get("deadband_m"):
            raise InputError("--no-smooth contradicts --smooth/--deadband")
        values.update(smooth_m=0.0, deadband_m=0.0)
    return CourseOptions(**values)


def load_course(args, positional: str = "track"):
    from ..io import read_course

    return read_course(getattr(args, positional), course_options(args))


# -- the model ------------------------------------------------------------------
def add_model_args(p: argparse.ArgumentParser, default: str = "report") -> None:
    what = ("the report's; --model realistic switches every extension on" if default == "report"
            else f"{default}; --model report for the report's steady model")
    g = p.add_argument_group(f"model: the physics (default: {what}; the flags below change the preset)")
    g.add_argument("--model", "--preset", dest="model_preset", default=default, choices=list(MODEL_PRESETS),
                   help="model preset (--preset is the old name)")
    add_options(g, Model, group_name="model", show_defaults=False)
    g.add_argument("--wind", metavar="SPEED@FROM",
                   help="constant wind: speed [m/s] @ direction it blows from [deg], e.g. 4@270")
    g.add_argument("--wind-csv", type=Path, metavar="FILE",
                   help="per-segment wind: CSV wind_speed_ms,wind_from_deg, one row a segment")


def load_model(args, course) -> Model:
    """The `Model` of the parsed flags: the preset with the flags' changes."""
    changes = read_options(args, Model, group_name="model")
    wind = getattr(args, "wind", None)
    wind_csv = getattr(args, "wind_csv", None)
    if wind and wind_csv:
        raise InputError("--wind and --wind-csv both set the wind; give one")
    if wind:
        try:
            speed, direction = (float(x) for x in wind.split("@"))
        except ValueError:
            raise InputError(f"--wind {wind!r}: expected SPEED@FROM_DEG, e.g. 4@270") from None
        changes.update(wind_speed_ms=speed, wind_from_deg=direction)
    if wind_csv:
        from ..wind import read_wind_csv

        speed, direction = read_wind_csv(wind_csv, course.n_segments)
        changes.update(wind_speed_ms=speed, wind_from_deg=direction)
    return make_model(getattr(args, "model_preset", "report"), **changes)


# -- the rider and the output ----------------------------------------------------
def add_rider_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rider", default="ecmi2009", help="preset name or rider TOML file (default: ecmi2009)")


def add_output_args(p: argparse.ArgumentParser, *, out_help: str = "folder for segments.csv, summary.json "
                    "(and figures)") -> None:
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--out", type=folder, help=out_help)
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--debug", action="store_true", help="show tracebacks")


def folder(text: str) -> Path:
    """The type of every ``--out``: a folder name, never empty (``--out ''`` would mean the working folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected a folder name, got {text!r}")
    return Path(text)


def print_json(obj) -> None:
    from ..output import plain

    print(json.dumps(obj, default=plain))


def print_summary(summary: dict, as_json: bool) -> None:
    """The summary as a table (or one JSON object); the cleaning's warnings on stderr."""
    for warning in (summary.get("course_cleaning") or {}).get("warnings", ()):
        print(f"pacing: warning: {' '.join(str(warning).split())}", file=sys.stderr)
    if as_json:
        print_json(summary)
        return
    lines = [
        f"course      {summary['course']} ({summary['segments']} segments, {summary['distance_m'] / 1000:.2f} km)",
        f"rider       {summary['rider']}" + (f"; model {summary['model']}" if summary.get("model", "report") != "report"
                                             else ""),
        f"method      {summary['method']}: {summary['message']}",
        f"time        {summary['time_hms']} ({summary['total_time_s']:.1f} s)",
        f"avg speed   {summary['avg_speed_kmh']:.2f} km/h (max {summary['max_speed_kmh']:.1f} km/h)",
        f"avg power   {summary['avg_power_w']:.1f} W (time-weighted)",
        f"exertion    final {summary['final_exertion']:.4f}, max {summary['max_exertion']:.4f}",
    ]
    if "duality_gap" in summary:  # the exact solver's certificate
        lines.append(f"certificate duality gap {summary['duality_gap']:.1e} (relative), KKT residual "
                     f"{summary['kkt_residual']:.1e}, {summary['arcs']} arcs; certified global: "
                     f"{'yes' if summary['certified_global'] else 'no'}")
    c = summary.get("course_cleaning")
    if c:  # a GPS (or cleaned CSV) course: what pacing.cleaning did, in one line
        from ..cleaning import report_line

        lines.insert(1, f"cleaning    {report_line(c)}")
    print("\n".join(lines))
