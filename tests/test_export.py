"""The plan on the bike (issue 18): every file read back by decoders we did not write.

FIT files are decoded by ``fitdecode`` (the package's reader, CRC checked)
and by ``fit-tool``'s own decoder, and their header and file CRCs are
recomputed with the SDK's CRC-16 of ``tests/fitfile.py``.  ZWO is parsed as
XML, ERG and MRC as text.  Every step, record and course point is checked
against the plan table it came from (``plan.csv`` itself for the command
line), with tolerances set by each format's resolution:

* FIT distances are centimetres (0.005 m), altitudes fifths of a metre
  (0.1 m), positions semicircles (180 / 2^31 degrees, under 1 cm; 0.02 m
  after the projection back to metres), times whole seconds (0.51 s);
* ZWO durations whole seconds (1 s a step, the total to the second), power
  4 decimals of FTP; ERG and MRC times 4 decimals of a minute (0.003 s),
  ERG watts whole (0.5 W), MRC percent 2 decimals.
"""
from __future__ import annotations

import io
import struct
import xml.etree.ElementTree as ET
from datetime import datetime, timezone

import fitdecode
import numpy as np
import pandas as pd
import pytest

from pacing import read_course, simulate
from pacing.cli import main
from pacing.errors import InputError
from pacing.export import FILES, NOMINAL_ORIGIN, ExportOptions, export_plan, parse_formats, read_sections
from pacing.export.fit import _set
from pacing.geodesy import local_east_north
from pacing.plan import aggregate, power_plan

from .conftest import TRACKS
from .fitfile import fit_crc

PROXY = TRACKS / "ecmi2009-proxy.csv"
SLOVENIA = TRACKS / "slovenia-hilly-27km-power-hr.tcx.gz"
SEMICIRCLE_DEG = 180.0 / 2**31
START = datetime(2026, 12, 1, 8, 0, 0, tzinfo=timezone.utc)
CM = 0.005 + 1e-9  # half a centimetre: FIT distances
SECOND = 0.51  # FIT time stamps are whole seconds


# -- independent readers -------------------------------------------------------------

def fit_frames(data: bytes) -> list:
    """fitdecode's data messages, CRC checked, every error raised."""
    with fitdecode.FitReader(io.BytesIO(data), check_crc=fitdecode.CrcCheck.RAISE,
                             error_handling=fitdecode.ErrorHandling.RAISE) as fit:
        return [f for f in fit if isinstance(f, fitdecode.FitDataMessage)]


def fit_tool_messages(data: bytes) -> list:
    """fit-tool's own decoder (its CRC check on), data messages only."""
    from fit_tool.data_message import DataMessage
    from fit_tool.fit_file import FitFile

    return [r.message for r in FitFile.from_bytes(data, check_crc=True).records if isinstance(r.message, DataMessage)]


def check_fit_container(data: bytes) -> None:
    """14-byte header (protocol 2.0, data size, ".FIT", header CRC) and the file CRC, by the SDK's CRC-16."""
    assert data[0] == 14 and data[1] == 0x20
    assert struct.unpack("<I", data[4:8])[0] == len(data) - 16
    assert data[8:12] == b".FIT"
    assert struct.unpack("<H", data[12:14])[0] == fit_crc(data[:12])
    assert struct.unpack("<H", data[-2:])[0] == fit_crc(data[:-2])
    assert fit_crc(data) == 0  # the CRC of a message followed by its CRC


def values(frame) -> dict:
    return {f.name: f.value for f in frame.fields}


def label(row) -> str:
    return f"{int(row.section)} {row.kind} {round(float(row.target_power_w))}W"


def edges_of(plan) -> tuple[np.ndarray, np.ndarray]:
    edges = np.append(plan["start_km"].to_numpy(), plan["end_km"].to_numpy()[-1]) * 1000.0
    return edges, np.concatenate([[0.0], plan["elapsed_s"].to_numpy()])


# -- the checks of each file against its plan ------------------------------------------

def check_workout_fit(data: bytes, plan: pd.DataFrame, *, band_pct=5.0, band_min_w=5.0) -> None:
    check_fit_container(data)
    frames = fit_frames(data)
    (file_id,) = [values(f) for f in frames if f.name == "file_id"]
    (workout,) = [values(f) for f in frames if f.name == "workout"]
    steps = [f for f in frames if f.name == "workout_step"]
    assert file_id["type"] == "workout"
    assert workout["sport"] == "cycling" and workout["num_valid_steps"] == len(plan) == len(steps)
    for frame, row in zip(steps, plan.itertuples(index=False)):
        v = values(frame)
        p = float(row.target_power_w)
        assert v["message_index"] == row.section - 1
        assert v["wkt_step_name"] == label(row)
        assert v["duration_type"] == "distance"
        assert v["duration_distance"] == pytest.approx(row.distance_m, abs=CM)
        assert v["target_type"] == "power" and v["target_power_zone"] == 0  # 0: a custom band, not a zone
        low_raw = frame.get_field("custom_target_power_low").raw_value
        high_raw = frame.get_field("custom_target_power_high").raw_value
        assert low_raw > 1000 and high_raw > 1000, "watts + 1000; up to 1000 a reader takes percent of FTP"
        low, high = low_raw - 1000, high_raw - 1000
        half = max(band_pct / 100 * p, band_min_w)
        assert low <= max(round(p), 1) <= high  # 0 W cannot be written (1000 reads as percent): 1 W
        assert high == pytest.approx(p + half, abs=0.5)
        assert low == pytest.approx(max(p - half, 1.0), abs=0.5)
    # fit-tool reads the same steps
    from fit_tool.profile.messages.workout_step_message import WorkoutStepMessage

    steps = [m for m in fit_tool_messages(data) if isinstance(m, WorkoutStepMessage)]
    assert len(steps) == len(plan)
    for m, row in zip(steps, plan.itertuples(index=False)):
        assert m.workout_step_name == label(row)
        assert m.duration_distance == pytest.approx(row.distance_m, abs=CM)
        low, high = m.custom_target_power_low - 1000, m.custom_target_power_high - 1000
        assert low <= max(round(row.target_power_w), 1) <= high


def check_course_fit(data: bytes, plan: pd.DataFrame, course, origin) -> None:
    check_fit_container(data)
    frames = fit_frames(data)
    (file_id,) = [values(f) for f in frames if f.name == "file_id"]
    (head,) = [values(f) for f in frames if f.name == "course"]
    (lap,) = [values(f) for f in frames if f.name == "lap"]
    events = [values(f) for f in frames if f.name == "event"]
    assert file_id["type"] == "course" and head["sport"] == "cycling"
    assert [(e["event"], e["event_type"]) for e in events] == [("timer", "start"), ("timer", "stop_disable_all")]
    t0 = events[0]["timestamp"]
    total_s = float(plan["elapsed_s"].iloc[-1])
    edges, edge_t = edges_of(plan)
    # every time-stamped message in time order (FIT file types)
    stamps = [values(f)["timestamp"] for f in frames if f.name in ("event", "record", "course_point", "lap")]
    assert stamps == sorted(stamps)

    records = [values(f) for f in frames if f.name == "record"]
    s = course.cumulative_m
    assert len(records) == len(s)
    lat = np.array([r["position_lat"] for r in records]) * SEMICIRCLE_DEG
    lon = np.array([r["position_long"] for r in records]) * SEMICIRCLE_DEG
    x, y = (a[1:] for a in local_east_north(np.r_[origin[0], lat], np.r_[origin[1], lon]))
    assert np.abs(x - course.x_m).max() < 0.02 and np.abs(y - course.y_m).max() < 0.02
    assert np.abs(np.array([r["distance"] for r in records]) - s).max() < CM
    assert np.abs(np.array([r["enhanced_altitude"] for r in records]) - course.z_m).max() <= 0.1 + 1e-9
    t = np.array([(r["timestamp"] - t0).total_seconds() for r in records])
    assert np.abs(t - np.interp(s, edges, edge_t)).max() < SECOND  # the plan's time at every point
    at_edge = np.isin(np.round(s, 6), np.round(edges, 6))
    assert np.abs(t[at_edge] - np.interp(s[at_edge], edges, edge_t)).max() < SECOND

    points = [values(f) for f in frames if f.name == "course_point"]
    assert len(points) == len(plan)
    px, py = (np.interp(plan["start_km"].to_numpy() * 1000, s, v) for v in (course.x_m, course.y_m))
    plat = np.array([p["position_lat"] for p in points]) * SEMICIRCLE_DEG
    plon = np.array([p["position_long"] for p in points]) * SEMICIRCLE_DEG
    qx, qy = (a[1:] for a in local_east_north(np.r_[origin[0], plat], np.r_[origin[1], plon]))
    assert np.abs(qx - px).max() < 0.02 and np.abs(qy - py).max() < 0.02
    for p, row, start_s in zip(points, plan.itertuples(index=False), edge_t[:-1]):
        assert p["name"] == label(row) and p["type"] == "generic"
        assert p["distance"] == pytest.approx(row.start_km * 1000, abs=CM)
        assert (p["timestamp"] - t0).total_seconds() == pytest.approx(start_s, abs=SECOND)
    assert lap["total_distance"] == pytest.approx(course.length_m, abs=CM)
    assert lap["total_elapsed_time"] == pytest.approx(total_s, abs=1e-3)
    assert (lap["timestamp"] - t0).total_seconds() == pytest.approx(total_s, abs=SECOND)

    from fit_tool.profile.messages.course_point_message import CoursePointMessage
    from fit_tool.profile.messages.record_message import RecordMessage

    messages = fit_tool_messages(data)
    tool_records = [m for m in messages if isinstance(m, RecordMessage)]
    tool_points = [m for m in messages if isinstance(m, CoursePointMessage)]
    assert len(tool_records) == len(s) and len(tool_points) == len(plan)
    assert np.abs(np.array([m.distance for m in tool_records]) - s).max() < CM
    assert np.abs(np.array([m.position_lat for m in tool_records]) - lat).max() < 1e-9
    assert [m.course_point_name for m in tool_points] == [label(r) for r in plan.itertuples(index=False)]


def check_zwo(data: bytes, plan: pd.DataFrame, ftp_w: float) -> None:
    root = ET.fromstring(data)
    assert root.tag == "workout_file" and root.findtext("sportType") == "bike"
    steps = root.find("workout").findall("SteadyState")
    total = float(plan["elapsed_s"].iloc[-1])
    durations = [int(step.get("Duration")) for step in steps]
    assert sum(durations) == round(total)
    rows = {label(r): r for r in plan.itertuples(index=False)}
    seen = []
    for step, duration in zip(steps, durations):
        name = step.find("textevent").get("message").split(" (")[0]
        row = rows[name]
        seen.append(name)
        assert duration >= 1 and abs(duration - row.split_time_s) <= 1.0
        assert float(step.get("Power")) * ftp_w == pytest.approx(row.target_power_w, abs=0.5e-4 * ftp_w + 1e-9)
    long_enough = [label(r) for r in plan.itertuples(index=False) if r.split_time_s >= 1.0]
    assert seen == [n for n in rows if n in seen] and set(long_enough) <= set(seen)


def read_trainer_file(data: bytes) -> tuple[dict, list, np.ndarray]:
    text = data.decode("utf-8")
    assert "\r\n" in text
    lines = [line.strip() for line in text.splitlines()]
    head = lines[lines.index("[COURSE HEADER]") + 1: lines.index("[END COURSE HEADER]")]
    body = lines[lines.index("[COURSE DATA]") + 1: lines.index("[END COURSE DATA]")]
    fields = dict(tuple(part.strip() for part in line.split("=", 1)) for line in head if "=" in line)
    units = [line for line in head if "=" not in line]
    return fields, units, np.array([[float(v) for v in line.split("\t")] for line in body])


def check_erg_mrc(erg: bytes, mrc: bytes, plan: pd.DataFrame, ftp_w: float) -> None:
    _, edge_t = edges_of(plan)
    power = plan["target_power_w"].to_numpy()
    for data, unit, scale, tol in ((erg, "MINUTES WATTS", 1.0, 0.5), (mrc, "MINUTES PERCENT", ftp_w / 100, 0.005)):
        fields, units, rows = read_trainer_file(data)
        assert units == [unit]
        if unit == "MINUTES WATTS":
            assert float(fields["FTP"]) == pytest.approx(ftp_w)
        assert rows.shape == (2 * len(plan), 2)
        starts, ends = rows[0::2], rows[1::2]
        assert np.abs(starts[:, 0] * 60 - edge_t[:-1]).max() < 0.0031
        assert np.abs(ends[:, 0] * 60 - edge_t[1:]).max() < 0.0031
        assert np.array_equal(starts[:, 1], ends[:, 1])  # a step: one value over the section
        assert np.abs(starts[:, 1] * scale - power).max() <= tol * scale + 1e-9


def check_all(files: dict, plan: pd.DataFrame, course, ftp_w: float, origin) -> None:
    assert set(files) == set(FILES)
    check_workout_fit(files["workout.fit"], plan)
    check_course_fit(files["course.fit"], plan, course, origin)
    check_zwo(files["workout.zwo"], plan, ftp_w)
    check_erg_mrc(files["workout.erg"], files["workout.mrc"], plan, ftp_w)


# -- plans ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def constant_result():
    from pacing import get_preset

    course = read_course(PROXY)
    rider = get_preset("ecmi2009")
    return simulate(course, rider, np.full(course.n_segments, rider.cp_w))


def solved_like(result, rng=2018) -> pd.DataFrame:
    """A terrain plan whose targets are not averages (as solved targets will be): 0 W, over 1000 W, any."""
    plan = power_plan(result, by="climb")
    p = np.random.default_rng(rng).uniform(50, 700, len(plan))
    p[1], p[2] = 0.0, 1234.4
    return plan.assign(target_power_w=p)


# -- the command line of the "done when" ---------------------------------------------

@pytest.fixture(scope="module")
def cli_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("out")
    code = main(["solve", str(PROXY), "--method", "nlp", "--plan", "climb", "--out", str(out),
                 "--export", "fit,zwo,erg,mrc", "--quiet"])
    assert code == 0
    return out


def test_cli_writes_five_files_that_agree_with_plan_csv(cli_out, proxy, rider):
    plan = pd.read_csv(cli_out / "plan.csv")
    assert len(plan) > 20 and set(plan["kind"]) == {"climb", "flat", "descent"}
    files = {name: (cli_out / name).read_bytes() for name in FILES}
    check_all(files, plan, proxy, rider.cp_w, NOMINAL_ORIGIN)
    assert not list(cli_out.glob(".*.tmp")), "no temporary file is left behind"


@pytest.mark.parametrize("kind", ["one section", "200 sections", "solved-like targets", "per km"])
def test_every_file_of_a_plan_round_trips(constant_result, kind):
    course = constant_result.course
    if kind == "one section":
        plan = aggregate(constant_result, [0.0, course.length_m])
    elif kind == "200 sections":
        plan = aggregate(constant_result, np.linspace(0.0, course.length_m, 201))
    elif kind == "solved-like targets":
        plan = solved_like(constant_result)
    else:
        plan = power_plan(constant_result, by="km")
    exported = export_plan(plan, course, constant_result.rider, start_time=START)
    assert exported.ftp_w == constant_result.rider.cp_w
    check_all(dict(exported.files), plan, course, exported.ftp_w, NOMINAL_ORIGIN)


def test_zero_and_high_watts_are_watts_never_percent(constant_result):
    plan = solved_like(constant_result)
    frames = [f for f in fit_frames(export_plan(plan, constant_result.course, constant_result.rider, "fit")
                                    .files["workout.fit"]) if f.name == "workout_step"]
    zero, high = frames[1], frames[2]
    assert zero.get_field("custom_target_power_low").raw_value == 1001  # 1 W: 1000 would read 1000 % of FTP
    assert zero.get_field("custom_target_power_high").raw_value == 1005
    assert high.get_field("custom_target_power_low").raw_value == 1000 + round(1234.4 * 0.95)
    assert high.get_field("custom_target_power_high").raw_value == 1000 + round(1234.4 * 1.05)


def test_ftp_and_band_options(constant_result):
    plan = power_plan(constant_result, by="climb")
    course = constant_result.course
    exported = export_plan(plan, course, None, ("fit", "zwo", "erg", "mrc"), ftp_w=300.0, band_pct=2.0,
                           band_min_w=10.0, start_time=START)
    assert exported.ftp_w == 300.0
    check_workout_fit(exported.files["workout.fit"], plan, band_pct=2.0, band_min_w=10.0)
    check_zwo(exported.files["workout.zwo"], plan, 300.0)
    check_erg_mrc(exported.files["workout.erg"], exported.files["workout.mrc"], plan, 300.0)
    # the watts do not depend on the FTP; the percentages do
    assert float(ET.fromstring(exported.files["workout.zwo"]).find("workout/SteadyState").get("Power")) == \
        pytest.approx(plan["target_power_w"].iloc[0] / 300.0, abs=1e-4)
    with pytest.raises(InputError, match="no FTP"):
        export_plan(plan, course, None, "zwo")


def test_gps_course_goes_back_to_its_own_positions():
    from pacing.io import read_track

    course = read_course(SLOVENIA)
    origin = (course.meta["origin"]["lat_deg"], course.meta["origin"]["lon_deg"])
    track = read_track(SLOVENIA)
    assert origin == (track.lat_deg[0], track.lon_deg[0])  # the first point of the file
    from pacing import get_preset

    result = simulate(course, get_preset("amateur-75kg-cp250"), np.full(course.n_segments, 250.0))
    plan = power_plan(result, by="climb")
    exported = export_plan(plan, course, result.rider, "fit", start_time=START)
    assert exported.notes == () and exported.origin == origin
    check_course_fit(exported.files["course.fit"], plan, course, origin)
    (first,) = [values(f) for f in fit_frames(exported.files["course.fit"]) if f.name == "record"][:1]
    assert first["position_lat"] * SEMICIRCLE_DEG == pytest.approx(track.lat_deg[0], abs=1e-7)
    assert first["position_long"] * SEMICIRCLE_DEG == pytest.approx(track.lon_deg[0], abs=1e-7)
    with pytest.raises(InputError, match="has its own position"):
        export_plan(plan, course, result.rider, "fit", origin_lat_deg=46.0, origin_lon_deg=14.0)


def test_csv_course_at_a_given_or_the_nominal_origin(constant_result):
    plan = power_plan(constant_result, by="climb")
    course = constant_result.course
    nominal = export_plan(plan, course, constant_result.rider, "fit", start_time=START)
    assert nominal.origin == NOMINAL_ORIGIN and len(nominal.notes) == 1 and "nominal origin" in nominal.notes[0]
    placed = export_plan(plan, course, constant_result.rider, "fit", origin_lat_deg=46.3, origin_lon_deg=14.6,
                         start_time=START)
    assert placed.notes == ()
    check_course_fit(placed.files["course.fit"], plan, course, (46.3, 14.6))
    with pytest.raises(InputError, match="go together"):
        ExportOptions(origin_lat_deg=46.3)


# -- bad input ------------------------------------------------------------------------------------

def test_parse_formats():
    assert parse_formats("mrc, FIT,zwo") == ("fit", "zwo", "mrc")
    for bad, needle in (("fit,gpx", "unknown format 'gpx'"), (" , ", "no format")):
        with pytest.raises(InputError, match=needle):
            parse_formats(bad)


def test_bad_plan_tables(constant_result):
    course = constant_result.course
    plan = power_plan(constant_result, by="climb")
    with pytest.raises(InputError, match="missing column target_power_w"):
        read_sections(plan.drop(columns="target_power_w"))
    gap = plan.copy()
    gap.loc[3, "start_km"] += 0.01
    gap.loc[3, "distance_m"] -= 10.0
    with pytest.raises(InputError, match="section 4: does not start where the section before it ends"):
        read_sections(gap)
    with pytest.raises(InputError, match="section 2: split_time_s must be positive"):
        read_sections(plan.assign(split_time_s=np.r_[1.0, -1.0, np.ones(len(plan) - 2)]))
    with pytest.raises(InputError, match="not for this course"):
        read_sections(plan.iloc[:-1], course)
    with pytest.raises(InputError, match="is not a finite number"):
        read_sections(plan.assign(target_power_w=np.nan))


def test_unknown_field_of_fit_tool_is_refused():
    from fit_tool.profile.messages.workout_message import WorkoutMessage

    with pytest.raises(AttributeError, match="wkt_name"):  # fit-tool calls it workout_name
        _set(WorkoutMessage(), wkt_name="x")


def run(capsys, *argv):
    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


def assert_one_line_error(status, err, *needles):
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pacing: error: ") and "Traceback" not in err, err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


def test_cli_export_errors_write_nothing(capsys, tmp_path):
    out = tmp_path / "out"
    status, _, err = run(capsys, "solve", PROXY, "--method", "constant", "--export", "fit")
    assert_one_line_error(status, err, "--export needs --out")
    status, _, err = run(capsys, "solve", PROXY, "--method", "constant", "--out", out, "--export", "fit,tcx")
    assert_one_line_error(status, err, "unknown format 'tcx'")
    status, _, err = run(capsys, "solve", PROXY, "--method", "constant", "--out", out, "--ftp", "300")
    assert_one_line_error(status, err, "--ftp", "--export")
    status, _, err = run(capsys, "solve", PROXY, "--method", "constant", "--out", out, "--export", "zwo",
                         "--ftp", "5")
    assert_one_line_error(status, err, "--ftp must be in [10, 3000]")
    assert not out.exists()
    # a course a FIT file cannot hold: found before anything is written
    low = tmp_path / "below.csv"
    low.write_text("distance_m,elevation_m\n0,-600\n500,-590\n1000,-600\n", encoding="utf-8")
    status, _, err = run(capsys, "solve", low, "--method", "constant", "--out", out, "--export", "fit")
    assert_one_line_error(status, err, "below.csv", "-600 m", "FIT course")
    assert not out.exists()


def test_cli_origin_and_ftp_flags(capsys, tmp_path):
    status, _, err = run(capsys, "solve", PROXY, "--method", "constant", "--plan", "climb", "--out", tmp_path,
                         "--export", "fit,erg", "--ftp", "300", "--origin-lat", "46.3", "--origin-lon", "14.6")
    assert status == 0 and err == ""  # an origin given: no note
    assert sorted(p.name for p in tmp_path.glob("workout.*")) == ["workout.erg", "workout.fit"]
    assert (tmp_path / "course.fit").exists() and not (tmp_path / "workout.zwo").exists()
    fields, _, _ = read_trainer_file((tmp_path / "workout.erg").read_bytes())
    assert fields["FTP"] == "300"
    plan = pd.read_csv(tmp_path / "plan.csv")
    check_course_fit((tmp_path / "course.fit").read_bytes(), plan, read_course(PROXY), (46.3, 14.6))
    status, _, err = run(capsys, "solve", PROXY, "--method", "constant", "--out", tmp_path, "--export", "fit")
    assert status == 0 and err.startswith("pacing: note: course.fit:") and "nominal origin" in err
