"""WGS84 geodesics and local east/north coordinates against closed forms and published values."""
import math

import numpy as np
import pytest
from geographiclib.geodesic import Geodesic

from pacing.course import Course
from pacing.geodesy import east_north_to_lat_lon, geodesic_length_m, geodesic_steps, local_east_north

A_M = 6378137.0  # WGS84 semi-major axis


def test_quarter_meridian():
    # WGS84 quarter meridian, equator to pole: 10 001 965.729 m (NIMA TR8350.2 / Karney)
    assert geodesic_length_m([0.0, 90.0], [0.0, 0.0]) == pytest.approx(10_001_965.729, abs=1e-3)


def test_degree_of_longitude_on_the_equator():
    # along the equator a geodesic (shorter than half way round) is the equator: a * pi / 180
    assert geodesic_length_m([0.0, 0.0], [10.0, 11.0]) == pytest.approx(A_M * math.pi / 180, abs=1e-6)


def test_haversine_is_within_half_a_percent():
    lat, lon = [46.0, 46.3, 45.9], [14.0, 14.2, 14.6]
    r = 6371008.8
    hav = 0.0
    for a, b, c, d in zip(lat, lon, lat[1:], lon[1:]):
        p1, p2, dl = math.radians(a), math.radians(c), math.radians(d - b)
        h = math.sin((p2 - p1) / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
        hav += 2 * r * math.asin(math.sqrt(h))
    assert geodesic_length_m(lat, lon) == pytest.approx(hav, rel=0.005)
    assert geodesic_length_m(lat, lon) != pytest.approx(hav, rel=1e-5)  # and it is not a haversine


def test_east_north_directions_and_headings():
    x, y = local_east_north([46.0, 46.001, 46.001], [14.0, 14.0, 14.001])
    assert x[1] == pytest.approx(0.0, abs=1e-9) and y[1] > 100
    assert x[2] - x[1] > 70 and y[2] - y[1] == pytest.approx(0.0, abs=1e-3)
    course = Course(x, y, [0.0, 1.0, 2.0])
    np.testing.assert_allclose(course.heading_rad, [0.0, math.pi / 2], atol=1e-4)


def test_steps_are_the_geodesics():
    rng = np.random.default_rng(5)
    lat = 46.0 + np.cumsum(rng.normal(0, 2e-4, 200))
    lon = 14.0 + np.cumsum(rng.normal(0, 2e-4, 200))
    length, heading = geodesic_steps(lat, lon)
    for i in (0, 77, 198):
        g = Geodesic.WGS84.Inverse(lat[i], lon[i], lat[i + 1], lon[i + 1])
        assert length[i] == pytest.approx(g["s12"], abs=1e-8)  # two implementations of Karney: 15 nm
        assert math.degrees(heading[i]) % 360 == pytest.approx(g["azi1"] % 360, abs=0.01)


def test_azimuthal_equidistant_segments_keep_their_length():
    # a 60 km wandering track: distances from the start are exact, and each
    # segment is longer than its geodesic by at most (r/R)^2 / 6
    lat = np.linspace(46.0, 46.4, 400) + 0.05 * np.sin(np.linspace(0, 9, 400))
    lon = np.linspace(14.0, 14.5, 400)
    x, y = local_east_north(lat, lon)
    g = Geodesic.WGS84.Inverse(lat[0], lon[0], lat[-1], lon[-1])
    r = np.hypot(x[-1], y[-1])
    assert r == pytest.approx(g["s12"], rel=1e-12) and r > 50_000
    assert math.degrees(math.atan2(x[-1], y[-1])) == pytest.approx(g["azi1"], abs=1e-9)
    length, _ = geodesic_steps(lat, lon)
    ratio = np.hypot(np.diff(x), np.diff(y)) / length
    bound = (r / 6.35e6) ** 2 / 6
    assert np.all(np.abs(ratio - 1) < bound + 1e-9)
    assert np.sum(np.hypot(np.diff(x), np.diff(y))) == pytest.approx(length.sum(), rel=1e-4)


def test_east_north_to_lat_lon_inverts_local_east_north():
    lat = np.array([46.0, 46.01, 46.3, 45.9, 46.0])
    lon = np.array([14.0, 14.02, 14.2, 14.6, 15.3])
    x, y = local_east_north(lat, lon)
    back_lat, back_lon = east_north_to_lat_lon(x, y, lat[0], lon[0])
    assert np.abs(back_lat - lat).max() < 1e-12 and np.abs(back_lon - lon).max() < 1e-12


def test_east_north_to_lat_lon_closed_forms():
    a = 6378137.0  # along the equator a geodesic is the equator: a degree of longitude is a * pi / 180
    lat, lon = east_north_to_lat_lon([a * np.pi / 180, -a * np.pi / 180], [0.0, 0.0], 0.0, 179.5)
    assert np.allclose(lat, 0.0, atol=1e-12) and lon == pytest.approx([-179.5, 178.5], abs=1e-9)
    lat, _ = east_north_to_lat_lon([0.0], [10_001_965.729], 0.0, 0.0)  # the WGS84 quarter meridian
    assert lat[0] == pytest.approx(90.0, abs=1e-7)
