"""Rider profile: the mean-maximal power of rides and its critical-power fits (pacing.profile).

The reference is a ride synthesised from a known rider of the
three-parameter model (P0 250 W, A 15 kJ, Pm 1000 W): all-out efforts of
eight durations from 10 s to 25 min, each at the power that exhausts that
rider in exactly its duration (checked here with the package's exertion,
which reaches 1.0 at the end of each), with 15 min at 100 W between them
(the exertion is back to 0 long before the next).
"""
from __future__ import annotations

import csv
import json
import tomllib

import numpy as np
import pandas as pd
import pytest

from pacing import InputError
from pacing.cli import main
from pacing.fatigue import cumulative_exertion, exertion_rate
from pacing.profile import cp3_power, fit_profile, mean_maximal_power, power_per_second

from .ridefiles import ride_tcx

P0, A, PM = 250.0, 15000.0, 1000.0
EFFORTS_S = (10, 30, 60, 120, 240, 480, 900, 1500)


def known_rider_ride(noise=0.0, rng=0, efforts=EFFORTS_S, rest_w=100.0):
    """1 Hz power of the known rider's efforts (module doc); `noise` is a relative spread per second."""
    rng = np.random.default_rng(rng)
    p = []
    for d in efforts:
        p += [rest_w] * 900
        p += list(cp3_power(d, P0, A, PM) * (1 + noise * rng.standard_normal(d)))
    p += [rest_w] * 600
    p = np.array(p)
    t = np.arange(len(p), dtype=float)
    return pd.DataFrame({"time_s": t, "distance_m": 8.0 * t, "elevation_m": 400.0, "speed_ms": 8.0, "power_w": p})


def test_the_synthetic_efforts_are_all_out():
    ride = known_rider_ride()
    e = cumulative_exertion(exertion_rate(ride.power_w.to_numpy(), pmax_w=PM, cp_w=P0, awc_j=A))
    assert e.max() == pytest.approx(1.0, abs=1e-9)
    ends = np.cumsum([900 + d for d in EFFORTS_S]) - 1
    np.testing.assert_allclose(e[ends], 1.0, atol=1e-9)


def test_a_known_rider_is_recovered_exactly():
    # Noise-free, the MMP at the eight effort durations lies on the curve and
    # every other duration below it: the lowest curve above the MMP is the
    # rider's, to the precision of the search over tau.
    profile = fit_profile([known_rider_ride()])
    assert profile.cp_w == pytest.approx(P0, rel=1e-3)
    assert profile.awc_j == pytest.approx(A, rel=3e-3)
    assert profile.pmax_w == pytest.approx(PM, rel=1e-2)
    assert len(profile.cp3.contacts) >= 6


def test_a_known_rider_is_recovered_from_a_noisy_ride():
    # The test: +-3 % of power noise every second (a power meter's
    # and a rider's wobble) moves the maximal means; CP within 3 % and W'
    # within 10 %.
    for seed in (1, 2, 3):
        profile = fit_profile([known_rider_ride(noise=0.03, rng=seed)])
        assert profile.cp_w == pytest.approx(P0, rel=0.03)
        assert profile.awc_j == pytest.approx(A, rel=0.10)
        lo, hi = profile.cp3.low[0], profile.cp3.high[0]
        assert lo <= profile.cp_w <= hi


def test_wbal_two_parameter_fit_is_the_long_limit():
    # CP + W'/d over 2-20 min of the same rider: the curve P0 + A / (d + tau)
    # falls off slower than A / d, so the two-parameter CP lies above P0 and
    # W' below A (the module doc), by about tau / d.  And it lies on or above
    # every MMP point of its range, touching at two of them at least.
    profile = fit_profile([known_rider_ride()])
    cp, w = profile.cp2.values
    tau = A / (PM - P0)
    assert P0 < cp < P0 * (1 + 2 * tau / 120) and A * (1 - 2 * tau / 120) < w < A
    sel = profile.mmp[(profile.mmp.duration_s >= 120) & (profile.mmp.duration_s <= 1200)]
    assert (cp + w / sel.duration_s >= sel.power_w * (1 - 1e-9)).all()
    assert len(profile.cp2.contacts) >= 2


def test_the_envelope_program_against_highs():
    # the vertex scan of pacing.profile._envelope_lp against scipy's HiGHS on
    # the same linear program, random MMP-like data and taus from 0 to 300 s
    from scipy.optimize import linprog

    from pacing.profile import _envelope_lp

    rng = np.random.default_rng(11)
    for _ in range(40):
        d = np.sort(rng.choice(np.arange(5, 3000), size=30, replace=False)).astype(float)
        m = 250 + 15000 / (d + 20) * rng.uniform(0.7, 1.0, size=30)
        tau = float(rng.choice([0.0, 1.0, 20.0, 300.0]))
        g = 1.0 / (d + tau)
        ref = linprog([np.sum(1 / m), np.sum(g / m)], A_ub=-np.column_stack([np.ones_like(g), g]), b_ub=-m,
                      bounds=[(0, None), (0, None)], method="highs")
        p0, a, _ = _envelope_lp(d, m, tau)
        assert ref.fun == pytest.approx(np.sum(1 / m) * p0 + np.sum(g / m) * a, rel=1e-9)
        assert (p0 + a * g >= m * (1 - 1e-12)).all()


def test_mean_maximal_power_against_brute_force():
    rng = np.random.default_rng(5)
    p = rng.uniform(0, 600, 400)
    ride = pd.DataFrame({"time_s": np.arange(400.0), "power_w": p})
    mmp = mean_maximal_power([ride], [1, 7, 60, 399])
    for d, got in zip(mmp.duration_s, mmp.power_w):
        best = max(sum(p[i:i + d]) / d for i in range(400 - d + 1))
        assert got == pytest.approx(best, rel=1e-12)


def test_a_pause_counts_as_rest():
    # 300 W, then the record stops for 5 min (a paused head unit), then 300 W:
    # the 10-min MMP must not fill the pause with 300 W.
    t = np.concatenate([np.arange(0, 300.0), np.arange(600.0, 900.0)])
    ride = pd.DataFrame({"time_s": t, "power_w": 300.0})
    p = power_per_second(ride, max_gap_s=10.0)
    assert len(p) == 900 and (p[301:600] == 0).all()
    assert mean_maximal_power([ride], [600]).power_w.iloc[0] == pytest.approx(300.0 * 300 / 600, rel=1e-3)


def test_rides_without_long_all_out_efforts_give_a_lower_curve():
    # All-out only up to 4 min, easy riding in between: the MMP of 20-40 min
    # is the easy riding, and the lowest curve above the MMP touches it.  No
    # fit can tell an all-out effort from an easy one; this one comes out low
    # (safe for pacing), far below the rider's 250 W, and lies above the MMP.
    profile = fit_profile([known_rider_ride(efforts=(10, 30, 60, 120, 240))])
    assert profile.cp_w < 0.6 * P0
    curve = cp3_power(profile.mmp.duration_s, *profile.cp3.values)
    assert (curve >= profile.mmp.power_w * (1 - 1e-6)).all()
    # fitted only up to 5 min, the curve beyond its last contact is an extrapolation, and it says so
    short = fit_profile([known_rider_ride(efforts=(10, 30, 60, 120, 240))], max_duration_s=300.0)
    assert short.cp_w == pytest.approx(P0, rel=0.05)
    assert any(n.startswith("CP rests on all-out efforts of at most 2 min") for n in short.notes)


def test_too_short_a_ride():
    with pytest.raises(InputError, match="not longer than the shortest duration"):
        fit_profile([pd.DataFrame({"time_s": [0.0, 1.0, 2.0], "power_w": 200.0})])


def test_cli_profile_writes_the_rider(tmp_path, capsys):
    path = tmp_path / "efforts.tcx"
    path.write_text(ride_tcx(known_rider_ride(noise=0.03, rng=1)))
    out = tmp_path / "profile"
    assert main(["profile", str(path), "--out", str(out), "--name", "known"]) == 0
    text = capsys.readouterr().out
    assert "CP (P0)     25" in text and "wrote rider.toml" in text
    # read back with independent decoders: tomllib, json, csv, the PNG signature
    rider = tomllib.loads((out / "rider.toml").read_text())
    assert rider["name"] == "known" and rider["mass_kg"] == 83.0
    assert rider["cp_w"] == pytest.approx(P0, rel=0.03) and rider["awc_j"] == pytest.approx(A, rel=0.10)
    wbal = tomllib.loads((out / "rider-wbal.toml").read_text())
    assert wbal["cp_w"] > rider["cp_w"] and wbal["name"] == "known-wbal"
    data = json.loads((out / "profile.json").read_text())
    assert data["cp3"]["cp_w"] == pytest.approx(rider["cp_w"], abs=0.06)
    rows = list(csv.DictReader((out / "mmp.csv").open()))
    assert rows[0]["duration_s"] == "5" and float(rows[0]["power_w"]) > 0
    assert (out / "profile.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the written rider is one pacing reads
    assert main(["solve", "tracks/ecmi2009-proxy.csv", "--method", "constant", "--rider",
                 str(out / "rider.toml"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["rider"] == "known"


def test_cli_profile_bad_input(tmp_path, capsys):
    path = tmp_path / "short.tcx"
    path.write_text(ride_tcx(known_rider_ride().iloc[:4]))
    assert main(["profile", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not longer than the shortest duration" in err[0]
    assert main(["profile", str(path), "--min-duration", "0"]) == 2
    assert "--min-duration must be in [1, 600] s" in capsys.readouterr().err
