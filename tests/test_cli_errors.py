"""The command line on good and bad input (issue 2, items 8 and 9).

Bad input must give exit status 2 and exactly one line on stderr that
names the file (and the row, where there is one), never a traceback.
"""
from __future__ import annotations

import csv
import json
import os

import numpy as np
import pytest

from pacing import get_preset, read_course, simulate
from pacing.cli import main

from .conftest import TRACKS

PROXY = str(TRACKS / "ecmi2009-proxy.csv")


def run(capsys, *argv):
    """``main(argv)`` -> (status, stdout, stderr)."""
    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


def assert_one_line_error(status, out, err, *needles):
    assert status == 2, (status, err)
    assert "Traceback" not in err and "Traceback" not in out
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("pacing: error: ")
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    assert out == ""


def write(tmp_path, name, content):
    f = tmp_path / name
    if isinstance(content, bytes):
        f.write_bytes(content)
    else:
        f.write_text(content)
    return f


GOOD = "x_m,y_m,z_m\n0,0,0\n100,0,2\n200,0,1\n300,0,1\n"  # 3 segments, the first climbs


# (file name, content, what the message must say besides the file name)
BAD_TRACKS = [
    ("empty.csv", "", ["empty file"]),
    ("blank.csv", "\n  \n\n", ["empty file"]),
    ("header.csv", "x_m,y_m,z_m\n", ["header only"]),
    ("one.csv", "x_m,y_m,z_m\n0,0,0\n", ["only one point"]),
    ("dup.csv", "x_m,y_m,z_m\n0,0,0\n10,0,1\n10,0,1\n20,0,1\n", ["row 4", "duplicates"]),
    ("nan.csv", "x_m,y_m,z_m\n0,0,0\n10,0,nan\n", ["row 3", "z_m", "not a finite number"]),
    ("inf.csv", "x_m,y_m,z_m\n0,0,0\n10,inf,0\n", ["row 3", "y_m"]),
    ("empty_cell.csv", "x_m,y_m,z_m\n0,0,0\n10,,1\n", ["row 3", "y_m", "not a number"]),
    ("text.csv", "x_m,y_m,z_m\n0,0,0\n10,0,abc\n", ["row 3", "'abc' is not a number"]),
    ("cols.csv", "x_m,y_m,z_m\n0,0,0\n10,0\n", ["row 3", "expected 3 columns, got 2"]),
    ("header2.csv", "lat,lon,ele\n0,0,0\n10,0,1\n", ["row 1", "header 'lat,lon,ele'", "x_m,y_m,z_m"]),
    ("vertical.csv", "x_m,y_m,z_m\n0,0,0\n10,0,1\n10,0,5\n", ["row 4", "vertical"]),
    ("profile_back.csv", "distance_m,elevation_m\n0,0\n100,1\n90,2\n", ["row 4", "decreases"]),
    ("binary.bin", bytes(range(256)) * 8, ["binary data"]),
    ("latin1.csv", "x_m,y_m,z_m\n0,0,0\n10,0,1\n# caf\xe9\n".encode("latin-1"), ["not UTF-8"]),
    ("control.csv", bytes(range(1, 128)) * 10, ["row 1", "header"]),
    ("longfield.csv", 'x_m,y_m,z_m\n"' + "a" * 200_000 + "\n", ["row 2", "not a CSV course file"]),
    ("bad.csv.gz", b"\x1f\x8b\x08\x00garbage", ["corrupt gzip"]),
]


@pytest.mark.parametrize("name, content, needles", BAD_TRACKS, ids=[b[0] for b in BAD_TRACKS])
def test_bad_track(capsys, tmp_path, name, content, needles):
    f = write(tmp_path, name, content)
    status, out, err = run(capsys, "simulate", f, "--power", "300")
    assert_one_line_error(status, out, err, name, *needles)


def test_missing_track_and_folder(capsys, tmp_path):
    status, out, err = run(capsys, "simulate", tmp_path / "nope.csv", "--power", "300")
    assert_one_line_error(status, out, err, "nope.csv", "file not found")
    status, out, err = run(capsys, "simulate", tmp_path, "--power", "300")
    assert_one_line_error(status, out, err, str(tmp_path), "folder")


@pytest.mark.parametrize("text, needles", [
    ("cp_w = 1234\n", ["critical power", "below maximum power"]),
    ("cp_w = 1300\npmax_w = 1234\n", ["critical power"]),
    ("mass_kg = -80\n", ["mass_kg must be in [10, 300] kg"]),
    ("mass_kg = nan\n", ["mass_kg must be a finite number"]),
    ("mass = 70\n", ["unknown rider field 'mass'"]),
    ('preset = "pro"\n', ["unknown rider preset 'pro'"]),
    ("mass_kg = = 3\n", ["not a valid TOML"]),
])
def test_bad_rider_toml(capsys, tmp_path, text, needles):
    f = write(tmp_path, "bad.toml", text)
    track = write(tmp_path, "t.csv", GOOD)
    status, out, err = run(capsys, "simulate", track, "--power", "300", "--rider", f)
    assert_one_line_error(status, out, err, str(f), *needles)


def test_missing_rider_and_unknown_preset(capsys, tmp_path):
    track = write(tmp_path, "t.csv", GOOD)
    status, out, err = run(capsys, "simulate", track, "--power", "300", "--rider", tmp_path / "no.toml")
    assert_one_line_error(status, out, err, "no.toml", "not found")
    status, out, err = run(capsys, "simulate", track, "--power", "300", "--rider", "pro")
    assert_one_line_error(status, out, err, "unknown rider preset 'pro'")


@pytest.mark.parametrize("content, needles", [
    ("power_w\n300\n300\n", ["2 powers for a course of 3 segments"]),
    ("power_w\n300\n300\n300\n300\n", ["more than 3 powers for a course of 3 segments"]),
    ("power\n300\n300\n300\n", ["row 1", "header 'power_w'"]),
    ("", ["empty power file"]),
    ("power_w\n300\nabc\n300\n", ["row 3", "'abc' is not a number"]),
    ("power_w\n300\nnan\n300\n", ["row 3", "not a finite number"]),
    ("power_w\n300\n300,1\n300\n", ["row 3"]),
])
def test_bad_power_csv(capsys, tmp_path, content, needles):
    track = write(tmp_path, "t.csv", GOOD)
    f = write(tmp_path, "p.csv", content)
    status, out, err = run(capsys, "simulate", track, "--power", f)
    assert_one_line_error(status, out, err, "p.csv", *needles)


def test_missing_power_file(capsys, tmp_path):
    track = write(tmp_path, "t.csv", GOOD)
    status, out, err = run(capsys, "simulate", track, "--power", tmp_path / "p.csv")
    assert_one_line_error(status, out, err, "p.csv", "not found")


@pytest.mark.parametrize("power, needles", [
    ("1300", ["segment 1", "maximum power 1234 W"]),
    ("-5", ["--power must be in [0, 5000] W, got -5.0"]),
    ("nan", ["--power must be a finite number"]),
    ("1e308", ["--power must be in [0, 5000] W"]),  # was "the rider would stop", after a RuntimeWarning
    ("0", ["segment 1", "would stop"]),  # the first segment climbs
])
def test_bad_scalar_power(capsys, tmp_path, power, needles):
    track = write(tmp_path, "t.csv", GOOD)
    status, out, err = run(capsys, "simulate", track, "--power", power)
    assert_one_line_error(status, out, err, *needles)


def test_debug_shows_the_traceback(tmp_path):
    from pacing import InputError

    with pytest.raises(InputError, match="empty file"):
        main(["simulate", str(write(tmp_path, "e.csv", "")), "--power", "300", "--debug"])


# -- good input ------------------------------------------------------------------
def test_report_timing_from_the_command_line(capsys):
    status, out, err = run(capsys, "simulate", PROXY, "--power", "435", "--json")
    assert status == 0 and err == ""
    summary = json.loads(out)
    assert abs(summary["total_time_s"] - 5350) <= 1.0  # report: 1h29m10s, whole seconds
    for key in ("total_time_s", "distance_m", "avg_speed_kmh", "avg_power_w", "final_exertion", "max_exertion",
                "segments"):
        assert key in summary
    course = read_course(PROXY)
    assert summary["segments"] == course.n_segments
    assert summary["distance_m"] == pytest.approx(course.length_m, rel=1e-12)
    # consistency of the summary with itself, from first principles
    assert summary["avg_speed_kmh"] == pytest.approx(summary["distance_m"] / summary["total_time_s"] * 3.6, rel=1e-12)
    assert summary["avg_power_w"] == pytest.approx(435.0, rel=1e-12)  # constant power: any average is 435
    # at critical power R = 0: no exertion anywhere
    assert summary["final_exertion"] == 0.0 and summary["max_exertion"] == 0.0


def test_human_readable_summary(capsys):
    status, out, err = run(capsys, "simulate", PROXY, "--power", "435")
    assert status == 0 and err == ""
    assert "1:29:10" in out and "km/h" in out
    with pytest.raises(json.JSONDecodeError):
        json.loads(out)


def test_out_dir_files(capsys, tmp_path):
    out_dir = tmp_path / "run"
    status, out, err = run(capsys, "simulate", PROXY, "--power", "300", "--json", "--out", out_dir)
    assert status == 0
    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary == json.loads(out)
    with (out_dir / "segments.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    for col in ("distance_m", "grade", "power_w", "speed_ms", "time_s", "exertion"):
        assert col in rows[0]
    course = read_course(PROXY)
    assert len(rows) == course.n_segments
    dist = np.array([float(r["distance_m"]) for r in rows])
    speed = np.array([float(r["speed_ms"]) for r in rows])
    time = np.array([float(r["time_s"]) for r in rows])
    # written with 10 significant digits: the arrays agree to that, t = d / v holds
    np.testing.assert_allclose(dist, course.distance_m, rtol=1e-9)
    np.testing.assert_allclose(time, dist / speed, rtol=1e-9)
    assert time.sum() == pytest.approx(summary["total_time_s"], rel=1e-9)
    assert {float(r["power_w"]) for r in rows} == {300.0}
    # below critical power the rider only recovers from zero: E stays 0
    assert max(float(r["exertion"]) for r in rows) == 0.0
    assert not [p for p in os.listdir(out_dir) if p.endswith(".tmp")]


def test_power_csv_equals_scalar(capsys, tmp_path):
    n = read_course(PROXY).n_segments
    f = tmp_path / "p.csv"
    f.write_text("power_w\n" + "435\n" * n)
    s1, out1, _ = run(capsys, "simulate", PROXY, "--power", "435", "--json")
    s2, out2, _ = run(capsys, "simulate", PROXY, "--power", f, "--json")
    assert s1 == s2 == 0
    a, b = json.loads(out1), json.loads(out2)
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a == b


def test_power_csv_varying(capsys, tmp_path):
    course, rider = read_course(PROXY), get_preset("ecmi2009")
    power = np.where(course.grade > 0, 500.0, 380.0)
    f = tmp_path / "p.csv"
    f.write_text("power_w\n" + "\n".join(f"{p:g}" for p in power) + "\n")
    status, out, _ = run(capsys, "simulate", PROXY, "--power", f, "--json")
    assert status == 0
    want = simulate(course, rider, power)
    # the CLI and the library run the same numbers
    assert json.loads(out)["total_time_s"] == want.total_time_s
    assert json.loads(out)["max_exertion"] == want.max_exertion


def test_failed_run_keeps_what_was_written(capsys, tmp_path):
    out_dir = tmp_path / "run"
    status, _, _ = run(capsys, "simulate", PROXY, "--power", "300", "--out", out_dir)
    assert status == 0
    before = {p: (out_dir / p).read_bytes() for p in ("summary.json", "segments.csv")}
    # a run that fails on input (rider, track, power) writes nothing
    bad_rider = write(tmp_path, "bad.toml", "cp_w = 2000\n")
    bad_track = write(tmp_path, "bad.csv", "x_m,y_m,z_m\n0,0,0\n")
    bad_power = write(tmp_path, "p.csv", "power_w\n1\n")
    for argv in ([PROXY, "--power", "300", "--rider", bad_rider],
                 [bad_track, "--power", "300"],
                 [PROXY, "--power", bad_power],
                 [PROXY, "--power", "1300"]):
        status, _, err = run(capsys, "simulate", *argv, "--out", out_dir)
        assert status == 2 and err.startswith("pacing: error:")
        assert {p: (out_dir / p).read_bytes() for p in ("summary.json", "segments.csv")} == before
        assert sorted(os.listdir(out_dir)) == ["segments.csv", "summary.json"]
    # and a run that fails never creates its --out folder
    status, _, _ = run(capsys, "simulate", bad_track, "--power", "300", "--out", tmp_path / "new")
    assert status == 2 and not (tmp_path / "new").exists()


_WARN_THEN = """
import sys
import numpy as np
import pacing.cli.solve as solve
from pacing import InputError
from pacing.cli import main

def command(args):
    np.float64(1e308) * 10.0  # RuntimeWarning: overflow
    print("output")
    if sys.argv[1] == "fail":
        raise InputError("t.csv: the real reason")
    return 0

solve.cmd_simulate = command
raise SystemExit(main(["simulate", "t.csv", "--power", "300"] + sys.argv[2:]))
"""


@pytest.mark.parametrize("outcome", ["fail", "succeed", "debug"])
def test_numeric_warnings_never_precede_the_error_line(outcome):
    """A RuntimeWarning met on the way to an error is dropped; on success it comes after the output."""
    import subprocess
    import sys

    from .conftest import ROOT

    extra = ["--debug"] if outcome == "debug" else []
    proc = subprocess.run([sys.executable, "-c", _WARN_THEN, "succeed" if outcome == "succeed" else "fail", *extra],
                          capture_output=True, text=True, timeout=120, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    if outcome == "fail":
        assert (proc.returncode, proc.stdout, proc.stderr) == (2, "output\n", "pacing: error: t.csv: the real reason\n")
    elif outcome == "succeed":
        assert proc.returncode == 0 and proc.stdout == "output\n"
        assert "RuntimeWarning: overflow" in proc.stderr
    else:  # --debug: the warning, then the traceback
        assert proc.returncode == 1
        assert proc.stderr.index("RuntimeWarning: overflow") < proc.stderr.index("Traceback")
