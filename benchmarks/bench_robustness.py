"""Robustness of the NLP's defaults: every course, two riders, four models, two segment lengths.

Run from the repository root::

    python benchmarks/bench_robustness.py

Courses: the real files of ../shared/tracks/real (read from there, since
most are not redistributable; the Nice stage at 50 m only, it has 15,600
segments at 10 m) and the proxy (its own ~1,000 segments and resampled to
100 m).  Riders: ``ecmi2009`` and ``tracks/riders/amateur-75kg-cp250.toml``.
Models: the report's, W'bal alone, inertia alone and `Model.realistic()`.
Each case is one call of `pacing.solvers.nlp.solve` with its defaults
(cached build, best-constant initial guess, no sensitivities); a case
fails when the result is not ``success`` (IPOPT did not converge or the
plan failed the re-check by `simulate`).  It prints every case and writes
a summary per model to its section of ``docs/benchmarks.md``.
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


def explain(failures) -> str:
    """The failures, and which of them the inertia step explains (docs/model.md)."""
    if not failures:
        return "No case failed."
    step = [case for case, message in failures if "one step cannot carry" in message]
    text = "Failures: " + "; ".join(case for case, _ in failures) + "."
    if len(step) == len(failures):
        text += (" In every one the plan's re-check stops where the inertia step cannot carry the rider up a "
                 "wall (docs/model.md, \"Where one step is too coarse\").")
    return text


def main() -> int:
    riders = {name: make() for name, make in RIDERS.items()}
    rows = {name: [] for name in MODELS}  # (iterations, seconds, success, label)
    t_start = time.perf_counter()
    for label, course in courses():
        for rider_name, rider in riders.items():
            for model_name, model in MODELS.items():
                t0 = time.perf_counter()
                result = nlp.solve(course, rider, model=model, sensitivities=False)
                seconds = time.perf_counter() - t0
                rows[model_name].append((result.nit, seconds, result.success, f"{label}, {rider_name}",
                                         result.message))
                print(f"{label:14s} n={course.n_segments:5d} {rider_name:8s} {model_name:9s} "
                      f"success={result.success!s:5s} iterations={result.nit:4d} {seconds:6.2f} s "
                      f"{'' if result.success else result.message}", flush=True)
    table = ["| model | cases | converged | iterations (median / max) | wall per case [s] (median / max) |",
             "|---|---|---|---|---|"]
    failures = []
    for name, cases in rows.items():
        its = [c[0] for c in cases]
        secs = [c[1] for c in cases]
        ok = sum(c[2] for c in cases)
        failures += [(f"{name}: {c[3]}", c[4]) for c in cases if not c[2]]
        table.append(f"| {name} | {len(cases)} | {ok} | {statistics.median(its):.0f} / {max(its)} | "
                     f"{statistics.median(secs):.2f} / {max(secs):.2f} |")
    total = time.perf_counter() - t_start
    print("\n".join(table))
    body = ("Every real course of `../shared/tracks/real` at 10 m and 100 m segments (the Nice stage at 50 m) "
            "and the proxy (its own segments and 100 m), riders `ecmi2009` and "
            "`tracks/riders/amateur-75kg-cp250.toml`, four models; `nlp.solve` with its default options and "
            f"initial guess; {total / 60:.0f} minutes in all, one case at a time.\n\n" + "\n".join(table)
            + "\n\n" + explain(failures))
    write_section("robustness", "Robustness: every course, rider and model", "python benchmarks/bench_robustness.py",
                  body)
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
