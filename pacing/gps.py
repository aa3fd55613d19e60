"""Readers of GPS files: GPX, TCX and FIT bytes to a `GpsTrack`.

A `GpsTrack` holds the points as the device or the route planner wrote
them, in file order: latitude, longitude, elevation (NaN where missing) and
the recorded side data (time, power, heart rate, cadence; NaN where
missing).  Turning a track into a `Course` (duplicates, missing
elevations, geodesy, resampling, smoothing) is `pacing.cleaning`'s job.

* GPX: every ``trkpt`` of every track segment, in order; a file without
  track points is read as its routes (``rtept``).  Elements are matched on
  their local name, so a namespace prefix (``<g:gpx>``) or GPX 1.0 read
  like GPX 1.1.  Power, heart rate and cadence come from the point's
  ``<extensions>``, matched on the local tag name (``PowerInWatts``,
  ``power``, ``Watts``; ``hr``; ``cad``), whatever the namespace or the
  wrapper element.
* TCX: every ``Trackpoint`` of every activity, lap, track or course, in
  order; trackpoints without a ``Position`` (pauses, indoor) are skipped
  and counted.
* FIT: fitdecode, with CRC checks.  Every ``record`` message; positions are
  semicircles, altitude ``enhanced_altitude`` or ``altitude``.

Memory: XML is parsed as a stream, by expat's callbacks (`_XmlStream`):
no tree is built, each point is read as its element ends (a third less
time than ElementTree's ``iterparse`` events and a walk of each point's
element), and the numbers go into typed arrays of 8 bytes each, so a file
takes about the memory of its points, whatever its size
(``docs/benchmarks.md``, "Memory").  At most `pacing.limits.MAX_POINTS`
points are read.

Safety: entity declarations and external references are refused before
they are expanded (no "billion laughs", no reading of local files): the
refusals of defusedxml, made by expat's own handlers (`_expat`).
The encoding is the one the XML declares (UTF-8, UTF-16 with its byte
order mark, ISO-8859-1, ...), as the XML standard says.  Every failure is
an `InputError` with one line naming the file.
"""
from __future__ import annotations

import io as _io
import math
import struct
from array import array
from dataclasses import dataclass, field
from datetime import datetime, timezone

import numpy as np

from .errors import InputError
from .limits import GPS_ELEVATION_RANGE_M, MAX_POINTS

#: Elevations outside this range [m] are errors, not terrain.
ELEVATION_RANGE_M = GPS_ELEVATION_RANGE_M

_POWER_TAGS = {"powerinwatts", "power", "watts"}
_HR_TAGS = {"hr", "heartrate", "heartratebpm"}
_CAD_TAGS = {"cad", "cadence"}


@dataclass(frozen=True, eq=False)
class GpsTrack:
    """The points of a GPS file, in file order.

    Attributes
    ----------
    lat_deg, lon_deg : numpy.ndarray
        WGS84 latitude and longitude [degrees].
    ele_m : numpy.ndarray
        Elevation [m]; NaN where the point has none.
    time_s : numpy.ndarray
        Time stamp [s since 1970-01-01 UTC]; NaN where missing.
    power_w, heart_rate_bpm, cadence_rpm : numpy.ndarray
        Recorded power [W], heart rate [1/min], cadence [1/min]; NaN where
        missing.
    format : str
        ``"gpx"``, ``"tcx"`` or ``"fit"``.
    name : str or None
        The file's own name of the track, if any.
    kind : str
        What the points are: ``"track"`` or ``"route"`` (GPX),
        ``"trackpoints"`` (TCX), ``"records"`` (FIT).
    parts : int
        Number of pieces joined: GPX segments or routes, TCX tracks, FIT
        files in a chained stream.
    points_without_position : int
        Points skipped because they had no latitude and longitude.
    part_starts : tuple of int
        Index of the first point of each piece (GPX: each track segment or
        route with points; TCX: each track); ``(0,)`` when not known.
    extra : dict of str to numpy.ndarray
        The further fields asked for (``fields`` of `parse_gpx`), one value
        per point.
    """

    lat_deg: np.ndarray
    lon_deg: np.ndarray
    ele_m: np.ndarray
    time_s: np.ndarray
    power_w: np.ndarray
    heart_rate_bpm: np.ndarray
    cadence_rpm: np.ndarray
    format: str
    name: str | None = None
    kind: str = "track"
    parts: int = 1
    points_without_position: int = 0
    part_starts: tuple = (0,)
    extra: dict = field(default_factory=dict)

    @property
    def n_points(self) -> int:
        return len(self.lat_deg)

    def recorded_summary(self) -> dict:
        """Plain-type summary of the side data (for ``Course.meta``)."""
        out: dict = {}
        t = self.time_s[np.isfinite(self.time_s)]
        if len(t) >= 2:
            out["duration_s"] = float(t.max() - t.min())
            out["start_time"] = _iso(t.min())
        for key, values in (("power_w", self.power_w), ("heart_rate_bpm", self.heart_rate_bpm),
                            ("cadence_rpm", self.cadence_rpm)):
            v = values[np.isfinite(values)]
            if len(v):
                out[f"{key}_points"] = int(len(v))
                out[f"{key}_mean"] = round(float(v.mean()), 1)
                out[f"{key}_max"] = float(v.max())
        return out


def _iso(posix_s: float) -> str:
    return datetime.fromtimestamp(float(posix_s), tz=timezone.utc).isoformat().replace("+00:00", "Z")


# -- helpers ------------------------------------------------------------------
def _one_line(exc: BaseException, limit: int = 160) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _local(tag) -> str:
    return tag.rsplit("}", 1)[-1] if isinstance(tag, str) else ""


def _number(text) -> float:
    """A float from element text, NaN when missing or not a finite number."""
    if text is None:
        return math.nan
    try:
        x = float(str(text).strip())
    except (ValueError, OverflowError):
        return math.nan
    return x if math.isfinite(x) else math.nan


def _posix(value) -> float:
    """Seconds since the epoch of a datetime or an ISO 8601 string; NaN if unreadable."""
    if value is None:
        return math.nan
    try:
        if isinstance(value, str):
            value = datetime.fromisoformat(value.strip().replace("Z", "+00:00"))
        if value.tzinfo is None:
            value = value.replace(tzinfo=timezone.utc)
        return float(value.timestamp())
    except (ValueError, TypeError, OverflowError, OSError, AttributeError):
        return math.nan


COLUMNS = ("lat", "lon", "ele", "time", "power", "hr", "cad")


class _Points:
    """Columns of point values, 8 bytes a number, growing as points are read (no Python object per point)."""

    def __init__(self, path, extra=()):
        self.path = path
        self.cols = {k: array("d") for k in COLUMNS + tuple(extra)}
        self._appends = [(k, col.append) for k, col in self.cols.items()]
        self.n = 0

    def add(self, values: dict) -> None:
        if self.n >= MAX_POINTS:
            raise InputError(f"{self.path}: more than {MAX_POINTS:,} points, the limit of a course or ride file")
        get = values.get
        for key, append in self._appends:
            append(get(key, math.nan))
        self.n += 1


def _finish(path, fmt: str, points: _Points, extra=(), **kwargs) -> GpsTrack:
    """Validate the points and build the track (the columns become read-only arrays without a copy)."""
    if not points.n:
        raise InputError(f"{path}: no points with a position in this {fmt.upper()} file")
    cols = {}
    for key, col in points.cols.items():
        a = np.frombuffer(col, dtype=float) if len(col) else np.empty(0)
        a.setflags(write=False)
        cols[key] = a
    lat, lon, ele = cols["lat"], cols["lon"], cols["ele"]
    bad = ~(np.isfinite(lat) & np.isfinite(lon) & (np.abs(lat) <= 90) & (np.abs(lon) <= 180))
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"{path}: point {i + 1}: latitude {lat[i]:g}, longitude {lon[i]:g} is not a position on earth")
    lo, hi = ELEVATION_RANGE_M
    with np.errstate(invalid="ignore"):
        bad = np.isfinite(ele) & ((ele < lo) | (ele > hi))
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"{path}: point {i + 1}: elevation {ele[i]:g} m is outside {lo:g}..{hi:g} m")
    return GpsTrack(*(cols[k] for k in COLUMNS), format=fmt, extra={k: cols[k] for k in extra}, **kwargs)


# -- XML ------------------------------------------------------------------------
def _refuse_many(data: bytes, path, tags: tuple) -> None:
    """Refuse at once a file whose start tags of points (without a namespace prefix) exceed `MAX_POINTS`.

    A count of the bytes ``<tag`` (C speed, a fraction of a second for the
    200 MB limit) instead of a parse that would stop at the limit only
    after reading 5 million points.  Prefixed tags (``<g:trkpt``) are not
    counted here; the streaming count of `_Points` still stops them.
    """
    if sum(data.count(b"<" + tag) for tag in tags) > MAX_POINTS:
        raise InputError(f"{path}: more than {MAX_POINTS:,} points, the limit of a course or ride file")


def _expat(data: bytes, path, what: str, start, end, text) -> None:
    """Parse `data` with expat, calling ``start(name, attributes)``, ``end(name)`` and ``text(chars)``.

    Names are ``uri}local`` (namespace processing, as ElementTree's
    ``{uri}local``).  No tree is built: the handlers keep what they need.
    An entity declaration (internal, external or unparsed) or a reference to
    an external entity stops the parse at once: it is never expanded or
    read.  These are the refusals defusedxml makes for expat.

    Raises
    ------
    InputError
        Not well-formed (a truncated file, say), an entity declaration or
        external reference (refused, never expanded), or an encoding that
        cannot be read; a handler's own `InputError` as it is.
    """
    import pyexpat

    def entity(name, *args):
        raise InputError(f"{path}: refused: {what} with an entity declaration ({name!r}, never expanded)")

    def external(context, base, sysid, pubid):
        raise InputError(f"{path}: refused: {what} with an external entity reference ({sysid!r}, never read)")

    parser = pyexpat.ParserCreate(None, "}")
    parser.buffer_text = True
    parser.StartElementHandler, parser.EndElementHandler, parser.CharacterDataHandler = start, end, text
    parser.EntityDeclHandler = parser.UnparsedEntityDeclHandler = entity
    parser.ExternalEntityRefHandler = external
    try:
        parser.Parse(data, True)
    except InputError:  # a handler's own (a refusal, a limit, a point that is not a position)
        raise
    except pyexpat.ExpatError as exc:
        raise InputError(f"{path}: malformed or truncated {what} ({_one_line(exc)})") from None
    except (ValueError, LookupError, UnicodeError, RecursionError) as exc:
        raise InputError(f"{path}: unreadable {what} ({_one_line(exc)})") from None


class _XmlStream:
    """Expat's callbacks (`_expat`) for a reader that keeps only what it reads, element by element.

    Per open element it keeps its local name, its text (the characters
    before its first child, as ElementTree's ``text``; only where `opened`
    asks for it) and its place in document order.  A subclass reads the
    elements in ``opened(tag, depth, attributes) -> keep the text?`` and
    ``closed(tag, depth, text, order)``; `root` is the root element's local
    name and `what` the format named in messages.
    """

    root = what = ""

    def __init__(self, path):
        self.path = path
        self.local: dict = {}  # expat's name -> local name
        self.stack, self.order, self.texts = [], [], []  # local names, document order and texts of the open elements
        self.text = None  # the open element's text, while no child has started
        self.count = 0

    def parse(self, data: bytes) -> None:
        _expat(data, self.path, self.what, self._start, self._end, self._chars)

    def _start(self, name, attributes):
        tag = self.local.get(name)
        if tag is None:
            tag = self.local[name] = name.rsplit("}", 1)[-1]
        if not self.stack and tag != self.root:
            raise InputError(f"{self.path}: XML root element is <{tag}>, not <{self.root}>")
        keep = self.opened(tag, len(self.stack), attributes)
        self.stack.append(tag)
        self.order.append(self.count)
        self.count += 1
        self.text = [] if keep else None
        self.texts.append(self.text)

    def _chars(self, data):
        if self.text is not None:
            self.text.append(data)

    def _end(self, name):
        tag, order, parts = self.stack.pop(), self.order.pop(), self.texts.pop()
        self.text = None  # what follows is the tail of this element, not its parent's text
        self.closed(tag, len(self.stack), (parts[0] if len(parts) == 1 else "".join(parts)) if parts else None,
                    order)

    def parent(self):
        """The local name of the open element (inside `opened`: the new element's parent)."""
        return self.stack[-1] if self.stack else None

    def opened(self, tag: str, depth: int, attributes: dict) -> bool:
        raise NotImplementedError

    def closed(self, tag: str, depth: int, text, order: int) -> None:
        raise NotImplementedError


class _Found:
    """Numbers looked for in subtrees: per column, the first element in document order, of a wanted local name
    (lower case), whose text is a finite number."""

    def __init__(self, wanted: dict):
        self.lookup: dict = {}  # lower-case local name -> the columns it fills
        for key, tags in wanted.items():
            for tag in tags:
                self.lookup.setdefault(tag, []).append(key)
        self.best: dict = {}

    def reset(self) -> None:
        """Forget what was found (a new point)."""
        self.best = {}

    def offer(self, tag: str, text, order: int, keys=None) -> None:
        """An element that ended: a candidate for its columns (of `keys` only, if given)."""
        for key in self.lookup.get(tag.lower(), ()):
            if keys is None or key in keys:
                x = _number(text)
                if math.isfinite(x) and order < self.best.get(key, (math.inf,))[0]:
                    self.best[key] = (order, x)

    def value(self, key) -> float:
        return self.best.get(key, (0, math.nan))[1]


# -- GPX ------------------------------------------------------------------------
class _GpxReader(_XmlStream):
    """`parse_gpx`'s reader: points, segment and route starts and names, as their elements end.

    A number in a point's ``<extensions>`` is the first element there, in
    document order, of a wanted local name whose text is a finite number.
    """

    root, what = "gpx", "GPX"

    def __init__(self, path, fields: dict | None):
        super().__init__(path)
        extra = tuple(fields or ())
        self.fields = extra
        self.track, self.route = _Points(path, extra), _Points(path, extra)
        self.starts = {"trkseg": [], "rte": []}
        self.names = {"trk": None, "rte": None, "gpx": None}
        self.wanted = {"power": _POWER_TAGS, "hr": _HR_TAGS, "cad": _CAD_TAGS, **(fields or {})}
        self.point, self.points, self.depth = None, None, -1  # the point being read, its columns, its depth
        self.found = _Found(self.wanted)
        self.extensions = -1  # depth of the point's <extensions> being read

    def opened(self, tag, depth, attributes):
        if self.point is not None:
            if tag == "extensions" and depth == self.depth + 1:
                self.extensions = depth
            return self.extensions >= 0 or depth == self.depth + 1  # its extensions' text, or ele and time
        parent = self.parent()
        if tag in self.starts and parent == ("trk" if tag == "trkseg" else "gpx"):
            self.starts[tag].append((self.track if tag == "trkseg" else self.route).n)
        if tag == "trkpt" and parent == "trkseg" or tag == "rtept" and parent == "rte":
            self.points = self.track if tag == "trkpt" else self.route
            self.point, self.depth = self._position(attributes), depth
            self.found.reset()
        return tag == "name"

    def _position(self, attributes) -> dict:
        values = {}
        for key in ("lat", "lon"):
            text = attributes.get(key)
            try:
                values[key] = float(text)
            except (TypeError, ValueError):
                raise InputError(f"{self.path}: malformed GPX (point {self.points.n + 1}: {key} {text!r} is not a "
                                 "number)") from None
        return values

    def closed(self, tag, depth, text, order):
        point = self.point
        if point is not None:
            if depth >= self.extensions >= 0:
                self.found.offer(tag, text, order)
                if depth == self.extensions:
                    self.extensions = -1
            elif depth == self.depth + 1:
                if tag == "ele":
                    point["ele"] = _number(text)
                elif tag == "time":
                    point["time"] = _posix(text)
            elif depth == self.depth:
                if self.found.best:
                    point.update({key: self.found.value(key) for key in self.wanted})
                self.points.add(point)
                self.point = None
            return
        if tag == "name" and text and text.strip():
            parent = self.parent()
            owner = "gpx" if parent == "metadata" else parent
            if owner in self.names and self.names[owner] is None:
                self.names[owner] = " ".join(text.split())


def parse_gpx(data: bytes, path="track.gpx", fields: dict | None = None) -> GpsTrack:
    """Read GPX bytes (see the module doc for what is read).

    Parameters
    ----------
    data : bytes
    path : str or Path
        Named in messages.
    fields : dict of str to set of str, optional
        Further recorded numbers to read, each under the local tag names
        (lower case) to look for in a point's ``<extensions>`` (a ride's
        ``speed``, say); they land in ``GpsTrack.extra``.
    """
    _refuse_many(data, path, (b"trkpt", b"rtept"))
    reader = _GpxReader(path, fields)
    reader.parse(data)
    kind, points, key = ("track", reader.track, "trkseg") if reader.track.n else ("route", reader.route, "rte")
    if not points.n:
        raise InputError(f"{path}: no track or route points in this GPX file")
    part_starts = tuple(sorted({s for s in reader.starts[key] if s < points.n}))
    names = reader.names
    return _finish(path, "gpx", points, reader.fields, name=names["trk"] or names["rte"] or names["gpx"], kind=kind,
                   parts=len(part_starts), part_starts=part_starts)


# -- TCX ------------------------------------------------------------------------
class _TcxReader(_XmlStream):
    """`parse_tcx`'s reader: every ``Trackpoint``, the tracks' starts and the first ``Id`` or ``Name``.

    Of a trackpoint's direct children the first of each name counts
    (``Position`` with its ``LatitudeDegrees`` and ``LongitudeDegrees``,
    ``AltitudeMeters``, ``Time``, ``Cadence``); power is looked for in its
    first ``Extensions``, heart rate as a ``Value`` in its first
    ``HeartRateBpm``, further fields anywhere under it.
    """

    root, what = "TrainingCenterDatabase", "TCX"
    CHILDREN = ("Position", "AltitudeMeters", "Time", "HeartRateBpm", "Cadence", "Extensions")

    def __init__(self, path, fields: dict | None):
        super().__init__(path)
        self.fields = tuple(fields or ())
        self.points = _Points(path, self.fields)
        self.skipped, self.name, self.starts = 0, None, []
        self.wanted = {"power": _POWER_TAGS, "hr": {"value"}, **(fields or {})}
        self.found = _Found(self.wanted)
        self.depth = -1  # the depth of the trackpoint being read (-1: none)
        self.seen: set = set()  # the names in `CHILDREN` of its direct children so far
        self.child_text: dict = {}  # the first AltitudeMeters, Time, Cadence: their text
        self.position: dict = {}  # the first Position's first LatitudeDegrees, LongitudeDegrees: their text
        self.branch = None  # the direct child being read, if it is the first of its name in `CHILDREN`

    def opened(self, tag, depth, attributes):
        if tag == "Track":
            self.starts.append(self.points.n)
        if self.depth < 0:
            if tag == "Trackpoint":
                self.depth = depth
                self.seen, self.child_text, self.position = set(), {}, {}
                self.found.reset()
            return tag in ("Id", "Name") and self.name is None
        if depth == self.depth + 1:
            self.branch = tag if tag in self.CHILDREN and tag not in self.seen else None
            self.seen.add(tag)
        return True

    def closed(self, tag, depth, text, order):
        if self.name is None and tag in ("Id", "Name") and text and text.strip():
            self.name = " ".join(text.split())
        if self.depth < 0:
            return
        rel = depth - self.depth
        if rel >= 1 and self.branch in ("Extensions", "HeartRateBpm"):
            self.found.offer(tag, text, order, ("power",) if self.branch == "Extensions" else ("hr",))
        if self.fields:
            self.found.offer(tag, text, order, self.fields)
        if rel == 2 and self.branch == "Position" and tag in ("LatitudeDegrees", "LongitudeDegrees"):
            self.position.setdefault(tag, text)
        elif rel == 1:
            if tag == self.branch and tag in ("AltitudeMeters", "Time", "Cadence"):
                self.child_text[tag] = text
            self.branch = None
        elif rel == 0:
            self._point()
            self.depth = -1

    def _point(self) -> None:
        if len(self.position) < 2:  # no Position, or one without a latitude or a longitude
            self.skipped += 1
            return
        lat_text, lon_text = self.position["LatitudeDegrees"], self.position["LongitudeDegrees"]
        values = {"lat": _number(lat_text), "lon": _number(lon_text)}
        if not (math.isfinite(values["lat"]) and math.isfinite(values["lon"])):
            raise InputError(f"{self.path}: trackpoint {self.points.n + self.skipped + 1}: latitude {lat_text!r}, "
                             f"longitude {lon_text!r} are not numbers")
        text = self.child_text.get
        values.update(ele=_number(text("AltitudeMeters")), time=_posix(text("Time")), cad=_number(text("Cadence")))
        values.update({key: self.found.value(key) for key in self.wanted})
        self.points.add(values)


def parse_tcx(data: bytes, path="track.tcx", fields: dict | None = None) -> GpsTrack:
    """Read TCX bytes (see the module doc for what is read).

    `fields` as in `parse_gpx`, looked for anywhere under a ``Trackpoint``
    (``DistanceMeters`` is a child, ``Speed`` sits in the ``TPX`` extension).
    """
    reader = _TcxReader(path, fields)
    reader.parse(data)
    points, skipped, starts = reader.points, reader.skipped, reader.starts
    if not points.n:
        what = f"{skipped} trackpoints, none with a position" if skipped else "no trackpoints"
        raise InputError(f"{path}: {what} in this TCX file")
    part_starts = tuple(sorted({s for s in starts if s < points.n})) or (0,)
    return _finish(path, "tcx", points, reader.fields, name=reader.name, kind="trackpoints",
                   parts=max(len(starts), 1), points_without_position=skipped, part_starts=part_starts)


# -- FIT ------------------------------------------------------------------------
_SEMICIRCLE_DEG = 180.0 / 2**31


def _fit_number(frame, *names) -> float:
    for name in names:
        value = frame.get_value(name, fallback=None)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            x = float(value)
            if math.isfinite(x):
                return x
    return math.nan


def parse_fit(data: bytes, path="track.fit") -> GpsTrack:
    """Read FIT bytes (see the module doc for what is read)."""
    import fitdecode

    points = _Points(path)
    skipped, files, starts = 0, 0, []
    try:
        with fitdecode.FitReader(_io.BytesIO(data), check_crc=fitdecode.CrcCheck.RAISE,
                                 error_handling=fitdecode.ErrorHandling.RAISE) as fit:
            for frame in fit:
                if isinstance(frame, fitdecode.FitHeader):
                    files += 1
                    starts.append(points.n)
                    continue
                if not isinstance(frame, fitdecode.FitDataMessage) or frame.name != "record":
                    continue
                lat = _fit_number(frame, "position_lat")
                lon = _fit_number(frame, "position_long")
                if not (math.isfinite(lat) and math.isfinite(lon)):
                    skipped += 1
                    continue
                points.add({
                    "lat": lat * _SEMICIRCLE_DEG, "lon": lon * _SEMICIRCLE_DEG,
                    "ele": _fit_number(frame, "enhanced_altitude", "altitude"),
                    "time": _posix(frame.get_value("timestamp", fallback=None)),
                    "power": _fit_number(frame, "power"), "hr": _fit_number(frame, "heart_rate"),
                    "cad": _fit_number(frame, "cadence"),
                })
    except InputError:  # our own limit (more than MAX_POINTS), already one line naming the file
        raise
    except fitdecode.FitEOFError as exc:
        raise InputError(f"{path}: truncated FIT file ({_one_line(exc)})") from None
    except fitdecode.FitCRCError as exc:
        raise InputError(f"{path}: corrupt FIT file, CRC mismatch ({_one_line(exc)})") from None
    except fitdecode.FitError as exc:
        raise InputError(f"{path}: malformed FIT file ({_one_line(exc)})") from None
    except (struct.error, ValueError, TypeError, LookupError, AttributeError, ArithmeticError, UnicodeError,
            NotImplementedError, AssertionError) as exc:
        # fitdecode checks some invariants of the stream with assert (found by tests/test_fuzz_readers.py)
        raise InputError(f"{path}: malformed FIT file ({_one_line(exc)})") from None
    if not points.n:
        what = f"{skipped} records, none with a position" if skipped else "no records"
        raise InputError(f"{path}: {what} in this FIT file")
    part_starts = tuple(sorted({s for s in starts if s < points.n})) or (0,)
    return _finish(path, "fit", points, name=None, kind="records", parts=max(files, 1),
                   points_without_position=skipped, part_starts=part_starts)
