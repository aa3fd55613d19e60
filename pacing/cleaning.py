"""From recorded points to a course the model can trust.

A GPS track (`pacing.gps.GpsTrack`) becomes a `Course` in these steps, each
counted in the cleaning report (``course.meta["cleaning"]``):

1. consecutive points at the same latitude and longitude are dropped (a
   device standing still, a route planner's doubled vertex);
2. latitude and longitude become metres east and north of the start
   (azimuthal equidistant projection on WGS84, `pacing.geodesy`); the start
   is kept in ``course.meta["origin"]`` (``lat_deg``, ``lon_deg``), so the
   points can be put back on the map (`pacing.export` writes FIT courses);
3. with ``elevation="road"`` (the default) a recording's altimeter steps
   are removed (`pacing.roadprofile.altimeter_steps`) and missing
   elevations are left to the road filter; with ``"savgol"`` they are
   interpolated linearly in distance; a track without any elevation is an
   error;
4. the elevation becomes a road profile: the road filter of
   `pacing.roadprofile` (a robust trend filter with road-design bounds),
   or pacing 0.2's quadratic Savitzky-Golay filter of window `smooth_m` on
   samples every `FINE_STEP_M` metres; then a symmetric dead band of
   `deadband_m` metres, if asked, drops the bumps that reverse within that
   height (see `deadband`);
5. the polyline is resampled: Ramer-Douglas-Peucker keeps every vertex the
   road would move more than `TOLERANCE_M` without, and stretches longer
   than `segment_length_m` are cut into equal parts; so no segment is
   longer than `segment_length_m`, and corners are kept, and with them the
   length (uniform resampling at 100 m cuts 7 % off a mountain stage);
6. grades beyond +-`max_grade` are clipped (the elevation profile is
   rebuilt from the clipped rises).

`clean_points` does steps 4-6 on any plane polyline, so a CSV course can be
resampled or smoothed on request too (it is left alone by default).  The
defaults and the reasoning behind them are in ``docs/courses.md``.

References
----------
.. [1] A. Savitzky and M. J. E. Golay, "Smoothing and differentiation of
   data by simplified least squares procedures", Anal. Chem. 36(8),
   1627-1639, 1964.
.. [2] D. H. Douglas and T. K. Peucker, "Algorithms for the reduction of the
   number of points required to represent a digitized line or its
   caricature", Cartographica 10(2), 112-122, 1973.
.. [3] M. A. Krasnosel'skii and A. V. Pokrovskii, "Systems with
   Hysteresis", Springer, 1989 (the play operator).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from dataclasses import dataclass

from .course import GRADE_METHODS, Course, check_size
from .errors import InputError
from .geodesy import geodesic_steps, local_east_north
from . import limits
from .gps import GpsTrack
from .options import Options, option

#: Default longest segment of a GPS course [m].
SEGMENT_LENGTH_M = 100.0
#: Default Savitzky-Golay window of a GPS course (``elevation="savgol"``) [m].
SMOOTH_M = 150.0
#: Default dead band of a GPS course (``elevation="savgol"``) [m]: v^2 / (2 g) of a rider at 30 km/h.
DEADBAND_M = 3.5
#: Default grade limit [-]: steeper than the steepest climbs races use (about 24 %).
MAX_GRADE = 0.25
#: Default scale of the road trend filter (``elevation="road"``) [m]: shorter undulations are taken out.
ROAD_SMOOTH_M = 100.0
#: Default vertical-curve parameter K of the road filter [m per % of grade change]: a mountain road for 30 km/h.
ROAD_CURVE_M = 3.0
#: Default dead band after the road filter [m] (0: none).
ROAD_DEADBAND_M = 0.0
#: How far the resampled polyline may pass from a dropped vertex [m].
TOLERANCE_M = 2.0
#: The GPS defaults of each elevation method.
DEFAULTS = {
    "road": {"segment_length_m": SEGMENT_LENGTH_M, "smooth_m": ROAD_SMOOTH_M, "deadband_m": ROAD_DEADBAND_M,
             "max_grade": MAX_GRADE, "curve_m": ROAD_CURVE_M},
    "savgol": {"segment_length_m": SEGMENT_LENGTH_M, "smooth_m": SMOOTH_M, "deadband_m": DEADBAND_M,
               "max_grade": MAX_GRADE, "curve_m": None},
}
#: Two parts of a track (GPX segments or tracks, TCX tracks, FIT files) further apart than this get a warning [m].
PART_GAP_WARN_M = 500.0
#: Spacing of the distance-uniform samples the smoothing runs on [m].
FINE_STEP_M = 5.0
#: How the elevation is cleaned: the road-design trend filter, or pacing 0.2's Savitzky-Golay filter.
ELEVATION_METHODS = ("road", "savgol")
#: Polynomial order of the Savitzky-Golay filter.
SMOOTH_ORDER = 2
#: Threshold of the reference ascent count [m] (the one in SOURCES.md).
HYSTERESIS_M = 5.0
#: A course shorter than this is not a course [m].
MIN_LENGTH_M = 1.0
#: Shortest segment length a user may ask for [m] (0 keeps the file's points).
MIN_SEGMENT_LENGTH_M = limits.MIN_SEGMENT_LENGTH_M


@dataclass(frozen=True)
class CourseOptions(Options):
    """How a course file becomes a `Course` (`pacing.io.read_course`).

    None means the format's default: a GPS file is cleaned with the
    defaults of this module, a CSV course is used as it is; 0 switches a
    step off.
    """

    label = "course option"

    segment_length_m: float | None = option(None, f"longest segment (GPS default {SEGMENT_LENGTH_M:g}; "
                                            "CSV: the file's points; 0 keeps the points)", kind="float",
                                            unit="m", low=0, high=10_000, flag="--segment-length")
    smooth_m: float | None = option(None, f"undulations shorter than this are taken out (road; GPS default "
                                    f"{ROAD_SMOOTH_M:g}), or the Savitzky-Golay window (savgol; {SMOOTH_M:g})",
                                    kind="float", unit="m", low=0, high=5_000, flag="--smooth")
    deadband_m: float | None = option(None, "elevation bumps that reverse within this height are flattened "
                                      f"(GPS default: road {ROAD_DEADBAND_M:g}, savgol {DEADBAND_M:g})", kind="float",
                                      unit="m", low=0, high=50, flag="--deadband")
    max_grade: float | None = option(None, f"no grade steeper than +- this (GPS default {100 * MAX_GRADE:g} %)",
                                     kind="float", unit="-", low=0, high=1.0, cli_unit="%", cli_scale=0.01)
    elevation: str = option("road", "how the elevation is cleaned: road (robust trend filter with road-design "
                            "bounds) or savgol (pacing 0.2's Savitzky-Golay filter, dead band and grade clip)",
                            choices=ELEVATION_METHODS)
    curve_m: float | None = option(None, "vertical curves of road design: metres of road per 1 % of grade change "
                                   f"(road; GPS default {ROAD_CURVE_M:g})", kind="float", unit="m", low=0,
                                   high=200, flag="--vertical-curve")
    grade_method: str = option("report", "how a segment's grade is computed (see pacing.course.Course)",
                               choices=GRADE_METHODS, flag="")

    def _check(self):
        if self.segment_length_m is not None and 0 < self.segment_length_m < MIN_SEGMENT_LENGTH_M:
            raise InputError(f"course option segment_length_m must be 0 (keep the points) or at least "
                             f"{MIN_SEGMENT_LENGTH_M:g} m, got {self.segment_length_m!r}")

    _NUMBERS = ("segment_length_m", "smooth_m", "deadband_m", "max_grade", "curve_m")

    @property
    def cleaning(self) -> dict:
        """The options of `clean_points` (None where the format's default applies)."""
        return {"elevation": self.elevation, **{k: getattr(self, k) for k in self._NUMBERS}}

    @property
    def cleans_csv(self) -> bool:
        """Whether a CSV course is cleaned (some cleaning option given)."""
        return any(getattr(self, k) is not None for k in self._NUMBERS)

    def for_gps(self) -> dict:
        """The options of `clean_points` for a GPS file: the defaults of its elevation method where None."""
        return {"elevation": self.elevation,
                **{k: DEFAULTS[self.elevation][k] if getattr(self, k) is None else getattr(self, k)
                   for k in self._NUMBERS}}


# -- counting -------------------------------------------------------------------
def ascent_m(z_m) -> float:
    """Sum of the positive elevation steps [m]."""
    return float(np.clip(np.diff(np.asarray(z_m, dtype=float)), 0, None).sum())


def hysteresis_ascent_m(z_m, threshold_m: float = HYSTERESIS_M) -> float:
    """Ascent [m] counted once the elevation has moved `threshold_m` from the last reference.

    The usual count of climbing on a noisy profile (and the one of
    ``../shared/tracks/real/trackstats.py``): a rise is only counted when the
    elevation has gone up at least `threshold_m` from the last reference
    point, and a fall of `threshold_m` moves the reference down, so jitter
    smaller than the threshold adds nothing.
    """
    z = np.asarray(z_m, dtype=float)
    z = z[np.isfinite(z)]
    if len(z) == 0:
        return 0.0
    up, ref = 0.0, float(z[0])
    for value in z[1:]:
        if value - ref >= threshold_m:
            up += float(value) - ref
            ref = float(value)
        elif ref - value >= threshold_m:
            ref = float(value)
    return up


def _grade_range(x, y, z) -> tuple[float, float]:
    run = np.hypot(np.diff(x), np.diff(y))
    g = np.diff(z) / run
    return (float(g.min()), float(g.max())) if len(g) else (0.0, 0.0)


# -- elevation ------------------------------------------------------------------
def _play(z: np.ndarray, width: float) -> np.ndarray:
    out = np.empty_like(z)
    half = width / 2
    level = z[0]
    for i, value in enumerate(z):
        level = min(max(level, value - half), value + half)
        out[i] = level
    return out


def deadband(z_m, width_m: float) -> np.ndarray:
    """Elevation with every reversal smaller than `width_m` taken out [m].

    The play (backlash) operator: the output holds still until the input
    has moved `width_m` / 2 away from it, then follows it.  A bump that
    reverses within `width_m` leaves a flat; on a climb the output has the
    climb's own grade.  It is run forwards and backwards and the two
    averaged, so a flat lands on both sides of a turning point.

    Physics: a rider at speed v carries the kinetic energy of a climb of
    ``v^2 / (2 g)`` (3.5 m at 30 km/h) and rides over smaller bumps on
    momentum, while the steady-state model would pace each as a climb.
    """
    z = np.asarray(z_m, dtype=float)
    if not width_m or len(z) < 3:
        return z.copy()
    return 0.5 * (_play(z, width_m) + _play(z[::-1], width_m)[::-1])


def smooth_elevation(s_m, z_m, smooth_m: float | None, deadband_m: float | None = None,
                     step_m: float = FINE_STEP_M) -> tuple[np.ndarray, np.ndarray]:
    """Elevation smoothed against distance (step 4 of the module doc).

    Parameters
    ----------
    s_m : array_like
        Distance along the course at each point [m], increasing.
    z_m : array_like
        Elevation at each point [m].
    smooth_m : float or None
        Savitzky-Golay window [m]; None or 0: none.
    deadband_m : float or None
        Dead band [m] (see `deadband`); None or 0: none.
    step_m : float
        Spacing of the distance-uniform samples the filters run on [m].

    Returns
    -------
    grid_m, z_smooth_m : numpy.ndarray
        The uniform samples and the smoothed elevation on them (evaluate
        elsewhere with ``numpy.interp``).
    """
    from scipy.signal import savgol_filter

    s = np.asarray(s_m, dtype=float)
    n = max(1, int(math.ceil(s[-1] / step_m)))
    grid = np.linspace(0.0, s[-1], n + 1)
    zf = np.interp(grid, s, np.asarray(z_m, dtype=float))
    if smooth_m:
        window = int(round(smooth_m / (s[-1] / n))) | 1
        window = min(window, len(grid) if len(grid) % 2 else len(grid) - 1)
        if window > SMOOTH_ORDER + 1:
            zf = savgol_filter(zf, window, SMOOTH_ORDER, mode="interp")
    if deadband_m:
        zf = deadband(zf, deadband_m)
    return grid, zf


# -- plan view ------------------------------------------------------------------
def simplify(x_m, y_m, tolerance_m: float = TOLERANCE_M) -> np.ndarray:
    """Indices of the vertices Ramer-Douglas-Peucker keeps.

    A vertex is dropped when the simplified polyline passes within
    `tolerance_m` of it; the first and the last point are always kept.
    The intervals still to split are split all at once, round after round
    (each keeps the vertex farthest from its chord, the first of equals),
    which keeps what the recursion keeps in a few dozen numpy passes.
    """
    x, y = np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float)
    n = len(x)
    keep = np.zeros(n, dtype=bool)
    keep[0] = keep[-1] = True
    a, b = np.array([0]), np.array([n - 1])  # the intervals to split: their first and last vertex
    while True:
        inner = b - a >= 2
        a, b = a[inner], b[inner]
        if not len(a):
            return np.flatnonzero(keep)
        counts = b - a - 1
        first = np.concatenate([[0], np.cumsum(counts)[:-1]])  # where each interval's vertices start
        owner = np.repeat(np.arange(len(a)), counts)
        i = np.arange(counts.sum()) - first[owner] + a[owner] + 1  # the interior vertices, interval by interval
        ia, ib = a[owner], b[owner]
        dx, dy = x[ib] - x[ia], y[ib] - y[ia]
        px, py = x[i] - x[ia], y[i] - y[ia]
        chord2 = dx * dx + dy * dy
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.where(chord2 > 0, np.clip((px * dx + py * dy) / chord2, 0.0, 1.0), 0.0)
        dist = np.hypot(px - t * dx, py - t * dy)
        top = np.maximum.reduceat(dist, first)
        at_top = np.flatnonzero(dist == top[owner])
        pick = at_top[np.unique(owner[at_top], return_index=True)[1]]  # the first farthest of each interval
        far = dist[pick] > tolerance_m
        m = i[pick][far]
        keep[m] = True
        a, b = np.concatenate([a[far], m]), np.concatenate([m, b[far]])


def split_long(s_m, segment_length_m: float) -> np.ndarray:
    """Breakpoints `s_m` [m] with every gap longer than `segment_length_m` cut into equal parts."""
    s = np.asarray(s_m, dtype=float)
    gaps = np.diff(s)
    parts = np.maximum(1, np.ceil(gaps / segment_length_m - 1e-9)).astype(int)
    pieces = [s[:1]] + [s[i] + gaps[i] * np.arange(1, k + 1) / k for i, k in enumerate(parts)]
    return np.concatenate(pieces)


# -- the whole cleaning ------------------------------------------------------------
def _check_option(name: str, label: str, value) -> None:
    if value is None:
        return
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value >= 0
    if not ok:
        raise InputError(f"{name}: {label} must be a non-negative number (0: off), got {value!r}")


def _filled(s, z) -> np.ndarray:
    """`z` with its missing values interpolated linearly in `s` (held constant beyond the known ones)."""
    known = np.isfinite(z)
    return z if known.all() else np.interp(s, s[known], z[known])


def clean_points(x_m, y_m, z_m, *, segment_length_m: float | None, smooth_m: float | None,
                 deadband_m: float | None = None, max_grade: float | None = None, elevation: str = "road",
                 curve_m: float | None = None, tolerance_m: float = TOLERANCE_M, name: str = "course",
                 z_before_m=None):
    """Smooth, resample and clip a plane polyline (steps 4-6 of the module doc).

    Parameters
    ----------
    x_m, y_m, z_m : array_like
        Points [m]; consecutive points differ in x or y.
    segment_length_m : float or None
        Longest segment [m]; None or 0 keeps the points.
    smooth_m : float or None
        Savitzky-Golay window [m]; None or 0 does not smooth.
    deadband_m : float or None
        Dead band [m]; None or 0: none.
    max_grade : float or None
        Grade limit [-]; None or 0 does not clip.
    tolerance_m : float
        Ramer-Douglas-Peucker tolerance of the resampling [m].
    name : str
        Named in error messages.
    z_before_m : array_like, optional
        The elevation as read, when `z_m` was already corrected (altimeter
        steps taken out): the report's "before" figures are of this one.

    Returns
    -------
    x, y, z : numpy.ndarray
        The cleaned points [m].
    report : dict
        What was done, with ascent and grade range before and after.
    """
    _check_option(name, "segment length", segment_length_m)
    _check_option(name, "smoothing window", smooth_m)
    _check_option(name, "dead band", deadband_m)
    _check_option(name, "grade limit", max_grade)
    _check_option(name, "vertical curve", curve_m)
    if elevation not in ELEVATION_METHODS:
        raise InputError(f"{name}: unknown elevation method {elevation!r}; expected one of {', '.join(ELEVATION_METHODS)}")
    x, y, z = (np.asarray(a, dtype=float) for a in (x_m, y_m, z_m))
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    length = float(s[-1])
    if not length >= MIN_LENGTH_M:
        raise InputError(f"{name}: the course is {length:.3g} m long; a course needs at least {MIN_LENGTH_M:g} m")

    check_size(0, length, name=name)
    if segment_length_m:
        corners = s[simplify(x, y, tolerance_m)]
        check_size(int(np.maximum(1, np.ceil(np.diff(corners) / segment_length_m - 1e-9)).sum()), name=name)
        s_out = split_long(corners, segment_length_m)
    else:
        check_size(len(s) - 1, name=name)
        s_out = s
    s_out = np.unique(s_out)  # sorted; a step of zero length (points nanometres apart) goes
    xo, yo = np.interp(s_out, s, x), np.interp(s_out, s, y)
    known = np.isfinite(z)
    z_filled = _filled(s, z)
    z_plain = np.interp(s_out, s, z_filled)
    road = {}
    if elevation == "road" and (smooth_m or deadband_m or max_grade or curve_m):
        from .roadprofile import road_profile

        grid, h, info = road_profile(s, z, smooth_m=smooth_m or 0.0, max_grade=max_grade, curve_m=curve_m, name=name)
        if deadband_m:
            h = deadband(h, deadband_m)
        zo = np.interp(s_out, grid, h)
        moved = np.abs(z[known] - np.interp(s[known], grid, h))
        road = {"samples_moved_5m": int(np.count_nonzero(moved > 5.0)),
                "largest_move_m": round(float(moved.max()), 1),
                "noise_down_weighted_pct": round(100.0 * info["down_weighted"], 1),
                "noise_max_m": round(float(np.nanmax(info["noise_m"])), 1)}
    elif smooth_m or deadband_m:
        grid, zf = smooth_elevation(s, z_filled, smooth_m, deadband_m)
        zo = np.interp(s_out, grid, zf)
    else:
        zo = z_plain.copy()
    clipped = 0
    if max_grade:
        run = np.hypot(np.diff(xo), np.diff(yo))
        rise = np.diff(zo)
        limited = np.clip(rise, -max_grade * run, max_grade * run)
        clipped = int(np.count_nonzero(np.abs(limited - rise) > 1e-9))
        if clipped:
            zo = zo[0] + np.concatenate([[0.0], np.cumsum(limited)])

    if z_before_m is not None:  # the report's "before" is the file's elevation
        z_filled = _filled(s, np.asarray(z_before_m, dtype=float))
        z_plain = np.interp(s_out, s, z_filled)
    before = _grade_range(xo, yo, z_plain)
    after = _grade_range(xo, yo, zo)
    seg = np.diff(s_out)
    report = {
        "segment_length_max_m": float(segment_length_m) if segment_length_m else None,
        "segments": int(len(seg)),
        "segment_length_mean_m": round(float(seg.mean()), 2),
        "elevation": elevation,
        "smooth_m": float(smooth_m) if smooth_m else None,
        "deadband_m": float(deadband_m) if deadband_m else None,
        "max_grade_limit": float(max_grade) if max_grade else None,
        "curve_m": float(curve_m) if curve_m and elevation == "road" else None,
        "grades_clipped": clipped,
        **road,
        "ascent_before_m": round(ascent_m(z_filled), 1),
        "ascent_hysteresis_5m_m": round(hysteresis_ascent_m(z_filled), 1),
        "ascent_after_m": round(ascent_m(zo), 1),
        "grade_range_before": [round(before[0], 4), round(before[1], 4)],
        "grade_range_after": [round(after[0], 4), round(after[1], 4)],
    }
    return xo, yo, zo, report


def part_gaps(track: GpsTrack, keep: np.ndarray, steps_m: np.ndarray) -> list[tuple[int, float]]:
    """``(k, metres)`` for each join of part k and part k + 1 of a track (1-based): the straight line between them.

    Parameters
    ----------
    track : GpsTrack
    keep : numpy.ndarray
        Indices of the points kept (`drop_duplicates`).
    steps_m : numpy.ndarray
        Geodesic length of each step between kept points [m].
    """
    out = []
    for k, start in enumerate(track.part_starts[1:], start=1):
        i = int(np.searchsorted(keep, start))  # the first kept point of the part
        if 0 < i < len(keep):
            out.append((k, float(steps_m[i - 1])))
    return out


def report_line(c: dict) -> str:
    """A cleaning report in one line: the ascent, the grades, and what the elevation filter changed."""
    lo, hi = c["grade_range_after"]
    line = (f"ascent {c['ascent_before_m']:.0f} m raw -> {c['ascent_after_m']:.0f} m "
            f"(5 m hysteresis {c['ascent_hysteresis_5m_m']:.0f} m), grades {100 * lo:+.0f}..{100 * hi:+.0f} %")
    if "samples_moved_5m" in c:
        line += (f"; road profile: {c['samples_moved_5m']} samples moved > 5 m (at most {c['largest_move_m']:.0f} m), "
                 f"{c['noise_down_weighted_pct']:.0f} % weighed as noisy (up to {c['noise_max_m']:.0f} m)")
    else:
        line += f", {c['grades_clipped']} grades clipped"
    if c.get("altimeter_steps"):
        line += f", {c['altimeter_steps']} altimeter steps removed ({c['altimeter_steps_m']:.0f} m)"
    if c.get("duplicates_dropped"):
        line += f", {c['duplicates_dropped']} duplicates dropped"
    return line


def drop_duplicates(lat_deg, lon_deg) -> np.ndarray:
    """Indices of the points kept: each differs in position from the one before."""
    lat, lon = np.asarray(lat_deg), np.asarray(lon_deg)
    same = (np.diff(lat) == 0) & (np.diff(lon) == 0)
    return np.concatenate([[0], np.flatnonzero(~same) + 1])


def fill_elevation(s_m, ele_m, name: str = "track") -> tuple[np.ndarray, int]:
    """Missing (NaN) elevations interpolated linearly in distance; and how many there were."""
    s, z = np.asarray(s_m, dtype=float), np.asarray(ele_m, dtype=float)
    known = np.isfinite(z)
    if not known.any():
        raise InputError(f"{name}: no point has an elevation; a course needs elevations")
    return _filled(s, z), int(np.count_nonzero(~known))


def course_from_track(track: GpsTrack, *, path="track", options=None, **values) -> Course:
    """The cleaned `Course` of a GPS track (the steps of the module doc).

    Parameters
    ----------
    track : GpsTrack
    path : str or Path
        Named in error messages and kept in ``meta["source"]``.
    options : CourseOptions or mapping, optional
        The cleaning (defaults of this module where None); keywords change
        fields.

    Raises
    ------
    InputError
        All points at one position, no elevation, a course shorter than 1 m.
    """
    opts = CourseOptions.make(options, **values)
    keep = drop_duplicates(track.lat_deg, track.lon_deg)
    if len(keep) < 2:
        raise InputError(f"{path}: all {track.n_points} points are at the same position; a course needs two")
    lat, lon = track.lat_deg[keep], track.lon_deg[keep]
    steps, _ = geodesic_steps(lat, lon)
    along = np.concatenate([[0.0], np.cumsum(steps)])
    z, filled = fill_elevation(along, track.ele_m[keep], name=str(path))
    altimeter, z_read = {}, z
    if opts.elevation == "road":  # the road filter bridges a gap by the road's own shape, not by a straight line
        from .roadprofile import altimeter_steps

        z, removed = altimeter_steps(along, track.ele_m[keep], track.time_s[keep])
        altimeter = {"altimeter_steps": int(len(removed)), "altimeter_steps_m": round(float(np.abs(removed).sum()), 1)}
    x, y = local_east_north(lat, lon)
    xo, yo, zo, report = clean_points(x, y, z, name=str(path), z_before_m=z_read, **opts.for_gps())
    report.update(altimeter)
    gaps = part_gaps(track, keep, steps)
    warnings = [f"{path}: track parts {k} and {k + 1} are {gap / 1000:.1f} km apart; the course joins them with a "
                f"straight line (check that they belong to one ride)" for k, gap in gaps if gap > PART_GAP_WARN_M]
    report = {
        "points_read": int(track.n_points + track.points_without_position),
        "points_without_position": int(track.points_without_position),
        "duplicates_dropped": int(track.n_points - len(keep)),
        "elevations_interpolated": int(filled),
        "distance_geodesic_m": round(float(steps.sum()), 1),
        "part_gaps_m": [round(gap, 1) for _, gap in gaps],
        "longest_step_m": round(float(steps.max()), 1),
        **report,
        "warnings": warnings,
    }
    meta = {
        "reader": track.format,
        "source": str(path),
        "track_name": track.name,
        "track_kind": track.kind,
        "track_parts": int(track.parts),
        # x = y = 0 is the first point kept; `pacing.geodesy.east_north_to_lat_lon` maps x, y back
        "origin": {"lat_deg": float(lat[0]), "lon_deg": float(lon[0]), "projection": "azimuthal equidistant, WGS84"},
        "cleaning": report,
    }
    recorded = track.recorded_summary()
    if recorded:
        meta["recorded"] = recorded
    return Course(xo, yo, zo, name=Path(str(path)).name, meta=meta, grade_method=opts.grade_method)
