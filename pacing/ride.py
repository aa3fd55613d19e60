"""Recorded rides: the samples of a GPX, TCX or FIT file with time stamps.

`read_ride` turns a ride file into a table of samples, one row per point
the GPS readers (`pacing.gps`) keep, in file order:

============  ==========================================================
column        meaning
============  ==========================================================
time_s        time since the first sample [s]
distance_m    distance ridden since the first sample [m]
elevation_m   recorded elevation [m] (NaN where the point has none)
speed_ms      recorded speed [m/s] (NaN where the file has none)
power_w       recorded power [W] (NaN where the file has none)
lat_deg       WGS84 latitude of the sample [degrees]
lon_deg       WGS84 longitude of the sample [degrees]
============  ==========================================================

The distance is the device's own (TCX ``DistanceMeters``, usually from a
wheel sensor or the GPS chip's Doppler track) when every point has one;
otherwise the geodesic length of the path on WGS84 (`pacing.geodesy`,
pyproj).  The speed is the device's (TCX ``TPX/Speed``, GPX
``gpxtpx:speed``); nothing is derived here.  The table's ``attrs`` say
where each came from (``distance_source``, ``speed_source``), the format,
the start time and how many points without a time stamp were dropped.

Parsing is `pacing.gps`'s (expat's callbacks for the XML, fitdecode for FIT).  Unlike
a course, a ride is not cleaned: the calibration (`pacing.calibrate`)
decides which samples it trusts.
"""
from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from .errors import InputError

COLUMNS = ("time_s", "distance_m", "elevation_m", "speed_ms", "power_w", "lat_deg", "lon_deg")

_DISTANCE_TAGS = {"distancemeters"}
_SPEED_TAGS = {"speed"}


def as_ride(ride):
    """`ride` as a table of samples: a table is kept as it is, a path is read by `read_ride`."""
    if isinstance(ride, (str, Path)):
        return read_ride(ride)
    return ride


def ride_name(ride) -> str:
    """What messages call a ride: its ``attrs["source"]``, else ``"ride"``."""
    attrs = getattr(ride, "attrs", None) or {}
    return str(attrs.get("source", "ride"))


def path_m(ride) -> np.ndarray:
    """Distance along the recorded path at each sample [m]: the geodesic length of the positions.

    The distance a course made of the ride's points measures (`pacing.pieces`);
    the ``distance_m`` column where the table has no positions.
    """
    from .geodesy import geodesic_steps

    if {"lat_deg", "lon_deg"} <= set(getattr(ride, "columns", ())):
        lat, lon = np.asarray(ride["lat_deg"], dtype=float), np.asarray(ride["lon_deg"], dtype=float)
        if np.isfinite(lat).all() and np.isfinite(lon).all():
            return np.concatenate([[0.0], np.cumsum(geodesic_steps(lat, lon)[0])])
    d = np.asarray(ride["distance_m"], dtype=float)
    return d - d[0]


def read_ride(path: str | Path):
    """The samples of a recorded ride with time stamps and power.

    Parameters
    ----------
    path : str or Path
        A GPX, TCX or FIT file, optionally gzip-compressed.

    Returns
    -------
    pandas.DataFrame
        Columns ``time_s``, ``distance_m``, ``elevation_m``, ``speed_ms``,
        ``power_w``, ``lat_deg``, ``lon_deg`` (see the module doc), one row per point with a time
        stamp; ``attrs`` as in the module doc.

    Raises
    ------
    InputError
        One line naming the file: not a GPS file, malformed, no time
        stamps, time running backwards, no power.
    """
    import pandas as pd

    from . import gps
    from .geodesy import geodesic_steps
    from .io import read_track

    # every check of the file, the points, and the device's distance and speed in one pass
    track = read_track(path, fields={"distance_m": _DISTANCE_TAGS, "speed_ms": _SPEED_TAGS})
    n, fmt = track.n_points, track.format
    extra = {key: track.extra.get(key, np.full(n, np.nan)) for key in ("distance_m", "speed_ms")}

    t = np.asarray(track.time_s, dtype=float)
    timed = np.isfinite(t)
    if not timed.any():
        raise InputError(f"{path}: no time stamps; a ride to calibrate from needs the time of each point")
    if not np.isfinite(track.power_w).any():
        raise InputError(f"{path}: no power values; a ride to calibrate from needs a power meter's record")
    order = np.flatnonzero(timed)
    back = np.flatnonzero(np.diff(t[order]) < 0)
    if len(back):
        i = order[back[0] + 1]
        raise InputError(f"{path}: point {i + 1}: time stamp {gps._iso(t[i])} is earlier than the point before")

    if np.isfinite(extra["distance_m"]).all():
        distance = extra["distance_m"] - extra["distance_m"][0]
        distance_source = "device"
    else:
        steps, _ = geodesic_steps(track.lat_deg, track.lon_deg)
        distance = np.concatenate([[0.0], np.cumsum(steps)])
        distance_source = "geodesic"
    speed = extra["speed_ms"]
    speed_source = "device" if np.isfinite(speed).any() else "none"

    frame = pd.DataFrame({
        "time_s": t[order] - t[order[0]],
        "distance_m": distance[order] - distance[order[0]],
        "elevation_m": np.asarray(track.ele_m, dtype=float)[order],
        "speed_ms": speed[order],
        "power_w": np.asarray(track.power_w, dtype=float)[order],
        "lat_deg": np.asarray(track.lat_deg, dtype=float)[order],
        "lon_deg": np.asarray(track.lon_deg, dtype=float)[order],
    })
    frame.attrs.update({
        "source": str(path),
        "name": Path(str(path)).name,
        "format": fmt,
        "start_time": datetime.fromtimestamp(float(t[order[0]]), tz=timezone.utc).isoformat().replace("+00:00", "Z"),
        "distance_source": distance_source,
        "speed_source": speed_source,
        "points_without_time": int(n - len(order)),
        "points_without_position": int(track.points_without_position),
    })
    return frame
