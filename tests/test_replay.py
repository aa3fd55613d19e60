"""Replay a recorded ride from its own power (pacing.pieces, pacing.replay, ``pacing replay``).

The reference is the synthetic ride of `tests/ridefiles.py`: the rider's
speed integrated by an ODE written out in the tests (DOP853, rtol 1e-10)
with the physics of ``--model realistic`` (efficiency 0.976, the wheels'
1.45 kg, ISA air density) and a known wind on a loop.  Replayed with the
rider and wind it was made with, the prediction may differ from the record
only by the replay's own approximations: power and speed averaged over
segments of 100 m, the Savitzky-Golay smoothing of the elevation, and the
inertia step's mean-speed balance.
"""
from __future__ import annotations

import csv
import json

import numpy as np
import pandas as pd
import pytest

from pacing import InputError
from pacing.cleaning import CourseOptions
from pacing.cli import main
from pacing.model import Model
from pacing.pieces import cut_ride
from pacing.replay import replay
from pacing.ride import read_ride
from pacing.rider import Rider

from .conftest import TRACKS, shared_real
from .fitfile import write_fit
from .ridefiles import CDA, CRR, MASS, ride_tcx, synthetic_ride

RIDER = Rider(mass_kg=MASS, cda_m2=CDA, crr=CRR, name="reference")


@pytest.fixture(scope="module")
def loop_ride():
    return synthetic_ride(loop_m=6000.0, wind=(4.0, 250.0), duration_s=2400.0)


def _with_stop(ride, at_m, seconds, drift_m=0.0, moved_m=0.0):
    """`ride` with the rider standing `seconds` at `at_m` (power 0, the barometer drifting `drift_m`)."""
    i = int(np.searchsorted(ride.distance_m, at_m))
    before, after = ride.iloc[:i + 1], ride.iloc[i + 1:].copy()
    hold = pd.DataFrame([ride.iloc[i]] * seconds).reset_index(drop=True)
    hold["time_s"] = ride.time_s.iloc[i] + np.arange(1, seconds + 1)
    hold["power_w"], hold["speed_ms"] = 0.0, 0.0
    hold["elevation_m"] = ride.elevation_m.iloc[i] + drift_m * np.arange(1, seconds + 1) / seconds
    if moved_m:
        hold["lat_deg"] += moved_m / 111_195.0 * np.arange(1, seconds + 1) / seconds
    after["time_s"] += seconds
    after["elevation_m"] += drift_m
    return pd.concat([before, hold, after], ignore_index=True)


def test_the_reference_ride_is_predicted(loop_ride):
    # Measured: -0.30 % at 100 m segments, +0.06 % at 20 m without smoothing
    # (the elevation smoothing and the mean power of a segment are the rest);
    # 0.5 % and 0.2 % give the margin.
    model = Model.realistic(wind_speed_ms=4.0, wind_from_deg=250.0)
    result = replay(loop_ride, RIDER, model)
    assert abs(result.error_pct) < 0.5 and result.km_mae_pct < 0.6
    assert result.segments.compared.all() and len(result.pieces.pieces) == 1
    fine = replay(loop_ride, RIDER, model, course_options=CourseOptions(segment_length_m=20.0, smooth_m=0.0))
    assert abs(fine.error_pct) < 0.2
    # the whole ride is compared, and its time is the ODE's
    assert result.recorded_time_s == pytest.approx(loop_ride.time_s.iloc[-1], abs=1.0)


def test_the_wrong_rider_is_seen(loop_ride):
    # without the wind the same rider is predicted 3-7 % off on every km (a
    # headwind half and a tailwind half of each lap), not just in total
    calm = replay(loop_ride, RIDER, Model.realistic())
    assert calm.km_mae_pct > 2.0 and calm.km_mae_pct > 5 * abs(calm.error_pct) / 2


def test_a_stop_with_a_barometric_step_is_cut_and_taken_out(loop_ride):
    # 5 min standing at km 10 while the barometer drifts 6 m: the stop is
    # cut out, its step taken out of the elevation after it, and the rest is
    # predicted as well as without the stop
    ride = _with_stop(loop_ride, 10_000.0, 300, drift_m=6.0)
    result = replay(ride, RIDER, Model.realistic(wind_speed_ms=4.0, wind_from_deg=250.0))
    stops = [c for c in result.pieces.cuts if c.kind == "stop"]
    assert len(stops) == 1 and stops[0].duration_s == pytest.approx(300.0, abs=1.0)
    assert stops[0].step_removed and stops[0].elevation_step_m == pytest.approx(6.0, abs=0.05)
    assert len(result.pieces.pieces) == 2 and abs(result.error_pct) < 0.5
    # the moving time compared is the ride's without the stop
    assert result.recorded_time_s == pytest.approx(loop_ride.time_s.iloc[-1], abs=3.0)
    kept = cut_ride(ride, {"barometer_steps": False})
    assert not [c for c in kept.cuts if c.step_removed]


def test_a_lost_signal_is_cut_and_its_climb_kept(loop_ride):
    # 90 s without samples while riding on (a tunnel): power unknown, so cut
    # out as a gap; the elevation change across it is the road's, kept
    ride = loop_ride.drop(index=range(1000, 1090)).reset_index(drop=True)
    result = replay(ride, RIDER, Model.realistic(wind_speed_ms=4.0, wind_from_deg=250.0))
    gaps = [c for c in result.pieces.cuts if c.kind == "gap"]
    assert len(gaps) == 1 and not gaps[0].step_removed and gaps[0].end_m - gaps[0].start_m > 300
    assert abs(result.error_pct) < 0.5


def test_coasting_the_steady_model_cannot_ride_is_left_out_not_fatal():
    # 0 W for 60 s on the flat: the report's steady model has no speed there
    # (it needs a descent steeper than c_r); the segment is left out and named,
    # the rest compared, and with inertia the rider coasts through it
    flat = synthetic_ride(waves=((0.0, 1000.0, 0.0),), duration_s=1800.0, with_positions=True,
                          power_fn=lambda t: np.where((t > 900) & (t < 960), 0.0, 220.0))
    steady = replay(flat, RIDER, Model())
    left = steady.segments[~steady.segments.compared]
    assert len(left) >= 1 and left.left_out.str.startswith("no steady speed (0 W").all()
    assert steady.segments.compared.sum() > 0.9 * len(steady.segments)
    assert any("no inertia" in n for n in steady.notes)
    moving = replay(flat, RIDER, Model.realistic())
    assert moving.segments.compared.all() and abs(moving.error_pct) < 0.5


def test_bad_rides():
    with pytest.raises(InputError, match="ride has no column 'lat_deg'"):
        cut_ride(pd.DataFrame({"time_s": [0.0, 1.0, 2.0], "power_w": 1.0, "elevation_m": 0.0}))
    standing = synthetic_ride(duration_s=30.0, with_positions=True).assign(lat_deg=46.0, lon_deg=14.0)
    with pytest.raises(InputError, match="no moving piece of at least 200 m"):
        cut_ride(standing)


def test_replay_of_a_fit_file(tmp_path, loop_ride):
    # FIT: no device distance or speed, 1e-7 degree positions, 0.2 m elevations
    points = [{"lat": r.lat_deg, "lon": r.lon_deg, "ele": r.elevation_m, "t": r.time_s, "power": r.power_w}
              for r in loop_ride.iloc[:1200].itertuples()]
    path = tmp_path / "ride.fit"
    path.write_bytes(write_fit(points))
    ride = read_ride(path)
    assert ride.attrs["format"] == "fit"
    result = replay(ride, RIDER, Model.realistic(wind_speed_ms=4.0, wind_from_deg=250.0))
    assert abs(result.error_pct) < 1.0  # power rounded to whole watts by the format


def test_cli_replay(tmp_path, loop_ride, capsys):
    path = tmp_path / "loop.tcx"
    path.write_text(ride_tcx(loop_ride))
    rider = tmp_path / "reference.toml"
    rider.write_text(RIDER.to_toml())
    out = tmp_path / "out"
    assert main(["replay", str(path), "--rider", str(rider), "--wind", "4@250", "--json", "--out", str(out)]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("recorded_time_s", "predicted_time_s", "error_pct", "km"):
        assert key in data
    assert abs(data["error_pct"]) < 0.5 and data["model"] == "realistic"
    assert data["error_pct"] == pytest.approx(100 * (data["predicted_time_s"] / data["recorded_time_s"] - 1))
    assert len(data["km"]) == int(np.ceil(data["ride_length_m"] / 1000))
    rows = list(csv.DictReader((out / "km.csv").open()))
    assert len(rows) == len(data["km"])
    assert sum(float(r["recorded_time_s"]) for r in rows) == pytest.approx(data["recorded_time_s"], rel=1e-5)  # %.6g
    assert (out / "replay.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["replay", str(path), "--rider", str(rider)]) == 0
    text = capsys.readouterr().out
    assert "   1 " in text and "total       recorded" in text and "per-km mean absolute error" in text


def test_cli_replay_bad_input(tmp_path, capsys):
    path = tmp_path / "ride.csv"
    path.write_text("distance_m,elevation_m\n0,0\n100,1\n")
    assert main(["replay", str(path)]) == 2
    assert "not a GPX, TCX or FIT file" in capsys.readouterr().err
    assert main(["replay", str(TRACKS / "slovenia-hilly-27km-power-hr.tcx.gz"), "--stop-speed", "0"]) == 2
    assert "--stop-speed must be in [0.05, 5] m/s" in capsys.readouterr().err


REAL = ["austin-flat-45km-power.tcx", "bogus-basin-climb-power-hr.tcx", "stuttgart-21km-power-hr.gpx"]


@pytest.mark.parametrize("model", ["report", "realistic"])
@pytest.mark.parametrize("name", REAL + ["slovenia-hilly-27km-power-hr.tcx.gz"])
def test_replay_runs_on_every_ride_with_power(name, model, capsys):
    # The check: never a crash on real data; every stop, pause and
    # gap is reported and most of the ride is compared.
    path = TRACKS / name if name.startswith("slovenia") else shared_real(name)
    assert main(["replay", str(path), "--model", model, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["compared_m"] > 0.9 * data["ride_length_m"]
    assert np.isfinite(data["error_pct"]) and len(data["km"]) >= 20
    if name.startswith("bogus"):  # the 16 min summit stop, its 7.5 m barometric drift taken out
        summit = [c for c in data["cuts"] if c["duration_s"] > 900]
        assert summit and summit[0]["step_removed"] and summit[0]["elevation_step_m"] == pytest.approx(7.5, abs=0.5)
