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


def simulate(course: Course, rider: Rider, power_w, *, method: str = "simulate", **result_fields) -> Result:
    """Ride `course` at `power_w` [W] (scalar or one value per segment).

    Speed per segment from eq. (7), time ``t_i = d_i / v_i`` (eq. 9) and
    exertion by the Lindley recursion of ``R(P_i) t_i`` (eqs. 11-12).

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
    speed = rider_speed(power, course.slope, rider)
    t = course.distance_m / speed
    exertion = cumulative_exertion(rider_exertion_rate(power, rider) * t)
    result_fields.setdefault("wall_time_s", time.perf_counter() - t0)
    return Result(course=course, rider=rider, power_w=power, speed_ms=speed, time_s=t,
                  exertion=exertion, method=method, **result_fields)
