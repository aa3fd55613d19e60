"""Test oracle: a plain port of the report's MATLAB ``distribute_power``.

Line by line the control flow of appendix A (``calculate_data``, ``vel_i``,
``isExhaustion``, ``distribute_power``), with only the fixes documented in
the docstring of `pacing.solvers.heuristic` (numbered as there):

* (1) the lost ``end``: the undo runs on every exhausting step;
* (2) each loop's final plan is compared with the best;
* (3) speeds from `pacing.physics.speed_from_power`, so ``Pd = 0`` works;
  with ``Pd = 0`` a descent too gentle to roll down keeps its initial power;
* (4) ``allowedPoints(P2big) = []`` removes the capped segments by value;
* (6) a loop also ends when the cap removals empty the allowed set;
* (9) a loop ends when every allowed gain is zero;
* (12) one `numpy.random.Generator` draw per step instead of ``rand``;
* (13) an initial plan that already exhausts the rider runs no loop.

It recomputes every time with ``P + deltaP`` at every step and checks
exhaustion with the O(n^2) window sums, so it is slow: use it on small
courses, and once on the proxy in ``benchmarks/bench_heuristic.py``.
Indices are 0-based.
"""
from __future__ import annotations

import math

import numpy as np

from pacing.fatigue import exertion_rate
from pacing.physics import rider_speed


def calculate_trackdata(course):
    """n, d, grade and "angles < 0" of the course (``calculate_trackdata``)."""
    return course.n_segments, course.distance_m, course.grade, course.rise_m < 0


def vel_i(P, s, rider):
    """Speed of one interval at power P (``vel_i``; the unique positive root)."""
    return rider_speed(np.array([P]), np.array([s]), rider)[0]


def calculate_data(P, d, grade, rider):
    """Speeds and times of all intervals (``calculate_data``)."""
    v = rider_speed(P, grade, rider)
    t = d / v
    return t, v


def is_exhaustion(P, P0, Pm, t, KR):
    """``isExhaustion``: does any window sum of R(P) t exceed 1?"""
    R = exertion_rate(P, pmax_w=Pm, cp_w=P0, awc_j=KR)
    E = t * R
    n = len(E)
    for i in range(n):
        if np.any(np.cumsum(E[i:n]) > 1):
            return True
    return False


def distribute_power(P, deltaP, course, rider, nloops, seed, Pd, trace=None):
    """The MATLAB ``distribute_power(P, deltaP, points, ..., nloops, seed, Pd)``.

    Returns a dict: ``best_power_w`` (None if the initial plan exhausts the
    rider), ``best_time_s``, ``best_loop``, ``loop_times_s``, ``loop_steps``,
    ``loop_ends``, ``draws``.  `trace` as in
    `pacing.solvers.heuristic.distribute_power`.
    """
    P0, Pm, KR = rider.cp_w, rider.pmax_w, rider.awc_j
    T = math.inf
    Pbest = None
    best_loop = None
    n, d, grade, down = calculate_trackdata(course)
    P = np.array(P, dtype=float)
    if P.ndim == 0:
        P = np.full(n, float(P))
    if Pd == 0:  # (3)
        down = down & (rider.crr + grade < 0)
    P[down] = Pd
    Pinit = P.copy()
    rng = np.random.default_rng(seed)
    out = {"loop_times_s": [], "loop_steps": [], "loop_ends": [], "draws": 0}

    t, v = calculate_data(Pinit, d, grade, rider)
    if is_exhaustion(Pinit, P0, Pm, t, KR):  # (13)
        out.update(best_power_w=None, best_time_s=float(np.sum(t)), best_loop=None)
        return out

    # each loop tries to find a good solution; the best one is chosen
    for loop in range(nloops):
        P = Pinit.copy()
        exhausted = False
        end = None
        steps = 0
        t_old = np.nan
        t, v = calculate_data(P, d, grade, rider)
        allowedPoints = list(range(n))
        I = None
        while not exhausted:
            # calculate prob. dist.
            t2, _ = calculate_data(P + deltaP, d, grade, rider)
            gains = t[allowedPoints] - t2[allowedPoints]
            allowP = np.sum(gains)
            if not allowP > 0:  # (9)
                end = "zero gain"
                break
            probs = gains / allowP
            cumprobs = np.cumsum(probs)
            # select an interval I
            r = rng.random()
            out["draws"] += 1
            P2big = []
            chosen = False
            for k in range(len(allowedPoints)):
                if r > cumprobs[k]:
                    continue
                else:
                    # add power to interval I
                    I = allowedPoints[k]
                    if P[I] + deltaP + 0.05 * Pm > Pm:
                        P2big.append(I)
                        continue
                    t_old = t.copy()
                    P[I] = P[I] + deltaP
                    v[I] = vel_i(P[I], grade[I], rider)
                    t[I] = d[I] / v[I]
                    chosen = True
                    break
            allowedPoints = [a for a in allowedPoints if a not in P2big]  # (4)
            # check exhaustion (P is unchanged when nothing was chosen)
            if is_exhaustion(P, P0, Pm, t, KR):
                allowedPoints.remove(I)
                if trace is not None:
                    trace.append((loop, I, "exhaust"))
                if not allowedPoints:
                    exhausted = True
                    end = "exhaustion"
                # (1) the undo, on every exhausting step
                P[I] = P[I] - deltaP
                t = t_old
            else:
                if chosen:
                    steps += 1
                if trace is not None:
                    trace.append((loop, I if chosen else -1, "accept" if chosen else "none"))
                if np.all((P + deltaP + 0.05 * Pm) > Pm):
                    exhausted = True  # "Upper limit reached without exhaustion"
                    end = "cap"
                elif not allowedPoints:  # (6)
                    exhausted = True
                    end = "cap"
        # (2) compare the loop's final plan
        T_loop = float(np.sum(t))
        out["loop_times_s"].append(T_loop)
        out["loop_steps"].append(steps)
        out["loop_ends"].append(end)
        if T_loop < T:
            Pbest = P.copy()
            T = T_loop
            best_loop = loop
    out.update(best_power_w=Pbest, best_time_s=T, best_loop=best_loop)
    return out
