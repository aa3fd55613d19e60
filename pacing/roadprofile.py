"""The road profile behind a noisy elevation record: a robust trend filter with road-design bounds.

Roads are built as straight grades joined by vertical curves: the grade
is bounded, and it changes gradually, by at most 1 % over K metres of road
(K, the vertical-curve parameter of road design [1]_, is 2-4 m on a
mountain road designed for 30-40 km/h and 20 m or more on a main road).
Grades above 12-16 % are outside the design standards for all but short
pitches of minor roads [1]_.  A recorded elevation is such a profile plus
what the recorder adds: wander and drift of a GPS or barometric
altimeter, steps where it re-calibrates, spikes, multipath of tens of
metres in a gorge, gaps.

`road_profile` finds the profile h on a grid of `STEP_M` metres of
distance as the solution of a linear program:

    minimise   sum_i w_i |z_i - h(s_i)|                     misfit (robust: L1)
             + lam sum_j |g_(j+1) - g_j|                    grade breaks (L1 trend filter [2]_)
             + mu dx sum_j max(0, |g_j| - steep_grade)      steep grades need evidence
    subject to |g_j| <= max_grade,  |g_(j+1) - g_j| <= dx / (100 K)

with g_j the grade of grid step j, and w_i the distance each sample
stands for (so that a 1 Hz record and a route with a point every 50 m
weigh alike).  What each term does:

* the L1 misfit is a median, not a mean: a spike, a dip or a step moves
  the profile only as far as it is consistent, and samples without an
  elevation (dropouts) leave the profile to the road's own shape;
* the L1 penalty on grade breaks gives straight grades with few breaks,
  the shape of a road, not the rounded one of a low-pass filter.  An
  undulation of wavelength W costs ``16 A / W`` of grade breaks and saves
  ``2 A W / pi`` of misfit, so the filter follows undulations longer than
  ``W = sqrt(8 pi lam)``, whatever their height: ``lam = smooth_m^2 / (8 pi)``;
* beyond `steep_grade` a grade costs `steep_cost_m` metres of misfit per
  metre of road and unit of grade: the profile is steeper than that only
  where the record insists over a long enough stretch (a real wall does,
  a barometer step or a multipath dip does not);
* the hard bounds: no grade beyond `max_grade`, no grade break sharper
  than a vertical curve of K metres per percent.

The noise is not the same everywhere: a phone in a gorge or under trees
wanders by tens of metres while the same phone on an open climb is
right to a metre.  So the program is solved twice (iteratively reweighted
least absolute deviations):

1. as the profile of a road with gentle vertical curves (`DETECTOR`:
   undulations under 200 m out, K = 20 m, a main road's): wherever the
   record wiggles faster than any such road (multipath, wander), its
   samples lie far from that profile, while a real climb or wall, however
   steep, is followed;
2. the local noise scale sigma is the running median of those distances
   over `NOISE_WINDOW_M` (a median: a single real hairpin or wall does
   not count, only a record that stays off the road), and each sample's
   weight is multiplied by ``min(1, (NOISE_FLOOR_M / sigma)^2)``, its
   inverse variance; the program is solved again with the requested
   bounds.  Where the record is as good as a barometer nothing changes;
   where it wanders by 10 m, its samples count a hundred times less and
   the road's shape decides.

Before the program, a recording's altimeter steps go (`altimeter_steps`):
a barometric altimeter that re-calibrates jumps by metres between two
samples a second apart, a change of elevation no road has over the few
metres ridden in that second.  A step is a change between consecutive
samples at most `STEP_DT_S` apart that departs from the local grade (the
running median of the record's grades over `STEP_TREND_M`) by more than
``STEP_GRADE * ds + STEP_TOLERANCE_M``, and that is alone: no other such
change within `STEP_ALONE_M`.  The samples after it are moved back by its
departure, so the record keeps the road's grade across it.  The L1 misfit
alone would follow a step that persists: it is a level change, and the
profile has to climb it somewhere.  A stretch of many such changes is not
a step but noise (multipath in a gorge), and is left to the reweighting.

The program is solved by an interior-point method whose every step is one
banded Cholesky factorisation (`pacing.banded_lp`), so its work and memory
grow linearly with the length.  A course up to `BLOCK_M` (500 km) and
`BLOCK_SAMPLES` is one program, and the profile the optimum of the whole
course.  A longer or denser one is solved in blocks of that size with
`OVERLAP_M` of look-ahead, each block starting from the height and grade
where the one before ended, so that the memory stays that of one block.
Where the optimum is not unique, the profile is the centre of the optimal
set, not one of its corners.

References
----------
.. [1] AASHTO, "A Policy on Geometric Design of Highways and Streets"
   (the "Green Book"), 7th ed., 2018: section 3.4.6 (vertical curves,
   K = L / A) and the maximum grades of chapters 5-8.
.. [2] S.-J. Kim, K. Koh, S. Boyd and D. Gorinevsky, "l1 trend filtering",
   SIAM Review 51(2), 339-360, 2009.
.. [3] P. J. Huber and E. M. Ronchetti, "Robust Statistics", 2nd ed.,
   Wiley, 2009 (least absolute deviations, iterative reweighting,
   the median absolute deviation as a scale).
"""
from __future__ import annotations

import math

import numpy as np

from .errors import InputError

#: The grade-break weight when no smoothing is asked for [m^2]: `trend_weight` of 1 m, a tenth of the grid, so that
#: it takes out no undulation the grid can hold, and only where no sample decides makes the profile the straightest.
#: (Smaller weights put the program's costs ten orders of magnitude apart, more than the interior point resolves.)
TIE_BREAK = 1.0 / (8.0 * math.pi)
#: Spacing of the profile's grid [m].
STEP_M = 10.0
#: Length of one program [m], its most samples, and its look-ahead into the next [m]: a course up to 500 km (or
#: 200,000 samples, 55 h at 1 Hz) is one program; beyond, the memory stays that of one block (about 1 kB a grid node
#: and 400 bytes a sample).
BLOCK_M = 500_000.0
BLOCK_SAMPLES = 200_000
OVERLAP_M = 2_000.0
#: How closely a block keeps the first two heights the one before left it [m].
FIXED_M = 1e-6
#: A stretch this long without an elevation is a gap [m]: each side is profiled apart, and the gap is the straight
#: line between them (a block's program, which only sees its look-ahead, would carry the last grade on into it).
GAP_M = OVERLAP_M / 2
#: Grades beyond this need evidence [-]: the upper end of the design standards for public roads.
STEEP_GRADE = 0.15
#: What a grade beyond `STEEP_GRADE` costs [m of misfit per m of road and unit of grade].
STEEP_COST_M = 50.0
#: The profile against which the noise is measured (pass 1): gentle vertical curves (K = 20 m per %, a main
#: road's), no undulation under 200 m.  A record that wiggles faster than that is not a road.
DETECTOR = {"smooth_m": 200.0, "max_grade": 0.25, "curve_m": 20.0}
#: That profile's grid [m], and the cells whose samples it fits by their median: a road that gentle needs no finer
#: grid, and the program is a tenth of the final one's size.
DETECTOR_STEP_M = 25.0
#: An altimeter step (`altimeter_steps`): a change between samples at most this far apart in time [s] ...
STEP_DT_S = 5.0
#: ... departing from the local grade (a running median over this much road [m]) ...
STEP_TREND_M = 200.0
#: ... by more than this grade [-] times the distance plus this height [m] ...
STEP_GRADE = 0.15
STEP_TOLERANCE_M = 1.0
#: ... with no other such change within this distance [m].
STEP_ALONE_M = 500.0
#: Values a running median takes at a time (8 MB).
MEDIAN_CHUNK = 1 << 20
#: Running median of the distance to that profile over this much road [m] ...
NOISE_WINDOW_M = 1000.0
#: ... and the noise scale below which a sample keeps its full weight [m].
NOISE_FLOOR_M = 1.0


def trend_weight(smooth_m: float) -> float:
    """The weight lam [m^2] of the grade-break penalty that takes out undulations shorter than `smooth_m` [m]."""
    return smooth_m * smooth_m / (8.0 * math.pi)


def sample_weights(s_m) -> np.ndarray:
    """The distance [m] each sample stands for: half the gaps to its neighbours (at least 0.1 m)."""
    s = np.asarray(s_m, dtype=float)
    if len(s) < 2:
        return np.ones(len(s))
    gaps = np.diff(s)
    w = np.empty(len(s))
    w[0], w[-1] = gaps[0] / 2, gaps[-1] / 2
    w[1:-1] = (gaps[:-1] + gaps[1:]) / 2
    return np.maximum(w, 0.1)


def running_median(x, size: int) -> np.ndarray:
    """The median of each `size` (odd) neighbours of `x`, the ends repeated beyond it.

    That is ``scipy.ndimage.median_filter(x, size, mode="nearest")``, in
    numpy over windows of `MEDIAN_CHUNK` values at a time (bounded memory),
    without importing scipy.ndimage for one filter.
    """
    x = np.asarray(x, dtype=float)
    half = size // 2
    windows = np.lib.stride_tricks.sliding_window_view(np.concatenate([np.full(half, x[0]), x, np.full(half, x[-1])]),
                                                       size)
    out = np.empty(len(x))
    rows = max(1, MEDIAN_CHUNK // size)
    for a in range(0, len(x), rows):
        out[a:a + rows] = np.median(windows[a:a + rows], axis=1)
    return out


def altimeter_steps(s_m, z_m, t_s) -> tuple[np.ndarray, np.ndarray]:
    """The record without its altimeter steps (module doc), and the height of each step removed [m].

    Parameters
    ----------
    s_m, z_m, t_s : array_like
        Distance [m] (non-decreasing), elevation [m] (NaN where missing)
        and time [s] (NaN where missing) of each sample.

    Returns
    -------
    z_m : numpy.ndarray
        The elevations, each sample after a step moved back by it.
    steps_m : numpy.ndarray
        The departure of each step from the local grade [m], in order.
    """
    s, z, t = (np.asarray(a, dtype=float) for a in (s_m, z_m, t_s))
    known = np.flatnonzero(np.isfinite(z))
    if len(known) < 3:
        return z.copy(), np.empty(0)
    ds, dz, dt = np.diff(s[known]), np.diff(z[known]), np.diff(t[known])
    grade = dz / np.maximum(ds, 1e-3)
    size = max(3, int(round(STEP_TREND_M / max(float(np.median(ds)), 0.1)))) | 1
    departure = dz - running_median(grade, size) * ds
    sudden = np.abs(departure) > STEP_GRADE * ds + STEP_TOLERANCE_M
    at = np.flatnonzero(sudden)
    where = s[known][at]
    neighbours = np.searchsorted(where, where + STEP_ALONE_M, "right") - np.searchsorted(where, where - STEP_ALONE_M)
    step = at[(neighbours == 1) & (dt[at] <= STEP_DT_S)]  # NaN times are never <= : a route has no steps
    shift = np.zeros(len(ds))
    shift[step] = departure[step]
    out = z.copy()
    out[known[1:]] -= np.cumsum(shift)
    return out, departure[step]


def road_profile(s_m, z_m, *, smooth_m: float, max_grade: float | None, curve_m: float | None,
                 steep_grade: float | None = STEEP_GRADE, steep_cost_m: float = STEEP_COST_M,
                 adaptive: bool = True, weights=None, name: str = "course") -> tuple[np.ndarray, np.ndarray, dict]:
    """The road profile on a grid of `STEP_M` metres (see the module doc).

    Parameters
    ----------
    s_m : array_like
        Distance of each sample [m], non-decreasing, from 0.
    z_m : array_like
        Recorded elevation of each sample [m]; NaN where missing.
    smooth_m : float
        Undulations shorter than this are taken out [m] (0: only the
        tie-break `TIE_BREAK`, which takes out none the grid can hold; the
        bounds and the samples shape the profile).
    max_grade : float or None
        Largest grade of the profile [-] (None or 0: unbounded).
    curve_m : float or None
        Road design's K [m per % of grade change] (None or 0: unbounded).
    steep_grade, steep_cost_m : float
        Grades beyond `steep_grade` [-] cost `steep_cost_m` (None: free).
    adaptive : bool
        Weigh each sample by the local noise scale (pass 1 and 2 of the
        module doc); False: one pass, every sample by its distance.
    weights : array_like, optional
        Weight of each sample (default `sample_weights`).
    name : str
        Named in errors.

    Returns
    -------
    grid_m, h_m : numpy.ndarray
        The grid [m], from 0 to the last sample, and the profile on it [m].
    info : dict
        ``noise_m``: the local noise scale on the grid [m] (NaN without
        `adaptive`); ``down_weighted``: the share of samples whose weight
        the noise scale lowered.

    Raises
    ------
    InputError
        No sample with an elevation, or a program that does not converge.
    """
    s = np.asarray(s_m, dtype=float)
    z = np.asarray(z_m, dtype=float)
    known = np.isfinite(z)
    if not known.any():
        raise InputError(f"{name}: no point has an elevation; a course needs elevations")
    length = float(s[-1])
    m = max(2, int(math.ceil(length / STEP_M)))
    grid = np.linspace(0.0, length, m + 1)
    options = dict(smooth_m=smooth_m, max_grade=max_grade, curve_m=curve_m, steep_grade=steep_grade,
                   steep_cost_m=steep_cost_m, adaptive=adaptive, name=name)
    gaps = np.flatnonzero(np.diff(s[known]) > GAP_M)
    if gaps.size:
        return grid, *_across_gaps(grid, s[known], z[known], None if weights is None
                                   else np.asarray(weights, dtype=float)[known], gaps, options)
    w = sample_weights(s) if weights is None else np.asarray(weights, dtype=float)
    info = {"noise_m": np.full(m + 1, np.nan), "down_weighted": 0.0}
    try:
        if adaptive:
            sigma = noise_scale(grid, detector_profile(grid, s[known], z[known], w[known]), s[known], z[known])
            factor = np.minimum(1.0, (NOISE_FLOOR_M / np.interp(s[known], grid, sigma)) ** 2)
            w = w.copy()
            w[known] *= factor
            info = {"noise_m": sigma, "down_weighted": float(np.mean(factor < 0.99))}
        steep = (steep_grade, steep_cost_m) if steep_grade else None
        _, h = _profile(grid, s[known], z[known], w[known], smooth_m=smooth_m, max_grade=max_grade,
                        curve_m=curve_m, steep=steep)
    except RuntimeError as exc:  # not seen on any record; savgol is the cleaning without a program
        raise InputError(f"{name}: the road profile's linear program failed ({exc}); --elevation savgol cleans "
                         "without it") from None
    return grid, h, info


def _across_gaps(grid, s, z, w, gaps, options):
    """The profile of each stretch between gaps (`road_profile` on it), joined by straight lines across the gaps."""
    at, height, noise, down, n = [], [], [], 0.0, len(s)
    for a, b in zip(np.r_[0, gaps + 1], np.r_[gaps + 1, n]):
        if b - a == 1:  # a lone sample between two gaps
            at.append(s[a:b]), height.append(z[a:b]), noise.append(np.full(1, np.nan))
            continue
        g, h, info = road_profile(s[a:b] - s[a], z[a:b], weights=None if w is None else w[a:b], **options)
        at.append(g + s[a]), height.append(h), noise.append(info["noise_m"])
        down += info["down_weighted"] * (b - a) / n
    at = np.concatenate(at)
    h = np.interp(grid, at, np.concatenate(height))
    sigma = np.interp(grid, at, np.concatenate(noise))
    return h, {"noise_m": sigma, "down_weighted": down}


def detector_profile(grid, s, z, w) -> np.ndarray:
    """The gentle road of pass 1 (`DETECTOR`) on `grid`: fitted on a `DETECTOR_STEP_M` grid to each cell's median."""
    cells = max(2, int(math.ceil((grid[-1] - grid[0]) / DETECTOR_STEP_M)))
    coarse = np.linspace(grid[0], grid[-1], cells + 1)
    cell = np.minimum(((s - grid[0]) / (coarse[1] - coarse[0])).astype(int), cells - 1)
    order = np.lexsort((z, cell))  # by cell, and by elevation within a cell
    first = np.flatnonzero(np.r_[True, np.diff(cell[order]) != 0])
    count = np.diff(np.r_[first, len(order)])
    mid = order[first + (count - 1) // 2]  # each cell's median sample (the lower one of an even count)
    weight = np.add.reduceat(w[order], first)
    s_mid = np.add.reduceat(s[order], first) / count
    _, h = _profile(coarse, s_mid, z[mid], weight, steep=None, **DETECTOR)
    return np.interp(grid, coarse, h)


def noise_scale(grid, h, s, z) -> np.ndarray:
    """The local noise scale [m] on `grid`: running median of |z - h| over `NOISE_WINDOW_M`, as a standard deviation."""
    away = np.abs(z - np.interp(s, grid, h))
    size = max(1, int(round(NOISE_WINDOW_M / (grid[1] - grid[0])))) | 1
    return np.maximum(NOISE_FLOOR_M, running_median(np.interp(grid, s, away), size) / 0.6745)


def _profile(grid, s, z, w, *, smooth_m, max_grade, curve_m, steep):
    """The linear program over `grid` (module doc), one program per `BLOCK_M` of road or `BLOCK_SAMPLES`."""
    m = len(grid) - 1
    dx = (grid[-1] - grid[0]) / m
    lam = trend_weight(smooth_m) if smooth_m else TIE_BREAK  # without any, a stretch without data has no unique height
    block = max(int(round(BLOCK_M / dx)), 50)
    ahead = max(int(round(OVERLAP_M / dx)), 20)
    h = np.empty(m + 1)
    start = 0  # first node of this block's kept part; the nodes start and start + 1 are fixed after the first block
    while True:
        size = block
        first = int(np.searchsorted(s, grid[start]))
        if first + BLOCK_SAMPLES < len(s):  # a dense record: a block of `BLOCK_SAMPLES`, look-ahead included
            size = min(block, max(int((s[first + BLOCK_SAMPLES] - grid[0]) / dx) - start - ahead, 50))
        stop = min(m, start + size + ahead)
        keep = m if stop == m else start + size
        inside = (s >= grid[start]) & (s <= grid[stop])
        fixed = None if start == 0 else (h[start], h[start + 1])
        if fixed is None and not inside.any():  # no elevation at the start: level at the first one's height
            fixed = (float(z[0]), float(z[0]))
        h[start:stop + 1] = _solve_block(grid[start:stop + 1], s[inside], z[inside], w[inside], lam, max_grade,
                                         curve_m, steep, fixed)
        if keep == m:
            return grid, h
        start = keep


def _solve_block(grid, s, z, w, lam, max_grade, curve_m, steep, fixed):
    """One program by `pacing.banded_lp`: heights relative to the median sample, grade and curve rows as height
    differences over one and two grid steps [m]; `fixed`: the first two heights (to `FIXED_M`)."""
    from . import banded_lp

    nodes = len(grid)
    dx = (grid[-1] - grid[0]) / (nodes - 1)
    if len(s) == 0:  # no elevation in this stretch: carry on straight from where the profile is
        return fixed[0] + (fixed[1] - fixed[0]) * np.arange(nodes)
    base = float(np.median(z))
    first, second = banded_lp.difference(nodes, 1), banded_lp.difference(nodes, 2)
    flat1, flat2 = np.zeros(nodes - 1), np.zeros(nodes - 2)
    penalties = [banded_lp.Penalty(banded_lp.interpolation(grid[0], dx, nodes, s), z - base, w),
                 banded_lp.Penalty(second, flat2, np.full(nodes - 2, lam / dx))]
    if steep is not None:
        penalties.append(banded_lp.Penalty(first, flat1, np.full(nodes - 1, steep[1]), np.full(nodes - 1, steep[0] * dx)))
    bounds = []
    if max_grade:
        bounds.append(banded_lp.Bound(first, flat1, np.full(nodes - 1, max_grade * dx)))
    if curve_m:
        bounds.append(banded_lp.Bound(second, flat2, np.full(nodes - 2, dx * dx / (100.0 * curve_m))))
    start = np.interp(grid, s, z) - base
    if fixed is not None:
        bounds.append(banded_lp.Bound(banded_lp.Band(np.arange(2), np.ones((2, 1))), np.array(fixed) - base,
                                      np.full(2, FIXED_M)))
        start[:2] = np.array(fixed) - base
    h, _ = banded_lp.solve(nodes, penalties, bounds, start=start)
    h += base
    if fixed is not None:
        h[:2] = fixed
    return h
