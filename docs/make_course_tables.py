#!/usr/bin/env python3
"""Write the real-course tables: docs/validation.md (section ``courses``) and docs/courses.md (``sweep``).

For every file of ../shared/tracks/real (the bundled Slovenia ride is one of
them), checked against that folder's stats.json (written by its
trackstats.py, an independent standard-library program):

* ``validation.md``: distance (ours, WGS84 geodesic, vs the haversine
  length), ascent before and after cleaning against the 5 m hysteresis
  reference, and the constant-power and optimal times of the rider
  ``tracks/riders/amateur-75kg-cp250.toml``, each from the command shown;
* ``courses.md``: how the ascent and the steepest grades after cleaning
  depend on the road filter's scale and vertical curve (against pacing
  0.2's Savitzky-Golay cleaning), and how much length uniform resampling
  would lose: the evidence for the defaults, beside the benchmark on
  noisy copies of known roads (``benchmarks/bench_cleaning.py``).

Run with pacing installed (``make venv``), from the repository root:
``.venv/bin/python docs/make_course_tables.py`` (a minute or two; it needs
../shared/tracks/real).
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from pacing import cleaning
from pacing.geodesy import local_east_north
from pacing.io import read_track

ROOT = Path(__file__).resolve().parents[1]

REAL = ROOT.parent / "shared" / "tracks" / "real"
RIDER = "tracks/riders/amateur-75kg-cp250.toml"
BUNDLED = {"slovenia-hilly-27km-power-hr.tcx.gz"}
ORDER = [
    "riderman-itt-17km-course.gpx", "nice-couillole-stage-course.gpx", "austin-flat-45km-power.tcx",
    "stuttgart-21km-power-hr.gpx", "slovenia-hilly-27km-power-hr.tcx.gz", "bogus-basin-climb-power-hr.tcx",
    "ventoux-bedoin-nesque-recorded.gpx",
]
SHORT = {name: name.split("-")[0] for name in ORDER}


def hms(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def pacing_json(*args: str) -> dict:
    out = subprocess.run([sys.executable, "-m", "pacing", *args, "--json", "--quiet"], cwd=ROOT,
                         capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"pacing {' '.join(args)} failed ({out.returncode}): {out.stderr.strip()}")
    return json.loads(out.stdout)


def track_arg(name: str) -> str:
    return f"tracks/{name}" if name in BUNDLED else f"../shared/tracks/real/{name}"


def replace_section(doc: Path, name: str, body: str) -> None:
    """Replace the text between ``<!-- begin NAME -->`` and ``<!-- end NAME -->`` (appended if absent)."""
    begin, end = f"<!-- begin {name} -->", f"<!-- end {name} -->"
    text = doc.read_text() if doc.exists() else ""
    block = f"{begin}\n{body.rstrip()}\n{end}"
    if begin in text and end in text:
        text = re.sub(re.escape(begin) + r".*?" + re.escape(end), lambda _: block, text, count=1, flags=re.S)
    else:
        text = text.rstrip("\n") + ("\n\n" if text else "") + block + "\n"
    with tempfile.NamedTemporaryFile("w", dir=doc.parent, delete=False, suffix=".tmp") as fh:
        fh.write(text)
    os.replace(fh.name, doc)


def validation_section(stats: dict) -> str:
    rows_a, rows_b = [], []
    for name in ORDER:
        st = stats[name]
        track = track_arg(name)
        const = pacing_json("solve", track, "--method", "constant", "--rider", RIDER)
        nlp = pacing_json("solve", track, "--method", "nlp", "--rider", RIDER)
        c = const["course_cleaning"]
        ref = st["ascent_5m_hysteresis_m"]
        km, ref_km = const["distance_m"] / 1000, st["distance_km"]
        gain = const["total_time_s"] - nlp["total_time_s"]
        ok = "" if nlp["success"] else " (failed)"
        rows_a.append(
            f"| `{name}` | {km:.2f} | {ref_km:.2f} | {100 * (km / ref_km - 1):+.2f} % "
            f"| {c['ascent_before_m']:.0f} | {ref:.0f} | {c['ascent_after_m']:.0f} "
            f"| {100 * (c['ascent_after_m'] / ref - 1):+.1f} % "
            f"| {hms(const['total_time_s'])} | {hms(nlp['total_time_s'])}{ok} | {gain:.0f} s ({100 * gain / const['total_time_s']:.2f} %) |")
        lo0, hi0 = c["grade_range_before"]
        lo1, hi1 = c["grade_range_after"]
        rows_b.append(
            f"| {SHORT[name]} | {c['points_read']} | {c['duplicates_dropped']} | {c['points_without_position']} "
            f"| {c['elevations_interpolated']} | {c['segments']} ({c['segment_length_mean_m']:.0f} m) "
            f"| {100 * lo0:.0f} / {100 * hi0:.0f} % | {100 * lo1:.0f} / {100 * hi1:.0f} % "
            f"| {c['samples_moved_5m']} ({c['largest_move_m']:.0f} m) | {c['noise_down_weighted_pct']:.0f} % "
            f"({c['noise_max_m']:.0f} m) |")
    head = f"""## Real courses (issue 5)

Every file of `../shared/tracks/real/` loads and solves.  Reference values
come from that folder's `stats.json` (its `trackstats.py`, an independent
standard-library program): the haversine length on a sphere of radius
6371.0088 km, and the ascent counted with a 5 m hysteresis.  Ours: WGS84
geodesic distance of the cleaned course, and its ascent after the default
cleaning (segments of at most 100 m; the road filter, `pacing.roadprofile`:
undulations under 100 m out, vertical curves of K = 3 m per %, grades
within 25 % and beyond 15 % only on evidence, samples weighed by the local
noise; `docs/courses.md` says why).  The 5 m hysteresis misses real bumps
under 5 m (the terrain model of riderman climbs 292 m where it counts
232) and counts a recorder's wander as climbing (Ventoux): it brackets the
truth, it is not the truth.  Rider:
`{RIDER}` (83 kg with the bike, CP 250 W, W' 15 kJ); "constant" rides
at CP, so it ends fresh, and "optimal" is the NLP, which ends with the
capacity spent.  Only the Slovenia ride is bundled (`tracks/README.md` has
the licences); the others are read from `../shared/tracks/real/`.

| file | km ours | km haversine | diff | ascent raw m | ascent 5 m-hyst (ref) | ascent cleaned | vs ref | constant CP | optimal (NLP) | gain |
|---|---|---|---|---|---|---|---|---|---|---|
"""
    mid = """
What the cleaning did (`course_cleaning` in every `--json` summary);
grades are per segment, before = the raw elevation on the same segments;
"moved" counts the samples the road profile lies more than 5 m from (and
the largest such distance), "noisy" the share of samples weighed down as
noise (and the largest local noise scale):

| file | points | duplicates | no position | elevations filled | segments (mean length) | grade before | grade after | moved > 5 m | noisy |
|---|---|---|---|---|---|---|---|---|---|
"""
    tail = f"""
Commands, for any row: `pacing solve TRACK --method constant --rider {RIDER} --json`
and the same with `--method nlp`, with TRACK `tracks/<file>` for the
bundled ride and `../shared/tracks/real/<file>` for the others.

Notes.  The distances agree within 0.3 %: geodesic and haversine differ
by up to 0.5 % by latitude and heading, and the resampling keeps every
corner within 2 m.  The Ventoux phone recording is the worst elevation in
the set: in the Gorges de la Nesque (km 62-76) its GPS altitude swings by
20-40 m over a few hundred metres (tunnels, cliffs) while the rider holds
35-40 km/h; the road filter weighs those samples as noise and the gorge's
grades stay within -10..+11 % (pacing 0.2 left 104 segments beyond 20 %
there).  The table is written by `docs/make_course_tables.py`.
"""
    return head + "\n".join(rows_a) + "\n" + mid + "\n".join(rows_b) + "\n" + tail


def sweep_section(stats: dict) -> str:
    """Ascent and steepest grade against the road filter's settings, and the length kept by resampling."""
    prepared = {}
    for name in ORDER:
        track = read_track(REAL / name)
        keep = cleaning.drop_duplicates(track.lat_deg, track.lon_deg)
        lat, lon = track.lat_deg[keep], track.lon_deg[keep]
        x, y = local_east_north(lat, lon)
        prepared[name] = (x, y, np.asarray(track.ele_m[keep], dtype=float))

    settings = [("savgol", 150.0, None, 3.5, "pacing 0.2: Savitzky-Golay 150 m, dead band 3.5 m")]
    settings += [("road", w, k, 0.0, f"road, {w:g} m, K = {k:g} m") for w in (50.0, 100.0, 200.0) for k in (1.0, 3.0, 10.0)]
    default = ("road", cleaning.ROAD_SMOOTH_M, cleaning.ROAD_CURVE_M)
    header = ("| cleaning | " + " | ".join(SHORT[n] for n in ORDER) + " | Nesque, km 55-75 |")
    lines = [header, "|" + "---|" * (len(ORDER) + 2)]
    for method, w, k, band, label in settings:
        cells, gorge = [], ""
        for name in ORDER:
            x, y, z = prepared[name]
            if method == "savgol":
                known = np.isfinite(z)
                s_ = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
                z = np.interp(s_, s_[known], z[known])
            xo, yo, zo, rep = cleaning.clean_points(x, y, z, segment_length_m=cleaning.SEGMENT_LENGTH_M, smooth_m=w,
                                                    deadband_m=band, max_grade=cleaning.MAX_GRADE, curve_m=k,
                                                    elevation=method)
            st = stats[name]
            steepest = 100 * max(abs(rep["grade_range_after"][0]), abs(rep["grade_range_after"][1]))
            cells.append(f"{rep['ascent_after_m']:.0f} m ({100 * (rep['ascent_after_m'] / st['ascent_5m_hysteresis_m'] - 1):+.0f} %), "
                         f"{steepest:.0f} %")
            if name == "ventoux-bedoin-nesque-recorded.gpx":
                s_out = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(xo), np.diff(yo)))])
                mid = (s_out[:-1] >= 55_000) & (s_out[:-1] <= 75_000)
                g = np.diff(zo)[mid] / np.hypot(np.diff(xo), np.diff(yo))[mid]
                gorge = f"{100 * g.min():+.0f}..{100 * g.max():+.0f} %"
        mark = "**" if (method, w, k) == default else ""
        lines.append(f"| {mark}{label}{mark} | " + " | ".join(cells) + f" | {gorge} |")

    length = ["| resampling | " + " | ".join(SHORT[n] for n in ORDER) + " |", "|" + "---|" * (len(ORDER) + 1)]
    for label, seg, tol in (("uniform, 50 m", 50.0, None), ("uniform, 100 m", 100.0, None),
                            ("corners kept (2 m), at most 100 m", 100.0, cleaning.TOLERANCE_M)):
        cells = []
        for name in ORDER:
            x, y, _ = prepared[name]
            s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
            if tol is None:
                so = np.linspace(0.0, s[-1], max(1, int(round(s[-1] / seg))) + 1)
            else:
                so = cleaning.split_long(s[cleaning.simplify(x, y, tol)], seg)
            kept = np.hypot(np.diff(np.interp(so, s, x)), np.diff(np.interp(so, s, y))).sum()
            cells.append(f"{100 * (kept / s[-1] - 1):+.2f} % ({len(so) - 1})")
        length.append(f"| {label} | " + " | ".join(cells) + " |")
    return ("Ascent after cleaning (and against the 5 m hysteresis count), and the steepest segment, segments of "
            "at most 100 m, grades within 25 %; the road filter without a dead band, the default in bold; last "
            "column, the grades of the Gorges de la Nesque on the recorded Ventoux ride:\n\n" + "\n".join(lines)
            + "\n\nLength kept by resampling, against the file's own geodesic length (segments):\n\n"
            + "\n".join(length) + "\n\nWritten by `docs/make_course_tables.py`.\n")


def main() -> int:
    if not REAL.is_dir():
        print(f"{REAL} is not present; these tables need the real files", file=sys.stderr)
        return 2
    stats = {s["file"]: s for s in json.loads((REAL / "stats.json").read_text())}
    replace_section(ROOT / "docs" / "courses.md", "sweep", sweep_section(stats))
    replace_section(ROOT / "docs" / "validation.md", "courses", validation_section(stats))
    print("wrote docs/courses.md (sweep) and docs/validation.md (courses)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
