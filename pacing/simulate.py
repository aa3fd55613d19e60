"""Finish time and exertion of a given power distribution (the report's task 1)."""
from __future__ import annotations

import time

import numpy as np

from .course import Course
from .errors import InputError
from .fatigue import cumulative_exertion, rider_exertion_rate
from .physics import rider_speed
from .result import Result
from .rider import Rider


def simulate(course: Course, rider: Rider, power_w, *, model=None, method: str = "simulate",
             **result_fields) -> Result:
    """Ride `course` at `power_w` [W] (scalar or one value per segment).

    With the report's model (``model=None`` or ``Model()``): speed per
    segment from eq. (7), time ``t_i = d_i / v_i`` (eq. 9) and exertion by
    the Lindley recursion of ``R(P_i) t_i`` (eqs. 11-12).  Any other
    `pacing.model.Model` adds acceleration, wind, W'bal, efficiency, air
    density and braking (`pacing.dynamics`).

    Raises
    ------
    InputError
        Wrong number of powers, a NaN or negative power, power at or above
        Pm, or a segment where the rider would stop.
    """
    t0 = time.perf_counter()
    n = course.n_segments
    power = np.asarray(power_w, dtype=float)
    if power.ndim == 0:
        power = np.full(n, float(power))
    if power.shape != (n,):
        raise InputError(f"power has {power.size} values but the course {course.name!r} has {n} segments")
    if model is None or model.is_report:
        speed = rider_speed(power, course.slope, rider)
        t = course.distance_m / speed
        exertion = cumulative_exertion(rider_exertion_rate(power, rider) * t)
        series = {}
    else:
        speed, t, exertion, series = _simulate_model(course, rider, power, model)
    result_fields.setdefault("wall_time_s", time.perf_counter() - t0)
    result = Result(course=course, rider=rider, power_w=power, speed_ms=speed, time_s=t,
                    exertion=exertion, method=method, series=series, **result_fields)
    if model is not None:
        result.extras.setdefault("model", model.name)
    return result


def _simulate_model(course, rider, power, model):
    from .dynamics import simulate_inertia, simulate_steady
    from .fatigue import wbal_exertion
    from .model import segment_inputs

    if np.any(~np.isfinite(power)) or np.any(power < 0):
        i = int(np.argmax(~np.isfinite(power) | (power < 0)))
        raise InputError(f"segment {i + 1}: power must be finite and non-negative, got {power[i]!r}")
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
