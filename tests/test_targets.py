"""Rideable targets (issue 18): one power per section, solved for; what holding them keeps."""
from __future__ import annotations

import itertools
import json

import numpy as np
import pandas as pd
import pytest

import pacing
from pacing import InputError, Model
from pacing.cli import main
from pacing.plan import aggregate, plan_power, power_plan
from pacing.targets import gain_kept, held_plan, rideable_plan, section_edges, segment_optimum

from .conftest import TRACKS


@pytest.fixture(scope="module")
def proxy_optimum():
    course = pacing.read_course(TRACKS / "ecmi2009-proxy.csv")
    rider = pacing.get_preset("ecmi2009")
    return pacing.solve(course, rider, "nlp"), pacing.baseline(course, rider)


def _sse(result, cuts):
    t, p = result.time_s, result.power_w
    total = 0.0
    for a, b in zip(cuts[:-1], cuts[1:]):
        mean = np.sum(t[a:b] * p[a:b]) / np.sum(t[a:b])
        total += np.sum(t[a:b] * (p[a:b] - mean) ** 2)
    return total


def test_segmentation_is_the_least_squares_optimum_by_brute_force():
    rng = np.random.default_rng(3)
    course = pacing.Course.from_profile(np.arange(11) * 150.0, rng.uniform(0, 30, 11))
    rider = pacing.get_preset("ecmi2009")
    result = pacing.simulate(course, rider, rng.uniform(100, 700, course.n_segments))
    for k in (1, 2, 3, 4):
        edges = segment_optimum(result, k, min_length_m=1.0)
        cuts = list(np.searchsorted(course.cumulative_m, edges))
        assert len(cuts) == k + 1 and cuts[0] == 0 and cuts[-1] == course.n_segments
        brute = min(_sse(result, [0, *inner, course.n_segments])
                    for inner in itertools.combinations(range(1, course.n_segments), k - 1))
        assert _sse(result, cuts) == pytest.approx(brute, rel=1e-12, abs=1e-9)


def test_segmentation_respects_the_shortest_section():
    course = pacing.Course.from_profile(np.arange(21) * 50.0, np.zeros(21))
    result = pacing.simulate(course, pacing.get_preset("ecmi2009"), np.linspace(200, 600, 20))
    edges = segment_optimum(result, 15, min_length_m=200.0)
    assert np.all(np.diff(edges) >= 200.0 - 1e-9) and len(edges) - 1 == 5  # 1 km holds five of 200 m
    with pytest.raises(InputError, match="number of targets"):
        segment_optimum(result, 0)


def test_held_plan_holds_one_power_per_section_and_never_exhausts(proxy_optimum):
    optimum, base = proxy_optimum
    edges = section_edges(optimum, "climb")
    held = held_plan(optimum, edges)
    starts = np.searchsorted(optimum.course.cumulative_m, edges[:-1])
    section = np.searchsorted(starts, np.arange(optimum.course.n_segments), side="right") - 1
    for k in range(len(starts)):
        assert np.ptp(held.power_w[section == k]) < 1e-6  # one target per section
    again = pacing.simulate(optimum.course, optimum.rider, held.power_w)  # replayed independently
    assert again.max_exertion <= 1 + 1e-6
    assert again.total_time_s == pytest.approx(held.total_time_s, rel=1e-12)
    # no plan with these sections is faster than the optimum, and averaging the optimum is not better
    averaged = pacing.simulate(optimum.course, optimum.rider, plan_power(aggregate(optimum, edges), optimum.course))
    assert optimum.total_time_s <= held.total_time_s + 1e-6
    assert held.total_time_s <= averaged.total_time_s + 1e-6 or averaged.max_exertion > 1


def test_default_targets_keep_80_and_100_targets_keep_93_percent(proxy_optimum):
    """The issue's bar on the bundled proxy: measured by simulating the held plan."""
    optimum, base = proxy_optimum
    default = rideable_plan(optimum, "climb", base=base)
    many = rideable_plan(optimum, targets=100, base=base)
    assert default.kept["kept_pct"] >= 80 and default.kept["held_max_exertion"] <= 1 + 1e-6
    assert many.kept["kept_pct"] >= 93 and len(many.table) == 100
    # the table is the held plan: its rows add up to the held time, its gain to the held gain
    assert default.table["split_time_s"].sum() == pytest.approx(default.kept["held_time_s"], rel=1e-12)
    assert default.table["gain_s"].iloc[-1] == pytest.approx(default.kept["held_gain_s"], rel=1e-9)


def test_held_targets_under_the_realistic_model():
    course = pacing.read_course(TRACKS / "slovenia-hilly-27km-power-hr.tcx.gz")
    rider = pacing.get_preset("amateur-75kg-cp250")
    model = Model.realistic()
    optimum = pacing.solve(course, rider, "nlp", model=model)
    plan = rideable_plan(optimum, "climb")
    assert plan.held.success and plan.held.model is model
    assert 0 < plan.kept["kept_pct"] <= 100 + 1e-6
    held = plan.held  # on the refined course of the (t, W, q, E) program: the same road, more segments
    assert held.course.length_m == pytest.approx(course.length_m, rel=1e-9)
    again = pacing.simulate(held.course, rider, held.power_w, model=model)
    assert again.max_exertion <= 1 + 1e-3 and again.total_time_s == pytest.approx(held.total_time_s, rel=1e-3)
    assert len(np.unique(np.round(held.power_w, 6))) <= len(plan.table)  # one power per section


def test_the_curve_solves_w_bal_from_the_optimum_only_unless_asked(monkeypatch):
    """gain_kept_curve's held plans skip W'bal's second start from CP3; options given by the caller win."""
    import pacing.targets as targets
    from pacing.solvers import NLPOptions

    course = pacing.read_course(TRACKS / "slovenia-hilly-27km-power-hr.tcx.gz")
    rider = pacing.get_preset("amateur-75kg-cp250")
    model = Model.realistic()
    optimum = pacing.solve(course, rider, "nlp", model=model)
    base = pacing.baseline(course, rider, model=model)
    seen = []
    real = targets.held_plan

    def spy(opt, edges, *, options=None):
        held = real(opt, edges, options=options)
        seen.append((NLPOptions.make(options).wbal_cp3_start, held.extras.get("wbal_start_iterations", {})))
        return held

    monkeypatch.setattr(targets, "held_plan", spy)
    curve = targets.gain_kept_curve(optimum, base, (5,))
    assert seen[-1][0] is False and "cp3" not in seen[-1][1]  # only the start from the optimum was solved
    assert 0 < curve["kept_pct"].iloc[0] <= 100 + 1e-6
    targets.gain_kept_curve(optimum, base, (5,), options={"wbal_cp3_start": True})
    assert seen[-1][0] is True and "cp3" in seen[-1][1]
    targets.gain_kept_curve(optimum, base, (5,), options=NLPOptions())  # an NLPOptions is used as given
    assert seen[-1][0] is True


def test_a_plan_that_is_not_an_optimum_is_held_as_its_section_means(proxy_optimum):
    optimum, _ = proxy_optimum
    course, rider = optimum.course, optimum.rider
    heuristic = pacing.solve(course, rider, "heuristic", loops=1)
    plan = rideable_plan(heuristic, "climb")
    means = power_plan(heuristic, "climb")["target_power_w"].to_numpy()
    np.testing.assert_allclose(plan.table["target_power_w"], means, rtol=1e-12)


def test_cli_targets_writes_the_curve_and_the_held_plan(tmp_path, capsys):
    status = main(["solve", str(TRACKS / "ecmi2009-proxy.csv"), "--targets", "30", "--out", str(tmp_path), "--json"])
    assert status == 0
    out = json.loads(capsys.readouterr().out)
    assert out["targets"]["sections"] == 30 == len(out["plan"]) and out["targets"]["by"] == "30 targets"
    plan = pd.read_csv(tmp_path / "plan.csv")
    assert len(plan) == 30 and plan["split_time_s"].sum() == pytest.approx(out["targets"]["held_time_s"])
    curve = pd.read_csv(tmp_path / "targets.csv")
    assert list(curve["targets"]) == [5, 10, 20, 50, 100, 200]
    assert curve["kept_pct"].is_monotonic_increasing and (curve["held_max_exertion"] <= 1 + 1e-6).all()
    assert (tmp_path / "gain_kept.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["targets"]["kept_pct"] == pytest.approx(out["targets"]["kept_pct"])


@pytest.mark.parametrize("value", ["0", "501"])
def test_cli_bad_targets_is_one_line(capsys, value):
    status = main(["solve", str(TRACKS / "ecmi2009-proxy.csv"), "--targets", value])
    err = capsys.readouterr().err
    assert status == 2 and len(err.splitlines()) == 1 and "--targets must be in [1, 500]" in err


def test_cli_targets_must_be_whole(capsys):
    with pytest.raises(SystemExit) as info:  # argparse's own check of the type
        main(["solve", str(TRACKS / "ecmi2009-proxy.csv"), "--targets", "2.5"])
    assert info.value.code == 2 and "--targets" in capsys.readouterr().err


def test_gain_kept_is_the_share_of_the_optimums_gain(proxy_optimum):
    optimum, base = proxy_optimum
    kept = gain_kept(optimum, optimum, base)
    assert kept["kept_pct"] == pytest.approx(100.0) and kept["optimum_gain_s"] > 100
