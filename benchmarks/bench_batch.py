"""Cases per second of `pacing batch` on benchmarks/batch-200.toml (issue 8).

Run from the repository root (``make bench`` runs every script)::

    python benchmarks/bench_batch.py [--repeat N]

Six runs of the same 200 cases (the proxy x 10 critical powers x 10 masses
x constant and NLP): ``--jobs 1``, ``--jobs 2`` and ``--dask local --jobs
2``, each with reuse (one built NLP per worker, each NLP case warm-started
from its sweep neighbour) and with ``--no-reuse`` (every NLP built anew and
started from constant power).  Each run is the command line in a fresh
process into an empty folder, timed from start to exit, so the figures
include starting the workers (or the LocalCluster) and writing the 200
case files and results.csv.  The script also checks that every run solved
all 200 cases and that the runs agree with each other (times to 1e-6
relative).  Then four runs of ``benchmarks/batch-200-exact.toml``, the same
cases with the exact solver in place of the NLP (issue 15): ``--jobs 1``
and ``--jobs 2``, with reuse (one `ExactSolver` per worker, each exact case
re-solved from its neighbour's contact set) and without.  It writes its
section of ``docs/benchmarks.md``.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _report import ROOT, write_section

MANIFEST = ROOT / "benchmarks" / "batch-200.toml"
#: The same 200 cases with the exact solver in place of the NLP (issue 15).
EXACT_MANIFEST = ROOT / "benchmarks" / "batch-200-exact.toml"
CONFIGS = [
    ("--jobs 1", ["--jobs", "1"]),
    ("--jobs 2", ["--jobs", "2"]),
    ("--dask local --jobs 2", ["--dask", "local", "--jobs", "2"]),
]


def run(args: list[str], out: Path, manifest: Path = MANIFEST) -> float:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "pacing", "batch", str(manifest), "--out", str(out), "--quiet",
                           *args], env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"pacing batch {' '.join(args)} failed ({done.returncode}): {done.stderr.strip()}")
    return wall


def table_stats(out: Path, method: str = "nlp") -> dict:
    with open(out / "results.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    nlp = [r for r in rows if r["method"] == method]
    cpu = [json.loads((out / "cases" / f"{r['id']}.json").read_text())["cpu_time_s"] for r in nlp]
    return {"rows": len(rows), "ok": sum(r["status"] == "ok" for r in rows),
            "nlp_wall": statistics.mean(float(r["wall_time_s"]) for r in nlp),
            "nlp_cpu": statistics.mean(cpu),
            "nlp_iter": statistics.mean(int(r["iterations"]) for r in nlp),
            "const_wall": statistics.mean(float(r["wall_time_s"]) for r in rows if r["method"] == "constant")}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1, help="runs per configuration, best kept (default 1)")
    opts = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    from pacing.batch import compare_results

    load_before = os.getloadavg()
    results = []
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
        reference = None
        for reuse in (True, False):
            for label, args in CONFIGS:
                walls = []
                for i in range(opts.repeat):
                    out = Path(tmp) / f"{len(results)}-{i}"
                    walls.append(run(args + ([] if reuse else ["--no-reuse"]), out))
                stats = table_stats(out)
                if stats["ok"] != 200:
                    raise SystemExit(f"{label}: {stats['ok']} of 200 cases ok")
                reference = reference or out / "results.csv"
                diffs = [d for d in compare_results(reference, out / "results.csv", rtol=1e-6)
                         if ": iterations:" not in d and ": warm_start:" not in d]
                if diffs:
                    raise SystemExit(f"{label}: results differ from the first run: {diffs[:3]}")
                best = min(walls)
                results.append((label, reuse, best, stats))
                print(f"{label:<24} reuse={reuse!s:<5} {best:6.1f} s  {200 / best:5.2f} cases/s  "
                      f"NLP {stats['nlp_wall'] * 1000:5.0f} ms/case (CPU {stats['nlp_cpu'] * 1000:4.0f} ms), "
                      f"{stats['nlp_iter']:.1f} iterations", flush=True)
        # the exact solver's manifest: the same cases, each exact case warm from its sweep neighbour's contact set
        exact_results = []
        for reuse in (True, False):
            for label, args in CONFIGS[:2]:
                walls = []
                for i in range(opts.repeat):
                    out = Path(tmp) / f"exact-{len(exact_results)}-{i}"
                    walls.append(run(args + ([] if reuse else ["--no-reuse"]), out, EXACT_MANIFEST))
                stats = table_stats(out, "exact")
                if stats["ok"] != 200:
                    raise SystemExit(f"exact {label}: {stats['ok']} of 200 cases ok")
                with open(out / "results.csv", newline="") as fh:
                    warm = sum(1 for r in csv.DictReader(fh) if r["method"] == "exact" and r["warm_start"])
                exact_results.append((label, reuse, min(walls), stats, warm))
                print(f"exact {label:<18} reuse={reuse!s:<5} {min(walls):6.1f} s  {200 / min(walls):5.2f} cases/s  "
                      f"exact {stats['nlp_wall'] * 1000:5.1f} ms/case, {warm} warm", flush=True)
    load_after = os.getloadavg()

    by = {(label, reuse): (wall, stats) for label, reuse, wall, stats in results}
    lines = [
        "`pacing batch benchmarks/batch-200.toml`: the proxy course (1000 segments) x 10 critical powers",
        "(360..450 W) x 10 masses (70..88 kg) x {constant, nlp} = 200 cases, chunks of 10 neighbours.",
        "Each run is the command in a fresh process into an empty folder, timed start to exit",
        f"(best of {opts.repeat}), so it includes starting the workers or the LocalCluster.",
        "*reuse*: one built NLP per worker process and each NLP case warm-started from its sweep",
        "neighbour; *no reuse* (`--no-reuse`): every NLP built anew and started from constant power.",
        "",
        "| executor | reuse | wall | cases/s | NLP case: wall | NLP case: CPU | core share | IPOPT iterations | "
        "constant case: wall |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for label, reuse, wall, stats in results:
        lines.append(f"| `{label}` | {'yes' if reuse else 'no'} | {wall:.1f} s | **{200 / wall:.2f}** | "
                     f"{stats['nlp_wall'] * 1000:.0f} ms | {stats['nlp_cpu'] * 1000:.0f} ms | "
                     f"{stats['nlp_cpu'] / stats['nlp_wall']:.0%} | {stats['nlp_iter']:.1f} | "
                     f"{stats['const_wall'] * 1000:.1f} ms |")
    speedup = by[("--jobs 1", True)][0] / by[("--jobs 2", True)][0]
    gain = by[("--jobs 1", False)][0] / by[("--jobs 1", True)][0]
    cpu_gain = by[("--jobs 1", False)][1]["nlp_cpu"] / by[("--jobs 1", True)][1]["nlp_cpu"]
    lines += [
        "",
        f"`--jobs 2` over `--jobs 1` (reuse): {speedup:.2f}x wall; reuse over no reuse (`--jobs 1`): "
        f"{gain:.2f}x wall, {cpu_gain:.2f}x CPU per NLP case.",
        "All six runs solved the 200 cases and agree on every time to 1e-6 relative (with reuse the",
        "three executors make the same solves from the same warm starts).",
        "NLP case = per case on its worker (mean over the 100 NLP cases): the constant-power baseline",
        "simulation, the warm start's re-simulation and the IPOPT solve (with `--no-reuse` also the",
        "build); CPU is the worker process's CPU time, which a busy machine disturbs less than wall time.",
        "Core share = CPU / wall of an NLP case: well below 100 % means the worker waited for a core",
        "(other jobs on the machine, or more workers than free cores), and then `--jobs 2` cannot show",
        "its speed-up (the chunks are independent, so N free cores allow up to N times the `--jobs 1`",
        "figure less the start of the workers; not measured on this machine).  Dask's CPU per case includes its worker's own threads (event",
        "loop, heartbeats), and its scheduler and nannies share the same cores.",
        f"Load average (1 min) before / after: {load_before[0]:.1f} / {load_after[0]:.1f} "
        f"on {os.cpu_count()} cores: other work on the machine slows every run alike and adds noise.",
    ]
    best_nlp = by[("--jobs 2", True)][0]
    lines += [
        "",
        "**The exact solver** (`benchmarks/batch-200-exact.toml`: the same 200 cases with `exact` in place of",
        "`nlp`; with reuse each worker keeps one `ExactSolver` of the course and each exact case re-solves from",
        "its neighbour's contact set, falling back to the cold programme where it no longer holds):",
        "",
        "| executor | reuse | wall | cases/s | exact case: wall | exact case: CPU | re-solved warm |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for label, reuse, wall, stats, warm in exact_results:
        lines.append(f"| `{label}` | {'yes' if reuse else 'no'} | {wall:.1f} s | **{200 / wall:.2f}** | "
                     f"{stats['nlp_wall'] * 1000:.1f} ms | {stats['nlp_cpu'] * 1000:.1f} ms | {warm} of 100 |")
    ex = {(label, reuse): wall for label, reuse, wall, _, _ in exact_results}
    lines += ["", f"Best with the exact solver: {200 / min(ex.values()):.1f} cases/s, against "
                  f"{200 / best_nlp:.1f} cases/s with the NLP (`--jobs 2`, reuse) in the same run.  An exact case takes "
                  "milliseconds, so starting the worker processes (Python, numba, loading the cached kernels) and "
                  "writing the case files are most of the wall time."]
    write_section("batch", "Batch runs: cases per second", "python benchmarks/bench_batch.py", "\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
