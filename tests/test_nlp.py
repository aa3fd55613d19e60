"""The NLP (issue 4): re-checked plans, global optimality, sensitivities, failures.

Evidence of optimality comes from outside the solver: `simulate` re-checks
every plan, an independent dynamic program (``tests/dp_oracle.py``)
brackets the optimum on small courses, random starts reach the same time,
and the convexity on which the proof of docs/model.md rests is checked
numerically on every bundled course.  Every tolerance says why it is what
it is.
"""
import json
import math
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from pacing import Course, Rider, get_preset, read_course, simulate
from pacing.cli import main
from pacing.errors import InputError
from pacing.solvers import constant, heuristic, nlp

from .conftest import TRACKS, shared_real
from .dp_oracle import ExertionDP, Physics

PROXY = TRACKS / "ecmi2009-proxy.csv"
#: relative agreement of times: IPOPT's tol is 1e-8 on T / T_warm; the issue asks 1e-6
REL = 1e-6
#: course files in tracks/ that pacing.io.read_course reads (CSV and GPS, optionally .gz)
COURSE_SUFFIXES = (".csv", ".gpx", ".tcx", ".fit")
BUNDLED = sorted(p.name for p in TRACKS.iterdir()
                 if p.is_file() and p.name.lower().removesuffix(".gz").endswith(COURSE_SUFFIXES))
#: real courses of ../shared/tracks/real (skipped where absent: see conftest.shared_real)
SHARED = ("austin-flat-45km-power.tcx", "bogus-basin-climb-power-hr.tcx", "nice-couillole-stage-course.gpx",
          "riderman-itt-17km-course.gpx", "slovenia-hilly-27km-power-hr.tcx.gz", "stuttgart-21km-power-hr.gpx",
          "ventoux-bedoin-nesque-recorded.gpx")
#: the long ones (thousands of segments) run only with the slow tests
SLOW_SHARED = {"nice-couillole-stage-course.gpx", "ventoux-bedoin-nesque-recorded.gpx",
               "bogus-basin-climb-power-hr.tcx"}
COURSES = ([pytest.param(("tracks", n), id=n) for n in BUNDLED]
           + [pytest.param(("shared", n), id=n, marks=[pytest.mark.slow] if n in SLOW_SHARED else [])
              for n in SHARED if n not in BUNDLED])


def course_path(where_name) -> Path:
    where, name = where_name
    return TRACKS / name if where == "tracks" else shared_real(name)


@lru_cache(maxsize=None)
def _read(path: Path):
    return read_course(path)


def load_course(where_name):
    """Read once per session (a GPS file takes a second or two to parse and clean); courses are frozen."""
    return _read(course_path(where_name))


#: a trained amateur on a road bike (the values of tracks/riders/amateur-75kg-cp250.toml)
AMATEUR = Rider(name="amateur-75kg-cp250", mass_kg=83.0, crr=0.004, cda_m2=0.32, rho_kg_m3=1.2, g_ms2=9.81,
                cp_w=250.0, awc_j=15000.0, pmax_w=1000.0)


def riders():
    """Several riders: the report's, the amateur, and two far from both."""
    base = get_preset("ecmi2009")
    return [
        base,
        AMATEUR,
        base.replace(name="heavy-low-cp", mass_kg=105.0, crr=0.006, cda_m2=0.45, cp_w=180.0, pmax_w=700.0,
                     awc_j=25e3),
        base.replace(name="light-climber", mass_kg=58.0, crr=0.0, cda_m2=0.22, cp_w=320.0, pmax_w=1500.0,
                     awc_j=6e3),
    ]


@pytest.fixture(scope="module")
def proxy_case():
    course, rider = read_course(PROXY), get_preset("ecmi2009")
    return course, rider, nlp.solve(course, rider)


def small_course(grades, segment_m=100.0, name="small"):
    grades = np.asarray(grades, dtype=float)
    z = np.concatenate([[0.0], np.cumsum(grades * segment_m)])
    return Course.from_profile(np.arange(len(grades) + 1) * segment_m, z, name=name)


def truncated(course, n):
    return Course(course.x_m[: n + 1], course.y_m[: n + 1], course.z_m[: n + 1], name=f"{course.name}[:{n}]")


def assert_rechecked(result):
    """Issue 4: max exertion <= 1 + 1e-6, time equal to simulate's within 1e-6 relative."""
    check = simulate(result.course, result.rider, result.power_w)
    assert check.max_exertion <= 1 + 1e-6
    assert result.total_time_s == pytest.approx(check.total_time_s, rel=REL)
    assert result.extras["nlp_time_s"] == pytest.approx(check.total_time_s, rel=REL)
    np.testing.assert_allclose(result.exertion, check.exertion, rtol=0, atol=1e-12)
    return check


# ---- (a) the plan, re-checked; the result's fields ---------------------------

def test_proxy_plan_is_rechecked_and_reports_ipopt(proxy_case):
    course, rider, res = proxy_case
    assert res.success and res.status == 0
    assert res.message == "Solve_Succeeded"
    assert res.extras["ipopt_status"] == "Solve_Succeeded"
    assert 0 < res.nit < 200
    assert res.extras["certified_global"] is True
    assert_rechecked(res)
    # the bounds: default P_max = 0.95 Pm (the MATLAB's cap), P_min = 0
    assert res.extras["p_max_w"] == pytest.approx(0.95 * rider.pmax_w)
    assert res.power_w.min() >= 0 and res.power_w.max() <= 0.95 * rider.pmax_w * (1 + 1e-9)
    # done-when of issue 4: more than 3 % over constant critical power (5350 s, the report's 1:29:10)
    base = constant.solve(course, rider)
    assert base.total_time_s == pytest.approx(5350.0, abs=1.0)
    assert (base.total_time_s - res.total_time_s) / base.total_time_s > 0.03
    # the budget is spent: an optimal plan ends exhausted
    assert res.final_exertion == pytest.approx(1.0, abs=1e-6)


def test_build_once_solve_many():
    """One cached problem per segment count serves other riders and courses of that length."""
    course = truncated(read_course(PROXY), 120)
    other = small_course(np.linspace(-0.08, 0.1, 120), segment_m=40.0, name="ramp")
    problem = nlp.get_problem(120)
    assert nlp.get_problem(120) is problem
    for c in (course, other):
        for rider in riders()[:2]:
            cached = nlp.solve(c, rider, sensitivities=False)
            fresh = nlp.solve(c, rider, sensitivities=False, reuse=False)
            assert cached.success and fresh.success
            assert cached.total_time_s == pytest.approx(fresh.total_time_s, rel=1e-9)
    assert nlp.get_problem(120) is problem


STRUCTURES = ([nlp.Structure(inertia=False, wbal=w, brake=b, wind=v) for w, b, v in np.ndindex(2, 2, 2)]
              + [nlp.Structure(inertia=True, wbal=w, wind=v, floor=f) for w, v, f in np.ndindex(2, 2, 2)])


@pytest.mark.parametrize("structure", STRUCTURES, ids=str)
def test_blocked_callbacks_equal_the_plain_map(structure):
    """The flat SX blocks of `staged._mapped` give the same callbacks as one map call per segment."""
    from pacing.solvers.staged import StagedNLP

    n = 70  # two blocks of 32 and a rest of 6; block=n+1 is the plain Function.map over all n
    seg = nlp.make_segment(structure)
    k, m = len(structure.variables), structure.n_constraints
    shape = dict(k=k, m=m, nq=len(nlp.SEGMENT_PARAMETERS), ntheta=len(nlp.SCALARS))
    blocked, plain = StagedNLP(seg, n, block=32, **shape), StagedNLP(seg, n, block=n + 1, **shape)
    rng = np.random.default_rng(7)
    x = rng.uniform(0.5, 1.5, k * n)
    q = np.column_stack([rng.uniform(5, 50, n), rng.uniform(-0.1, 0.1, n), rng.uniform(1.0, 1.2, n),
                         rng.normal(size=n), rng.normal(size=n)])
    theta = np.array([80, 0.004, 0.3, 9.81, 1000, 400, 12000, 0.98, 1.4, 400, 5000.0, 20.0, 950.0])
    assert len(theta) == len(nlp.SCALARS)
    p = blocked.pack_parameters(q, theta, np.full(k, 0.5))
    lam = rng.normal(size=m * n)
    calls = {"nlp_f": [x, p], "nlp_g": [x, p], "nlp_grad_f": [x, p], "nlp_jac_g": [x, p],
             "nlp_hess_l": [x, p, 1.0, lam]}
    for name, args in calls.items():
        a, b = blocked.solver.get_function(name).call(args), plain.solver.get_function(name).call(args)
        assert len(a) == len(b) > 0
        for u, v in zip(a, b):
            assert u.sparsity() == v.sparsity(), name
            np.testing.assert_allclose(u.full(), v.full(), rtol=1e-12, atol=1e-12, err_msg=name)
    np.testing.assert_allclose(blocked.dlag_dtheta(x, p, 1.0, lam).full(), plain.dlag_dtheta(x, p, 1.0, lam).full(),
                               rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("fatigue", ["cp3", "wbal"])
def test_initial_guess_is_the_best_constant_power(fatigue):
    """The default start: the highest constant power the rider holds to the finish (to 0.5 W), within the bounds."""
    course, rider = read_course(PROXY), get_preset("ecmi2009")
    model = nlp.Model(fatigue=fatigue)
    guess = nlp.initial_guess(course, rider, model)
    best = constant.solve(course, rider, best=True, model=model)
    assert np.ptp(guess.power_w) == 0 and guess.power_w[0] > rider.cp_w
    assert abs(guess.power_w[0] - best.extras["constant_power_w"]) <= 0.5
    assert guess.max_exertion == pytest.approx(1.0, abs=0.01)
    # clipped into the power bounds
    assert nlp.initial_guess(course, rider, model, p_max_w=rider.cp_w - 10).power_w[0] == rider.cp_w - 10
    assert nlp.initial_guess(course, rider, model, p_min_w=1100.0, p_max_w=1150.0).power_w[0] == 1100.0
    # with inertia the search runs on the steady model and the guess is simulated with inertia
    inertia = nlp.initial_guess(course, rider, model.replace(inertia=True))
    assert inertia.power_w[0] == guess.power_w[0] and "end_speed_ms" in inertia.series


@pytest.mark.parametrize("f, lo, hi", [(lambda x: x ** 3 - 2.0, 0.0, 5.0), (lambda x: math.exp(x) - 1e4, -3.0, 40.0),
                                       (lambda x: np.sign(x - 0.3) * abs(x - 0.3) ** 0.2, 0.0, 1.0),
                                       (lambda x: -1.0 if x < 412.25 else 1.0, 250.0, 1200.0)])
def test_the_bracketed_root_is_brents(f, lo, hi):
    from scipy.optimize import brentq

    calls = []
    x = constant.bracketed_root(lambda v: calls.append(v) or f(v), lo, hi, xtol=1e-10)
    assert x == pytest.approx(brentq(f, lo, hi, xtol=1e-12), abs=1e-9)
    assert len(calls) < 90  # at worst two evaluations halve the bracket


def test_the_bracketed_root_refuses_what_it_cannot_do():
    with pytest.raises(ValueError, match="no sign change"):
        constant.bracketed_root(lambda x: 1e-200 * (x + 2.0), 0.0, 1.0, xtol=1e-12)  # the product would underflow
    with pytest.raises(ValueError, match="xtol must be positive"):
        constant.bracketed_root(lambda x: x * x - 2.0, 0.0, 2.0, xtol=0.0, rtol=0.0)  # would never end


def test_the_best_constant_power_exhausts_the_rider():
    course, rider = read_course(PROXY), get_preset("ecmi2009")
    p = constant.best_power(course, rider, xtol_w=1e-8)
    assert simulate(course, rider, p - 1e-6).max_exertion < 1.0 < simulate(course, rider, p + 1e-6).max_exertion


# ---- (b) random starts reach the same time -----------------------------------

def test_five_random_starts_reach_the_same_time(proxy_case):
    course, rider, ref = proxy_case
    rng = np.random.default_rng(20090823)
    times = []
    for _ in range(5):
        # a random plan around critical power, some segments far above it (infeasible-ish)
        power = rider.cp_w * rng.uniform(0.3, 1.6, course.n_segments)
        start = simulate(course, rider, power)
        res = nlp.solve(course, rider, warm_start=start, sensitivities=False)
        assert res.success, res.message
        assert_rechecked(res)
        times.append(res.total_time_s)
    np.testing.assert_allclose(times, ref.total_time_s, rtol=REL)


def test_heuristic_warm_start_reaches_the_same_time(proxy_case):
    course, rider, ref = proxy_case
    res = nlp.solve(course, rider, warm_start="heuristic", heuristic_options={"loops": 1, "rng": 3},
                    sensitivities=False)
    assert res.success and res.extras["warm_start"] == "heuristic"
    assert res.total_time_s == pytest.approx(ref.total_time_s, rel=REL)


# ---- (c) an independent dynamic program brackets the optimum ------------------

DP_CASES = {
    # climbs, a descent that refills to E = 0 (the floor), a climb that exhausts, a climb to the finish
    "climbs-descents": (small_course([0.06] * 6 + [-0.08] * 4 + [0.0] * 4 + [0.09] * 6 + [-0.05] * 4 + [0.03] * 6),
                        "ecmi2009", 0.0),
    # the proxy's first 36 segments (about 2 km), the amateur, and a power floor that binds on descents
    "proxy-start-amateur-pmin": (truncated(read_course(PROXY), 36), "amateur", 120.0),
}


@pytest.mark.parametrize("case", DP_CASES)
def test_dynamic_program_brackets_the_nlp(case):
    course, who, p_min = DP_CASES[case]
    rider = get_preset("ecmi2009") if who == "ecmi2009" else AMATEUR
    res = nlp.solve(course, rider, p_min_w=p_min, sensitivities=False)
    assert res.success, res.message
    assert_rechecked(res)
    dp = ExertionDP(course.distance_m, course.grade, rider, p_min_w=p_min, grid=1000)
    assert dp.monotone()  # tau_i of the oracle relies on h_i decreasing
    upper, lower = dp.upper(), dp.lower()
    t = res.total_time_s
    # lower <= T* <= upper (dp_oracle docstring); the NLP's T must fall in between,
    # up to IPOPT's tolerance (REL) and the bisection's 1e-13
    assert lower <= t * (1 + REL)
    assert t <= upper * (1 + REL)
    # the grid error (upper - lower) is small, so the bracket has teeth: the lower
    # program has n / M = 3-4 % extra exertion in all, worth about 0.1-0.4 % of T here
    assert upper - lower < 5e-3 * t
    # and the best grid plan is close above the NLP (within the grid error)
    assert upper - t <= upper - lower


# ---- (d) never worse than the heuristic or constant power ---------------------

@pytest.mark.parametrize("where_name", COURSES)
def test_nlp_never_worse_than_heuristic_or_constant(where_name):
    course = load_course(where_name)
    for k, rider in enumerate(riders()[:2]):
        res = nlp.solve(course, rider, sensitivities=False)
        assert res.success, f"{course.name}, {rider.name}: {res.message}"
        assert res.extras["certified_global"] is True
        assert_rechecked(res)
        t = res.total_time_s
        assert t <= constant.solve(course, rider).total_time_s * (1 + REL)
        best = constant.solve(course, rider, best=True)
        if best.extras["constant_power_w"] <= res.extras["p_max_w"]:  # within the NLP's bounds
            assert t <= best.total_time_s * (1 + REL)
        h = heuristic.solve(course, rider, loops=3, rng=7)
        assert h.success
        assert t <= h.total_time_s * (1 + REL)
        if k == 0:  # the heuristic's plan as a warm start reaches the same optimum
            warm = nlp.solve(course, rider, warm_start=h, sensitivities=False)
            assert warm.total_time_s == pytest.approx(t, rel=REL)


# ---- (e) the convexity behind the proof, numerically -------------------------

def second_differences(physics, grades, points=400, top=0.9999):
    """Divided second differences of h(t) = t R(P(1/t)) for d = 1 m, and their rounding bound.

    h_d(t) = d h_1(t / d), so convexity in t does not depend on d: one
    curve per grade.  The grid is geometric in t from the time at
    ``top * Pm`` to the time at the slower of P = 0 and the NLP's 0.1 m/s.
    Returned as the numerator ``(f2 - f1)(t1 - t0) - (f1 - f0)(t2 - t1)``
    (same sign as the divided difference) and a bound on its rounding error.
    """
    s = np.asarray(grades, dtype=float)[:, None]
    v_hi = physics.speed(top * physics.pmax_w, s[:, 0])[:, None]
    v_lo = np.maximum(physics.speed(0.0, s[:, 0]), 0.1)[:, None]
    t_lo, t_hi = 1 / v_hi, 1 / v_lo
    t = t_lo * (t_hi / t_lo) ** np.linspace(0.0, 1.0, points)[None, :]
    f = t * physics.rate(physics.power(1 / t, s))
    t0, t1, t2, f0, f1, f2 = t[:, :-2], t[:, 1:-1], t[:, 2:], f[:, :-2], f[:, 1:-1], f[:, 2:]
    num = (f2 - f1) * (t1 - t0) - (f1 - f0) * (t2 - t1)
    rounding = 8 * np.finfo(float).eps * (abs(f0) + 2 * abs(f1) + abs(f2)) * np.maximum(t2 - t1, t1 - t0)
    return num, rounding


@pytest.mark.parametrize("where_name", COURSES)
def test_exertion_is_convex_in_segment_time_on_every_course(where_name):
    course = load_course(where_name)
    grades = np.unique(course.grade)
    for rider in riders():
        num, rounding = second_differences(Physics.of(rider), grades)
        bad = num < -rounding
        assert not bad.any(), f"{rider.name}: h not convex at grade {grades[np.argmax(bad.any(axis=1))]:.4f}"


def test_exertion_is_convex_in_segment_time_from_minus_to_plus_30_percent():
    """The issue's sweep: grades -30 % .. +30 %, power 0 .. 0.9999 Pm, several riders."""
    for rider in riders():
        num, rounding = second_differences(Physics.of(rider), np.linspace(-0.3, 0.3, 1201), points=1000)
        assert not (num < -rounding).any(), rider.name


def test_exertion_is_not_convex_in_power_or_speed():
    """Why the proof is in segment times: per metre, exertion R(P)/v is concave at low power on the flat."""
    ph = Physics.of(get_preset("ecmi2009"))
    power = np.linspace(20.0, 300.0, 50)
    per_m = ph.rate(power) / ph.speed(power, 0.0)
    assert (np.diff(per_m, 2) < 0).all()   # concave in power
    speed = ph.speed(power, 0.0)
    speed = np.linspace(speed[0], speed[-1], 50)
    per_m = ph.rate(ph.power(speed, 0.0)) / speed
    assert (np.diff(per_m, 2) < 0).any()   # not convex in speed


# ---- (f) sensitivities against finite differences -----------------------------

@pytest.mark.parametrize("track, who, fatigue", [(PROXY, "ecmi2009", "cp3"),
                                                 ("riderman-itt-17km-course.gpx", "amateur", "cp3"),
                                                 (PROXY, "ecmi2009", "wbal")])
def test_sensitivities_match_central_differences(track, who, fatigue):
    # W'bal too: its surplus/deficit variables must not carry rider-dependent bounds that the
    # envelope theorem (multipliers of the constraints only) would miss
    course = load_course(("tracks", track.name) if isinstance(track, Path) else ("shared", track))
    rider = get_preset("ecmi2009") if who == "ecmi2009" else AMATEUR
    model = nlp.Model(fatigue=fatigue)
    ref = nlp.solve(course, rider, model=model)
    sens = ref.extras["sensitivities"]
    assert set(sens) == {key for key, _, _ in nlp.SENSITIVITIES}
    for key, field, step in nlp.SENSITIVITIES:
        # 5 % of a unit each way: T(W') is strongly curved (at +-500 J the central
        # difference is off by 0.3 %), at +-50 J the O(h^2) error is below 1e-5
        h = 0.05 * abs(step)
        value = getattr(rider, field)
        up = nlp.solve(course, rider.replace(**{field: value + h}), model=model, warm_start=ref,
                       sensitivities=False)
        down = nlp.solve(course, rider.replace(**{field: value - h}), model=model, warm_start=ref,
                         sensitivities=False)
        assert up.success and down.success
        fd = -(up.total_time_s - down.total_time_s) / (2 * h) * step
        # warm-started re-solves agree to ~1e-7 s, so over 2h the noise is ~1e-5 relative
        assert sens[key] == pytest.approx(fd, rel=1e-3), key
        assert sens[key] > 0, key  # more CP or W', less mass or drag: always faster


# ---- (g) a failed solve is reported as failed ----------------------------------

def test_iteration_limit_is_a_failure_not_a_plan(proxy_case):
    course, rider, _ = proxy_case
    res = nlp.solve(course, rider, ipopt_options={"max_iter": 2})
    assert not res.success and res.status != 0
    assert "Maximum_Iterations_Exceeded" in res.message
    assert res.nit == 2
    assert res.extras["certified_global"] is False
    assert "sensitivities" not in res.extras


def test_cli_iteration_limit_exits_1_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["solve", str(PROXY), "--method", "nlp", "--max-iter", "2", "--out", str(out)]) == 1
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "Maximum_Iterations_Exceeded" in captured.err
    assert len(captured.err.strip().splitlines()) == 1
    assert not out.exists()
    assert main(["solve", str(PROXY), "--method", "nlp", "--max-iter", "-1"]) == 2


def test_cli_compare_flags_a_failed_nlp(capsys):
    assert main(["compare", str(PROXY), "--loops", "1", "--max-iter", "2", "--quiet"]) == 1
    rows = capsys.readouterr().out.splitlines()
    assert rows[-1].startswith("nlp") and rows[-1].endswith("FAILED")


# ---- (h) an infeasible problem is reported as failed ---------------------------

INFEASIBLE = {
    # a power floor above critical power on a 54 km course: exertion must pass 1
    "pmin-above-cp": ("ecmi2009", {"p_min_w": 600.0}),
    # a rider whose critical power is so low that the floor forces exhaustion
    "low-cp-rider": ("low-cp", {"p_min_w": 300.0}),
    # 5 W cannot carry the rider up a 12 % climb at the NLP's 0.1 m/s minimum speed
    "pmax-too-low-for-the-climbs": ("ecmi2009", {"p_max_w": 5.0}),
}


@pytest.mark.parametrize("case", INFEASIBLE)
def test_infeasible_problem_is_a_failure_not_a_plan(case, proxy_case):
    course, base, _ = proxy_case
    who, bounds = INFEASIBLE[case]
    rider = base if who == "ecmi2009" else base.replace(name="low-cp", cp_w=150.0)
    res = nlp.solve(course, rider, **bounds)
    assert not res.success and res.status != 0
    assert "Infeasible" in res.message or "re-check" in res.message, res.message
    assert res.extras["certified_global"] is False
    assert "sensitivities" not in res.extras


def test_inertia_wall_after_a_descent_is_ridden_and_solved():
    # 1 km of -12 % then a 200 m wall at 25 %: at 100 W one mean-speed step cannot carry the entry speed up
    # the wall (docs/model.md, "Refinement"); simulate rides it exactly instead of failing, and the NLP cuts
    # the wall until its plan is tight and certified
    course = small_course(np.r_[np.full(5, -0.12), 0.25, np.full(3, 0.02)], segment_m=200.0, name="wall")
    model = nlp.Model(inertia=True)
    ride = simulate(course, AMATEUR, 100.0, model=model)
    assert np.all(np.isfinite(ride.time_s)) and ride.series["end_speed_ms"][5] > 0
    res = nlp.solve(course, AMATEUR, model=model, sensitivities=False)
    assert res.success, res.message
    assert res.extras["certified_global"] is True
    assert res.course.n_segments > course.n_segments   # the wall was cut
    assert res.extras["kinematic_slack_segments"] == 0


# ---- (i) JSON ------------------------------------------------------------------

def test_cli_json_has_the_heuristic_keys_and_sensitivities(capsys):
    assert main(["solve", str(PROXY), "--method", "heuristic", "--loops", "1", "--json", "--quiet"]) == 0
    heur = json.loads(capsys.readouterr().out)
    assert main(["solve", str(PROXY), "--method", "nlp", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    # every key of the heuristic's JSON except its own settings and loop records
    own = set(heuristic.solve(read_course(PROXY), get_preset("ecmi2009"), loops=1).extras)
    assert set(heur) - own <= set(out)
    assert out["method"] == "nlp" and out["success"] is True and out["certified_global"] is True
    assert out["total_time_s"] == pytest.approx(5176.2, abs=0.1)
    assert set(out["sensitivities"]) == {"s_per_w_cp", "s_per_kj_awc", "s_per_kg_mass_loss",
                                         "s_per_0p01_m2_cda_loss"}
    assert all(isinstance(v, float) and v > 0 for v in out["sensitivities"].values())


_THREADED = """
from concurrent.futures import ThreadPoolExecutor
import pacing
from pacing import Model

course = pacing.read_course({course!r})
rider = pacing.get_preset("amateur-75kg-cp250")
models = [Model.realistic(fatigue="cp3"), Model.realistic(), Model(), Model.realistic(fatigue="cp3")]
alone = [pacing.solve(course, rider, "nlp", model=m).total_time_s for m in models]
with ThreadPoolExecutor(4) as pool:  # the same cached problems, entered from four threads at once
    together = list(pool.map(lambda m: pacing.solve(course, rider, "nlp", model=m).total_time_s, models * 2))
print(max(abs(a - b) for a, b in zip(alone * 2, together)))
"""


def test_solves_from_threads_at_once_give_the_same_plans():
    """nlp.solve from several threads on the same cached problems: no crash, the plans of one thread.

    Run in a child process: before the solve lock, this aborted the interpreter (double free in CasADi).
    """
    import subprocess
    import sys

    code = _THREADED.format(course=str(TRACKS / "slovenia-hilly-27km-power-hr.tcx.gz"))
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    assert float(run.stdout.split()[-1]) <= 1e-6
