"""Rider calibration by virtual elevation (pacing.ride, pacing.calibrate).

The independent reference is a synthetic ride (`tests/ridefiles.py`): the
rider's speed forward-simulated from known c_wA, c_r, mass and wind by an
ODE written out in the tests (DOP853 at rtol 1e-10) over a rolling profile
with grades up to 9 %, on a straight road or a loop, sampled at 1 Hz like a
head unit.  The fit has to give back the values it was made with, and say
so when a ride cannot determine them.
"""
from __future__ import annotations

import gzip
import json
import math

import numpy as np
import pytest

from pacing import InputError
from pacing.calibrate import CalibrationOptions, fit_cda_crr, virtual_elevation
from pacing.cli import main
from pacing.ride import COLUMNS, read_ride

from .conftest import shared_real
from .ridefiles import CDA, CRR, MASS, grade, ride_gpx, ride_tcx, synthetic_ride


@pytest.fixture(scope="module")
def clean_ride():
    return synthetic_ride()


@pytest.fixture(scope="module")
def noisy_ride():
    # a power meter's +-5 W, a speed sensor's 0.05 m/s and a barometer's 0.3 m, all independent
    return synthetic_ride(rng=2009, sigma_p=5.0, sigma_v=0.05, sigma_z=0.3)


@pytest.fixture(scope="module")
def windy_loop():
    # 30 km on a 6 km loop (every heading five times) in a 4 m/s wind from 250 deg, with the noise above
    return synthetic_ride(loop_m=6000.0, wind=(4.0, 250.0), rng=3, sigma_p=5.0, sigma_v=0.05, sigma_z=0.3)


# -- recovery of known values ----------------------------------------------------------
def test_synthetic_profile_is_a_hilly_ride(clean_ride):
    assert np.abs(grade(clean_ride.distance_m)).max() > 0.08
    assert clean_ride.speed_ms.min() > 1.0 and clean_ride.speed_ms.max() > 15.0


def test_noise_free_ride_gives_back_cda_crr_and_mass(clean_ride):
    # Only the discretisation separates the fit from the truth: the 1 Hz
    # trapezoid of a smooth power and the cube of each step's mean speed.
    # Both are O(dt^2) and measure 0.04 % (CdA) and 0.05 % (Crr); 0.5 % is a
    # tenfold margin and still far tighter than any noise.  The priors (Crr
    # 0.0039 +- 0.0014, mass 80 +- 3.1 kg) cannot pull a fit this exact.
    fit = fit_cda_crr(clean_ride, MASS)
    assert fit.cda_m2 == pytest.approx(CDA, rel=5e-3)
    assert fit.crr == pytest.approx(CRR, rel=5e-3)
    assert fit.mass_kg == pytest.approx(MASS, rel=5e-3) and fit.mass_fitted
    assert fit.rms_m < 0.01
    assert fit.n_windows >= 25 and fit.warnings == ()


def test_the_mass_is_found_from_a_wrong_start(clean_ride):
    fit = fit_cda_crr(clean_ride, 70.0, fit_mass=True)  # started 10 kg off, no prior on it
    assert fit.mass_kg == pytest.approx(MASS, rel=5e-3)
    assert fit.cda_m2 == pytest.approx(CDA, rel=5e-3)
    assert fit.crr == pytest.approx(CRR, rel=1e-2)
    assert any("mass and power-meter scale cannot be told apart" in w for w in fit.warnings)


def test_an_exact_mass_is_not_fitted(clean_ride):
    fit = fit_cda_crr(clean_ride, MASS, mass_sd_kg=0.0, power_scale_sd=0.0)
    assert not fit.mass_fitted and fit.mass_kg == MASS and "mass_kg" not in fit.estimates
    assert fit.cda_m2 == pytest.approx(CDA, rel=5e-3)


def test_noisy_ride_within_its_standard_errors(noisy_ride):
    # Independent noise makes the error a random variable whose spread the
    # standard errors estimate (the least-squares covariance with its data
    # weight set by the jackknife over windows); 4 standard errors is a 1e-4
    # chance of a false alarm (the seed is fixed anyway).  The standard errors
    # themselves must be small, or the test would prove nothing.
    fit = fit_cda_crr(noisy_ride, MASS)
    assert fit.cda_se_m2 < 0.02 * CDA and fit.crr_se < 0.05 * CRR
    assert abs(fit.cda_m2 - CDA) < 4 * fit.cda_se_m2
    assert abs(fit.crr - CRR) < 4 * fit.crr_se
    assert abs(fit.mass_kg - MASS) < 4 * fit.mass_se_kg
    # the residual is the barometer's noise, nothing systematic
    assert fit.rms_m == pytest.approx(0.3, rel=0.1)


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
    # (no trend) it moves c_r by about -D / (3600 v): the package doc's
    # estimate, here within a factor 2 (least squares weighs the speeds).
    drift = 5.0
    ride = synthetic_ride(drift_m_per_h=drift)
    fit = fit_cda_crr(ride, MASS, mass_sd_kg=0.0, power_scale_sd=0.0)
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
    exact = {"mass_sd_kg": 0.0, "power_scale_sd": 0.0}
    untrimmed = fit_cda_crr(ride, MASS, trim=1e6, **exact)
    trimmed = fit_cda_crr(ride, MASS, **exact)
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
    assert data["estimates"]["crr"]["prior_mean"] == pytest.approx(0.0039)
    text = fit.to_text()
    assert "CdA" in text and "Crr" in text and "residual" in text and "warning     none" in text


# -- wind, confounding, priors, mass against power scale --------------------------------
def test_a_constant_wind_is_found_on_a_loop(windy_loop):
    # The loop turns through every heading, so a constant wind adds drag on
    # one side and takes it on the other, unlike c_wA; the fit recovers it.
    # Tolerances: 4 standard errors of the fit (0.1 m/s, 2 deg measured).
    fit = fit_cda_crr(windy_loop, MASS, holdout=False)
    assert fit.wind_speed_ms == pytest.approx(4.0, abs=0.4)
    assert fit.wind_from_deg == pytest.approx(250.0, abs=8.0)
    assert fit.cda_m2 == pytest.approx(CDA, rel=0.03) and fit.crr == pytest.approx(CRR, rel=0.1)
    assert fit.rms_m == pytest.approx(0.3, rel=0.1) and fit.warnings == ()
    # the same ride without the wind: CdA and Crr take the wind in, the
    # residual is ten times the barometer's noise, and the fit says that it
    # cannot tell CdA from Crr
    calm = fit_cda_crr(windy_loop, MASS, wind="none", holdout=False)
    assert calm.rms_m > 5 * fit.rms_m
    assert abs(calm.cda_m2 / CDA - 1) > 0.05
    assert any(w.startswith("CdA and Crr are confounded") for w in calm.warnings)


def test_the_held_out_halves_are_predicted(windy_loop):
    # Fit on each half, replay the other (pacing.replay, realistic physics
    # with the fitted wind): on a ride made by the same physics the error is
    # the replay's discretisation and smoothing (0.3 % at 100 m segments,
    # tests/test_replay.py), far under the textbook rider's, which knows no wind.
    fit = fit_cda_crr(windy_loop, MASS)
    assert len(fit.holdout) == 2
    for h in fit.holdout:
        assert abs(h.error_pct) < 1.0 and abs(h.textbook_error_pct) > 3.0
        assert h.cda_m2 == pytest.approx(CDA, rel=0.05)
    assert abs(fit.replay_error_pct) < 1.0
    assert "held out    fit km 0.0-14.9" in fit.to_text()


def test_constant_speed_on_the_flat_is_confounded():
    # 40 minutes at 200 W on a flat road: every step holds the same speed, so
    # the ride fixes the drag at that speed and nothing else.  The warning
    # must say so and give that drag, which is exact: the true force at the
    # ride's speed from the reference's own balance.
    ride = synthetic_ride(waves=((0.0, 1000.0, 0.0),), power_fn=lambda t: 200.0 + 0 * t, duration_s=2400.0,
                          rng=4, sigma_p=5.0, sigma_v=0.05, sigma_z=0.3)
    fit = fit_cda_crr(ride, MASS)
    text = [w for w in fit.warnings if w.startswith("CdA and Crr are confounded")]
    assert text and "their values rest on the Crr prior" in text[0]
    v = fit.drag_speed_kmh / 3.6
    true = 0.5 * fit.rho_kg_m3 * CDA * v ** 2 + CRR * MASS * 9.81
    assert fit.drag_force_n == pytest.approx(true, rel=0.01)
    assert any(w.startswith("mass / power scale rests on the priors") for w in fit.warnings)


def test_a_power_meter_reading_high_is_named():
    # The meter reads 25 % high: the ride needs mass / (eta k) 25 % above the
    # mass, which the warning must say (with the given 80 kg it cannot be a
    # 3 % meter), while c_r, free of the scale, stays right.
    ride = synthetic_ride(power_scale=1.25, rng=5, sigma_p=5.0, sigma_v=0.05, sigma_z=0.3)
    fit = fit_cda_crr(ride, MASS)
    text = [w for w in fit.warnings if w.startswith("mass against power scale")]
    assert text and "the power meter reads 24 % high" in text[0]
    assert fit.mass_kg == pytest.approx(1.25 * MASS, rel=0.01)
    assert fit.crr == pytest.approx(CRR, rel=0.1)


def test_a_crr_off_the_road_range_says_why():
    ride = synthetic_ride(crr=0.015, rng=6, sigma_p=5.0, sigma_v=0.05, sigma_z=0.3)
    with_prior = fit_cda_crr(ride, MASS, holdout=False)
    assert any(w.startswith("the ride alone gives Crr = 0.01") for w in with_prior.warnings)
    alone = fit_cda_crr(ride, MASS, crr_prior=False, holdout=False)
    assert alone.crr == pytest.approx(0.015, rel=0.05)
    out = [w for w in alone.warnings if w.startswith("Crr = 0.01")]
    assert out and "is outside 0.002-0.01, the range of road tyres on asphalt, because:" in out[0]


def test_the_crr_prior_follows_tyre_and_surface():
    o = CalibrationOptions(tyre="training", surface="rough")
    assert o.crr_prior_mean_sd() == pytest.approx((0.0045 * 1.8, 0.35 * 0.0045 * 1.8))
    assert CalibrationOptions(crr_prior=False).crr_prior_mean_sd() is None
    # mass and power scale add in quadrature: 80 kg +- 2 kg and 3 %
    assert CalibrationOptions().mass_prior_sd(80.0) == pytest.approx(math.hypot(2.0, 2.4))


# -- ride files ------------------------------------------------------------------------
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
    a = fit_cda_crr(got, MASS, wind="none", holdout=False)  # a road due north: no headings to fit a wind on
    b = fit_cda_crr(short_ride, MASS)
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
@pytest.mark.parametrize("mass, fields, message", [
    (-80.0, {}, r"mass_kg must be in \(0, 1000\] kg, got -80"),
    (float("nan"), {}, "mass_kg must be a finite number"),
    (1e308, {}, r"mass_kg must be in \(0, 1000\] kg"),  # issue 16: was accepted
    (MASS, {"efficiency": 1.2}, r"calibration option efficiency must be in \[0.5, 1\], got 1.2"),
    (MASS, {"speed_source": "gps"}, "speed_source must be one of auto, device, distance, got 'gps'"),
    (MASS, {"window_m": 0.0}, r"window_m must be in \[50, 100000\] m"),
    (MASS, {"window_m": 1e-6}, r"window_m must be in \[50, 100000\] m"),  # issue 16: ran past 120 s at 3.4 GB
    (MASS, {"max_power_w": 1e9}, r"max_power_w must be in \[1, 5000\] W"),
    (MASS, {"trim": 0.5}, r"trim must be in \(1, 1e\+06\]"),
    (MASS, {"cda_min_m2": 0.5, "cda_max_m2": 0.1}, "cda_min_m2 = 0.5 must be below cda_max_m2 = 0.1"),
    (MASS, {"temperature_c": -300.0}, "temperature_c must be in"),
    (MASS, {"rho_kg_m3": 0.0}, "rho_kg_m3 must be in"),
    (MASS, {"min_speed": 2.0}, "unknown calibration option 'min_speed'"),
])
def test_bad_parameters(short_ride, mass, fields, message):
    with pytest.raises(InputError, match=message):
        fit_cda_crr(short_ride, mass, **fields)


def test_options_have_one_home_and_the_cli_derives_its_flags():
    # every field of CalibrationOptions that has a flag is a flag of `pacing calibrate`, with its default
    from pacing.cli import get_parser
    from pacing.cli.args import flag_of

    sub = next(a for a in get_parser()._actions if a.dest == "command").choices["calibrate"]
    flags = {s for a in sub._actions for s in a.option_strings}
    for name, spec in CalibrationOptions.specs().items():
        flag = flag_of(name, spec)
        assert not flag or flag in flags, name
    assert CalibrationOptions().min_power_w == 20.0 and "--min-power" in flags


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
    assert main(["calibrate", str(path), "--mass", str(MASS), "--wind", "none", "--no-holdout"]) == 0
    out = capsys.readouterr().out
    assert "CdA         0.32" in out and "Crr         0.00" in out and "residual" in out
    assert main(["calibrate", str(path), "--mass", str(MASS), "--json", "--fit-mass", "--wind", "none",
                 "--no-holdout", "--min-power", "30"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["ride_file"] == "ride.tcx" and data["mass_fitted"] is True
    assert data["cda_m2"] == pytest.approx(CDA, rel=0.01)
    assert data["estimates"]["mass_kg"]["prior_sd"] is None


def test_cli_calibrate_writes_the_rider(tmp_path, clean_ride, capsys):
    import tomllib

    path = tmp_path / "ride.tcx"
    path.write_text(ride_tcx(clean_ride.iloc[:2400]))
    out = tmp_path / "cal"
    assert main(["calibrate", str(path), "--mass", str(MASS), "--wind", "none", "--no-holdout", "--out", str(out),
                 "--name", "me"]) == 0
    assert "wrote rider.toml, calibration.json" in capsys.readouterr().out
    text = (out / "rider.toml").read_text()
    rider = tomllib.loads(text)  # read back by an independent decoder
    assert rider["name"] == "me" and rider["cda_m2"] == pytest.approx(CDA, rel=0.01)
    assert rider["crr"] == pytest.approx(CRR, rel=0.02) and rider["cp_w"] == 250.0
    assert "--wind none --no-holdout" in text
    data = json.loads((out / "calibration.json").read_text())
    assert data["cda_m2"] == pytest.approx(rider["cda_m2"], abs=1e-4)
    assert main(["replay", str(path), "--rider", str(out / "rider.toml"), "--json"]) == 0
    assert abs(json.loads(capsys.readouterr().out)["error_pct"]) < 1.0


def test_cli_calibrate_bad_file(tmp_path, short_ride, capsys):
    path = tmp_path / "nopower.tcx"
    path.write_text(ride_tcx(short_ride.iloc[:50], power=False))
    assert main(["calibrate", str(path), "--mass", "80"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nopower.tcx: no power values" in err[0]


def test_cli_calibrate_bad_option(tmp_path, short_ride, capsys):
    path = tmp_path / "ride.tcx"
    path.write_text(ride_tcx(short_ride))
    assert main(["calibrate", str(path), "--mass", "80", "--mass-sd", "-1"]) == 2
    assert "--mass-sd must be in [0, 50] kg" in capsys.readouterr().err


# -- the real rides with power -----------------------------------------------------------
# No file records the rider's mass: 83 kg is the project's amateur rider, a
# guess, so it is given as 83 +- 10 kg (docs/validation.md, "Real rides").
REAL = ["austin-flat-45km-power.tcx", "bogus-basin-climb-power-hr.tcx", "stuttgart-21km-power-hr.gpx",
        "slovenia-hilly-27km-power-hr.tcx.gz"]


@pytest.fixture(scope="module")
def real_fits():
    # the held-out check only where a test reads it (it replays the ride three times)
    return {name: fit_cda_crr(read_ride(shared_real(name)), 83.0, mass_sd_kg=10.0, holdout=not name.startswith("slov"))
            for name in REAL}


@pytest.mark.slow
@pytest.mark.parametrize("name", REAL)
def test_real_rides_warn_on_every_confounded_fit(real_fits, name):
    # Every pair the ride alone cannot separate (correlated beyond 0.9 and
    # one of the two looser than a plan needs) has its warning, and Crr is
    # in the road range or a warning says why it is not.
    from pacing.calibrate.checks import PRECISION

    fit = real_fits[name]
    text = " ".join(fit.warnings)
    for pair, r in fit.correlations.items():
        a, b = pair.split("/")
        loose = any(fit.estimates[k].data_se > PRECISION.get(k, 0.0) for k in (a, b))
        if abs(r) >= 0.9 and loose and "wind" not in b:
            first = {"cda_m2": "CdA", "crr": "Crr"}[a]
            assert f"{first} and" in text and "confounded" in text, (pair, r)
    assert 0.002 <= fit.crr <= 0.010 or "is outside 0.002-0.01" in text
    assert 0.1 <= fit.cda_m2 <= 0.7 and 60.0 <= fit.mass_kg <= 130.0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["bogus-basin-climb-power-hr.tcx", "austin-flat-45km-power.tcx",
                                  "stuttgart-21km-power-hr.gpx"])
def test_real_rides_held_out(real_fits, name):
    # Fitted on the first half (with the wind and the first half's cornering
    # grip), the second half replayed, braking to the recorded speed before
    # each stop: within 5 % on Bogus Basin, Austin and Stuttgart, the
    # issue's target.  Without the grip and the stops Stuttgart was -5.3 %
    # (docs/validation.md).
    limit = 5.0
    first, second = real_fits[name].holdout
    assert first.fit_km[0] == 0.0 and not first.message
    assert abs(first.error_pct) < limit
    # both halves together, the fit predicts better than the textbook rider
    assert abs(first.error_pct) + abs(second.error_pct) < abs(first.textbook_error_pct) + abs(second.textbook_error_pct)


def test_real_ride_without_wind_is_flagged():
    # austin without the wind and without priors (the old fit): 15 km at
    # 45-60 km/h on 150-200 W on the flat (the tailwind the wind fit finds)
    # is less drag than any c_wA gives; c_wA runs into its lower bound and
    # the fit says so.
    fit = fit_cda_crr(read_ride(shared_real("austin-flat-45km-power.tcx")), 83.0, wind="none", holdout=False,
                      mass_sd_kg=0.0, power_scale_sd=0.0, crr_prior=False)
    assert fit.cda_m2 == pytest.approx(0.05)
    assert any("CdA = 0.05 is at its bound" in w for w in fit.warnings)
