"""The NLP (CasADi + IPOPT): scaling, heuristic, SLSQP, build once / solve many.

Run from the repository root (``make bench`` runs every script)::

    python benchmarks/bench_nlp.py            # everything (SLSQP at 400 segments takes a long while)
    python benchmarks/bench_nlp.py --slsqp 50,100,200   # fewer SLSQP sizes

What it measures (rider ``ecmi2009``, default bounds 0 .. 0.95 Pm, IPOPT
``tol`` 1e-8, its default initial guess, the best constant power):

1. Solve time against segment count: the proxy (1,000 segments) and the
   proxy resampled (`Course.resample`) to 10,000 and 100,000 segments.
   Build (``PacingNLP(n)``, its ``build_time_s``) and solve
   (``PacingNLP.solve``, which includes the re-check by `simulate` and the
   sensitivities) are timed apart, best of several repeats, wall and CPU.
2. The proxy against the report's heuristic (1 and 20 loops, defaults).
3. Against scipy's SLSQP on the same (P, v, E) problem, written as a
   Python user would: dense analytic Jacobians, the same scaling, bounds
   and start, on the first n segments of the proxy.  Both plans are
   re-simulated; "equal or better" compares the re-simulated times.
4. Build once, solve many: a sweep of riders solved with the cached problem
   (``reuse=True``) against a fresh build per solve (``reuse=False``).

BLAS runs single-threaded (``OPENBLAS_NUM_THREADS=1``, set below before
numpy is imported): on this shared 2-core machine multi-threaded OpenBLAS
made SLSQP's dense linear algebra up to 50 times slower when other jobs
were running.  It writes its section of ``docs/benchmarks.md``.
"""
from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from _report import ROOT, write_section  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

from pacing import Course, get_preset, read_course, simulate  # noqa: E402
from pacing.model import Model  # noqa: E402
from pacing.solvers import constant, heuristic, nlp  # noqa: E402

#: segment counts and (build repeats, solve repeats) of part 1
SIZES = {1_000: (5, 9), 10_000: (3, 5), 100_000: (2, 3)}
SLSQP_SIZES = (50, 100, 200, 400)
SEED = 2009


def timed(fn, repeats):
    """(best wall, median wall, best CPU, last value) of `repeats` calls."""
    walls, cpus, value = [], [], None
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        value = fn()
        cpus.append(time.process_time() - c0)
        walls.append(time.perf_counter() - w0)
    return min(walls), statistics.median(walls), min(cpus), value


def resampled(course, n):
    """The course resampled to exactly n segments of equal horizontal length."""
    out = course.resample(float(np.sum(course.horizontal_m)) / n)
    assert out.n_segments == n, (out.n_segments, n)
    return out


def truncated(course, n):
    """The first n segments of a course."""
    return Course(course.x_m[: n + 1], course.y_m[: n + 1], course.z_m[: n + 1], name=f"{course.name}[:{n}]")


# ---- SLSQP on the same problem ------------------------------------------------

def slsqp_solve(course, rider, ftol=1e-10, maxiter=5000):
    """scipy.optimize.minimize(method="SLSQP") on the NLP's (P, v, E) problem.

    The same variables, scaling (P / CP, v / 10 m/s, E), bounds
    (0 <= P <= 0.95 Pm, v >= 0.1 m/s, 0 <= E <= 1), constraints (power
    balance, exertion inequality), objective (T over the start's time) and
    start (`nlp.initial_guess`, the best constant power) as
    `pacing.solvers.nlp`; Jacobians
    analytic and dense, as SLSQP wants them.
    """
    d, s = course.distance_m, course.grade
    n = len(d)
    a = 0.5 * rider.rho_kg_m3 * rider.cda_m2
    b = rider.mass_kg * rider.g_ms2 * (rider.crr + s)
    pm, p0, awc = rider.pmax_w, rider.cp_w, rider.awc_j
    ps, vs = p0, 10.0
    start = nlp.initial_guess(course, rider, Model())
    t_scale = start.total_time_s
    idx = np.arange(n)

    def split(z):
        return z[:n] * ps, z[n:2 * n] * vs, z[2 * n:]

    def rate(p):
        return (pm - p0) * (p - p0) / (awc * (pm - p))

    def drate(p):
        return (pm - p0) ** 2 / (awc * (pm - p) ** 2)

    def objective(z):
        return float(np.sum(d / split(z)[1])) / t_scale

    def gradient(z):
        g = np.zeros(3 * n)
        g[n:2 * n] = -d / split(z)[1] ** 2 * vs / t_scale
        return g

    def balance(z):
        p, v, _ = split(z)
        return (a * v**3 + b * v - p) / ps

    def balance_jac(z):
        _, v, _ = split(z)
        jac = np.zeros((n, 3 * n))
        jac[idx, idx] = -1.0
        jac[idx, n + idx] = (3 * a * v**2 + b) * vs / ps
        return jac

    def exertion(z):
        p, v, e = split(z)
        return e - np.concatenate([[0.0], e[:-1]]) - rate(p) * d / v

    def exertion_jac(z):
        p, v, _ = split(z)
        jac = np.zeros((n, 3 * n))
        jac[idx, idx] = -drate(p) * d / v * ps
        jac[idx, n + idx] = rate(p) * d / v**2 * vs
        jac[idx, 2 * n + idx] = 1.0
        jac[idx[1:], 2 * n + idx[:-1]] = -1.0
        return jac

    z0 = np.concatenate([start.power_w / ps, start.speed_ms / vs, start.exertion])
    bounds = [(0.0, 0.95 * pm / ps)] * n + [(0.1 / vs, None)] * n + [(0.0, 1.0)] * n
    w0, c0 = time.perf_counter(), time.process_time()
    res = minimize(objective, z0, jac=gradient, method="SLSQP", bounds=bounds,
                   constraints=[{"type": "eq", "fun": balance, "jac": balance_jac},
                                {"type": "ineq", "fun": exertion, "jac": exertion_jac}],
                   options={"ftol": ftol, "maxiter": maxiter})
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    power = np.clip(split(res.x)[0], 0.0, 0.95 * pm)
    return res, wall, cpu, simulate(course, rider, power)


# ---- the parts ----------------------------------------------------------------

def part_scaling(proxy, rider, sizes):
    rows = []
    for n, (nb, ns) in sizes.items():
        course = proxy if n == proxy.n_segments else resampled(proxy, n)
        builds = []
        for _ in range(nb):
            problem = nlp.PacingNLP(n)
            builds.append(problem.build_time_s)
        wall, med, cpu, res = timed(lambda: problem.solve(course, rider), ns)
        assert res.success, res.message
        rows.append({"n": n, "build": min(builds), "build_med": statistics.median(builds), "solve": wall,
                     "solve_med": med, "solve_cpu": cpu, "nit": res.nit, "time": res.total_time_s,
                     "nb": nb, "ns": ns})
        print(f"n={n}: build {min(builds):.3f} s, solve {wall:.3f} s (median {med:.3f}, CPU {cpu:.3f}), "
              f"{res.nit} iterations, T = {res.total_time_s:.2f} s", flush=True)
    return rows


def part_heuristic(proxy, rider):
    base = constant.solve(proxy, rider)
    one = timed(lambda: heuristic.solve(proxy, rider, loops=1, rng=SEED), 5)
    twenty = timed(lambda: heuristic.solve(proxy, rider, loops=20, rng=SEED), 3)
    problem = nlp.PacingNLP(proxy.n_segments)
    solve = timed(lambda: problem.solve(proxy, rider), 9)
    built = timed(lambda: nlp.solve(proxy, rider, reuse=False), 5)
    return base, one, twenty, solve, built


def part_slsqp(proxy, rider, sizes):
    rows = []
    for n in sizes:
        course = truncated(proxy, n)
        build = min(nlp.PacingNLP(n).build_time_s for _ in range(3))
        problem = nlp.PacingNLP(n)
        wall, med, cpu, res = timed(lambda: problem.solve(course, rider), 7)
        tight = nlp.solve(course, rider, tol=1e-12, sensitivities=False)  # IPOPT's tol below SLSQP's ftol
        print(f"SLSQP n={n} ...", flush=True)
        out, s_wall, s_cpu, check = slsqp_solve(course, rider)
        row = {"n": n, "nlp": wall, "nlp_cpu": cpu, "nlp_build": build, "nlp_T": res.total_time_s,
               "nlp_E": res.max_exertion, "tight_T": tight.total_time_s, "tight_nit": tight.nit,
               "tight_wall": tight.wall_time_s, "slsqp": s_wall, "slsqp_cpu": s_cpu, "slsqp_nit": out.nit,
               "slsqp_ok": bool(out.success), "slsqp_msg": out.message, "slsqp_T": check.total_time_s,
               "slsqp_E": check.max_exertion}
        rows.append(row)
        print(f"  SLSQP {s_wall:.2f} s ({out.nit} it, {out.message}), T = {check.total_time_s:.6f} s, "
              f"max E {check.max_exertion:.9f}; NLP {wall * 1e3:.1f} ms, T = {res.total_time_s:.6f} s; "
              f"ratio {s_wall / wall:.0f}x", flush=True)
    return rows


def part_reuse(proxy, rider, n_riders=20, n=1_000):
    course = proxy if n == proxy.n_segments else resampled(proxy, n)
    rng = np.random.default_rng(SEED)
    riders = [rider.replace(name=f"sweep-{k}", cp_w=float(rng.uniform(380, 480)),
                            mass_kg=float(rng.uniform(70, 90)), awc_j=float(rng.uniform(10e3, 20e3)))
              for k in range(n_riders)]
    nlp.get_problem(n)  # the cache holds the problem built once (its build is reported apart)
    results = {}
    for reuse in (True, False, True, False):  # twice each, alternating, best kept: other jobs share the cores
        w0, c0 = time.perf_counter(), time.process_time()
        times = [nlp.solve(course, r, reuse=reuse, sensitivities=False).total_time_s for r in riders]
        run = (time.perf_counter() - w0, time.process_time() - c0, times)
        if reuse not in results or run[1] < results[reuse][1]:
            results[reuse] = run
    same = np.allclose(results[True][2], results[False][2], rtol=1e-9)
    return n, n_riders, nlp.get_problem(n).build_time_s, results, same


# ---- report -----------------------------------------------------------------

def yes(ok):
    return "**met**" if ok else "**not met**"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--slsqp", default=",".join(map(str, SLSQP_SIZES)), help="SLSQP sizes, comma separated")
    parser.add_argument("--quick", action="store_true", help="1,000 and 10,000 segments only, one repeat")
    args = parser.parse_args(argv)
    sizes = {1_000: (1, 2), 10_000: (1, 1)} if args.quick else SIZES
    slsqp_sizes = [int(x) for x in args.slsqp.split(",") if x]

    load0 = os.getloadavg()[0]
    proxy = read_course(ROOT / "tracks" / "ecmi2009-proxy.csv")
    rider = get_preset("ecmi2009")
    scaling = part_scaling(proxy, rider, sizes)
    base, one, twenty, solve, built = part_heuristic(proxy, rider)
    print(f"proxy: NLP solve {solve[0]:.3f} s, with build {built[0]:.3f} s; heuristic 1 loop {one[0]:.3f} s, "
          f"20 loops {twenty[0]:.3f} s", flush=True)
    reuse = part_reuse(proxy, rider)
    reuse10k = part_reuse(proxy, rider, n_riders=5, n=10_000) if not args.quick else None
    slsqp = part_slsqp(proxy, rider, slsqp_sizes)
    load1 = os.getloadavg()[0]

    # ---- part 1 -------------------------------------------------------------
    lines = ["| segments | build (best / median) | solve, wall (best / median) | solve, CPU | build + solve "
             "| IPOPT iterations | per iteration | T |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in scaling:
        lines.append(f"| {r['n']:,} | {r['build']:.3f} / {r['build_med']:.3f} s | {r['solve']:.3f} / "
                     f"{r['solve_med']:.3f} s | {r['solve_cpu']:.3f} s | **{r['build'] + r['solve']:.3f} s** | "
                     f"{r['nit']} | {r['solve'] / r['nit'] * 1e3:.1f} ms | {r['time']:.1f} s |")
    by_n = {r["n"]: r for r in scaling}
    growth = ""
    if 1_000 in by_n and 100_000 in by_n:
        per = [by_n[n]["solve"] / by_n[n]["nit"] / n * 1e6 for n in sorted(by_n)]
        growth = ("Cost per iteration and segment: " + ", ".join(f"{p:.2f} us" for p in per)
                  + f" at {', '.join(f'{n:,}' for n in sorted(by_n))} segments: about linear growth "
                  "(the iteration count grows slowly with the size).")
    # ---- part 2 -------------------------------------------------------------
    gain = lambda t: 100 * (base.total_time_s - t) / base.total_time_s  # noqa: E731
    heur = [
        ("constant 435 W", "`pacing solve tracks/ecmi2009-proxy.csv --method constant`", None, base.total_time_s),
        ("heuristic, 1 loop", "`... --method heuristic --loops 1 --seed 2009`", one, one[3].total_time_s),
        ("heuristic, 20 loops", "`... --method heuristic --loops 20 --seed 2009`", twenty, twenty[3].total_time_s),
        ("NLP, solve (problem built)", "`PacingNLP(1000).solve(course, rider)`", solve, solve[3].total_time_s),
        ("NLP, build + solve", "`pacing solve tracks/ecmi2009-proxy.csv --method nlp`", built,
         built[3].total_time_s),
    ]
    hlines = ["| method | command | wall (best / median) | T | gain over 435 W |", "|---|---|---:|---:|---:|"]
    for name, cmd, t, T in heur:
        wall = "-" if t is None else f"{t[0]:.3f} / {t[1]:.3f} s"
        hlines.append(f"| {name} | {cmd} | {wall} | {T:.1f} s | {gain(T):.2f} % |")
    # ---- part 3 -------------------------------------------------------------
    slines = ["| segments | SLSQP wall / CPU | SLSQP iterations | SLSQP T (re-simulated) | its max E "
              "| NLP solve wall / CPU | NLP build | NLP T | NLP - SLSQP | speed-up: wall, CPU, wall with build "
              "| NLP at `tol` 1e-12: T - SLSQP, iterations, wall |",
              "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in slsqp:
        note = "" if r["slsqp_ok"] else f" ({r['slsqp_msg']})"
        slines.append(f"| {r['n']} | {r['slsqp']:.2f} / {r['slsqp_cpu']:.2f} s{note} | {r['slsqp_nit']} | "
                      f"{r['slsqp_T']:.6f} s | {r['slsqp_E']:.10f} | {r['nlp'] * 1e3:.1f} / {r['nlp_cpu'] * 1e3:.1f} ms "
                      f"| {r['nlp_build'] * 1e3:.1f} ms | {r['nlp_T']:.6f} s | {r['nlp_T'] - r['slsqp_T']:+.1e} s | "
                      f"**{r['slsqp'] / r['nlp']:.0f}x**, {r['slsqp_cpu'] / r['nlp_cpu']:.0f}x, "
                      f"{r['slsqp'] / (r['nlp'] + r['nlp_build']):.0f}x | {r['tight_T'] - r['slsqp_T']:+.1e} s, "
                      f"{r['tight_nit']}, {r['tight_wall'] * 1e3:.0f} ms |")
    slsqp_growth = ", ".join(f"{a['n']} -> {b['n']}: x{b['slsqp_cpu'] / a['slsqp_cpu']:.1f} CPU "
                             f"(iterations x{b['slsqp_nit'] / a['slsqp_nit']:.1f})" for a, b in zip(slsqp, slsqp[1:]))
    # equal or better: the NLP's re-simulated time at most SLSQP's, up to IPOPT's tol (1e-8 of T)
    equal_or_better = all(r["nlp_T"] <= r["slsqp_T"] * (1 + 1e-8) for r in slsqp)
    # ---- part 4 -------------------------------------------------------------
    rlines = ["| segments | riders | cached problem (`reuse=True`), CPU | fresh build each (`reuse=False`), CPU "
              "| saved per solve, CPU | wall: cached / fresh | one build |", "|---:|---:|---:|---:|---:|---:|---:|"]
    for item in (reuse, reuse10k):
        if item is None:
            continue
        n, k, build_s, res, same = item
        rlines.append(f"| {n:,} | {k} | {res[True][1]:.2f} s ({res[True][1] / k * 1e3:.0f} ms per solve) | "
                      f"{res[False][1]:.2f} s ({res[False][1] / k * 1e3:.0f} ms per solve) | "
                      f"{(res[False][1] - res[True][1]) / k * 1e3:.0f} ms "
                      f"({100 * (1 - res[True][1] / res[False][1]):.0f} %) | {res[True][0]:.2f} / {res[False][0]:.2f} s "
                      f"| {build_s * 1e3:.0f} ms |")
    same_all = all(item[4] for item in (reuse, reuse10k) if item is not None)
    # ---- targets ------------------------------------------------------------
    p = by_n.get(1_000)
    targets = [
        ("proxy (1,000 segments), solve < 0.1 s", f"{p['solve']:.3f} s (best), {p['solve_med']:.3f} s (median)",
         p["solve"] < 0.1),
        ("proxy, build + solve < 0.5 s", f"{p['build'] + p['solve']:.3f} s", p["build"] + p["solve"] < 0.5),
    ]
    for n, limit in ((10_000, 2.0), (100_000, 30.0)):
        if n in by_n:
            r = by_n[n]
            targets.append((f"{n:,} segments, build + solve < {limit:g} s", f"{r['build'] + r['solve']:.2f} s",
                            r["build"] + r["solve"] < limit))
    at400 = [r for r in slsqp if r["n"] == 400]
    if at400:
        r = at400[0]
        worst = min(r["slsqp"] / r["nlp"], r["slsqp_cpu"] / r["nlp_cpu"], r["slsqp"] / (r["nlp"] + r["nlp_build"]))
        targets.append(("SLSQP at 400 segments: >= 300x, equal or better time",
                        f"{r['slsqp'] / r['nlp']:.0f}x wall, {r['slsqp_cpu'] / r['nlp_cpu']:.0f}x CPU, "
                        f"{r['slsqp'] / (r['nlp'] + r['nlp_build']):.0f}x with the NLP's build; "
                        f"NLP - SLSQP = {r['nlp_T'] - r['slsqp_T']:+.1e} s",
                        worst >= 300 and r["nlp_T"] <= r["slsqp_T"] * (1 + 1e-8)))
    tlines = ["| target | measured | |", "|---|---|---|"] + [f"| {a} | {b} | {yes(c)} |" for a, b, c in targets]

    body = f"""
Rider `ecmi2009`, bounds 0 .. 0.95 Pm, IPOPT (MUMPS) `tol` 1e-8 with the
default options (`nlp.default_ipopt_options`), from the default initial guess (the best constant power).
"Solve" is `PacingNLP.solve`: IPOPT plus the re-check of the plan by `simulate` and the
sensitivities; "build" is `PacingNLP(n).build_time_s`, the symbolic problem and the IPOPT
instance.  Best of several repeats (build x {', '.join(f"{b}" for b, _ in sizes.values())}, solve x
{', '.join(f"{s}" for _, s in sizes.values())} at {', '.join(f'{n:,}' for n in sizes)} segments), because
other engineers' jobs share the 2 cores: load average {load0:.2f} at the start, {load1:.2f} at the end.
The CPU column (`time.process_time`) is what the solve costs when it has a core to itself.
BLAS is single-threaded (`OPENBLAS_NUM_THREADS=1`) for every solver here.

### Targets

{chr(10).join(tlines)}

### Solve time against segment count

The proxy `tracks/ecmi2009-proxy.csv`, and the proxy resampled with `Course.resample` to equal
segments (the finish times differ a little because resampling smooths the profile).

{chr(10).join(lines)}

{growth}

### The proxy: NLP against the report's heuristic

Heuristic with its defaults (deltaP = 10 W, Pd = 0 W, initial power 435 W), seed 2009; the NLP's
plan is the optimum (docs/model.md), the heuristic's 20-loop plan is
{twenty[3].total_time_s - solve[3].total_time_s:.1f} s slower.

{chr(10).join(hlines)}

### Against scipy's SLSQP on the same problem

`scipy.optimize.minimize(method="SLSQP")` with the NLP's variables, scaling, bounds, constraints
and start, dense analytic Jacobians (`slsqp_solve` in the script), `ftol` 1e-10, on the first n
segments of the proxy; SLSQP once per size, the NLP best of 7.  Both plans re-simulated.
Equal or better time (NLP <= SLSQP up to IPOPT's 1e-8): {yes(equal_or_better)}.  SLSQP, with its
`ftol` of 1e-10, can end a few microseconds below the NLP at its default `tol` 1e-8 (IPOPT also
stops on `compl_inf_tol` 1e-9); the last column is the NLP with `tol` 1e-12 (`--tol 1e-12`), the
same optimum to more digits, at the cost of a few more iterations.

{chr(10).join(slines)}

SLSQP solves a dense least-squares subproblem over 3n variables with 2n constraints and up to 6n
bounds at every iteration, and needs more iterations as n grows: {slsqp_growth}.
The NLP's sparse, chain-structured KKT system costs about O(n) per iteration.

### Build once, solve many

A sweep of riders (critical power 380-480 W, mass 70-90 kg, W' 10-20 kJ, seeded) on the proxy
(and resampled to 10,000 segments), each solved from its default initial guess without sensitivities: with
the cached problem of `nlp.get_problem(n)` against a new `PacingNLP` per solve.  Same times from
both: {"yes" if same_all else "NO"}.

{chr(10).join(rlines)}

The build is cheap because `pacing.solvers.staged` derives one segment symbolically and maps it
over the segments; what reuse saves is that build and IPOPT's set-up per solve.
"""
    print(body)
    write_section("nlp", "The NLP: CasADi + IPOPT", "python benchmarks/bench_nlp.py", body)
    return 0 if equal_or_better and same_all else 1


if __name__ == "__main__":
    sys.exit(main())
