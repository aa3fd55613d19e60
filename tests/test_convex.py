"""The (t, W, q, E) program with inertia (issue 14): its convexity, certificate, refinement and replay.

docs/model.md ("Realistic physics as a convex program") proves each row of
the windless CP3 program convex; `test_each_row_is_convex_where_the_proof_says`
checks the Hessians of the very segment function the NLP is built from, so
a change of the formulation that breaks the proof fails here.  Optimality
is checked from outside: an independent dynamic program over (E, u)
(``tests/dp_inertia_oracle.py``) gives a feasible time above the NLP's
optimum and close to it; random starts reach the same time; the report's
model gives the same optimum in both formulations; `simulate` replays every
plan.
"""
import casadi as ca
import numpy as np
import pytest

from pacing import Course, get_preset, read_course, simulate
from pacing.model import Model, segment_inputs
from pacing.solvers import certify, nlp
from pacing.solvers.segments import SCALARS, SEGMENT_PARAMETERS, Structure

from .conftest import TRACKS, shared_real
from .dp_inertia_oracle import InertiaDP
from .test_nlp import AMATEUR, small_course

PROXY = TRACKS / "ecmi2009-proxy.csv"
THETA = dict(mass_kg=83.0, crr=0.004, cda_m2=0.32, g_ms2=9.81, pmax_w=1000.0, cp_w=250.0, awc_j=15000.0,
             efficiency=0.976, wheel_inertia_kg=1.45, power_scale_w=250.0, time_scale_s=10.0, p_min_w=20.0,
             p_max_w=950.0)


def segment_rows(structure):
    """Each constraint row of the segment as a CasADi function of (w_prev, w), with q and theta fixed."""
    form = structure.formulation
    k = len(form.variables)
    wp, w = ca.SX.sym("wp", k), ca.SX.sym("w", k)
    q = ca.SX.sym("q", len(SEGMENT_PARAMETERS))
    th = ca.SX.sym("th", len(SCALARS))
    f, g = form.segment(wp, w, q, th)
    z = ca.vertcat(wp, w)
    rows = {name: ca.Function(name, [z, q, th], [ca.hessian(g[i], z)[0]]) for i, name in enumerate(form.constraints)}
    rows["objective"] = ca.Function("objective", [z, q, th], [ca.hessian(f, z)[0]])
    return form, rows


def random_points(form, rng, count):
    """Segment points inside the domain: positive times, speeds, work; powers also beyond p_max."""
    k = len(form.variables)
    z = np.empty((count, 2 * k))
    for half in (0, k):
        col = {name: half + j for j, name in enumerate(form.variables)}
        z[:, col["time"]] = rng.uniform(0.2, 20.0, count)
        z[:, col["work"]] = z[:, col["time"]] * rng.uniform(0.0, 5.0, count)   # P / P_ref from 0 to 5 (> p_max)
        if "speed2" in col:
            z[:, col["speed2"]] = rng.uniform(1e-4, 9.0, count)
        z[:, col["exertion"]] = rng.uniform(0.0, 1.0, count)
        for name in ("surplus", "deficit"):
            if name in col:
                z[:, col[name]] = rng.uniform(0.0, 3.0, count)
    q = np.column_stack([rng.uniform(1.0, 200.0, count), rng.uniform(-0.3, 0.3, count),
                         rng.uniform(0.9, 1.25, count), rng.uniform(-8, 8, count), rng.uniform(-8, 8, count)])
    return z, q


def eigenvalues(fun, z, q, theta):
    return np.array([np.linalg.eigvalsh(fun(z[i], q[i], theta).full()) for i in range(len(z))])


@pytest.mark.parametrize("floor", [False, True])
def test_each_row_is_convex_where_the_proof_says(floor):
    """Windless CP3: energy and kinematics (<= 0) convex, exertion, cap, floor (>= 0) concave, objective linear."""
    form, rows = segment_rows(Structure(inertia=True, floor=floor))
    theta = np.array([THETA[k] for k in SCALARS])
    z, q = random_points(form, np.random.default_rng(14), 400)
    q[:, 3:] = 0.0  # no wind
    sign = {"energy": 1, "kinematics": 1, "exertion": -1, "cap": -1, "floor": -1, "objective": 1}
    for name, fun in rows.items():
        eig = eigenvalues(fun, z, q, theta) * sign[name]
        scale = np.maximum(1.0, np.abs(eig).max(axis=1))
        # a convex row's Hessian is positive semidefinite: eigenvalues >= 0 up to rounding
        assert (eig.min(axis=1) >= -1e-9 * scale).all(), name


def test_the_energy_row_is_linear_in_q_without_wind_and_not_convex_with_it():
    form, rows = segment_rows(Structure(inertia=True))
    theta = np.array([THETA[k] for k in SCALARS])
    z, q = random_points(form, np.random.default_rng(3), 200)
    calm = q.copy()
    calm[:, 3:] = 0.0
    assert np.allclose(eigenvalues(rows["energy"], z, calm, theta), 0.0, atol=1e-9)   # linear in (q, W)
    _, windy = segment_rows(Structure(inertia=True, wind=True))
    eig = eigenvalues(windy["energy"], z, q, theta)
    assert (eig.min(axis=1) < -1e-6).any()   # a headwind's sqrt(q) term: not convex (docs/model.md, "Wind")


def test_wbal_exertion_row_is_not_convex():
    form, rows = segment_rows(Structure(inertia=True, wbal=True))
    theta = np.array([THETA[k] for k in SCALARS])
    z, q = random_points(form, np.random.default_rng(5), 200)
    eig = eigenvalues(rows["exertion"], z, q, theta)    # E_i - E_{i-1} exp(-B / W') - A / W' >= 0
    assert (eig.max(axis=1) > 1e-9).any() and (eig.min(axis=1) < -1e-9).any()


def hilly(n=24, segment_m=50.0, seed=2):
    rng = np.random.default_rng(seed)
    return small_course(np.clip(np.cumsum(rng.normal(0, 0.03, n)), -0.12, 0.2), segment_m=segment_m, name="hilly")


def test_windless_inertia_is_certified_and_replayed():
    course, model = hilly(), Model(inertia=True, efficiency=0.976, wheel_inertia_kg=1.45)
    res = nlp.solve(course, AMATEUR, model=model, sensitivities=False)
    assert res.success, res.message
    assert res.extras["certified_global"] is True
    assert res.extras["formulation"] == "(t, W, q, E)"
    assert res.extras["kinematic_slack_segments"] == 0
    check = simulate(res.course, AMATEUR, res.power_w, model=res.model)
    # the replay: simulate rides the plan (the NLP's step, exact where the step is not a ride)
    assert abs(check.total_time_s - res.extras["nlp_time_s"]) <= 1e-3 * res.extras["nlp_time_s"]
    assert check.max_exertion <= 1 + 1e-3


def test_random_starts_reach_the_same_time():
    course, model = hilly(), Model(inertia=True)
    ref = nlp.solve(course, AMATEUR, model=model, sensitivities=False, refine_rounds=0)
    rng = np.random.default_rng(2014)
    for _ in range(3):
        start = simulate(course, AMATEUR, AMATEUR.cp_w * rng.uniform(0.3, 1.6, course.n_segments), model=model)
        res = nlp.solve(course, AMATEUR, model=model, warm_start=start, sensitivities=False, refine_rounds=0)
        assert res.success, res.message
        # convex: the relaxed optimum is unique in time; IPOPT's tol 1e-8 on sum t / (T / n)
        assert res.extras["relaxed_time_s"] == pytest.approx(ref.extras["relaxed_time_s"], rel=1e-7)


def test_both_formulations_give_the_report_optimum():
    """The report's model in (P, v, E) (its default) and in (t, W, E): the same optimum, both certified."""
    course, rider = read_course(PROXY), get_preset("ecmi2009")
    a = nlp.solve(course, rider, sensitivities=False)
    b = nlp.solve(course, rider, sensitivities=False, formulation="work-time")
    assert a.extras["formulation"] == "(P, v, E)" and b.extras["formulation"] == "(t, W, E)"
    assert a.extras["certified_global"] and b.extras["certified_global"]
    assert b.total_time_s == pytest.approx(a.total_time_s, rel=1e-6)   # both IPOPT at tol 1e-8
    np.testing.assert_allclose(b.power_w, a.power_w, rtol=0, atol=1e-2 * rider.cp_w)


def test_dynamic_program_bounds_the_inertia_optimum():
    """A grid plan over (E, u) is feasible, so at least the NLP's optimum, and it closes in as the grid refines."""
    g = np.array([0.02, 0.06, 0.08, -0.04, -0.08, 0.12, 0.03, 0.0, 0.05, -0.02])
    course = small_course(g, segment_m=80.0, name="dp")
    model = Model(inertia=True, start_speed_ms=5.0)
    res = nlp.solve(course, AMATEUR, model=model, refine_rounds=0, sensitivities=False)
    assert res.success and res.extras["certified_global"], res.message
    t_nlp, t_low = res.extras["nlp_time_s"], res.extras["relaxed_time_s"]
    inputs = segment_inputs(course, AMATEUR, model)
    times = []
    for speeds, grid in ((40, 200), (80, 400)):
        dp = InertiaDP(inputs["distance_m"], inputs["grade"], inputs["rho_kg_m3"], inputs["vmax_point_ms"], AMATEUR,
                       m_eff_kg=AMATEUR.mass_kg, efficiency=1.0, start_speed_ms=5.0, p_min_w=0.0,
                       p_max_w=0.95 * AMATEUR.pmax_w, speeds=speeds, grid=grid, speed_hi_ms=15.0)
        times.append(dp.solve())
    # every grid plan is feasible: at least the relaxed optimum (a lower bound), up to IPOPT's tolerance
    assert all(t >= t_low * (1 - 1e-7) for t in times)
    # the finer grid is no worse, and what is left is within the grid's error (its last improvement, twice)
    assert times[1] <= times[0]
    assert times[1] - t_nlp <= 2 * (times[0] - times[1])
    assert times[1] - t_nlp < 5e-3 * t_nlp


def test_refinement_makes_a_wall_tight_and_its_time_converges():
    """The wall after a descent: slack before refinement, none after; the time converges as the pieces shrink."""
    base = small_course(np.r_[np.full(5, -0.12), 0.25, 0.25, np.full(3, 0.02)], segment_m=200.0, name="wall")
    model = Model(inertia=True)
    first = nlp.solve(base, AMATEUR, model=model, sensitivities=False, refine_rounds=0)
    assert first.extras["refinement"][0]["slack_segments"] > 0        # the relaxation slows inside the wall
    res = nlp.solve(base, AMATEUR, model=model, sensitivities=False)
    assert res.success and res.extras["certified_global"], res.message
    assert res.extras["kinematic_slack_segments"] == 0 and res.extras["optimality_gap_s"] <= 1e-4 * res.total_time_s
    times = []
    for length in (50.0, 25.0, 12.5):
        course = base.resample(length)
        r = nlp.solve(course, AMATEUR, model=model, sensitivities=False)
        assert r.success, r.message
        times.append(r.total_time_s)
    assert abs(times[2] - times[1]) < abs(times[1] - times[0]) + 1e-3   # converging
    assert abs(times[2] - times[1]) < 2e-3 * times[2]


def test_the_wind_certificate_is_the_lagrangian_curvature():
    """certify.phi is u D''(u) - D'(u) of the drag: against central differences of drag_force."""
    from pacing.dynamics import drag_force

    for wh, wc in ((3.0, 0.0), (-4.0, 2.0), (0.0, 5.0), (-6.0, 0.0)):
        u = np.linspace(0.3, 15.0, 50)
        h = 1e-4
        drag = lambda v: drag_force(v, 1.2, 0.32, wh, wc, wind=True)  # noqa: E731
        d1 = (drag(u + h) - drag(u - h)) / (2 * h)
        d2 = (drag(u + h) - 2 * drag(u) + drag(u - h)) / h**2
        np.testing.assert_allclose(certify.phi(u, 0.5 * 1.2 * 0.32, wh, wc), u * d2 - d1, rtol=1e-4, atol=1e-5)
        # and it is increasing in u, which makes the lowest speed decide
        assert np.all(np.diff(certify.phi(u, 0.5 * 1.2 * 0.32, wh, wc)) >= -1e-12)


def test_windy_solves_converge_and_are_certified_only_where_the_lagrangian_is_convex():
    """Wind 4 m/s on rolling road: certified (the Lagrangian is convex); on an 8 % climb with the wind behind,
    not: at the lowest speed the tailwind pushes and phi < 0 outweighs the kinematic multipliers."""
    gentle = hilly(16, seed=4)
    for wind_from in (90.0, 270.0, 0.0):      # head-, tail- and crosswind on this eastward road
        res = nlp.solve(gentle, AMATEUR, model=Model(inertia=True, wind_speed_ms=4.0, wind_from_deg=wind_from),
                        sensitivities=False)
        assert res.success, res.message
        assert res.extras["wind_certificate"] and res.extras["wind_certificate_margin"] >= 0
        assert res.extras["certified_global"] is True
    climb = small_course(np.r_[0.0, 0.0, np.full(6, 0.08), 0.0, 0.0], segment_m=100.0, name="climb")
    res = nlp.solve(climb, AMATEUR, model=Model(inertia=True, wind_speed_ms=4.0, wind_from_deg=270.0),
                    sensitivities=False)
    assert res.success, res.message
    assert res.extras["wind_certificate"] is False and res.extras["wind_certificate_margin"] < 0
    assert res.extras["certified_global"] is False


def test_the_wind_certificate_matches_the_lagrangian_hessian():
    """lagrangian_margins against the Hessian of IPOPT's Lagrangian in the q variables, by CasADi."""
    course = hilly(12, seed=7)
    model = Model(inertia=True, wind_speed_ms=4.0, wind_from_deg=250.0)
    structure = Structure.of(model)
    problem = nlp.PacingNLP(course.n_segments, structure)
    sol = problem.solve_raw(course, AMATEUR, model=model)
    hess = problem.nlp.solver.get_function("nlp_hess_l")
    lam = np.asarray(sol.sol["lam_g"]).ravel()
    k = len(structure.variables)
    col = structure.variables.index("speed2")
    # the q_j at the lowest speed, everything else at the solution: the curvature psi_j''(q) there
    x = np.asarray(sol.sol["x"]).ravel().copy()
    x[col::k] = (0.1 / 10.0) ** 2
    h = hess(x, sol.args["p"], 0.0, lam).full()   # sigma = 0: the objective is linear anyway
    h = h + np.triu(h, 1).T
    diag = np.array([h[j * k + col, j * k + col] for j in range(course.n_segments)])
    margins = certify.lagrangian_margins(structure.formulation, sol)
    # same sign everywhere (the margin is the curvature times a positive factor, divided by its terms' size)
    assert np.all(np.sign(margins[np.abs(margins) > 1e-6]) == np.sign(diag[np.abs(margins) > 1e-6]))


@pytest.mark.slow
@pytest.mark.parametrize("length", [10, 20, 50, 100, 200])
def test_ventoux_realistic_cp3_is_certified_at_every_length(length):
    """The issue's done-when: the recorded Ventoux ride, the amateur, realistic physics with CP3."""
    course = read_course(shared_real("ventoux-bedoin-nesque-recorded.gpx"), segment_length_m=length)
    res = nlp.solve(course, AMATEUR, model=Model.realistic(fatigue="cp3"), sensitivities=False)
    assert res.success, res.message
    assert res.extras["certified_global"] is True
    assert abs(res.extras["replay_rtol"]) <= 1e-3


@pytest.mark.slow
def test_the_exact_ride_of_a_coarse_ventoux_plan_holds_with_an_exertion_margin():
    # At 200 m the NLP's step and the exact ride differ by 5e-5 of the time,
    # but on the climbs above CP that summed to an exertion of 1.0016, over
    # the replay's 1e-3; cutting segments took it down only slowly and the
    # solve failed.  The program solved again with E <= 1 - that overshoot
    # gives a plan the exact ride holds, a fraction of a second slower.
    course = read_course(shared_real("ventoux-bedoin-nesque-recorded.gpx"), segment_length_m=200)
    res = nlp.solve(course, AMATEUR, model=Model.realistic(fatigue="cp3", exact_ride=True), sensitivities=False)
    assert res.success, res.message
    assert res.extras["exertion_cap"] < 1.0 and res.extras["certified_global"] is True
    ride = simulate(res.course, AMATEUR, res.power_w, model=res.model)
    assert ride.max_exertion <= 1 + 1e-3
    assert res.extras["optimality_gap_s"] <= 1e-4 * res.total_time_s


@pytest.mark.slow
@pytest.mark.parametrize("name", ["austin-flat-45km-power.tcx", "bogus-basin-climb-power-hr.tcx",
                                  "nice-couillole-stage-course.gpx", "riderman-itt-17km-course.gpx",
                                  "slovenia-hilly-27km-power-hr.tcx.gz", "stuttgart-21km-power-hr.gpx",
                                  "ventoux-bedoin-nesque-recorded.gpx"])
@pytest.mark.parametrize("fatigue", ["cp3", "wbal"])
def test_realistic_plans_replay_on_every_shared_course(name, fatigue):
    """simulate replays the final plan, its time within 0.1 % of the NLP's (issue 14, must have 2)."""
    course = read_course(shared_real(name))
    res = nlp.solve(course, AMATEUR, model=Model.realistic(fatigue=fatigue), sensitivities=False)
    assert res.success, res.message
    ride = simulate(res.course, AMATEUR, res.power_w, model=res.model)
    assert abs(ride.total_time_s - res.extras["nlp_time_s"]) <= 1e-3 * res.extras["nlp_time_s"]
    assert ride.max_exertion <= 1 + 1e-3
    assert res.extras["certified_global"] is (fatigue == "cp3")
