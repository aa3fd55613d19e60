"""Synthetic rides with power, forward-simulated from known parameters, and ride files written from them.

The reference of the calibration, replay and profile tests.  A ride is the
ODE of the rider's speed along a road, integrated by scipy's DOP853 at rtol
1e-10 and sampled at 1 Hz like a head unit::

    m_eff dv/dt = [eta P(t) - (m g (c_r + s(x)) + F_air) v] / v,
    F_air = 1/2 rho(z) c_wA sqrt((v + w_h)^2 + w_c^2) (v + w_h),

written out here, not taken from the package: eta 0.976 and the wheels'
1.45 kg (Martin et al. 1998), ISA air density at the elevation.  The road
is a straight line due north, or a circular loop (every heading once per
lap, so a constant wind can be told from drag); positions are placed on
WGS84 with geographiclib.
"""
from __future__ import annotations

import math
from datetime import datetime, timedelta, timezone

import numpy as np
import pandas as pd
from geographiclib.geodesic import Geodesic

from pacing.atmosphere import air_density

EFFICIENCY = 0.976
WHEEL_MASS_KG = 0.14 / 0.311 ** 2
CDA, CRR, MASS = 0.32, 0.005, 80.0
G = 9.81
_WAVES = ((15.0, 3000.0, 0.0), (6.0, 1100.0, 1.0), (2.0, 450.0, 2.0))  # amplitude [m], wavelength [m], phase
_START = datetime(2021, 6, 1, 8, 0, 0, tzinfo=timezone.utc)
_GEOD = Geodesic.WGS84
_CENTRE = (46.0, 14.0)


def profile(x, waves=_WAVES):
    return 400.0 + sum(a * np.sin(2 * np.pi * x / w + p) for a, w, p in waves)


def grade(x, waves=_WAVES):
    return sum(a * 2 * np.pi / w * np.cos(2 * np.pi * x / w + p) for a, w, p in waves)


def power(t):
    return 220.0 + 60.0 * np.sin(2 * np.pi * t / 300.0) + 40.0 * np.sin(2 * np.pi * t / 77.0 + 0.5)


def heading_rad(x, loop_m):
    """Direction of travel [rad clockwise from north]: north on the line, round the loop clockwise."""
    return np.zeros_like(x) if loop_m is None else np.mod(2 * np.pi * x / loop_m + np.pi / 2, 2 * np.pi)


def positions(distance_m, loop_m=None):
    """Latitude and longitude of points at `distance_m` along the road."""
    out = []
    for s in np.asarray(distance_m, dtype=float):
        if loop_m is None:
            g = _GEOD.Direct(*_CENTRE, 0.0, float(s))
        else:  # a circle round the centre, starting north of it, clockwise
            g = _GEOD.Direct(*_CENTRE, math.degrees(2 * math.pi * s / loop_m), loop_m / (2 * math.pi))
        out.append((g["lat2"], g["lon2"]))
    return np.array(out)


def synthetic_ride(cda=CDA, crr=CRR, mass=MASS, duration_s=3600.0, rng=None, sigma_p=0.0, sigma_v=0.0,
                   sigma_z=0.0, drift_m_per_h=0.0, brake=None, power_fn=power, waves=_WAVES, loop_m=None,
                   wind=(0.0, 0.0), power_scale=1.0, with_positions=False):
    """A 1 Hz ride (module doc); `brake` = (t0, t1, force [N]); `wind` = (speed [m/s], from [deg]).

    `power_scale` is the power meter's error: the recorded power is that
    factor times the power that moved the bicycle.
    """
    from scipy.integrate import solve_ivp

    m_eff = mass + WHEEL_MASS_KG
    speed_w, from_rad = wind[0], math.radians(wind[1])

    def rhs(t, y):
        x, v = y
        h = heading_rad(np.array([x]), loop_m)[0]
        head, cross = speed_w * math.cos(from_rad - h), speed_w * math.sin(from_rad - h)
        axial = v + head
        air = 0.5 * air_density(profile(x, waves)) * cda * math.sqrt(axial ** 2 + cross ** 2) * axial
        resist = (mass * G * (crr + grade(x, waves)) + air) * v
        if brake is not None and brake[0] <= t < brake[1]:
            resist = resist + brake[2] * v
        return [v, (EFFICIENCY * power_fn(t) - resist) / (m_eff * v)]

    t = np.arange(0.0, duration_s + 0.5)
    cuts = [0.0] + ([] if brake is None else [brake[0], brake[1]]) + [duration_s]
    x, v, y0 = [], [], [0.0, 8.0]
    for a, b in zip(cuts[:-1], cuts[1:]):  # integrate piecewise across the brake's switching times
        inside = t[(t >= a) & ((t < b) if b < duration_s else (t <= b))]
        sol = solve_ivp(rhs, (a, b), y0, t_eval=inside, method="DOP853", rtol=1e-10, atol=1e-9, dense_output=True)
        assert sol.success
        x.append(sol.y[0])
        v.append(sol.y[1])
        y0 = sol.sol(b)
    x, v = np.concatenate(x), np.concatenate(v)
    rng = np.random.default_rng(rng)
    frame = pd.DataFrame({
        "time_s": t,
        "distance_m": x,
        "elevation_m": profile(x, waves) + drift_m_per_h * t / 3600.0 + sigma_z * rng.standard_normal(len(t)),
        "speed_ms": v + sigma_v * rng.standard_normal(len(t)),
        "power_w": power_scale * power_fn(t) + sigma_p * rng.standard_normal(len(t)),
    })
    if with_positions or loop_m is not None:
        pos = positions(x, loop_m)
        frame["lat_deg"], frame["lon_deg"] = pos[:, 0], pos[:, 1]
    return frame


# -- files ---------------------------------------------------------------------------------
def _stamp(t):
    return (_START + timedelta(seconds=float(t))).isoformat().replace("+00:00", "Z")


def _latlon(ride, loop_m=None):
    if "lat_deg" in ride.columns:
        return np.column_stack([ride.lat_deg, ride.lon_deg])
    return positions(ride.distance_m, loop_m)


def ride_tcx(ride, power=True, times=True):
    """The ride as TCX text (device distance and speed in the file, as a Garmin writes them)."""
    tps = []
    for (lat, lon), r in zip(_latlon(ride), ride.itertuples()):
        watts = f"<Watts>{r.power_w:.3f}</Watts>" if power else ""
        tps.append(
            "<Trackpoint>" + (f"<Time>{_stamp(r.time_s)}</Time>" if times else "")
            + f"<Position><LatitudeDegrees>{lat:.10f}</LatitudeDegrees><LongitudeDegrees>{lon:.10f}</LongitudeDegrees>"
            f"</Position><AltitudeMeters>{r.elevation_m:.4f}</AltitudeMeters>"
            f"<DistanceMeters>{r.distance_m:.4f}</DistanceMeters>"
            f'<Extensions><TPX xmlns="http://www.garmin.com/xmlschemas/ActivityExtension/v2">'
            f"<Speed>{r.speed_ms:.5f}</Speed>{watts}</TPX></Extensions></Trackpoint>")
    return ('<?xml version="1.0" encoding="UTF-8"?>'
            '<TrainingCenterDatabase xmlns="http://www.garmin.com/xmlschemas/TrainingCenterDatabase/v2">'
            '<Activities><Activity Sport="Biking"><Id>test</Id><Lap StartTime="2021-06-01T08:00:00Z"><Track>'
            + "".join(tps) + "</Track></Lap></Activity></Activities></TrainingCenterDatabase>")


def ride_gpx(ride, times=True):
    """The ride as GPX text (speed and power in Garmin's extensions)."""
    pts = []
    for (lat, lon), r in zip(_latlon(ride), ride.itertuples()):
        pts.append(
            f'<trkpt lat="{lat:.10f}" lon="{lon:.10f}"><ele>{r.elevation_m:.4f}</ele>'
            + (f"<time>{_stamp(r.time_s)}</time>" if times else "")
            + f"<extensions><gpxtpx:TrackPointExtension><gpxtpx:speed>{r.speed_ms:.5f}</gpxtpx:speed>"
            f"</gpxtpx:TrackPointExtension><gpxpx:PowerInWatts>{r.power_w:.3f}</gpxpx:PowerInWatts>"
            "</extensions></trkpt>")
    return ('<?xml version="1.0" encoding="UTF-8"?><gpx version="1.1" creator="pacing tests" '
            'xmlns="http://www.topografix.com/GPX/1/1" '
            'xmlns:gpxtpx="http://www.garmin.com/xmlschemas/TrackPointExtension/v2" '
            'xmlns:gpxpx="http://www.garmin.com/xmlschemas/PowerExtension/v1">'
            "<trk><trkseg>" + "".join(pts) + "</trkseg></trk></gpx>")
