"""Robustness of the NLP's defaults: every course, two riders, four models, two segment lengths.

Run from the repository root::

    python benchmarks/bench_robustness.py

Courses: the real files of ../shared/tracks/real (read from there, since
most are not redistributable; the Nice stage at 50 m only, it has 15,600
segments at 10 m) and the proxy (its own ~1,000 segments and resampled to
100 m).  Riders: ``ecmi2009`` and ``tracks/riders/amateur-75kg-cp250.toml``.
Models: the report's, W'bal alone, inertia alone and `Model.realistic()`.
Each case is one call of `pacing.solvers.nlp.solve` with its defaults
(cached build, best-constant initial guess, no sensitivities), and again
from constant critical power, to see how often the start changes the local
optimum of the non-convex extensions; a case fails when the result is not
``success`` (IPOPT did not converge or the plan failed the re-check by
`simulate`).  It prints every case and writes a summary per model to its
section of ``docs/benchmarks.md``.
"""
from __future__ import annotations

import statistics
import sys
import time

from _report import ROOT, write_section  # benchmarks/ is sys.path[0] when run as a script

from pacing import get_preset, load_rider, read_course
from pacing.model import Model
from pacing.solvers import nlp

REAL = ROOT.parent / "shared" / "tracks" / "real"
PROXY = ROOT / "tracks" / "ecmi2009-proxy.csv"
RIDERS = {"ecmi2009": lambda: get_preset("ecmi2009"),
          "amateur": lambda: load_rider(ROOT / "tracks" / "riders" / "amateur-75kg-cp250.toml")}
MODELS = {"report": Model(), "W'bal": Model(fatigue="wbal"), "inertia": Model(inertia=True),
          "realistic": Model.realistic()}


def courses():
    """(label, Course) pairs."""
    files = sorted(p for p in REAL.iterdir() if p.suffix in (".gpx", ".tcx", ".gz")) if REAL.is_dir() else []
    for path in files:
        for length in (50,) if "nice" in path.name else (10, 100):
            yield f"{path.name.split('-')[0]} {length} m", read_course(path, segment_length_m=length)
    proxy = read_course(PROXY)
    yield "proxy", proxy
    yield "proxy 100 m", proxy.resample(100.0)


#: relative difference of two finish times below which they are the same optimum
SAME = 1e-6


def explain(failures) -> str:
    """The failures, sorted by cause (docs/model.md, "Where one step is too coarse")."""
    if not failures:
        return "No case failed."
    causes = {
        "IPOPT declares the problem locally infeasible: the inertia step cannot carry the rider up a wall":
            lambda m: m.startswith("Infeasible_Problem_Detected") and "one step cannot carry" in m,
        "IPOPT converges, but its plan brakes where no speed limit is, to crawl up a wall, and `simulate` "
        "(which brakes only at limits) cannot replay it":
            lambda m: m.startswith("Solve_Succeeded") and "one step cannot carry" in m,
    }
    lines, left = ["Failures:"], list(failures)
    for cause, match in causes.items():
        hits = [case for case, message in left if match(message)]
        left = [(case, message) for case, message in left if not match(message)]
        if hits:
            lines.append(f"- {cause}: {'; '.join(hits)}.")
    lines += [f"- {case}: {message}" for case, message in left]
    return "\n".join(lines)


def from_critical_power(course, rider, model):
    """The NLP from constant critical power (the start before the best constant power)."""
    start = nlp.simulate_start(course, rider, rider.cp_w, model, "constant")
    return nlp.solve(course, rider, model=model, warm_start=start, sensitivities=False)


def main() -> int:
    riders = {name: make() for name, make in RIDERS.items()}
    rows = {name: [] for name in MODELS}
    t_start = time.perf_counter()
    for label, course in courses():
        for rider_name, rider in riders.items():
            for model_name, model in MODELS.items():
                t0 = time.perf_counter()
                result = nlp.solve(course, rider, model=model, sensitivities=False)
                seconds = time.perf_counter() - t0
                other = from_critical_power(course, rider, model)
                rows[model_name].append(dict(nit=result.nit, seconds=seconds, ok=result.success,
                                             case=f"{label}, {rider_name}", message=result.message,
                                             T=result.total_time_s, cp_ok=other.success, cp_nit=other.nit,
                                             cp_T=other.total_time_s))
                print(f"{label:14s} n={course.n_segments:5d} {rider_name:8s} {model_name:9s} "
                      f"success={result.success!s:5s} iterations={result.nit:4d} {seconds:6.2f} s "
                      f"T={result.total_time_s:.4f} | from CP: success={other.success!s:5s} "
                      f"iterations={other.nit:4d} T={other.total_time_s:.4f} "
                      f"{'' if result.success else result.message}", flush=True)
    table = ["| model | cases | converged | iterations (median / max) | wall per case [s] (median / max) "
             "| from CP: converged | from CP: iterations (median / max) | both converged: same T / better "
             "from the default / better from CP | largest difference |",
             "|---|---|---|---|---|---|---|---|---|"]
    failures = []
    for name, cases in rows.items():
        its, secs = [c["nit"] for c in cases], [c["seconds"] for c in cases]
        cp_its = [c["cp_nit"] for c in cases]
        failures += [(f"{name}: {c['case']}", c["message"]) for c in cases if not c["ok"]]
        both = [c for c in cases if c["ok"] and c["cp_ok"]]
        rel = [(c["cp_T"] - c["T"]) / c["T"] for c in both]
        same = sum(abs(r) <= SAME for r in rel)
        ours = sum(r > SAME for r in rel)
        theirs = sum(r < -SAME for r in rel)
        worst = max(both, key=lambda c: abs(c["cp_T"] - c["T"]), default=None)
        largest = (f"{worst['cp_T'] - worst['T']:+.2f} s ({worst['case']})" if worst and ours + theirs else "-")
        table.append(f"| {name} | {len(cases)} | {sum(c['ok'] for c in cases)} | {statistics.median(its):.0f} / "
                     f"{max(its)} | {statistics.median(secs):.2f} / {max(secs):.2f} | "
                     f"{sum(c['cp_ok'] for c in cases)} | {statistics.median(cp_its):.0f} / {max(cp_its)} | "
                     f"{same} / {ours} / {theirs} | {largest} |")
    total = time.perf_counter() - t_start
    print("\n".join(table))
    body = ("Every real course of `../shared/tracks/real` at 10 m and 100 m segments (the Nice stage at 50 m) "
            "and the proxy (its own segments and 100 m), riders `ecmi2009` and "
            "`tracks/riders/amateur-75kg-cp250.toml`, four models; `nlp.solve` with its default options and "
            "initial guess (the best constant power), and again from constant critical power.  Under the "
            "report's model the problem is convex and both starts must reach the same time; under the "
            "extensions it is not, and the start decides which local optimum IPOPT finds (\"same T\": within "
            f"{SAME:g} relative; \"largest difference\": T from CP minus T from the default).  "
            f"{total / 60:.0f} minutes in all, one case at a time.\n\n" + "\n".join(table)
            + "\n\n" + explain(failures))
    write_section("robustness", "Robustness: every course, rider and model", "python benchmarks/bench_robustness.py",
                  body)
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
