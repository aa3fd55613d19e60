"""Hostile input, each case in its own process under a memory cap and a time limit (issue 16).

Every case runs ``python -m pacing ...`` in a child process whose address
space is capped at 1 GB (``resource.setrlimit(RLIMIT_AS)``) and which is
killed after `TIME_LIMIT_S`; each must end with exit status 2 and exactly
one line on stderr naming what is wrong (a failed solve: status 1, one
line).  A case that builds Python objects per row, reads a device to its
end, waits for a pipe's writer or spends its time on a tiny parameter would
run out of memory (a traceback, or a kill) or out of time: so this suite is
the guard of pacing.limits.  The quick cases run by default (a few tens of
seconds); the large files (hundreds of MB each) are marked slow.
"""
from __future__ import annotations

import gzip
import math
import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import ROOT, TRACKS
from .gpsfiles import gpx_doc, line

#: Address space of each child [bytes].
MEMORY_CAP = 1 << 30
#: Wall time of each child [s]; a hang or unbounded work is a failure, not a wait.
TIME_LIMIT_S = 60
PROXY = str(TRACKS / "ecmi2009-proxy.csv")
SLOVENIA = str(TRACKS / "slovenia-hilly-27km-power-hr.tcx.gz")


def _cap() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))


def pacing(*argv, stdin=None, cwd=None) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "pacing", *map(str, argv)], preexec_fn=_cap, capture_output=True,
                          text=True, timeout=TIME_LIMIT_S, stdin=stdin if stdin is not None else subprocess.DEVNULL,
                          cwd=cwd, env=env)


def refused(proc: subprocess.CompletedProcess, *needles: str, status: int = 2) -> str:
    """The one line of stderr, after checking the status, that it is one line, and what it says."""
    assert proc.returncode == status, (proc.returncode, proc.stderr[-3000:])
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr[-3000:]
    prefix = "pacing: error: " if status == 2 else "pacing: solve failed: "
    assert lines[0].startswith(prefix), lines[0]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# -- files: memory, devices, pipes -------------------------------------------------------------
@pytest.fixture(scope="module")
def zeros_gz(tmp_path_factory) -> Path:
    """290 kB of gzip holding 190 MB of "0,0,0" rows (issue 16: it reached 10 GB)."""
    path = tmp_path_factory.mktemp("hostile") / "zeros.csv.gz"
    chunk = b"0,0,0\n" * 100_000
    with gzip.open(path, "wb", compresslevel=6) as fh:
        fh.write(b"x_m,y_m,z_m\n")
        for _ in range(316):
            fh.write(chunk)
    return path


def test_a_gzip_of_duplicate_rows_fails_at_row_3(zeros_gz):
    refused(pacing("simulate", zeros_gz, "--power", 300), "zeros.csv.gz: row 3 duplicates the point before it")


@pytest.mark.parametrize("flag", ["--rider", "--power", "--wind-csv"])
def test_a_device_is_refused(flag):
    refused(pacing("simulate", PROXY, "--power", 300, flag, "/dev/zero"), "/dev/zero: is a device")


def test_a_device_as_the_course():
    refused(pacing("simulate", "/dev/zero", "--power", 300), "/dev/zero: is a device")


def test_a_fifo_without_writer_does_not_hang(tmp_path):
    fifo = tmp_path / "course.csv"
    os.mkfifo(fifo)
    refused(pacing("simulate", fifo, "--power", 300), "course.csv: empty file")


def test_an_endless_pipe_stops_at_the_limit():
    yes = subprocess.Popen(["yes", "0,0,0"], stdout=subprocess.PIPE)
    try:
        proc = pacing("simulate", "/dev/stdin", "--power", 300, stdin=yes.stdout)
    finally:
        yes.kill()
        yes.wait()
    refused(proc, "/dev/stdin: more than the limit of 209,715,200 bytes")


def test_a_pipe_is_a_file_like_any_other():
    with open(PROXY, "rb") as fh:
        proc = pacing("simulate", "/dev/stdin", "--power", 435, stdin=fh)
    assert proc.returncode == 0 and "1:29:10" in proc.stdout, proc.stderr


def test_a_silent_pipe_is_given_up(tmp_path):
    """A FIFO whose writer never writes: refused after the idle timeout (here 0.5 s), in-process."""
    from pacing import InputError
    from pacing.io import read_bytes

    fifo = tmp_path / "silent"
    os.mkfifo(fifo)
    fd = os.open(fifo, os.O_RDWR | os.O_NONBLOCK)  # a writer that never writes (and never closes)
    try:
        with pytest.raises(InputError, match="no data for 0.5 s from this pipe"):
            read_bytes(fifo, idle_timeout_s=0.5)
    finally:
        os.close(fd)


def test_a_huge_rider_file(tmp_path):
    big = _write(tmp_path / "big.toml", "# " + "x" * (2 << 20) + "\nmass_kg = 80\n")
    refused(pacing("simulate", PROXY, "--power", 300, "--rider", big), "more than the limit of 1,048,576 bytes")


def test_a_line_without_end(tmp_path):
    path = tmp_path / "oneline.csv"
    path.write_bytes(b"x_m,y_m,z_m\n" + b"1" * (3 << 20))
    refused(pacing("simulate", path, "--power", 300), "oneline.csv: row 2: not a CSV course file")


# -- options: tracebacks, nonsense, unbounded work -------------------------------------------------
@pytest.mark.parametrize("argv, needles", [
    (["solve", PROXY, "--tol", "0"], ["--tol must be in [1e-12, 0.01]"]),
    (["solve", PROXY, "--tol", "-1"], ["--tol must be in"]),
    (["solve", PROXY, "--tol", "nan"], ["--tol must be a finite number"]),
    (["solve", PROXY, "--method", "heuristic", "--seed", "-1"], ["--seed"]),
    (["solve", PROXY, "--method", "heuristic", "--delta-p", "1e-9"], ["--delta-p must be in [1, 500] W"]),
    (["solve", PROXY, "--method", "heuristic", "--loops", "10000", "--delta-p", "1"], ["level-loops"]),
    (["simulate", PROXY, "--power", "1e308"], ["--power must be in [0, 5000] W"]),
    (["simulate", PROXY, "--power", "300", "--max-speed-kmh", "1e-300"], ["--max-speed-kmh must be in"]),
    (["simulate", PROXY, "--power", "300", "--segment-length", "0.001"], ["segment_length_m must be 0"]),
    (["simulate", PROXY, "--power", "300", "--out", ""], ["--out", "expected a folder name"]),
    (["calibrate", SLOVENIA, "--mass", "1e308"], ["mass_kg must be in (0, 1000] kg"]),
    (["calibrate", SLOVENIA, "--mass", "83", "--window", "1e-6"], ["--window must be in [50, 100000] m"]),
    (["batch", "x.toml", "--out", "out", "--jobs", "1000000"], ["--jobs must be in [1, 256]"]),
])
def test_bad_options(argv, needles):
    refused(pacing(*argv), *needles)


def test_a_tiny_segment_length_on_a_long_course(tmp_path):
    course = _write(tmp_path / "long.csv", "distance_m,elevation_m\n0,0\n200000,100\n")
    refused(pacing("simulate", course, "--power", 300, "--segment-length", 1), "200,000 segments",
            "more than the limit of 100,000")


def test_a_coordinate_of_1e308(tmp_path):
    course = _write(tmp_path / "far.csv", "x_m,y_m,z_m\n0,0,0\n1e308,0,1\n")
    refused(pacing("simulate", course, "--power", 300), "row 3: x_m = 1e+308 m is outside")


def test_a_file_name_with_a_newline(tmp_path):
    course = tmp_path / "two\nlines.csv"
    course.write_text("x_m,y_m,z_m\n0,0,0\n")
    refused(pacing("simulate", course, "--power", 300), "only one point")


def test_an_impossible_rider(tmp_path):
    rider = _write(tmp_path / "moon.toml", "g_ms2 = 1e-300\nrho_kg_m3 = 1e-300\n")
    refused(pacing("simulate", PROXY, "--power", 300, "--rider", rider), "rho_kg_m3 must be in [0.3, 2]")


def test_a_failed_solve_is_one_line():
    """IPOPT stopped after no iteration: exit 1, one line, no CasADi WARNING lines."""
    refused(pacing("solve", PROXY, "--max-iter", 0, "--quiet"), "Maximum_Iterations_Exceeded", status=1)


# -- batch manifests ---------------------------------------------------------------------------------
def _manifest(tmp_path, body: str) -> Path:
    return _write(tmp_path / "m.toml", f'[[product]]\ncourses = ["{PROXY}"]\nriders = ["ecmi2009"]\n{body}')


@pytest.mark.parametrize("body, needles", [
    ('methods = ["nlp"]\n[product.options.nlp]\nipopt_options = {output_file = "/tmp/x"}\n', ["'output_file' is not allowed"]),
    ('methods = ["nlp"]\n[product.options.nlp]\nipopt_options = {no_such = 1}\n', ["No such IPOPT option: no_such"]),
    ('methods = ["nlp"]\n[product.options.nlp]\nheuristic_options = {lops = 2}\n', ["unknown heuristic option 'lops'"]),
    ('methods = ["constant"]\n[product.sweep]\ncp_w = {start = 300, stop = 400, num = 20000}\n'
     'mass_kg = {start = 60, stop = 90, num = 20000}\n', ["400000000 cases, more than the limit of 100000"]),
])
def test_bad_manifests(tmp_path, body, needles):
    refused(pacing("batch", _manifest(tmp_path, body), "--out", tmp_path / "out"), *needles)


# -- the large files (hundreds of MB each: slow) ----------------------------------------------------------
@pytest.mark.slow
def test_ten_million_rows(tmp_path):
    """A 149 MB CSV of 10 million distinct rows (issue 16: 7.1 GB): refused at the point limit, within 1 GB."""
    path = tmp_path / "big.csv"
    with path.open("w") as fh:
        fh.write("distance_m,elevation_m\n")
        for start in range(0, 10_000_000, 500_000):
            fh.write("".join(f"{i},0\n" for i in range(start, start + 500_000)))
    refused(pacing("simulate", path, "--power", 300, "--segment-length", 100), "more than 5,000,000 rows")


@pytest.mark.slow
def test_a_gpx_of_six_million_points(tmp_path):
    """A gzip of a GPX with 6 million points (144 MB): refused at the point limit, streaming, within 1 GB."""
    path = tmp_path / "many.gpx.gz"
    point = b'<trkpt lat="1" lon="2"/>'
    with gzip.open(path, "wb", compresslevel=1) as fh:
        fh.write(b'<?xml version="1.0"?><gpx version="1.1" xmlns="http://www.topografix.com/GPX/1/1"><trk><trkseg>')
        for _ in range(60):
            fh.write(point * 100_000)
        fh.write(b"</trkseg></trk></gpx>")
    refused(pacing("simulate", path, "--power", 300), "more than 5,000,000 points")


@pytest.mark.slow
def test_a_csv_at_the_file_limit_reads(tmp_path):
    """A valid 200 MB CSV (4.9 million points) is read and resampled within the 1 GB cap."""
    path = tmp_path / "route.csv.gz"
    with gzip.open(path, "wt", compresslevel=1) as fh:
        fh.write("x_m,y_m,z_m\n")
        for start in range(0, 4_900_000, 100_000):
            fh.write("".join(f"{i * 2.0:.3f},{(i % 1000) * 0.001:.6f},{100 + 50 * math.sin(i / 5000):.3f}\n"
                             for i in range(start, start + 100_000)))
    plain = ("--elevation", "savgol", "--no-smooth", "--max-grade", 0)
    proc = pacing("simulate", path, "--power", 300, "--segment-length", 90, *plain)
    refused(proc, "segments, more than the limit of 100,000")  # 9,800 km at 90 m: 108,900 segments
    proc = pacing("simulate", path, "--power", 300, "--segment-length", 200, *plain, "--json")
    assert proc.returncode == 0, proc.stderr[-2000:]
