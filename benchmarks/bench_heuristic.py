"""One loop of the report's heuristic on the ecmi2009 proxy: fast version vs the plain MATLAB port.

Run from the repository root (``make bench`` runs every script)::

    python benchmarks/bench_heuristic.py

Settings: deltaP = 10 W, Pd = 0 W, initial power 435 W (the defaults), seed
2009.  The fast version is timed over several repetitions of the same loop
(same seed, so the same work), the plain port (``tests/heuristic_oracle.py``,
O(n) recomputation and O(n^2) exhaustion test per step) once.  Both get the
same random stream; the script also checks that they chose the same
segments and returned the same powers.  It writes its section of
``docs/benchmarks.md``.
"""
from __future__ import annotations

import importlib.util
import os
import statistics
import time
from pathlib import Path

import numpy as np
from _report import ROOT, write_section

from pacing import get_preset, read_course
from pacing.solvers import heuristic

SEED = 2009
DELTA_P = 10.0
REPEAT = 11


def load_oracle():
    """tests/heuristic_oracle.py, imported by path (tests/ is not a package on sys.path)."""
    path = ROOT / "tests" / "heuristic_oracle.py"
    spec = importlib.util.spec_from_file_location("heuristic_oracle", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main() -> int:
    course = read_course(ROOT / "tracks" / "ecmi2009-proxy.csv")
    rider = get_preset("ecmi2009")
    oracle = load_oracle()
    load = os.getloadavg()[0]

    fast_times = []
    for _ in range(REPEAT):
        trace = []
        t0 = time.perf_counter()
        fast = heuristic.distribute_power(course, rider, loops=1, rng=SEED, delta_p_w=DELTA_P, trace=trace)
        fast_times.append(time.perf_counter() - t0)
    fast_trace = trace
    t0 = time.perf_counter()
    twenty = heuristic.solve(course, rider, loops=20, rng=SEED, delta_p_w=DELTA_P)
    twenty_s = time.perf_counter() - t0

    print("running the plain port once (about a minute) ...", flush=True)
    oracle_trace = []
    t0 = time.perf_counter()
    slow = oracle.distribute_power(rider.cp_w, DELTA_P, course, rider, 1, SEED, 0.0, trace=oracle_trace)
    oracle_s = time.perf_counter() - t0

    same = fast_trace == oracle_trace and np.array_equal(fast.best_power_w, slow["best_power_w"])
    fast_med, fast_min = statistics.median(fast_times), min(fast_times)
    speedup = oracle_s / fast_med
    steps, draws = fast.loop_steps[0], fast.draws
    body = f"""
One loop on `tracks/ecmi2009-proxy.csv` ({course.n_segments} segments), rider `ecmi2009`,
deltaP = {DELTA_P:g} W, Pd = 0 W, initial power 435 W, seed {SEED}: {draws} draws,
{steps} accepted steps, finish time {fast.loop_times_s[0]:.1f} s.

| implementation | one loop | per draw |
|---|---|---|
| fast (`pacing.solvers.heuristic`), median of {REPEAT} | {fast_med * 1e3:.1f} ms (min {fast_min * 1e3:.1f} ms) | {fast_med / draws * 1e6:.1f} us |
| plain MATLAB port (`tests/heuristic_oracle.py`), once | {oracle_s:.1f} s | {oracle_s / draws * 1e3:.2f} ms |

Speed-up: **{speedup:.0f}x** on the median, {oracle_s / fast_min:.0f}x on the best (target >= 100x);
fast loop {fast_med:.3f} s (target < 1 s).
Same draws, same outcomes and bitwise the same powers from both: **{"yes" if same else "NO"}**.

20 loops (`pacing solve tracks/ecmi2009-proxy.csv --method heuristic --loops 20 --seed {SEED} --delta-p 10`,
library call, table of levels built once): {twenty_s:.2f} s, best {twenty.total_time_s:.1f} s.

Load average at the start: {load:.2f} on {os.cpu_count()} cores (other jobs on the machine slow
both, the median first).  The fast loop's time includes building the table of power levels (speeds,
times, exertion increments and gains of every power a segment can take),
which 20 loops share.
"""
    print(body)
    write_section("heuristic", "The report's heuristic: fast version vs plain port",
                  "python benchmarks/bench_heuristic.py", body)
    if not same:
        print("warning: the fast version and the port disagree", flush=True)
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
