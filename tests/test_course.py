"""`Course` geometry (report section 3, MATLAB ``calculate_trackdata``) and the CSV reader.

Expected values are right triangles and compass points worked by hand.
"""
from __future__ import annotations

import gzip
import math

import numpy as np
import pytest

from pacing import Course, InputError, read_course


def test_3_4_5_segment_by_hand():
    # horizontal run 4 m, rise 3 m: path length 5 m, angle asin(3/5),
    # report grade tan(asin(3/5)) = (3/5) / (4/5) = 3/4, sine 3/5
    pts = [[0, 0, 0], [4, 0, 3]]
    c = Course.from_points(pts)
    assert c.distance_m.tolist() == [5.0]
    assert c.horizontal_m.tolist() == [4.0]
    assert c.rise_m.tolist() == [3.0]
    assert c.grade[0] == pytest.approx(0.75, rel=1e-15)
    assert Course.from_points(pts, grade_method="rise_over_run").grade[0] == 0.75
    assert Course.from_points(pts, grade_method="sine").grade[0] == pytest.approx(0.6, rel=1e-15)


def test_report_slope_equals_matlab_formula_and_rise_over_run():
    rng = np.random.default_rng(2009)
    step = rng.normal(0, 50, (500, 3))
    step[:, 2] *= 0.2
    pts = np.vstack([[0, 0, 0], np.cumsum(step, axis=0)])
    report = Course.from_points(pts)
    # MATLAB: d = norm(p_i - p_{i-1}); h = -(z_i - z_{i-1}); angle = asin(-h/d); s = tan(angle)
    d = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    h = -np.diff(pts[:, 2])
    matlab = np.tan(np.arcsin(-h / d))
    np.testing.assert_allclose(report.distance_m, d, rtol=1e-15)
    np.testing.assert_allclose(report.grade, matlab, rtol=1e-15)
    # tan(asin(dz/d)) is rise over horizontal run: the same number, to rounding
    ror = Course.from_points(pts, grade_method="rise_over_run").grade
    np.testing.assert_allclose(report.grade, ror, rtol=1e-12, atol=1e-15)
    # the sine is the rise over path length, s / sqrt(1 + s^2): smaller in magnitude
    sine = Course.from_points(pts, grade_method="sine").grade
    np.testing.assert_allclose(sine, ror / np.sqrt(1 + ror**2), rtol=1e-12, atol=1e-15)
    assert np.all(np.abs(sine) <= np.abs(ror))


def test_unknown_slope_method_fails_loudly():
    with pytest.raises(InputError, match=r"unknown grade method 'grade'; expected one of report, rise_over_run, sine"):
        Course.from_points([[0, 0, 0], [1, 0, 0]], grade_method="grade")


@pytest.mark.parametrize("dx, dy, heading_deg", [
    (0, 1, 0), (1, 1, 45), (1, 0, 90), (1, -1, 135), (0, -1, 180), (-1, -1, 225), (-1, 0, 270), (-1, 1, 315),
])
def test_heading_clockwise_from_north(dx, dy, heading_deg):
    c = Course([0, dx], [0, dy], [0, 0])
    assert math.degrees(c.heading_rad[0]) == pytest.approx(heading_deg, abs=1e-12)
    assert 0 <= c.heading_rad[0] < 2 * math.pi


def test_cumulative_distances_and_ascent():
    c = Course([0, 3, 3, 0], [0, 0, 4, 4], [0, 0, 10, 5])
    np.testing.assert_allclose(c.distance_m, [3, math.hypot(4, 10), math.hypot(3, 5)])
    np.testing.assert_allclose(c.cumulative_m, np.concatenate([[0], np.cumsum(c.distance_m)]))
    np.testing.assert_allclose(c.start_m, c.cumulative_m[:-1])
    assert c.length_m == pytest.approx(c.cumulative_m[-1])
    assert c.ascent_m == 10.0
    assert c.n_segments == 3
    np.testing.assert_array_equal(c.points(), [[0, 0, 0], [3, 0, 0], [3, 4, 10], [0, 4, 5]])


def test_course_is_frozen_and_read_only():
    c = Course([0, 1, 2], [0, 0, 0], [0, 0, 1])
    with pytest.raises(AttributeError):
        c.name = "other"
    with pytest.raises(ValueError):
        c.z_m[0] = 5.0


def test_resample_straight_climb():
    # 1000 m of horizontal road at a steady 3 %, as two uneven segments
    c = Course([0, 300, 1000], [0, 0, 0], [0, 9, 30])
    r = c.resample(100.0)
    assert r.n_segments == 10
    np.testing.assert_allclose(r.horizontal_m, 100.0, rtol=1e-12)
    np.testing.assert_allclose(r.grade, 0.03, rtol=1e-12)
    np.testing.assert_allclose(r.points()[[0, -1]], c.points()[[0, -1]])
    assert r.meta["resampled_m"] == 100.0


def test_resample_follows_the_path_round_a_corner():
    # east 400 m climbing 20 m, then north 400 m descending 20 m
    c = Course([0, 400, 400], [0, 0, 400], [0, 20, 0])
    r = c.resample(50.0)
    assert r.n_segments == 16
    assert r.length_m == pytest.approx(c.length_m, rel=1e-12)  # the corner is a grid point
    np.testing.assert_allclose(r.grade[:8], 0.05, rtol=1e-12)
    np.testing.assert_allclose(r.grade[8:], -0.05, rtol=1e-12)
    np.testing.assert_allclose(np.degrees(r.heading_rad), [90] * 8 + [0] * 8, atol=1e-9)
    # every new point lies on the old polyline
    x, y = r.x_m, r.y_m
    assert np.all((np.isclose(y, 0) & (x <= 400)) | np.isclose(x, 400))


@pytest.mark.parametrize("length", [0.0, -5.0, float("nan")])
def test_resample_rejects_non_positive_length(length):
    with pytest.raises(InputError, match="segment length must be positive"):
        Course([0, 1000], [0, 0], [0, 0]).resample(length)


def test_from_profile():
    c = Course.from_profile([0, 100, 250, 400], [10, 12, 9, 9], name="p")
    np.testing.assert_array_equal(c.x_m, [0, 100, 250, 400])
    np.testing.assert_array_equal(c.y_m, 0)
    np.testing.assert_allclose(c.grade, [0.02, -0.02, 0.0], rtol=1e-14, atol=1e-16)
    np.testing.assert_allclose(c.heading_rad, math.pi / 2)
    np.testing.assert_allclose(c.distance_m, [math.hypot(100, 2), math.hypot(150, 3), 150])


def test_from_profile_errors():
    with pytest.raises(InputError, match="different lengths"):
        Course.from_profile([0, 1, 2], [0, 1])
    with pytest.raises(InputError, match=r"^p: point 3: distance_m decreases \(50 < 100\)$"):
        Course.from_profile([0, 100, 50], [0, 1, 2], name="p")
    with pytest.raises(InputError, match=r"^p: point 2 is straight above"):
        Course.from_profile([0, 0, 50], [0, 1, 2], name="p")


@pytest.mark.parametrize("x, y, z, msg", [
    ([0], [0], [0], r"^c: a course needs at least 2 points, got 1$"),
    ([0, 1], [0, 1], [0], r"^c: x, y and z have different lengths$"),
    ([0, 1, 1], [0, 0, 0], [0, 1, 1], r"^c: point 3 duplicates the point before it"),
    ([0, 1, 1], [0, 0, 0], [0, 1, 5], r"^c: point 3 is straight above or below the point before it"),
    ([0, 1, np.nan], [0, 0, 0], [0, 1, 5], r"^c: point 3 has a missing or non-finite coordinate \(x_m = nan\)$"),
    ([0, 1, 2], [0, np.inf, 0], [0, 1, 5], r"^c: point 2 has a missing or non-finite coordinate \(y_m = inf\)$"),
    # the first bad point, whichever its column
    ([0, 1, 2], [0, 0, np.nan], [0, np.inf, 5], r"^c: point 2 has a missing or non-finite coordinate \(z_m = inf\)$"),
    # physical bounds come before any arithmetic: a 1e308 m step is what it is, never a "vertical segment"
    ([0, 1e308, 2], [0, 0, 0], [0, 1, 5], r"^c: point 2: x_m = 1e\+308 m is outside -20,037,508..20,037,508 m$"),
    ([0, 1, 2], [0, 0, 0], [0, 1, 10_001], r"^c: point 3: z_m = 10001 m is outside -10,000..10,000 m$"),
])
def test_course_validation_names_the_point(x, y, z, msg):
    with pytest.raises(InputError, match=msg):
        Course(x, y, z, name="c")


def test_from_points_shape():
    with pytest.raises(InputError, match=r"points must be an \(n, 3\) matrix"):
        Course.from_points([[0, 0], [1, 1]])


# -- the CSV reader ------------------------------------------------------------
def test_read_point_csv(tmp_path):
    f = tmp_path / "c.csv"
    f.write_text("x_m,y_m,z_m\n0,0,0\n4,0,3\n\n4,10,3\n")
    c = read_course(f)
    assert c.name == "c.csv" and c.n_segments == 2
    np.testing.assert_allclose(c.grade, [0.75, 0.0], atol=1e-15)
    assert c.meta["reader"] == "csv-points"


def test_read_profile_csv(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("distance_m,elevation_m\n0,100\n500,110\n1000,100\n")
    c = read_course(f)
    np.testing.assert_allclose(c.grade, [0.02, -0.02], rtol=1e-14)
    assert c.meta["reader"] == "csv-profile"


@pytest.mark.parametrize("raw", [
    b"\xef\xbb\xbfX_m, y_m ,z_m\r\n0,0,0\r\n4,0,3\r\n",  # BOM, CRLF, case and spaces in the header
    b"x_m,y_m,z_m\r0,0,0\r4,0,3\r",                     # old Mac line ends
])
def test_read_csv_encodings_and_line_ends(tmp_path, raw):
    f = tmp_path / "c.csv"
    f.write_bytes(raw)
    assert read_course(f).grade[0] == pytest.approx(0.75)


def test_read_gzipped_csv(tmp_path):
    f = tmp_path / "c.csv.gz"
    f.write_bytes(gzip.compress(b"x_m,y_m,z_m\n0,0,0\n4,0,3\n"))
    assert read_course(f).distance_m.tolist() == [5.0]


def test_reader_slope_method(tmp_path):
    f = tmp_path / "c.csv"
    f.write_text("x_m,y_m,z_m\n0,0,0\n4,0,3\n")
    assert read_course(f, grade_method="sine").grade[0] == pytest.approx(0.6)


def test_profile_csv_decreasing_distance_names_row(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("distance_m,elevation_m\n0,100\n\n500,110\n400,100\n")
    with pytest.raises(InputError, match=r"p.csv: row 5: distance_m decreases \(400 < 500\)$"):
        read_course(f)


def test_row_numbers_count_blank_lines(tmp_path):
    f = tmp_path / "c.csv"
    f.write_text("x_m,y_m,z_m\n\n0,0,0\n\n\n1,0,0\n1,0,0\n")
    with pytest.raises(InputError, match=r"c.csv: row 7 duplicates the point before it"):
        read_course(f)
