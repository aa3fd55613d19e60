"""The report's stochastic greedy heuristic (section 5, MATLAB ``distribute_power``).

Start from an initial plan (``p_init_w`` everywhere, ``p_down_w`` on the
descents).  Repeat: draw a segment I with probability proportional to the
time that adding deltaP there would save (eq. 15), add deltaP to it, and if
that exhausts the rider take the step back and drop I for good.  A loop
ends when no segment is left; `loops` independent loops are run on one
random stream and the fastest final plan is kept.

This module is the fast implementation.  ``tests/heuristic_oracle.py`` is a
plain line-by-line port of the MATLAB control flow (with the fixes below);
fed the same random stream, the two make the same choices and return the
same powers (``tests/test_heuristic.py``).

The implementation (a table of power levels per segment, an O(1)
exhaustion test on prefix sums, the draw computed exactly as the oracle
computes it) and the thirteen ambiguities of the PDF-extracted MATLAB, with
what we chose for each, are in ``docs/heuristic.md``.

References
----------
.. [1] ECMI Modelling Week 2009, group 10, "How to finish a cycling race in
   shortest possible time?", section 5, pseudo code 5.1 and appendix A
   (``distribute_power``, ``isExhaustion``, ``vel_i``).
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..fatigue import cp3_rate, cumulative_exertion
from ..limits import MAX_HEURISTIC_LEVELS, MAX_HEURISTIC_WORK
from ..physics import rider_speed
from ..simulate import simulate
from ..validate import check_number
from .options import HeuristicOptions

#: the MATLAB's cap: a segment is too big when P + deltaP + CAP_FRACTION Pm > Pm
CAP_FRACTION = 0.05
#: accepted steps between exact recomputations of the prefix sums S
_RESYNC = 256
#: what np.sum and np.cumsum call, without their Python wrappers (same results)
_sum = np.add.reduce
_cumsum = np.add.accumulate


def solve(course, rider, options: HeuristicOptions | dict | None = None, *, model=None, **values):
    """Best of `loops` runs of the report's greedy heuristic.

    Parameters
    ----------
    course : Course
    rider : Rider
    options : HeuristicOptions or mapping, optional
        ``loops``, ``rng`` (seed or `numpy.random.Generator`; never the
        global state), ``delta_p_w`` [W], ``p_down_w`` [W], ``p_init_w``
        [W] and ``progress`` (see `HeuristicOptions`); keywords change
        fields.
    model : pacing.model.Model, optional
        Must be the report's model (the default): the heuristic is the
        report's algorithm on the report's physics and fatigue.
        `pacing.solve` re-simulates its plan under any other model.

    Returns
    -------
    Result
        ``method="heuristic"``; the arrays come from `pacing.simulate.simulate`
        of the best plan.  ``nit`` is the number of accepted steps over all
        loops.  ``extras``: the settings, ``best_loop`` (0-based),
        ``loop_times_s``, ``loop_steps``, ``loop_ends`` and ``draws``.
        ``status`` as in `pacing.result.STATUS`: 2 when the initial plan
        already exhausts the rider, 1 if the re-check by `simulate` found
        the plan infeasible.

    Raises
    ------
    InputError
        For bad settings, or an initial plan in which the rider would stop.
    """
    opts = HeuristicOptions.make(options, **values)
    if model is not None and not model.is_report:
        raise InputError(f"the heuristic runs on the report's model only, not on model {model.name!r}; "
                         "pacing.solve re-simulates its plan under that model")
    t0 = time.perf_counter()
    run = distribute_power(course, rider, loops=opts.loops, rng=opts.rng, delta_p_w=opts.delta_p_w,
                           p_down_w=opts.p_down_w, p_init_w=opts.p_init_w, progress=opts.progress)
    extras = {
        "loops": run.loops,
        "seed": opts.rng if isinstance(opts.rng, int) else None,
        "delta_p_w": run.delta_p_w,
        "p_down_w": run.p_down_w,
        "p_init_w": run.p_init_w,
        "cap_w": (1.0 - CAP_FRACTION) * rider.pmax_w,
        "best_loop": run.best_loop,
        "loop_times_s": run.loop_times_s,
        "loop_steps": run.loop_steps,
        "loop_ends": run.loop_ends,
        "draws": run.draws,
        "heuristic_time_s": run.best_time_s,
    }
    plan = simulate(course, rider, run.best_power_w)
    if run.best_loop is None:
        status, message, nit = 2, (f"the initial plan already exhausts the rider (max exertion "
                                   f"{run.initial_max_exertion:.4f}); lower p_init_w or p_down_w"), 0
    else:
        nit = sum(run.loop_steps)
        status, message = 0, (f"best of {run.loops} loop(s): loop index {run.best_loop} (0-based), "
                              f"{run.best_time_s:.1f} s; loops ended by {', '.join(sorted(set(run.loop_ends)))}")
        if not plan.max_exertion <= 1.0:
            status, message = 1, f"re-check by simulate: max exertion {plan.max_exertion:.17g} > 1"
        elif not math.isclose(plan.total_time_s, run.best_time_s, rel_tol=1e-12, abs_tol=1e-9):
            status, message = 1, (f"re-check by simulate: time {plan.total_time_s!r} s differs from the "
                                  f"heuristic's {run.best_time_s!r} s")
    return plan.replace(method="heuristic", success=status == 0, status=status, message=message, nit=nit,
                        wall_time_s=time.perf_counter() - t0, extras=extras)


@dataclass
class HeuristicRun:
    """What `distribute_power` found (the raw output behind `solve`)."""

    best_power_w: np.ndarray
    best_time_s: float
    best_loop: int | None
    loops: int
    delta_p_w: float
    p_down_w: float
    p_init_w: float | str
    loop_times_s: list = field(default_factory=list)
    loop_steps: list = field(default_factory=list)
    loop_ends: list = field(default_factory=list)
    draws: int = 0
    initial_max_exertion: float = 0.0


def initial_plan(course, rider, p_init_w=None, p_down_w=None) -> tuple[np.ndarray, float, float | str]:
    """The MATLAB's ``P(angles < 0) = Pd`` on top of the initial distribution.

    With ``Pd = 0`` a descent too gentle to roll down at 0 W keeps its
    initial power (module docstring, item 3).

    Returns the plan [W], and the resolved Pd and initial power (a float, or
    ``"per-segment"``) for the record.
    """
    n = course.n_segments
    if p_init_w is None:
        p_init_w = rider.cp_w
    p = np.asarray(p_init_w, dtype=float)
    if p.ndim == 0:
        label = float(p)
        p = np.full(n, float(p))
    elif p.shape == (n,):
        label = "per-segment"
        p = p.copy()
    else:
        raise InputError(f"p_init_w has {p.size} values but the course {course.name!r} has {n} segments")
    if p_down_w is None:
        p_down_w = 0.0
    p_down_w = float(p_down_w)
    for name, value in (("p_down_w", np.array([p_down_w])), ("p_init_w", p)):
        bad = ~np.isfinite(value) | (value < 0) | (value >= rider.pmax_w)
        if bad.any():
            i = int(np.argmax(bad))
            where = f" (segment {i + 1})" if value.size > 1 else ""
            raise InputError(f"{name} must be finite, >= 0 and below the maximum power "
                             f"{rider.pmax_w:g} W, got {value[i]!r}{where}")
    down = course.rise_m < 0
    if p_down_w == 0:
        # a rider at 0 W stops where gravity does not beat rolling resistance (item 3)
        down &= rider.crr + course.grade < 0
    p[down] = p_down_w
    return p, p_down_w, label


def _rate(power_w, rider):
    """R(P) [1/s], the expression of `pacing.fatigue.exertion_rate`; inf at P >= Pm."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r = cp3_rate(power_w, rider.pmax_w, rider.cp_w, rider.awc_j)
    return np.where(power_w < rider.pmax_w, r, np.inf)


class _Levels:
    """Powers ``P0, P0 + dP, ...`` per segment with their time, increment, gain and cap flag.

    Column k holds the k-th level of every segment; columns are added by
    doubling when a segment needs one that is not there yet.
    """

    def __init__(self, p0, delta_p_w, course, rider, width=16):
        self.dp = float(delta_p_w)
        self.d = course.distance_m[:, None]
        self.s = course.grade[:, None]
        self.rider = rider
        self.pmax = float(rider.pmax_w)
        self.P = p0[:, None].copy()
        self.t = self.d / rider_speed(self.P, self.s, rider)
        self.width = 1
        self.extend(width)

    def extend(self, width):
        """Have at least `width` levels with gains (and one more time column)."""
        old = self.P.shape[1]
        need = width + 1
        if need <= old:
            return
        cols = [self.P[:, -1]]
        for _ in range(need - old):
            cols.append(cols[-1] + self.dp)  # the steps' own repeated addition
        newP = np.column_stack(cols[1:])
        newt = self.d / rider_speed(newP, self.s, self.rider)
        self.P = np.hstack([self.P, newP])
        self.t = np.hstack([self.t, newt])
        self.width = self.P.shape[1] - 1
        self.g = self.t[:, :-1] - self.t[:, 1:]
        self.x = _rate(self.P, self.rider) * self.t
        # the MATLAB's literal test, evaluated as it is written
        self.cap = (self.P + self.dp) + CAP_FRACTION * self.pmax > self.pmax

    def ensure(self, level):
        """Make level `level` (with its gain) available."""
        if level >= self.width:
            self.extend(max(2 * self.width, level + 1))


def check_work(n_segments: int, loops: int, delta_p_w: float, span_w: float, name: str = "course") -> int:
    """The size of the table of power levels, or `InputError` when the heuristic's work would be unbounded.

    The table holds, for every segment, each power from its initial one
    up to the cap ``0.95 Pm`` in steps of deltaP: at most
    ``segments x ceil(span / deltaP)`` levels, five floats each, and a loop
    accepts at most one step per level.  Both the table and the work of
    all loops (levels x loops) are bounded (`pacing.limits`), before any of
    it is built.

    Parameters
    ----------
    span_w : float
        Cap minus the lowest initial power [W].
    """
    levels = n_segments * max(1, math.ceil(max(span_w, 0.0) / delta_p_w))
    if levels > MAX_HEURISTIC_LEVELS:
        raise InputError(f"heuristic on {name!r}: {levels:,} power levels ({n_segments:,} segments x "
                         f"{span_w:.0f} W / deltaP {delta_p_w:g} W), more than the limit of {MAX_HEURISTIC_LEVELS:,}; "
                         "use a larger --delta-p or longer segments")
    if levels * loops > MAX_HEURISTIC_WORK:
        raise InputError(f"heuristic on {name!r}: {loops:,} loops over {levels:,} power levels, more than the "
                         f"limit of {MAX_HEURISTIC_WORK:,.0f} level-loops; use fewer --loops or a larger --delta-p")
    return levels


def _check_settings(loops, delta_p_w):
    return (check_number(loops, "loops", low=1, integer=True),
            check_number(delta_p_w, "delta_p_w", low=0, low_open=True, unit="W"))


def _progress_bar(iterable, enabled, total):
    if not (enabled and sys.stderr is not None and sys.stderr.isatty()):
        return iterable, None
    from tqdm import tqdm

    bar = tqdm(iterable, total=total, desc="heuristic", unit="loop", file=sys.stderr, leave=False)
    return bar, bar


def distribute_power(course, rider, *, loops=20, rng=None, delta_p_w=10.0, p_down_w=None, p_init_w=None,
                     progress=False, trace=None) -> HeuristicRun:
    """The heuristic's loops, without the `Result` wrapping (see `solve`).

    `trace`, if a list, receives one tuple per draw, ``(loop, segment,
    outcome)`` with the 0-based segment chosen (-1 for none) and outcome
    ``"accept"``, ``"exhaust"`` or ``"none"``; the test against the oracle
    compares these.
    """
    loops, dp = _check_settings(loops, delta_p_w)
    gen = np.random.default_rng(rng)
    p0, p_down_w, p_init_label = initial_plan(course, rider, p_init_w, p_down_w)
    n = course.n_segments
    check_work(n, loops, dp, (1.0 - CAP_FRACTION) * rider.pmax_w - float(p0.min()), name=course.name)
    try:
        levels = _Levels(p0, dp, course, rider)
    except InputError as exc:
        raise InputError(f"heuristic initial plan on {course.name!r}: {exc}") from None

    rows = np.arange(n)
    x0 = levels.x[:, 0].copy()
    e0 = cumulative_exertion(x0)
    run = HeuristicRun(best_power_w=p0.copy(), best_time_s=float(np.sum(levels.t[:, 0])), best_loop=None,
                       loops=loops, delta_p_w=dp, p_down_w=p_down_w, p_init_w=p_init_label,
                       initial_max_exertion=float(e0.max()))
    if not e0.max() <= 1.0:
        return run

    pmax = float(rider.pmax_w)
    g0 = levels.g[:, 0].copy()
    cap0 = levels.cap[:, 0].copy()
    best = math.inf
    buf = np.empty(n)
    cum = np.empty(n)
    iterator, bar = _progress_bar(range(loops), progress, loops)
    for loop in iterator:
        lvl = np.zeros(n, dtype=np.intp)
        power = p0.copy()
        x = x0.copy()
        S = np.cumsum(x)
        allowed = rows.copy()  # segment numbers, in order
        gain = g0.copy()  # gain of allowed[k] at position k
        n_capped = int(cap0.sum())
        steps = since_sync = 0
        end = None
        while end is None:
            m = allowed.size
            if m == 0:
                end = "exhaustion"
                break
            total = _sum(gain)  # np.sum: pairwise, as the oracle's
            if not total > 0:
                end = "zero gain"
                break
            _cumsum(np.divide(gain, total, out=buf[:m]), out=cum[:m])  # np.cumsum: sequential
            r = gen.random()
            run.draws += 1
            k = int(cum[:m].searchsorted(r))  # first k with r <= cumprobs(k)
            # hand-on past capped segments (item 5)
            first_big = k
            chosen = -1
            while k < m:
                i = int(allowed[k])
                if levels.cap[i, lvl[i]]:
                    k += 1
                    continue
                chosen = i
                break
            if k > first_big:
                drop = np.arange(first_big, min(k, m))
                allowed = np.delete(allowed, drop)
                gain = np.delete(gain, drop)
                k = first_big
            if chosen < 0:
                if trace is not None:
                    trace.append((loop, -1, "none"))
                if allowed.size == 0:
                    end = "cap"  # item 6: the MATLAB would loop for ever here
                elif n_capped == n:
                    end = "cap"
                continue
            I = chosen
            L = int(lvl[I]) + 1
            levels.ensure(L)
            delta = levels.x[I, L] - x[I]
            lo = S[:I].min() if I > 0 else 0.0
            if S[I:].max() + delta - min(lo, 0.0) > 1.0:
                # exhausting step: drop I and undo it (the MATLAB's P(I) - deltaP)
                allowed = np.delete(allowed, k)
                gain = np.delete(gain, k)
                power[I] = (power[I] + dp) - dp
                if trace is not None:
                    trace.append((loop, I, "exhaust"))
                if (power[I] + dp) + CAP_FRACTION * pmax > pmax:
                    n_capped += 1  # only if the undo's rounding crossed the cap (item 11)
                if allowed.size == 0:
                    end = "exhaustion"
            else:
                lvl[I] = L
                power[I] = power[I] + dp
                x[I] = levels.x[I, L]
                S[I:] += delta
                gain[k] = levels.g[I, L]
                steps += 1
                since_sync += 1
                if since_sync == _RESYNC:
                    np.cumsum(x, out=S)
                    since_sync = 0
                if trace is not None:
                    trace.append((loop, I, "accept"))
                if levels.cap[I, L]:
                    n_capped += 1
                    if n_capped == n:
                        end = "cap"
        t_loop = float(np.sum(levels.t[rows, lvl]))
        run.loop_times_s.append(t_loop)
        run.loop_steps.append(steps)
        run.loop_ends.append(end)
        if t_loop < best:
            best = t_loop
            run.best_loop = loop
            run.best_time_s = t_loop
            run.best_power_w = power.copy()
        if bar is not None:
            bar.set_postfix(best_s=f"{best:.1f}")
    if bar is not None:
        bar.close()
    return run
