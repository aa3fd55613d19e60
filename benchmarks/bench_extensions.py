"""Speed and robustness with every extension on (issue 6, item 7).

The riderman time-trial course (17 km, ../shared/tracks/real, not
redistributable, so read from there) with `Model.realistic()` and the
amateur rider of tracks/riders, at segment lengths from 10 m to 200 m:
`nlp.solve` with a fresh build (``reuse=False``: every round of refinement
builds its problem), so build and solve together; IPOPT iterations over
all starts and rounds, success, the segments after refinement.  Best of a
few repeats, since other work may share the 2 cores.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

from _report import ROOT, write_section  # benchmarks/ is sys.path[0] when run as a script

from pacing import load_rider, read_course
from pacing.model import Model
from pacing.solvers import nlp

COURSE = ROOT.parent / "shared" / "tracks" / "real" / "riderman-itt-17km-course.gpx"
RIDER = ROOT / "tracks" / "riders" / "amateur-75kg-cp250.toml"
LENGTHS_M = (10, 15, *range(20, 201, 10))
REPEATS = 3


def main() -> int:
    if not COURSE.exists():
        print(f"{COURSE} is absent: this benchmark needs ../shared/tracks/real", file=sys.stderr)
        return 0
    rider = load_rider(RIDER)
    model = Model.realistic()
    rows = ["| segment length | segments (refined) | build [s] | total [s] | iterations | success | time |",
            "|---|---|---|---|---|---|---|"]
    summary = []
    for length in LENGTHS_M:
        course = read_course(COURSE, segment_length_m=length)
        best = None
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            result = nlp.solve(course, rider, model=model, reuse=False)
            t2 = time.perf_counter()
            if best is None or t2 - t0 < best[1]:
                best = (result.extras["build_time_s"], t2 - t0, result)
        build, total, result = best
        line = (f"| {length} m | {course.n_segments} ({result.course.n_segments}) | {build:.3f} | {total:.3f} | "
                f"{result.nit} | {result.success} | {result.summary()['time_hms']} |")
        print(line, flush=True)
        rows.append(line)
        summary.append((length, total, result.success))
    worst = max(summary, key=lambda r: r[1])
    converged = all(ok for _, _, ok in summary)
    verdict = (f"Target (issue 6, item 7): under 2 s build included and converged at every length from 10 m to "
               f"200 m.  Converged at all {len(summary)} lengths: {'yes' if converged else 'NO'}; slowest "
               f"{worst[1]:.2f} s at {worst[0]} m: {'met' if converged and worst[1] < 2.0 else 'NOT met'}.")
    print(verdict)
    body = ("Riderman ITT course (17.2 km), `Model.realistic()` (inertia with a standing start, W'bal, "
            "efficiency 0.976, air density from altitude, cornering limit with grip 0.6), rider "
            "`tracks/riders/amateur-75kg-cp250.toml`; a fresh build at each length, best of "
            f"{REPEATS}.\n\n" + verdict + "\n\n" + "\n".join(rows))
    write_section("extensions", "Every extension on: the riderman course", "python benchmarks/bench_extensions.py",
                  body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
