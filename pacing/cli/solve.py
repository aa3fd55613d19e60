"""``pacing simulate``, ``pacing solve`` and ``pacing compare``: thin over `pacing.run`."""
from __future__ import annotations

import argparse
import sys

from ..errors import InputError, SolveError
from ..solvers import METHODS, OPTIONS
from .args import (add_course_args, add_model_args, add_options, add_output_args, add_rider_arg, load_course,
                   load_model, print_json, print_summary, read_options)

_GROUPS = {"constant": "constant power", "heuristic": "heuristic (the report's section 5)",
           "nlp": "nlp (CasADi + IPOPT)"}


def add_method_args(p: argparse.ArgumentParser, methods=METHODS) -> None:
    """The option flags of each method (from `pacing.solvers.OPTIONS`)."""
    for method in methods:
        add_options(p.add_argument_group(_GROUPS.get(method, method)), OPTIONS[method], group_name=method)


def method_options(args, method: str):
    """The options of `method` from the parsed flags (the heuristic's flags drive the NLP's heuristic start)."""
    values = read_options(args, OPTIONS[method], group_name=method)
    heuristic = dict(read_options(args, OPTIONS["heuristic"], group_name="heuristic"),
                     progress=not getattr(args, "quiet", False))
    if method == "heuristic":
        values.update(heuristic)
    elif method == "nlp":
        values["heuristic_options"] = OPTIONS["heuristic"](**{"loops": 1, **heuristic})
    return OPTIONS[method](**values)


def add_plan_args(p: argparse.ArgumentParser, default: str | None = None) -> None:
    """--plan and --svg (the power plan of pacing.plan and the figures of pacing.plots)."""
    from ..plan import PLAN_BY

    if default is None:
        plan_help = ("print the power plan per km or per climb/descent section; "
                     "with --out, plan.csv is cut the same way (default km)")
        svg_help = "with --out, write every figure as SVG too"
    else:
        plan_help = f"the power plan per km or per climb/descent section, printed and in plan.csv (default {default})"
        svg_help = "write every figure as SVG too"
    p.add_argument("--plan", choices=PLAN_BY, default=default, help=plan_help)
    p.add_argument("--svg", action="store_true", help=svg_help)


def add_export_args(p: argparse.ArgumentParser) -> None:
    """--export and the `pacing.export.ExportOptions` flags (files for head units and trainers)."""
    from ..export import FORMATS, ExportOptions

    made = "; ".join(f"{k}: {', '.join(v)}" for k, v in FORMATS.items())
    g = p.add_argument_group("files for head units and trainers (--export)")
    g.add_argument("--export", metavar="FORMATS",
                   help=f"with --out, write the plan's targets for a head unit or a trainer too, comma-separated "
                        f"({made})")
    add_options(g, ExportOptions, group_name="export")


def export_request(args):
    """The formats and `ExportOptions` of the parsed flags, checked before anything is solved; None without --export."""
    from ..export import ExportOptions, parse_formats
    from .args import flag_of

    values = read_options(args, ExportOptions, group_name="export")
    if not args.export:
        if values:
            flags = ", ".join(flag_of(k, ExportOptions.specs()[k]) for k in values)
            raise InputError(f"{flags}: only for the files of --export")
        return None
    if not args.out:
        raise InputError("--export needs --out DIR: the folder the files are written to")
    return parse_formats(args.export), ExportOptions(**values)


def _course_command(sub, name: str, help_text: str) -> argparse.ArgumentParser:
    """A command on one course file: course cleaning, model, rider and output flags."""
    p = sub.add_parser(name, help=help_text)
    add_course_args(p)
    add_model_args(p)
    add_rider_arg(p)
    add_output_args(p)
    return p


def register(sub) -> None:
    p = _course_command(sub, "simulate", "finish time and exertion for a given power")
    p.add_argument("--power", required=True, metavar="W|FILE",
                   help="constant power [W] or a CSV with one column power_w [W], one row per segment")
    p.set_defaults(func=cmd_simulate)

    p = _course_command(sub, "solve", "find the fastest power plan")
    p.add_argument("--method", default="nlp", choices=METHODS)
    add_plan_args(p)
    add_export_args(p)
    add_method_args(p)
    p.set_defaults(func=cmd_solve)

    p = _course_command(sub, "compare", "constant, heuristic and NLP side by side")
    add_method_args(p)
    p.set_defaults(func=cmd_compare)


def cmd_simulate(args) -> int:
    from ..io import read_power
    from ..output import write_result
    from ..rider import resolve_rider
    from ..simulate import simulate

    rider = resolve_rider(args.rider)
    course = load_course(args)
    power = read_power(args.power, course.n_segments)
    result = simulate(course, rider, power, model=load_model(args, course))
    if args.out:
        write_result(result, args.out)
    print_summary(result.summary(), args.json)
    return 0


def cmd_solve(args) -> int:
    from ..output import write_result
    from ..plan import power_plan
    from ..plots import save_figures
    from ..rider import resolve_rider
    from ..run import solve

    if args.svg and not args.out:
        raise InputError("--svg needs --out DIR")
    export = export_request(args)
    rider = resolve_rider(args.rider)
    course = load_course(args)
    model = load_model(args, course)
    result = solve(course, rider, args.method, model=model, options=method_options(args, args.method))
    if not result.success:
        raise SolveError(f"{args.method} on {course.name}: {result.message} (status {result.status})")
    plan = power_plan(result, by=args.plan or "km") if (args.out or args.plan) else None
    exported = None
    if export is not None:  # built in memory first: a bad option writes nothing
        from ..export import export_plan

        formats, export_options = export
        exported = export_plan(plan, course, rider, formats, export_options)
    if args.out:
        write_result(result, args.out, plan=plan)
        save_figures({args.method: result}, args.out, svg=args.svg)
        if exported is not None:
            from ..export import write_exports

            write_exports(exported, args.out)
            for note in exported.notes:
                print(f"pacing: note: {note}", file=sys.stderr)
    summary = result.summary()
    if args.json and args.plan:
        summary["plan"] = plan.to_dict("records")
    print_summary(summary, args.json)
    if args.plan and not args.json:
        print_plan(plan)
    return 0


def print_plan(plan) -> None:
    from ..plan import format_plan

    by = {"km": "per km", "climb": "per climb, descent and flat"}[plan.attrs["by"]]
    print(f"\nPower plan {by} ({plan.attrs['method']} on {plan.attrs['course']}, rider {plan.attrs['rider']}):")
    print(format_plan(plan))


def cmd_compare(args) -> int:
    from ..rider import resolve_rider
    from ..run import compare

    rider = resolve_rider(args.rider)
    course = load_course(args)
    model = load_model(args, course)
    table = compare(course, rider, model=model, options={m: method_options(args, m) for m in METHODS})
    status = 0 if table.attrs["required"] else 1
    if args.json:
        print_json(table.to_dict("records"))
        return status
    print(f"{course.name}, rider {rider.name}" + ("" if model.is_report else f", model {model.name}"))
    print(f"{'method':<10} {'time':>8} {'gain':>14} {'avg P':>8} {'final E':>8} {'wall':>8}")
    for r in table.itertuples(index=False):
        flag = "" if r.success else "  FAILED"
        print(f"{r.method:<10} {r.time_hms:>8} {r.gain_s:>7.1f}s {r.gain_pct:>5.2f}% "
              f"{r.avg_power_w:>6.1f} W {r.final_exertion:>8.4f} {r.wall_time_s:>7.3f}s{flag}")
    if not model.is_report:
        print(f"model {model.name!r}: the heuristic's plan is made on the report's model and re-simulated here")
    return status
