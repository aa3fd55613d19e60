"""GPS files (issue 5): GPX, TCX, FIT, gzip; real rides; bad files through the CLI.

The real files of ``../shared/tracks/real`` are checked against
``stats.json`` there, written by ``trackstats.py``, an independent
standard-library program: distance by haversine (ours is WGS84 geodesic, so
the two agree to a few tenths of a percent, and the issue allows 1 %), and
the 5 m hysteresis ascent, the reference our cleaned ascent must meet
within 10 %.
"""
from __future__ import annotations

import gzip
import json
from functools import lru_cache

import numpy as np
import pytest

from pacing import InputError, read_course
from pacing.cli import main
from pacing.io import read_track, sniff_format

from .conftest import TRACKS, shared_real
from .fitfile import write_fit
from .gpsfiles import gpx_doc, line, tcx_doc

REAL = [
    "riderman-itt-17km-course.gpx",
    "austin-flat-45km-power.tcx",
    "ventoux-bedoin-nesque-recorded.gpx",
    "nice-couillole-stage-course.gpx",
    "bogus-basin-climb-power-hr.tcx",
    "slovenia-hilly-27km-power-hr.tcx.gz",
    "stuttgart-21km-power-hr.gpx",
]
#: Planned courses (elevations from a terrain model); the others are recordings.
PLANNED = {"riderman-itt-17km-course.gpx", "nice-couillole-stage-course.gpx"}
VENTOUX = "ventoux-bedoin-nesque-recorded.gpx"
BUNDLED = TRACKS / "slovenia-hilly-27km-power-hr.tcx.gz"
AMATEUR = TRACKS / "riders" / "amateur-75kg-cp250.toml"


@lru_cache(maxsize=None)
def _real_course(name):
    return read_course(shared_real(name))


def _stats(name):
    stats = json.loads(shared_real("stats.json").read_text())
    return {s["file"]: s for s in stats}[name]


def run(capsys, *argv):
    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


# -- the real files -------------------------------------------------------------
@pytest.mark.parametrize("name", REAL)
def test_real_file_distance_and_ascent(name):
    course = _real_course(name)
    st = _stats(name)
    report = course.meta["cleaning"]
    assert report["points_read"] == st["points"]
    # geodesic vs haversine: the 1 %
    assert course.length_m == pytest.approx(st["distance_km"] * 1000, rel=0.01)
    # resampling keeps corners: within 0.5 % of the file's own geodesic length
    assert course.length_m == pytest.approx(report["distance_geodesic_m"], rel=0.005)
    # our hysteresis count is trackstats.py's (duplicates dropped first, so not always to the decimetre)
    assert report["ascent_hysteresis_5m_m"] == pytest.approx(st["ascent_5m_hysteresis_m"], rel=0.005)
    assert report["ascent_before_m"] == pytest.approx(st["ascent_raw_m"], rel=0.01)
    assert report["ascent_after_m"] == pytest.approx(course.ascent_m, abs=0.1)
    # ascent after cleaning.  A planned course's elevations come from a terrain model, without a recorder's
    # noise: the file is the truth, and the cleaning keeps its climbing (within 2 %, the undulations under
    # 100 m it takes out).  A recording's cleaned ascent lies between its 5 m hysteresis count, less 10 %
    # (the count misses real bumps under 5 m: riderman's terrain model has 292 m where the count finds 232),
    # and its raw ascent, which every noise inflates.  The Ventoux phone record is the exception, checked
    # below: the multipath of its gorge inflates even the hysteresis count.
    if name in PLANNED:
        assert course.ascent_m == pytest.approx(report["ascent_before_m"], rel=0.02)
    elif name != VENTOUX:
        assert 0.9 * st["ascent_5m_hysteresis_m"] <= course.ascent_m <= 1.01 * st["ascent_raw_m"]
    lo, hi = report["grade_range_after"]
    assert -0.25 - 1e-9 <= lo and hi <= 0.25 + 1e-9
    assert np.all(np.abs(course.grade) <= np.tan(np.arcsin(0.25 / np.hypot(1, 0.25))) + 1e-9)
    assert report["segment_length_max_m"] == 100.0
    assert np.all(course.horizontal_m <= 100.0 + 1e-6)


@pytest.mark.parametrize("name", [n for n in REAL if "power" in n])
def test_real_file_recorded_power_hr_cadence(name):
    st = _stats(name)
    rec = read_track(shared_real(name)).recorded_summary()
    assert rec["power_w_points"] == st["power_points"]
    assert rec["power_w_mean"] == pytest.approx(st["power_mean"], abs=0.05)
    assert rec["duration_s"] == pytest.approx(st["duration_s"], abs=0.01)
    if st["has_hr"]:
        assert rec["heart_rate_bpm_mean"] == pytest.approx(st["hr_mean"], abs=0.05)
    assert rec["cadence_rpm_mean"] == pytest.approx(st["cad_mean"], abs=0.05)


def test_no_walls_in_the_nesque_gorges():
    """Issue 16's done-when: the recorded Ventoux ride has no grade above 15 % in the Gorges de la Nesque.

    The gorge road (km 55-75) climbs and descends at about 4 %; the phone's GPS altitude swings by 20 m over
    90 m there (tunnels, cliffs), which pacing 0.2's cleaning turned into 104 segments steeper than 20 %.
    """
    course = _real_course(VENTOUX)
    km = course.start_m / 1000.0
    gorge = (km >= 55) & (km <= 75)
    assert np.max(np.abs(course.grade[gorge])) <= 0.15
    # and the road filter says what it did: the gorge's samples are the ones weighed as noise
    report = course.meta["cleaning"]
    assert report["elevation"] == "road" and report["noise_max_m"] > 10.0 and report["samples_moved_5m"] > 500
    # its ascent: below the raw and below the hysteresis count, which the multipath inflates
    assert course.ascent_m < report["ascent_hysteresis_5m_m"] < report["ascent_before_m"]


@pytest.mark.slow
def test_the_ventoux_solves_on_the_realistic_model(capsys, tmp_path):
    """``pacing solve ventoux-bedoin-nesque-recorded.gpx --preset realistic`` at the default segment length.

    It succeeds, with its targets and curve written, and the plan it writes (``segments.csv``, read back with
    the csv module) has no grade above 15 % in the Gorges de la Nesque, km 55-75 (issue 16's done-when, with
    the default rider).  The amateur rider's W'bal plan on the same course is replayed by
    ``test_convex.test_realistic_plans_replay_on_every_shared_course``; the grades do not depend on the rider.
    """
    import csv

    status, out, err = run(capsys, "solve", shared_real(VENTOUX), "--preset", "realistic", "--json", "--quiet",
                           "--out", tmp_path)
    assert status == 0, err
    summary = json.loads(out)
    assert summary["success"] and summary["course_cleaning"]["segment_length_max_m"] == 100.0
    with (tmp_path / "segments.csv").open(newline="") as fh:
        gorge = [abs(float(r["grade"])) for r in csv.DictReader(fh) if 55_000 <= float(r["start_m"]) <= 75_000]
    assert len(gorge) > 200 and max(gorge) <= 0.15


def test_missing_elevations_of_stuttgart_are_interpolated():
    course = _real_course("stuttgart-21km-power-hr.gpx")
    assert course.meta["cleaning"]["elevations_interpolated"] == 26  # "the first 26 points have no <ele>"


def test_bundled_slovenia_is_the_shared_file():
    assert BUNDLED.read_bytes() == shared_real("slovenia-hilly-27km-power-hr.tcx.gz").read_bytes()


def test_bundled_slovenia_loads_and_keeps_the_recorded_data():
    course = read_course(BUNDLED)
    assert course.meta["reader"] == "tcx"
    assert course.meta["recorded"]["power_w_points"] == 4792
    assert 27_000 < course.length_m < 28_000
    assert course.meta["cleaning"]["duplicates_dropped"] > 0


# -- CSV stays as it is -----------------------------------------------------------
def test_csv_point_matrix_is_unchanged_by_default():
    course = read_course(TRACKS / "ecmi2009-proxy.csv")
    points = np.loadtxt(TRACKS / "ecmi2009-proxy.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(course.points(), points)
    assert "cleaning" not in course.meta


def test_csv_is_cleaned_only_on_request():
    course = read_course(TRACKS / "ecmi2009-proxy.csv", segment_length_m=200.0, smooth_m=300.0)
    report = course.meta["cleaning"]
    assert report["smooth_m"] == 300.0 and report["deadband_m"] is None and report["max_grade_limit"] is None
    assert np.all(course.horizontal_m <= 200.0 + 1e-6)
    plain = read_course(TRACKS / "ecmi2009-proxy.csv")
    assert course.length_m == pytest.approx(plain.length_m, rel=0.005)


# -- GPX ------------------------------------------------------------------------------
def write(tmp_path, name, content):
    f = tmp_path / name
    f.write_bytes(content if isinstance(content, bytes) else content.encode())
    return f


def test_gpx_segments_and_tracks_join_in_order(tmp_path):
    pts = line(30)
    one = read_course(write(tmp_path, "one.gpx", gpx_doc(pts)), segment_length_m=0)
    split = read_course(write(tmp_path, "two.gpx", gpx_doc(pts[:10], pts[10:20], pts[20:])), segment_length_m=0)
    np.testing.assert_allclose(split.points(), one.points())
    assert split.meta["track_parts"] == 3 and one.meta["track_parts"] == 1


def test_gpx_route_when_no_track(tmp_path):
    course = read_course(write(tmp_path, "route.gpx", gpx_doc(line(20), route=True)))
    assert course.meta["track_kind"] == "route"
    assert course.length_m == pytest.approx(19 * 22.24, rel=0.01)


def test_gpx_power_hr_cadence_by_local_tag_name(tmp_path):
    ext = ('<gpxpx:PowerInWatts xmlns:gpxpx="urn:p">321</gpxpx:PowerInWatts>'
           '<t:TrackPointExtension xmlns:t="urn:t"><t:hr>140</t:hr><t:cad>88</t:cad></t:TrackPointExtension>')
    pts = [p + (ext,) for p in line(5)]
    track = read_track(write(tmp_path, "ext.gpx", gpx_doc(pts)))
    np.testing.assert_array_equal(track.power_w, 321.0)
    np.testing.assert_array_equal(track.heart_rate_bpm, 140.0)
    np.testing.assert_array_equal(track.cadence_rpm, 88.0)


def test_missing_elevations_interpolated_in_distance(tmp_path):
    pts = line(9, grade_m=1.0)
    holes = [p if i not in (0, 4, 8) else p[:2] + (None,) for i, p in enumerate(pts)]
    f = write(tmp_path, "holes.gpx", gpx_doc(holes))
    course = read_course(f, segment_length_m=0, smooth_m=0, deadband_m=0, elevation="savgol")
    assert course.meta["cleaning"]["elevations_interpolated"] == 3
    z = course.z_m
    assert z[4] == pytest.approx((z[3] + z[5]) / 2, abs=1e-6)  # evenly spaced points
    assert z[0] == pytest.approx(z[1]) and z[8] == pytest.approx(z[7])  # held at the ends
    # the road filter bridges the holes by the road's shape: on this straight grade, the grade itself
    road = read_course(f, segment_length_m=0, smooth_m=0, deadband_m=0)
    assert road.meta["cleaning"]["elevations_interpolated"] == 3
    np.testing.assert_allclose(np.diff(road.z_m), 1.0, atol=0.01)


def test_duplicates_dropped_and_counted(tmp_path):
    pts = line(10)
    doubled = [pts[0], pts[0], pts[1], pts[2], pts[2], pts[2]] + pts[3:]
    course = read_course(write(tmp_path, "dup.gpx", gpx_doc(doubled)), segment_length_m=0)
    assert course.meta["cleaning"]["duplicates_dropped"] == 3
    assert course.n_segments == 9


def test_gzip_gpx_reads_as_plain(tmp_path):
    doc = gpx_doc(line(40))
    plain = read_course(write(tmp_path, "a.gpx", doc))
    packed = read_course(write(tmp_path, "a.gpx.gz", gzip.compress(doc.encode())))
    np.testing.assert_array_equal(plain.points(), packed.points())


def test_content_wins_over_extension(tmp_path):
    assert sniff_format(tcx_doc([(46, 14, 500, None)]).encode(), "ride.gpx") == "tcx"
    assert sniff_format(gpx_doc(line(3)).encode(), "ride.txt") == "gpx"
    assert sniff_format(b"<!-- c -->\n<?pi x?><!DOCTYPE gpx>\n<gpx/>", "x") == "gpx"
    assert sniff_format(write_fit([{"lat": 1, "lon": 2}]), "ride.csv") == "fit"
    assert sniff_format(b"garbage", "ride.gpx.gz") == "gpx"
    assert sniff_format(b"x_m,y_m,z_m\n", "ride") == "csv"
    course = read_course(write(tmp_path, "really-a-tcx.gpx", tcx_doc([(46 + i * 1e-3, 14, 500, 200) for i in range(5)])))
    assert course.meta["reader"] == "tcx"


def test_latin1_gpx(tmp_path):
    doc = gpx_doc(line(5), head='<?xml version="1.0" encoding="ISO-8859-1"?>\n').replace("test", "Côte")
    track = read_track(write(tmp_path, "latin.gpx", doc.encode("latin-1")))
    assert track.name == "Côte"


@pytest.mark.parametrize("codec, bom", [("utf-16-le", b"\xff\xfe"), ("utf-16-be", b"\xfe\xff"), ("utf-16", b"")])
def test_utf16_gpx(tmp_path, codec, bom):
    """A GPX written as UTF-16 with its byte order mark (issue 16: it was refused)."""
    doc = gpx_doc(line(20), head='<?xml version="1.0" encoding="UTF-16"?>\n').replace("test", "Côte")
    plain = read_course(write(tmp_path, "a.gpx", gpx_doc(line(20))))
    data = bom + doc.encode(codec)
    f = write(tmp_path, "wide.gpx", data)
    assert sniff_format(data, "wide.txt") == "gpx"
    course = read_course(f)
    np.testing.assert_array_equal(course.points(), plain.points())
    assert course.meta["track_name"] == "Côte"


def test_namespace_prefixed_gpx_root(tmp_path):
    """``<g:gpx xmlns:g="...">``: every element by its local name (issue 16: it was refused)."""
    doc = gpx_doc(line(20))
    prefixed = (doc.replace('xmlns="http://www.topografix.com/GPX/1/1"', 'xmlns:g="http://www.topografix.com/GPX/1/1"')
                .replace("<", "<g:").replace("<g:/", "</g:").replace("<g:?xml", "<?xml"))
    assert "<g:gpx" in prefixed and "<g:trkpt" in prefixed
    a = read_course(write(tmp_path, "a.gpx", doc))
    b = read_course(write(tmp_path, "b.gpx", prefixed))
    np.testing.assert_array_equal(a.points(), b.points())


def test_a_jump_between_tracks_is_reported(capsys, tmp_path):
    """Two <trk> 55 km apart: joined as before, but the report and stderr say so (issue 16)."""
    doc = gpx_doc(line(30), line(30, lat0=46.5)).replace("</trkseg><trkseg>", "</trkseg></trk><trk><trkseg>")
    f = write(tmp_path, "two-rides.gpx", doc)
    course = read_course(f)
    report = course.meta["cleaning"]
    assert report["part_gaps_m"] == [pytest.approx(54_933, rel=1e-3)]  # 0.4935 deg of latitude at 46.25 N
    assert len(report["warnings"]) == 1 and "track parts 1 and 2 are 54.9 km apart" in report["warnings"][0]
    status, out, err = run(capsys, "simulate", f, "--power", "250")
    assert status == 0 and "cleaning" in out
    assert err.splitlines() == [f"pacing: warning: {report['warnings'][0]}"]
    status, out, err = run(capsys, "simulate", f, "--power", "250", "--json")  # and the summary carries it
    assert status == 0 and json.loads(out)["course_cleaning"]["warnings"] == report["warnings"]
    # parts that follow on (a device paused and resumed) get no warning
    near = read_course(write(tmp_path, "paused.gpx", gpx_doc(line(30)[:15], line(30)[15:])))
    assert near.meta["cleaning"]["warnings"] == [] and near.meta["cleaning"]["part_gaps_m"][0] < 30


@pytest.mark.parametrize("name", [n for n in REAL if n.endswith(".gpx")])
def test_gpx_reader_agrees_with_gpxpy(name):
    """The streaming GPX reader against gpxpy, an independent GPX library, on every real GPX file."""
    gpxpy = pytest.importorskip("gpxpy")
    from pacing.gps import _posix

    path = shared_real(name)
    ours = read_track(path)
    theirs = gpxpy.parse(path.read_text(encoding="utf-8"))
    points = [p for trk in theirs.tracks for seg in trk.segments for p in seg.points]
    assert ours.n_points == len(points)
    np.testing.assert_array_equal(ours.lat_deg, [p.latitude for p in points])
    np.testing.assert_array_equal(ours.lon_deg, [p.longitude for p in points])
    np.testing.assert_array_equal(ours.ele_m, [np.nan if p.elevation is None else p.elevation for p in points])
    np.testing.assert_array_equal(ours.time_s, [_posix(p.time) for p in points])
    assert ours.parts == sum(1 for trk in theirs.tracks for seg in trk.segments if seg.points)


# -- TCX ------------------------------------------------------------------------------
def test_tcx_skips_trackpoints_without_position(tmp_path):
    pts = [(46 + i * 1e-3, 14, 500 + i, 200 + i) for i in range(6)]
    pts.insert(3, (None, None, None, None))
    course = read_course(write(tmp_path, "pause.tcx", tcx_doc(pts)), segment_length_m=0)
    report = course.meta["cleaning"]
    assert report["points_without_position"] == 1 and report["points_read"] == 7
    assert course.n_segments == 5
    assert course.meta["recorded"]["power_w_mean"] == pytest.approx(202.5)


def test_tcx_reads_the_first_child_of_each_name_and_searches_the_extensions():
    """ElementTree's reading, element by element: the first Position, AltitudeMeters and Extensions of a
    trackpoint; heart rate as the HeartRateBpm's Value; power as the first finite number under a power tag of
    the first Extensions; further fields anywhere under the trackpoint; the first Id or Name."""
    from pacing.gps import parse_tcx

    point = ('<Trackpoint><Time>2020-01-01T00:00:05Z</Time>'
             '<Position><LatitudeDegrees>46.5</LatitudeDegrees><LatitudeDegrees>9</LatitudeDegrees>'
             '<LongitudeDegrees>14.5</LongitudeDegrees></Position>'
             '<Position><LatitudeDegrees>1</LatitudeDegrees><LongitudeDegrees>2</LongitudeDegrees></Position>'
             '<AltitudeMeters>501.5</AltitudeMeters><AltitudeMeters>9</AltitudeMeters>'
             '<HeartRateBpm><Value>151</Value></HeartRateBpm><Cadence>88</Cadence>'
             '<DistanceMeters>12.5</DistanceMeters>'
             '<Extensions><TPX><Speed>7.5</Speed><Watts>n/a</Watts><Watts>240</Watts></TPX></Extensions>'
             '<Extensions><TPX><Watts>999</Watts></TPX></Extensions></Trackpoint>')
    nopos = '<Trackpoint><Position><LatitudeDegrees>46</LatitudeDegrees></Position><Cadence>1</Cadence></Trackpoint>'
    doc = ('<TrainingCenterDatabase xmlns="http://www.garmin.com/xmlschemas/TrainingCenterDatabase/v2">'
           '<Activities><Activity><Name>  the   ride </Name><Id>later</Id><Lap><Track>' + point + nopos +
           '</Track></Lap></Activity></Activities></TrainingCenterDatabase>')
    track = parse_tcx(doc.encode(), "t.tcx", fields={"speed": {"speed"}, "distance": {"distancemeters"}})
    assert track.n_points == 1 and track.points_without_position == 1 and track.name == "the ride"
    assert (track.lat_deg[0], track.lon_deg[0], track.ele_m[0]) == (46.5, 14.5, 501.5)
    assert (track.power_w[0], track.heart_rate_bpm[0], track.cadence_rpm[0]) == (240, 151, 88)
    assert track.extra["speed"][0] == 7.5 and track.extra["distance"][0] == 12.5
    assert track.time_s[0] == 1577836805.0


def test_tcx_course_file(tmp_path):
    course = read_course(write(tmp_path, "course.tcx", tcx_doc([(46 + i * 1e-3, 14, 500, None) for i in range(5)],
                                                               courses=True)))
    assert course.length_m == pytest.approx(4 * 111.2, rel=0.01)


# -- FIT ------------------------------------------------------------------------------
def _slovenia_points():
    track = read_track(BUNDLED)
    return track, [{"lat": la, "lon": lo, "ele": e, "t": t - track.time_s[0], "power": p, "hr": h, "cad": c}
                   for la, lo, e, t, p, h, c in zip(track.lat_deg, track.lon_deg, track.ele_m, track.time_s,
                                                    track.power_w, track.heart_rate_bpm, track.cadence_rpm)]


@pytest.mark.slow
def test_fit_reads_like_the_tcx_it_was_written_from(tmp_path):
    track, points = _slovenia_points()
    fit = write(tmp_path, "slovenia.fit", write_fit(points, time0_posix_s=track.time_s[0]))
    a, b = read_course(BUNDLED), read_course(fit)
    assert b.meta["reader"] == "fit"
    # FIT stores positions in 2^-31 semicircles (8 mm) and elevation in 0.2 m
    assert b.length_m == pytest.approx(a.length_m, rel=2e-4)
    assert b.ascent_m == pytest.approx(a.ascent_m, rel=0.01)
    assert b.meta["recorded"]["power_w_mean"] == a.meta["recorded"]["power_w_mean"]
    assert b.meta["recorded"]["duration_s"] == a.meta["recorded"]["duration_s"]


def test_fit_gzip_and_missing_fields(tmp_path):
    pts = [{"lat": 46 + i * 1e-3, "lon": 14.0, "ele": None if i == 2 else 500.0 + i} for i in range(6)]
    pts.insert(1, {"lat": None, "lon": None})
    course = read_course(write(tmp_path, "r.fit.gz", gzip.compress(write_fit(pts))), segment_length_m=0)
    report = course.meta["cleaning"]
    assert report["points_without_position"] == 1 and report["elevations_interpolated"] == 1


# -- bad files: one line, exit status 2 ---------------------------------------------------
BILLION_LAUGHS = ('<?xml version="1.0"?><!DOCTYPE gpx [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;">'
                  '<!ENTITY c "&b;&b;&b;&b;&b;&b;">]><gpx><trk><name>&c;</name></trk></gpx>')
EXTERNAL = ('<?xml version="1.0"?><!DOCTYPE gpx [<!ENTITY e SYSTEM "file:///etc/passwd">]>'
            '<gpx><trk><name>&e;</name></trk></gpx>')
_good = gpx_doc(line(30))
_fit = write_fit([{"lat": 46 + i * 1e-3, "lon": 14.0, "ele": 500.0} for i in range(20)])
_bad_crc = bytearray(_fit)
_bad_crc[40] ^= 0x55

BAD_GPS = [
    ("truncated.gpx", _good[: len(_good) // 2], ["malformed or truncated GPX"]),
    ("not-xml.gpx", "hello", ["malformed or truncated GPX"]),
    ("bomb.gpx", BILLION_LAUGHS, ["refused", "entity"]),
    ("external.gpx", EXTERNAL, ["refused", "entity"]),
    ("empty-trk.gpx", gpx_doc([]), ["no track or route points"]),
    ("waypoints.gpx", gpx_doc(extra='<wpt lat="1" lon="2"/>'), ["no track or route points"]),
    ("same.gpx", gpx_doc([(46.0, 14.0, 500.0)] * 5), ["all 5 points are at the same position"]),
    ("one.gpx", gpx_doc([(46.0, 14.0, 500.0)]), ["all 1 points are at the same position"]),
    ("no-ele.gpx", gpx_doc([p[:2] + (None,) for p in line(5)]), ["no point has an elevation"]),
    ("lat.gpx", gpx_doc(line(3) + [(95.0, 14.0, 500.0)]), ["point 4", "not a position on earth"]),
    ("ele.gpx", gpx_doc(line(3) + [(46.1, 14.0, 1e6)]), ["point 4", "elevation"]),
    ("bad-lat.gpx", _good.replace('lat="46.0002"', 'lat="north"'), ["malformed GPX"]),
    ("kml.gpx", '<?xml version="1.0"?><kml><Document/></kml>', ["root element <kml>"]),
    ("truncated.tcx", tcx_doc([(46, 14, 500, None)] * 3)[:-60], ["malformed or truncated TCX"]),
    ("bomb.tcx", BILLION_LAUGHS.replace("gpx", "TrainingCenterDatabase"), ["refused", "TCX", "entity"]),
    ("external.tcx", EXTERNAL.replace("gpx", "TrainingCenterDatabase"), ["refused", "TCX", "entity"]),
    ("nopos.tcx", tcx_doc([(None, None, None, None)] * 3), ["3 trackpoints, none with a position"]),
    ("nopoints.tcx", tcx_doc([]), ["no trackpoints"]),
    ("badlat.tcx", tcx_doc([(46, 14, 500, None), ("x", 14, 500, None)]), ["trackpoint 2", "not numbers"]),
    ("truncated.fit", _fit[:-25], ["truncated FIT file"]),
    ("crc.fit", bytes(_bad_crc), ["CRC mismatch"]),
    ("empty.fit", write_fit([]), ["no records"]),
    ("nopos.fit", write_fit([{"lat": None, "lon": None}] * 3), ["3 records, none with a position"]),
    ("garbage.fit", b"\x0e\x10" + bytes(range(200)), ["FIT"]),
    ("corrupt.gpx.gz", gzip.compress(_good.encode())[:-10], ["corrupt gzip file"]),
]


@pytest.mark.parametrize("name, content, needles", BAD_GPS, ids=[b[0] for b in BAD_GPS])
def test_bad_gps_file_one_line_exit_2(capsys, tmp_path, name, content, needles):
    f = write(tmp_path, name, content)
    status, out, err = run(capsys, "simulate", f, "--power", "250")
    assert status == 2, err
    assert "Traceback" not in err and out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("pacing: error: ") and str(f) in lines[0]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


def test_bad_cleaning_options(capsys, tmp_path):
    f = write(tmp_path, "ok.gpx", _good)
    status, _, err = run(capsys, "simulate", f, "--power", "250", "--smooth", "-5")
    assert status == 2 and "--smooth must be in [0, 5000] m, got -5.0" in err
    status, _, err = run(capsys, "simulate", f, "--power", "250", "--smooth", "100", "--no-smooth")
    assert status == 2 and "--no-smooth" in err
    with pytest.raises(InputError, match="segment_length_m must be a finite number"):
        read_course(f, segment_length_m=float("nan"))


# -- every command takes GPS files ----------------------------------------------------
def test_cli_simulate_gpx_with_rider_toml(capsys, tmp_path):
    f = write(tmp_path, "ride.gpx", gpx_doc(line(200, grade_m=0.8)))
    status, out, err = run(capsys, "simulate", f, "--power", "250", "--rider", AMATEUR, "--json")
    assert status == 0, err
    summary = json.loads(out)
    assert summary["rider"] == "amateur-75kg-cp250"
    cleaning = summary["course_cleaning"]
    assert cleaning["points_read"] == 200 and cleaning["smooth_m"] == 100.0 and cleaning["elevation"] == "road"
    assert summary["segments"] == cleaning["segments"]


def test_cli_solve_tcx_gz_constant(capsys):
    status, out, err = run(capsys, "solve", BUNDLED, "--method", "constant", "--rider", AMATEUR, "--json")
    assert status == 0, err
    summary = json.loads(out)
    assert summary["course_cleaning"]["duplicates_dropped"] == 201
    assert summary["avg_power_w"] == pytest.approx(250.0)


def test_cli_solve_tcx_gz_nlp(capsys):
    status, out, err = run(capsys, "solve", BUNDLED, "--method", "nlp", "--rider", AMATEUR, "--json", "--quiet")
    assert status == 0, err
    nlp = json.loads(out)
    status, out, _ = run(capsys, "solve", BUNDLED, "--method", "constant", "--rider", AMATEUR, "--json")
    constant = json.loads(out)
    assert nlp["success"] and nlp["course_cleaning"] == constant["course_cleaning"]
    assert nlp["total_time_s"] < constant["total_time_s"]


@pytest.mark.slow
@pytest.mark.parametrize("name", REAL)
def test_real_file_solves(name):
    from pacing import load_rider
    from pacing import solve

    course, rider = _real_course(name), load_rider(AMATEUR)
    constant = solve(course, rider, "constant")
    nlp = solve(course, rider, "nlp")
    assert nlp.success, nlp.message
    assert nlp.total_time_s < constant.total_time_s
    assert nlp.max_exertion <= 1 + 1e-6


def test_cli_cleaning_options_reach_the_course(capsys, tmp_path):
    f = write(tmp_path, "ride.gpx", gpx_doc(line(200, grade_m=0.8)))
    status, out, _ = run(capsys, "simulate", f, "--power", "250", "--json", "--segment-length", "50",
                         "--no-smooth", "--max-grade", "10")
    assert status == 0
    c = json.loads(out)["course_cleaning"]
    assert c["segment_length_max_m"] == 50.0 and c["smooth_m"] is None and c["deadband_m"] is None
    assert c["max_grade_limit"] == pytest.approx(0.10)
    assert json.loads(out)["segments"] >= 4400 / 50


def test_cli_csv_summary_has_no_cleaning(capsys):
    status, out, _ = run(capsys, "simulate", TRACKS / "ecmi2009-proxy.csv", "--power", "435", "--json")
    assert status == 0 and "course_cleaning" not in json.loads(out)


def test_cli_table_shows_the_cleaning_line(capsys, tmp_path):
    f = write(tmp_path, "ride.gpx", gpx_doc(line(200, grade_m=0.8)))
    status, out, _ = run(capsys, "simulate", f, "--power", "250")
    assert status == 0
    cleaning = [ln for ln in out.splitlines() if ln.startswith("cleaning")]
    assert len(cleaning) == 1 and "5 m hysteresis" in cleaning[0]
    status, out, _ = run(capsys, "simulate", TRACKS / "ecmi2009-proxy.csv", "--power", "435")
    assert "cleaning" not in out


def test_cli_compare_takes_a_gps_file(capsys):
    status, out, err = run(capsys, "compare", BUNDLED, "--rider", AMATEUR, "--json", "--quiet", "--loops", "2")
    assert status == 0, err
    rows = {r["method"]: r for r in json.loads(out)}
    assert rows["nlp"]["total_time_s"] <= rows["constant"]["total_time_s"]
