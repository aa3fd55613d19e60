"""The full-size checks of issue 8 on benchmarks/batch-200.toml (200 cases).

Run from the repository root::

    python benchmarks/check_batch_200.py [--work DIR] [--doc]

1. ``pacing batch benchmarks/batch-200.toml --out A --jobs 2`` and
   ``--out B --dask local --jobs 2`` give the same results.csv (every
   column but wall time; numbers to 1e-6 relative).
2. ``--out C --jobs 2`` stopped with SIGTERM once 50 case files are
   written (about half the run's time: the NLP chunks run first, so it
   stops in the middle of NLP chunks and the rerun warm-starts from case
   files) leaves a consistent folder (exit 143, no temporary files, every
   case file whole, results.csv with one row per case and the unfinished
   ones ``pending``); the same command again finishes it, and C's
   results.csv is the same as A's.

Exit status 0 when every check holds.  ``--doc`` writes the outcome as
the ``batch-checks`` section of docs/benchmarks.md.  The slow test
``tests/test_batch.py::test_batch_200_full_size_checks`` runs this script.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MANIFEST = ROOT / "benchmarks" / "batch-200.toml"
N_CASES = 200
KILL_AFTER = 50


def command(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "pacing", "batch", str(MANIFEST), "--out", str(out), "--quiet", *extra]


def env() -> dict:
    return dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def run(out: Path, *extra: str) -> float:
    t0 = time.perf_counter()
    done = subprocess.run(command(out, *extra), env=env(), capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"FAIL: {' '.join(command(out, *extra))} exited {done.returncode}: {done.stderr.strip()}")
    return time.perf_counter() - t0


def rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def same_tables(a: Path, b: Path) -> tuple[list[str], bool]:
    """(differences beyond 1e-6, whether every column but wall time is identical text)."""
    from pacing.batch import compare_results

    diffs = compare_results(a, b, rtol=1e-6)
    strip = lambda p: [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows(p)]  # noqa: E731
    return diffs, strip(a) == strip(b)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, help="folder for the output folders (default: a temporary one)")
    parser.add_argument("--doc", action="store_true", help="write the batch-checks section of docs/benchmarks.md")
    opts = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    work = opts.work or Path(tempfile.mkdtemp(prefix="check-batch-200-"))
    work.mkdir(parents=True, exist_ok=True)
    a, b, c = work / "jobs2", work / "dask", work / "killed"
    report, ok = [], True

    def check(cond: bool, text: str) -> None:
        nonlocal ok
        ok &= bool(cond)
        report.append(f"- {'ok' if cond else 'FAILED'}: {text}")
        print(report[-1], flush=True)

    t_a = run(a, "--jobs", "2")
    t_b = run(b, "--dask", "local", "--jobs", "2")
    statuses = {r["status"] for r in rows(a / "results.csv")}
    check(len(rows(a / "results.csv")) == N_CASES and statuses == {"ok"},
          f"`--jobs 2`: {N_CASES} rows, all ok ({t_a:.1f} s)")
    diffs, identical = same_tables(a / "results.csv", b / "results.csv")
    check(not diffs, f"`--dask local --jobs 2` ({t_b:.1f} s) gives the same results.csv as `--jobs 2`: "
                     f"{len(diffs)} differences beyond 1e-6; every column but wall time identical: {identical}")

    proc = subprocess.Popen(command(c, "--jobs", "2"), env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    while len(list((c / "cases").glob("*.json"))) < KILL_AFTER and proc.poll() is None:
        time.sleep(0.01)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    files = list((c / "cases").glob("*.json"))
    whole = True
    for f in files:
        try:
            json.loads(f.read_text())
        except ValueError:
            whole = False
    temporary = [p for p in c.rglob("*") if p.name.endswith(".tmp")]
    table = rows(c / "results.csv")
    pending = sum(r["status"] == "pending" for r in table)
    check(proc.returncode == 143 and whole and not temporary and len(table) == N_CASES
          and pending == N_CASES - len(files) and 0 < pending < N_CASES,
          f"SIGTERM after {KILL_AFTER} case files: exit {proc.returncode}, {len(files)} whole case files, "
          f"{len(temporary)} temporary files, results.csv {len(table)} rows of which {pending} pending")
    t_c = run(c, "--jobs", "2")
    diffs, identical = same_tables(a / "results.csv", c / "results.csv")
    check(not diffs, f"the rerun ({t_c:.1f} s, {pending} cases) completes it and gives the same results.csv as "
                     f"the uninterrupted run: {len(diffs)} differences beyond 1e-6; every column but wall time "
                     f"identical: {identical}")
    if opts.doc:
        sys.path.insert(0, str(ROOT / "benchmarks"))
        from _report import write_section

        write_section("batch-checks", "Batch runs: the full-size checks", "python benchmarks/check_batch_200.py --doc",
                      "On `benchmarks/batch-200.toml` (200 cases):\n\n" + "\n".join(report))
    print("all checks hold" if ok else "SOME CHECKS FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
