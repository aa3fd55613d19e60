"""A rider's fatigue parameters from rides: the mean-maximal power curve and its critical-power fit.

The **mean-maximal power** (MMP) of a duration d is the highest mean power
over any d seconds of the rides.  A rider who went all out for d seconds
lies on the three-parameter critical-power curve of the report (Morton
1996), which at constant power exhausts the rider after

    t(P) = A (Pm - P) / ((Pm - P0)(P - P0)),   i.e.   P(d) = P0 + A / (d + tau),

with ``tau = A / (Pm - P0)`` [s] (`pacing.fatigue.cp3_rate` is ``1 / t``).
Every other effort lies below it.  So the MMP is a *lower bound* on the
curve, and `fit_cp3` fits the lowest curve of the family that lies on or
above every MMP point between `min_duration_s` and `max_duration_s`: it
minimises the mean relative gap ``(P(d) - MMP(d)) / MMP(d)`` over the
durations (log-spaced, so every decade of duration counts alike) subject
to ``P(d) >= MMP(d)``.  For a fixed tau the curve is linear in P0 and A, so
that is a linear program in two unknowns, solved exactly at the vertices of
its feasible polygon (`_envelope_lp`); tau is found by a search over its
logarithm.  The curve touches the MMP where the rider
was all out (the *contacts*); with maximal efforts of three or more
durations it is the rider's curve exactly.

W'bal's critical power and W' (Skiba 2012) are the two-parameter curve
``P(d) = CP + W' / d`` (tau = 0), fitted the same way over 2-20 min, the
range of the classical critical-power tests (Jones et al. 2010); it is
the large-d limit of the three-parameter curve, so its CP lies a little
above P0 and its W' a little below A.

**Uncertainty.**  Which efforts were all out decides the fit, so the
spread is that of refits with each contact left out (with the durations
within 25 % of it, the same effort), and with each ride left out when
there are several: a jackknife over the efforts.  A fit with few contacts
moves when one goes; one with many does not.

**Honesty.**  A profile from rides that held nothing back is a lower
bound: CP is at least what it says.  The notes say how many contacts the
fit has and where; the figure shows them.

Power is resampled to 1 s (linear between samples); a gap longer than
`max_gap_s` (a pause, a stop of the record) counts as 0 W, never as the
power before it; missing values are 0 W.

References
----------
.. [1] R. H. Morton, "A 3-parameter critical power model", Ergonomics 39,
   611-619, 1996.
.. [2] P. F. Skiba, W. Chidnok, A. Vanhatalo and A. M. Jones, "Modeling the
   expenditure and reconstitution of work capacity above critical power",
   Med. Sci. Sports Exerc. 44, 1526-1532, 2012.
.. [3] A. M. Jones, A. Vanhatalo, M. Burnley, R. H. Morton and D. C. Poole,
   "Critical power: implications for determination of VO2max and exercise
   tolerance", Med. Sci. Sports Exerc. 42, 1876-1890, 2010.
.. [4] ECMI Modelling Week 2009, group 10, eq. (11).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError
from .options import Options, option

#: Durations of the MMP curve per decade of duration.
PER_DECADE = 24
#: Range of tau searched [s].
TAU_RANGE_S = (0.5, 600.0)
#: A duration whose MMP is within this share of the fitted curve is a contact (an all-out effort).
CONTACT_GAP = 0.005
#: Durations within this factor of a contact belong to the same effort (left out with it).
SAME_EFFORT = 1.25
#: CP rests on all-out efforts; without one at least this long [s] it is an extrapolation of shorter ones
#: (the classical tests ride 3-20 min, Jones et al. 2010).
CP_EFFORT_S = 720.0
#: Pm is the curve at zero duration; without a contact at most this short [s] it is an extrapolation.
PM_EFFORT_S = 15.0


@dataclass(frozen=True)
class ProfileOptions(Options):
    """Which durations the fits use (`fit_profile`)."""

    label = "profile option"

    min_duration_s: float = option(5.0, "shortest duration of the three-parameter fit (shorter is spikes)",
                                   unit="s", low=1.0, high=600.0, flag="--min-duration")
    max_duration_s: float = option(2400.0, "longest duration of the three-parameter fit", unit="s", low=10.0,
                                   high=36_000.0, flag="--max-duration")
    wbal_min_s: float = option(120.0, "shortest duration of W'bal's two-parameter fit", unit="s", low=10.0,
                               high=3600.0, flag="--wbal-min")
    wbal_max_s: float = option(1200.0, "longest duration of W'bal's two-parameter fit", unit="s", low=30.0,
                               high=36_000.0, flag="--wbal-max")
    max_gap_s: float = option(10.0, "a longer step between samples counts as 0 W (a pause)", unit="s", low=1.0,
                              high=600.0, flag="--max-gap")

    def _check(self):
        if not self.min_duration_s < self.max_duration_s:
            raise InputError(f"profile option min_duration_s = {self.min_duration_s:g} must be below "
                             f"max_duration_s = {self.max_duration_s:g}")
        if not self.wbal_min_s < self.wbal_max_s:
            raise InputError(f"profile option wbal_min_s = {self.wbal_min_s:g} must be below "
                             f"wbal_max_s = {self.wbal_max_s:g}")


# -- the mean-maximal power curve ------------------------------------------------------------
def power_per_second(ride, max_gap_s: float) -> np.ndarray:
    """The ride's power on a 1 s grid [W] (module doc: linear, gaps and missing values 0 W)."""
    t = np.asarray(ride["time_s"], dtype=float)
    p = np.asarray(ride["power_w"], dtype=float)
    p = np.where(np.isfinite(p), np.maximum(p, 0.0), 0.0)
    if len(t) < 2 or not (np.diff(t) >= 0).all():
        raise InputError(f"{_name(ride)}: a ride for a profile needs times that never run backwards")
    grid = np.arange(0.0, t[-1] - t[0] + 1.0) + t[0]
    out = np.interp(grid, t, p)
    gaps = np.flatnonzero(np.diff(t) > max_gap_s)
    for i in gaps:  # inside a pause nothing was ridden
        out[(grid > t[i]) & (grid < t[i + 1])] = 0.0
    return out


def _name(ride) -> str:
    from .ride import ride_name

    return Path(ride_name(ride)).name


def durations_s(lo: float, hi: float) -> np.ndarray:
    """Whole seconds from `lo` to `hi`, `PER_DECADE` per decade (log-spaced)."""
    n = max(2, int(math.ceil(PER_DECADE * math.log10(hi / lo))) + 1)
    return np.unique(np.round(np.geomspace(lo, hi, n))).astype(int)


def mean_maximal_power(rides, durations, max_gap_s: float = 10.0) -> pd.DataFrame:
    """The highest mean power of each duration over all `rides`, and where it was ridden.

    Returns
    -------
    pandas.DataFrame
        ``duration_s``, ``power_w`` [W], ``ride`` (its name), ``start_s``
        [s into that ride]; durations longer than every ride are left out.
    """
    rows = []
    series = [(power_per_second(r, max_gap_s), _name(r)) for r in rides]
    for d in durations:
        best = (-1.0, "", 0.0)
        for p, name in series:
            if len(p) < d:
                continue
            cs = np.concatenate([[0.0], np.cumsum(p)])
            means = (cs[d:] - cs[:-d]) / d
            i = int(np.argmax(means))
            if means[i] > best[0]:
                best = (float(means[i]), name, float(i))
        if best[0] >= 0:
            rows.append({"duration_s": int(d), "power_w": best[0], "ride": best[1], "start_s": best[2]})
    import pandas as pd  # on demand: the command line imports this module for every command

    return pd.DataFrame(rows, columns=["duration_s", "power_w", "ride", "start_s"])


# -- envelope fits -------------------------------------------------------------------------
def _envelope_lp(d, mmp, tau):
    """The lowest ``P0 + A / (d + tau)`` above every (d, mmp): (P0, A, mean relative gap), or None.

    A linear program in two unknowns: minimise ``sum (P0 + A g_j) / M_j``
    subject to ``P0 + A g_j >= M_j``, ``P0, A >= 0`` (g_j = 1 / (d_j + tau)).
    For a given A the lowest feasible P0 is ``max(0, max_j (M_j - A g_j))``,
    the upper envelope of the constraint lines, so the objective is convex
    and piecewise linear in A, least at a corner of that envelope (or at
    A = 0, or where the envelope reaches 0).  The corners come from the
    monotone convex-hull scan over the lines; evaluating the objective there
    is exact.
    """
    g = 1.0 / (d + tau)
    c0, c1 = np.sum(1.0 / mmp), np.sum(g / mmp)
    candidates = np.concatenate([[0.0], _envelope_corners(mmp, g), [np.max(mmp / g)]])
    candidates = candidates[np.isfinite(candidates) & (candidates >= 0)]
    p0 = np.maximum(0.0, np.max(mmp[None, :] - candidates[:, None] * g[None, :], axis=1))
    k = int(np.argmin(c0 * p0 + c1 * candidates))
    a = float(candidates[k])
    return float(p0[k]), a, float(np.mean((p0[k] + a * g - mmp) / mmp))


def _envelope_corners(m, g) -> np.ndarray:
    """Abscissae where the upper envelope of the lines ``m_j - g_j A`` changes line."""
    order = np.argsort(-g, kind="stable")  # slopes -g increasing
    hull: list[int] = []

    def cross(i, j):
        return (m[i] - m[j]) / (g[i] - g[j])

    for j in order:
        if hull and g[hull[-1]] == g[j]:
            if m[j] <= m[hull[-1]]:
                continue
            hull.pop()
        while len(hull) >= 2 and cross(hull[-2], j) <= cross(hull[-2], hull[-1]):
            hull.pop()
        hull.append(int(j))
    return np.array([cross(a, b) for a, b in zip(hull[:-1], hull[1:])], dtype=float)


def fit_cp3(d, mmp) -> tuple[float, float, float]:
    """P0 [W], A [J] and Pm [W] of the lowest three-parameter curve above the MMP (module doc)."""
    from scipy.optimize import minimize_scalar

    d, mmp = np.asarray(d, dtype=float), np.asarray(mmp, dtype=float)
    if len(d) < 3:
        raise InputError("a three-parameter fit needs the MMP of at least 3 durations")

    def gap(log_tau):
        fit = _envelope_lp(d, mmp, math.exp(log_tau))
        return np.inf if fit is None else fit[2]

    grid = np.linspace(*np.log(TAU_RANGE_S), 60)
    values = [gap(x) for x in grid]
    k = int(np.argmin(values))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    best = minimize_scalar(gap, bounds=(lo, hi), method="bounded", options={"xatol": 1e-6})
    log_tau = best.x if best.fun <= values[k] else grid[k]
    tau = math.exp(log_tau)
    p0, a, _ = _envelope_lp(d, mmp, tau)
    return p0, a, p0 + a / tau


def fit_cp2(d, mmp) -> tuple[float, float]:
    """CP [W] and W' [J] of the lowest two-parameter curve ``CP + W' / d`` above the MMP."""
    d, mmp = np.asarray(d, dtype=float), np.asarray(mmp, dtype=float)
    if len(d) < 2:
        raise InputError("a two-parameter fit needs the MMP of at least 2 durations")
    fit = _envelope_lp(d, mmp, 0.0)
    if fit is None:
        raise InputError("no two-parameter curve lies above this MMP")
    return fit[0], fit[1]


def cp3_power(d, p0, a, pm):
    """``P(d) = P0 + A / (d + A / (Pm - P0))`` [W]: the power that exhausts in d seconds."""
    return p0 + a / (np.asarray(d, dtype=float) + a / (pm - p0))


def _contacts(d, mmp, curve) -> np.ndarray:
    """Indices of the durations where the curve touches the MMP, one per effort (the closest of neighbours)."""
    gap = (curve - mmp) / mmp
    touching = np.flatnonzero(gap <= CONTACT_GAP)
    efforts = []
    for i in touching:
        if efforts and d[i] <= d[efforts[-1][0]] * SAME_EFFORT:
            efforts[-1].append(i)
        else:
            efforts.append([i])
    return np.array([min(e, key=lambda i: gap[i]) for e in efforts], dtype=int)


def _leave_out(d, mmp, fit, contacts):
    """Refits with each contact effort (and each ride, if several) left out."""
    out = []
    for c in contacts:
        keep = (d < d[c] / SAME_EFFORT) | (d > d[c] * SAME_EFFORT)
        if keep.sum() >= 3:
            try:
                out.append(fit(d[keep], mmp[keep]))
            except InputError:
                pass
    return out


@dataclass(frozen=True)
class Fit:
    """One envelope fit: values, contacts and the leave-one-effort-out spread.

    Attributes
    ----------
    values : tuple of float
        (P0 [W], A [J], Pm [W]) or (CP [W], W' [J]).
    low, high, se : tuple of float
        Range and jackknife standard error of the leave-one-out refits
        (NaN where there were none).
    contacts : tuple of int
        Durations [s] where the curve touches the MMP.
    durations : tuple of int
        Durations [s] the fit used.
    """

    values: tuple
    low: tuple
    high: tuple
    se: tuple
    contacts: tuple
    durations: tuple
    refits: tuple = field(default=())


def _fit_with_spread(frame, lo, hi, fit, curve) -> Fit:
    sel = frame[(frame.duration_s >= lo) & (frame.duration_s <= hi)]
    d, mmp = sel.duration_s.to_numpy(float), sel.power_w.to_numpy(float)
    values = fit(d, mmp)
    contacts = _contacts(d, mmp, curve(d, *values))
    refits = _leave_out(d, mmp, fit, contacts)
    rides = sel.ride.unique()
    if len(rides) > 1:
        for name in rides:
            keep = sel.ride.to_numpy() != name
            if keep.sum() >= 3:
                refits.append(fit(d[keep], mmp[keep]))
    if refits:
        arr = np.array(refits)
        k = len(arr)
        low, high = tuple(arr.min(axis=0)), tuple(arr.max(axis=0))
        se = tuple(np.sqrt((k - 1) / k * ((arr - arr.mean(axis=0)) ** 2).sum(axis=0)))
    else:
        low = high = se = tuple(float("nan") for _ in values)
    return Fit(values=tuple(float(v) for v in values), low=low, high=high, se=se,
               contacts=tuple(int(d[c]) for c in contacts), durations=tuple(int(x) for x in d),
               refits=tuple(tuple(r) for r in refits))


def _cp2_curve(d, cp, w):
    return cp + w / np.asarray(d, dtype=float)


# -- the profile -------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Profile:
    """A rider's fatigue parameters fitted to the MMP of some rides.

    Attributes
    ----------
    mmp : pandas.DataFrame
        The MMP curve (`mean_maximal_power`).
    cp3 : Fit
        P0, A, Pm of the three-parameter model.
    cp2 : Fit or None
        W'bal's CP and W' (None when the rides are shorter than its range).
    rides : tuple of str
    notes : tuple of str
    """

    mmp: pd.DataFrame
    cp3: Fit
    cp2: Fit | None
    rides: tuple
    notes: tuple = field(default=())

    @property
    def cp_w(self) -> float:
        return self.cp3.values[0]

    @property
    def awc_j(self) -> float:
        return self.cp3.values[1]

    @property
    def pmax_w(self) -> float:
        return self.cp3.values[2]

    def rider(self, base=None, name: str = "profile", wbal: bool = False):
        """`base` (a rider, preset or file) with the fitted P0, A and Pm, or W'bal's CP and W'."""
        from .rider import resolve_rider

        base = resolve_rider(base)
        cp, awc = (self.cp2.values if wbal and self.cp2 is not None else (self.cp_w, self.awc_j))
        pmax = max(self.pmax_w, 1.01 * cp)
        return base.replace(cp_w=round(cp, 1), awc_j=float(round(awc)), pmax_w=round(pmax, 1), name=name)

    def summary(self) -> dict:
        def fit_dict(f, names):
            if f is None:
                return None
            return {**{n: v for n, v in zip(names, f.values)},
                    **{f"{n}_low": _num(v) for n, v in zip(names, f.low)},
                    **{f"{n}_high": _num(v) for n, v in zip(names, f.high)},
                    **{f"{n}_se": _num(v) for n, v in zip(names, f.se)},
                    "contacts_s": list(f.contacts), "durations_s": [f.durations[0], f.durations[-1]]}

        return {"rides": list(self.rides),
                "cp3": fit_dict(self.cp3, ("cp_w", "awc_j", "pmax_w")),
                "wbal": fit_dict(self.cp2, ("cp_w", "awc_j")),
                "mmp": self.mmp.to_dict("records"), "notes": list(self.notes)}

    def to_text(self) -> str:
        f = self.cp3

        def rng(i, fmt, scale=1.0):
            if not math.isfinite(f.se[i]):
                return ""
            return f" ({f.low[i] / scale:{fmt}}-{f.high[i] / scale:{fmt}} with one effort left out)"

        lines = [f"rides       {', '.join(self.rides)}",
                 f"CP (P0)     {self.cp_w:.0f} W{rng(0, '.0f')}",
                 f"W' (A)      {self.awc_j / 1000:.1f} kJ{rng(1, '.1f', 1000.0)}",
                 f"Pm          {self.pmax_w:.0f} W{rng(2, '.0f')}",
                 f"contacts    {', '.join(_dur(c) for c in f.contacts)} (all-out efforts the curve touches)"]
        if self.cp2 is not None:
            c = self.cp2
            lines.append(f"W'bal       CP {c.values[0]:.0f} W, W' {c.values[1] / 1000:.1f} kJ (two-parameter, "
                         f"{_dur(c.durations[0])}-{_dur(c.durations[-1])}; contacts "
                         f"{', '.join(_dur(x) for x in c.contacts)})")
        lines += [f"note        {n}" for n in self.notes]
        return "\n".join(lines)


def _num(v):
    return None if not math.isfinite(v) else float(v)


def _dur(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s} s" if s < 120 else (f"{s / 60:.0f} min" if s % 60 == 0 or s < 3600 else f"{s / 3600:.1f} h")


def fit_profile(rides, options: ProfileOptions | dict | None = None, **fields) -> Profile:
    """The three-parameter and W'bal fits of the MMP of `rides` (module doc).

    Parameters
    ----------
    rides : sequence of pandas.DataFrame or path
        Rides with ``time_s`` and ``power_w`` (`pacing.ride.read_ride`).
    options : ProfileOptions or mapping, optional

    Raises
    ------
    InputError
        No ride, or rides too short for three durations of the fit.
    """
    from .ride import as_ride

    opts = ProfileOptions.make(options, **fields)
    rides = [as_ride(r) for r in rides]
    if not rides:
        raise InputError("a profile needs at least one ride")
    longest = max(float(np.asarray(r["time_s"])[-1] - np.asarray(r["time_s"])[0]) for r in rides)
    hi = min(opts.max_duration_s, longest)
    if hi <= opts.min_duration_s:
        raise InputError(f"the rides are {longest:.0f} s long, not longer than the shortest duration "
                         f"{opts.min_duration_s:g} s")
    durations = np.union1d(durations_s(opts.min_duration_s, hi),
                           durations_s(opts.wbal_min_s, min(opts.wbal_max_s, longest))
                           if longest > opts.wbal_min_s else [])
    frame = mean_maximal_power(rides, durations.astype(int), opts.max_gap_s)
    notes = []
    cp3 = _fit_with_spread(frame, opts.min_duration_s, hi, fit_cp3, cp3_power)
    cp2 = None
    if longest >= 2 * opts.wbal_min_s:
        cp2 = _fit_with_spread(frame, opts.wbal_min_s, min(opts.wbal_max_s, longest), fit_cp2, _cp2_curve)
    else:
        notes.append(f"the rides are shorter than {2 * opts.wbal_min_s:g} s: no W'bal fit")
    if len(cp3.contacts) < 3:
        notes.append(f"the curve touches the MMP at {len(cp3.contacts)} duration(s) only: fewer all-out efforts "
                     "than unknowns, so one more effort would move the fit")
    longest_contact, shortest_contact = max(cp3.contacts), min(cp3.contacts)
    if longest_contact < CP_EFFORT_S:
        notes.append(f"CP rests on all-out efforts of at most {_dur(longest_contact)}: the longer ones in the rides "
                     f"were not all out, so CP extrapolates them (an all-out effort of 12-20 min would fix it)")
    if shortest_contact > PM_EFFORT_S:
        notes.append(f"Pm extrapolates the curve below {_dur(shortest_contact)}, the shortest all-out effort")
    notes.append("the curve is a lower bound where it touches the rides; efforts that were not all out lie below it")
    return Profile(mmp=frame, cp3=cp3, cp2=cp2, rides=tuple(_name(r) for r in rides), notes=tuple(notes))
