"""``pacing demo``: the main job on the bundled proxy of the report's course."""
from __future__ import annotations

from pathlib import Path

from ..errors import SolveError


def register(sub) -> None:
    from .args import folder
    from .solve import add_plan_args

    p = sub.add_parser("demo", help="the main job on the bundled proxy of the report's course")
    p.add_argument("--out", type=folder, default=Path("demo-out"), help="folder for figures and tables (default demo-out)")
    p.add_argument("--loops", type=int, default=20, help="heuristic loops (default 20)")
    add_plan_args(p, default="km", targets=False)
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--debug", action="store_true")
    p.set_defaults(func=cmd_demo)


def cmd_demo(args) -> int:
    from ..output import write_result
    from ..plan import power_plan
    from ..plots import save_figures
    from ..report import RESULTS, constant_table, proxy_course
    from ..result import hms
    from ..rider import get_preset
    from ..run import gain, solve
    from ..solvers import HeuristicOptions

    course, rider = proxy_course(), get_preset("ecmi2009")
    heuristic = HeuristicOptions(loops=args.loops, progress=not args.quiet)  # checks --loops
    print(f"Constant power on {course.name} ({course.length_m / 1000:.2f} km), rider ecmi2009:")
    print(f"{'power':>7}  {'ours':>8}  {'report':>8}  {'diff':>6}")
    for r in constant_table(course, rider).itertuples(index=False):
        print(f"{r.power_w:>5} W  {r.time_hms:>8}  {r.report_hms:>8}  {r.diff_s:+5.1f}s")
    results = {}
    for method, opts in (("constant", None), ("heuristic", heuristic), ("nlp", None)):
        results[method] = r = solve(course, rider, method, options=opts)
        if not r.success:
            raise SolveError(f"{method} on {course.name}: {r.message} (status {r.status})")
    print(f"\nSolvers (heuristic: {heuristic.loops} loops, seed {heuristic.rng}, deltaP {heuristic.delta_p_w:g} W, "
          "Pd 0 W; NLP: IPOPT), report from its sections 3 and 6:")
    print(f"{'method':<10} {'ours':>8} {'gain':>14} {'avg P':>8} {'final E':>8} {'wall':>8}   "
          f"{'report':>8} {'avg P':>7} {'final E':>8}")
    for method, r in results.items():
        g = gain(r, results["constant"])
        ref_t, ref_p, ref_e = RESULTS.get(method, (None, None, None))
        ref = (f"{hms(ref_t):>8} {ref_p:>5.0f} W {'-' if ref_e is None else f'{ref_e:.4f}':>8}" if ref_t
               else f"{'-':>8} {'-':>7} {'-':>8}")
        print(f"{method:<10} {hms(r.total_time_s):>8} {g['gain_s']:>7.1f}s {g['gain_pct']:>5.2f}% "
              f"{r.avg_power_w:>6.1f} W {r.final_exertion:>8.4f} {r.wall_time_s:>7.3f}s   {ref}")
    from .solve import print_plan

    plans = {method: power_plan(r, by=args.plan) for method, r in results.items()}
    print_plan(plans["nlp"])
    out = Path(args.out)
    written = []
    for method, r in results.items():
        written += write_result(r, out / method, plan=plans[method])
    written += save_figures(results, out, svg=args.svg)
    print(f"\nwrote {len(written)} files to {out}/: figures (*.png{', *.svg' if args.svg else ''}) and "
          f"{', '.join(results)}/{{segments.csv, summary.json, plan.csv}}")
    return 0
