"""Realistic physics as a convex program (issue 14): speed, iterations, refinement, distance from the ODE.

Run from the repository root::

    python benchmarks/bench_realistic.py

1. The done-when command on the recorded Ventoux ride (../shared/tracks/real,
   not redistributable, read from there): ``pacing solve ... --preset
   realistic --fatigue cp3 --segment-length 100``, the whole command in a
   fresh process, best and median of 5 (the machine's load moves single
   runs by 10-20 %); and the library call's read and solve times.
   Then what a rider runs (`RIDER_COMMAND`: the preset's W'bal, with the
   targets and the gain-kept curve of ``--out``), once, wall and CPU.
2. `Model.realistic(fatigue="cp3")` on the proxy resampled to 10,000 and
   100,000 segments: `nlp.solve` with a fresh build (``reuse=False``), its
   IPOPT iterations and refinement rounds; W'bal (`Model.realistic()`) at
   10,000 too.
3. How far the NLP's step is from the ODE: on Ventoux at 10 to 200 m, the
   plan's time, `simulate`'s replay with the step (the default) and with
   `exact_ride` (the exact ride of the same powers), and the NLP with
   `exact_ride` (refined until the exact ride replays its plan).
"""
from __future__ import annotations

import json
import subprocess
import sys
import time

from _report import ROOT, write_section  # benchmarks/ is sys.path[0] when run as a script

from pacing import get_preset, load_rider, read_course, simulate
from pacing.model import Model
from pacing.solvers import nlp

VENTOUX = ROOT.parent / "shared" / "tracks" / "real" / "ventoux-bedoin-nesque-recorded.gpx"
PROXY = ROOT / "tracks" / "ecmi2009-proxy.csv"
RIDER = ROOT / "tracks" / "riders" / "amateur-75kg-cp250.toml"
COMMAND = ["pacing", "solve", "../shared/tracks/real/ventoux-bedoin-nesque-recorded.gpx", "--rider",
           "amateur-75kg-cp250", "--preset", "realistic", "--fatigue", "cp3", "--segment-length", "100", "--json"]
#: What a rider runs: the preset as it is (W'bal), its targets and the gain-kept curve written (the folder last).
RIDER_COMMAND = ["pacing", "solve", "../shared/tracks/real/ventoux-bedoin-nesque-recorded.gpx", "--rider",
                 "amateur-75kg-cp250", "--preset", "realistic", "--json", "--out"]


def whole_command(repeats: int = 5):
    """`COMMAND` in fresh processes, the best and the median of `repeats` [s], and the summary.

    Modules are byte-compiled as after an installation.

    Python writes them on a first run unless ``PYTHONDONTWRITEBYTECODE`` is
    set (as on some CI machines): it is lifted for the command, so that the
    timed runs import compiled modules instead of compiling ``pacing``.
    """
    import os

    import statistics

    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        run = subprocess.run([sys.executable, "-m", *COMMAND], cwd=ROOT, capture_output=True, text=True, env=env)
        times.append(time.perf_counter() - t0)
        if run.returncode != 0:
            raise SystemExit(f"{' '.join(COMMAND)} failed: {run.stderr.strip()}")
        out = json.loads(run.stdout)
    return min(times), statistics.median(times), out


def rider_command():
    """`RIDER_COMMAND` once, into a fresh folder: its wall and CPU time [s] and its summary."""
    import resource
    import tempfile

    with tempfile.TemporaryDirectory() as out:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        run = subprocess.run([sys.executable, "-m", *RIDER_COMMAND, out], cwd=ROOT, capture_output=True, text=True)
        seconds = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if run.returncode != 0:
        raise SystemExit(f"{' '.join(RIDER_COMMAND)} failed: {run.stderr.strip()}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return seconds, cpu, json.loads(run.stdout)


def library_parts(rider):
    t0 = time.perf_counter()
    course = read_course(VENTOUX, segment_length_m=100)
    t1 = time.perf_counter()
    result = nlp.solve(course, rider, model=Model.realistic(fatigue="cp3"), sensitivities=False)
    return t1 - t0, time.perf_counter() - t1, result


def large(n, fatigue):
    rider = get_preset("ecmi2009")
    proxy = read_course(PROXY)
    course = proxy.resample(proxy.length_m / n)
    t0 = time.perf_counter()
    result = nlp.solve(course, rider, model=Model.realistic(fatigue=fatigue), sensitivities=False, reuse=False)
    return course.n_segments, time.perf_counter() - t0, result


def rounds(result) -> str:
    return " + ".join(str(r["iterations"]) + (f" (+{r['tight_iterations']} tight)" if "tight_iterations" in r else "")
                      for r in result.extras.get("refinement", [])) or str(result.nit)


def main() -> int:
    if not VENTOUX.exists():
        print(f"{VENTOUX} is absent: this benchmark needs ../shared/tracks/real", file=sys.stderr)
        return 0
    rider = load_rider(RIDER)
    lines = []
    # ---- 1. the done-when command ------------------------------------------
    seconds, median, summary = whole_command()
    read_s, solve_s, result = library_parts(rider)
    lines += ["### The Ventoux ride at 100 m, realistic physics with CP3", "",
              f"`{' '.join(COMMAND)}`: **{seconds:.2f} s** the whole command (best of 5, median {median:.2f} s, "
              f"modules byte-compiled; target < 2 s: "
              f"{'NOT met' if seconds >= 2 else 'met' if median < 2 else 'met by the best run only'}), "
              f"certified_global {summary['certified_global']}, "
              f"{summary['total_time_s']:.1f} s, {summary['iterations']} IPOPT iterations, "
              f"{summary['segments']} segments after refinement (1,989 before).  In the library: reading and "
              f"cleaning the GPX {read_s:.2f} s, `nlp.solve` {solve_s:.2f} s (rounds of IPOPT iterations: "
              f"{rounds(result)}; the rest of the command is Python's start and the imports).", ""]
    print("\n".join(lines[-2:]), flush=True)
    seconds, cpu, summary = rider_command()
    starts = summary["wbal_start_wall_s"]
    lines += [f"What a rider runs, `{' '.join(RIDER_COMMAND)} DIR` (W'bal, with the targets per climb and the "
              f"gain-kept curve of 5 to 200 targets): **{seconds:.0f} s** (once; {cpu:.0f} s of CPU), "
              f"the ride {summary['total_time_s']:.1f} s; of the wall time, the optimum "
              f"{summary['wall_time_s']:.1f} s (the CP3 optimum, then W'bal from it {starts['cp3']:.1f} s and from "
              f"constant power "
              f"{starts['constant']:.1f} s), the rest the held targets and the curve (`pacing.targets`).", ""]
    print(lines[-2], flush=True)
    # ---- 2. large courses ----------------------------------------------------
    table = ["| segments | model | solve [s] (build included) | IPOPT iterations (per round) | segments after "
             "refinement | certified | target |", "|---:|---|---:|---|---:|---|---|"]
    for n, fatigue, target in ((10_000, "cp3", 3.0), (100_000, "cp3", 40.0), (10_000, "wbal", None)):
        segments, secs, res = large(n, fatigue)
        verdict = "-" if target is None else (f"< {target:g} s: " + ("met" if secs < target and res.success
                                                                     else "NOT met"))
        table.append(f"| {segments:,} | realistic ({fatigue}) | {secs:.2f} | {res.nit} ({rounds(res)}) | "
                     f"{res.course.n_segments:,} | {res.extras['certified_global']} | {verdict} |")
        print(table[-1], flush=True)
    lines += ["### Large courses", "", "The proxy resampled to equal segments, rider `ecmi2009`, a fresh build "
              "(`reuse=False`).", ""] + table + [""]
    # ---- 3. the step and the ODE ------------------------------------------------
    exact = Model.realistic(fatigue="cp3", exact_ride=True)
    rows = ["| segment length | segments (refined) | NLP [s] | replay, step | replay, exact ride | NLP with "
            "exact_ride [s] (segments, wall) |", "|---|---|---:|---:|---:|---|"]
    for length in (200, 100, 50, 20, 10):
        course = read_course(VENTOUX, segment_length_m=length)
        res = nlp.solve(course, rider, model=Model.realistic(fatigue="cp3"), sensitivities=False)
        t_nlp = res.extras["nlp_time_s"]
        step = simulate(res.course, rider, res.power_w, model=res.model).total_time_s
        ride = simulate(res.course, rider, res.power_w, model=res.model.replace(exact_ride=True)).total_time_s
        t0 = time.perf_counter()
        ex = nlp.solve(course, rider, model=exact, sensitivities=False)
        rows.append(f"| {length} m | {course.n_segments} ({res.course.n_segments}) | {t_nlp:.1f} | "
                    f"{(step - t_nlp) / t_nlp:+.1e} | {(ride - t_nlp) / t_nlp:+.1e} | {ex.total_time_s:.1f} "
                    f"({ex.course.n_segments}, {time.perf_counter() - t0:.1f} s, {'ok' if ex.success else 'FAILED'}) |")
        print(rows[-1], flush=True)
    lines += ["### The NLP's step and the ODE", "",
              "On the Ventoux ride, rider amateur, `Model.realistic(fatigue=\"cp3\")`: the optimal plan's time, "
              "`simulate`'s replay of its powers with the NLP's step where it is a ride (the default) and with "
              "the exact ride of the ODE everywhere (`exact_ride`), relative to the NLP; and the NLP with "
              "`exact_ride`, which cuts segments until the exact ride replays its plan to 0.1 %.", ""] + rows
    body = "\n".join(lines)
    write_section("realistic", "Realistic physics as a convex program", "python benchmarks/bench_realistic.py",
                  body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
