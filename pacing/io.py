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

import gzip
import io as _io
import os
import re
import select
import stat
import tomllib
import zlib
from pathlib import Path

from .course import Course, check_points, check_size
from .errors import InputError
from .limits import MAX_FILE_BYTES, MAX_POINTS, MAX_TOML_BYTES, PIPE_IDLE_TIMEOUT_S

POINT_HEADER = ("x_m", "y_m", "z_m")
PROFILE_HEADER = ("distance_m", "elevation_m")
_READ_CHUNK = 1 << 20
_BLANK = re.compile(rb"[ \t\r\n\x0b\x0c]*\Z")


def read_bytes(path: str | Path, limit: int = MAX_FILE_BYTES, *, what: str = "file", gunzip: bool = True,
               idle_timeout_s: float = PIPE_IDLE_TIMEOUT_S) -> bytes:
    """The file's bytes, gunzipped when gzip-compressed, within a size limit.

    At most `limit` + 1 bytes are ever read, and at most `limit` bytes are
    decompressed.  A regular file is read as it is; a pipe or FIFO
    (``/dev/stdin``, ``mkfifo``) is opened without waiting for a writer (a
    FIFO nobody writes to is an empty file, never a hang) and given up
    after `idle_timeout_s` seconds without data; a device (``/dev/zero``,
    a terminal) or a socket is refused, since it has no end.

    Parameters
    ----------
    path : str or Path
    limit : int
        Most bytes [bytes], before and after gunzip.
    what : str
        What the file is, for messages (``"rider file"``).
    gunzip : bool
        Decompress gzip data (course, ride, power and wind files may be
        ``.gz``; TOML files may not).
    idle_timeout_s : float
        How long a pipe may send nothing [s].

    Raises
    ------
    InputError
        One line naming the file: not found, a folder, a device, unreadable,
        over the limit, corrupt gzip, a silent pipe.
    """
    path = Path(path)
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise InputError(f"{path}: {what} not found") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if stat.S_ISDIR(mode):
        raise InputError(f"{path}: is a folder, not a {what}")
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        raise InputError(f"{path}: is a device, not a {what} (a device has no end)")
    if stat.S_ISSOCK(mode):
        raise InputError(f"{path}: is a socket, not a {what}")
    try:
        if stat.S_ISFIFO(mode):
            data = _read_pipe(path, limit, idle_timeout_s)
        else:
            with path.open("rb") as fh:
                data = fh.read(limit + 1)
    except FileNotFoundError:
        raise InputError(f"{path}: {what} not found") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if len(data) > limit:
        raise InputError(f"{path}: more than the limit of {limit:,} bytes")
    if gunzip and data[:2] == b"\x1f\x8b":
        try:
            with gzip.GzipFile(fileobj=_io.BytesIO(data)) as fh:
                del data
                data = fh.read(limit + 1)
        except (OSError, EOFError, zlib.error) as exc:  # zlib.error: a corrupt deflate stream
            raise InputError(f"{path}: corrupt gzip file ({exc})") from None
        if len(data) > limit:
            raise InputError(f"{path}: decompressed size is more than the limit of {limit:,} bytes")
    return data


def _read_pipe(path: Path, limit: int, idle_timeout_s: float) -> bytes:
    """Read a pipe or FIFO to its end or `limit` + 1 bytes, never waiting for a writer or longer than the timeout."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # a FIFO without a writer opens at once
    chunks, size = [], 0
    try:
        poller = select.poll()
        poller.register(fd, select.POLLIN | select.POLLHUP)
        while size <= limit:
            try:
                chunk = os.read(fd, min(_READ_CHUNK, limit + 1 - size))
            except BlockingIOError:  # a writer, but nothing written yet
                if not poller.poll(idle_timeout_s * 1000):
                    raise InputError(f"{path}: no data for {idle_timeout_s:g} s from this pipe") from None
                continue
            if not chunk:  # end of file (or a FIFO nobody writes to)
                break
            chunks.append(chunk)
            size += len(chunk)
    finally:
        os.close(fd)
    return b"".join(chunks)


def is_blank(data: bytes) -> bool:
    """Whether `data` is empty or only white space (without copying it)."""
    return _BLANK.match(data) is not None


def read_number_table(path: str | Path, header: tuple[str, ...], *, what: str, max_rows: int,
                      bounds: dict | None = None, limit: int = MAX_FILE_BYTES) -> "np.ndarray":
    """A CSV of numbers with exactly `header`, as a (rows, columns) float array.

    Read in bounded chunks (`pacing.csvfile`).  Every failure is one
    `InputError` naming the file, the row (its line number) and what is
    wrong.  At most `max_rows` + 1 rows are returned: parsing stops there,
    so the caller can say "more than ..." cheaply.

    Parameters
    ----------
    bounds : dict, optional
        ``{column: (low, high, unit)}``: a value outside is an error naming
        the row.
    """
    import numpy as np

    from .csvfile import read_table

    def check(found, values, lines):
        for j, name in enumerate(found):
            if bounds and name in bounds:
                low, high, unit = bounds[name]
                bad = (values[:, j] < low) | (values[:, j] > high)
                if bad.any():
                    i = int(np.argmax(bad))
                    raise InputError(f"{path}: row {lines[i]}: {name} = {values[i, j]:g} is outside "
                                     f"{low:g}..{high:g}{' ' + unit if unit else ''}")

    data = read_bytes(path, limit, what=what)
    found, columns = read_table(data, path, (header,), what=what, max_rows=max_rows, stop_after_max=True,
                                on_chunk=check)
    if found is None:
        raise InputError(f"{path}: empty {what}")
    return np.column_stack(columns) if columns and len(columns[0]) else np.empty((0, len(header)))


def read_power(spec, n_segments: int, path_label: str = "--power"):
    """A constant power [W] (a number) or one per segment from a CSV with the header ``power_w``.

    Powers are checked against the bounds of any power a rider can make
    (0 to `pacing.limits.MAX_POWER_W`), a number naming `path_label`, a file
    naming its row.
    """
    from .limits import MAX_POWER_W
    from .validate import check_number

    try:
        value = float(spec)
    except (TypeError, ValueError):
        pass
    else:
        return check_number(value, path_label, low=0, high=MAX_POWER_W, unit="W")
    table = read_number_table(spec, ("power_w",), what="power file", max_rows=n_segments,
                              bounds={"power_w": (0.0, MAX_POWER_W, "W")})
    if len(table) != n_segments:
        count = f"more than {n_segments}" if len(table) > n_segments else str(len(table))
        raise InputError(f"{spec}: {count} powers for a course of {n_segments} segments")
    return table[:, 0]


def parse_csv_points(data, path="course.csv"):
    """The kind and the points of a CSV course, checked row by row as they are read.

    Parameters
    ----------
    data : bytes or str
        The file's content.
    path : str or Path
        Named in messages.

    Returns
    -------
    kind : {"points", "profile"}
    x_m, y_m, z_m : numpy.ndarray
        The points [m] (a profile runs along x, with y = 0).

    Raises
    ------
    InputError
        Naming the file and the row (its line number): not numbers, a
        coordinate out of bounds, a point that repeats the one before, a
        distance that decreases; an empty file, a header only, one point,
        more than `pacing.limits.MAX_POINTS` points.
    """
    import numpy as np

    from .csvfile import read_table

    if isinstance(data, str):
        data = data.encode("utf-8")

    def check(header, values, lines):
        label = lambda i: f"row {lines[i]}"  # noqa: E731
        if header == POINT_HEADER:
            check_points(values[:, 0], values[:, 1], values[:, 2], name=str(path), label=label)
            return
        d = values[:, 0]
        back = np.diff(d) < 0
        if back.any():
            i = int(np.argmax(back)) + 1
            raise InputError(f"{path}: row {lines[i]}: distance_m decreases ({d[i]:g} < {d[i - 1]:g})")
        check_points(d, np.zeros_like(d), values[:, 1], name=str(path), label=label)

    header, columns = read_table(data, path, (POINT_HEADER, PROFILE_HEADER), what="course file",
                                 max_rows=MAX_POINTS, lower=True, on_chunk=check)
    if header is None:
        raise InputError(f"{path}: empty file")
    n = len(columns[0])
    if n == 0:
        raise InputError(f"{path}: header only, no points")
    if n < 2:
        raise InputError(f"{path}: only one point; a course needs at least 2")
    if header == POINT_HEADER:
        return "points", columns[0], columns[1], columns[2]
    return "profile", columns[0], np.zeros(n), columns[1]


def parse_csv_course(data, path="course.csv", **course_kwargs) -> Course:
    """The `Course` of the point-matrix or profile CSV form (see module doc), used as it is."""
    kind, x, y, z = parse_csv_points(data, path)
    return Course(x, y, z, name=Path(str(path)).name,
                  meta={"reader": f"csv-{kind}", "source": str(path)}, **course_kwargs)


GPS_FORMATS = ("gpx", "tcx", "fit")
_EXTENSIONS = {".gpx": "gpx", ".tcx": "tcx", ".fit": "fit", ".csv": "csv"}
_XML_PROLOG = re.compile(rb"\s*(<\?.*?\?>|<!--.*?-->|<!DOCTYPE[^>]*>)", re.S)
_XML_ROOT = re.compile(rb"<(?:[A-Za-z_][\w.-]*:)?([A-Za-z_][\w.-]*)")


def _xml_head(data: bytes) -> bytes:
    """The first 64 kB of `data` as UTF-8 (a UTF-16 file, with or without its BOM, re-encoded)."""
    head = data[:65536]
    for marks, codec in (((b"\xff\xfe", b"<\x00"), "utf-16-le"), ((b"\xfe\xff", b"\x00<"), "utf-16-be")):
        if head.startswith(marks):
            body = head[2:] if head[:2] in (b"\xff\xfe", b"\xfe\xff") else head
            return body[: len(body) // 2 * 2].decode(codec, "replace").encode("utf-8")
    return head


def sniff_format(data: bytes, path="course") -> str:
    """``"gpx"``, ``"tcx"``, ``"fit"`` or ``"csv"``: by content, then by extension.

    A FIT file is known by its header (``.FIT`` at byte 8), XML by its root
    element (``gpx``, ``TrainingCenterDatabase``, with or without a
    namespace prefix; UTF-8 or UTF-16).  When the content does not tell (a
    truncated or garbled file), the extension (``.gz`` ignored) picks the
    reader, which then says what is wrong; otherwise it is read as CSV.
    """
    if len(data) >= 12 and data[0] in (12, 14) and data[8:12] == b".FIT":
        return "fit"
    head = _xml_head(data).lstrip(b"\xef\xbb\xbf \t\r\n")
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


def read_track(path: str | Path, fields: dict | None = None):
    """The `pacing.gps.GpsTrack` of a GPX, TCX or FIT file (optionally gzip-compressed).

    The raw points with their recorded power, heart rate and cadence, before
    any cleaning; `fields` asks for more recorded numbers
    (`pacing.gps.parse_gpx`).
    """
    data = read_bytes(path)
    if is_blank(data):
        raise InputError(f"{path}: empty file")
    fmt = sniff_format(data, path)
    if fmt not in GPS_FORMATS:
        raise InputError(f"{path}: not a GPX, TCX or FIT file")
    return _parse_gps(data, path, fmt, fields)


def _parse_gps(data: bytes, path, fmt: str, fields: dict | None = None):
    from . import gps

    if fmt == "gpx":
        return gps.parse_gpx(data, path, fields=fields)
    if fmt == "tcx":
        return gps.parse_tcx(data, path, fields=fields)
    if fmt == "fit":
        return gps.parse_fit(data, path)
    raise InputError(f"{path}: unknown GPS format {fmt!r}; expected one of {', '.join(GPS_FORMATS)}")


def read_course(path: str | Path, options=None, **values) -> Course:
    """Read a course file; the format is chosen by content and extension.

    Parameters
    ----------
    path : str or Path
        A CSV point matrix or profile, a GPX, TCX or FIT file; any of them
        optionally gzip-compressed.  At most `pacing.limits.MAX_FILE_BYTES`
        (before and after gunzip) and `pacing.limits.MAX_POINTS` points.
    options : CourseOptions or mapping, optional
        The cleaning options (`pacing.cleaning.CourseOptions`); keywords
        change fields.  A GPS file is always cleaned (defaults where None);
        a CSV course only when a cleaning option is given.

    Returns
    -------
    Course
        With ``meta["cleaning"]``, the cleaning report, when cleaned.

    Raises
    ------
    InputError
        One line naming the file, the row or point and what is wrong.
    """
    import numpy as np

    from . import cleaning

    opts = cleaning.CourseOptions.make(options, **values)
    data = read_bytes(path)
    if is_blank(data):
        raise InputError(f"{path}: empty file")
    fmt = sniff_format(data, path)
    if fmt in GPS_FORMATS:
        track = _parse_gps(data, path, fmt)
        del data  # the points are read: the bytes need not stay in memory while the course is cleaned
        return cleaning.course_from_track(track, path=path, options=opts)
    kind, x, y, z = parse_csv_points(data, path)
    del data
    meta = {"reader": f"csv-{kind}", "source": str(path)}
    name = Path(str(path)).name
    if not opts.cleans_csv:
        check_size(len(x) - 1, float(np.sqrt(np.diff(x) ** 2 + np.diff(y) ** 2 + np.diff(z) ** 2).sum()),
                   name=str(path))
        return Course(x, y, z, name=name, grade_method=opts.grade_method, meta=meta)
    x, y, z, report = cleaning.clean_points(x, y, z, name=str(path), **opts.cleaning)
    return Course(x, y, z, name=name, grade_method=opts.grade_method, meta={**meta, "cleaning": report})


def read_toml(path: str | Path, what: str) -> dict:
    """A TOML file as a dict; every failure is one InputError naming the file and `what` it should be.

    At most `pacing.limits.MAX_TOML_BYTES` are read (`read_bytes`: no
    device, no pipe without end).
    """
    path = Path(path)
    data = read_bytes(path, MAX_TOML_BYTES, what=what, gunzip=False)
    try:
        return tomllib.loads(data.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a valid TOML {what} ({' '.join(str(exc).split())})") from None
