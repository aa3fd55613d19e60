"""The power plan (pacing.plan): rows that add up, means computed by hand.

Independent values: hand-built courses whose segment times follow from
`speed_from_power` (closed form elsewhere tested against 50 digits), split
by hand at the kilometre marks.  Tolerances are rounding of sums of a few
hundred floats (1e-9 relative), never the code's own earlier output.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from pacing import Course, InputError, simulate
from pacing.plan import (COLUMNS, format_plan, km_edges, plan_power, power_plan, terrain_sections,
                         write_plan)


@pytest.fixture(scope="module")
def nlp_result():
    from pacing import get_preset, read_course
    from pacing import solve

    from .conftest import TRACKS

    return solve(read_course(TRACKS / "ecmi2009-proxy.csv"), get_preset("ecmi2009"), "nlp")


@pytest.mark.parametrize("by", ["km", "climb"])
def test_rows_add_up_to_course_and_finish_time(nlp_result, by):
    r = nlp_result
    plan = power_plan(r, by=by)
    assert list(plan.columns) == COLUMNS
    assert plan["distance_m"].sum() == pytest.approx(r.course.length_m, rel=1e-12)
    assert plan["split_time_s"].sum() == pytest.approx(r.total_time_s, rel=1e-12)
    assert plan["elapsed_s"].iloc[-1] == pytest.approx(r.total_time_s, rel=1e-12)
    np.testing.assert_allclose(plan["elapsed_s"], np.cumsum(plan["split_time_s"]), rtol=1e-12)
    # rows tile the course: each starts where the last ended
    np.testing.assert_allclose(plan["start_km"].iloc[1:], plan["end_km"].iloc[:-1], rtol=0, atol=0)
    assert plan["start_km"].iloc[0] == 0 and plan["end_km"].iloc[-1] == pytest.approx(r.course.length_m / 1000)
    np.testing.assert_allclose((plan["end_km"] - plan["start_km"]) * 1000, plan["distance_m"], rtol=1e-9)
    # time-weighted mean power: the rows' work is the segments' work
    work = (plan["target_power_w"] * plan["split_time_s"]).sum()
    assert work == pytest.approx(float(np.sum(r.power_w * r.time_s)), rel=1e-12)
    assert (plan["target_power_w"] >= plan["min_power_w"] - 1e-9).all()
    assert (plan["target_power_w"] <= plan["max_power_w"] + 1e-9).all()
    np.testing.assert_allclose(plan["expected_speed_kmh"], plan["distance_m"] / plan["split_time_s"] * 3.6)
    assert plan["exertion_end"].iloc[-1] == pytest.approx(r.final_exertion, abs=1e-12)
    assert plan.attrs["by"] == by and plan.attrs["method"] == "nlp"


def test_km_rows_are_kilometres(nlp_result):
    plan = power_plan(nlp_result)  # by="km" is the default
    length = nlp_result.course.length_m
    assert len(plan) == math.ceil(length / 1000)
    np.testing.assert_allclose(plan["distance_m"].iloc[:-1], 1000.0, rtol=1e-12)
    assert plan["distance_m"].iloc[-1] == pytest.approx(length - 1000 * (len(plan) - 1))
    np.testing.assert_allclose(plan["start_km"], np.arange(len(plan)))
    assert list(plan["elapsed_hms"].iloc[[-1]]) == [nlp_result.summary()["time_hms"]]


def test_time_weighted_mean_power_by_hand():
    """600 m segments: the first km is segment 1 and 2/3 of segment 2."""
    from pacing import get_preset
    from pacing.physics import rider_speed

    rider = get_preset("ecmi2009")
    d = np.arange(5) * 600.0  # 4 segments of 600 m, flat, then 2 %, -3 %, flat
    z = np.array([0.0, 0.0, 12.0, -6.0, -6.0])
    course = Course.from_profile(d, z, name="hand")
    power = np.array([300.0, 500.0, 0.0, 400.0])
    r = simulate(course, rider, power)
    v = rider_speed(power, course.grade, rider)
    t = course.distance_m / v
    plan = power_plan(r, by="km")
    # row 1: all of segment 1, the first 400 m of segment 2 (of its 3-D length)
    f2 = (1000.0 - course.distance_m[0]) / course.distance_m[1]
    t_row1 = t[0] + f2 * t[1]
    assert plan["split_time_s"].iloc[0] == pytest.approx(t_row1, rel=1e-12)
    assert plan["target_power_w"].iloc[0] == pytest.approx((300 * t[0] + 500 * f2 * t[1]) / t_row1, rel=1e-12)
    assert plan["min_power_w"].iloc[0] == 300 and plan["max_power_w"].iloc[0] == 500
    # row 2: the rest of segment 2, all of 3, part of 4
    e1 = 1000.0
    s = course.cumulative_m
    f2b = (s[2] - e1) / course.distance_m[1]
    f4 = (2000.0 - s[3]) / course.distance_m[3]
    t_row2 = f2b * t[1] + t[2] + f4 * t[3]
    assert plan["split_time_s"].iloc[1] == pytest.approx(t_row2, rel=1e-12)
    assert plan["target_power_w"].iloc[1] == pytest.approx((500 * f2b * t[1] + 400 * f4 * t[3]) / t_row2, rel=1e-12)
    assert plan["split_time_s"].sum() == pytest.approx(t.sum(), rel=1e-12)


def test_constant_power_on_constant_grade():
    """Every row of a constant ride on a 4 % road: the power, its speed, the grade."""
    from pacing import get_preset
    from pacing.physics import rider_speed

    rider = get_preset("ecmi2009")
    d = np.linspace(0.0, 3500.0, 71)
    course = Course.from_profile(d, 0.04 * d, name="ramp")
    plan = power_plan(simulate(course, rider, 435.0), by="km")
    v = float(rider_speed(435.0, course.grade[:1], rider)[0])
    np.testing.assert_allclose(plan["target_power_w"], 435.0, rtol=1e-12)
    np.testing.assert_allclose(plan["expected_speed_kmh"], v * 3.6, rtol=1e-12)
    np.testing.assert_allclose(plan["grade_pct"], 4.0, rtol=1e-9)
    assert list(plan["kind"]) == ["climb"] * 4
    np.testing.assert_allclose(plan["end_elevation_m"] - plan["start_elevation_m"], 0.04 * plan["distance_m"]
                               / math.sqrt(1 + 0.04**2), rtol=1e-9)


def profile(*pieces, step=50.0):
    """A course from (length [m], grade) pieces, points every `step` m."""
    d, z = [0.0], [100.0]
    for length, grade in pieces:
        for _ in range(int(round(length / step))):
            d.append(d[-1] + step)
            z.append(z[-1] + grade * step)
    return Course.from_profile(d, z, name="pieces")


def test_terrain_sections_merge_short_pieces():
    # flat 1 km; climb 2 km at 5 % with a 100 m level ramp in it; descent 1 km; flat 1 km
    course = profile((1000, 0.0), (1000, 0.05), (100, 0.0), (900, 0.05), (1000, -0.06), (1000, 0.0))
    h = np.concatenate([[0.0], np.cumsum(course.horizontal_m)])
    edges = terrain_sections(course)
    s = course.cumulative_m
    expected = [0, 1000, 3000, 4000, 5000]  # horizontal positions of the edges
    np.testing.assert_allclose(np.interp(edges, s, h), expected, atol=1e-9)
    plan = power_plan(simulate(course, _rider(), 300.0), by="climb")
    assert list(plan["kind"]) == ["flat", "climb", "descent", "flat"]
    # the climb's grade is its rise over its run, level ramp included
    assert plan["grade_pct"].iloc[1] == pytest.approx(100 * 0.05 * 1900 / 2000, rel=1e-9)


def test_terrain_sections_respect_min_length():
    rng = np.random.default_rng(7)
    pieces = [(float(rng.integers(1, 12)) * 50, float(rng.normal(0, 0.05))) for _ in range(60)]
    course = profile(*pieces)
    for min_len in (0.0, 300.0, 800.0):
        edges = terrain_sections(course, min_length_m=min_len)
        assert edges[0] == 0 and edges[-1] == pytest.approx(course.length_m)
        assert np.all(np.diff(edges) >= min_len - 1e-9)
        assert np.all(np.isin(np.round(edges, 6), np.round(course.cumulative_m, 6)))  # segment ends only
    # no merging: every change of kind is an edge
    assert len(terrain_sections(course, min_length_m=0.0)) >= len(terrain_sections(course, min_length_m=800.0))


def test_one_short_course_is_one_section():
    course = Course.from_profile([0.0, 100.0, 200.0], [0.0, 3.0, 0.0], name="short")
    np.testing.assert_allclose(terrain_sections(course), [0.0, course.length_m])
    np.testing.assert_allclose(km_edges(course), [0.0, course.length_m])


def _rider():
    from pacing import get_preset

    return get_preset("ecmi2009")


def test_bad_options_fail_loudly(nlp_result):
    with pytest.raises(InputError, match="unknown plan segmentation 'mile'"):
        power_plan(nlp_result, by="mile")
    with pytest.raises(InputError, match="climb_grade"):
        power_plan(nlp_result, by="climb", climb_grade=0.0)


def test_plan_power_rides_the_targets(nlp_result):
    plan = power_plan(nlp_result, by="km")
    p = plan_power(plan, nlp_result.course)
    assert p.shape == (nlp_result.course.n_segments,)
    assert set(np.round(p, 9)) <= set(np.round(plan["target_power_w"], 9))
    # a constant plan ridden from its own plan is the same ride
    const = simulate(nlp_result.course, nlp_result.rider, 435.0)
    again = simulate(const.course, const.rider, plan_power(power_plan(const), const.course))
    assert again.total_time_s == pytest.approx(const.total_time_s, rel=1e-12)


def test_format_and_csv(nlp_result, tmp_path):
    plan = power_plan(nlp_result, by="climb")
    text = format_plan(plan)
    lines = text.splitlines()
    assert len(lines) == len(plan) + 3  # header, units, rows, total
    assert "[W]" in lines[1] and "[km/h]" in lines[1]
    assert lines[-1].split()[0] == "total" and nlp_result.summary()["time_hms"] in lines[-1]
    path = write_plan(plan, tmp_path / "plan.csv")
    back = pd.read_csv(path)
    assert list(back.columns) == COLUMNS
    assert back["split_time_s"].sum() == pytest.approx(nlp_result.total_time_s, rel=1e-9)
    assert not list(tmp_path.glob("*.tmp"))
