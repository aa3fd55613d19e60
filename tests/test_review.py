"""A ride against its plan (pacing.review, ``pacing review``).

The reference times come from the synthetic ride's own integration
(`tests/ridefiles.py`: distance and time of the ODE), not from the
positions the review reads; the plan is solved for the ride's own course.
"""
from __future__ import annotations

import csv
import json

import numpy as np
import pandas as pd
import pytest

from pacing import InputError
from pacing.cli import main
from pacing.review import read_plan, review
from pacing.rider import get_preset

from .conftest import TRACKS
from .ridefiles import ride_tcx, synthetic_ride

RIDER = get_preset("amateur-75kg-cp250")


@pytest.fixture(scope="module")
def flat_ride():
    # 25 min at 200 W on a flat road due north: after the start the speed is steady
    return synthetic_ride(waves=((0.0, 1000.0, 0.0),), power_fn=lambda t: 200.0 + 0 * t, duration_s=1500.0,
                          with_positions=True)


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory, flat_ride):
    folder = tmp_path_factory.mktemp("review")
    ride = folder / "ride.tcx"
    ride.write_text(ride_tcx(flat_ride))
    plan = folder / "plan"
    assert main(["solve", str(ride), "--method", "constant", "--rider", "amateur-75kg-cp250", "--out", str(plan),
                 "--quiet"]) == 0
    return folder


def _edge_times(ride, plan):
    """Independent: when the ODE's rider passed each plan edge (its own distance, scaled to the plan's length)."""
    edges = np.append(plan.start_km, plan.end_km.iloc[-1]) * 1000.0
    scale = ride.distance_m.iloc[-1] / edges[-1]
    return np.interp(edges * scale, ride.distance_m, ride.time_s)


def test_review_times_and_powers(plan_dir, flat_ride, capsys):
    plan, summary = read_plan(plan_dir / "plan")
    capsys.readouterr()
    result = review(flat_ride, plan, RIDER)
    t = _edge_times(flat_ride, plan)
    # 0.5 s: the positions are placed with geographiclib at the ODE's
    # distances, so only the interpolation between 1 Hz samples differs
    np.testing.assert_allclose(result.table.ridden_time_s, np.diff(t), atol=0.5)
    np.testing.assert_allclose(result.table.ridden_power_w, 200.0, rtol=1e-6)
    np.testing.assert_allclose(result.table.gained_s, plan.split_time_s - result.table.ridden_time_s, atol=1e-9)
    assert result.table.stopped_s.max() == 0.0
    # constant power below CP: the three-parameter exertion never leaves 0
    assert result.table.ridden_exertion_max.max() == 0.0
    # the constant plan rides at CP, 250 W: every section is 50 W below it,
    # and loses d / v_plan - d / v_ride, both steady speeds solved here from
    # their own balances (the plan's: the report's model, rho 1.2; the ride's:
    # the reference's eta, mass, c_r and air at its 400 m)
    assert (result.table.cause == "50 W below the plan").all()
    from pacing.atmosphere import air_density
    from .ridefiles import CDA, CRR, EFFICIENCY, MASS

    def steady(p, mass, crr, cda, rho):
        roots = np.roots([0.5 * rho * cda, 0.0, mass * 9.81 * crr, -p])
        return float(max(r.real for r in roots if abs(r.imag) < 1e-9))

    v_plan = steady(250.0, RIDER.mass_kg, RIDER.crr, RIDER.cda_m2, 1.2)
    v_ride = steady(EFFICIENCY * 200.0, MASS, CRR, CDA, float(air_density(400.0)))
    middle = result.table.iloc[1:-1]
    np.testing.assert_allclose(middle.gained_s, middle.distance_m * (1 / v_plan - 1 / v_ride), atol=0.3)


def test_a_stop_is_found_and_blamed(flat_ride):
    # the rider stands for 60 s at 3.5 km (a red light): power 0, position held
    i = int(np.searchsorted(flat_ride.distance_m, 3500.0))
    before, after = flat_ride.iloc[:i + 1], flat_ride.iloc[i + 1:].copy()
    hold = pd.DataFrame([flat_ride.iloc[i]] * 60).assign(power_w=0.0, speed_ms=0.0)
    hold["time_s"] = flat_ride.time_s.iloc[i] + np.arange(1, 61)
    after["time_s"] += 60.0
    stopped = pd.concat([before, hold, after], ignore_index=True)
    plan = pd.DataFrame({"section": [1, 2, 3], "kind": "flat", "start_km": [0.0, 3.0, 4.0],
                         "end_km": [3.0, 4.0, flat_ride.distance_m.iloc[-1] / 1000.0], "grade_pct": 0.0,
                         "target_power_w": 200.0, "exertion_end": 0.0})
    plan["distance_m"] = (plan.end_km - plan.start_km) * 1000.0
    plan["split_time_s"] = plan.distance_m / 8.9
    plan["elapsed_s"] = plan.split_time_s.cumsum()
    result = review(stopped, plan, RIDER)
    row = result.table.iloc[1]
    assert row.stopped_s == pytest.approx(60.0, abs=3.0)  # the 5 s window blurs the stop's edges
    assert row.cause.startswith("stopped")
    assert result.losses(1).section.iloc[0] == 2


def test_bad_plan_folder(tmp_path):
    with pytest.raises(InputError, match="no plan.csv"):
        read_plan(tmp_path)
    (tmp_path / "plan.csv").write_text("a,b\n1,2\n")
    with pytest.raises(InputError, match="not a plan of pacing solve: no column section"):
        read_plan(tmp_path)


def test_cli_review_of_a_recorded_ride(tmp_path, capsys):
    # The check: the bundled Slovenia ride against the NLP plan for its own course.
    ride = TRACKS / "slovenia-hilly-27km-power-hr.tcx.gz"
    plan = tmp_path / "plan"
    assert main(["solve", str(ride), "--rider", "amateur-75kg-cp250", "--plan", "climb", "--out", str(plan),
                 "--quiet"]) == 0
    capsys.readouterr()
    out = tmp_path / "review"
    assert main(["review", str(ride), "--plan", str(plan), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "most time lost: section" in text and "wrote review.csv, review.json, review.png" in text
    rows = list(csv.DictReader((out / "review.csv").open()))
    plan_rows = list(csv.DictReader((plan / "plan.csv").open()))
    assert len(rows) == len(plan_rows)
    assert [r["start_km"] for r in rows] == [f"{float(p['start_km']):.6g}" for p in plan_rows]
    # the sections' ridden times add up to the ride's time from start to finish (4791 s: SOURCES.md)
    assert sum(float(r["ridden_time_s"]) for r in rows) == pytest.approx(4791.0, abs=2.0)
    data = json.loads((out / "review.json").read_text())
    assert data["gained_s"] == pytest.approx(data["planned_time_s"] - data["ridden_time_s"])
    assert (out / "review.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_review_needs_the_rider(tmp_path, capsys, plan_dir):
    summary = json.loads((plan_dir / "plan" / "summary.json").read_text())
    summary["rider"] = "somebody"
    (plan_dir / "plan" / "summary.json").write_text(json.dumps(summary))
    assert main(["review", str(plan_dir / "ride.tcx"), "--plan", str(plan_dir / "plan")]) == 2
    assert "the plan's rider 'somebody' is not a preset; give it with --rider" in capsys.readouterr().err
