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

How it is fast
--------------
* **Levels.**  A segment's power only ever takes the values
  ``P0_i, P0_i + dP, (P0_i + dP) + dP, ...``, built by the same repeated
  float addition the steps perform.  Their speeds, times ``t``, exertion
  increments ``x = R(P) t`` and gains ``t(P) - t(P + dP)`` are computed once,
  vectorised, in a table (extended by doubling on demand) shared by all
  loops.  A step then updates only segment I: its time, its increment and
  its gain, by table look-up.  The table values are bitwise the numbers the
  oracle computes element by element (numpy's elementwise kernels do not
  depend on the array's shape).
* **O(1) exhaustion test, O(n) update.**  The plan before a step is
  feasible, so a step at I exhausts the rider exactly when a window
  containing I sums above 1.  With ``S_k = x_1 + ... + x_k`` (``S_0 = 0``) and
  the step raising ``x_I`` by ``delta``, that is::

      max_{b >= I} S_b + delta - min(0, min_{a < I} S_a) > 1

  the same test as the MATLAB ``isExhaustion`` (any window sum above 1) and
  as the Lindley recursion ``E_k = max(0, E_{k-1} + x_k) > 1`` of
  `pacing.fatigue`: two numpy reductions instead of the O(n^2) window sums.
  An accepted step shifts ``S[I:]`` by ``delta`` in place; ``S`` is
  recomputed from ``x`` every 256 accepted steps so rounding cannot drift.
* **Draw.**  ``np.sum`` of the allowed gains, ``np.cumsum`` of
  ``gain / sum`` and ``searchsorted``: O(n) numpy per step but computed
  exactly as the oracle computes it, over an array of the allowed segments
  in segment order (removals use ``np.delete``), so that summation order can
  never flip a choice between the two.

Ambiguities of the PDF-extracted MATLAB, and what we chose
----------------------------------------------------------
1. **The lost** ``end``.  As extracted, the tail of ``distribute_power``
   parses with the undo ``P(I) = P(I) - deltaP; t = t_old;`` and the
   best-so-far test inside ``if isempty(allowedPoints)``, so only the very
   last exhausting step would be undone and every other one would keep its
   infeasible power.  The pseudo code 5.1 ("if exhausted ... remove I",
   "if not exhausted set P = P'") settles it: the ``end`` of
   ``if isempty`` was lost, and the undo runs on **every** exhausting step,
   inside ``if isExhaustion``.
2. **Where the best is kept.**  With that ``end`` restored the MATLAB tests
   ``sum(t) < T`` after every exhausting step.  Every accepted step lowers
   the time, so within a loop the last test sees the loop's best plan; we
   compare each loop's **final** plan (strictly lower time wins, so the
   first of equal loops is kept).  This differs from the MATLAB only for a
   loop that ends at the power cap (item 6), whose last steps the MATLAB
   would forget.  (Pseudo code 5.1 resets ``Tbest = inf`` inside the loop
   over ``i``: a typo, the MATLAB sets ``T = inf`` once.)
3. **Pd = 0.**  The MATLAB's ``vel_i`` solves the cubic with ``roots``; at
   zero power the roots are 0 and +-sqrt(...), so on a descent steeper than
   the rolling resistance two are non-negative and it stops with "no unique
   value for v": the MATLAB cannot run ``Pd = 0``.  We use
   `pacing.physics.speed_from_power`, whose positive root at zero power is
   the freewheeling terminal speed, so ``p_down_w = 0`` works.  "Descent"
   is ``angles < 0`` of the MATLAB, a strictly negative rise
   (``course.rise_m < 0``).  On a descent gentler than the rolling
   resistance (``-c_r <= s < 0``) a rider at 0 W stops (the MATLAB would
   get ``v = 0`` and ``t = Inf``); so with ``p_down_w = 0`` such a segment
   keeps its initial power, as a flat would.  (The ecmi2009 proxy has five
   "descents" of 1e-6 m, rounding of its 6-decimal elevations.)  Any
   positive Pd is put on every descent, as in the MATLAB.
4. **The index slip** ``allowedPoints(P2big) = []``.  ``P2big`` holds
   segment *numbers* but is used as *positions* into ``allowedPoints``, so
   it deletes the wrong segments (or fails once a number exceeds the
   remaining length).  The intent is to drop the segments that hit the
   cap; we remove them by value.
5. **The cap and the hand-on.**  The cap is kept literally: a segment is
   too big when ``P(I) + deltaP + 0.05*Pm > Pm``.  A capped segment stays in
   the distribution until it is drawn; when it is drawn the MATLAB's
   ``continue`` hands the *same* draw on to the next allowed segment in
   order (it is not a redraw: ``r <= cumprobs(k) <= cumprobs(k+1)``), and so
   on past further capped ones; every capped segment met is dropped.
6. **"Upper limit reached without exhaustion".**  After a step that does not
   exhaust, a loop also ends when every segment (dropped ones included) is
   at the cap, as in the MATLAB; we record the reason (``loop_ends``) instead
   of printing a warning.  If the cap removals alone empty the allowed set,
   the MATLAB would loop for ever (``sum([])`` draws nothing); we end the
   loop.
7. **A draw above the last cumulative probability.**  ``cumsum(probs)`` can
   end just below 1; a draw ``r`` above it chooses nothing, the MATLAB's
   ``for`` loop falls through with ``I`` left from the previous step and
   ``P`` unchanged, so ``isExhaustion`` is false: the draw is spent, no
   power is added, and the next step draws again.  Same here.
8. **Ties.**  Segment k is chosen by the first ``r <= cumprobs(k)``
   (``searchsorted(..., side="left")``): a draw equal to a cumulative
   probability goes to that segment, and equal cumulative values (a
   zero-gain segment) resolve to the lowest position, i.e. the lowest
   segment number (the allowed set stays in segment order).
9. **Zero-gain segments** have probability 0 and are never drawn; they can
   still receive power through the hand-on of item 5, or from a draw of
   exactly 0.0 (numpy's ``random()`` is on [0, 1), the MATLAB's ``rand`` on
   (0, 1); probability 2**-53).  Gains are positive in exact arithmetic
   (speed increases with power); if rounding makes every allowed gain zero
   the loop ends (the MATLAB would divide 0 by 0 and choose segment 1).
10. **Sums.**  The MATLAB's ``sum`` and ``cumsum`` are numpy's ``np.sum``
    (pairwise) and ``np.cumsum`` (sequential) over the allowed gains in
    segment order, in both implementations.
11. **The undo arithmetic** is kept as the MATLAB's ``P(I) - deltaP`` (not
    a restore of the saved value; the same number whenever the powers are
    exactly representable, e.g. whole watts), with the time restored from
    ``t_old``.
12. **Randomness.**  ``rand('state', seed)`` once before the loops becomes
    one `numpy.random.Generator` stream (``rng``: int, Generator or None,
    via `numpy.random.default_rng`), one ``random()`` per draw, shared by
    all loops in order.  The MATLAB's own numbers cannot be reproduced.
13. **Others.**  ``isExhaustion`` hard-codes ``KR = 1.243e4``; we use the
    rider's ``awc_j`` (the same number for ``ecmi2009``).  Exhausted means
    a window sum strictly above 1.  An initial plan that already exhausts
    the rider makes the MATLAB undo steps that were never taken; we return
    it as a failed result (status 2) without running any loop.

Defaults and why
----------------
``p_init_w = rider.cp_w``: constant critical power is the report's baseline
(its T_2, 1:29:10); it costs no exertion (R(P0) = 0), so the initial plan is
feasible, and the heuristic only adds power to it.  ``p_down_w = 0`` W:
freewheel on the descents, the report's advice to "use descents to recover
energy"; on the ecmi2009 proxy it gives the fastest 20-loop plans of the
Pd values in ``docs/validation.md`` (0 to 435 W: 5198 to 5330 s), because
the heuristic only adds power and the initial plan is a floor.  (A lower
initial power elsewhere, 300 W, is 12 s faster still but takes three times
as many steps, and is no longer the report's baseline.)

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
from ..fatigue import cumulative_exertion
from ..physics import rider_speed
from ..simulate import simulate

#: the MATLAB's cap: a segment is too big when P + deltaP + CAP_FRACTION Pm > Pm
CAP_FRACTION = 0.05
#: accepted steps between exact recomputations of the prefix sums S
_RESYNC = 256
#: what np.sum and np.cumsum call, without their Python wrappers (same results)
_sum = np.add.reduce
_cumsum = np.add.accumulate


def solve(course, rider, *, loops: int = 20, rng=None, delta_p_w: float = 10.0, p_down_w: float | None = None,
          p_init_w=None, progress: bool = False, model=None):
    """Best of `loops` runs of the report's greedy heuristic.

    Parameters
    ----------
    course : Course
    rider : Rider
    loops : int
        Independent greedy runs on one random stream; the fastest is kept.
    rng : int, numpy.random.Generator or None
        Seed or generator (`numpy.random.default_rng`); never the global state.
    delta_p_w : float
        Power step deltaP [W], > 0.
    p_down_w : float, optional
        Initial power on descending segments Pd [W]; default 0 W (freewheel).
    p_init_w : float or array_like, optional
        Initial power elsewhere [W], one value or one per segment; default
        the critical power ``rider.cp_w``.
    progress : bool
        A tqdm bar over the loops on stderr (only when stderr is a terminal).
    model : pacing.model.Model, optional
        Must be the report's model (the default): the heuristic is the
        report's algorithm on the report's physics and fatigue.  To ride its
        plan under another model, re-simulate ``result.power_w`` there.

    Returns
    -------
    Result
        ``method="heuristic"``; the arrays come from `pacing.simulate.simulate`
        of the best plan.  ``nit`` is the number of accepted steps over all
        loops.  ``extras``: the settings, ``best_loop`` (0-based),
        ``loop_times_s``, ``loop_steps``, ``loop_ends`` and ``draws``.
        ``success`` is False (status 2) when the initial plan already
        exhausts the rider, and (status 1) if the re-check by `simulate`
        found the plan infeasible.

    Raises
    ------
    InputError
        For bad settings, or an initial plan in which the rider would stop.
    """
    from ..model import Model

    t0 = time.perf_counter()
    if model is None:
        model = Model.report()
    elif not model.is_report:
        raise InputError(f"the heuristic runs on the report's model only, not on model {model.name!r}; "
                         "re-simulate its plan under that model instead")
    run = distribute_power(course, rider, loops=loops, rng=rng, delta_p_w=delta_p_w, p_down_w=p_down_w,
                           p_init_w=p_init_w, progress=progress)
    extras = {
        "loops": run.loops,
        "seed": rng if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool) else None,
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
    if extras["seed"] is not None:
        extras["seed"] = int(extras["seed"])
    if run.best_loop is None:
        result = simulate(course, rider, run.best_power_w, model=model, method="heuristic", success=False, status=2,
                          message=(f"the initial plan already exhausts the rider (max exertion "
                                   f"{run.initial_max_exertion:.4f}); lower p_init_w or p_down_w"),
                          nit=0, extras=extras)
    else:
        result = simulate(course, rider, run.best_power_w, model=model, method="heuristic",
                          nit=sum(run.loop_steps), extras=extras)
        ends = sorted(set(run.loop_ends))
        result.message = (f"best of {run.loops} loop(s): loop index {run.best_loop} (0-based), "
                          f"{run.best_time_s:.1f} s; loops ended by {', '.join(ends)}")
        if not result.max_exertion <= 1.0:
            result.success = False
            result.status = 1
            result.message = f"re-check by simulate: max exertion {result.max_exertion:.17g} > 1"
        elif not math.isclose(result.total_time_s, run.best_time_s, rel_tol=1e-12, abs_tol=1e-9):
            result.success = False
            result.status = 1
            result.message = (f"re-check by simulate: time {result.total_time_s!r} s differs from the "
                              f"heuristic's {run.best_time_s!r} s")
        else:
            result.success = True
            result.status = 0
    result.wall_time_s = time.perf_counter() - t0
    return result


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
        down &= rider.crr + course.slope < 0
    p[down] = p_down_w
    return p, p_down_w, label


def _rate(power_w, rider):
    """R(P) [1/s], the expression of `pacing.fatigue.exertion_rate`; inf at P >= Pm."""
    pm, p0, a = rider.pmax_w, rider.cp_w, rider.awc_j
    with np.errstate(divide="ignore", invalid="ignore"):
        r = (pm - p0) * (power_w - p0) / (a * (pm - power_w))
    return np.where(power_w < pm, r, np.inf)


class _Levels:
    """Powers ``P0, P0 + dP, ...`` per segment with their time, increment, gain and cap flag.

    Column k holds the k-th level of every segment; columns are added by
    doubling when a segment needs one that is not there yet.
    """

    def __init__(self, p0, delta_p_w, course, rider, width=16):
        self.dp = float(delta_p_w)
        self.d = course.distance_m[:, None]
        self.s = course.slope[:, None]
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


def _check_settings(loops, delta_p_w):
    if isinstance(loops, bool) or not isinstance(loops, (int, np.integer)) or loops < 1:
        raise InputError(f"loops must be a positive whole number, got {loops!r}")
    try:
        dp = float(delta_p_w)
    except (TypeError, ValueError):
        raise InputError(f"delta_p_w must be a number, got {delta_p_w!r}") from None
    if not (math.isfinite(dp) and dp > 0):
        raise InputError(f"delta_p_w must be finite and positive, got {delta_p_w!r}")
    return int(loops), dp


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
