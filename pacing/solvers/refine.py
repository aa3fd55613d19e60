"""Refinement of the (t, W, q, E) NLP: cut the segments where its one step is not the ride.

The NLP's segment is one step with v^2 linear in distance (a constant net
force): exact for the energy, the trapezoid rule for the drag, and, where
its kinematic inequality is slack, a segment in which the rider slows
inside (a wall entered at speed).  `simulate` rides the plan exactly
(`pacing.kinetics`).  After a solve, `local_defects` rides every segment
from the NLP's own entry speed at the NLP's power, and `choose_cuts` picks
the segments to cut and where:

* every segment whose kinematic slack exceeds ``slack_rtol`` of its time
  (the inequality must be tight: docs/model.md, "Refinement");
* the segments with the largest time defects, of the sign of their sum,
  until the defects left (a segment cut in p pieces counted at 1 / p^2 of
  its defect: the step's local error is of third order) sum to at most
  `BUDGET` of ``replay_rtol`` of the finish time;
* likewise for the exertion: the time defects weighted by each segment's
  exertion rate (`exertion_weights`), summed over the stretch where they
  add up most (where the replay's exertion would overshoot 1), against
  `BUDGET` of ``replay_rtol``.

A chosen segment is cut at points on its chord, so the road, its grade and
its heading stay the same; the points are placed where the exact ride's
squared speed changes (equidistribution of |dq/dx| plus a floor), so a wall
entered at speed gets short pieces where the rider slows and long ones
where the speed has settled.  Pieces are at least ``min_length_m`` long.
"""
from __future__ import annotations

import numpy as np

from ..course import Course
from ..kinetics import SegmentRide, Standstill, calm_accurate_steps
from ..result import Result

#: The share of the replay tolerance the defects left after a round may use.
BUDGET = 0.5
#: A segment whose time or exit speed is off the exact ride's by more than this (relative) is cut anyway.
LOCAL_RTOL = 0.02
#: IPOPT's barrier parameter at the start on a refined course (the new pieces are not yet optimal).
MU_REFINED = 1e-4
#: Most pieces one segment is cut into in one round.
MAX_PARTS = 8
#: Floor of the monitor function of the cut points, relative to its mean (keeps pieces of sensible length).
MONITOR_FLOOR = 0.25


def _segment(inputs, rider, model, i):
    m_eff = rider.mass_kg + model.wheel_inertia_kg
    seg = SegmentRide(inputs["distance_m"][i], m_eff, 0.5 * rider.cda_m2 * inputs["rho_kg_m3"][i],
                      inputs["headwind_ms"][i], inputs["crosswind_ms"][i], model.has_wind)
    return seg, rider.mass_kg * rider.g_ms2 * (rider.crr + inputs["grade"][i])


def split_course(course: Course, cuts: dict) -> Course:
    """`course` with segment i cut at the fractions ``cuts[i]`` (increasing, in (0, 1)) of its chord."""
    if not cuts:
        return course
    frac = [np.concatenate([[0.0], np.asarray(cuts.get(i, ()), dtype=float)]) for i in range(course.n_segments)]
    seg = np.concatenate([np.full(len(f), i) for i, f in enumerate(frac)])
    where = np.concatenate(frac)
    cols = []
    for a in (course.x_m, course.y_m, course.z_m):
        a = np.asarray(a)
        cols.append(np.concatenate([a[seg] + where * (a[seg + 1] - a[seg]), a[-1:]]))
    meta = dict(course.meta)
    history = list(meta.get("refined", ()))
    history.append({"segments_before": int(course.n_segments), "segments_split": len(cuts),
                    "segments_after": int(len(where))})
    meta["refined"] = tuple(history)
    return Course(*cols, name=course.name, grade_method=course.grade_method, meta=meta)


def counts(n: int, cuts: dict) -> np.ndarray:
    """Pieces per old segment."""
    out = np.ones(n, dtype=int)
    for i, c in cuts.items():
        out[i] = len(c) + 1
    return out


def split_model(model, parts):
    """`model` with per-segment wind repeated over the pieces of each split segment."""
    changes = {}
    for key in ("wind_speed_ms", "wind_from_deg"):
        value = getattr(model, key)
        if isinstance(value, tuple):
            changes[key] = tuple(np.repeat(np.asarray(value), parts).tolist())
    return model.replace(**changes) if changes else model


def split_plan(course: Course, rider, model, plan: dict, cuts: dict) -> Result:
    """A warm start on the refined `course` from the NLP's `plan` (its `WorkTime.decode`) on the old one.

    Each piece keeps the segment's power; q = v^2 is linear in distance
    along the old segment (the NLP's own profile), so the pieces' times are
    those of that profile scaled to the segment's time; exertion is linear
    in time.
    """
    n = len(plan["time_s"])
    frac = [np.concatenate([[0.0], np.asarray(cuts.get(i, ()), dtype=float), [1.0]]) for i in range(n)]
    seg = np.concatenate([np.full(len(f) - 1, i) for i, f in enumerate(frac)])
    lo = np.concatenate([f[:-1] for f in frac])
    hi = np.concatenate([f[1:] for f in frac])
    q0, q1 = plan["entry_speed_ms"][seg] ** 2, plan["end_speed_ms"][seg] ** 2
    u_a, u_b = np.sqrt(q0 + (q1 - q0) * lo), np.sqrt(q0 + (q1 - q0) * hi)
    piece = 2.0 * (hi - lo) / (u_a + u_b)               # time per metre of segment, per piece
    share = piece / np.bincount(seg, weights=piece)[seg]
    time_s = plan["time_s"][seg] * share
    first = np.searchsorted(seg, np.arange(n))          # index of each old segment's first piece
    cumulative = np.cumsum(share)
    done = cumulative - (cumulative - share)[first][seg]
    e_prev = np.concatenate([[0.0], plan["exertion"][:-1]])[seg]
    exertion = e_prev + (plan["exertion"][seg] - e_prev) * done
    return Result(course=course, rider=rider, power_w=plan["power_w"][seg], speed_ms=course.distance_m / time_s,
                  time_s=time_s, exertion=exertion, method="refined", model=model, series={"end_speed_ms": u_b})


def split_point(solution, formulation, cuts: dict, rider):
    """The primal-dual start (`pacing.solvers.nlp.WarmPoint`) on the refined course from a `Solution`.

    Variables as in `split_plan` (pieces keep the power, q linear in
    distance, exertion linear in time); multipliers of the rows and bounds
    that are sums over the segment's length (energy, kinematics, the power
    rows, time and work) are shared in proportion to the pieces' lengths,
    those of a state (exertion) repeated, and the bounds of the points
    inside a segment (speed, exertion) start inactive.  The objective's
    scale follows the number of segments, and the multipliers with it.
    """
    from .nlp import WarmPoint
    from .segments import SPEED_SCALE_MS

    plan = solution.plan
    n = len(plan["time_s"])
    k, m = len(formulation.variables), len(formulation.constraints)
    frac = [np.concatenate([[0.0], np.asarray(cuts.get(i, ()), dtype=float), [1.0]]) for i in range(n)]
    seg = np.concatenate([np.full(len(f) - 1, i) for i, f in enumerate(frac)])
    lo = np.concatenate([f[:-1] for f in frac])
    hi = np.concatenate([f[1:] for f in frac])
    length = hi - lo
    last = hi == 1.0
    d = solution.inputs["distance_m"][seg] * length
    q0, q1 = plan["entry_speed_ms"][seg] ** 2, plan["end_speed_ms"][seg] ** 2
    u_a, u_b = np.sqrt(q0 + (q1 - q0) * lo), np.sqrt(q0 + (q1 - q0) * hi)
    piece = 2.0 * length / (u_a + u_b)
    share = piece / np.bincount(seg, weights=piece)[seg]
    first = np.searchsorted(seg, np.arange(n))
    cumulative = np.cumsum(share)
    done = cumulative - (cumulative - share)[first][seg]
    x_old = np.asarray(solution.sol["x"], dtype=float).reshape(n, k)
    lx_old = np.asarray(solution.sol["lam_x"], dtype=float).reshape(n, k)
    lg_old = np.asarray(solution.sol["lam_g"], dtype=float).reshape(n, m)
    V, ps = SPEED_SCALE_MS, rider.cp_w
    t = plan["time_s"][seg] * share
    col = {name: j for j, name in enumerate(formulation.variables)}
    x = np.empty((len(seg), k))
    x[:, col["time"]] = t * V / d
    x[:, col["work"]] = plan["work_j"][seg] * share / (ps * d / V)
    x[:, col["speed2"]] = (u_b / V) ** 2
    e_prev = np.concatenate([[0.0], plan["exertion"][:-1]])[seg]
    x[:, col["exertion"]] = e_prev + (plan["exertion"][seg] - e_prev) * done
    for name in ("surplus", "deficit"):
        if name in col:  # surplus and deficit work, like the work
            x[:, col[name]] = x_old[seg, col[name]] * share / length
    if "step" in col:  # held sections: the step of power on a segment's first piece, none inside it
        x[:, col["step"]] = np.where(lo == 0.0, x_old[seg, col["step"]], 0.0)
    scale = float(len(seg)) / n                       # the objective's scale is T / n
    lam_x = lx_old[seg] * length[:, None] * scale
    for name in ("speed2", "exertion"):
        lam_x[:, col[name]] = np.where(last, lx_old[seg, col[name]], 0.0) * scale
    if "step" in col:
        lam_x[:, col["step"]] = np.where(lo == 0.0, lx_old[seg, col["step"]], 0.0) * scale
    lam_g = lg_old[seg] * length[:, None] * scale
    ex = formulation.constraints.index("exertion")
    lam_g[:, ex] = lg_old[seg, ex] * scale
    time_scale = float(np.sum(plan["time_s"])) / len(seg)
    return WarmPoint(x.ravel(), lam_x.ravel(), lam_g.ravel(), time_scale, solution.warm_method, mu_init=MU_REFINED)


def local_defects(inputs, rider, model, plan: dict) -> tuple[np.ndarray, np.ndarray]:
    """Per segment, the NLP's time and exit speed minus the exact ride's from the NLP's entry speed at its power.

    Returns the time defect [s] and the exit speed defect [m/s].  Where
    the exit speed would pass the next point's limit the exact ride brakes
    to it (as `simulate` does); a segment the rider cannot finish at its
    power gets +inf for both.  Without wind and `exact_ride`, the NLP's
    one step of every segment is taken at once (`kinetics.calm_accurate_steps`,
    the scalar step's numbers), and only the segments where it is not the
    ride, or brakes, go one by one.
    """
    eta = float(model.efficiency)
    n = len(inputs["distance_m"])
    entry, power, t_nlp = (np.asarray(plan[k], dtype=float) for k in ("entry_speed_ms", "power_w", "time_s"))
    limit = np.asarray(inputs["vmax_point_ms"], dtype=float)
    work_rate = eta * np.maximum(power, 0.0)
    u1, t = np.full(n, np.nan), np.full(n, np.nan)
    alone = np.ones(n, dtype=bool)
    if not model.exact_ride and not model.has_wind:
        d = np.asarray(inputs["distance_m"], dtype=float)
        one = calm_accurate_steps(entry, d, rider.mass_kg + model.wheel_inertia_kg,
                                  0.5 * rider.cda_m2 * np.asarray(inputs["rho_kg_m3"], dtype=float), work_rate,
                                  rider.mass_kg * rider.g_ms2 * (rider.crr + np.asarray(inputs["grade"], dtype=float)))
        with np.errstate(invalid="ignore"):
            fast = np.isfinite(one) & (one <= limit[1:n + 1])
        u1[fast], t[fast] = one[fast], 2.0 * d[fast] / (entry[fast] + one[fast])
        alone = ~fast
    for i in np.flatnonzero(alone):
        seg, force = _segment(inputs, rider, model, i)
        try:
            u1[i], t[i] = seg.ride(float(entry[i]), float(work_rate[i]), force, exact=model.exact_ride)
            if u1[i] > limit[i + 1]:
                u1[i], t[i] = float(limit[i + 1]), seg.brake_to(float(entry[i]), float(work_rate[i]), force,
                                                                float(limit[i + 1]), exact=model.exact_ride)[1]
        except Standstill:
            u1[i] = t[i] = np.inf
    return t_nlp - t, np.asarray(plan["end_speed_ms"], dtype=float) - u1


def exertion_weights(plan: dict, rider, model) -> np.ndarray:
    """Exertion per second of a time error on each segment [1/s], at the plan's exertion E.

    CP3: R(P) where E > 0 (at E = 0 the floor holds it); W'bal: (P - CP) / W'
    above CP, and -(CP - P) E / W' below (the deficit recovers in proportion
    to what was spent).
    """
    from ..fatigue import cp3_rate

    p = np.asarray(plan["power_w"], dtype=float)
    e = np.clip(np.asarray(plan["exertion"], dtype=float), 0.0, 1.0)
    if model.fatigue == "wbal":
        return (p - rider.cp_w) / rider.awc_j * np.where(p >= rider.cp_w, 1.0, e)
    rate = cp3_rate(np.minimum(p, 0.999 * rider.pmax_w), rider.pmax_w, rider.cp_w, rider.awc_j)
    return rate * (e > 1e-9)


def _worst_stretch(values: np.ndarray) -> tuple[int, int, float]:
    """The stretch [i, j) of largest sum (Kadane), and that sum."""
    best, best_i, best_j, run, start = 0.0, 0, 0, 0.0, 0
    for k, v in enumerate(values.tolist()):
        if run <= 0.0:
            run, start = v, k
        else:
            run += v
        if run > best:
            best, best_i, best_j = run, start, k + 1
    return best_i, best_j, best


def choose_cuts(plan: dict, defects: np.ndarray, speed_defects: np.ndarray, inputs, rider, model, *, slack,
                replay_rtol: float, min_length_m: float) -> dict:
    """Cut points per segment to refine (``{segment: fractions}``; empty when the plan needs no refinement).

    `slack` marks the segments to cut for their kinematic slack (None:
    none).  See the module docstring.
    """
    t = plan["time_s"]
    ride = plan["end_speed_ms"] - speed_defects
    d = inputs["distance_m"]
    total = float(np.sum(t))
    n = len(t)
    pieces = np.ones(n, dtype=int)
    can = d >= 2 * min_length_m
    top = np.maximum(1, np.minimum(MAX_PARTS, (d // min_length_m).astype(int)))
    pieces[~np.isfinite(defects) & can] = top[~np.isfinite(defects) & can]
    if slack is not None:
        # a slack segment, and its neighbours: the relaxation dwells where the next step overrates speed
        near = slack | np.roll(slack, 1) & (np.arange(n) > 0) | np.roll(slack, -1) & (np.arange(n) < n - 1)
        pieces[near & can] = top[near & can]
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.abs(defects) / t + np.abs(speed_defects) / np.maximum(ride, 1e-3)
    wrong = (rel > LOCAL_RTOL) & can
    # the step's error falls like (length)^2 relative to the piece: pieces to bring it to LOCAL_RTOL
    need = np.where(np.isfinite(rel), np.ceil(np.sqrt(rel / LOCAL_RTOL)), MAX_PARTS)
    pieces[wrong] = np.maximum(pieces[wrong], np.minimum(np.maximum(need[wrong], 2), top[wrong]).astype(int))
    finite = np.where(np.isfinite(defects), defects, 0.0)

    def pick(values, budget, scale, candidates):
        left = float(np.sum(values[candidates])) - float(np.sum((values * (1 - 1 / pieces**2))[candidates]))
        for i in candidates[np.argsort(-np.abs(values[candidates]))]:
            if abs(left) <= budget:
                break
            if pieces[i] > 1 or not can[i] or values[i] * left <= 0.0:
                continue
            # enough pieces that this segment's own defect would be within its share of the budget
            p = int(np.clip(np.ceil(np.sqrt(abs(values[i]) / max(budget * scale[i], 1e-300))), 2, top[i]))
            pieces[i] = p
            left -= values[i] * (1 - 1 / p**2)

    pick(finite, BUDGET * replay_rtol * total, t / total, np.arange(n))
    weighted = -finite * exertion_weights(plan, rider, model)  # the replay's extra exertion
    i, j, _ = _worst_stretch(weighted)
    if j > i:
        stretch = np.arange(i, j)
        pick(weighted, BUDGET * replay_rtol, t / max(float(np.sum(t[stretch])), 1e-300), stretch)
    return {int(i): _cut_points(plan, inputs, rider, model, i, int(pieces[i])) for i in np.flatnonzero(pieces > 1)}


def _cut_points(plan, inputs, rider, model, i, pieces) -> np.ndarray:
    """Fractions where to cut segment i into `pieces`: where the exact ride's q changes, at least min apart."""
    seg, force = _segment(inputs, rider, model, i)
    x, q = seg.profile(float(plan["entry_speed_ms"][i]), float(model.efficiency) * max(float(plan["power_w"][i]), 0.0),
                       force)
    if len(x) < 3:
        return np.arange(1, pieces) / pieces
    rate = np.abs(np.diff(q)) / np.diff(x)
    monitor = rate + MONITOR_FLOOR * max(float(np.mean(rate)), 1e-12)
    cumulative = np.concatenate([[0.0], np.cumsum(monitor * np.diff(x))])
    where = np.interp(np.arange(1, pieces) / pieces * cumulative[-1], cumulative, x) / seg.d
    if len(x) < 17:  # the rider stopped inside: cut evenly beyond
        where = np.arange(1, pieces) / pieces
    return np.unique(np.clip(where, 1e-6, 1 - 1e-6))
