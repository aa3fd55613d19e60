"""Robustness of the NLP: every real course, five segment lengths, two riders, six models, two starts.

Run from the repository root::

    python benchmarks/bench_robustness.py                       # everything (hours)
    python benchmarks/bench_robustness.py --courses ventoux --lengths 100 200 --models realistic-cp3
    python benchmarks/bench_robustness.py --report              # only rewrite the docs section

Courses: the real files of ../shared/tracks/real (read from there, since
most are not redistributable) and the bundled proxy, each cut at 10, 20,
50, 100 and 200 m (`--segment-length`; the proxy resampled).  Riders:
``ecmi2009`` and ``tracks/riders/amateur-75kg-cp250.toml``.  Models: the
report's, W'bal alone, inertia alone, `Model.realistic()` (W'bal),
`Model.realistic(fatigue="cp3")` (the convex program of docs/model.md) and
that with a wind of 4 m/s from the west.  Each case is `nlp.solve` with its
defaults (best-constant start; W'bal also from the CP3 optimum) and again
from constant critical power: a case fails when either result is not
``success`` (IPOPT did not converge, or `simulate` did not replay the plan:
time within ``replay_rtol``, exertion at most 1 + ``replay_rtol``); the two
starts must reach the same time where the program is convex.

Every case is stored in ``benchmarks/robustness_cases.json`` (keyed by
course, length, rider and model), so subsets can be run at different times;
the section of ``docs/benchmarks.md`` is made from all stored cases.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

from _report import ROOT, write_section  # benchmarks/ is sys.path[0] when run as a script

from pacing import get_preset, load_rider, read_course
from pacing.model import Model
from pacing.solvers import nlp

REAL = ROOT.parent / "shared" / "tracks" / "real"
PROXY = ROOT / "tracks" / "ecmi2009-proxy.csv"
CASES = ROOT / "benchmarks" / "robustness_cases.json"
LENGTHS_M = (10, 20, 50, 100, 200)
RIDERS = {"ecmi2009": lambda: get_preset("ecmi2009"),
          "amateur": lambda: load_rider(ROOT / "tracks" / "riders" / "amateur-75kg-cp250.toml")}
MODELS = {"report": Model(), "W'bal": Model(fatigue="wbal"), "inertia": Model(inertia=True),
          "realistic": Model.realistic(), "realistic-cp3": Model.realistic(fatigue="cp3"),
          "windy": Model.realistic(fatigue="cp3", wind_speed_ms=4.0, wind_from_deg=270.0, name="windy")}
#: relative difference of two finish times below which they are the same optimum
SAME = 1e-6


def course_files() -> dict:
    """Short name -> path of every course."""
    files = sorted(p for p in REAL.iterdir() if p.suffix in (".gpx", ".tcx", ".gz")) if REAL.is_dir() else []
    out = {p.name.split("-")[0]: p for p in files}
    out["proxy"] = PROXY
    return out


def load(name, path, length):
    if name == "proxy":
        return read_course(path).resample(float(length))
    return read_course(path, segment_length_m=length)


def from_critical_power(course, rider, model):
    """The NLP from constant critical power (the start before the best constant power)."""
    start = nlp.simulate_start(course, rider, rider.cp_w, model, "constant")
    return nlp.solve(course, rider, model=model, warm_start=start, sensitivities=False)


def run_case(course, rider, model) -> dict:
    t0 = time.perf_counter()
    result = nlp.solve(course, rider, model=model, sensitivities=False)
    seconds = time.perf_counter() - t0
    other = from_critical_power(course, rider, model)
    e = result.extras
    return {"segments": course.n_segments, "refined": result.course.n_segments, "ok": result.success,
            "message": result.message, "T": result.total_time_s, "nit": result.nit, "seconds": seconds,
            "certified": bool(e.get("certified_global")), "replay": e.get("replay_rtol"),
            "gap": e.get("optimality_gap_s"), "wbal_start": e.get("wbal_start"),
            "wbal_times": e.get("wbal_start_times_s"), "wbal_iterations": e.get("wbal_start_iterations"),
            "wbal_wall": e.get("wbal_start_wall_s"), "cp3_iterations": e.get("cp3_iterations"),
            "cp_ok": other.success, "cp_T": other.total_time_s, "cp_nit": other.nit,
            "cp_message": other.message}


def load_cases() -> dict:
    return json.loads(CASES.read_text()) if CASES.exists() else {}


def save_cases(cases: dict) -> None:
    tmp = CASES.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(cases, indent=1, sort_keys=True))
    tmp.replace(CASES)


def report(cases: dict) -> str:
    """The docs section: a row per model over every stored case."""
    rows = ["| model | cases | converged (default / from CP) | certified | refined segments (median ratio) "
            "| iterations (median / max) | wall per case [s] (median / max) | same T / better default / "
            "better from CP | largest difference |",
            "|---|---|---|---|---|---|---|---|---|"]
    failures = []
    for name in MODELS:
        mine = {k: c for k, c in cases.items() if k.split("|")[3] == name}
        if not mine:
            continue
        vals = list(mine.values())
        both = [(k, c) for k, c in mine.items() if c["ok"] and c["cp_ok"]]
        rel = [(c["cp_T"] - c["T"]) / c["T"] for _, c in both]
        same = sum(abs(r) <= SAME for r in rel)
        ours = sum(r > SAME for r in rel)
        theirs = sum(r < -SAME for r in rel)
        worst = max(both, key=lambda kc: abs(kc[1]["cp_T"] - kc[1]["T"]), default=None)
        largest = (f"{worst[1]['cp_T'] - worst[1]['T']:+.2f} s ({worst[0].replace('|', ', ')})"
                   if worst and ours + theirs else "-")
        ratio = statistics.median(c["refined"] / c["segments"] for c in vals)
        its = [c["nit"] for c in vals]
        secs = [c["seconds"] for c in vals]
        rows.append(f"| {name} | {len(vals)} | {sum(c['ok'] for c in vals)} / {sum(c['cp_ok'] for c in vals)} | "
                    f"{sum(c['certified'] for c in vals)} | {ratio:.2f} | {statistics.median(its):.0f} / {max(its)} | "
                    f"{statistics.median(secs):.1f} / {max(secs):.1f} | {same} / {ours} / {theirs} | {largest} |")
        failures += [f"{k.replace('|', ', ')}: {c['message'] if not c['ok'] else 'from CP: ' + c['cp_message']}"
                     for k, c in mine.items() if not (c["ok"] and c["cp_ok"])]
    courses = sorted({k.split("|")[0] for k in cases})
    lengths = sorted({int(k.split("|")[1]) for k in cases})
    starts = wbal_starts(cases, courses)
    body = (f"Courses {', '.join(courses)} (`../shared/tracks/real` and the proxy) at "
            f"{', '.join(map(str, lengths))} m, riders `ecmi2009` and `tracks/riders/amateur-75kg-cp250.toml`, the "
            "models of the script; `nlp.solve` with its defaults and again from constant critical power (\"same "
            f"T\": within {SAME:g} relative; \"largest difference\": T from CP minus T from the default).  "
            "\"Converged\" means `success`: IPOPT converged and `simulate` replayed the plan.  \"Certified\": "
            "`certified_global`.  \"Refined segments\": segments of the final plan over those of the course.  "
            f"{len(cases)} cases, each stored in `benchmarks/robustness_cases.json` with the date it ran "
            f"({dates(cases)}; the machine above is the last run's).\n\n"
            + "\n".join(rows) + "\n\n" + ("Failures:\n" + "\n".join(f"- {f}" for f in failures) if failures
                                         else "No case failed.") + "\n\n" + starts)
    return body


def dates(cases: dict) -> str:
    """How many cases ran on each day."""
    days = {}
    for c in cases.values():
        day = str(c.get("date", "?"))[:10]
        days[day] = days.get(day, 0) + 1
    return ", ".join(f"{n} on {day}" for day, n in sorted(days.items()))


def wbal_starts(cases: dict, courses) -> str:
    """What W'bal's second start (from the CP3 optimum) costs and gains, per course (docs/model.md, W'bal)."""
    rows = ["| course | cases | CP3 start better / the same / constant start better / one start failed | time "
            "gained by the second start [s] (median / max) | wall of both starts over the constant start's alone "
            "(median) |", "|---|---|---|---|---|"]
    for course in courses:
        mine = [c for k, c in cases.items() if k.split("|")[0] == course and c.get("wbal_times")
                and len(c["wbal_times"]) == 2 and c.get("wbal_wall")]
        if not mine:
            continue
        gain, ratio, better, worse, failed = [], [], 0, 0, 0
        for c in mine:
            constant, cp3 = c["wbal_times"]["constant"], c["wbal_times"]["cp3"]
            wall = c["wbal_wall"]
            if wall.get("constant"):
                ratio.append(sum(v for v in wall.values() if v) / wall["constant"])
            if constant is None or cp3 is None:
                failed += 1
                continue
            gain.append(max(constant - cp3, 0.0))
            better += cp3 < constant * (1 - SAME)
            worse += constant < cp3 * (1 - SAME)
        same = len(mine) - better - worse - failed
        spread = f"{statistics.median(gain):.2f} / {max(gain):.2f}" if gain else "-"
        rows.append(f"| {course} | {len(mine)} | {better} / {same} / {worse} / {failed} | {spread} | "
                    f"{statistics.median(ratio):.1f}x |" if ratio else "-")
    return ("**W'bal's two starts** (models W'bal and realistic, every length and rider; the extras "
            "``wbal_start_times_s`` and ``wbal_start_wall_s`` of each default solve): `solve` runs W'bal from "
            "the best constant power and again from the convex CP3 optimum, and keeps the faster plan.  The time "
            "gained is the constant start's time minus the kept one's.\n\n" + "\n".join(rows))


def main(argv=None) -> int:
    files = course_files()
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--courses", nargs="*", default=list(files), help=f"of {', '.join(files)}")
    p.add_argument("--lengths", nargs="*", type=int, default=list(LENGTHS_M))
    p.add_argument("--riders", nargs="*", default=list(RIDERS))
    p.add_argument("--models", nargs="*", default=list(MODELS))
    p.add_argument("--report", action="store_true", help="only rewrite the docs section from the stored cases")
    p.add_argument("--again", action="store_true", help="run cases that are stored already")
    args = p.parse_args(argv)
    unknown = [c for c in args.courses if c not in files] + [m for m in args.models if m not in MODELS]
    if unknown:
        p.error(f"unknown {', '.join(unknown)}")
    cases = load_cases()
    if not args.report:
        riders = {name: RIDERS[name]() for name in args.riders}
        for course_name in args.courses:
            for length in args.lengths:
                course = load(course_name, files[course_name], length)
                for rider_name, rider in riders.items():
                    for model_name in args.models:
                        key = f"{course_name}|{length}|{rider_name}|{model_name}"
                        if key in cases and not args.again:
                            continue
                        case = run_case(course, rider, MODELS[model_name])
                        case["date"] = time.strftime("%Y-%m-%d %H:%M")
                        cases[key] = case
                        save_cases(cases)
                        print(f"{key:40s} n={case['segments']:5d}->{case['refined']:5d} ok={case['ok']!s:5s} "
                              f"cert={case['certified']!s:5s} it={case['nit']:5d} {case['seconds']:7.1f} s "
                              f"T={case['T']:.3f} | CP: ok={case['cp_ok']!s:5s} T={case['cp_T']:.3f}"
                              + ("" if case["ok"] else f"  {case['message']}"), flush=True)
    body = report(cases)
    print(body)
    write_section("robustness", "Robustness: every course, length, rider and model",
                  "python benchmarks/bench_robustness.py", body)
    return 0 if all(c["ok"] and c["cp_ok"] for c in cases.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
