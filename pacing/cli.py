"""Command line: ``pacing simulate|solve|compare|demo|serve ...``.

``main(argv)`` returns the exit status: 0 success, 1 a solve that failed,
2 bad input (one line on stderr; a traceback only with ``--debug``).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from . import __version__
from .errors import InputError, PacingError, SolveError


def _course_args(p: argparse.ArgumentParser) -> None:
    """Options that say how a course file becomes a `Course`."""
    p.add_argument("track", help="course file: CSV (x_m,y_m,z_m or distance_m,elevation_m), GPX, TCX, FIT, optionally .gz")
    from . import cleaning as c

    g = p.add_argument_group("course cleaning (GPS files always; CSV only when an option is given; 0 switches a step off)")
    g.add_argument("--segment-length", type=float, metavar="METRES",
                   help=f"longest segment [m] (GPS default {c.SEGMENT_LENGTH_M:g}; CSV: the file's points)")
    g.add_argument("--smooth", type=float, metavar="METRES",
                   help=f"Savitzky-Golay window of the elevation [m] (GPS default {c.SMOOTH_M:g})")
    g.add_argument("--deadband", type=float, metavar="METRES",
                   help=f"elevation bumps that reverse within this height are flattened [m] (GPS default {c.DEADBAND_M:g})")
    g.add_argument("--no-smooth", action="store_true", help="neither smoothing nor dead band")
    g.add_argument("--max-grade", type=float, metavar="PERCENT",
                   help=f"grades clipped to +-PERCENT (GPS default {100 * c.MAX_GRADE:g})")


def _model_args(p: argparse.ArgumentParser) -> None:
    """Options of `pacing.model.Model`: the report's model unless changed."""
    g = p.add_argument_group("model (default: the report's; --preset realistic switches every extension on)")
    g.add_argument("--preset", default="report", choices=["report", "realistic"], help="model preset")
    g.add_argument("--inertia", action=argparse.BooleanOptionalAction, default=None,
                   help="acceleration: speed as a state at segment boundaries")
    g.add_argument("--start-speed", type=float, metavar="M/S", help="start speed with inertia (0: standing start)")
    g.add_argument("--fatigue", choices=["cp3", "wbal"], help="exertion model: the report's (cp3) or Skiba's W'bal")
    g.add_argument("--efficiency", type=float, help="drivetrain efficiency (0, 1]")
    g.add_argument("--air-density", choices=["constant", "altitude"], help="air density: the rider's, or from altitude")
    g.add_argument("--temperature", type=float, metavar="DEG_C", help="air temperature at the start")
    g.add_argument("--pressure", type=float, metavar="PA", help="station pressure at the start")
    g.add_argument("--wind", metavar="SPEED@FROM", help="constant wind: speed [m/s] @ direction it blows from [deg], e.g. 4@270")
    g.add_argument("--wind-csv", type=Path, metavar="FILE", help="per-segment wind: CSV wind_speed_ms,wind_from_deg")
    g.add_argument("--grip", type=float, metavar="MU", help="tyre grip for the cornering speed limit sqrt(mu g r)")
    g.add_argument("--max-speed", type=float, metavar="KM/H", help="global speed cap")


def load_model(args, course):
    """The `Model` of the parsed options (the report's by default)."""
    from .model import get_model, read_wind_csv

    model = get_model(getattr(args, "preset", "report"))
    changes = {}
    for option, field in (("inertia", "inertia"), ("start_speed", "start_speed_ms"), ("fatigue", "fatigue"),
                          ("efficiency", "efficiency"), ("air_density", "air_density"),
                          ("temperature", "temperature_c"), ("pressure", "pressure_pa"), ("grip", "grip")):
        value = getattr(args, option, None)
        if value is not None:
            changes[field] = value
    if getattr(args, "max_speed", None) is not None:
        changes["max_speed_ms"] = args.max_speed / 3.6
    if getattr(args, "wind", None):
        try:
            speed, direction = (float(x) for x in args.wind.split("@"))
        except ValueError:
            raise InputError(f"--wind {args.wind!r}: expected SPEED@FROM_DEG, e.g. 4@270") from None
        changes.update(wind_speed_ms=speed, wind_from_deg=direction)
    if getattr(args, "wind_csv", None):
        speed, direction = read_wind_csv(args.wind_csv, course.n_segments)
        changes.update(wind_speed_ms=speed, wind_from_deg=direction)
    if changes:
        changes.setdefault("name", model.name if model.name != "report" else "custom")
        model = model.replace(**changes)
    return model


def _common(p: argparse.ArgumentParser, track: bool = True) -> None:
    if track:
        _course_args(p)
        _model_args(p)
    p.add_argument("--rider", default="ecmi2009", help="preset name or rider TOML file (default: ecmi2009)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--out", type=Path, help="folder for segments.csv, summary.json (and figures)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--debug", action="store_true", help="show tracebacks")


def _plan_args(p: argparse.ArgumentParser, default: str | None = None) -> None:
    """--plan and --svg (the power plan table and the figures of pacing.plan and pacing.plots)."""
    from .plan import PLAN_BY

    if default is None:
        plan_help = ("print the power plan per km or per climb/descent section; "
                     "with --out, plan.csv is cut the same way (default km)")
        svg_help = "with --out, write every figure as SVG too"
    else:
        plan_help = f"the power plan per km or per climb/descent section, printed and in plan.csv (default {default})"
        svg_help = "write every figure as SVG too"
    p.add_argument("--plan", choices=PLAN_BY, default=default, help=plan_help)
    p.add_argument("--svg", action="store_true", help=svg_help)


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pacing", description="Optimal pacing of a cyclist over a known course.")
    parser.add_argument("--version", action="version", version=f"pacing {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("simulate", help="finish time and exertion for a given power")
    _common(p)
    p.add_argument("--power", required=True, help="constant power [W] or a CSV with one column power_w, one row per segment")
    p.set_defaults(func=cmd_simulate)

    for name, helptext in (("solve", "find the fastest power plan"), ("compare", "constant, heuristic and NLP side by side")):
        p = sub.add_parser(name, help=helptext)
        _common(p)
        if name == "solve":
            p.add_argument("--method", default="nlp", choices=["constant", "heuristic", "nlp"])
            p.add_argument("--power", type=float, help="constant method: the power [W] (default: critical power)")
            _plan_args(p)
        g = p.add_argument_group("heuristic (the report's section 5)")
        g.add_argument("--loops", type=int, default=20, help="independent greedy runs, best kept (default 20)")
        g.add_argument("--seed", type=int, default=2009, help="random seed (default 2009)")
        g.add_argument("--delta-p", type=float, default=10.0, help="power step deltaP [W] (default 10)")
        g.add_argument("--p-down", type=float, default=None, help="initial power on descents Pd [W]")
        g.add_argument("--p-init", type=float, default=None, help="initial power elsewhere [W]")
        g = p.add_argument_group("nlp (CasADi + IPOPT)")
        g.add_argument("--warm-start", default="constant", choices=["constant", "heuristic"],
                       help="initial guess: the best constant power (default) or a run of the heuristic")
        g.add_argument("--tol", type=float, default=1e-8, help="IPOPT tolerance (default 1e-8)")
        g.add_argument("--max-iter", type=int, default=None, metavar="N",
                       help="IPOPT iteration limit (default 3000); a solve that hits it fails with exit status 1")
        p.set_defaults(func=cmd_solve if name == "solve" else cmd_compare)

    p = sub.add_parser("demo", help="the main job on the bundled proxy of the report's course")
    p.add_argument("--out", type=Path, default=Path("demo-out"), help="folder for figures and tables (default demo-out)")
    p.add_argument("--loops", type=int, default=20, help="heuristic loops (default 20)")
    _plan_args(p, default="km")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--debug", action="store_true")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("serve", help="the web page: upload a course, set the rider, get the plan (needs pacing[web])")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=int, default=8000, help="port (default 8000; 0 picks a free one)")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.set_defaults(func=cmd_serve)

    p = sub.add_parser("batch", help="solve many cases from a TOML manifest, on local processes or Dask")
    p.add_argument("manifest", type=Path, help="TOML manifest of cases (docs/cli.md, 'pacing batch')")
    p.add_argument("--out", type=Path, required=True, help="folder for cases/<id>.json and results.csv")
    p.add_argument("--jobs", type=int, help="worker processes (default: all cores; with --dask local, its workers)")
    p.add_argument("--dask", metavar="ADDRESS|local", help="run on a Dask scheduler, or 'local': a LocalCluster")
    p.add_argument("--no-reuse", action="store_true", help="build every NLP anew, no warm start (benchmarks)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.set_defaults(func=cmd_batch)

    p = sub.add_parser("calibrate", help="fit CdA and Crr to a recorded ride with power (virtual elevation)")
    p.add_argument("ride", help="GPX, TCX or FIT ride with time stamps and power, optionally .gz")
    p.add_argument("--mass", type=float, required=True, metavar="KG", help="total mass of rider and bicycle [kg]")
    p.add_argument("--fit-mass", action="store_true",
                   help="fit the mass too (what is fitted is mass / power-meter scale; --mass is the start)")
    p.add_argument("--window", type=float, default=1000.0, metavar="METRES",
                   help="windows with their own elevation offset [m] (default 1000)")
    p.add_argument("--efficiency", type=float, default=0.976, help="drivetrain efficiency (default 0.976; 1 for a hub meter)")
    p.add_argument("--temperature", type=float, metavar="CELSIUS",
                   help="air temperature at the start, for the air density (default: the standard atmosphere's)")
    p.add_argument("--rho", type=float, metavar="KG_M3", help="a constant air density instead [kg/m^3]")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.set_defaults(func=cmd_calibrate)
    return parser


def load_course(args):
    from .io import read_course

    smooth, deadband = getattr(args, "smooth", None), getattr(args, "deadband", None)
    if getattr(args, "no_smooth", False):
        if smooth or deadband:
            raise InputError("--no-smooth contradicts --smooth/--deadband")
        smooth = deadband = 0.0
    grade = getattr(args, "max_grade", None)
    return read_course(args.track, segment_length_m=getattr(args, "segment_length", None), smooth_m=smooth,
                       deadband_m=deadband, max_grade=None if grade is None else grade / 100)


def load_power(spec: str, n: int) -> np.ndarray | float:
    """A constant power or a CSV column ``power_w`` of n rows."""
    try:
        return float(spec)
    except ValueError:
        pass
    path = Path(spec)
    import csv

    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError(f"{path}: power file not found") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a UTF-8 text power file") from None
    rows = [r for r in csv.reader(text.splitlines()) if r]
    if not rows or [h.strip() for h in rows[0]] != ["power_w"]:
        raise InputError(f"{path}: row 1: expected the header 'power_w'")
    values = []
    for i, row in enumerate(rows[1:], start=2):
        try:
            x = float(row[0]) if len(row) == 1 else None
        except ValueError:
            x = None
        if x is None or not np.isfinite(x):
            raise InputError(f"{path}: row {i}: power_w {','.join(row)!r} is not a finite number")
        values.append(x)
    if len(values) != n:
        raise InputError(f"{path}: {len(values)} powers for a course of {n} segments")
    return np.array(values)


def print_summary(summary: dict, as_json: bool) -> None:
    if as_json:
        print(json.dumps(summary, default=float))
        return
    lines = [
        f"course      {summary['course']} ({summary['segments']} segments, {summary['distance_m'] / 1000:.2f} km)",
        f"rider       {summary['rider']}" + (f"; model {summary['model']}" if summary.get("model", "report") != "report"
                                             else ""),
        f"method      {summary['method']}: {summary['message']}",
        f"time        {summary['time_hms']} ({summary['time_s']:.1f} s)",
        f"avg speed   {summary['avg_speed_kmh']:.2f} km/h (max {summary['max_speed_kmh']:.1f} km/h)",
        f"avg power   {summary['avg_power_w']:.1f} W (time-weighted)",
        f"exertion    final {summary['final_exertion']:.4f}, max {summary['max_exertion']:.4f}",
    ]
    c = summary.get("course_cleaning")
    if c:  # a GPS (or cleaned CSV) course: what pacing.cleaning did, in one line
        lo, hi = c["grade_range_after"]
        lines.insert(1, f"cleaning    ascent {c['ascent_before_m']:.0f} m raw -> {c['ascent_after_m']:.0f} m "
                        f"(5 m hysteresis {c['ascent_hysteresis_5m_m']:.0f} m), grades {100 * lo:+.0f}..{100 * hi:+.0f} %, "
                        f"{c.get('duplicates_dropped', 0)} duplicates dropped, {c['grades_clipped']} grades clipped")
    print("\n".join(lines))


def cmd_simulate(args) -> int:
    from .output import write_result
    from .rider import load_rider
    from .simulate import simulate

    rider = load_rider(args.rider)
    course = load_course(args)
    power = load_power(args.power, course.n_segments)
    result = simulate(course, rider, power, model=load_model(args, course))
    if args.out:
        write_result(result, args.out)
    print_summary(result.summary(), args.json)
    return 0


def solver_options(args, method: str, model=None) -> dict:
    """The keyword options of `pacing.solvers.solve` for `method` from parsed args."""
    if method == "constant":
        return {"power_w": getattr(args, "power", None), "model": model}
    if method == "heuristic":
        return {"loops": args.loops, "rng": args.seed, "delta_p_w": args.delta_p, "p_down_w": args.p_down,
                "p_init_w": args.p_init, "progress": not args.quiet}
    if method == "nlp":
        ipopt = {}
        if args.max_iter is not None:
            if args.max_iter < 0:
                raise InputError(f"--max-iter must be >= 0, got {args.max_iter}")
            ipopt["max_iter"] = args.max_iter
        return {"warm_start": args.warm_start, "tol": args.tol, "ipopt_options": ipopt, "model": model,
                "heuristic_options": solver_options(args, "heuristic")}
    raise InputError(f"unknown method {method!r}")


def solve_with_model(course, rider, method: str, args, model):
    """`pacing.solvers.solve` under `model`.

    The heuristic is the report's algorithm on the report's model; under
    another model its plan is re-simulated there (and fails if it exhausts
    the rider).
    """
    from .simulate import simulate
    from .solvers import solve

    result = solve(course, rider, method, **solver_options(args, method, model))
    if method == "heuristic" and not model.is_report:
        again = simulate(course, rider, result.power_w, model=model, method="heuristic",
                         nit=result.nit, wall_time_s=result.wall_time_s,
                         extras={**result.extras, "model": model.name})  # not the heuristic's "report"
        again.success = result.success and again.max_exertion <= 1 + 1e-9
        again.status = 0 if again.success else 1
        again.message = f"{result.message}; plan of the report's model re-simulated under model {model.name!r}"
        result = again
    return result


def cmd_solve(args) -> int:
    from .output import write_result
    from .rider import load_rider

    if args.svg and not args.out:
        raise InputError("--svg needs --out DIR")
    rider = load_rider(args.rider)
    course = load_course(args)
    model = load_model(args, course)
    result = solve_with_model(course, rider, args.method, args, model)
    if not result.success:
        raise SolveError(f"{args.method} on {course.name}: {result.message} (status {result.status})")
    plan = None
    if args.out or args.plan:
        from .plan import power_plan

        plan = power_plan(result, by=args.plan or "km")
    if args.out:
        write_result(result, args.out)
        write_plan_and_figures({args.method: result}, args.out, plan=plan, svg=args.svg)
    summary = result.summary()
    if args.json and args.plan:
        summary["plan"] = plan.to_dict("records")
    print_summary(summary, args.json)
    if args.plan and not args.json:
        print_plan(plan)
    return 0


def write_plan_and_figures(results: dict, out_dir: Path, *, plan=None, svg: bool = False) -> list[Path]:
    """plan.csv of the one result (or `plan`) and every figure of `results` (pacing.plots.save_figures)."""
    from .plan import power_plan, write_plan
    from .plots import save_figures

    if plan is None:
        (result,) = results.values()
        plan = power_plan(result, by="km")
    written = [write_plan(plan, Path(out_dir) / "plan.csv")]
    return written + save_figures(results, out_dir, svg=svg)


def print_plan(plan) -> None:
    from .plan import format_plan

    by = {"km": "per km", "climb": "per climb, descent and flat"}[plan.attrs["by"]]
    print(f"\nPower plan {by} ({plan.attrs['method']} on {plan.attrs['course']}, rider {plan.attrs['rider']}):")
    print(format_plan(plan))


def cmd_compare(args) -> int:
    from .rider import load_rider

    rider = load_rider(args.rider)
    course = load_course(args)
    model = load_model(args, course)
    rows = []
    base = None
    for method in ("constant", "heuristic", "nlp"):
        args.power = None
        r = solve_with_model(course, rider, method, args, model)
        s = r.summary()
        base = base or s["time_s"]
        rows.append({"method": method, "success": s["success"], "time_s": s["time_s"], "time_hms": s["time_hms"],
                     "gain_s": base - s["time_s"], "gain_pct": 100 * (base - s["time_s"]) / base,
                     "avg_power_w": s["avg_power_w"], "final_exertion": s["final_exertion"],
                     "wall_time_s": s["wall_time_s"]})
    # the heuristic is the report's algorithm: under another model it is shown, not required to hold
    required = [r for r in rows if model.is_report or r["method"] != "heuristic"]
    status = 0 if all(r["success"] for r in required) else 1
    if args.json:
        print(json.dumps(rows))
        return status
    print(f"{course.name}, rider {rider.name}")
    print(f"{'method':<10} {'time':>8} {'gain':>14} {'avg P':>8} {'final E':>8} {'wall':>8}")
    for r in rows:
        flag = "" if r["success"] else "  FAILED"
        print(f"{r['method']:<10} {r['time_hms']:>8} {r['gain_s']:>7.1f}s {r['gain_pct']:>5.2f}% "
              f"{r['avg_power_w']:>6.1f} W {r['final_exertion']:>8.4f} {r['wall_time_s']:>7.3f}s{flag}")
    if not model.is_report:
        print(f"model {model.name!r}: the heuristic's plan is made on the report's model and re-simulated here")
    return status


REPORT_CONSTANT_S = {550: 4745, 435: 5350, 300: 6590}


def cmd_demo(args) -> int:
    from .io import read_course
    from .result import hms
    from .rider import PRESETS
    from .simulate import simulate

    track = Path(__file__).resolve().parents[1] / "tracks" / "ecmi2009-proxy.csv"
    course = read_course(track)
    rider = PRESETS["ecmi2009"]
    print(f"Constant power on {course.name} ({course.length_m / 1000:.2f} km), rider ecmi2009:")
    print(f"{'power':>7}  {'ours':>8}  {'report':>8}  {'diff':>6}")
    for p, ref in REPORT_CONSTANT_S.items():
        t = simulate(course, rider, p).total_time_s
        print(f"{p:>5} W  {hms(t):>8}  {hms(ref):>8}  {t - ref:+5.1f}s")
    return demo_solve(course, rider, args)


#: The report's results on its own course (sections 3 and 6): time [s], average power [W], final exertion.
REPORT_RESULTS = {"constant": (5350, 435.0, None), "heuristic": (5285, 415.0, 0.9687)}


def demo_solve(course, rider, args) -> int:
    """The demo's second half: solve constant, heuristic and NLP, compare, plan, write DIR."""
    from .output import write_result
    from .plan import power_plan, write_plan
    from .plots import save_figures
    from .result import hms
    from .solvers import solve

    if args.loops < 1:
        raise InputError(f"--loops must be >= 1, got {args.loops}")
    options = {"constant": {}, "heuristic": {"loops": args.loops, "rng": 2009, "progress": not args.quiet},
               "nlp": {}}
    results = {}
    for method, opts in options.items():
        results[method] = r = solve(course, rider, method, **opts)
        if not r.success:
            raise SolveError(f"{method} on {course.name}: {r.message} (status {r.status})")
    base = results["constant"].total_time_s
    print(f"\nSolvers (heuristic: {args.loops} loops, seed 2009, deltaP 10 W, Pd 0 W; NLP: IPOPT), "
          "report from its sections 3 and 6:")
    print(f"{'method':<10} {'ours':>8} {'gain':>14} {'avg P':>8} {'final E':>8} {'wall':>8}   "
          f"{'report':>8} {'avg P':>7} {'final E':>8}")
    for method, r in results.items():
        gain = base - r.total_time_s
        ref_t, ref_p, ref_e = REPORT_RESULTS.get(method, (None, None, None))
        ref = (f"{hms(ref_t):>8} {ref_p:>5.0f} W {'-' if ref_e is None else f'{ref_e:.4f}':>8}" if ref_t
               else f"{'-':>8} {'-':>7} {'-':>8}")
        print(f"{method:<10} {hms(r.total_time_s):>8} {gain:>7.1f}s {100 * gain / base:>5.2f}% "
              f"{r.avg_power_w:>6.1f} W {r.final_exertion:>8.4f} {r.wall_time_s:>7.3f}s   {ref}")
    plan = power_plan(results["nlp"], by=args.plan)
    print_plan(plan)
    out = Path(args.out)
    written = []
    for method, r in results.items():
        written += write_result(r, out / method)
        written.append(write_plan(plan if method == "nlp" else power_plan(r, by=args.plan), out / method / "plan.csv"))
    written += save_figures(results, out, svg=args.svg)
    print(f"\nwrote {len(written)} files to {out}/: figures (*.png{', *.svg' if args.svg else ''}) and "
          f"{', '.join(results)}/{{segments.csv, summary.json, plan.csv}}")
    return 0


def cmd_serve(args) -> int:
    try:
        from .web.app import serve
    except ImportError as exc:
        raise InputError(f"pacing serve needs the web extra ({exc.name} is missing): pip install 'pacing[web]'") from None
    return serve(host=args.host, port=args.port)


def cmd_batch(args) -> int:
    from .batch import run_batch

    summary = run_batch(args.manifest, args.out, jobs=args.jobs, dask=args.dask, quiet=args.quiet,
                        reuse=not args.no_reuse)
    print(summary.line())
    if summary.interrupted:
        print(f"pacing: batch interrupted ({summary.interrupted}); run the same command again to finish it",
              file=sys.stderr)
        return 143 if summary.interrupted == "SIGTERM" else 130
    return 1 if summary.failed or summary.errors else 0


def cmd_calibrate(args) -> int:
    from .calibrate import fit_cda_crr
    from .ride import read_ride

    ride = read_ride(args.ride)
    fit = fit_cda_crr(ride, args.mass, fit_mass=args.fit_mass, window_m=args.window, efficiency=args.efficiency,
                      temperature_c=args.temperature, rho_kg_m3=args.rho)
    if args.json:
        print(json.dumps({"ride": ride.attrs["name"], **fit.summary()}))
    else:
        print(fit.to_text(ride.attrs["name"]))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = get_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except SolveError as exc:
        if getattr(args, "debug", False):
            raise
        print(f"pacing: solve failed: {exc}", file=sys.stderr)
        return 1
    except PacingError as exc:
        if getattr(args, "debug", False):
            raise
        print(f"pacing: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a path the user gave cannot be read or written: bad input, one line
        if getattr(args, "debug", False):
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"pacing: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("pacing: interrupted", file=sys.stderr)
        return 130
