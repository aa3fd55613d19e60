"""A recorded ride cut into moving pieces, each a `Course` with its recorded times and power.

What a replay (`pacing.replay`) and the held-out check of a calibration
compare a model with.  `cut_ride` turns the samples of a ride
(`pacing.ride.read_ride`) into pieces in these steps, each reported:

1. **Position along the ride.**  Every sample gets its distance along the
   recorded path, the geodesic length of the positions (`pacing.geodesy`),
   and its place in the plane (azimuthal equidistant, as courses).
2. **Cuts.**  A step (sample to sample) is cut where the rider stood or the
   record is missing: slower than `stop_speed_ms` (a stop, or a pause of
   the timer: a long step with no movement), or longer than `max_gap_s`
   while moving (lost signal: the power over it is unknown).  The rest
   falls into moving pieces; a piece shorter than `min_piece_m` is not
   compared (it is too short to hold a segment of the model).
3. **Barometric steps at stops.**  Where the rider stood (moved less than
   `STANDING_M` across a cut), the recorded elevation changed only because
   the air pressure did (weather, the sensor's temperature): that step is
   taken out of the elevation after the stop, so it is not ridden as a
   climb.  Across a lost signal the rider moved and the change is kept.
4. **The course of each piece.**  As a GPS course (`pacing.cleaning`): the
   elevation smoothed against distance (Savitzky-Golay, on the moving
   samples of the whole ride; no dead band unless asked for: it flattens
   the bumps a steady-speed plan would wrongly pace as climbs, but a replay
   rides them with momentum, and taking them out removes real climbing,
   1.8 % of the time of a synthetic rolling ride), the path simplified with
   Ramer-Douglas-Peucker and cut into segments of at most
   `segment_length_m`, grades clipped to `max_grade`.  Each course point
   keeps its distance along the recorded path, so the time the rider
   passed it is read off the record exactly.
5. **Recorded time and power per segment.**  The time between passing a
   segment's two ends (linear in the samples' distance), and the
   time-weighted mean of the recorded power over it (missing power values
   interpolated in time and counted).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .cleaning import MAX_GRADE, SEGMENT_LENGTH_M, SMOOTH_M, TOLERANCE_M, CourseOptions
from .course import Course
from .errors import InputError
from .options import Options, option

#: Across a cut that moved less than this [m] (or at a quarter of the stop speed) the rider stood, and an
#: elevation change is the barometer's.
STANDING_M = 25.0
#: The speed that decides a stop is the path distance over at least this span around each step [s]:
#: a device that repeats a position for a sample while moving slowly is not stopping.
STOP_WINDOW_S = 5.0
#: Half-span of the central difference that gives the recorded speed at a course point [s].
SPEED_SPAN_S = 2.0


@dataclass(frozen=True)
class PieceOptions(Options):
    """Where a ride is cut (`cut_ride`)."""

    label = "replay option"

    stop_speed_ms: float = option(1.0, "steps slower than this are stops or pauses and are cut out", unit="m/s",
                                  low=0.05, high=5.0, flag="--stop-speed")
    max_gap_s: float = option(60.0, "longer steps are lost signal (power unknown) and are cut out", unit="s",
                              low=1.0, high=3600.0, flag="--max-gap")
    min_piece_m: float = option(200.0, "moving pieces shorter than this are not compared", unit="m", low=0,
                                high=100_000.0, flag="--min-piece")
    barometer_steps: bool = option(True, "take elevation steps at stops out (the barometer's, not the road's)")


@dataclass(frozen=True)
class Cut:
    """A stretch of the ride that is not compared.

    Attributes
    ----------
    kind : str
        ``"stop"`` (slower than the stop speed: standing, a paused timer),
        ``"gap"`` (a long step while moving: lost signal) or ``"short"`` (a
        moving piece too short to compare).
    start_m, end_m : float
        Distance along the recorded path [m].
    duration_s : float
        Recorded time [s].
    elevation_step_m : float
        Change of the recorded elevation across the cut [m].
    step_removed : bool
        Whether that change was taken out of the elevation after it (a stop).
    """

    kind: str
    start_m: float
    end_m: float
    duration_s: float
    elevation_step_m: float = 0.0
    step_removed: bool = False

    def describe(self) -> str:
        where = f"km {self.start_m / 1000:.2f}"
        text = f"{self.kind} at {where}, {self.duration_s:.0f} s, {self.end_m - self.start_m:.0f} m"
        if self.step_removed:
            text += f", barometric step {self.elevation_step_m:+.1f} m taken out"
        return text


@dataclass(frozen=True, eq=False)
class Piece:
    """A moving piece of a ride.

    Attributes
    ----------
    course : Course
        Its course (module doc, step 4).
    point_m : numpy.ndarray
        Distance along the recorded path of each course point [m] (n + 1).
    time_s : numpy.ndarray
        Time the rider passed each course point [s since the ride's start].
    power_w : numpy.ndarray
        Time-weighted mean recorded power of each segment [W].
    samples_m, samples_time_s : numpy.ndarray
        The piece's recorded samples: distance along the path [m] (each
        once) and the time the rider was there [s].
    ends_at_stop : bool
        Whether the rider stood after the piece (a stop cut, also one at
        the end of the record; not a lost signal, nor a record that ends
        while moving): a replay brakes to the recorded speed at its last
        point, as the rider did.
    """

    course: Course
    point_m: np.ndarray
    time_s: np.ndarray
    power_w: np.ndarray
    samples_m: np.ndarray
    samples_time_s: np.ndarray
    ends_at_stop: bool = False

    def recorded_speed_at(self, path_m) -> np.ndarray:
        """Recorded speed where the rider passed `path_m` [m/s]: path distance over +-`SPEED_SPAN_S` of time."""
        t, s = self.samples_time_s, self.samples_m
        return _speed_at(t, s, np.interp(np.asarray(path_m, dtype=float), s, t))

    @property
    def point_speed_ms(self) -> np.ndarray:
        """Recorded speed passing each course point [m/s] (n + 1)."""
        return self.recorded_speed_at(self.point_m)

    @property
    def start_speed_ms(self) -> float:
        """Recorded speed at the first point [m/s]."""
        return float(self.recorded_speed_at(self.point_m[0]))

    @property
    def finish_speed_ms(self) -> float | None:
        """The recorded speed at the last point where the piece ends at a stop, else None [m/s]."""
        return float(self.recorded_speed_at(self.point_m[-1])) if self.ends_at_stop else None

    @property
    def recorded_time_s(self) -> np.ndarray:
        """Recorded time of each segment [s]."""
        return np.diff(self.time_s)

    def speed_at(self, k: int) -> float:
        """Recorded mean speed of segment k [m/s] (path distance over time)."""
        return float((self.point_m[k + 1] - self.point_m[k]) / (self.time_s[k + 1] - self.time_s[k]))


@dataclass(frozen=True, eq=False)
class RidePieces:
    """A ride cut into moving pieces (`cut_ride`).

    Attributes
    ----------
    name : str
    pieces : tuple of Piece
    cuts : tuple of Cut
    length_m : float
        Length of the recorded path [m].
    duration_s : float
        Elapsed time of the ride [s].
    notes : tuple of str
    """

    name: str
    pieces: tuple
    cuts: tuple
    length_m: float
    duration_s: float
    notes: tuple = field(default=())


def cut_ride(ride, options: PieceOptions | dict | None = None, course_options: CourseOptions | None = None, *,
             span_m: tuple[float, float] | None = None) -> RidePieces:
    """The moving pieces of a ride (module doc).

    Parameters
    ----------
    ride : pandas.DataFrame or str or Path
        Samples as from `pacing.ride.read_ride` (with ``lat_deg`` and
        ``lon_deg``), or a ride file.
    options : PieceOptions or mapping, optional
    course_options : CourseOptions, optional
        Segment length, smoothing, dead band and grade limit of the pieces'
        courses (None: a GPS course's defaults).
    span_m : (float, float), optional
        Only the part of the ride between these distances along its path
        [m] (the elevation is smoothed on the whole ride all the same).

    Raises
    ------
    InputError
        A ride without positions or times, or without a moving piece.
    """
    from .ride import as_ride, ride_name

    opts = PieceOptions.make(options)
    ride = as_ride(ride)
    name = ride_name(ride)
    track = _track(ride, name)
    moving = _moving_steps(track, opts)
    z, cuts = _elevation_and_cuts(track, moving, opts)
    clean = _cleaning(course_options)
    grid, z_smooth = _smoothed(track, moving, z, clean)
    lo, hi = (-np.inf, np.inf) if span_m is None else (float(span_m[0]), float(span_m[1]))
    pieces, notes = [], list(track["notes"])
    s = track["s"]
    stops = {c.start_m for c in cuts if c.kind == "stop"}
    for a, end in _runs(moving):
        a, b = _clip(s, a, end, lo, hi)
        if b <= a:
            continue
        if s[b] - s[a] < max(opts.min_piece_m, 1.0):
            cuts.append(Cut("short", float(s[a]), float(s[b]), float(track["t"][b] - track["t"][a])))
            continue
        stop = b == end and float(s[b]) in stops
        pieces.append(_piece(track, a, b, grid, z_smooth, clean, name, stop))
    if not pieces:
        raise InputError(f"{name}: no moving piece of at least {opts.min_piece_m:g} m to compare")
    cuts.sort(key=lambda c: c.start_m)
    return RidePieces(name=name, pieces=tuple(pieces), cuts=tuple(cuts), length_m=float(track["s"][-1]),
                      duration_s=float(track["t"][-1] - track["t"][0]), notes=tuple(notes))


# -- the samples -----------------------------------------------------------------------
def _track(ride, name) -> dict:
    """Time, path distance, plane position, elevation and power of the samples."""
    from .geodesy import geodesic_steps, local_east_north

    cols = {}
    for key in ("time_s", "lat_deg", "lon_deg", "elevation_m", "power_w"):
        if key not in getattr(ride, "columns", ()):
            raise InputError(f"{name}: ride has no column {key!r}; a replay needs times, positions, "
                             "elevations and power (pacing.ride.read_ride)")
        cols[key] = np.asarray(ride[key], dtype=float)
    t = cols["time_s"]
    if len(t) < 3 or not np.isfinite(t).all() or (np.diff(t) < 0).any():
        raise InputError(f"{name}: a replay needs at least 3 samples with times that never run backwards")
    lat, lon = cols["lat_deg"], cols["lon_deg"]
    if not (np.isfinite(lat).all() and np.isfinite(lon).all()):
        raise InputError(f"{name}: every sample of a replay needs a position")
    steps, _ = geodesic_steps(lat, lon)
    x, y = local_east_north(lat, lon)
    notes = []
    power = cols["power_w"]
    missing = ~np.isfinite(power)
    if missing.all():
        raise InputError(f"{name}: no power values; a replay needs the power the ride was ridden with")
    if missing.any():
        power = np.interp(t, t[~missing], power[~missing])
        notes.append(f"{int(missing.sum())} missing power values interpolated in time")
    z = cols["elevation_m"]
    if not np.isfinite(z).any():
        raise InputError(f"{name}: no elevations; a replay needs the recorded elevation")
    s = np.concatenate([[0.0], np.cumsum(steps)])
    if (~np.isfinite(z)).any():
        known = np.isfinite(z)
        z = np.interp(s, s[known], z[known])
        notes.append(f"{int((~known).sum())} missing elevations interpolated in distance")
    return {"t": t, "s": s, "x": x, "y": y, "z": z, "power": power, "notes": notes}


def _moving_steps(track, opts) -> np.ndarray:
    """Whether each step is ridden: fast enough (over `STOP_WINDOW_S` at least) and not a gap in the record."""
    t, s = track["t"], track["s"]
    dt = np.diff(t)
    half = 0.5 * np.maximum(dt, STOP_WINDOW_S)
    mid = 0.5 * (t[1:] + t[:-1])
    lo, hi = np.maximum(mid - half, t[0]), np.minimum(mid + half, t[-1])
    with np.errstate(invalid="ignore", divide="ignore"):
        speed = np.where(hi > lo, (np.interp(hi, t, s) - np.interp(lo, t, s)) / (hi - lo), 0.0)
        step_speed = np.where(dt > 0, np.diff(s) / dt, 0.0)
    moving = (dt > 0) & (speed >= opts.stop_speed_ms) & (dt <= opts.max_gap_s)
    # the window blurs a stop's edges: standing steps at the ends of a run belong to the stop
    for a, b in _runs(moving):
        while a < b and step_speed[a] < opts.stop_speed_ms:
            moving[a] = False
            a += 1
        while b > a and step_speed[b - 1] < opts.stop_speed_ms:
            moving[b - 1] = False
            b -= 1
    return moving


def _runs(moving) -> list[tuple[int, int]]:
    """Runs of moving steps as (first sample, last sample)."""
    edges = np.diff(np.concatenate([[0], moving.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def _elevation_and_cuts(track, moving, opts):
    """The elevation with barometric steps at stops taken out, and the cuts between the runs."""
    t, s, z = track["t"], track["s"], track["z"].copy()
    runs = _runs(moving)
    cuts = []
    bounds = [(0, 0)] + runs + [(len(t) - 1, len(t) - 1)]
    for (_, end), (start, _) in zip(bounds[:-1], bounds[1:]):
        if start <= end:
            continue
        moved = float(s[start] - s[end])
        dt = np.diff(t[end:start + 1])
        kind = "gap" if np.any((dt > opts.max_gap_s) & (np.diff(s[end:start + 1]) >= opts.stop_speed_ms * dt)) \
            else "stop"
        step = float(z[start] - z[end])
        standing = moved < STANDING_M or moved < 0.25 * opts.stop_speed_ms * float(t[start] - t[end])
        removed = bool(opts.barometer_steps and kind == "stop" and standing)
        if removed:
            z[start:] -= step
            z[end + 1:start] = z[end]
        cuts.append(Cut(kind, float(s[end]), float(s[start]), float(t[start] - t[end]), step, removed))
    return z, cuts


def _cleaning(course_options) -> dict:
    o = course_options or CourseOptions()
    pick = lambda value, default: default if value is None else value  # noqa: E731
    return {"segment_length_m": pick(o.segment_length_m, SEGMENT_LENGTH_M) or SEGMENT_LENGTH_M,
            "smooth_m": pick(o.smooth_m, SMOOTH_M), "deadband_m": pick(o.deadband_m, 0.0),
            "max_grade": pick(o.max_grade, MAX_GRADE), "grade_method": o.grade_method}


def _smoothed(track, moving, z, clean):
    """The elevation smoothed against path distance, on the moving samples of the whole ride."""
    from .cleaning import smooth_elevation

    use = np.zeros(len(z), dtype=bool)
    use[:-1] |= moving
    use[1:] |= moving
    s, zz = track["s"][use], z[use]
    s, first = np.unique(s, return_index=True)
    if len(s) < 3:
        return s, zz[first]
    grid, z_smooth = smooth_elevation(s - s[0], zz[first], clean["smooth_m"], clean["deadband_m"])
    return grid + s[0], z_smooth


def _clip(s, a, b, lo, hi):
    """The samples of run a..b inside the span [lo, hi] of path distance."""
    a2 = max(a, int(np.searchsorted(s, lo, side="left")))
    b2 = min(b, int(np.searchsorted(s, hi, side="right")) - 1)
    return a2, b2


# -- one piece ---------------------------------------------------------------------------
def _piece(track, a, b, grid, z_smooth, clean, name, ends_at_stop) -> Piece:
    from .cleaning import simplify, split_long

    t, s, x, y = (track[k][a:b + 1] for k in ("t", "s", "x", "y"))
    s, first = np.unique(s, return_index=True)  # a repeated position: the first time it was recorded
    t, x, y = t[first], x[first], y[first]
    keep = simplify(x, y, TOLERANCE_M)
    s_out = np.unique(split_long(s[keep], clean["segment_length_m"]))
    xo, yo = np.interp(s_out, s, x), np.interp(s_out, s, y)
    zo = np.interp(s_out, grid, z_smooth)
    zo = _clip_grades(xo, yo, zo, clean["max_grade"])
    course = Course(xo, yo, zo, name=f"{name} km {s_out[0] / 1000:.2f}-{s_out[-1] / 1000:.2f}",
                    grade_method=clean["grade_method"], meta={"reader": "ride piece", "source": name})
    times = np.interp(s_out, s, t)
    tt, pp = track["t"][a:b + 1], track["power"][a:b + 1]
    work = np.concatenate([[0.0], np.cumsum(0.5 * (pp[1:] + pp[:-1]) * np.diff(tt))])
    joules = np.diff(np.interp(times, tt, work))
    power = np.maximum(joules / np.diff(times), 0.0)
    return Piece(course=course, point_m=s_out, time_s=times, power_w=power,
                 samples_m=s, samples_time_s=t, ends_at_stop=ends_at_stop)


def _clip_grades(x, y, z, max_grade):
    if not max_grade:
        return z
    run = np.hypot(np.diff(x), np.diff(y))
    rise = np.clip(np.diff(z), -max_grade * run, max_grade * run)
    return z[0] + np.concatenate([[0.0], np.cumsum(rise)])


def _speed_at(t, s, time_s: np.ndarray) -> np.ndarray:
    """Recorded speed at each of `time_s`: path distance over +-`SPEED_SPAN_S` of time [m/s]."""
    lo, hi = np.maximum(time_s - SPEED_SPAN_S, t[0]), np.minimum(time_s + SPEED_SPAN_S, t[-1])
    span = hi - lo
    with np.errstate(invalid="ignore", divide="ignore"):
        speed = (np.interp(hi, t, s) - np.interp(lo, t, s)) / span
    return np.where(span > 0, speed, 0.0)
