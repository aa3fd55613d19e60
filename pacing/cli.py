"""Command line: ``pacing simulate|solve|compare|demo ...``.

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


def _common(p: argparse.ArgumentParser, track: bool = True) -> None:
    if track:
        _course_args(p)
    p.add_argument("--rider", default="ecmi2009", help="preset name or rider TOML file (default: ecmi2009)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--out", type=Path, help="folder for segments.csv, summary.json (and figures)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--debug", action="store_true", help="show tracebacks")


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
        g = p.add_argument_group("heuristic (the report's section 5)")
        g.add_argument("--loops", type=int, default=20, help="independent greedy runs, best kept (default 20)")
        g.add_argument("--seed", type=int, default=2009, help="random seed (default 2009)")
        g.add_argument("--delta-p", type=float, default=10.0, help="power step deltaP [W] (default 10)")
        g.add_argument("--p-down", type=float, default=None, help="initial power on descents Pd [W]")
        g.add_argument("--p-init", type=float, default=None, help="initial power elsewhere [W]")
        g = p.add_argument_group("nlp (CasADi + IPOPT)")
        g.add_argument("--warm-start", default="constant", choices=["constant", "heuristic"])
        g.add_argument("--tol", type=float, default=1e-8, help="IPOPT tolerance (default 1e-8)")
        g.add_argument("--max-iter", type=int, default=None, metavar="N",
                       help="IPOPT iteration limit (default 3000); a solve that hits it fails with exit status 1")
        p.set_defaults(func=cmd_solve if name == "solve" else cmd_compare)

    p = sub.add_parser("demo", help="the main job on the bundled proxy of the report's course")
    p.add_argument("--out", type=Path, default=Path("demo-out"), help="folder for figures and tables (default demo-out)")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--debug", action="store_true")
    p.set_defaults(func=cmd_demo)
    return parser


def load_course(args):
    from .io import read_course

    return read_course(args.track)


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
        f"rider       {summary['rider']}",
        f"method      {summary['method']}: {summary['message']}",
        f"time        {summary['time_hms']} ({summary['time_s']:.1f} s)",
        f"avg speed   {summary['avg_speed_kmh']:.2f} km/h (max {summary['max_speed_kmh']:.1f} km/h)",
        f"avg power   {summary['avg_power_w']:.1f} W (time-weighted)",
        f"exertion    final {summary['final_exertion']:.4f}, max {summary['max_exertion']:.4f}",
    ]
    print("\n".join(lines))


def cmd_simulate(args) -> int:
    from .output import write_result
    from .rider import load_rider
    from .simulate import simulate

    rider = load_rider(args.rider)
    course = load_course(args)
    power = load_power(args.power, course.n_segments)
    result = simulate(course, rider, power)
    if args.out:
        write_result(result, args.out)
    print_summary(result.summary(), args.json)
    return 0


def solver_options(args, method: str) -> dict:
    """The keyword options of `pacing.solvers.solve` for `method` from parsed args."""
    if method == "constant":
        return {"power_w": getattr(args, "power", None)}
    if method == "heuristic":
        return {"loops": args.loops, "rng": args.seed, "delta_p_w": args.delta_p, "p_down_w": args.p_down,
                "p_init_w": args.p_init, "progress": not args.quiet}
    if method == "nlp":
        ipopt = {}
        if args.max_iter is not None:
            if args.max_iter < 0:
                raise InputError(f"--max-iter must be >= 0, got {args.max_iter}")
            ipopt["max_iter"] = args.max_iter
        return {"warm_start": args.warm_start, "tol": args.tol, "ipopt_options": ipopt,
                "heuristic_options": solver_options(args, "heuristic")}
    raise InputError(f"unknown method {method!r}")


def cmd_solve(args) -> int:
    from .output import write_result
    from .rider import load_rider
    from .solvers import solve

    rider = load_rider(args.rider)
    course = load_course(args)
    result = solve(course, rider, args.method, **solver_options(args, args.method))
    if not result.success:
        raise SolveError(f"{args.method} on {course.name}: {result.message} (status {result.status})")
    if args.out:
        write_result(result, args.out)
    print_summary(result.summary(), args.json)
    return 0


def cmd_compare(args) -> int:
    from .rider import load_rider
    from .solvers import solve

    rider = load_rider(args.rider)
    course = load_course(args)
    rows = []
    base = None
    for method in ("constant", "heuristic", "nlp"):
        args.power = None
        r = solve(course, rider, method, **solver_options(args, method))
        s = r.summary()
        base = base or s["time_s"]
        rows.append({"method": method, "success": s["success"], "time_s": s["time_s"], "time_hms": s["time_hms"],
                     "gain_s": base - s["time_s"], "gain_pct": 100 * (base - s["time_s"]) / base,
                     "avg_power_w": s["avg_power_w"], "final_exertion": s["final_exertion"],
                     "wall_time_s": s["wall_time_s"]})
    if args.json:
        print(json.dumps(rows))
        return 0 if all(r["success"] for r in rows) else 1
    print(f"{course.name}, rider {rider.name}")
    print(f"{'method':<10} {'time':>8} {'gain':>14} {'avg P':>8} {'final E':>8} {'wall':>8}")
    for r in rows:
        flag = "" if r["success"] else "  FAILED"
        print(f"{r['method']:<10} {r['time_hms']:>8} {r['gain_s']:>7.1f}s {r['gain_pct']:>5.2f}% "
              f"{r['avg_power_w']:>6.1f} W {r['final_exertion']:>8.4f} {r['wall_time_s']:>7.3f}s{flag}")
    return 0 if all(r["success"] for r in rows) else 1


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
    except KeyboardInterrupt:
        print("pacing: interrupted", file=sys.stderr)
        return 130
