"""Latitude and longitude to metres: geodesics on the WGS84 ellipsoid.

A GPS track is a list of (latitude, longitude) points.  The model needs a
plane polyline of points (x, y) [m] east and north whose segment lengths
are the ground distances and whose directions are the headings.  Both come
from geodesics on the WGS84 ellipsoid, solved with pyproj's `Geod`
(Karney's algorithms [1]_ in PROJ's C library, accurate to about 15 nm at
any distance, on whole arrays at once: a 25,000-point ride takes
milliseconds, where a Python loop over geographiclib took seconds):

* `geodesic_steps`: length and heading of each step between consecutive
  points, the distances of the course;
* `local_east_north`: the azimuthal equidistant projection around the
  start, ``x = r sin(a)``, ``y = r cos(a)`` with ``r`` the geodesic
  distance from the start and ``a`` its azimuth there;
* `east_north_to_lat_lon`: its exact inverse (the direct geodesic problem
  from the origin with azimuth ``atan2(x, y)`` and length ``hypot(x, y)``),
  which puts a course's points back on the map for a FIT course file.  Distances from the
  start are exact; a segment at distance ``r`` from the start is
  lengthened by at most ``(r / R)^2 / 6`` (``R`` the earth's radius): 4e-5
  at 100 km, which no pacing result can see.  Directions are relative to
  north at the start, which differs from local north by the meridians'
  convergence (0.4 degrees 60 km east of a start at 46 N).

References
----------
.. [1] C. F. F. Karney, "Algorithms for geodesics", J. Geodesy 87, 43-55,
   2013, doi:10.1007/s00190-012-0578-z.
.. [2] J. P. Snyder, "Map Projections: A Working Manual", USGS Professional
   Paper 1395, 1987, section 25 (azimuthal equidistant).
"""
from __future__ import annotations

import numpy as np
from pyproj import Geod

_WGS84 = Geod(ellps="WGS84")


def geodesic_steps(lat_deg, lon_deg) -> tuple[np.ndarray, np.ndarray]:
    """Length [m] and heading [rad] of each step between consecutive points.

    Parameters
    ----------
    lat_deg, lon_deg : array_like
        Latitude and longitude of ``n + 1`` points [degrees], WGS84.

    Returns
    -------
    length_m : numpy.ndarray
        Geodesic length of each of the ``n`` steps [m].
    heading_rad : numpy.ndarray
        Direction of each step [rad], clockwise from north: the circular
        mean of the geodesic's azimuths at its two ends (0 for a step of
        zero length).
    """
    lat = np.asarray(lat_deg, dtype=float)
    lon = np.asarray(lon_deg, dtype=float)
    if len(lat) < 2:
        return np.empty(0), np.empty(0)
    azi1, back, length = _WGS84.inv(lon[:-1], lat[:-1], lon[1:], lat[1:])
    a1, a2 = np.radians(azi1), np.radians(np.asarray(back) + 180.0)  # the forward azimuth at the far end
    heading = np.arctan2(np.sin(a1) + np.sin(a2), np.cos(a1) + np.cos(a2))
    length = np.asarray(length, dtype=float)
    heading[length == 0] = 0.0
    return length, np.mod(heading, 2 * np.pi)


def geodesic_length_m(lat_deg, lon_deg) -> float:
    """Total geodesic length of a track on WGS84 [m]."""
    return float(geodesic_steps(lat_deg, lon_deg)[0].sum())


def local_east_north(lat_deg, lon_deg) -> tuple[np.ndarray, np.ndarray]:
    """Azimuthal equidistant coordinates (x east, y north) [m] around the first point.

    Parameters
    ----------
    lat_deg, lon_deg : array_like
        Latitude and longitude of the points [degrees], WGS84.

    Returns
    -------
    x_m, y_m : numpy.ndarray
        East and north of the first point [m] (see the module doc).
    """
    lat = np.asarray(lat_deg, dtype=float)
    lon = np.asarray(lon_deg, dtype=float)
    if len(lat) == 0:
        return np.zeros(0), np.zeros(0)
    azi, _, r = _WGS84.inv(np.full(len(lat), lon[0]), np.full(len(lat), lat[0]), lon, lat)
    a = np.radians(azi)
    x, y = r * np.sin(a), r * np.cos(a)
    x[0] = y[0] = 0.0
    return x, y


def east_north_to_lat_lon(x_m, y_m, origin_lat_deg: float, origin_lon_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Latitude and longitude of azimuthal equidistant coordinates around an origin.

    The inverse of `local_east_north`: the point at (x, y) lies at the
    geodesic distance ``hypot(x, y)`` from the origin, in the direction
    ``atan2(x, y)`` clockwise from north there.

    Parameters
    ----------
    x_m, y_m : array_like
        East and north of the origin [m].
    origin_lat_deg, origin_lon_deg : float
        The origin (the point x = y = 0) [degrees], WGS84.

    Returns
    -------
    lat_deg, lon_deg : numpy.ndarray
        WGS84 latitude [degrees] and longitude [degrees, -180..180].
    """
    x = np.asarray(x_m, dtype=float).ravel()
    y = np.asarray(y_m, dtype=float).ravel()
    if len(x) == 0:
        return np.zeros(0), np.zeros(0)
    lon, lat, _ = _WGS84.fwd(np.full(len(x), float(origin_lon_deg)), np.full(len(x), float(origin_lat_deg)),
                             np.degrees(np.arctan2(x, y)), np.hypot(x, y))
    return np.asarray(lat, dtype=float), (np.asarray(lon, dtype=float) + 180.0) % 360.0 - 180.0
