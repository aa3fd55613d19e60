"""Elevation cleaning and resampling, against hand counts and closed forms."""
import numpy as np
import pytest

from pacing import InputError
from pacing.cleaning import (ascent_m, clean_points, deadband, hysteresis_ascent_m, simplify, smooth_elevation,
                             split_long)


def test_hysteresis_by_hand():
    # 0 -> 3 (under 5) -> 0 -> 6 (+6, ref 6) -> 2 (fall 4, under 5) -> 9 (+3 from 6: no) -> 12 (+6)
    assert hysteresis_ascent_m([0, 3, 0, 6, 2, 9, 12]) == 12.0
    assert hysteresis_ascent_m([0, 4, 0, 4, 0]) == 0.0
    assert hysteresis_ascent_m([10, 0, 5]) == 5.0  # a fall of 10 moves the reference down
    assert hysteresis_ascent_m([]) == 0.0
    assert ascent_m([0, 3, 0, 6, 2, 9, 12]) == 3 + 6 + 7 + 3


def test_savitzky_golay_keeps_a_parabola_exactly():
    s = np.linspace(0.0, 2000.0, 401)
    z = 500 + 0.04 * s - 1.5e-5 * s**2
    grid, zs = smooth_elevation(s, z, smooth_m=200.0)
    np.testing.assert_allclose(zs, np.interp(grid, s, z), atol=1e-8)


def test_deadband_flattens_small_bumps_keeps_climbs():
    s = np.arange(0.0, 5000.0, 5.0)
    bumps = 1.5 * np.sin(s / 40.0)  # 3 m peak to peak
    assert ascent_m(deadband(bumps, 3.5)) == pytest.approx(0.0, abs=1e-9)
    climb = 0.06 * s  # 300 m at 6 %
    out = deadband(climb, 3.5)
    # a single climb from start to end loses half the band (the two passes meet in the middle)
    assert ascent_m(out) == pytest.approx(climb[-1] - climb[0] - 3.5 / 2, abs=1e-9)
    mid = slice(100, 900)
    np.testing.assert_allclose(np.diff(out[mid]) / 5.0, 0.06, atol=1e-12)


def test_noisy_climb_is_recovered():
    rng = np.random.default_rng(2009)
    s = np.arange(0.0, 10_000.0, 4.0)
    true = np.where(s < 5000, 0.05 * s, 250 - 0.03 * (s - 5000))  # 250 m up, 150 m down
    noisy = true + rng.normal(0.0, 1.0, len(s))
    assert ascent_m(noisy) > 1000  # noise makes the raw count meaningless
    for elevation, options in (("savgol", {"smooth_m": 150.0, "deadband_m": 3.5, "max_grade": 0.25}),
                               ("road", {"smooth_m": 100.0, "max_grade": 0.25, "curve_m": 3.0})):
        x, y, z, report = clean_points(s, np.zeros_like(s), noisy, segment_length_m=100.0, elevation=elevation,
                                       **options)
        assert report["ascent_after_m"] == pytest.approx(250, rel=0.05), elevation
        assert report["grade_range_after"][1] < 0.08 and report["grade_range_after"][0] > -0.06
        assert report["ascent_before_m"] > 1000 and report["segments"] == 100
        assert report["elevation"] == elevation


def test_simplify_keeps_corners_and_drops_straight_points():
    t = np.linspace(0.0, 1.0, 101)
    x = np.concatenate([t * 100, np.full(100, 100.0), 100 - t[1:] * 100])
    y = np.concatenate([np.zeros(101), t[1:] * 100, np.full(100, 100.0)])
    keep = simplify(x, y, 1.0)
    np.testing.assert_array_equal(keep, [0, 100, 200, 300])


def _simplify_recursive(x, y, tolerance_m):
    """Ramer-Douglas-Peucker as its definition reads: split at the farthest vertex (the first of equals), recurse."""
    keep = {0, len(x) - 1}

    def split(a, b):
        if b - a < 2:
            return
        dx, dy = x[b] - x[a], y[b] - y[a]
        dist = []
        for i in range(a + 1, b):
            px, py = x[i] - x[a], y[i] - y[a]
            chord2 = dx * dx + dy * dy
            t = min(max((px * dx + py * dy) / chord2, 0.0), 1.0) if chord2 > 0 else 0.0
            dist.append(np.hypot(px - t * dx, py - t * dy))
        k = int(np.argmax(dist))
        if dist[k] > tolerance_m:
            keep.add(a + 1 + k)
            split(a, a + 1 + k)
            split(a + 1 + k, b)

    split(0, len(x) - 1)
    return sorted(keep)


@pytest.mark.parametrize("seed", range(4))
def test_simplify_keeps_what_the_recursion_keeps(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 400))
    x, y = np.cumsum(rng.normal(size=n)), np.cumsum(rng.normal(size=n))
    if seed == 3:  # ties and repeated points: a zig-zag on a grid, a point twice
        x, y = np.round(x), np.round(y)
        x[n // 2:n // 2 + 2] = x[n // 2]
    for tolerance in (0.0, 0.7, 3.0):
        np.testing.assert_array_equal(simplify(x, y, tolerance), _simplify_recursive(x, y, tolerance))


def test_split_long_cuts_equal_parts():
    s = split_long([0.0, 250.0, 300.0, 1000.0], 100.0)
    gaps = np.diff(s)
    assert gaps.max() <= 100.0 + 1e-9
    np.testing.assert_allclose(s[:4], [0, 250 / 3, 500 / 3, 250])
    assert len(s) == 1 + 3 + 1 + 7


def test_switchbacks_keep_their_length():
    # 20 hairpins of 400 m legs: uniform 100 m chords would cut every bend
    legs = []
    for k in range(20):
        xs = np.linspace(0, 400, 81) if k % 2 == 0 else np.linspace(400, 0, 81)
        legs.append(np.column_stack([xs, np.full(81, 10.0 * k)]))
        legs.append(np.column_stack([np.full(5, xs[-1]) + (2 if k % 2 == 0 else -2) * np.sin(np.linspace(0, np.pi, 5)),
                                     10.0 * k + np.linspace(0, 10, 5)]))
    pts = np.vstack(legs)
    keep = np.concatenate([[True], np.any(np.diff(pts, axis=0) != 0, axis=1)])
    x, y = pts[keep, 0], pts[keep, 1]
    z = np.zeros(len(x))
    xo, yo, zo, _ = clean_points(x, y, z, segment_length_m=100.0, smooth_m=None, max_grade=None)
    length = np.hypot(np.diff(x), np.diff(y)).sum()
    assert np.hypot(np.diff(xo), np.diff(yo)).sum() == pytest.approx(length, rel=0.005)


def test_grade_clip_and_report():
    s = np.arange(0.0, 1001.0, 50.0)
    z = np.zeros_like(s)
    z[10:] += 40.0  # a 40 m cliff over one 50 m segment: 80 %
    x, y, zo, report = clean_points(s, np.zeros_like(s), z, segment_length_m=None, smooth_m=None, max_grade=0.25,
                                    elevation="savgol")
    assert report["grades_clipped"] == 1
    assert report["grade_range_before"][1] == pytest.approx(0.8)
    assert report["grade_range_after"][1] == pytest.approx(0.25)
    assert zo[-1] == pytest.approx(12.5)


@pytest.mark.parametrize("elevation", ["road", "savgol"])
def test_nothing_asked_nothing_changed(elevation):
    rng = np.random.default_rng(1)
    x, y, z = np.cumsum(rng.uniform(1, 5, 50)), rng.normal(0, 1, 50), rng.normal(0, 3, 50)
    xo, yo, zo, report = clean_points(x, y, z, segment_length_m=None, smooth_m=None, elevation=elevation)
    np.testing.assert_array_equal(xo, x)
    np.testing.assert_array_equal(zo, z)
    assert report["grades_clipped"] == 0


@pytest.mark.parametrize("option", ["segment_length_m", "smooth_m", "deadband_m", "max_grade"])
@pytest.mark.parametrize("value", [-1.0, float("nan"), float("inf"), True, "10"])
def test_bad_options(option, value):
    kwargs = {"segment_length_m": None, "smooth_m": None, option: value}
    with pytest.raises(InputError, match="must be a non-negative number"):
        clean_points([0, 10, 20], [0, 0, 0], [0, 1, 2], name="c", **kwargs)


def test_road_cleaning_reports_what_it_moved():
    s = np.arange(0.0, 3000.0, 8.0)
    z = 100 + 0.04 * s
    z[100] += 30.0  # one bad sample
    x, y, zo, report = clean_points(s, np.zeros_like(s), z, segment_length_m=100.0, smooth_m=100.0, max_grade=0.25,
                                    curve_m=3.0)
    assert report["samples_moved_5m"] == 1 and report["largest_move_m"] == pytest.approx(30.0, abs=0.5)
    assert report["noise_down_weighted_pct"] == 0.0 and report["noise_max_m"] == 1.0
    np.testing.assert_allclose(np.diff(zo) / np.diff(x), 0.04, atol=1e-6)  # the road, without its spike


def test_unknown_elevation_method():
    with pytest.raises(InputError, match="unknown elevation method 'kalman'"):
        clean_points([0, 10, 20], [0, 0, 0], [0, 1, 2], segment_length_m=None, smooth_m=None, elevation="kalman")


def test_too_short():
    with pytest.raises(InputError, match="at least 1 m"):
        clean_points([0, 0.1, 0.2], [0, 0, 0], [0, 0, 0], segment_length_m=None, smooth_m=None)
