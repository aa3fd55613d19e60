"""Read courses from files.

`read_course` picks the reader by content and extension.  This module holds
the two CSV forms of the report:

* a point matrix, header ``x_m,y_m,z_m``, one point a row [m];
* a profile, header ``distance_m,elevation_m`` (cumulative horizontal
  distance and elevation [m]).

Every error names the file and the row (1-based line number of the file).
"""
from __future__ import annotations

import csv
import gzip
import io as _io
import math
from pathlib import Path

from .course import Course
from .errors import InputError

POINT_HEADER = ("x_m", "y_m", "z_m")
PROFILE_HEADER = ("distance_m", "elevation_m")
MAX_FILE_BYTES = 200 * 1024 * 1024


def read_bytes(path: str | Path, limit: int = MAX_FILE_BYTES) -> bytes:
    """The file's bytes, gunzipped when gzip-compressed, within a size limit."""
    path = Path(path)
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    if path.is_dir():
        raise InputError(f"{path}: is a folder, not a course file")
    if size > limit:
        raise InputError(f"{path}: file is {size} bytes, more than the limit of {limit} bytes")
    data = path.read_bytes()
    if data[:2] == b"\x1f\x8b":
        try:
            with gzip.GzipFile(fileobj=_io.BytesIO(data)) as fh:
                data = fh.read(limit + 1)
        except (OSError, EOFError) as exc:
            raise InputError(f"{path}: corrupt gzip file ({exc})") from None
        if len(data) > limit:
            raise InputError(f"{path}: decompressed size is more than the limit of {limit} bytes")
    return data


def _decode_text(data: bytes, path) -> str:
    if b"\x00" in data:
        raise InputError(f"{path}: binary data, not a text course file")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte {exc.start})") from None


def parse_csv_course(text: str, path="course.csv", **course_kwargs) -> Course:
    """Parse the point-matrix or profile CSV form (see module doc)."""
    rows = list(csv.reader(_io.StringIO(text)))
    numbered = [(i + 1, r) for i, r in enumerate(rows) if any(cell.strip() for cell in r)]
    if not numbered:
        raise InputError(f"{path}: empty file")
    line, header = numbered[0]
    header = tuple(h.strip().lower() for h in header)
    if header == POINT_HEADER:
        kind = "points"
    elif header == PROFILE_HEADER:
        kind = "profile"
    else:
        raise InputError(
            f"{path}: row {line}: header {','.join(header)!r} is neither {','.join(POINT_HEADER)!r} "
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


def read_course(path: str | Path, **course_kwargs) -> Course:
    """Read a course file; the format is chosen by content and extension.

    Parameters
    ----------
    path : str or Path
        A CSV point matrix or profile (optionally gzip-compressed).
    **course_kwargs
        Passed to `Course` (for example ``slope_method``).

    Raises
    ------
    InputError
        One line naming the file, the row and what is wrong.
    """
    data = read_bytes(path)
    if not data.strip():
        raise InputError(f"{path}: empty file")
    text = _decode_text(data, path)
    return parse_csv_course(text, path, **course_kwargs)
