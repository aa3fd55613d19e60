"""The report's heuristic: faithful to the MATLAB (via the oracle port), seeded, re-checked.

The oracle is ``tests/heuristic_oracle.py``, a plain port of the MATLAB's
control flow.  It shares with the fast version only the physics functions,
so agreement of the two tests the fast version's bookkeeping (levels, the
O(1) exhaustion test, the compact allowed set), not the physics.
"""
import io
import json
import math

import numpy as np
import pytest

from pacing import Course, InputError, get_preset, read_course, simulate
from pacing.cli import main
from pacing.fatigue import rider_exertion_rate
from pacing.physics import rider_speed
from pacing import solve
from pacing.solvers import heuristic

from . import heuristic_oracle as oracle
from .conftest import TRACKS

PROXY = TRACKS / "ecmi2009-proxy.csv"
CONSTANT_CP_S = 5350.0  # the proxy at constant 435 W (the report's 1:29:10)


def small_course(seed, n=40, seg_m=60.0, gentle_descent=False):
    """Climbs (0.5-10 %), flats and steep descents (-12 to -4 %), seeded."""
    rs = np.random.default_rng(seed)
    kind = rs.choice(3, n, p=[0.5, 0.2, 0.3])
    s = np.where(kind == 0, rs.uniform(0.005, 0.1, n), np.where(kind == 1, 0.0, rs.uniform(-0.12, -0.04, n)))
    if gentle_descent:
        s[n // 2] = -0.001  # gentler than the rolling resistance c_r = 0.003
    z = np.concatenate([[0.0], np.cumsum(s * seg_m)])
    return Course.from_profile(np.arange(n + 1) * seg_m, z, name=f"small-{seed}")


class Scripted(np.random.Generator):
    """A Generator whose first draws are given (edge cases), then PCG64."""

    def __init__(self, first, seed=0):
        super().__init__(np.random.PCG64(seed))
        self._first = list(first)

    def random(self, *args, **kwargs):
        if self._first and not args and not kwargs:
            return self._first.pop(0)
        return super().random(*args, **kwargs)


# (course seed, rider changes, Pd [W], deltaP [W], initial power: None, a float or "array")
CASES = {
    "pd0": (1, {}, 0.0, 25.0, None),
    "pd200-small-step": (2, {}, 200.0, 10.0, None),
    "fractional-step-per-segment-init": (3, {}, 0.0, 7.3, "array"),
    # Pm close to CP puts the cap (0.95 Pm) where exertion is slow: some segments reach it
    "cap-and-exhaustion": (7, {"pmax_w": 540.0, "awc_j": 1.2e4}, 0.0, 40.0, None),
    "cap-only": (5, {"pmax_w": 500.0}, 0.0, 50.0, None),
    "fractional-init": (6, {"awc_j": 2e4}, 100.0, 33.3, 420.5),
}


def _run_both(course, rider, pd, dp, p_init, rng_fast, rng_oracle, loops=3):
    fast_trace, oracle_trace = [], []
    fast = heuristic.distribute_power(course, rider, loops=loops, rng=rng_fast, delta_p_w=dp, p_down_w=pd,
                                      p_init_w=p_init, trace=fast_trace)
    slow = oracle.distribute_power(rider.cp_w if p_init is None else p_init, dp, course, rider, loops,
                                   rng_oracle, pd, trace=oracle_trace)
    return fast, fast_trace, slow, oracle_trace


@pytest.mark.parametrize("case", CASES)
def test_fast_version_makes_the_oracles_choices(case):
    seed, changes, pd, dp, p_init = CASES[case]
    rider = get_preset("ecmi2009").replace(**changes)
    course = small_course(seed)
    if p_init == "array":
        p_init = np.random.default_rng(seed).uniform(350.0, 450.0, course.n_segments)
    fast, fast_trace, slow, oracle_trace = _run_both(course, rider, pd, dp, p_init, seed, seed)
    assert len(fast_trace) > 100  # the case does exercise the loop
    assert fast_trace == oracle_trace  # every draw: same segment, same outcome
    np.testing.assert_array_equal(fast.best_power_w, slow["best_power_w"])
    assert fast.best_loop == slow["best_loop"]
    assert fast.loop_ends == slow["loop_ends"]
    assert fast.loop_steps == slow["loop_steps"]
    assert fast.draws == slow["draws"]
    # the same powers give the same times; summation order may differ
    np.testing.assert_allclose(fast.loop_times_s, slow["loop_times_s"], rtol=1e-13)


def test_cases_reach_the_cap_and_the_hand_on():
    """The cap cases do what their names say (else the equivalence test misses paths)."""
    rider = get_preset("ecmi2009")
    for case, want_exhaustion in (("cap-and-exhaustion", True), ("cap-only", False)):
        seed, changes, pd, dp, _ = CASES[case]
        r = rider.replace(**changes)
        trace = []
        run = heuristic.distribute_power(small_course(seed), r, loops=3, rng=seed, delta_p_w=dp, p_down_w=pd,
                                         trace=trace)
        capped = (run.best_power_w + dp) + 0.05 * r.pmax_w > r.pmax_w
        assert capped.any()
        assert (run.best_power_w <= 0.95 * r.pmax_w).all()
        assert ("exhaust" in {o for _, _, o in trace}) == want_exhaustion
        if not want_exhaustion:
            # no exhaustion possible: every segment must end at the cap.  The
            # MATLAB's index slip (allowedPoints(P2big) = [] by position) would
            # drop wrong segments and leave some below it.
            assert capped.all() and set(run.loop_ends) == {"cap"}
            # draws handed on past the last allowed segment choose nothing
            assert ("none" in {o for _, _, o in trace})


def test_edge_draws_agree_with_the_oracle():
    """Draws of exactly 0, just below 1 and exactly on a cumulative probability."""
    seed, changes, pd, dp, _ = CASES["pd0"]
    rider = get_preset("ecmi2009")
    course = small_course(seed)
    top = float(np.nextafter(1.0, 0.0))
    # an exact cumulative probability of the first step, computed as both do
    p0, _, _ = heuristic.initial_plan(course, rider, None, pd)
    t = course.distance_m / rider_speed(p0, course.grade, rider)
    t2 = course.distance_m / rider_speed(p0 + dp, course.grade, rider)
    cum = np.cumsum((t - t2) / np.sum(t - t2))
    first = [float(cum[5]), 0.0, top, top, 0.5, top]
    fast, fast_trace, slow, oracle_trace = _run_both(course, rider, pd, dp, None, Scripted(first, 1),
                                                     Scripted(first, 1), loops=2)
    assert fast_trace == oracle_trace
    assert fast_trace[0][1] == 5  # a draw equal to cumprobs(k) chooses k
    np.testing.assert_array_equal(fast.best_power_w, slow["best_power_w"])


def test_exhaustion_test_is_the_window_sum_test():
    """Every accepted plan is feasible and every rejected step would exhaust (brute force)."""
    rider = get_preset("ecmi2009").replace(awc_j=6e3)
    course = small_course(11, n=25)
    trace = []
    heuristic.distribute_power(course, rider, loops=1, rng=3, delta_p_w=30.0, p_down_w=0.0, trace=trace)
    p, _, _ = heuristic.initial_plan(course, rider, None, 0.0)
    for _, i, outcome in trace:
        if i < 0:
            continue
        trial = p.copy()
        trial[i] += 30.0
        r = simulate(course, rider, trial)
        windows = r.time_s * rider_exertion_rate(trial, rider)
        worst = max(np.cumsum(windows[a:]).max() for a in range(course.n_segments))
        if outcome == "accept":
            assert worst <= 1.0
            p = trial
        else:
            assert worst > 1.0


def test_seeded_runs_repeat_and_generators_work(rider):
    course = small_course(4)
    a = heuristic.solve(course, rider, loops=3, rng=123, delta_p_w=20.0)
    b = heuristic.solve(course, rider, loops=3, rng=123, delta_p_w=20.0)
    c = heuristic.solve(course, rider, loops=3, rng=np.random.default_rng(123), delta_p_w=20.0)
    d = heuristic.solve(course, rider, loops=3, rng=124, delta_p_w=20.0)
    np.testing.assert_array_equal(a.power_w, b.power_w)
    np.testing.assert_array_equal(a.power_w, c.power_w)
    assert not np.array_equal(a.power_w, d.power_w)
    assert a.extras["seed"] == 123 and c.extras["seed"] is None
    e = heuristic.solve(course, rider, loops=1, rng=None, delta_p_w=20.0)
    assert e.success


def test_global_random_state_is_left_alone(rider):
    np.random.seed(5)
    before = np.random.get_state()[1].copy()
    heuristic.solve(small_course(4), rider, loops=2, rng=1, delta_p_w=20.0)
    np.testing.assert_array_equal(np.random.get_state()[1], before)


def test_result_is_rechecked_by_simulate(rider):
    course = small_course(8)
    res = solve(course, rider, "heuristic", loops=4, rng=8, delta_p_w=15.0, p_down_w=50.0)
    assert res.method == "heuristic" and res.success and res.status == 0
    assert res.max_exertion <= 1.0
    again = simulate(course, rider, res.power_w)
    assert res.total_time_s == again.total_time_s
    np.testing.assert_array_equal(res.exertion, again.exertion)
    ex = res.extras
    assert math.isclose(ex["heuristic_time_s"], res.total_time_s, rel_tol=1e-12)
    assert ex["best_loop"] == int(np.argmin(ex["loop_times_s"]))
    assert res.nit == sum(ex["loop_steps"]) > 0
    assert len(ex["loop_times_s"]) == len(ex["loop_ends"]) == ex["loops"] == 4
    assert (ex["delta_p_w"], ex["p_down_w"], ex["p_init_w"]) == (15.0, 50.0, rider.cp_w)
    assert res.wall_time_s > 0
    # it beats the plan it started from
    start = simulate(course, rider, heuristic.initial_plan(course, rider, None, 50.0)[0])
    assert res.total_time_s < start.total_time_s
    json.dumps(res.summary())


def test_pd_zero_works_on_the_proxy(proxy, rider):
    res = heuristic.solve(proxy, rider, loops=1, rng=1, delta_p_w=10.0, p_down_w=0.0)
    assert res.success and res.max_exertion <= 1.0
    assert res.total_time_s < CONSTANT_CP_S
    rolls = (proxy.rise_m < 0) & (proxy.grade < -rider.crr)
    assert (res.power_w[rolls] % 10.0 == 0).all()  # Pd + k deltaP


def test_pd_zero_leaves_a_gentle_descent_at_the_initial_power(rider):
    course = small_course(1, gentle_descent=True)
    p, _, _ = heuristic.initial_plan(course, rider, 400.0, 0.0)
    assert p[20] == 400.0  # -0.1 %: a rider at 0 W would stop there
    steep = course.grade < -rider.crr
    assert steep.sum() > 5 and (p[steep] == 0.0).all()
    assert (heuristic.initial_plan(course, rider, 400.0, 5.0)[0][course.rise_m < 0] == 5.0).all()
    assert heuristic.solve(course, rider, loops=1, rng=1, p_down_w=0.0, delta_p_w=25.0).success
    # the oracle applies the same rule
    fast, fast_trace, slow, oracle_trace = _run_both(course, rider, 0.0, 25.0, None, 4, 4, loops=1)
    assert fast_trace == oracle_trace


def test_a_start_where_the_rider_stops_says_where(rider):
    course = small_course(1)
    first = int(np.flatnonzero(rider.crr + course.grade >= 0)[0])  # no freewheeling there
    with pytest.raises(InputError, match=f"segment {first + 1}: the rider would stop"):
        heuristic.solve(course, rider, loops=1, rng=1, p_init_w=0.0)


def test_runs_on_the_reports_model_only(rider):
    from pacing.model import Model

    course = small_course(2)
    res = heuristic.solve(course, rider, loops=1, rng=2, delta_p_w=25.0, model=Model.report())
    assert res.success and res.summary()["model"] == "report"
    with pytest.raises(InputError, match="report's model only"):
        heuristic.solve(course, rider, loops=1, rng=2, model=Model.realistic())


def test_defaults(rider):
    course = small_course(2)
    res = heuristic.solve(course, rider, loops=1, rng=2, delta_p_w=25.0)
    assert res.extras["p_down_w"] == 0.0 and res.extras["p_init_w"] == rider.cp_w


def test_exhausting_initial_plan_is_a_failed_result(rider):
    course = small_course(2)
    res = heuristic.solve(course, rider, loops=2, rng=1, p_init_w=1100.0)
    assert not res.success and res.status == 2 and "initial plan" in res.message
    assert res.nit == 0 and res.extras["best_loop"] is None


@pytest.mark.parametrize("options, match", [
    ({"loops": 0}, "loops"),
    ({"loops": 2.5}, "loops"),
    ({"delta_p_w": 0.0}, "delta_p_w"),
    ({"delta_p_w": float("nan")}, "delta_p_w"),
    ({"p_down_w": -1.0}, "p_down_w"),
    ({"p_init_w": 1234.0}, "p_init_w"),
    ({"p_init_w": [400.0, 400.0]}, "p_init_w has 2 values"),
])
def test_bad_settings_fail_loudly(rider, options, match):
    with pytest.raises(InputError, match=match):
        heuristic.solve(small_course(1), rider, **options)


def test_progress_bar_is_silent_off_a_terminal(rider, capsys):
    heuristic.solve(small_course(1), rider, loops=2, rng=1, delta_p_w=25.0, progress=True)
    assert capsys.readouterr().err == ""


def test_progress_bar_on_a_terminal(rider, monkeypatch):
    class Tty(io.StringIO):
        def isatty(self):
            return True

    err = Tty()
    monkeypatch.setattr("sys.stderr", err)
    heuristic.solve(small_course(1), rider, loops=3, rng=1, delta_p_w=25.0, progress=True)
    assert "heuristic" in err.getvalue() and "loop" in err.getvalue()
    err2 = Tty()
    monkeypatch.setattr("sys.stderr", err2)
    heuristic.solve(small_course(1), rider, loops=3, rng=1, delta_p_w=25.0, progress=False)
    assert err2.getvalue() == ""


def _cli(capsys, *args):
    status = main(["solve", str(PROXY), "--method", "heuristic", *args])
    out = capsys.readouterr()
    return status, out


def test_cli_json_has_the_simulate_keys_and_the_solver_keys(capsys):
    status, out = _cli(capsys, "--loops", "2", "--seed", "3", "--delta-p", "10", "--p-down", "100", "--json",
                       "--quiet")
    assert status == 0 and out.err == ""
    got = json.loads(out.out)
    main(["simulate", str(PROXY), "--power", "435", "--json"])
    sim_keys = set(json.loads(capsys.readouterr().out))
    assert sim_keys <= set(got)
    for key in ("method", "success", "status", "message", "iterations", "wall_time_s"):
        assert key in got
    assert got["method"] == "heuristic" and got["success"] is True and got["status"] == 0
    assert got["iterations"] > 0 and got["max_exertion"] <= 1.0
    assert got["loops"] == 2 and got["seed"] == 3 and got["p_down_w"] == 100.0


def test_cli_out_writes_segments_and_summary(capsys, tmp_path):
    status, _ = _cli(capsys, "--loops", "1", "--quiet", "--out", str(tmp_path / "run"))
    assert status == 0
    import pandas as pd

    frame = pd.read_csv(tmp_path / "run" / "segments.csv")
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    course = read_course(PROXY)
    assert len(frame) == course.n_segments
    assert summary["method"] == "heuristic"
    rider = get_preset("ecmi2009")
    again = simulate(course, rider, frame["power_w"].to_numpy())
    assert abs(again.total_time_s - summary["total_time_s"]) < 1e-6 * summary["total_time_s"]


def test_cli_exhausting_start_exits_1(capsys):
    status, out = _cli(capsys, "--loops", "1", "--p-init", "1100", "--quiet")
    assert status == 1 and "initial plan" in out.err


def test_cli_bad_setting_exits_2(capsys):
    status, out = _cli(capsys, "--loops", "1", "--delta-p", "-5", "--quiet")
    assert status == 2 and "--delta-p must be in" in out.err


@pytest.mark.slow
@pytest.mark.parametrize("p_down", [0.0, 200.0, 300.0])
def test_twenty_loops_beat_constant_critical_power_on_the_proxy(proxy, rider, p_down):
    res = heuristic.solve(proxy, rider, loops=20, rng=2009, delta_p_w=10.0, p_down_w=p_down)
    assert res.success and res.max_exertion <= 1.0
    assert res.total_time_s < CONSTANT_CP_S


@pytest.mark.slow
def test_oracle_agrees_on_the_proxy(proxy, rider):
    """One loop of the plain port on the full course (about a minute)."""
    fast, fast_trace, slow, oracle_trace = _run_both(proxy, rider, 0.0, 10.0, None, 2009, 2009, loops=1)
    assert fast_trace == oracle_trace
    np.testing.assert_array_equal(fast.best_power_w, slow["best_power_w"])
