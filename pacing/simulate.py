"""Finish time and exertion of a given power distribution (the report's task 1)."""
from __future__ import annotations

import time

import numpy as np

from .course import Course
from .errors import InputError
from .fatigue import cumulative_exertion, rider_exertion_rate
from .limits import MAX_POWER_W
from .physics import rider_speed
from .result import Result
from .rider import Rider
from .validate import check_array


def simulate(course: Course, rider: Rider, power_w, *, model=None) -> Result:
    """Ride `course` at `power_w` [W] (scalar or one value per segment).

    With the report's model (``model=None`` or ``Model()``): speed per
    segment from eq. (7), time ``t_i = d_i / v_i`` (eq. 9) and exertion by
    the Lindley recursion of ``R(P_i) t_i`` (eqs. 11-12).  Any other
    `pacing.model.Model` adds acceleration, wind, W'bal, efficiency, air
    density and braking (`pacing.dynamics`).

    Returns
    -------
    Result
        ``method="simulate"``; solvers return a copy with their own method
        and status (`Result.replace`).

    Raises
    ------
    InputError
        Wrong number of powers, a NaN or negative power, power above
        `pacing.limits.MAX_POWER_W` or (with the report's fatigue) at or
        above Pm, or a segment where the rider would stop.
    """
    t0 = time.perf_counter()
    n = course.n_segments
    power = np.asarray(power_w, dtype=float)
    if power.ndim == 0:
        power = np.full(n, float(power))
    if power.shape != (n,):
        raise InputError(f"power has {power.size} values but the course {course.name!r} has {n} segments")
    check_array(power, "power_w", low=0, high=MAX_POWER_W)
    if model is None or model.is_report:
        speed = rider_speed(power, course.grade, rider)
        t = course.distance_m / speed
        exertion = cumulative_exertion(rider_exertion_rate(power, rider) * t)
        series = {}
    else:
        speed, t, exertion, series = _simulate_model(course, rider, power, model)
    return Result(course=course, rider=rider, power_w=power, speed_ms=speed, time_s=t, exertion=exertion,
                  method="simulate", series=series, model=model, wall_time_s=time.perf_counter() - t0)


def _simulate_model(course, rider, power, model):
    from .dynamics import simulate_inertia, simulate_steady
    from .fatigue import wbal_exertion
    from .model import segment_inputs

    check_array(power, "power_w", low=0)
    inputs = segment_inputs(course, rider, model)
    out = (simulate_inertia if model.inertia else simulate_steady)(power, inputs, rider, model)
    t = out["time_s"]
    if model.fatigue == "wbal":
        exertion = wbal_exertion(power, t, cp_w=rider.cp_w, awc_j=rider.awc_j)
    else:
        exertion = cumulative_exertion(rider_exertion_rate(power, rider) * t)
    series = {"end_speed_ms": out["end_speed_ms"], "brake_n": out["brake_n"], "rho_kg_m3": inputs["rho_kg_m3"],
              "headwind_ms": inputs["headwind_ms"], "speed_limit_ms": inputs["vmax_segment_ms"]}
    return out["speed_ms"], t, exertion, series
