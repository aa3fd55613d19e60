"""The cornering grip read off a ride (pacing.cornering) and the finish speed a replay brakes to.

The rides are synthetic 1 Hz records on a staircase of 200 m legs joined
by quarter circles of 10 m radius, with the speed given along the path:
8 m/s on the legs and, where the rider slows for the turns, a dip to a
chosen corner speed over the 40 m before and after each turn.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pacing.cornering import APPROACH_M, MIN_CORNERS, ride_grip
from pacing.curvature import turn_radius_m
from pacing.model import Model
from pacing.pieces import cut_ride
from pacing.rider import Rider
from pacing.simulate import simulate

LEG_M, RADIUS_M, CRUISE_MS, G = 200.0, 10.0, 8.0, 9.81


def staircase(turns: int, step_m: float = 0.5):
    """East, north [m] and path distance of legs and alternating left / right quarter turns."""
    xs, ys = [np.array([0.0])], [np.array([0.0])]
    x, y, heading, turn_at = 0.0, 0.0, np.pi / 2, []  # heading: clockwise from north
    s = 0.0
    for k in range(turns + 1):
        n = int(LEG_M / step_m)
        d = step_m * np.arange(1, n + 1)
        xs.append(x + d * np.sin(heading))
        ys.append(y + d * np.cos(heading))
        x, y, s = xs[-1][-1], ys[-1][-1], s + LEG_M
        if k == turns:
            break
        side = -1.0 if k % 2 else 1.0  # right (clockwise), then left
        arc = 0.5 * np.pi * RADIUS_M
        m = int(arc / step_m)
        phi = np.linspace(0, 0.5 * np.pi, m + 1)[1:]
        cx, cy = x + side * RADIUS_M * np.cos(heading), y - side * RADIUS_M * np.sin(heading)
        ang = heading + side * phi
        xs.append(cx - side * RADIUS_M * np.cos(ang))
        ys.append(cy + side * RADIUS_M * np.sin(ang))
        turn_at.append(s + 0.5 * arc)
        x, y, s, heading = xs[-1][-1], ys[-1][-1], s + arc, heading + side * 0.5 * np.pi
    east, north = np.concatenate(xs), np.concatenate(ys)
    path = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(east), np.diff(north)))])
    return east, north, path, np.array(turn_at)


def ride_on(turns: int, corner_ms: float | None, fast_from: int | None = None, fast: float | None = None):
    """A 1 Hz ride of the staircase, slowing to `corner_ms` at each turn (None: never slowing).

    From turn `fast_from` on, the rider slows to `fast` instead.
    """
    east, north, path, turn_at = staircase(turns)
    speed = np.full(path.shape, CRUISE_MS)
    if corner_ms is not None:
        for k, c in enumerate(turn_at):
            low = fast if fast_from is not None and k >= fast_from else corner_ms
            near = np.abs(path - c) < APPROACH_M
            w = 0.5 * (1 + np.cos(np.pi * (path[near] - c) / APPROACH_M))  # 1 at the turn, 0 at +-40 m
            speed[near] = CRUISE_MS - (CRUISE_MS - low) * w
    clock = np.concatenate([[0.0], np.cumsum(np.diff(path) / (0.5 * (speed[1:] + speed[:-1])))])
    t = np.arange(0.0, clock[-1])
    lat0 = 46.0
    lat = lat0 + np.interp(t, clock, north) / 111_195.0
    lon = 14.0 + np.interp(t, clock, east) / (111_195.0 * np.cos(np.radians(lat0)))
    return pd.DataFrame({"time_s": t, "lat_deg": lat, "lon_deg": lon, "elevation_m": 300.0,
                         "power_w": 150.0, "distance_m": np.interp(t, clock, path)})


def test_the_grip_reproduces_the_corner_speeds():
    # The rider slows to 4.5 m/s at each of 12 turns.  With the grip read
    # off the ride, the model's cap sqrt(mu g r) on the same polyline is the
    # rider's corner speed (the radius measured there, not the 10 m drawn,
    # is what the cap uses), and no turn was ridden faster than the cap.
    corner = 4.5
    pieces = cut_ride(ride_on(12, corner))
    found = ride_grip(pieces)
    assert found.corners == found.slowed == 12 and found.grip is not None
    piece = pieces.pieces[0]
    radius = turn_radius_m(piece.course)
    turns = radius < 30.0
    slowest = piece.point_speed_ms[turns].min()
    assert slowest == pytest.approx(corner, rel=0.05)
    capped = np.sqrt(found.grip * G * radius[turns & (piece.point_speed_ms < 1.05 * corner)])
    assert np.median(capped) == pytest.approx(corner, rel=0.1)
    assert np.all(piece.point_speed_ms[turns] <= np.sqrt(found.grip * G * radius[turns]) * 1.05)
    # and far below the tyres' 0.6, which is what made the city replays fast
    assert found.grip < 0.4


def test_the_cap_keeps_under_the_turns_taken_faster():
    # 12 turns slowed to 4.5 m/s and 12 more at 6 m/s: the cap applies at
    # every turn, so it is set by the faster ones (the 90th percentile), not
    # by the slow ones the rider would otherwise be replayed braking into
    slow, fast = ride_grip(cut_ride(ride_on(12, 4.5))), ride_grip(cut_ride(ride_on(24, 4.5, fast_from=12, fast=6.0)))
    assert fast.slowed == 24 and fast.grip == pytest.approx(slow.grip * (6.0 / 4.5) ** 2, rel=0.1)


def test_turns_the_rider_did_not_slow_for_are_not_counted():
    # the same turns at 8 m/s throughout (or climbing through hairpins at
    # whatever the power gives): the turns did not set the speed, so they
    # say nothing of the limit, and the model's grip is kept
    found = ride_grip(cut_ride(ride_on(12, None)))
    assert found.grip is None and found.corners == 12 and found.slowed == 0
    assert "too few" in found.describe()


def test_too_few_turns_keep_the_models_grip():
    found = ride_grip(cut_ride(ride_on(MIN_CORNERS - 2, 4.0)))
    assert found.grip is None and found.corners == found.slowed == MIN_CORNERS - 2


# -- the finish speed ------------------------------------------------------------------------
def test_a_stop_at_the_finish_is_ridden_braking_to_it():
    from pacing.course import Course

    x = np.linspace(0, 2000, 21)
    course = Course(x, np.zeros_like(x), np.zeros_like(x), name="flat")
    rider = Rider()
    free = simulate(course, rider, 250.0, model=Model.realistic(start_speed_ms=8.0))
    stop = simulate(course, rider, 250.0, model=Model.realistic(start_speed_ms=8.0, finish_speed_ms=2.0))
    assert stop.series["end_speed_ms"][-1] == pytest.approx(2.0)
    assert free.series["end_speed_ms"][-1] > 8.0
    # only the last segment brakes, and it takes longer
    assert stop.series["brake_n"][:-1] == pytest.approx(0.0) and stop.series["brake_n"][-1] > 0
    assert stop.time_s[-1] > free.time_s[-1] and stop.time_s[:-1] == pytest.approx(free.time_s[:-1])
    # without inertia there is no speed to arrive at: the option is ignored
    steady = simulate(course, rider, 250.0, model=Model(finish_speed_ms=2.0))
    assert steady.total_time_s == pytest.approx(simulate(course, rider, 250.0).total_time_s)


def test_a_replayed_piece_that_ends_at_a_stop_brakes_to_its_recorded_speed():
    # two pieces: the first ends where the rider stood for a minute, the
    # second where the record ends (no stop known: free)
    ride = ride_on(6, 4.5)
    i = len(ride) // 2
    hold = pd.DataFrame([ride.iloc[i]] * 60).reset_index(drop=True)
    hold["time_s"] = ride.time_s.iloc[i] + np.arange(1, 61)
    after = ride.iloc[i + 1:].copy()
    after["time_s"] += 60
    stopped = pd.concat([ride.iloc[:i + 1], hold, after], ignore_index=True)
    pieces = cut_ride(stopped)
    assert [p.ends_at_stop for p in pieces.pieces] == [True, False]
    first = pieces.pieces[0]
    assert first.finish_speed_ms == pytest.approx(first.point_speed_ms[-1])
    assert pieces.pieces[1].finish_speed_ms is None


def test_the_nlp_plans_to_arrive_at_the_finish_speed():
    from pacing.course import Course
    from pacing.run import solve

    x = np.linspace(0, 3000, 31)
    course = Course(x, np.zeros_like(x), 5 * np.sin(x / 500), name="rolling")
    rider = Rider()
    free = solve(course, rider, "nlp", model=Model.realistic(fatigue="cp3"))
    stop = solve(course, rider, "nlp", model=Model.realistic(fatigue="cp3", finish_speed_ms=2.0))
    assert free.success and stop.success and stop.extras["certified_global"]
    assert stop.series["end_speed_ms"][-1] == pytest.approx(2.0, abs=1e-6)
    assert free.series["end_speed_ms"][-1] > 5.0
    assert stop.total_time_s > free.total_time_s


def test_a_piece_before_a_lost_signal_does_not_stop():
    # 90 s without samples while riding on: the piece before the gap is
    # not braked (the rider did not stand), nor is the last one
    ride = ride_on(14, 4.5)
    gap = ride.drop(index=range(len(ride) // 2, len(ride) // 2 + 90)).reset_index(drop=True)
    pieces = cut_ride(gap)
    kinds = [c.kind for c in pieces.cuts]
    assert kinds.count("gap") == 1 and "stop" not in kinds
    assert len(pieces.pieces) == 2 and not any(p.ends_at_stop for p in pieces.pieces)
