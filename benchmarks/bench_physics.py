"""Time `pacing.physics.speed_from_power` on 1,000,000 random segments.

Issue 2 asks for "1,000,000 segments in well under 0.1 s".  The segments mix
climbs, flats and descents (grade uniform in -30 % .. +30 %, power uniform
in 0 .. 1200 W, zero power only where the rider still rolls), so every
branch of the cubic's solution is exercised.  Reports the best and the
median of several repeats, plus the per-call cost on a 1,000-segment course
(the size the heuristic solver calls it on, where numpy's per-call overhead
dominates), and writes the ``physics`` section of ``docs/benchmarks.md``.

Run: ``python benchmarks/bench_physics.py [--repeats N] [--no-write]``
"""
from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
from _report import write_section  # benchmarks/ is sys.path[0] when run as a script

from pacing.physics import speed_from_power

RIDER = dict(mass_kg=80.0, crr=0.003, cda_m2=0.39, rho_kg_m3=1.2, g_ms2=9.81)  # the report's (ecmi2009)


def segments(n: int, seed: int = 2009):
    """`n` random (power [W], grade [-]) pairs; no segment where the rider would stop."""
    rng = np.random.default_rng(seed)
    grade = rng.uniform(-0.30, 0.30, n)
    power = rng.uniform(0.0, 1200.0, n)
    power[rng.random(n) < 0.05] = 0.0  # some coasting ...
    power[(power == 0) & (grade >= -RIDER["crr"])] = 1.0  # ... but only where it rolls
    return power, grade


def timings(power, grade, repeats: int, number: int = 1) -> tuple[list[float], list[float]]:
    """Wall and CPU seconds per call, `repeats` times (each the mean of `number` calls).

    CPU time (of this process) is what the code costs; wall time is what a
    user waits, and grows when other jobs share the cores.
    """
    speed_from_power(power, grade, **RIDER)  # warm up
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(number):
            speed_from_power(power, grade, **RIDER)
        wall.append((time.perf_counter() - t0) / number)
        cpu.append((time.process_time() - c0) / number)
    return wall, cpu


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--no-write", action="store_true", help="print only, leave docs/benchmarks.md alone")
    args = parser.parse_args(argv)

    n = 1_000_000
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    power, grade = segments(n)
    big, big_cpu = timings(power, grade, args.repeats)
    small_p, small_s = segments(1_000, seed=1)
    small, small_cpu = timings(small_p, small_s, args.repeats, number=200)
    share = {
        "climbs (s > -crr)": float(np.mean(grade > -RIDER["crr"])),
        "descents, one real root": 0.0,
        "descents, three real roots": 0.0,
    }
    # which closed form each descent takes: c = Q / (2 r^3) above or below 1
    a = 0.5 * RIDER["rho_kg_m3"] * RIDER["cda_m2"]
    p = RIDER["mass_kg"] * RIDER["g_ms2"] * (RIDER["crr"] + grade) / a
    desc = p < 0
    c = (power[desc] / a) / (2 * np.sqrt(-p[desc] / 3) ** 3)
    share["descents, one real root"] = float(np.sum(c > 1) / n)
    share["descents, three real roots"] = float(np.sum(c <= 1) / n)

    best, median = min(big), statistics.median(big)
    lines = [
        f"`speed_from_power` on {n:,} random segments (grade uniform -30 %..+30 %, power uniform "
        f"0..1200 W with 5 % coasting), the report's rider, {args.repeats} repeats:",
        "",
        "| case | wall, best | wall, median | CPU, best |",
        "|---|---:|---:|---:|",
        f"| {n:,} segments, one call | {best * 1e3:.1f} ms | {median * 1e3:.1f} ms | {min(big_cpu) * 1e3:.1f} ms |",
        f"| 1,000 segments, one call (mean of 200) | {min(small) * 1e6:.0f} us | "
        f"{statistics.median(small) * 1e6:.0f} us | {min(small_cpu) * 1e6:.0f} us |",
        "",
        f"Throughput {n / best / 1e6:.0f} million segments per second (best).  The issue's target is "
        f"1,000,000 segments in well under 0.1 s: the best run takes {best / 0.1:.0%} of it, "
        f"the median {median / 0.1:.0%}.",
        "",
        f"Load average at the start: {load:.2f} on {os.cpu_count()} cores (the median suffers first "
        "when other jobs share the machine).",
        "",
        "Mix of the sample: " + ", ".join(f"{k} {v:.0%}" for k, v in share.items()) + ".",
        "The closed form's three branches are evaluated in float32 on the whole array and picked",
        "by 0/1 masks (no branch mispredictions, so the cost does not depend on the mix), then two",
        "float64 Newton steps restore full double precision.  Accuracy (1e-9 relative required;",
        "1e-15 held against a 50-digit Cardano) is tested in `tests/test_physics.py`, not here.",
    ]
    body = "\n".join(lines)
    print(body)
    if not args.no_write:
        write_section("physics", "Physics: speed from power", "python benchmarks/bench_physics.py", body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
