"""Rider calibration by virtual elevation (pacing.ride, pacing.calibrate).

The independent reference is a synthetic ride: speeds forward-simulated
from known c_wA, c_r and mass with the package's own power balance
(`pacing.physics.power_from_speed` for the resistances, kinetic energy
with the wheels' inertia, DOP853 at rtol 1e-10) over a rolling profile
with grades up to 9 %, sampled at 1 Hz like a head unit.  The fit has to
give back the values it was made with.
"""
from __future__ import annotations

import gzip
import json
import math
from datetime import datetime, timedelta, timezone

import numpy as np
import pandas as pd
import pytest
from geographiclib.geodesic import Geodesic

from pacing import InputError
from pacing.calibrate import EFFICIENCY, WHEEL_INERTIA_KG_M2, WHEEL_RADIUS_M, fit_cda_crr, virtual_elevation
from pacing.cli import main
from pacing.model import air_density
from pacing.physics import power_from_speed
from pacing.ride import COLUMNS, read_ride

from .conftest import shared_real

CDA, CRR, MASS = 0.32, 0.005, 80.0
_WAVES = ((15.0, 3000.0, 0.0), (6.0, 1100.0, 1.0), (2.0, 450.0, 2.0))  # amplitude [m], wavelength [m], phase


def profile(x):
    return 400.0 + sum(a * np.sin(2 * np.pi * x / w + p) for a, w, p in _WAVES)


def grade(x):
    return sum(a * 2 * np.pi / w * np.cos(2 * np.pi * x / w + p) for a, w, p in _WAVES)


def power(t):
    return 220.0 + 60.0 * np.sin(2 * np.pi * t / 300.0) + 40.0 * np.sin(2 * np.pi * t / 77.0 + 0.5)


def synthetic_ride(cda=CDA, crr=CRR, mass=MASS, duration_s=3600.0, rng=None, sigma_p=0.0, sigma_v=0.0,
                   sigma_z=0.0, drift_m_per_h=0.0, brake=None):
    """A 1 Hz ride simulated from known parameters (module doc); `brake` = (t0, t1, force [N])."""
    from scipy.integrate import solve_ivp

    m_eff = mass + WHEEL_INERTIA_KG_M2 / WHEEL_RADIUS_M ** 2

    def rhs(t, y):
        x, v = y
        resist = power_from_speed(v, grade(x), mass_kg=mass, crr=crr, cda_m2=cda, rho_kg_m3=air_density(profile(x)))
        if brake is not None and brake[0] <= t < brake[1]:
            resist = resist + brake[2] * v
        return [v, (EFFICIENCY * power(t) - resist) / (m_eff * v)]

    t = np.arange(0.0, duration_s + 0.5)
    cuts = [0.0] + ([] if brake is None else [brake[0], brake[1]]) + [duration_s]
    x, v, y0 = [], [], [0.0, 8.0]
    for a, b in zip(cuts[:-1], cuts[1:]):  # integrate piecewise across the brake's switching times
        inside = t[(t >= a) & ((t < b) if b < duration_s else (t <= b))]
        sol = solve_ivp(rhs, (a, b), y0, t_eval=inside, method="DOP853", rtol=1e-10, atol=1e-9,
                        dense_output=True)
        assert sol.success
        x.append(sol.y[0])
        v.append(sol.y[1])
        y0 = sol.sol(b)
    x, v = np.concatenate(x), np.concatenate(v)
    rng = np.random.default_rng(rng)
    return pd.DataFrame({
        "time_s": t,
        "distance_m": x,
        "elevation_m": profile(x) + drift_m_per_h * t / 3600.0 + sigma_z * rng.standard_normal(len(t)),
        "speed_ms": v + sigma_v * rng.standard_normal(len(t)),
        "power_w": power(t) + sigma_p * rng.standard_normal(len(t)),
    })


@pytest.fixture(scope="module")
def clean_ride():
    return synthetic_ride()


@pytest.fixture(scope="module")
def noisy_ride():
    # a power meter's +-5 W, a speed sensor's 0.05 m/s and a barometer's 0.3 m, all independent
    return synthetic_ride(rng=2009, sigma_p=5.0, sigma_v=0.05, sigma_z=0.3)


# -- recovery of known values ----------------------------------------------------------
def test_synthetic_profile_is_a_hilly_ride(clean_ride):
    assert np.abs(grade(clean_ride.distance_m)).max() > 0.08
    assert clean_ride.speed_ms.min() > 1.0 and clean_ride.speed_ms.max() > 15.0


def test_noise_free_ride_gives_back_cda_and_crr(clean_ride):
    # Only the discretisation separates the fit from the truth: the 1 Hz
    # trapezoid of a smooth power and the cube of each step's mean speed.
    # Both are O(dt^2) and measure 0.04 % (CdA) and 0.05 % (Crr); 0.5 % is a
    # tenfold margin and still far tighter than any noise.
    fit = fit_cda_crr(clean_ride, MASS)
    assert fit.cda_m2 == pytest.approx(CDA, rel=5e-3)
    assert fit.crr == pytest.approx(CRR, rel=5e-3)
    assert fit.rms_m < 0.01
    assert fit.n_windows >= 25 and not fit.mass_fitted


def test_noise_free_ride_gives_back_the_mass(clean_ride):
    fit = fit_cda_crr(clean_ride, 70.0, fit_mass=True)  # started 10 kg off
    assert fit.mass_kg == pytest.approx(MASS, rel=5e-3)
    assert fit.cda_m2 == pytest.approx(CDA, rel=5e-3)
    assert fit.crr == pytest.approx(CRR, rel=1e-2)


def test_noisy_ride_within_its_standard_errors(noisy_ride):
    # Independent noise makes the error a random variable whose spread the
    # jackknife over windows estimates; 4 standard errors is a 1e-4 chance
    # of a false alarm (the seed is fixed anyway).  The standard errors
    # themselves must be small, or the test would prove nothing: under
    # 1 % (CdA) and 3 % (Crr).  The relative bounds are the same check in
    # the units a user cares about.
    fit = fit_cda_crr(noisy_ride, MASS)
    assert fit.cda_se_m2 < 0.01 * CDA and fit.crr_se < 0.03 * CRR
    assert abs(fit.cda_m2 - CDA) < 4 * fit.cda_se_m2
    assert abs(fit.crr - CRR) < 4 * fit.crr_se
    assert fit.cda_m2 == pytest.approx(CDA, rel=0.02)
    assert fit.crr == pytest.approx(CRR, rel=0.08)
    # the residual is the barometer's noise, nothing systematic
    assert fit.rms_m == pytest.approx(0.3, rel=0.1)


def test_noisy_ride_with_the_mass_fitted(noisy_ride):
    fit = fit_cda_crr(noisy_ride, MASS, fit_mass=True)
    assert abs(fit.mass_kg - MASS) < 4 * fit.mass_se_kg and fit.mass_se_kg < 1.0
    assert abs(fit.cda_m2 - CDA) < 4 * fit.cda_se_m2
    assert abs(fit.crr - CRR) < 4 * fit.crr_se


def test_speed_from_the_distance_alone(noisy_ride):
    # without a speed channel the speed is the central difference of the
    # distance over 4 s; on a smooth ride that smooths v^3 by about 0.3 %
    ride = noisy_ride.assign(speed_ms=np.nan)
    fit = fit_cda_crr(ride, MASS)
    assert any("speed from the distance" in n for n in fit.notes)
    assert fit.cda_m2 == pytest.approx(CDA, rel=0.02)
    assert fit.crr == pytest.approx(CRR, rel=0.08)


def test_altimeter_drift_lowers_crr_by_drift_over_speed():
    # A drift of D m/h rises like -c_r times distance, so with offsets only
    # (no trend) it moves c_r by about -D / (3600 v): the module doc's
    # estimate, here within a factor 2 (least squares weighs the speeds).
    drift = 5.0
    ride = synthetic_ride(drift_m_per_h=drift)
    fit = fit_cda_crr(ride, MASS)
    expected = -drift / 3600.0 * np.mean(1.0 / ride.speed_ms)
    assert 0.5 * expected > fit.crr - CRR > 2.0 * expected


def test_a_brake_is_trimmed_away():
    # 20 s of a 30 N brake on the fastest descent: energy the model cannot
    # see (the power stays on, so the coasting filter does not catch it).
    # Untrimmed, least squares bends both values to it (CdA +4 %, Crr -13 %
    # noise-free); trimmed, the brake's window goes and the fit is back
    # within the noise (the bounds of the noisy test).
    top = float(synthetic_ride(duration_s=1800.0).pipe(lambda r: r.time_s[r.speed_ms.idxmax()]))
    ride = synthetic_ride(brake=(top - 20.0, top, 30.0), rng=7, sigma_p=5.0, sigma_v=0.05, sigma_z=0.3)
    untrimmed = fit_cda_crr(ride, MASS, trim=math.inf)
    trimmed = fit_cda_crr(ride, MASS)
    assert any("windows dropped" in n for n in trimmed.notes)
    assert abs(untrimmed.cda_m2 / CDA - 1) > 0.02 and abs(untrimmed.crr / CRR - 1) > 0.08
    assert trimmed.cda_m2 == pytest.approx(CDA, rel=0.02)
    assert trimmed.crr == pytest.approx(CRR, rel=0.08)
    assert trimmed.rms_m < 0.5 * untrimmed.rms_m


def test_virtual_elevation_lies_on_the_profile(clean_ride):
    ve = virtual_elevation(clean_ride, MASS, CDA, CRR)
    used = np.isfinite(ve)
    assert used.mean() > 0.9
    # one profile per run of usable steps (up to 30 km), so the 0.05 %
    # discretisation error of the energy adds up to a few centimetres
    assert np.abs(ve[used] - clean_ride.elevation_m.to_numpy()[used]).max() < 0.2
    # and falls away with too much drag
    worse = virtual_elevation(clean_ride, MASS, 1.5 * CDA, CRR)
    assert np.nanmean(worse - clean_ride.elevation_m.to_numpy()) < -1.0


def test_calibration_summary_is_json(clean_ride):
    fit = fit_cda_crr(clean_ride, MASS)
    data = json.loads(json.dumps(fit.summary(), allow_nan=False))
    assert data["cda_m2"] == fit.cda_m2 and isinstance(data["notes"], list)
    text = fit.to_text("synthetic")
    assert "CdA" in text and "Crr" in text and "residual" in text


# -- ride files ------------------------------------------------------------------------
_START = datetime(2021, 6, 1, 8, 0, 0, tzinfo=timezone.utc)
_GEOD = Geodesic.WGS84


def _positions(distance_m):
    """Points due north of 46 N 14 E at the given geodesic distances."""
    return [(g["lat2"], g["lon2"]) for g in (_GEOD.Direct(46.0, 14.0, 0.0, float(s)) for s in distance_m)]


def _stamp(t):
    return (_START + timedelta(seconds=float(t))).isoformat().replace("+00:00", "Z")


def ride_tcx(ride, power=True, times=True):
    tps = []
    for (lat, lon), r in zip(_positions(ride.distance_m), ride.itertuples()):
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
    pts = []
    for (lat, lon), r in zip(_positions(ride.distance_m), ride.itertuples()):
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


@pytest.fixture(scope="module")
def short_ride(clean_ride):
    return clean_ride.iloc[:1200].reset_index(drop=True)


@pytest.mark.parametrize("kind", ["tcx", "tcx.gz", "gpx"])
def test_read_ride_gives_back_the_samples(tmp_path, short_ride, kind):
    text = ride_gpx(short_ride) if kind == "gpx" else ride_tcx(short_ride)
    path = tmp_path / f"ride.{kind}"
    path.write_bytes(gzip.compress(text.encode()) if kind.endswith(".gz") else text.encode())
    got = read_ride(path)
    assert tuple(got.columns) == COLUMNS and len(got) == len(short_ride)
    np.testing.assert_allclose(got.time_s, short_ride.time_s, atol=1e-6)
    np.testing.assert_allclose(got.power_w, short_ride.power_w, atol=1e-3)
    np.testing.assert_allclose(got.speed_ms, short_ride.speed_ms, atol=1e-5)
    np.testing.assert_allclose(got.elevation_m, short_ride.elevation_m, atol=1e-4)
    # TCX: the device's distance; GPX: the geodesic of the positions, which
    # were placed at those distances with geographiclib (1e-10 degrees: 11 um)
    np.testing.assert_allclose(got.distance_m, short_ride.distance_m, atol=1e-3)
    assert got.attrs["distance_source"] == ("geodesic" if kind == "gpx" else "device")
    assert got.attrs["speed_source"] == "device" and got.attrs["start_time"] == "2021-06-01T08:00:00Z"
    a, b = fit_cda_crr(got, MASS), fit_cda_crr(short_ride, MASS)
    assert a.cda_m2 == pytest.approx(b.cda_m2, rel=1e-4) and a.crr == pytest.approx(b.crr, rel=1e-3)


def test_read_ride_without_times(tmp_path, short_ride):
    path = tmp_path / "course.gpx"
    path.write_text(ride_gpx(short_ride.iloc[:50], times=False))
    with pytest.raises(InputError, match=r"course\.gpx: no time stamps"):
        read_ride(path)


def test_read_ride_without_power(tmp_path, short_ride):
    path = tmp_path / "nopower.tcx"
    path.write_text(ride_tcx(short_ride.iloc[:50], power=False))
    with pytest.raises(InputError, match=r"nopower\.tcx: no power values"):
        read_ride(path)


def test_read_ride_time_backwards(tmp_path, short_ride):
    ride = short_ride.iloc[:50].copy()
    ride.loc[20, "time_s"] = 5.0
    path = tmp_path / "back.tcx"
    path.write_text(ride_tcx(ride))
    with pytest.raises(InputError, match=r"back\.tcx: point 21: time stamp .* earlier than the point before"):
        read_ride(path)


def test_read_ride_not_a_gps_file(tmp_path):
    path = tmp_path / "ride.csv"
    path.write_text("distance_m,elevation_m\n0,0\n100,1\n")
    with pytest.raises(InputError, match=r"ride\.csv: not a GPX, TCX or FIT file"):
        read_ride(path)


# -- bad input to the fit --------------------------------------------------------------
@pytest.mark.parametrize("kwargs, message", [
    ({"mass_kg": -80.0}, r"mass_kg must be in \[10, 300\] kg, got -80.0"),
    ({"mass_kg": float("nan")}, "mass_kg must be a finite number"),
    ({"mass_kg": 1e308}, r"mass_kg must be in \[10, 300\] kg"),  # issue 16: was accepted
    ({"efficiency": 1.2}, r"efficiency must be in \[0.5, 1\]"),
    ({"speed_source": "gps"}, "unknown speed source 'gps'"),
    ({"window_m": 0.0}, r"window_m must be in \[200, 100000\] m"),
    ({"window_m": 1e-6}, r"window_m must be in \[200, 100000\] m"),  # issue 16: ran past 120 s at 3.4 GB
    ({"max_power_w": 1e9}, r"max_power_w must be in \[100, 5000\] W"),
    ({"trim": 0.5}, "trim must be a number above 1"),
    ({"cda_bounds": (0.5, 0.1)}, "cda_bounds must be finite"),
    ({"temperature_c": -300.0}, "temperature_c must be"),
    ({"rho_kg_m3": 0.0}, r"rho_kg_m3 must be in \[0.3, 2\]"),
])
def test_bad_parameters(short_ride, kwargs, message):
    kwargs = {"mass_kg": MASS, **kwargs}
    with pytest.raises(InputError, match=message):
        fit_cda_crr(short_ride, **kwargs)


def test_missing_column(short_ride):
    with pytest.raises(InputError, match="ride has no column 'power_w'"):
        fit_cda_crr(short_ride.drop(columns="power_w"), MASS)


def test_no_power_values(short_ride):
    with pytest.raises(InputError, match="no power values"):
        fit_cda_crr(short_ride.assign(power_w=np.nan), MASS)


def test_coasting_only(short_ride):
    with pytest.raises(InputError, match=r"only 0 usable steps of 1199"):
        fit_cda_crr(short_ride.assign(power_w=0.0), MASS)


def test_too_short_for_two_windows(short_ride):
    with pytest.raises(InputError, match=r"only 1 window\(s\) of 8000 m"):
        fit_cda_crr(short_ride, MASS, window_m=8000.0)


def test_filters_are_counted(short_ride):
    ride = short_ride.copy()
    ride.loc[100, "power_w"] = 5000.0          # a spike
    ride.loc[300:340, "speed_ms"] = 0.5        # a stop
    ride.loc[600, "elevation_m"] += 20.0       # an altimeter spike
    fit = fit_cda_crr(ride, MASS, speed_source="device")
    text = " ".join(fit.notes)
    assert "2 power spike" in text and "slower than 2.5 m/s" in text and "2 elevation spike" in text


# -- command line ----------------------------------------------------------------------
def test_cli_calibrate(tmp_path, short_ride, capsys):
    path = tmp_path / "ride.tcx"
    path.write_text(ride_tcx(short_ride))
    assert main(["calibrate", str(path), "--mass", str(MASS)]) == 0
    out = capsys.readouterr().out
    assert "CdA         0.32" in out and "Crr         0.00" in out and "residual" in out
    assert main(["calibrate", str(path), "--mass", str(MASS), "--json", "--fit-mass"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["ride"] == "ride.tcx" and data["mass_fitted"] is True
    assert data["cda_m2"] == pytest.approx(CDA, rel=0.01)


def test_cli_calibrate_bad_file(tmp_path, short_ride, capsys):
    path = tmp_path / "nopower.tcx"
    path.write_text(ride_tcx(short_ride.iloc[:50], power=False))
    assert main(["calibrate", str(path), "--mass", "80"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nopower.tcx: no power values" in err[0]


# -- the real rides with power -----------------------------------------------------------
# CdA 0.2-0.5 m^2 and Crr 0.002-0.012 are what road riders measure (upright
# to drops; tubulars on smooth asphalt to training tyres on chip seal).  On
# these hilly rides the assumed 83 kg decides Crr (module doc), so the
# plausibility check fits the mass as well; docs/model.md has both.
@pytest.mark.parametrize("name", ["slovenia-hilly-27km-power-hr.tcx.gz", "stuttgart-21km-power-hr.gpx",
                                  "bogus-basin-climb-power-hr.tcx"])
def test_real_rides_plausible(name):
    fit = fit_cda_crr(read_ride(shared_real(name)), 83.0, fit_mass=True)
    assert 0.2 <= fit.cda_m2 <= 0.5
    assert 0.002 <= fit.crr <= 0.012
    assert 60.0 <= fit.mass_kg <= 130.0
    assert fit.rms_m < 1.5 and fit.n_windows >= 10
    assert not any("at its bound" in n for n in fit.notes)


def test_real_ride_with_drafting_is_flagged():
    # austin: 15 km at 45-60 km/h on 150-200 W on the flat (a group, or a
    # tailwind): less drag than any c_wA can give, so c_wA runs into its
    # lower bound, and the fit says so instead of passing it off as a value.
    fit = fit_cda_crr(read_ride(shared_real("austin-flat-45km-power.tcx")), 83.0)
    assert fit.cda_m2 == pytest.approx(0.05)
    assert any("cda_m2 = 0.05 is at its bound" in n for n in fit.notes)
