"""The exact solver (issue 15): agreement with the NLP, an independent duality gap, warm re-solves, refusals.

Evidence from outside the solver: every plan is replayed by `simulate`;
the dual bound is recomputed here from the prices alone, each segment's
inner minimum by scipy's bounded Brent search on ``t + y h_i(t)`` written
with `pacing.physics` and `pacing.fatigue` (not the solver's kernel); the
time agrees with IPOPT's on every bundled and shared course.  Tolerances
say why they are what they are.
"""
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from pacing import Model, Rider, get_preset, read_course, simulate
from pacing.cli import main
from pacing.errors import InputError
from pacing.fatigue import cp3_rate
from pacing.physics import rider_power
from pacing.run import solve
from pacing.solvers import OPTIONS, exact, nlp
from pacing.solvers.options import ExactOptions

from .conftest import ROOT, TRACKS
from .test_nlp import AMATEUR, COURSES, load_course, riders

PROXY = TRACKS / "ecmi2009-proxy.csv"
#: exact vs IPOPT: IPOPT's interior point ends strictly inside E < 1, by about n * mu; with
#: compl_inf_tol 1e-12 (and tol 1e-10) it comes within 4e-9 of the optimum on every course
NLP_TIGHT = {"tol": 1e-10, "ipopt_options": {"compl_inf_tol": 1e-12}, "sensitivities": False}
AGREE = 1e-8
#: the issue's certificate threshold
GAP = 1e-9


def nlp_tight(course, rider):
    result = nlp.solve(course, rider, **NLP_TIGHT)
    assert result.success, result.message
    return result


# ---- an independent dual bound -------------------------------------------------

def inner_minimum(d, grade, y, rider, t_lo, t_hi):
    """min over t in [t_lo, t_hi] of t + y h(t), h(t) = t R(P(d / t)), by bounded Brent (and both ends)."""
    def f(t):
        p = float(rider_power(d / t, grade, rider))
        return t + y * t * cp3_rate(p, rider.pmax_w, rider.cp_w, rider.awc_j)

    best = min(f(t_lo), f(t_hi))
    if t_hi > t_lo:
        res = minimize_scalar(f, bounds=(t_lo, t_hi), method="bounded", options={"xatol": 1e-11 * t_hi})
        best = min(best, float(res.fun))
    return best


def speed_at(power_w, grade, rider):
    """Steady speed [m/s] at `power_w`, 0 where the rider would stop (bisection: independent of physics.py)."""
    lo, hi = 0.0, 200.0
    if float(rider_power(hi, grade, rider)) < power_w:
        raise AssertionError("speed above 200 m/s")
    if power_w <= 0 and float(rider_power(1e-9, grade, rider)) >= 0:
        return 0.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if float(rider_power(mid, grade, rider)) < power_w:
            lo = mid
        else:
            hi = mid
    return hi


def independent_gap(result) -> tuple[float, float]:
    """(relative gap, dual bound [s]) of `result` from its prices, the plan replayed by simulate.

    D(y) = sum_i g_i(y_i) - sum_i (y_i - y_{i+1})^+ (y_{n+1} = 0) is a lower
    bound on every feasible time by weak duality (docs/model.md); each g_i
    is an inner minimum over the segment's time interval (speed between
    the 0.1 m/s floor or the speed at p_min_w and the speed at p_max_w).
    """
    course, rider = result.course, result.rider
    y = np.asarray(result.series["exertion_price_s"])
    p_min, p_max = result.extras["p_min_w"], result.extras["p_max_w"]
    dual = 0.0
    for i, (d, s) in enumerate(zip(course.distance_m, course.grade)):
        v_hi = speed_at(p_max, s, rider)
        v_lo = min(max(speed_at(p_min, s, rider), 0.1), v_hi)
        dual += inner_minimum(d, s, y[i], rider, d / v_hi, d / v_lo)
    y_next = np.concatenate([y[1:], [0.0]])
    dual -= float(np.sum(np.maximum(y - y_next, 0.0)))
    replay = simulate(course, rider, result.power_w)
    return (replay.total_time_s - dual) / replay.total_time_s, dual


def assert_replayed(result):
    """The plan replayed by simulate: within the exertion bound (1 + 1e-9) and the same time (1e-12)."""
    replay = simulate(result.course, result.rider, result.power_w)
    assert replay.max_exertion <= 1 + 1e-9
    assert result.total_time_s == pytest.approx(replay.total_time_s, rel=1e-12)
    np.testing.assert_allclose(result.exertion, replay.exertion, rtol=0, atol=1e-12)


# ---- the proxy: the "done when" --------------------------------------------

def test_cli_json_gives_the_nlp_time_with_a_certificate(capsys):
    assert main(["solve", str(PROXY), "--method", "exact", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["method"] == "exact" and out["success"] and out["status"] == 0
    assert out["certified_global"] is True
    assert out["duality_gap"] <= GAP and out["kkt_residual"] <= 1e-9 and out["arcs"] >= 1
    course, rider = read_course(PROXY), get_preset("ecmi2009")
    reference = nlp_tight(course, rider)
    assert out["total_time_s"] == pytest.approx(reference.total_time_s, rel=AGREE)


def test_cli_summary_prints_the_certificate(capsys):
    assert main(["solve", str(PROXY), "--method", "exact"]) == 0
    out = capsys.readouterr().out
    assert "certificate duality gap" in out and "certified global: yes" in out


def test_independent_duality_gap_on_the_proxy():
    course, rider = read_course(PROXY), get_preset("ecmi2009")
    result = exact.solve(course, rider)
    gap, dual = independent_gap(result)
    # weak duality: never below -(Brent's 1e-11 relative error in t per segment); the 1e-9 above
    assert -1e-11 <= gap <= GAP
    assert dual == pytest.approx(result.extras["dual_bound_s"], rel=1e-11)
    assert result.extras["duality_gap"] == pytest.approx(gap, abs=1e-11)
    assert_replayed(result)


def test_independent_duality_gap_with_power_bounds():
    course, rider = read_course(TRACKS / "slovenia-hilly-27km-power-hr.tcx.gz"), AMATEUR
    result = exact.solve(course, rider, p_min_w=60.0, p_max_w=600.0)
    assert result.success, result.message
    assert result.power_w.min() >= 60.0 - 1e-9 and result.power_w.max() <= 600.0 + 1e-9
    gap, _ = independent_gap(result)
    assert -1e-11 <= gap <= GAP
    reference = nlp.solve(course, rider, p_min_w=60.0, p_max_w=600.0, **NLP_TIGHT)
    assert result.total_time_s == pytest.approx(reference.total_time_s, rel=AGREE)


def test_a_wrong_price_is_a_positive_gap():
    """The certificate is not vacuous: the dual bound of perturbed prices is well below the optimum."""
    course, rider = read_course(PROXY), get_preset("ecmi2009")
    result = exact.solve(course, rider)
    y = np.asarray(result.series["exertion_price_s"])
    bumped = result.replace(series={"exertion_price_s": y * 1.01})
    gap, _ = independent_gap(bumped)
    assert gap > 1e-6


# ---- agreement with IPOPT on every course -------------------------------------------

@pytest.mark.parametrize("where_name", COURSES)
@pytest.mark.parametrize("who", ["ecmi2009", "amateur"])
def test_exact_agrees_with_the_nlp_on_every_course(where_name, who):
    course = load_course(where_name)
    rider = get_preset("ecmi2009") if who == "ecmi2009" else AMATEUR
    result = exact.solve(course, rider)
    assert result.success and result.extras["certified_global"], result.message
    assert result.extras["duality_gap"] <= GAP
    assert_replayed(result)
    reference = nlp_tight(course, rider)
    assert result.total_time_s == pytest.approx(reference.total_time_s, rel=AGREE)
    # the exact plan is never slower than IPOPT's (whose interior point ends at E < 1), up to rounding
    assert result.total_time_s <= reference.total_time_s * (1 + 1e-12)


def random_riders(k: int, seed: int = 2015):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(k):
        cp = float(rng.uniform(150, 450))
        out.append(Rider(name=f"random-{i}", mass_kg=float(rng.uniform(50, 110)), crr=float(rng.uniform(0.002, 0.008)),
                         cda_m2=float(rng.uniform(0.2, 0.5)), rho_kg_m3=float(rng.uniform(1.0, 1.3)), cp_w=cp,
                         pmax_w=cp * float(rng.uniform(2.0, 4.0)), awc_j=float(rng.uniform(6e3, 30e3))))
    return out


@pytest.mark.parametrize("rider", random_riders(5, seed=7), ids=lambda r: r.name)
def test_exact_agrees_with_the_nlp_for_random_riders_quick(rider):
    course = read_course(PROXY)
    result = exact.solve(course, rider)
    assert result.success, result.message
    assert result.total_time_s == pytest.approx(nlp_tight(course, rider).total_time_s, rel=AGREE)


@pytest.mark.slow
@pytest.mark.parametrize("track", ["ecmi2009-proxy.csv", "slovenia-hilly-27km-power-hr.tcx.gz"])
def test_exact_agrees_with_the_nlp_for_50_random_riders(track):
    course = read_course(TRACKS / track)
    for rider in random_riders(50):
        result = exact.solve(course, rider)
        assert result.success, (rider, result.message)
        assert_replayed(result)
        assert result.total_time_s == pytest.approx(nlp_tight(course, rider).total_time_s, rel=AGREE), rider


def test_fine_grid_is_certified_and_agrees_with_the_nlp():
    """10,000 segments of the resampled proxy: runs at CP held at E = 1 become one-segment arcs."""
    proxy = read_course(PROXY)
    course = proxy.resample(float(np.sum(proxy.horizontal_m)) / 10_000)
    rider = get_preset("ecmi2009")
    result = exact.solve(course, rider)
    assert result.success and result.extras["cp_arcs"] > 100, result.message
    assert_replayed(result)
    assert result.total_time_s == pytest.approx(nlp_tight(course, rider).total_time_s, rel=AGREE)


@pytest.mark.parametrize("rider", riders(), ids=lambda r: r.name)
def test_never_slower_than_heuristic_or_constant(rider):
    course = read_course(PROXY)
    result = exact.solve(course, rider)
    assert result.success
    best = solve(course, rider, "constant", best=True)
    assert result.total_time_s <= best.total_time_s


# ---- the message derivative is monotone (the certificates rest on it) ---------------

def test_message_derivative_is_non_increasing_in_the_price():
    from pacing.solvers import exact_kernel as K

    course, rider = read_course(PROXY), get_preset("ecmi2009")
    solver = exact.ExactSolver(course)
    par, _ = solver._prepare(rider)
    n = course.n_segments
    nodes = np.array([1, 50, 333, 700, n])
    values = []
    for y in np.linspace(0.0, 40.0, 81):
        p0c, p1c = np.full(n + 1, np.inf), np.full(n + 1, -np.inf)
        p0c[0] = -np.inf  # no certificate but E_0 = 0: every evaluation starts at the start
        stats = np.zeros(K.NSTATS, dtype=np.int64)
        values.append([K.eval_node(int(j), float(y), solver._S, par, np.zeros((n, 3)), p0c, p1c, stats, 0.0)[0]
                       for j in nodes])
    values = np.array(values)
    assert np.all(np.diff(values, axis=0) <= 1e-12)  # rounding of a sum of a thousand terms


# ---- warm re-solves --------------------------------------------------------------

def test_warm_resolve_equals_cold_solve_along_a_sweep():
    course, rider = read_course(PROXY), get_preset("ecmi2009")
    solver = exact.ExactSolver(course)
    solver.solve(rider)
    held = 0
    for cp in np.arange(425.0, 446.0, 1.0):
        r = rider.replace(cp_w=float(cp))
        warm = solver.resolve(r)
        cold = exact.solve(course, r)
        assert warm.success and cold.success
        assert warm.total_time_s == pytest.approx(cold.total_time_s, rel=1e-12)
        assert warm.extras["duality_gap"] <= GAP
        held += warm.extras["warm"]
    assert held >= 5  # the contact set survives a 1 W step often on the proxy


def test_warm_resolve_after_a_large_change_falls_back_to_cold():
    course, rider = read_course(PROXY), get_preset("ecmi2009")
    solver = exact.ExactSolver(course)
    solver.solve(rider)
    other = AMATEUR
    warm = solver.resolve(other)
    assert warm.success and not warm.extras["warm"]
    assert warm.total_time_s == pytest.approx(exact.solve(course, other).total_time_s, rel=1e-12)


def test_resolve_without_a_solve_is_a_cold_solve():
    course, rider = read_course(PROXY), get_preset("ecmi2009")
    result = exact.ExactSolver(course).resolve(rider)
    assert result.success and not result.extras["warm"]


# ---- what it does not cover: refused, naming the field -------------------------------

NOT_COVERED = [("inertia", True), ("efficiency", 0.976), ("fatigue", "wbal"), ("air_density", "altitude"),
               ("wind_speed_ms", 4.0), ("grip", 0.6), ("max_speed_ms", 20.0)]
#: fields that change nothing without their switch (inertia, wind, air density by altitude)
INERT = [("start_speed_ms", 5.0), ("wheel_inertia_kg", 1.0), ("temperature_c", 25.0), ("pressure_pa", 95000.0),
         ("curvature_window_m", 30.0), ("wind_from_deg", 90.0), ("name", "mine")]


@pytest.mark.parametrize("field, value", NOT_COVERED)
def test_models_it_does_not_cover_are_refused_naming_the_field(field, value):
    course, rider = read_course(PROXY), get_preset("ecmi2009")
    with pytest.raises(InputError, match=f"model field {field} "):
        solve(course, rider, "exact", model=Model(**{field: value}))


@pytest.mark.parametrize("field, value", INERT)
def test_fields_that_leave_the_report_physics_are_covered(field, value):
    course, rider = read_course(PROXY), get_preset("ecmi2009")
    model = Model(**{field: value})
    assert model.is_report
    result = solve(course, rider, "exact", model=model)
    assert result.success and result.total_time_s == pytest.approx(exact.solve(course, rider).total_time_s,
                                                                     rel=1e-14)


@pytest.mark.parametrize("argv, fragment", [
    (["--inertia"], "model field inertia"),
    (["--model", "realistic"], "model field inertia"),
    (["--fatigue", "wbal"], "model field fatigue"),
    (["--wind", "4@270"], "model field wind_speed_ms"),
    (["--p-min", "500"], "p_min_w 500 W must be below the critical power"),
    (["--p-max", "1300"], "p_max_w 1300 W must be below the rider's maximum power"),
    (["--exact-tol", "1"], "--exact-tol"),
])
def test_cli_refuses_with_exit_2_naming_it(argv, fragment, capsys, tmp_path):
    out = tmp_path / "out"
    assert main(["solve", str(PROXY), "--method", "exact", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert fragment in err and err.count("\n") == 1
    assert not out.exists()


def test_options_are_a_registered_dataclass():
    assert OPTIONS["exact"] is ExactOptions
    with pytest.raises(InputError, match="unknown exact option 'loops'"):
        solve(read_course(PROXY), get_preset("ecmi2009"), "exact", loops=3)
    with pytest.raises(InputError, match="p_min_w 300 W must be below p_max_w 200 W"):
        ExactOptions(p_min_w=300, p_max_w=200)


def test_compare_runs_exact_on_the_report_model_only():
    from pacing.run import compare

    course, rider = read_course(PROXY), get_preset("ecmi2009")
    options = {"heuristic": {"loops": 1}}
    assert "exact" in list(compare(course, rider, options=options)["method"])
    assert "exact" not in list(compare(course, rider, model=Model(efficiency=0.976), options=options)["method"])


# ---- the compiled-code cache lives in the user's cache, never beside the package ---------

def _run_cli(tmp_path, env_changes):
    env = {k: v for k, v in os.environ.items() if k not in ("PACING_CACHE_DIR", "PACING_NO_JIT_CACHE",
                                                             "NUMBA_CACHE_DIR")}
    env.update(HOME=str(tmp_path / "home"), XDG_CACHE_HOME=str(tmp_path / "xdg"), **env_changes)
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "pacing", "solve", str(PROXY), "--method", "exact", "--out",
                           str(out)], env=env, capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    return out


def _numba_files(folder):
    return [p for p in folder.rglob("*") if p.suffix in (".nbi", ".nbc")] if folder.exists() else []


@pytest.mark.slow
def test_kernel_cache_goes_to_the_user_cache_and_nowhere_else(tmp_path):
    import pacing

    package = ROOT / "pacing"
    before = set(_numba_files(package))
    out = _run_cli(tmp_path, {})
    assert (out / "summary.json").exists()
    assert _numba_files(tmp_path / "xdg" / "pacing" / "numba")
    assert set(_numba_files(package)) == before == set()
    assert not _numba_files(tmp_path / "home") and not _numba_files(out)
    assert pacing.__file__  # the package imported from the worktree


@pytest.mark.slow
def test_no_jit_cache_writes_nothing(tmp_path):
    _run_cli(tmp_path, {"PACING_NO_JIT_CACHE": "1"})
    # (matplotlib keeps its own font cache in the user's cache: not ours to test)
    assert not (tmp_path / "xdg" / "pacing").exists() and not _numba_files(tmp_path)
    assert not _numba_files(ROOT / "pacing")


# ---- pacing batch: a sweep re-solves warm ---------------------------------------------

def _exact_manifest(folder, model=""):
    path = folder / "exact.toml"
    path.write_text(f"""
[batch]
name = "exact-sweep"
chunk_size = 6

[[product]]
courses = ["{PROXY}"]
riders = ["ecmi2009"]
methods = ["exact"]
[product.sweep]
cp_w = {{start = 425, stop = 436, step = 1}}
{model}""")
    return path


def test_batch_sweep_of_exact_cases_matches_single_solves(tmp_path, capsys):
    import csv

    from pacing.batch import run_batch

    summary = run_batch(_exact_manifest(tmp_path), tmp_path / "out", jobs=1, quiet=True)
    assert summary.ok == 12 and summary.errors == 0
    with open(tmp_path / "out" / "results.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    course, rider = read_course(PROXY), get_preset("ecmi2009")
    warm = 0
    for r in table:
        expected = exact.solve(course, rider.replace(cp_w=float(r["cp_w"]))).total_time_s
        assert float(r["total_time_s"]) == pytest.approx(expected, rel=1e-12)
        record = json.loads((tmp_path / "out" / "cases" / f"{r['id']}.json").read_text())
        assert record["certified_global"] and record["duality_gap"] <= GAP
        warm += bool(r["warm_start"])
    assert warm >= 2  # cases that re-solved from their neighbour's contact set name it


def test_batch_exact_with_another_model_is_an_error_row_naming_the_field(tmp_path):
    from pacing.batch import run_batch

    manifest = _exact_manifest(tmp_path, model='[product.model]\npreset = "report"\nefficiency = 0.976\n')
    summary = run_batch(manifest, tmp_path / "out", jobs=1, quiet=True)
    assert summary.errors == 12
    record = json.loads(next((tmp_path / "out" / "cases").glob("*.json")).read_text())
    assert "model field efficiency" in record["message"]


def test_the_nlp_can_start_from_the_exact_plan():
    course, rider = read_course(PROXY), get_preset("ecmi2009")
    start = exact.solve(course, rider)
    for model in (Model(), Model(fatigue="wbal")):
        from_exact = nlp.solve(course, rider, model=model, warm_start="exact", sensitivities=False)
        from_constant = nlp.solve(course, rider, model=model, sensitivities=False)
        assert from_exact.success and from_exact.extras["warm_start"] == "exact"
        assert from_exact.total_time_s == pytest.approx(from_constant.total_time_s, rel=1e-6)
    assert from_exact.total_time_s > start.total_time_s  # W'bal recovers more slowly than the report's model
