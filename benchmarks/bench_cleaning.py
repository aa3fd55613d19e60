"""How well the course cleaning recovers a known road from a noisy recording of it.

The truth: the two smooth course files of ``../shared/tracks/real`` whose
elevations come from a terrain model, ``nice-couillole-stage-course.gpx``
(139 km, 4,600 m of climbing) and ``riderman-itt-17km-course.gpx`` (17 km,
rolling).  Each is ridden once more in simulation, at 1 Hz, by a rider at
a constant 250 W (the physics of `pacing.physics` on the true grades, at
most 60 km/h), and the recording is spoilt the way devices spoil it
(`NOISE`, each case with its own seed):

* ``drift``: a barometer drifting with the weather, up to 15 m an hour and
  a slow wander of 3 m;
* ``steps``: the altimeter re-calibrated now and then, a jump of about 8 m
  every 8 km;
* ``spikes``: excursions of 5-40 m lasting 1 to 30 s, one every 2 km
  (a single bad sample, or a phone's multipath dip in a gorge);
* ``dropouts``: elevations missing in 5 % of the samples (runs of 10-60 s)
  and three tunnels of 30-120 s with no sample at all;
* ``jitter``: 1 Hz positional jitter of the GPS (3 m wandering, 1 m
  white) at riding speed, and an altimeter reading to 0.2 m;
* ``phone``: a phone's GPS altitude, calibrated on the Ventoux recording:
  a wander of 3 m over two minutes, 0.3 m of white noise, positional
  jitter, and in stretches of poor sky view (a quarter of the ride, 5 to
  20 minutes each) multipath of 12 m over 15 s, the Gorges de la Nesque;
* ``all``: drift, steps, spikes, dropouts and jitter together.

Each noisy copy is cleaned by today's defaults (`BASELINE`: the
Savitzky-Golay filter, dead band and grade clip of pacing 0.2) and by the
new defaults (`pacing.cleaning.CourseOptions()`), and compared with the
truth on the true road's distance (each cleaned point projected onto the
true polyline):

* grade RMSE per 100 m: the grades of consecutive 100 m of road, cleaned
  against true;
* the steepest 100 m of the cleaned course against the true road's, and
  each cleaned segment's grade (what a solver sees) against the steepest
  stretch of the true road of its length where it lies (`segment_excess`);
* ascent: the cleaned course's climbing against the true road's;
* the optimal time: the NLP (report's model, rider
  ``amateur-75kg-cp250``) on the cleaned course against the NLP on the
  true course (the true points, resampled to at most 100 m, no smoothing).

It writes the ``cleaning`` section of ``docs/courses.md``.

Run: ``python benchmarks/bench_cleaning.py [--cases drift,phone] [--courses riderman] [--no-write]``
(a few minutes; it needs ../shared/tracks/real).
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "tracks" / "real"
COURSES = {"riderman": "riderman-itt-17km-course.gpx", "couillole": "nice-couillole-stage-course.gpx"}
CASES = ("drift", "steps", "spikes", "dropouts", "jitter", "phone", "all")
#: Today's defaults (pacing 0.2): Savitzky-Golay 150 m, dead band 3.5 m, grades clipped to 25 %.
BASELINE = {"elevation": "savgol", "smooth_m": 150.0, "deadband_m": 3.5, "max_grade": 0.25}
RIDER = "amateur-75kg-cp250"
POWER_W = 250.0
MAX_SPEED_MS = 60 / 3.6
EARTH_M_PER_DEG = 111_320.0


# -- the truth -------------------------------------------------------------------------
@dataclass
class Truth:
    """A smooth course file as the road: its points, distance and elevation."""

    name: str
    lat: np.ndarray
    lon: np.ndarray
    s_m: np.ndarray
    z_m: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray

    def grade_100m(self) -> np.ndarray:
        grid = np.arange(0.0, self.s_m[-1], 100.0)
        return np.diff(np.interp(grid, self.s_m, self.z_m)) / 100.0

    def steepest_100m(self) -> float:
        """The largest |grade| of any 100 m of the road (sliding by 5 m)."""
        return steepest_100m(self.s_m, self.z_m)

    def ascent_m(self) -> float:
        grid = np.arange(0.0, self.s_m[-1], 10.0)
        return float(np.clip(np.diff(np.interp(grid, self.s_m, self.z_m)), 0, None).sum())


def steepest_100m(s_m, z_m) -> float:
    """The largest |grade| of any 100 m of a profile (sliding by 5 m)."""
    grid = np.arange(0.0, s_m[-1] - 100.0, 5.0)
    return float(np.abs(np.interp(grid + 100.0, s_m, z_m) - np.interp(grid, s_m, z_m)).max() / 100.0)


def read_truth(key: str) -> Truth:
    from pacing.cleaning import drop_duplicates, fill_elevation
    from pacing.geodesy import geodesic_steps, local_east_north
    from pacing.io import read_track

    track = read_track(REAL / COURSES[key])
    keep = drop_duplicates(track.lat_deg, track.lon_deg)
    lat, lon = track.lat_deg[keep], track.lon_deg[keep]
    steps, _ = geodesic_steps(lat, lon)
    s = np.concatenate([[0.0], np.cumsum(steps)])
    z, _ = fill_elevation(s, track.ele_m[keep])
    x, y = local_east_north(lat, lon)
    return Truth(key, lat, lon, s, z, x, y)


def true_course(truth: Truth):
    """The true road as a course: its own points, resampled to at most 100 m, elevation untouched."""
    from pacing import Course
    from pacing.cleaning import clean_points

    x, y, z, _ = clean_points(truth.x_m, truth.y_m, truth.z_m, segment_length_m=100.0, smooth_m=None,
                              deadband_m=None, max_grade=None, elevation="savgol", name=truth.name)
    return Course(x, y, z, name=f"{truth.name} (true)")


# -- the ride and its noise ----------------------------------------------------------------
def ride_times(truth: Truth) -> np.ndarray:
    """Time [s] at each true point of a rider at POWER_W, grades over 50 m, at most 60 km/h."""
    from pacing.physics import rider_speed
    from pacing.rider import get_preset

    grid = np.arange(0.0, truth.s_m[-1] + 50.0, 50.0)
    zg = np.interp(grid, truth.s_m, truth.z_m)
    grade = np.diff(zg) / np.diff(grid)
    v = np.minimum(rider_speed(np.full(len(grade), POWER_W), grade, get_preset(RIDER)), MAX_SPEED_MS)
    t_grid = np.concatenate([[0.0], np.cumsum(np.diff(grid) / v)])
    return np.interp(truth.s_m, grid, t_grid)


def _ou(n: int, sigma: float, tau_s: float, rng) -> np.ndarray:
    """An Ornstein-Uhlenbeck process at 1 Hz: standard deviation `sigma`, correlation time `tau_s`."""
    a = math.exp(-1.0 / tau_s)
    e = rng.normal(0.0, sigma * math.sqrt(1 - a * a), n)
    out = np.empty(n)
    out[0] = rng.normal(0.0, sigma)
    for i in range(1, n):
        out[i] = a * out[i - 1] + e[i]
    return out


def _excursions(t: np.ndarray, every_m: float, s: np.ndarray, rng) -> np.ndarray:
    """Smooth spikes: raised-cosine bumps of 5-40 m (either sign) lasting 1-30 s, one every `every_m`."""
    out = np.zeros(len(t))
    count = rng.poisson(s[-1] / every_m)
    for centre in rng.uniform(t[0], t[-1], count):
        width = math.exp(rng.uniform(0.0, math.log(30.0)))
        height = rng.uniform(5.0, 40.0) * rng.choice([-1.0, 1.0])
        near = np.abs(t - centre) <= width / 2
        out[near] += height * 0.5 * (1 + np.cos(2 * np.pi * (t[near] - centre) / max(width, 1.0)))
    return out


def noisy_track(truth: Truth, case: str, seed: int = 2026):
    """A 1 Hz recording of `truth` spoilt by noise `case` (see the module doc), as a `pacing.gps.GpsTrack`."""
    from pacing.gps import GpsTrack

    rng = np.random.default_rng([seed, CASES.index(case), len(truth.s_m)])
    t_true = ride_times(truth)
    t = np.arange(0.0, t_true[-1], 1.0)
    s = np.interp(t, t_true, truth.s_m)
    lat, lon = np.interp(s, truth.s_m, truth.lat), np.interp(s, truth.s_m, truth.lon)
    z = np.interp(s, truth.s_m, truth.z_m)
    n = len(t)
    parts = {case} if case != "all" else {"drift", "steps", "spikes", "dropouts", "jitter"}
    east = np.zeros(n)
    north = np.zeros(n)
    if "drift" in parts:
        z = z + rng.uniform(-15.0, 15.0) * t / 3600.0 + _ou(n, 3.0, 1200.0, rng)
    if "steps" in parts:
        for at in rng.uniform(0.0, s[-1], rng.poisson(s[-1] / 8000.0)):
            z = z + np.where(s >= at, rng.normal(0.0, 8.0), 0.0)
    if "spikes" in parts:
        z = z + _excursions(t, 2000.0, s, rng)
    if "jitter" in parts:
        east, north = _ou(n, 3.0, 20.0, rng) + rng.normal(0, 1, n), _ou(n, 3.0, 20.0, rng) + rng.normal(0, 1, n)
        z = np.round(z / 0.2) * 0.2
    if case == "phone":
        # a phone's GPS altitude (calibrated on the Ventoux recording): a slow wander of 3 m, and, in stretches
        # of poor sky view (a gorge, a forest: a quarter of the ride), multipath of 12 m over 15 s
        poor = np.zeros(n, dtype=bool)
        while poor.mean() < 0.25:
            a = int(rng.integers(0, n))
            poor[a:a + int(rng.integers(300, 1200))] = True
        z = z + _ou(n, 3.0, 120.0, rng) + rng.normal(0.0, 0.3, n) + np.where(poor, _ou(n, 12.0, 15.0, rng), 0.0)
        east, north = _ou(n, 4.0, 20.0, rng) + rng.normal(0, 1.5, n), _ou(n, 4.0, 20.0, rng) + rng.normal(0, 1.5, n)
    keep = np.ones(n, dtype=bool)
    if "dropouts" in parts:
        missing = np.zeros(n, dtype=bool)
        while missing.mean() < 0.05:
            a = int(rng.integers(0, n))
            missing[a:a + int(rng.integers(10, 61))] = True
        z = np.where(missing, np.nan, z)
        for _ in range(3):
            a = int(rng.integers(0, n - 200))
            keep[a:a + int(rng.integers(30, 121))] = False
    lat = lat + north / EARTH_M_PER_DEG
    lon = lon + east / (EARTH_M_PER_DEG * np.cos(np.radians(lat)))
    cols = [lat[keep], lon[keep], z[keep], 1.6e9 + t[keep]] + [np.full(int(keep.sum()), np.nan)] * 3
    return GpsTrack(*cols, format="gpx", name=f"{truth.name} ({case})", kind="track")


# -- cleaning and scoring ----------------------------------------------------------------------
def project(truth: Truth, course, start_lat: float, start_lon: float) -> np.ndarray:
    """The true distance [m] of each point of a cleaned `course` (nearest point of the true road, in order)."""
    from scipy.spatial import cKDTree

    from pacing.geodesy import local_east_north

    # the cleaned course is in metres around its own first point: move it to the truth's frame
    ox, oy = local_east_north(np.array([truth.lat[0], start_lat]), np.array([truth.lon[0], start_lon]))
    fine = np.arange(0.0, truth.s_m[-1], 2.0)
    fx, fy = np.interp(fine, truth.s_m, truth.x_m), np.interp(fine, truth.s_m, truth.y_m)
    tree = cKDTree(np.column_stack([fx, fy]))
    pts = np.column_stack([course.x_m + ox[1], course.y_m + oy[1]])
    k = 8
    dist, idx = tree.query(pts, k=k)
    out = np.empty(len(pts))
    last = 0.0
    cum = course.cumulative_m
    for i in range(len(pts)):  # among the nearest candidates, the one closest to where the distance ridden says
        expect = last + (cum[i] - cum[i - 1] if i else 0.0)
        cand = fine[idx[i]]
        score = dist[i] + 0.05 * np.abs(cand - expect)
        last = float(cand[int(np.argmin(score))])
        out[i] = last
    return np.maximum.accumulate(out)


def score(truth: Truth, course, track) -> dict:
    s_true = project(truth, course, float(track.lat_deg[0]), float(track.lon_deg[0]))
    grid = np.arange(0.0, truth.s_m[-1], 100.0)
    order = np.argsort(s_true, kind="stable")
    zc = np.interp(grid, s_true[order], course.z_m[order])
    zt = np.interp(grid, truth.s_m, truth.z_m)
    gc, gt = np.diff(zc) / 100.0, np.diff(zt) / 100.0
    return {
        "rmse_pct": 100.0 * float(np.sqrt(np.mean((gc - gt) ** 2))),
        # the steepest 100 m, cleaned (on its own distance) and true: what the plan sees at the default resolution
        "steepest_pct": 100.0 * steepest_100m(course.cumulative_m, course.z_m),
        "true_steepest_pct": 100.0 * truth.steepest_100m(),
        "steepest_segment_pct": 100.0 * float(np.abs(course.grade).max()),
        "excess_pct": 100.0 * segment_excess(truth, course, s_true),
        "ascent_m": course.ascent_m,
        "true_ascent_m": truth.ascent_m(),
    }


def segment_excess(truth: Truth, course, s_true: np.ndarray, slack_m: float = 100.0) -> float:
    """How much steeper than the true road the cleaned course's steepest segment is, where it lies [-].

    Each cleaned segment's |grade| (what a solver sees) against the steepest
    stretch of the true road of the same length within `slack_m` of it (the
    cleaning may move a ramp's start by that much, and the projection onto
    the true road is good to a few metres); the largest difference over the
    course.  At most 0.03 is the issue's "no segment steeper than the true
    road + 3 %".
    """
    worst = -np.inf
    grade = np.abs(course.grade)
    for i in range(len(grade)):
        a, b = sorted((s_true[i], s_true[i + 1]))
        length = max(b - a, 10.0)
        starts = np.arange(max(a - slack_m, 0.0), min(b + slack_m, truth.s_m[-1]) - length + 1e-9, 2.0)
        if not len(starts):
            continue
        true = np.abs(np.interp(starts + length, truth.s_m, truth.z_m) - np.interp(starts, truth.s_m, truth.z_m))
        worst = max(worst, grade[i] - true.max() / length)
    return float(worst)


def optimal_time_s(course) -> float:
    from pacing import solve
    from pacing.rider import get_preset

    r = solve(course, get_preset(RIDER), "nlp")
    return r.total_time_s if r.success else math.nan


def clean(track, options: dict):
    from pacing.cleaning import course_from_track

    return course_from_track(track, path=track.name, options=options)


def run(courses, cases, *, solve: bool = True, options: dict | None = None, quiet: bool = False) -> list[dict]:
    rows = []
    for key in courses:
        truth = read_truth(key)
        t_true = optimal_time_s(true_course(truth)) if solve else math.nan
        if not quiet:
            print(f"{key}: true optimal time {t_true:.1f} s", flush=True)
        for case in ("none",) + tuple(cases):
            track = noisy_track(truth, case) if case != "none" else _clean_track(truth)
            for label, opts in (("today", BASELINE), ("new", options or {})):
                t0 = time.perf_counter()
                course = clean(track, opts)
                wall = time.perf_counter() - t0
                row = {"course": key, "case": case, "cleaning": label, "wall_s": wall,
                       "segments": course.n_segments, **score(truth, course, track)}
                row["time_error_s"] = (optimal_time_s(course) - t_true) if solve else math.nan
                rows.append(row)
                if not quiet:
                    print(_row_text(row), flush=True)
    return rows


def _clean_track(truth: Truth):
    """The truth itself, as a track without time stamps (a route): what cleaning does to a smooth file."""
    from pacing.gps import GpsTrack

    n = len(truth.lat)
    nan = np.full(n, np.nan)
    return GpsTrack(truth.lat, truth.lon, truth.z_m, nan, nan, nan, nan, format="gpx", name=truth.name, kind="route")


def _row_text(r: dict) -> str:
    return (f"{r['course']:<10} {r['case']:<9} {r['cleaning']:<6} rmse {r['rmse_pct']:5.2f} %  steepest "
            f"{r['steepest_pct']:5.1f} % (true {r['true_steepest_pct']:4.1f}, segment excess {r['excess_pct']:+.1f})  "
            f"ascent {r['ascent_m']:6.0f} m (true {r['true_ascent_m']:6.0f})  time {r['time_error_s']:+7.1f} s  "
            f"{r['wall_s']:.1f} s")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--courses", default=",".join(COURSES))
    parser.add_argument("--no-solve", action="store_true", help="skip the optimal times")
    parser.add_argument("--no-write", action="store_true", help="print only, leave docs/courses.md alone")
    args = parser.parse_args(argv)
    if not REAL.is_dir():
        print(f"{REAL} is not present; this benchmark needs the real course files", file=sys.stderr)
        return 2
    rows = run(args.courses.split(","), args.cases.split(","), solve=not args.no_solve)
    body = table(rows, ventoux_gorge())
    print(body)
    if not args.no_write:
        from _report import write_section

        write_section("cleaning", "Cleaning benchmark: noisy recordings of known roads",
                      "python benchmarks/bench_cleaning.py", body, doc=ROOT / "docs" / "courses.md")
    return 0


def ventoux_gorge() -> dict:
    """The steepest grade of the Gorges de la Nesque (km 55-75) of the recorded Ventoux ride, today and new."""
    from pacing import read_course

    out = {}
    for label, opts in (("today", BASELINE), ("new", {})):
        course = read_course(REAL / "ventoux-bedoin-nesque-recorded.gpx", **opts)
        km = course.start_m / 1000.0
        g = course.grade[(km >= 55) & (km <= 75)]
        out[label] = (100 * float(g.min()), 100 * float(g.max()), int(np.count_nonzero(np.abs(g) > 0.15)))
    return out


def table(rows: list[dict], gorge: dict | None = None) -> str:
    """The section: one row per course and case, today's defaults against the new ones."""
    from pacing import cleaning, roadprofile

    by = {(r["course"], r["case"], r["cleaning"]): r for r in rows}
    keys = list(dict.fromkeys((r["course"], r["case"]) for r in rows))
    new = cleaning.DEFAULTS["road"]
    lines = [
        f"Each course file's road, ridden in simulation at {POWER_W:g} W and recorded at 1 Hz with the noise of "
        "each case (`benchmarks/bench_cleaning.py` says how), cleaned by today's defaults (pacing 0.2: "
        "Savitzky-Golay 150 m, dead band 3.5 m, grades clipped to 25 %) and by the new ones (the road filter, "
        f"`pacing.roadprofile`: undulations under {new['smooth_m']:g} m out, vertical curves of K = "
        f"{new['curve_m']:g} m per %, grades within {100 * new['max_grade']:g} %, beyond "
        f"{100 * roadprofile.STEEP_GRADE:g} % only on evidence, samples weighed "
        "by the local noise).  Against the true road: grade RMSE over consecutive 100 m; the steepest 100 m "
        "of the cleaned course against the true road's steepest 100 m; how much steeper than the true road "
        "each cleaned segment is where it lies (its |grade| less that of the steepest stretch of true road of "
        "its length within 100 m of it; the largest over the course); ascent against the true ascent; "
        f"the optimal time (NLP, report's model, rider `{RIDER}`) against the optimal time on the true road.",
        "",
        "| course | noise | grade RMSE per 100 m, today / new [%] | steepest 100 m, today / new / true [%] "
        "| steepest segment above the true road there, today / new [%] "
        "| ascent, today / new / true [m] | optimal time error, today / new [s] |",
        "|---|---|---|---|---|---|---|",
    ]
    worse, walls, ascent, timing = [], [], [], []
    for course, case in keys:
        a, b = by[(course, case, "today")], by[(course, case, "new")]
        if case != "none" and not b["rmse_pct"] < a["rmse_pct"]:
            worse.append(f"{course}/{case}")
        if case != "none" and not abs(b["ascent_m"] - b["true_ascent_m"]) < abs(a["ascent_m"] - a["true_ascent_m"]):
            ascent.append(f"{course}/{case}")
        if case != "none" and not abs(b["time_error_s"]) < abs(a["time_error_s"]):
            timing.append(f"{course}/{case}")
        if case != "none" and (b["steepest_pct"] > b["true_steepest_pct"] + 3.0 or b["excess_pct"] > 3.0):
            walls.append(f"{course}/{case}")
        mark = "**" if b["rmse_pct"] < a["rmse_pct"] else ""
        lines.append(
            f"| {course} | {case} | {a['rmse_pct']:.2f} / {mark}{b['rmse_pct']:.2f}{mark} "
            f"| {a['steepest_pct']:.1f} / {b['steepest_pct']:.1f} / {b['true_steepest_pct']:.1f} "
            f"| {a['excess_pct']:+.1f} / {b['excess_pct']:+.1f} "
            f"| {a['ascent_m']:.0f} / {b['ascent_m']:.0f} / {b['true_ascent_m']:.0f} "
            f"| {a['time_error_s']:+.0f} / {b['time_error_s']:+.0f} |")
    lines += ["", (f"The new defaults have the lower grade RMSE on every noise case" if not worse else
                   f"The new defaults do NOT beat today's on: {', '.join(worse)}") + "; "
              + ("no cleaned course, and no segment of one, is steeper than its true road + 3 % on any noise "
                 "case."
                 if not walls else f"steeper than the true road + 3 % on: {', '.join(walls)}.")
              + " The ascent is closer to the true one " + ("on every noise case" if not ascent else
                                                          f"on all noise cases but {', '.join(ascent)}")
              + "; the optimal time " + ("on every noise case." if not timing else
                                         f"on all noise cases but {', '.join(timing)}.")]
    if gorge:
        (lo0, hi0, n0), (lo1, hi1, n1) = gorge["today"], gorge["new"]
        lines += ["", "The recorded Ventoux ride (`ventoux-bedoin-nesque-recorded.gpx`), Gorges de la Nesque, "
                  f"km 55-75: grades {lo0:+.1f}..{hi0:+.1f} % with {n0} segments steeper than 15 % today, "
                  f"{lo1:+.1f}..{hi1:+.1f} % with {n1} with the new defaults."]
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
