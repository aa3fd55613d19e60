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

Memory: XML is parsed as a stream: GPX by expat's callbacks, which build
no tree at all (and take a third less time than ElementTree's events on a
12,000-point ride), TCX by ``iterparse``, each point read when its element
ends and then dropped.  The numbers go into typed arrays of 8 bytes each,
so a file takes about the memory of its points, whatever its size
(``docs/benchmarks.md``, "Memory").  At most `pacing.limits.MAX_POINTS`
points are read.

Safety: entity declarations and external references are refused (no
"billion laughs", no reading of local files): by defusedxml for TCX, and
by the same rules and exceptions of defusedxml's on GPX's expat parser.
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


def _search(elements, names: set) -> float:
    """The first number under `elements` whose local tag name is in `names`."""
    for root in elements:
        for el in root.iter():
            if _local(el.tag).lower() in names:
                x = _number(el.text)
                if math.isfinite(x):
                    return x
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
def _iterparse(data: bytes, path, what: str):
    """``(event, element)`` of a streaming parse without entities or external references.

    Raises
    ------
    InputError
        Not well-formed (a truncated file, say), or an entity declaration or
        external reference (refused, never expanded).
    """
    import defusedxml
    import defusedxml.ElementTree as DET

    try:
        yield from DET.iterparse(_io.BytesIO(data), events=("start", "end"), forbid_dtd=False,
                                 forbid_entities=True, forbid_external=True)
    except defusedxml.DefusedXmlException as exc:
        raise InputError(f"{path}: refused: {what} with an entity declaration or external reference "
                         f"({type(exc).__name__})") from None
    except DET.ParseError as exc:
        raise InputError(f"{path}: malformed or truncated {what} ({_one_line(exc)})") from None
    except (ValueError, LookupError, UnicodeError, RecursionError) as exc:
        raise InputError(f"{path}: unreadable {what} ({_one_line(exc)})") from None


def _refuse_many(data: bytes, path, tags: tuple) -> None:
    """Refuse at once a file whose start tags of points (without a namespace prefix) exceed `MAX_POINTS`.

    A count of the bytes ``<tag`` (C speed, a fraction of a second for the
    200 MB limit) instead of a parse that would stop at the limit only
    after building 5 million elements.  Prefixed tags (``<g:trkpt``) are
    not counted here; the streaming count of `_Points` still stops them.
    """
    if sum(data.count(b"<" + tag) for tag in tags) > MAX_POINTS:
        raise InputError(f"{path}: more than {MAX_POINTS:,} points, the limit of a course or ride file")


def _fields(el, fields: dict | None) -> dict:
    return {key: _search([el], names) for key, names in (fields or {}).items()}


# -- GPX ------------------------------------------------------------------------
def _expat(data: bytes, path, what: str, start, end, text) -> None:
    """Parse `data` with expat, calling ``start(name, attributes)``, ``end(name)`` and ``text(chars)``.

    Names are ``uri}local`` (namespace processing, as ElementTree's
    ``{uri}local``).  Entity declarations and external references are
    refused before they are expanded, by defusedxml's rules (its exception
    classes).  No tree is built: the handlers keep what they need.

    Raises
    ------
    InputError
        As `_iterparse`.
    """
    import pyexpat

    from defusedxml import DefusedXmlException, EntitiesForbidden, ExternalReferenceForbidden

    def entity(name, *args):
        raise EntitiesForbidden(name, None, None, None, None, None)

    def external(context, base, sysid, pubid):
        raise ExternalReferenceForbidden(context, base, sysid, pubid)

    parser = pyexpat.ParserCreate(None, "}")
    parser.buffer_text = True
    parser.StartElementHandler, parser.EndElementHandler, parser.CharacterDataHandler = start, end, text
    parser.EntityDeclHandler = parser.UnparsedEntityDeclHandler = entity
    parser.ExternalEntityRefHandler = external
    try:
        parser.Parse(data, True)
    except InputError:  # a handler's own (a limit, a point that is not a position)
        raise
    except DefusedXmlException as exc:
        raise InputError(f"{path}: refused: {what} with an entity declaration or external reference "
                         f"({type(exc).__name__})") from None
    except pyexpat.ExpatError as exc:
        raise InputError(f"{path}: malformed or truncated {what} ({_one_line(exc)})") from None
    except (ValueError, LookupError, UnicodeError, RecursionError) as exc:
        raise InputError(f"{path}: unreadable {what} ({_one_line(exc)})") from None


class _GpxReader:
    """The expat handlers of `parse_gpx`: points, segment and route starts and names, as the elements end.

    Per open element it keeps its local name, its text (the characters
    before its first child, as ElementTree's ``text``) and its place in
    document order; per point, its values.  A number in the point's
    ``<extensions>`` is the first element in document order, of a wanted
    local name, whose text is a finite number (`_search`'s rule).
    """

    def __init__(self, path, fields: dict | None):
        self.path = path
        extra = tuple(fields or ())
        self.track, self.route = _Points(path, extra), _Points(path, extra)
        self.starts = {"trkseg": [], "rte": []}
        self.names = {"trk": None, "rte": None, "gpx": None}
        self.wanted: dict = {}  # lower-case local name -> the columns it fills
        for key, tags in (("power", _POWER_TAGS), ("hr", _HR_TAGS), ("cad", _CAD_TAGS), *(fields or {}).items()):
            for tag in tags:
                self.wanted.setdefault(tag, []).append(key)
        self.local: dict = {}  # expat's name -> local name
        self.stack, self.order = [], []  # local names and document order of the open elements
        self.text = None  # the open element's text, while no child has started
        self.texts = []
        self.count = 0
        self.point, self.points, self.depth = None, None, -1  # the point being read, its columns, its depth
        self.found: dict = {}  # column -> (document order, value) of the point's extensions
        self.extensions = -1  # depth of the point's <extensions> being read

    def start(self, name, attributes):
        tag = self.local.get(name)
        if tag is None:
            tag = self.local[name] = name.rsplit("}", 1)[-1]
        stack = self.stack
        depth = len(stack)
        parent = stack[-1] if depth else None
        if self.point is not None:
            if tag == "extensions" and depth == self.depth + 1:
                self.extensions = depth
            keep = self.extensions >= 0 or depth == self.depth + 1  # its extensions' text, or ele and time
        else:
            if parent is None and tag != "gpx":
                raise InputError(f"{self.path}: XML root element is <{tag}>, not <gpx>")
            if tag in self.starts and parent == ("trk" if tag == "trkseg" else "gpx"):
                self.starts[tag].append((self.track if tag == "trkseg" else self.route).n)
            if tag == "trkpt" and parent == "trkseg" or tag == "rtept" and parent == "rte":
                self.points = self.track if tag == "trkpt" else self.route
                self.point, self.depth, self.found = self._position(attributes), depth, {}
            keep = tag == "name"
        stack.append(tag)
        self.order.append(self.count)
        self.count += 1
        self.text = [] if keep else None
        self.texts.append(self.text)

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

    def chars(self, data):
        if self.text is not None:
            self.text.append(data)

    def end(self, name):
        tag, order = self.stack.pop(), self.order.pop()
        parts = self.texts.pop()
        self.text = None  # what follows is the tail of this element, not its parent's text
        text = (parts[0] if len(parts) == 1 else "".join(parts)) if parts else None
        depth = len(self.stack)
        point = self.point
        if point is not None:
            if depth >= self.extensions >= 0:
                for key in self.wanted.get(tag.lower(), ()):
                    x = _number(text)
                    if math.isfinite(x) and order < self.found.get(key, (math.inf,))[0]:
                        self.found[key] = (order, x)
                if depth == self.extensions:
                    self.extensions = -1
                    for key in ("power", "hr", "cad"):  # an <extensions> read: its columns, found or not
                        self.found.setdefault(key, (math.inf, math.nan))
            elif depth == self.depth + 1:
                if tag == "ele":
                    point["ele"] = _number(text)
                elif tag == "time":
                    point["time"] = _posix(text)
            elif depth == self.depth:
                if self.found:
                    point.update({key: value for key, (_, value) in self.found.items()})
                self.points.add(point)
                self.point = None
            return
        if tag == "name" and text and text.strip():
            parent = self.stack[-1] if self.stack else None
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
    extra = tuple(fields or ())
    _refuse_many(data, path, (b"trkpt", b"rtept"))
    reader = _GpxReader(path, fields)
    _expat(data, path, "GPX", reader.start, reader.end, reader.chars)
    track, route = reader.track, reader.route
    kind, points, key = ("track", track, "trkseg") if track.n else ("route", route, "rte")
    if not points.n:
        raise InputError(f"{path}: no track or route points in this GPX file")
    part_starts = tuple(sorted({s for s in reader.starts[key] if s < points.n}))
    names = reader.names
    name = names["trk"] or names["rte"] or names["gpx"]
    return _finish(path, "gpx", points, extra, name=name, kind=kind, parts=len(part_starts),
                   part_starts=part_starts)


# -- TCX ------------------------------------------------------------------------
def _child(el, name):
    for c in el:
        if _local(c.tag) == name:
            return c
    return None


def parse_tcx(data: bytes, path="track.tcx", fields: dict | None = None) -> GpsTrack:
    """Read TCX bytes (see the module doc for what is read).

    `fields` as in `parse_gpx`, looked for anywhere under a ``Trackpoint``
    (``DistanceMeters`` is a child, ``Speed`` sits in the ``TPX`` extension).
    """
    extra = tuple(fields or ())
    points = _Points(path, extra)
    skipped, name, starts = 0, None, []
    stack, elements = [], []
    for event, el in _iterparse(data, path, "TCX"):
        if event == "start":
            tag = _local(el.tag)
            if not stack and tag != "TrainingCenterDatabase":
                raise InputError(f"{path}: XML root element is <{tag}>, not <TrainingCenterDatabase>")
            if tag == "Track":
                starts.append(points.n)
            stack.append(tag)
            elements.append(el)
            continue
        tag = stack.pop()
        elements.pop()
        if name is None and tag in ("Id", "Name") and el.text and el.text.strip():
            name = " ".join(el.text.split())
        if tag != "Trackpoint":
            if tag in ("Track", "Lap", "Activity", "Course") and elements:
                elements[-1].remove(el)
            continue
        pos = _child(el, "Position")
        lat_el = _child(pos, "LatitudeDegrees") if pos is not None else None
        lon_el = _child(pos, "LongitudeDegrees") if pos is not None else None
        if lat_el is None or lon_el is None:
            skipped += 1
        else:
            lat, lon = _number(lat_el.text), _number(lon_el.text)
            if not (math.isfinite(lat) and math.isfinite(lon)):
                raise InputError(f"{path}: trackpoint {points.n + skipped + 1}: latitude {lat_el.text!r}, "
                                 f"longitude {lon_el.text!r} are not numbers")
            alt, t, hr, cad, ext = (_child(el, k) for k in ("AltitudeMeters", "Time", "HeartRateBpm", "Cadence",
                                                             "Extensions"))
            values = {
                "lat": lat, "lon": lon,
                "ele": _number(alt.text) if alt is not None else math.nan,
                "time": _posix(t.text) if t is not None else math.nan,
                "power": _search([ext], _POWER_TAGS) if ext is not None else math.nan,
                "hr": _search([hr], {"value"}) if hr is not None else math.nan,
                "cad": _number(cad.text) if cad is not None else math.nan,
            }
            values.update(_fields(el, fields))
            points.add(values)
        if elements:
            elements[-1].remove(el)
    if not points.n:
        what = f"{skipped} trackpoints, none with a position" if skipped else "no trackpoints"
        raise InputError(f"{path}: {what} in this TCX file")
    part_starts = tuple(sorted({s for s in starts if s < points.n})) or (0,)
    return _finish(path, "tcx", points, extra, name=name, kind="trackpoints", parts=max(len(starts), 1),
                   points_without_position=skipped, part_starts=part_starts)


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
