"""The limits of pacing.limits and the bounded readers, in-process (issue 16).

Each test pins one promise: a chunked CSV reader that names the right row
wherever the chunk boundaries fall and stops at the first bad one; files
that are not regular files; the power and wind files' bounds; the segment
and length limits checked before the work; nothing written outside the
output folder (temporary files, matplotlib's cache); the heuristic's work
bounded; IPOPT options checked when given.
"""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from pacing import InputError, read_course
from pacing import csvfile, limits
from pacing.io import parse_csv_points, read_bytes, read_number_table, read_power, read_toml

from .conftest import ROOT, TRACKS


# -- the chunked CSV reader ------------------------------------------------------------------------
def _csv(rows: int, newline: str = "\n", blank_every: int = 0) -> str:
    lines = ["x_m,y_m,z_m"]
    for i in range(rows):
        lines.append(f"{i * 10.0},{(i % 7) * 0.5},{100 + (i % 13)}")
        if blank_every and i % blank_every == blank_every - 1:
            lines.append("   ")
    return newline.join(lines) + newline


@pytest.mark.parametrize("newline", ["\n", "\r\n", "\r"])
@pytest.mark.parametrize("chunk", [64, 1000, 1 << 20])
def test_chunks_read_the_same_as_one(monkeypatch, newline, chunk):
    monkeypatch.setattr(csvfile, "CHUNK_BYTES", chunk)
    text = _csv(500, newline, blank_every=37)
    kind, x, y, z = parse_csv_points(text.encode(), "c.csv")
    want = np.array([[i * 10.0, (i % 7) * 0.5, 100 + (i % 13)] for i in range(500)])
    assert kind == "points"
    np.testing.assert_array_equal(np.column_stack([x, y, z]), want)


@pytest.mark.parametrize("chunk", [64, 1000, 1 << 20])
def test_the_row_is_the_file_line_in_any_chunk(monkeypatch, chunk):
    monkeypatch.setattr(csvfile, "CHUNK_BYTES", chunk)
    text = _csv(400, blank_every=50)  # blank lines shift the line numbers of the rows after them
    lines = text.splitlines()
    bad = 300
    lines[bad] = "1,2,abc"
    with pytest.raises(InputError, match=rf"^c.csv: row {bad + 1}: z_m 'abc' is not a number$"):
        parse_csv_points(("\n".join(lines) + "\n").encode(), "c.csv")
    lines = text.splitlines()
    lines[bad] = lines[bad - 1]  # a duplicate point, whichever chunk holds the point before it
    with pytest.raises(InputError, match=rf"^c.csv: row {bad + 1} duplicates the point before it"):
        parse_csv_points(("\n".join(lines) + "\n").encode(), "c.csv")


def test_the_first_bad_row_stops_the_reading(monkeypatch):
    """Thirty million rows after a duplicate at row 3 are never parsed: the error comes from the first chunk."""
    seen = []
    original = csvfile._fast

    def spy(lines, first, ncols):
        seen.append(first)
        return original(lines, first, ncols)

    monkeypatch.setattr(csvfile, "_fast", spy)
    data = b"x_m,y_m,z_m\n" + b"0,0,0\n" * 3_000_000  # 18 MB
    with pytest.raises(InputError, match="row 3 duplicates"):
        parse_csv_points(data, "zeros.csv")
    assert seen == [2]


def test_quoted_and_odd_numbers_are_still_numbers():
    kind, x, y, z = parse_csv_points(b'x_m,y_m,z_m\n"0","0","1_000"\n10, 0 ,1e3\n', "q.csv")
    np.testing.assert_array_equal(z, [1000.0, 1000.0])


def test_more_points_than_the_limit(monkeypatch):
    monkeypatch.setattr("pacing.io.MAX_POINTS", 100)
    with pytest.raises(InputError, match=r"c.csv: row 102: more than 100 rows of numbers in a course file"):
        parse_csv_points(_csv(150).encode(), "c.csv")


@pytest.mark.parametrize("fmt", ["fit", "gpx"])
def test_more_points_than_the_limit_in_a_gps_file(monkeypatch, fmt):
    """The point limit is its own one line, not wrapped in a reader's "malformed" message."""
    from pacing.gps import parse_fit, parse_gpx

    from .fitfile import write_fit

    monkeypatch.setattr("pacing.gps.MAX_POINTS", 3)
    points = [{"lat": 46.0 + 1e-4 * i, "lon": 14.0, "ele": 100.0} for i in range(5)]
    if fmt == "fit":
        data, parse = write_fit(points), parse_fit
    else:
        data = ('<gpx xmlns="http://www.topografix.com/GPX/1/1"><trk><trkseg>' + "".join(
            f'<trkpt lat="{p["lat"]}" lon="{p["lon"]}"><ele>100</ele></trkpt>' for p in points)
            + "</trkseg></trk></gpx>").encode()
        parse = parse_gpx
    with pytest.raises(InputError, match=rf"^r.{fmt}: more than 3 points, the limit of a course or ride file$"):
        parse(data, f"r.{fmt}")


@pytest.mark.parametrize("prefix", ["", "g:"])
def test_the_gpx_point_limit_before_and_while_parsing(monkeypatch, prefix):
    # plain tags are counted before the parse (a 6-million-point file is refused in a second, not after
    # half a minute of parsing); prefixed ones are stopped by the streaming count, with the same line
    from pacing.gps import parse_gpx

    monkeypatch.setattr("pacing.gps.MAX_POINTS", 3)
    ns = f' xmlns:{prefix[:-1]}="http://www.topografix.com/GPX/1/1"' if prefix else ' xmlns="http://www.topografix.com/GPX/1/1"'
    data = (f"<{prefix}gpx{ns}><{prefix}trk><{prefix}trkseg>" + "".join(
        f'<{prefix}trkpt lat="46.{i}" lon="14"/>' for i in range(5)) + f"</{prefix}trkseg></{prefix}trk></{prefix}gpx>")
    with pytest.raises(InputError, match=r"^r.gpx: more than 3 points, the limit of a course or ride file$"):
        parse_gpx(data.encode(), "r.gpx")
    monkeypatch.setattr("pacing.gps.MAX_POINTS", 5)
    assert parse_gpx(data.encode(), "r.gpx").n_points == 5


def test_a_number_table_says_more_than(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("power_w\n" + "200\n" * 50)
    table = read_number_table(f, ("power_w",), what="power file", max_rows=10)
    assert table.shape == (11, 1)  # one more than asked: the caller says "more than 10"
    with pytest.raises(InputError, match=r"p.csv: more than 10 powers for a course of 10 segments"):
        read_power(f, 10)


@pytest.mark.parametrize("content, needle", [
    ("power_w\n200\n6000\n", "row 3: power_w = 6000 is outside 0..5000 W"),
    ("power_w\n200\n-1\n", "row 3: power_w = -1 is outside 0..5000 W"),
])
def test_power_file_bounds(tmp_path, content, needle):
    f = tmp_path / "p.csv"
    f.write_text(content)
    with pytest.raises(InputError, match=needle):
        read_power(f, 2)


def test_wind_file_bounds(tmp_path):
    from pacing.wind import read_wind_csv

    f = tmp_path / "w.csv"
    f.write_text("wind_speed_ms,wind_from_deg\n3,270\n45,90\n")
    with pytest.raises(InputError, match=r"w.csv: row 3: wind_speed_ms = 45 is outside 0..30 m/s"):
        read_wind_csv(f, 2)


# -- files that are not regular files ---------------------------------------------------------------
def test_devices_and_folders(tmp_path):
    with pytest.raises(InputError, match=r"^/dev/zero: is a device, not a file"):
        read_bytes("/dev/zero")
    with pytest.raises(InputError, match=r"is a folder, not a rider file"):
        read_toml(tmp_path, "rider file")
    with pytest.raises(InputError, match=r"^/dev/null: is a device, not a manifest"):
        read_toml("/dev/null", "manifest")


def test_a_fifo_without_a_writer_is_an_empty_file(tmp_path):
    fifo = tmp_path / "f"
    os.mkfifo(fifo)
    assert read_bytes(fifo) == b""


def test_a_pipe_with_data():
    """A pipe (``cmd | pacing ... /dev/stdin``) is read to its end, in pieces as the writer sends them."""
    import threading

    r, w = os.pipe()
    data = b"x" * 3_000_000  # far more than a pipe's buffer: the reader must keep reading while it is written

    def write():
        with os.fdopen(w, "wb") as fh:
            fh.write(data)

    writer = threading.Thread(target=write)
    writer.start()
    try:
        got = read_bytes(f"/dev/fd/{r}", idle_timeout_s=10)
    finally:
        writer.join(timeout=30)
        os.close(r)
    assert got == data


def test_a_toml_over_the_limit(tmp_path):
    f = tmp_path / "r.toml"
    f.write_text("mass_kg = 80\n" + "# x\n" * (limits.MAX_TOML_BYTES // 4 + 1))
    with pytest.raises(InputError, match="r.toml: more than the limit of 1,048,576 bytes"):
        read_toml(f, "rider file")


# -- courses: size before work -----------------------------------------------------------------------
def test_the_segment_limit_is_checked_before_resampling(tmp_path):
    f = tmp_path / "long.csv"
    f.write_text("distance_m,elevation_m\n0,0\n200000,50\n")
    with pytest.raises(InputError, match=r"long.csv: 200,000 segments, more than the limit of 100,000"):
        read_course(f, segment_length_m=1.0)
    assert read_course(f, segment_length_m=2.0).n_segments == 100_000  # the limit itself is a course


def test_the_length_limit(tmp_path):
    f = tmp_path / "far.csv"
    f.write_text("x_m,y_m,z_m\n0,0,0\n11000000,0,0\n")
    with pytest.raises(InputError, match=r"far.csv: the course is 11,000 km long, more than the limit of 10,000 km"):
        read_course(f)


# -- nothing outside --out --------------------------------------------------------------------------------
def test_batch_removes_only_its_own_temporaries(tmp_path):
    from pacing.output import stale_temporaries, write_text_atomic

    out = tmp_path / "out"
    (out / "cases").mkdir(parents=True)
    ours = [out / "cases" / ".0123456789ab.json.pacing-abcd_123.tmp", out / ".results.csv.pacing-zz9_00aa.tmp"]
    theirs = [out / ".notes.tmp", out / "cases" / ".draft.json.tmp", out / ".results.csv.tmp",
              out / ".results.csv.pacing-short.tmp"]
    for p in ours + theirs:
        p.write_text("x")
    found = stale_temporaries(out / "cases", r"[0-9a-f]{12}\.json") + stale_temporaries(out, r"results\.csv|batch\.json")
    assert sorted(found) == sorted(ours)
    # and a write leaves nothing behind
    write_text_atomic(out / "results.csv", "a,b\n")
    assert stale_temporaries(out, r"results\.csv") == [ours[1]]


def test_batch_leaves_the_users_tmp_files(tmp_path, capsys):
    from pacing.cli import main

    out = tmp_path / "out"
    out.mkdir()
    mine = out / ".my-notes.tmp"
    mine.write_text("keep me")
    manifest = tmp_path / "m.toml"
    manifest.write_text(f'[[case]]\ncourse = "{TRACKS / "ecmi2009-proxy.csv"}"\nrider = "ecmi2009"\nmethod = "constant"\n')
    assert main(["batch", str(manifest), "--out", str(out), "--jobs", "1", "--quiet"]) == 0
    capsys.readouterr()
    assert mine.read_text() == "keep me"


def test_matplotlib_writes_no_cache_in_home(tmp_path):
    """A figure in a fresh process with HOME elsewhere and no MPLCONFIGDIR: no ~/.cache, nothing left in /tmp."""
    home = tmp_path / "home"
    home.mkdir()
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("MPL", "XDG_"))}
    env.update(HOME=str(home), TMPDIR=str(tmp), MPLBACKEND="Agg", PYTHONPATH=str(ROOT))
    code = ("from pacing import read_course, get_preset, simulate, save_figures; "
            f"c = read_course({str(TRACKS / 'ecmi2009-proxy.csv')!r}); "
            "r = simulate(c, get_preset('ecmi2009'), 400.0); "
            f"print(len(save_figures({{'constant': r}}, {str(tmp_path / 'out')!r})))")
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert int(proc.stdout.strip()) >= 1
    assert list(home.iterdir()) == []  # no .cache, no .config
    assert list(tmp.iterdir()) == []  # the private folder went at exit


def test_matplotlib_keeps_the_users_config_dir(tmp_path, monkeypatch):
    from pacing import plots

    monkeypatch.setenv("MPLCONFIGDIR", str(tmp_path))
    assert plots.matplotlib_home() == str(tmp_path)


# -- bounded work -----------------------------------------------------------------------------------------
def test_heuristic_work_is_bounded():
    from pacing.solvers.heuristic import check_work

    assert check_work(1000, 20, 10.0, 737.0) == 1000 * 74
    with pytest.raises(InputError, match=r"10,000,000"):
        check_work(100_000, 1, 1.0, 800.0)
    with pytest.raises(InputError, match=r"level-loops"):
        check_work(10_000, 10_000, 1.0, 800.0)


def test_ipopt_options_are_checked_when_given(capfd):
    from pacing.solvers import NLPOptions

    for options, needle in (({"no_such_option": 1}, "No such IPOPT option: no_such_option"),
                            ({"mu_strategy": "sideways"}, "is not a valid setting for Option: mu_strategy"),
                            ({"print_level": 99}, "is not a valid setting for Option: print_level"),
                            ({"tol": "small"}, "tol = 'small'"),
                            ({"output_file": "/tmp/x.txt"}, "'output_file' is not allowed")):
        with pytest.raises(InputError, match=needle):
            NLPOptions(ipopt_options=options)
    assert NLPOptions(ipopt_options={"tol": 1e-9, "mu_strategy": "monotone"}).ipopt_options["tol"] == 1e-9
    out, err = capfd.readouterr()
    assert "Setting" not in out and "mu_strategy" not in out  # what IPOPT printed about them was caught


# -- the limits as docs/cli.md states them ------------------------------------------------------------------
def _limits_section() -> str:
    text = (ROOT / "docs" / "cli.md").read_text()
    return " ".join(text[text.index("## Limits"):text.index("## Bad input")].split())


def test_docs_state_the_limits():
    """docs/cli.md "Limits" states the code's limits: a change to one without the other fails here."""
    doc = _limits_section()
    assert f"from **{limits.MIN_SEGMENT_LENGTH_M:g} m** to" in doc
    assert f"at least **{limits.MIN_DELTA_P_W:g} W**" in doc
    assert f"at most **{limits.MAX_CASES:,} cases**" in doc
    for value in (limits.MAX_POINTS, limits.MAX_SEGMENTS, limits.MAX_FILE_BYTES, limits.MAX_HEURISTIC_LEVELS):
        assert f"{value:,}" in doc, value
    assert f"{limits.MAX_LENGTH_M / 1000:,.0f} km" in doc and f"1-{limits.MAX_JOBS}" in doc


def test_docs_state_every_bound_of_the_rider_and_the_model():
    import dataclasses

    from pacing.model import Model
    from pacing.rider import Rider

    doc = _limits_section()
    skip = {"temperature_c", "wind_from_deg", "max_speed_ms", "wind_speed_ms"}  # stated in other words or units
    checked = 0
    for cls in (Rider, Model):
        for f in dataclasses.fields(cls):
            spec = f.metadata["spec"]
            if f.name in skip or spec.high is None:
                continue
            low = 0 if spec.low is None else spec.low
            assert f"{low:,g}-{spec.high:,g}" in doc, (cls.__name__, f.name, low, spec.high)
            checked += 1
    assert checked >= 13
