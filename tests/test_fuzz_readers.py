"""Fuzz every course reader: whatever the bytes, a Course or an InputError, nothing else.

Seeds are real data: the first trackpoints of the bundled Slovenia ride as
TCX (its own bytes), as GPX and as FIT; the head of the report's proxy CSV;
and the head of every file in ../shared/tracks/real when it is there.
Hypothesis flips, inserts, deletes and replaces bytes, truncates, swaps
numbers for nasty ones (nan, 1e309, out-of-range latitudes) and tries
plain random bytes, each under every extension.  The examples are
derandomized so CI is reproducible; set PACING_FUZZ_EXAMPLES=5000 to
search further with fresh randomness.
"""
from __future__ import annotations

import gzip
import os
import re
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from pacing import Course, InputError, read_course

from .conftest import SHARED_REAL, TRACKS
from .fitfile import write_fit
from .gpsfiles import gpx_doc

EXAMPLES = int(os.environ.get("PACING_FUZZ_EXAMPLES", "100"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize="PACING_FUZZ_EXAMPLES" not in os.environ,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large], database=None)
EXTENSIONS = [".gpx", ".tcx", ".fit", ".csv", ".gpx.gz", ".txt", ""]
NASTY_NUMBERS = ["nan", "inf", "-inf", "1e309", "-1e309", "1e-400", "", " ", "-0", "90.0000001", "-180.5",
                 "1_000", "\u0663", "0x1A", "1e5", "99999", "-99999", "4294967296", "&amp;", "1,5"]


def _seeds() -> dict[str, bytes]:
    raw = gzip.decompress((TRACKS / "slovenia-hilly-27km-power-hr.tcx.gz").read_bytes())
    ends = [m.end() for m in re.finditer(rb"</Trackpoint>", raw[:200_000])]
    tcx = raw[: ends[40]] + b"\n</Track></Lap></Activity></Activities></TrainingCenterDatabase>\n"
    from pacing.gps import parse_tcx

    track = parse_tcx(tcx, "seed.tcx")
    power = ['<gpxpx:PowerInWatts xmlns:gpxpx="urn:p">%d</gpxpx:PowerInWatts>' % p for p in track.power_w]
    gpx = gpx_doc([(la, lo, e, w) for la, lo, e, w in zip(track.lat_deg, track.lon_deg, track.ele_m, power)])
    fit = write_fit([{"lat": la, "lon": lo, "ele": e, "power": p}
                     for la, lo, e, p in zip(track.lat_deg, track.lon_deg, track.ele_m, track.power_w)])
    csv = b"".join((TRACKS / "ecmi2009-proxy.csv").read_bytes().splitlines(keepends=True)[:30])
    seeds = {"tcx": tcx, "gpx": gpx.encode(), "fit": fit, "csv": csv, "tcx.gz": gzip.compress(tcx)}
    if SHARED_REAL.is_dir():
        for f in sorted(SHARED_REAL.iterdir()):
            if f.suffix in (".gpx", ".tcx") or f.name.endswith(".tcx.gz"):
                data = f.read_bytes()
                data = gzip.decompress(data) if data[:2] == b"\x1f\x8b" else data
                seeds["real:" + f.name] = data[:6000]  # a head: truncated mid-element, still a fair seed
    return seeds


SEEDS = _seeds()
SEED_NAMES = sorted(SEEDS)


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def read_or_input_error(folder: Path, data: bytes, ext: str):
    f = folder / f"case{ext}"
    f.write_bytes(data)
    try:
        course = read_course(f)
    except InputError as exc:
        message = str(exc)
        assert "\n" not in message and str(f) in message, message
        return None
    assert isinstance(course, Course)
    return course


def mutate(data: bytes, edits) -> bytes:
    buf = bytearray(data)
    for kind, pos, chunk in edits:
        if not buf:
            buf += chunk
            continue
        i = pos % len(buf)
        if kind == "flip":
            buf[i] ^= chunk[0] or 1
        elif kind == "insert":
            buf[i:i] = chunk
        elif kind == "delete":
            del buf[i:i + len(chunk)]
        else:
            buf[i:i + len(chunk)] = chunk
    return bytes(buf)


edits = st.lists(st.tuples(st.sampled_from(["flip", "insert", "delete", "replace"]), st.integers(0, 2**31),
                           st.binary(min_size=1, max_size=6)), min_size=1, max_size=6)


@FUZZ
@given(seed=st.sampled_from(SEED_NAMES), changes=edits, ext=st.sampled_from(EXTENSIONS))
@example(seed="fit", changes=[("insert", 21348, b"\x00\x00")], ext=".gpx")  # fitdecode's own assert fired
def test_mutated_real_bytes(fuzz_dir, seed, changes, ext):
    read_or_input_error(fuzz_dir, mutate(SEEDS[seed], changes), ext)


@FUZZ
@given(seed=st.sampled_from(SEED_NAMES), cut=st.floats(0.0, 1.0), ext=st.sampled_from(EXTENSIONS))
def test_truncated_files(fuzz_dir, seed, cut, ext):
    data = SEEDS[seed]
    read_or_input_error(fuzz_dir, data[: int(cut * len(data))], ext)


_NUMBER = re.compile(rb"-?\d+(?:\.\d+)?")


@FUZZ
@given(seed=st.sampled_from([s for s in SEED_NAMES if s in ("gpx", "tcx", "csv") or s.startswith("real:")]),
       picks=st.lists(st.tuples(st.integers(0, 10**6), st.sampled_from(NASTY_NUMBERS)), min_size=1, max_size=4))
def test_nasty_numbers(fuzz_dir, seed, picks):
    data = SEEDS[seed]
    spans = [m.span() for m in _NUMBER.finditer(data)]
    for k, text in sorted(picks, key=lambda p: -(p[0] % len(spans))):
        a, b = spans[k % len(spans)]
        data = data[:a] + text.encode() + data[b:]
        spans = [m.span() for m in _NUMBER.finditer(data)] or [(0, 0)]
    read_or_input_error(fuzz_dir, data, "." + seed.split(":")[-1].split(".")[-1] if "." in seed else ".gpx")


@FUZZ
@given(data=st.binary(max_size=3000), ext=st.sampled_from(EXTENSIONS),
       prefix=st.sampled_from([b"", b"<?xml version='1.0'?><gpx>", b"<TrainingCenterDatabase>",
                               b"\x0e\x20\x54\x08\x00\x10\x00\x00.FIT", b"\x1f\x8b", b"x_m,y_m,z_m\n"]))
def test_random_bytes(fuzz_dir, data, ext, prefix):
    read_or_input_error(fuzz_dir, prefix + data, ext)


@pytest.mark.parametrize("seed", SEED_NAMES)
def test_seeds_themselves_read(fuzz_dir, seed):
    ext = {"gpx": ".gpx", "tcx": ".tcx", "fit": ".fit", "csv": ".csv", "tcx.gz": ".tcx.gz"}.get(seed, ".xml")
    course = read_or_input_error(fuzz_dir, SEEDS[seed], ext)
    if not seed.startswith("real:"):  # the real heads are cut mid-element
        assert course is not None and course.n_segments >= 1
