"""Read courses from files.

`read_course` is the one entry point: it reads the bytes (`read_bytes`:
size limit, gunzip), picks the reader by content and extension
(`sniff_format`), and returns a `Course`::

    bytes --sniff_format--> csv  --parse_csv_course-------------------------> Course
                            gpx, tcx, fit --pacing.gps--> GpsTrack --pacing.cleaning--> Course

This module holds the two CSV forms of the report:

* a point matrix, header ``x_m,y_m,z_m``, one point a row [m];
* a profile, header ``distance_m,elevation_m`` (cumulative horizontal
  distance and elevation [m]).

A CSV course is used as it is unless cleaning is asked for; a GPS file is
always cleaned (`pacing.cleaning`, defaults in ``docs/courses.md``).
Every error names the file and the row (1-based line number of the file)
or the point.
"""
from __future__ import annotations

import csv
import gzip
import io as _io
import math
import re
import tomllib
import zlib
from pathlib import Path

from .course import Course
from .errors import InputError

POINT_HEADER = ("x_m", "y_m", "z_m")
PROFILE_HEADER = ("distance_m", "elevation_m")
MAX_FILE_BYTES = 200 * 1024 * 1024


def read_bytes(path: str | Path, limit: int = MAX_FILE_BYTES) -> bytes:
    """The file's bytes, gunzipped when gzip-compressed, within a size limit.

    At most `limit` + 1 bytes are ever read (also from a device or a pipe,
    whose size the file system does not know), and at most `limit` bytes
    are decompressed.
    """
    path = Path(path)
    try:
        if path.is_dir():
            raise InputError(f"{path}: is a folder, not a file")
        with path.open("rb") as fh:
            data = fh.read(limit + 1)
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if len(data) > limit:
        raise InputError(f"{path}: more than the limit of {limit} bytes")
    if data[:2] == b"\x1f\x8b":
        try:
            with gzip.GzipFile(fileobj=_io.BytesIO(data)) as fh:
                data = fh.read(limit + 1)
        except (OSError, EOFError, zlib.error) as exc:  # zlib.error: a corrupt deflate stream
            raise InputError(f"{path}: corrupt gzip file ({exc})") from None
        if len(data) > limit:
            raise InputError(f"{path}: decompressed size is more than the limit of {limit} bytes")
    return data


def read_number_table(path: str | Path, header: tuple[str, ...], *, what: str, max_rows: int,
                      limit: int = MAX_FILE_BYTES) -> "np.ndarray":
    """A CSV of numbers with exactly `header`, as a (rows, columns) float array.

    Every failure is one `InputError` naming the file, the row (its line
    number) and what is wrong.  At most `max_rows` + 1 rows are returned:
    parsing stops there, so the caller can say "more than ..." cheaply.
    """
    import numpy as np

    text = _decode_text(read_bytes(path, limit), path)
    rows = []
    seen_header = False
    reader = csv.reader(_io.StringIO(text, newline=None))
    for row in reader:
        line = reader.line_num
        if not any(cell.strip() for cell in row):
            continue
        if not seen_header:
            if tuple(h.strip() for h in row) != header:
                raise InputError(f"{path}: row {line}: expected the header {','.join(header)!r}")
            seen_header = True
            continue
        if len(row) != len(header):
            raise InputError(f"{path}: row {line}: expected {len(header)} columns, got {len(row)}")
        values = []
        for name, cell in zip(header, row):
            try:
                x = float(cell)
            except ValueError:
                raise InputError(f"{path}: row {line}: {name} {cell.strip()!r} is not a number") from None
            if not math.isfinite(x):
                raise InputError(f"{path}: row {line}: {name} is {cell.strip()!r}, not a finite number")
            values.append(x)
        rows.append(values)
        if len(rows) > max_rows:  # the caller says what is too many; nothing further is read
            break
    if not seen_header:
        raise InputError(f"{path}: empty {what}")
    return np.array(rows, dtype=float).reshape(-1, len(header))


def read_power(spec, n_segments: int, path_label: str = "--power"):
    """A constant power [W] (a number) or one per segment from a CSV with the header ``power_w``."""
    try:
        return float(spec)
    except (TypeError, ValueError):
        pass
    table = read_number_table(spec, ("power_w",), what="power file", max_rows=n_segments)
    if len(table) != n_segments:
        count = f"more than {n_segments}" if len(table) > n_segments else str(len(table))
        raise InputError(f"{spec}: {count} powers for a course of {n_segments} segments")
    return table[:, 0]


def _decode_text(data: bytes, path) -> str:
    if b"\x00" in data:
        raise InputError(f"{path}: binary data, not a text course file")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte {exc.start})") from None


def parse_csv_course(text: str, path="course.csv", **course_kwargs) -> Course:
    """Parse the point-matrix or profile CSV form (see module doc)."""
    # newline=None: CR-only (old Mac) and CRLF files read as LF.  A row is
    # numbered by the file line it starts on; blank lines are skipped.
    reader = csv.reader(_io.StringIO(text, newline=None))
    numbered = []
    while True:
        start = reader.line_num + 1
        try:
            r = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:  # a field over the csv module's size limit, ...
            raise InputError(f"{path}: row {start}: not a CSV course file ({exc})") from None
        if any(cell.strip() for cell in r):
            numbered.append((start, r))
    if not numbered:
        raise InputError(f"{path}: empty file")
    line, header = numbered[0]
    header = tuple(h.strip().lower() for h in header)
    if header == POINT_HEADER:
        kind = "points"
    elif header == PROFILE_HEADER:
        kind = "profile"
    else:
        shown = ",".join(header)
        shown = shown if len(shown) <= 60 else shown[:57] + "..."
        raise InputError(
            f"{path}: row {line}: header {shown!r} is neither {','.join(POINT_HEADER)!r} "
            f"nor {','.join(PROFILE_HEADER)!r}"
        )
    body = numbered[1:]
    if not body:
        raise InputError(f"{path}: header only, no points")
    values, lines = [], []
    for line, row in body:
        if len(row) != len(header):
            raise InputError(f"{path}: row {line}: expected {len(header)} columns, got {len(row)}")
        nums = []
        for name, cell in zip(header, row):
            try:
                x = float(cell)
            except ValueError:
                raise InputError(f"{path}: row {line}: {name} {cell.strip()!r} is not a number") from None
            if not math.isfinite(x):
                raise InputError(f"{path}: row {line}: {name} is {cell.strip()!r}, not a finite number")
            nums.append(x)
        values.append(nums)
        lines.append(line)
    if len(values) < 2:
        raise InputError(f"{path}: only one point; a course needs at least 2")
    cols = list(zip(*values))
    name = Path(str(path)).name
    label = lambda i: f"row {lines[i]}"  # noqa: E731
    if kind == "points":
        course = Course(cols[0], cols[1], cols[2], name=name, point_label=label,
                        meta={"reader": "csv-points", "source": str(path)}, **course_kwargs)
    else:
        d = cols[0]
        for i in range(1, len(d)):
            if d[i] < d[i - 1]:
                raise InputError(f"{path}: row {lines[i]}: distance_m decreases ({d[i]:g} < {d[i - 1]:g})")
        course = Course(d, [0.0] * len(d), cols[1], name=name, point_label=label,
                        meta={"reader": "csv-profile", "source": str(path)}, **course_kwargs)
    return course


GPS_FORMATS = ("gpx", "tcx", "fit")
_EXTENSIONS = {".gpx": "gpx", ".tcx": "tcx", ".fit": "fit", ".csv": "csv"}
_XML_PROLOG = re.compile(rb"\s*(<\?.*?\?>|<!--.*?-->|<!DOCTYPE[^>]*>)", re.S)
_XML_ROOT = re.compile(rb"<(?:[A-Za-z_][\w.-]*:)?([A-Za-z_][\w.-]*)")


def sniff_format(data: bytes, path="course") -> str:
    """``"gpx"``, ``"tcx"``, ``"fit"`` or ``"csv"``: by content, then by extension.

    A FIT file is known by its header (``.FIT`` at byte 8), XML by its root
    element (``gpx``, ``TrainingCenterDatabase``).  When the content does
    not tell (a truncated or garbled file), the extension (``.gz``
    ignored) picks the reader, which then says what is wrong; otherwise it
    is read as CSV.
    """
    if len(data) >= 12 and data[0] in (12, 14) and data[8:12] == b".FIT":
        return "fit"
    head = data[:65536].lstrip(b"\xef\xbb\xbf \t\r\n")
    if head.startswith(b"<"):
        pos = 0
        while (m := _XML_PROLOG.match(head, pos)) and m.end() > pos:
            pos = m.end()
        root = _XML_ROOT.match(head[pos:].lstrip())
        name = root.group(1).decode("ascii", "replace") if root else ""
        if name == "gpx":
            return "gpx"
        if name == "TrainingCenterDatabase":
            return "tcx"
        if name:
            raise InputError(f"{path}: XML with root element <{name}> is neither GPX (<gpx>) nor TCX "
                             f"(<TrainingCenterDatabase>)")
    suffixes = [x.lower() for x in Path(str(path)).suffixes]
    if suffixes and suffixes[-1] == ".gz":
        suffixes.pop()
    return _EXTENSIONS.get(suffixes[-1], "csv") if suffixes else "csv"


def read_track(path: str | Path):
    """The `pacing.gps.GpsTrack` of a GPX, TCX or FIT file (optionally gzip-compressed).

    The raw points with their recorded power, heart rate and cadence, before
    any cleaning.
    """
    data = read_bytes(path)
    if not data.strip():
        raise InputError(f"{path}: empty file")
    fmt = sniff_format(data, path)
    if fmt not in GPS_FORMATS:
        raise InputError(f"{path}: not a GPX, TCX or FIT file")
    return _parse_gps(data, path, fmt)


def _parse_gps(data: bytes, path, fmt: str):
    from . import gps

    if fmt == "gpx":
        return gps.parse_gpx(data, path)
    if fmt == "tcx":
        return gps.parse_tcx(data, path)
    if fmt == "fit":
        return gps.parse_fit(data, path)
    raise InputError(f"{path}: unknown GPS format {fmt!r}; expected one of {', '.join(GPS_FORMATS)}")


def read_course(path: str | Path, options=None, **values) -> Course:
    """Read a course file; the format is chosen by content and extension.

    Parameters
    ----------
    path : str or Path
        A CSV point matrix or profile, a GPX, TCX or FIT file; any of them
        optionally gzip-compressed.
    options : CourseOptions or mapping, optional
        ``segment_length_m`` [m], ``smooth_m`` [m], ``deadband_m`` [m],
        ``max_grade`` [-] and ``grade_method``
        (`pacing.cleaning.CourseOptions`); keywords change fields.  A GPS
        file is always cleaned (defaults where None); a CSV course only
        when a cleaning option is given.

    Returns
    -------
    Course
        With ``meta["cleaning"]``, the cleaning report, when cleaned.

    Raises
    ------
    InputError
        One line naming the file, the row or point and what is wrong.
    """
    from . import cleaning

    opts = cleaning.CourseOptions.make(options, **values)
    data = read_bytes(path)
    if not data.strip():
        raise InputError(f"{path}: empty file")
    fmt = sniff_format(data, path)
    if fmt in GPS_FORMATS:
        defaults = {"segment_length_m": cleaning.SEGMENT_LENGTH_M, "smooth_m": cleaning.SMOOTH_M,
                    "deadband_m": cleaning.DEADBAND_M, "max_grade": cleaning.MAX_GRADE}
        chosen = {k: defaults[k] if v is None else v for k, v in opts.cleaning.items()}
        return cleaning.course_from_track(_parse_gps(data, path, fmt), path=path, **chosen,
                                          grade_method=opts.grade_method)
    text = _decode_text(data, path)
    course = parse_csv_course(text, path, grade_method=opts.grade_method)
    if all(v is None for v in opts.cleaning.values()):
        return course
    x, y, z, report = cleaning.clean_points(course.x_m, course.y_m, course.z_m, name=str(path), **opts.cleaning)
    return Course(x, y, z, name=course.name, grade_method=course.grade_method,
                  meta={**course.meta, "cleaning": report})


def read_toml(path: str | Path, what: str) -> dict:
    """A TOML file as a dict; every failure is one InputError naming the file and `what` it should be."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise InputError(f"{path}: {what} not found") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not a {what}") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a valid TOML {what} ({exc})") from None
