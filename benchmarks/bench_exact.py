"""The exact solver (issue 15): cold and warm solves from 1,100 to 1,000,000 segments, against the NLP.

Run from the repository root (``make bench`` runs every script)::

    python benchmarks/bench_exact.py            # IPOPT up to 100,000 segments
    python benchmarks/bench_exact.py --nlp-1m   # IPOPT at 1,000,000 too (minutes, several GB)
    python benchmarks/bench_exact.py --quick    # up to 100,000 segments, fewer repeats

What it measures (rider ``ecmi2009``, the report's model, power bounds 0 .. 0.95 Pm):

1. The proxy (1,000 segments) and the proxy resampled (`Course.resample`)
   to 1,100, 10,000, 100,000 and 1,000,000 segments.  *Cold*: a built
   `ExactSolver` solves from nothing (``solve``; the dynamic programme, the
   plan, its re-check by `simulate` and the certificate), best of several
   repeats after one warm-up call (compilation or cache load).  *Warm*:
   ``resolve`` after a cold solve, for CP moved by +1 W and by -1 W (the
   kept contact set re-solved and repaired; where it fails, the cold
   programme).  Memory: the peak of the numpy allocations of one cold
   solve (``tracemalloc``), and the process's peak RSS at the end.
2. The NLP in the same run: ``PacingNLP(n).solve`` (IPOPT, the re-check,
   no sensitivities), its build apart, best of a few repeats; the
   speed-up is the NLP's solve over the exact cold solve.
3. Agreement: the relative difference of the two finish times, and the
   exact solver's duality gap.

It writes its section of ``docs/benchmarks.md``.
"""
from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import resource  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402

import numpy as np  # noqa: E402
from _report import ROOT, write_section  # noqa: E402

from pacing import get_preset, read_course  # noqa: E402
from pacing.solvers import exact, nlp  # noqa: E402

#: segment count: (cold repeats, warm repeats, NLP repeats); None: the proxy itself
SIZES = {None: (15, 10, 5), 1_100: (15, 10, 5), 10_000: (9, 6, 3), 100_000: (5, 3, 2), 1_000_000: (3, 2, 1)}
QUICK = {None: (5, 4, 2), 1_100: (5, 4, 2), 10_000: (3, 2, 1), 100_000: (2, 2, 1)}


def resampled(course, n):
    out = course.resample(float(np.sum(course.horizontal_m)) / n)
    assert out.n_segments == n, (out.n_segments, n)
    return out


def best_of(fn, repeats):
    walls, value = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        value = fn()
        walls.append(time.perf_counter() - t0)
    return min(walls), statistics.median(walls), value


def measure(course, rider, reps, nlp_reps):
    cold_reps, warm_reps = reps
    solver = exact.ExactSolver(course)
    solver.solve(rider)  # warm-up: the kernels' first call in this process
    cold, cold_med, res = best_of(lambda: solver.solve(rider), cold_reps)
    assert res.success, res.message
    warm, held = [], []
    for k in range(warm_reps):
        for step in (1.0, -1.0):
            solver.solve(rider)
            other = rider.replace(cp_w=rider.cp_w + step)
            t0 = time.perf_counter()
            w = solver.resolve(other)
            warm.append(time.perf_counter() - t0)
            assert w.success, w.message
            held.append(bool(w.extras["warm"]))
    tracemalloc.start()
    exact.ExactSolver(course).solve(rider)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    row = {"n": course.n_segments, "cold": cold, "cold_med": cold_med, "warm": min(warm),
           "warm_med": statistics.median(warm), "held": sum(held), "warm_n": len(held), "T": res.total_time_s,
           "gap": res.extras["duality_gap"], "kkt": res.extras["kkt_residual"], "arcs": res.extras["arcs"],
           "cp_arcs": res.extras["cp_arcs"], "evals": res.extras["segment_evaluations"] / course.n_segments,
           "peak": peak}
    if nlp_reps:
        problem = nlp.PacingNLP(course.n_segments)
        solve_s, solve_med, q = best_of(lambda: problem.solve(course, rider, sensitivities=False), nlp_reps)
        assert q.success, q.message
        row.update(nlp=solve_s, nlp_med=solve_med, nlp_build=problem.build_time_s, nlp_T=q.total_time_s,
                   nlp_nit=q.nit)
    return row


def part_nlp_start(rider):
    """IPOPT from the best constant power against IPOPT from the exact plan (`NLPOptions.warm_start`)."""
    from pacing import Model

    from pacing.rider import resolve_rider

    cases = [(read_course(ROOT / "tracks" / "ecmi2009-proxy.csv"), rider),
             (read_course(ROOT / "tracks" / "slovenia-hilly-27km-power-hr.tcx.gz"),
              resolve_rider(str(ROOT / "tracks" / "riders" / "amateur-75kg-cp250.toml")))]
    rows = []
    for course, who in cases:
        for label, model in (("report", Model()), ("report + W'bal", Model(fatigue="wbal")),
                             ("realistic", Model.realistic())):
            nlp.solve(course, who, model=model, sensitivities=False)  # the problem built and cached
            out = {}
            for start in ("constant", "exact"):
                wall, _, q = best_of(lambda: nlp.solve(course, who, model=model, sensitivities=False,
                                                       warm_start=start), 3)
                out[start] = (wall, q.nit, q.total_time_s, q.success)
            rows.append((course.name, who.name, label, out))
            print(f"NLP start {course.name} {label}: " + ", ".join(f"{k} {v[1]} it {v[0]:.3f} s"
                                                                     for k, v in out.items()), flush=True)
    return rows


def yes(ok):
    return "**met**" if ok else "**not met**"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="up to 100,000 segments, fewer repeats")
    parser.add_argument("--nlp-1m", action="store_true", help="also IPOPT at 1,000,000 segments (minutes)")
    args = parser.parse_args(argv)
    sizes = QUICK if args.quick else SIZES
    load0 = os.getloadavg()[0]
    proxy = read_course(ROOT / "tracks" / "ecmi2009-proxy.csv")
    rider = get_preset("ecmi2009")
    rows = []
    for n, (c, w, q) in sizes.items():
        course = proxy if n is None else resampled(proxy, n)
        nlp_reps = q if (n is None or n < 1_000_000 or args.nlp_1m) else 0
        row = measure(course, rider, (c, w), nlp_reps)
        row["label"] = "proxy" if n is None else f"{n:,}"
        rows.append(row)
        line = (f"{row['label']}: exact cold {row['cold'] * 1e3:.2f} ms (median {row['cold_med'] * 1e3:.2f}), warm "
                f"{row['warm'] * 1e3:.2f} ms ({row['held']}/{row['warm_n']} kept the contact set), gap "
                f"{row['gap']:.1e}, {row['arcs']} arcs, peak {row['peak'] / 2**20:.1f} MiB")
        if "nlp" in row:
            line += (f"; NLP solve {row['nlp']:.3f} s (build {row['nlp_build']:.3f} s): "
                     f"{row['nlp'] / row['cold']:.0f}x, T differs {(row['T'] - row['nlp_T']) / row['nlp_T']:+.1e}")
        print(line, flush=True)
    starts = part_nlp_start(rider)
    load1 = os.getloadavg()[0]
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024

    lines = ["| segments | exact cold (best / median) | exact warm, CP +-1 W (best / median) | warm kept the contact set "
             "| NLP solve (best / median) | NLP build | speed-up over the NLP's solve | exact - NLP time | duality gap "
             "| KKT residual | arcs (at CP) | evaluations per segment | peak numpy memory |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        nlp_cells = (f"{r['nlp']:.3f} / {r['nlp_med']:.3f} s | {r['nlp_build']:.2f} s | **{r['nlp'] / r['cold']:.0f}x** | "
                     f"{(r['T'] - r['nlp_T']) / r['nlp_T']:+.1e}" if "nlp" in r else "not run | - | - | -")
        lines.append(f"| {r['label']} | {r['cold'] * 1e3:.2f} / {r['cold_med'] * 1e3:.2f} ms | {r['warm'] * 1e3:.2f} / "
                     f"{r['warm_med'] * 1e3:.2f} ms | {r['held']} of {r['warm_n']} | {nlp_cells} | {r['gap']:+.1e} | "
                     f"{r['kkt']:.1e} | {r['arcs']:,} ({r['cp_arcs']:,}) | {r['evals']:.1f} | "
                     f"{r['peak'] / 2**20:.1f} MiB ({r['peak'] / r['n']:.0f} B per segment) |")
    by = {r["label"]: r for r in rows}
    targets = []
    p = by["proxy"]
    targets.append(("proxy (1,000 segments), cold < 5 ms", f"{p['cold'] * 1e3:.2f} ms", p["cold"] < 5e-3))
    targets.append(("warm re-solve on the proxy < 1 ms", f"{p['warm'] * 1e3:.2f} ms (median {p['warm_med'] * 1e3:.2f})",
                    p["warm"] < 1e-3))
    if "100,000" in by:
        r = by["100,000"]
        targets.append(("100,000 segments < 0.5 s", f"{r['cold']:.3f} s", r["cold"] < 0.5))
        if "nlp" in r:
            targets.append((">= 30x over the NLP's solve at 100,000 segments", f"{r['nlp'] / r['cold']:.0f}x",
                            r["nlp"] / r["cold"] >= 30))
    if "1,000,000" in by:
        r = by["1,000,000"]
        targets.append(("1,000,000 segments < 5 s", f"{r['cold']:.2f} s", r["cold"] < 5))
        per = [x["peak"] / x["n"] for x in rows if x["n"] >= 10_000]
        targets.append(("memory linear, 1,000,000 segments < 2 GB",
                        f"{r['peak'] / 2**20:.0f} MiB of numpy arrays ({', '.join(f'{b:.0f}' for b in per)} B per "
                        f"segment from 10,000 up); process peak RSS {rss / 2**30:.2f} GiB",
                        r["peak"] < 2 * 2**30 and rss < 2 * 2**30 and max(per) < 1.5 * min(per)))
    # IPOPT at tol 1e-8 stops inside E < 1 by about n mu: never faster than the certified optimum
    agree = all(r["T"] <= r["nlp_T"] * (1 + 1e-12) for r in rows if "nlp" in r)
    certified = all(r["gap"] <= exact.CERTIFIED_GAP for r in rows)
    targets.append(("every solve certified (gap <= 1e-9), never slower than the NLP",
                    f"gaps {min(r['gap'] for r in rows):+.1e} .. {max(r['gap'] for r in rows):+.1e}; exact - NLP "
                    f"{min((r['T'] - r['nlp_T']) / r['nlp_T'] for r in rows if 'nlp' in r):+.1e} .. "
                    f"{max((r['T'] - r['nlp_T']) / r['nlp_T'] for r in rows if 'nlp' in r):+.1e}", certified and agree))
    tlines = ["| target | measured | |", "|---|---|---|"] + [f"| {a} | {b} | {yes(c)} |" for a, b, c in targets]
    slines = ["| course | rider | model | from constant: iterations, wall | from exact: iterations, wall | T (exact start) "
              "- T (constant start) |", "|---|---|---|---:|---:|---:|"]
    for course_name, who, model_name, out in starts:
        c, e = out["constant"], out["exact"]
        slines.append(f"| {course_name} | {who} | {model_name} | {c[1]}, {c[0]:.3f} s | {e[1]}, {e[0]:.3f} s | "
                      f"{e[2] - c[2]:+.1e} s |")
    body = f"""
Rider `ecmi2009`, the report's model, power bounds 0 .. 0.95 Pm.  *Cold*: a built `ExactSolver`
solves from nothing (`solve`: the dual dynamic programme, the plan, its re-check by `simulate`
and the certificate); *warm*: `resolve` right after a cold solve, for CP moved by +1 W and by -1 W
(the kept contact set re-solved, pooled where a junction fails; where an arc's exertion leaves
[0, 1] the cold programme runs, and the time is the cold one).  Best and median of several
repeats after one warm-up call (compilation or loading the cached kernels).  The NLP in the same
run: `PacingNLP(n).solve(course, rider, sensitivities=False)` (IPOPT, `tol` 1e-8, and its
re-check), its build apart.  "proxy" is `tracks/ecmi2009-proxy.csv`; the other rows are the proxy
resampled with `Course.resample`.  Peak numpy memory: `tracemalloc` over one cold solve,
including the built solver's tables.  Load average {load0:.2f} at the start, {load1:.2f} at the
end (2 cores shared with other jobs).

### Targets

{chr(10).join(tlines)}

### Solve time against segment count

{chr(10).join(lines)}

### The exact plan as IPOPT's start

`nlp.solve(..., warm_start="exact")` (`--warm-start exact`) starts IPOPT from the exact plan of
the report's model (re-simulated under the model asked for) instead of the best constant power;
the wall time includes the exact solve.  Best of 3.  The default stays the constant start, so that
the NLP remains an independent check of the exact solver.

{chr(10).join(slines)}

The NLP's time is IPOPT's interior point at `tol` 1e-8, which ends a little inside E < 1 (about
n mu): the exact plan is that much faster (the tests tighten IPOPT to `compl_inf_tol` 1e-12 and
find agreement to 1e-8 on every course).  "Evaluations per segment" counts the per-segment Newton solves of
the price equation over the whole programme (the cost is linear when it stays flat).
"""
    print(body)
    write_section("exact", "The exact solver: O(n) with a certificate", "python benchmarks/bench_exact.py", body)
    return 0 if certified and agree else 1


if __name__ == "__main__":
    sys.exit(main())
