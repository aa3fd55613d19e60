"""Latitude and longitude to metres: geodesics on the WGS84 ellipsoid.

A GPS track is a list of (latitude, longitude) points.  The model needs a
plane polyline of points (x, y) [m] east and north, whose segment lengths
are the true ground distances and whose directions are the true headings.
Each step between consecutive points is solved as a geodesic on the WGS84
ellipsoid with geographiclib (Karney's algorithms, accurate to about 15 nm
at any distance), and the local coordinates are built step by step::

    x_{i+1} = x_i + s_i sin(a_i),   y_{i+1} = y_i + s_i cos(a_i)

where ``s_i`` is the geodesic length and ``a_i`` the mean of its azimuths at
the two ends.  So every segment of the course has exactly its geodesic
length and heading.  The points are the same as those of an azimuthal
equidistant projection around the start to within a relative error of about
``(r / R)^2`` (``r`` the distance from the start, ``R`` the earth's radius):
1e-4 at 60 km, which no pacing result can see.

References
----------
.. [1] C. F. F. Karney, "Algorithms for geodesics", J. Geodesy 87, 43-55,
   2013, doi:10.1007/s00190-012-0578-z.
"""
from __future__ import annotations

import numpy as np
from geographiclib.geodesic import Geodesic

_WGS84 = Geodesic.WGS84
_MASK = Geodesic.DISTANCE | Geodesic.AZIMUTH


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
    n = max(len(lat) - 1, 0)
    length = np.empty(n)
    heading = np.empty(n)
    for i in range(n):
        g = _WGS84.Inverse(lat[i], lon[i], lat[i + 1], lon[i + 1], _MASK)
        length[i] = g["s12"]
        a1, a2 = np.radians(g["azi1"]), np.radians(g["azi2"])
        heading[i] = np.arctan2(np.sin(a1) + np.sin(a2), np.cos(a1) + np.cos(a2))
    heading[length == 0] = 0.0
    return length, np.mod(heading, 2 * np.pi)


def geodesic_length_m(lat_deg, lon_deg) -> float:
    """Total geodesic length of a track on WGS84 [m]."""
    return float(geodesic_steps(lat_deg, lon_deg)[0].sum())


def local_east_north(lat_deg, lon_deg) -> tuple[np.ndarray, np.ndarray]:
    """Local coordinates (x east, y north) [m] of a track, the start at (0, 0).

    Built from the geodesic steps (see the module doc), so segment lengths
    and headings are the geodesic ones.
    """
    length, heading = geodesic_steps(lat_deg, lon_deg)
    x = np.concatenate([[0.0], np.cumsum(length * np.sin(heading))])
    y = np.concatenate([[0.0], np.cumsum(length * np.cos(heading))])
    return x, y
