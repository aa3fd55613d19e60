"""A power plan a rider can use: one target per kilometre or per climb and descent.

A solver's plan has one power per segment (1,000 on the bundled course, one
every 50 m); nobody rides that.  `power_plan` condenses a `Result` into
rows a rider can read off a head unit or tape to the stem: where the row
starts and ends, its grade, the power to hold, the speed to expect and the
split and elapsed time.

Two ways to cut the course (``by=``):

``"km"`` (the default)
    One row per kilometre of the course (the last row is the remainder).
    Every head unit shows distance, so this is the easiest **schedule** to
    check ("at km 17 after 0:29:44"), but a poor set of power targets where
    a kilometre mixes a climb with a descent: its mean power is too little
    for the climb and wasted on the descent (see `terrain_sections`: riding
    the per-km targets keeps only a fifth of the optimum's gain on the
    proxy course).  ``min_power_w``/``max_power_w`` show such rows.
``"climb"``
    One row per climb, descent or flat stretch of at least 300 m, found
    from the elevation profile (`terrain_sections`).  The optimal power
    follows the terrain (above critical power on climbs, close to zero on
    steep descents, near CP on flats), so cutting where the grade changes
    character gives **targets** with little variation of power inside a
    row; riding them keeps most of the optimum's gain.

How the numbers are made
------------------------
Row edges need not fall on segment ends: a segment that straddles an edge
is split there.  Within a segment power and speed are constant, so its time
splits in proportion to distance, and the rows' distances and times add up
exactly to the course length and the finish time.  (With the extended
model's acceleration the speed varies inside a segment; the split is then
proportional to distance as an approximation, off by a fraction of one
segment's time at a row edge; the totals stay exact.)

* ``target_power_w`` is the **time-weighted** mean power of the row,
  ``sum(P_i t_i) / sum(t_i)``: the rider's average-power display over the
  row, and the work of the row divided by its time.  ``min_power_w`` and
  ``max_power_w`` show how much the solver's power varies inside the row.
* ``expected_speed_kmh`` is distance over time of the row (the mean speed
  a bike computer shows), not the mean of the segment speeds.
* ``grade_pct`` is the elevation change over the horizontal distance of the
  row [%], the same rise-over-run as the segments' grade.
* ``exertion_end`` is the exertion at the end of the row, interpolated
  linearly inside a split segment (exact unless the exertion reaches its
  floor of 0 inside that segment, where it is an upper bound).

Riding the row targets instead of the per-segment plan is not the same
ride: holding the mean power of a row gives slightly different times and
exertion.  ``plan_power`` turns a plan back into one power per segment so
that it can be checked with `pacing.simulate.simulate` (notebook 02 does).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import InputError
from .result import Result, hms

#: Grade [-] above which a stretch is a climb (below minus it, a descent).
CLIMB_GRADE = 0.02
#: Shortest section of a by="climb" plan [m].
MIN_SECTION_M = 300.0
PLAN_BY = ("km", "climb")

COLUMNS = ["section", "kind", "start_km", "end_km", "distance_m", "grade_pct", "start_elevation_m",
           "end_elevation_m", "target_power_w", "min_power_w", "max_power_w", "expected_speed_kmh",
           "split_time_s", "elapsed_s", "elapsed_hms", "exertion_end"]


def _kind(grade: float, climb_grade: float) -> str:
    if grade >= climb_grade:
        return "climb"
    if grade <= -climb_grade:
        return "descent"
    return "flat"


def terrain_sections(course, *, climb_grade: float = CLIMB_GRADE, min_length_m: float = MIN_SECTION_M) -> np.ndarray:
    """Cut the course into climbs, descents and flats; return the edges [m].

    The rule:

    1. Each segment is a *climb* (grade >= `climb_grade`, 2 %), a *descent*
       (grade <= -`climb_grade`) or *flat*.  At 2 % the road is felt as a
       climb: for the report's rider at 40 km/h gravity then takes about
       175 W, half as much as the air (320 W), and the optimal power
       departs clearly from its value on the flat.
    2. Neighbouring segments of the same kind are joined into sections.
    3. While a section is shorter than `min_length_m` (300 m), the shortest
       one is merged into the neighbour whose mean grade is closest to its
       own, the merged section's kind is set by its mean grade, and
       neighbours of the same kind are joined again.  Ramps, the rounded top
       of a climb and a short dip are then ridden as part of the climb
       around them.

    Why 300 m: it is 30 s at 40 km/h, about the shortest effort a rider can
    hold to a number on a power meter that averages over 3-10 s; and riding
    the sections' targets must keep the optimum's gain (``docs/validation.md``
    measures how much of it they keep).

    Section edges are segment ends, so the terrain is never cut inside a
    straight piece of road.

    Parameters
    ----------
    course : Course
    climb_grade : float
        Grade [-] that separates climbs and descents from flats, > 0.
    min_length_m : float
        Shortest section [m], >= 0 (0: no merging).

    Returns
    -------
    numpy.ndarray
        Increasing distances along the course [m], from 0 to its length.
    """
    if not climb_grade > 0:
        raise InputError(f"climb_grade must be positive, got {climb_grade!r}")
    if not min_length_m >= 0:
        raise InputError(f"min_length_m must be >= 0, got {min_length_m!r}")
    s = course.cumulative_m
    h = np.concatenate([[0.0], np.cumsum(course.horizontal_m)])
    z = course.z_m

    def grade(a, b):  # mean grade between points a < b
        return (z[b] - z[a]) / (h[b] - h[a])

    # 1.-2. runs of segments of one kind: [start point, end point, kind]
    sections = []
    for i, g in enumerate(course.grade):
        k = _kind(g, climb_grade)
        if sections and sections[-1][2] == k:
            sections[-1][1] = i + 1
        else:
            sections.append([i, i + 1, k])
    # 3. absorb short sections
    while len(sections) > 1:
        lengths = [s[b] - s[a] for a, b, _ in sections]
        j = int(np.argmin(lengths))
        if lengths[j] >= min_length_m:
            break
        a, b, _ = sections[j]
        g = grade(a, b)
        cands = [n for n in (j - 1, j + 1) if 0 <= n < len(sections)]
        n = min(cands, key=lambda n: (abs(grade(sections[n][0], sections[n][1]) - g), n))
        lo, hi = min(j, n), max(j, n)
        merged = [sections[lo][0], sections[hi][1], None]
        merged[2] = _kind(grade(merged[0], merged[1]), climb_grade)
        sections[lo:hi + 1] = [merged]
        # join neighbours that now have the same kind
        joined = [sections[0]]
        for sec in sections[1:]:
            if sec[2] == joined[-1][2]:
                joined[-1] = [joined[-1][0], sec[1], sec[2]]
            else:
                joined.append(sec)
        sections = joined
    return np.array([s[sections[0][0]]] + [s[b] for _, b, _ in sections])


def km_edges(course, step_m: float = 1000.0) -> np.ndarray:
    """Edges every `step_m` [m] along the course, and its end."""
    length = float(course.cumulative_m[-1])
    edges = np.arange(0.0, length, step_m)
    return np.append(edges, length)


def power_plan(result: Result, by: str = "km", *, climb_grade: float = CLIMB_GRADE,
               min_length_m: float = MIN_SECTION_M) -> pd.DataFrame:
    """The plan of `result` as one row per kilometre or per terrain section.

    Parameters
    ----------
    result : Result
        Any plan (a solver's or `pacing.simulate.simulate`'s).
    by : {"km", "climb"}
        One row per kilometre, or per climb, descent and flat
        (`terrain_sections` with `climb_grade` and `min_length_m`).

    Returns
    -------
    pandas.DataFrame
        One row per section, columns:

        ``section`` (1, 2, ...), ``kind`` (climb, flat or descent by the
        row's mean grade and `climb_grade`), ``start_km``, ``end_km``
        [km along the course], ``distance_m`` [m], ``grade_pct`` [%],
        ``start_elevation_m``, ``end_elevation_m`` [m], ``target_power_w``
        (time-weighted mean), ``min_power_w``, ``max_power_w`` [W],
        ``expected_speed_kmh`` [km/h], ``split_time_s`` [s], ``elapsed_s``
        [s at the end of the row], ``elapsed_hms`` (h:mm:ss) and
        ``exertion_end`` [-].  ``attrs`` holds ``by``, the course, rider
        and method.

    Raises
    ------
    InputError
        For an unknown `by`.
    """
    course = result.course
    if by == "km":
        edges = km_edges(course)
    elif by == "climb":
        edges = terrain_sections(course, climb_grade=climb_grade, min_length_m=min_length_m)
    else:
        raise InputError(f"unknown plan segmentation {by!r}; expected one of {', '.join(PLAN_BY)}")
    frame = aggregate(result, edges, climb_grade=climb_grade)
    frame.attrs.update(by=by, course=course.name, rider=result.rider.name, method=result.method)
    return frame


def aggregate(result: Result, edges_m, *, climb_grade: float = CLIMB_GRADE) -> pd.DataFrame:
    """Rows of a plan between consecutive `edges_m` [m along the course].

    `edges_m` must increase from 0 to the course length.  Segments that
    straddle an edge are split there (see the module doc).
    """
    course = result.course
    s = course.cumulative_m  # n + 1 point positions
    edges = np.asarray(edges_m, dtype=float)
    if edges.ndim != 1 or edges.size < 2 or np.any(np.diff(edges) <= 0):
        raise InputError("plan edges must be at least two increasing distances")
    if abs(edges[0]) > 1e-6 or abs(edges[-1] - s[-1]) > 1e-6 * max(1.0, s[-1]):
        raise InputError(f"plan edges must run from 0 to the course length {s[-1]:.3f} m")
    edges = edges.copy()
    edges[0], edges[-1] = s[0], s[-1]
    # pieces: the segments cut at every edge
    cuts = np.union1d(s, edges)
    lo, hi = cuts[:-1], cuts[1:]
    keep = hi - lo > 1e-9 * max(1.0, s[-1])
    lo, hi = lo[keep], hi[keep]
    mid = 0.5 * (lo + hi)
    seg = np.clip(np.searchsorted(s, mid) - 1, 0, course.n_segments - 1)
    row = np.clip(np.searchsorted(edges, mid) - 1, 0, edges.size - 2)
    nrow = edges.size - 1
    frac = (hi - lo) / course.distance_m[seg]
    t = frac * result.time_s[seg]
    p = result.power_w[seg]
    dist = np.bincount(row, weights=hi - lo, minlength=nrow)
    time = np.bincount(row, weights=t, minlength=nrow)
    work = np.bincount(row, weights=p * t, minlength=nrow)
    pmin = np.full(nrow, np.inf)
    pmax = np.full(nrow, -np.inf)
    np.minimum.at(pmin, row, p)
    np.maximum.at(pmax, row, p)
    # horizontal position, elevation and exertion at the edges (linear inside a segment)
    h = np.concatenate([[0.0], np.cumsum(course.horizontal_m)])
    e = np.concatenate([[0.0], result.exertion])
    h_edge, z_edge, e_edge = (np.interp(edges, s, v) for v in (h, course.z_m, e))
    grade = np.diff(z_edge) / np.diff(h_edge)
    elapsed = np.cumsum(time)
    import pandas as pd  # on demand: a solve that writes no table need not import it

    frame = pd.DataFrame({
        "section": np.arange(1, nrow + 1),
        "kind": [_kind(g, climb_grade) for g in grade],
        "start_km": edges[:-1] / 1000.0,
        "end_km": edges[1:] / 1000.0,
        "distance_m": dist,
        "grade_pct": 100.0 * grade,
        "start_elevation_m": z_edge[:-1],
        "end_elevation_m": z_edge[1:],
        "target_power_w": work / time,
        "min_power_w": pmin,
        "max_power_w": pmax,
        "expected_speed_kmh": dist / time * 3.6,
        "split_time_s": time,
        "elapsed_s": elapsed,
        "elapsed_hms": [hms(x) for x in elapsed],
        "exertion_end": e_edge[1:],
    })
    return frame[COLUMNS]


def plan_power(frame: pd.DataFrame, course) -> np.ndarray:
    """One power per segment [W] that holds each row's ``target_power_w``.

    A segment takes the target of the row that contains its midpoint; feed
    the result to `pacing.simulate.simulate` to see what riding the plan's
    targets gives.
    """
    mid = course.start_m + 0.5 * course.distance_m
    edges = np.append(frame["start_km"].to_numpy(), frame["end_km"].to_numpy()[-1]) * 1000.0
    row = np.clip(np.searchsorted(edges, mid) - 1, 0, len(frame) - 1)
    return frame["target_power_w"].to_numpy()[row]


def format_plan(frame: pd.DataFrame) -> str:
    """The plan as a fixed-width table for a terminal (one line per row)."""
    head = (f"{'#':>3} {'kind':<7} {'from km':>7} {'to km':>6} {'dist':>6} {'grade':>6} {'power':>6} "
            f"{'range W':>9} {'speed':>6} {'split':>7} {'elapsed':>8} {'E end':>5}")
    units = (f"{'':>3} {'':<7} {'':>7} {'':>6} {'[m]':>6} {'[%]':>6} {'[W]':>6} {'':>9} {'[km/h]':>6} "
             f"{'[m:ss]':>7} {'[h:mm:ss]':>8} {'[-]':>5}")
    lines = [head, units]
    for r in frame.itertuples(index=False):
        split = int(round(r.split_time_s))
        lines.append(
            f"{r.section:>3} {r.kind:<7} {r.start_km:>7.2f} {r.end_km:>6.2f} {r.distance_m:>6.0f} "
            f"{r.grade_pct:>+6.1f} {r.target_power_w:>6.0f} {r.min_power_w:>4.0f}-{r.max_power_w:<4.0f} "
            f"{r.expected_speed_kmh:>6.1f} {split // 60:>4d}:{split % 60:02d} {r.elapsed_hms:>8} "
            f"{r.exertion_end:>5.2f}")
    total_t = float(frame["split_time_s"].sum())
    total_d = float(frame["distance_m"].sum())
    work = float((frame["target_power_w"] * frame["split_time_s"]).sum())
    lines.append(f"{'':>3} {'total':<7} {frame['start_km'].iloc[0]:>7.2f} {frame['end_km'].iloc[-1]:>6.2f} "
                 f"{total_d:>6.0f} {'':>6} {work / total_t:>6.0f} {'':>9} {total_d / total_t * 3.6:>6.1f} "
                 f"{'':>7} {hms(total_t):>8}")
    return "\n".join(lines)


def write_plan(frame: pd.DataFrame, path: str | Path) -> Path:
    """Write the plan as CSV, atomically (`pacing.output.write_text_atomic`)."""
    from .output import write_text_atomic

    return write_text_atomic(path, frame.to_csv(index=False, float_format="%.10g"))
