"""Peak memory of reading a course file, against its size: CSV, GPX, TCX and FIT, from 1 MB to 200 MB.

Issue 16 asks that memory be bounded by the input limits (200 MB a file,
before and after gunzip; `pacing.limits`): peak RSS under 20 times the
decompressed size of the file, and under 1.5 GB at the limit.  Each file
is written here, point by point, as a device or a planner writes it:

* CSV: a point matrix ``x_m,y_m,z_m`` with millimetres (about 28 bytes a point);
* GPX: 1 Hz ``trkpt`` with latitude, longitude to 7 decimals, ``ele`` and
  ``time`` (about 110 bytes);
* TCX: 1 Hz ``Trackpoint`` with time, position, altitude, distance, heart
  rate, cadence and power (about 390 bytes);
* FIT: 1 Hz ``record`` messages with time, position, altitude, power,
  heart rate and cadence (21 bytes; ``tests/fitfile.py``'s writer);

on a loop around 46 N, 14 E with a point every 8 m (29 km/h at 1 Hz).
Each file is read in a fresh process, which reports its own peak RSS
(``VmHWM`` of ``/proc/self/status``): "read" is the reader alone (`pacing.io.read_track`, or
`pacing.io.parse_csv_points` for a CSV: the bytes to the points, the
stage that grows with the file), "course" the whole `pacing.read_course`
with the default cleaning (a CSV resampled to 100 m segments), for the
files whose course is within the limits of a course.  A file with more
than `pacing.limits.MAX_POINTS` points is refused once that many are read:
its row shows the memory of the refusal.  The table gives the peak above
an idle ``import pacing`` too (the interpreter, numpy and the imports hold
about 30 MB, whatever the file; the section says what it measured).

Run: ``python benchmarks/bench_memory.py [--sizes 1,5,20,50,100,200] [--formats csv,gpx,tcx,fit] [--no-write]``
(the full range takes about 20 minutes; the FIT reader, fitdecode, reads about 20,000 records a second).
"""
from __future__ import annotations

import argparse
import gzip
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MB = 1 << 20
FORMATS = ("csv", "gpx", "tcx", "fit")
SIZES_MB = (1, 5, 20, 50, 100, 200)
#: Files up to this size are also read as a course (the whole cleaning) [MB].
COURSE_MAX_MB = 5
STEP_M = 8.0
RADIUS_M = 5000.0


def _points(n: int):
    """(lat, lon, ele, t) of n points 8 m apart on a 31 km loop, climbing and falling 60 m a lap."""
    lat0, lon0 = 46.0, 14.0
    for i in range(n):
        a = i * STEP_M / RADIUS_M
        lat = lat0 + RADIUS_M * math.sin(a) / 111_320.0
        lon = lon0 + RADIUS_M * (1 - math.cos(a)) / (111_320.0 * math.cos(math.radians(lat0)))
        yield lat, lon, 500.0 + 30.0 * math.sin(a), float(i)


def _iso(t: float) -> str:
    import datetime as dt

    return (dt.datetime(2026, 6, 1, 6, 0, tzinfo=dt.timezone.utc) + dt.timedelta(seconds=t)).strftime(
        "%Y-%m-%dT%H:%M:%SZ")


def write_file(fmt: str, size_mb: float, folder: Path) -> tuple[Path, int]:
    """A `fmt` file of about `size_mb` MB (never more: 200 MB is the limit); its path and number of points."""
    target = int(size_mb * MB) - 4096
    path = folder / f"course-{size_mb:g}mb.{fmt}"
    if fmt == "fit":
        n = (target - 64) // 21
        write_fit_stream(path, ({"lat": la, "lon": lo, "ele": e, "t": t, "power": 200, "hr": 140, "cad": 90}
                                for la, lo, e, t in _points(n)))
        return path, n
    head, row, tail = {
        "csv": ("x_m,y_m,z_m\n", None, ""),
        "gpx": ('<?xml version="1.0" encoding="UTF-8"?>\n<gpx version="1.1" creator="bench_memory" '
                'xmlns="http://www.topografix.com/GPX/1/1"><trk><name>loop</name><trkseg>\n',
                '<trkpt lat="{:.7f}" lon="{:.7f}"><ele>{:.1f}</ele><time>{}</time></trkpt>\n',
                "</trkseg></trk></gpx>\n"),
        "tcx": ('<?xml version="1.0" encoding="UTF-8"?>\n<TrainingCenterDatabase xmlns='
                '"http://www.garmin.com/xmlschemas/TrainingCenterDatabase/v2"><Activities><Activity Sport="Biking">'
                "<Id>2026-06-01T06:00:00Z</Id><Lap><Track>\n",
                "<Trackpoint><Time>{3}</Time><Position><LatitudeDegrees>{0:.7f}</LatitudeDegrees><LongitudeDegrees>"
                "{1:.7f}</LongitudeDegrees></Position><AltitudeMeters>{2:.1f}</AltitudeMeters><DistanceMeters>{4:.1f}"
                "</DistanceMeters><HeartRateBpm><Value>140</Value></HeartRateBpm><Cadence>90</Cadence><Extensions>"
                '<TPX xmlns="http://www.garmin.com/xmlschemas/ActivityExtension/v2"><Watts>200</Watts></TPX>'
                "</Extensions></Trackpoint>\n",
                "</Track></Lap></Activity></Activities></TrainingCenterDatabase>\n"),
    }[fmt]
    n = 0
    with path.open("w") as fh:
        fh.write(head)
        size = len(head)
        batch = []
        for la, lo, e, t in _points(10**9):
            if fmt == "csv":
                a = t * STEP_M / RADIUS_M
                line = f"{RADIUS_M * math.sin(a):.3f},{RADIUS_M * (1 - math.cos(a)):.3f},{e:.3f}\n"
            elif fmt == "gpx":
                line = row.format(la, lo, e, _iso(t))
            else:
                line = row.format(la, lo, e, _iso(t), t * STEP_M)
            if size + len(line) + len(tail) > target:
                break
            batch.append(line)
            size += len(line)
            n += 1
            if len(batch) >= 10_000:
                fh.write("".join(batch))
                batch = []
        fh.write("".join(batch) + tail)
    return path, n


def _crc_table() -> list[int]:
    table = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = (c >> 1) ^ 0xA001 if c & 1 else c >> 1
        table.append(c)
    return table


_CRC = _crc_table()


def _crc(data: bytes, crc: int = 0) -> int:
    """The FIT SDK's CRC-16 (CRC-16/ARC), a byte at a time (the same as tests/fitfile.py's nibble version)."""
    t = _CRC
    for b in data:
        crc = (crc >> 8) ^ t[(crc ^ b) & 0xFF]
    return crc


def write_fit_stream(path: Path, points) -> None:
    """tests/fitfile.py's FIT activity, written as a stream (a 200 MB file without 200 MB of dicts in memory)."""
    import struct

    sys.path.insert(0, str(ROOT))
    from tests.fitfile import _RECORD_FIELDS, FIT_EPOCH_POSIX_S, _value

    semi = 2**31 / 180.0
    fmt = "<B" + "".join(f[3] for f in _RECORD_FIELDS)
    with path.open("w+b") as fh:
        fh.write(b"\0" * 14)  # the header, once the size is known
        body = bytearray(struct.pack("<BBBHB", 0x40, 0, 0, 0, 1) + bytes((0, 1, 0x00)) + struct.pack("<BB", 0x00, 4))
        body += struct.pack("<BBBHB", 0x41, 0, 0, 20, len(_RECORD_FIELDS))
        for num, size, base, _ in _RECORD_FIELDS:
            body += bytes((num, size, base))
        size = 0
        for p in points:
            body += struct.pack(fmt, 0x01,
                                _value(1.5e9 + p["t"] - FIT_EPOCH_POSIX_S, 1, 0, 0xFFFFFFFF, 0, 0xFFFFFFFE),
                                _value(p["lat"], semi, 0, 0x7FFFFFFF, -0x7FFFFFFF, 0x7FFFFFFE),
                                _value(p["lon"], semi, 0, 0x7FFFFFFF, -0x7FFFFFFF, 0x7FFFFFFE),
                                _value(p["ele"], 5, 500, 0xFFFFFFFF, 0, 0xFFFFFFFE),
                                _value(p["power"], 1, 0, 0xFFFF, 0, 0xFFFE), _value(p["hr"], 1, 0, 0xFF, 0, 0xFE),
                                _value(p["cad"], 1, 0, 0xFF, 0, 0xFE))
            if len(body) > MB:
                fh.write(body)
                size += len(body)
                body = bytearray()
        fh.write(body)
        size += len(body)
        header = struct.pack("<BBHI4s", 14, 0x20, 2132, size, b".FIT")
        header += struct.pack("<H", _crc(header))
        fh.seek(0)
        fh.write(header)
        fh.seek(0)
        crc = 0
        while chunk := fh.read(MB):
            crc = _crc(chunk, crc)
        fh.write(struct.pack("<H", crc))


CHILD = r"""
import json, resource, sys, time
mode, fmt, path = sys.argv[1:4]
t0 = time.perf_counter()
out = {}
try:
    if mode == "read" and fmt == "csv":
        from pacing.io import parse_csv_points, read_bytes
        kind, x, y, z = parse_csv_points(read_bytes(path), path)
        out["points"] = len(x)
    elif mode == "read":
        from pacing.io import read_track
        out["points"] = read_track(path).n_points
    else:
        from pacing import read_course
        course = read_course(path, segment_length_m=100.0) if fmt == "csv" else read_course(path)
        out["segments"] = course.n_segments
except Exception as exc:
    out["error"] = " ".join(str(exc).replace(path, path.rsplit("/", 1)[-1]).split())[:160]  # the file by its name
out["seconds"] = time.perf_counter() - t0
# VmHWM, the peak of this process's own memory: ru_maxrss would count the forked parent's pages before exec
for line in open("/proc/self/status"):
    if line.startswith("VmHWM:"):
        out["peak_mb"] = int(line.split()[1]) / 1024.0
print(json.dumps(out))
"""


def measure(mode: str, fmt: str, path: Path | str) -> dict:
    proc = subprocess.run([sys.executable, "-c", CHILD, mode, fmt, str(path)], capture_output=True, text=True,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))
    if proc.returncode != 0:
        return {"error": proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else f"exit {proc.returncode}",
                "peak_mb": math.nan, "seconds": math.nan}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default=",".join(map(str, SIZES_MB)))
    parser.add_argument("--formats", default=",".join(FORMATS))
    parser.add_argument("--no-write", action="store_true", help="print only, leave docs/benchmarks.md alone")
    args = parser.parse_args(argv)
    sizes = [float(s) for s in args.sizes.split(",")]
    rows, idle = [], {}
    with tempfile.TemporaryDirectory(prefix="pacing-bench-memory-") as tmp:
        for fmt in args.formats.split(","):
            tiny, _ = write_file(fmt, 0.01, Path(tmp))  # the reader on 10 kB: the interpreter, numpy, the imports
            idle[fmt] = measure("read", fmt, tiny)["peak_mb"]
            print(f"{fmt}: {idle[fmt]:.0f} MB reading 10 kB", flush=True)
            for size in sizes:
                path, n = write_file(fmt, size, Path(tmp))
                real_mb = path.stat().st_size / MB
                read = measure("read", fmt, path)
                course = measure("course", fmt, path) if size <= COURSE_MAX_MB else None
                row = {"format": fmt, "size_mb": real_mb, "points": n, "read": read, "course": course}
                rows.append(row)
                print(_text(row, idle[fmt]), flush=True)
                path.unlink()
    body = table(rows, idle)
    print(body)
    if not args.no_write:
        from _report import write_section

        write_section("memory", "Memory: peak RSS of reading a course file", "python benchmarks/bench_memory.py", body)
    return 0


def _text(r: dict, idle: float) -> str:
    read = r["read"]
    what = read.get("error") or f"{read.get('points', 0):,} points"
    course = r["course"]
    extra = "" if course is None else f"; course {course['peak_mb']:.0f} MB ({course.get('error') or course.get('segments')})"
    return (f"{r['format']:>4} {r['size_mb']:7.1f} MB {r['points']:>10,} pts: read peak {read['peak_mb']:6.0f} MB "
            f"({(read['peak_mb'] - idle) / r['size_mb']:5.1f} x the size above idle) in {read['seconds']:6.1f} s "
            f"[{what}]{extra}")


def table(rows: list[dict], idle: dict) -> str:
    base = ", ".join(f"{fmt} {mb:.0f} MB" for fmt, mb in idle.items())
    lines = [
        "Each file written point by point as a device or a planner writes it (`benchmarks/bench_memory.py` says "
        "how), read in a fresh process that reports its own peak RSS.  The reader on a 10 kB file (the "
        f"interpreter, numpy and the imports) peaks at {base}; \"above idle\" is the peak less that, over the "
        "file's size.  \"read\": "
        "the reader, bytes to points; \"course\": `read_course` with the default cleaning (a CSV resampled to "
        "100 m), for the files whose course fits the limits of a course (`pacing.limits`).",
        "",
        "| format | file [MB] | points | read: peak RSS [MB] | peak / size | above idle / size | read time [s] "
        "| outcome | course: peak RSS [MB] |",
        "|---|---:|---:|---:|---:|---:|---:|---|---:|",
    ]
    worst, worst_big, at_limit = 0.0, 0.0, 0.0
    for r in rows:
        read = r["read"]
        ratio = (read["peak_mb"] - idle[r["format"]]) / r["size_mb"]
        worst = max(worst, ratio)
        if r["size_mb"] >= 19:
            worst_big = max(worst_big, read["peak_mb"] / r["size_mb"])
        if r["size_mb"] >= 190:
            at_limit = max(at_limit, read["peak_mb"])
        outcome = read.get("error") or f"{read.get('points', 0):,} points read"
        course = "" if r["course"] is None else f"{r['course']['peak_mb']:.0f}"
        lines.append(f"| {r['format']} | {r['size_mb']:.1f} | {r['points']:,} | {read['peak_mb']:.0f} "
                     f"| {read['peak_mb'] / r['size_mb']:.1f} | {ratio:.1f} "
                     f"| {read['seconds']:.1f} | {outcome} | {course} |")
    lines += ["", f"Largest peak above idle, per byte of file: {worst:.1f} x (target < 20 x); the whole peak over "
              f"the size, for files of 20 MB and more: at most {worst_big:.1f} x; "
              f"largest peak at the 200 MB limit: {at_limit:.0f} MB (target < 1,536 MB)."]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    raise SystemExit(main())
