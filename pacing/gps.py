"""Readers of GPS files: GPX, TCX and FIT bytes to a `GpsTrack`.

A `GpsTrack` holds the points as the device or the route planner wrote
them, in file order: latitude, longitude, elevation (NaN where missing) and
the recorded side data (time, power, heart rate, cadence; NaN where
missing).  Turning a track into a `Course` (duplicates, missing
elevations, geodesy, resampling, smoothing) is `pacing.cleaning`'s job.

* GPX: gpxpy.  All tracks and all their segments in order; a file without
  track points is read as its routes.  Power, heart rate and cadence come
  from the point's ``<extensions>``, matched on the local tag name
  (``PowerInWatts``, ``power``, ``Watts``; ``hr``; ``cad``), whatever the
  namespace or the wrapper element.
* TCX: the standard library's ElementTree through defusedxml.  Every
  ``Trackpoint`` of every activity, lap, track or course, in order;
  trackpoints without a ``Position`` (pauses, indoor) are skipped and
  counted.
* FIT: fitdecode, with CRC checks.  Every ``record`` message; positions are
  semicircles, altitude ``enhanced_altitude`` or ``altitude``.

Safety: XML is parsed by defusedxml, which refuses entity declarations and
external references (no "billion laughs", no reading of local files); a
GPX file goes to gpxpy only after that parse succeeded.  Every failure is an
`InputError` with one line naming the file.
"""
from __future__ import annotations

import io as _io
import math
import re
import struct
from dataclasses import dataclass
from datetime import datetime, timezone

import numpy as np

from .errors import InputError

#: Elevations outside this range [m] are errors, not terrain.
ELEVATION_RANGE_M = (-1000.0, 9000.0)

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


def _finish(path, fmt: str, rows: list, **kwargs) -> GpsTrack:
    """Validate the rows ``(lat, lon, ele, time, power, hr, cad)`` and build the track."""
    if not rows:
        raise InputError(f"{path}: no points with a position in this {fmt.upper()} file")
    a = np.array(rows, dtype=float).reshape(len(rows), 7)
    lat, lon, ele = a[:, 0], a[:, 1], a[:, 2]
    bad = ~(np.isfinite(lat) & np.isfinite(lon) & (np.abs(lat) <= 90) & (np.abs(lon) <= 180))
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"{path}: point {i + 1}: latitude {lat[i]:g}, longitude {lon[i]:g} is not a position on earth")
    lo, hi = ELEVATION_RANGE_M
    bad = np.isfinite(ele) & ((ele < lo) | (ele > hi))
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"{path}: point {i + 1}: elevation {ele[i]:g} m is outside {lo:g}..{hi:g} m")
    cols = [np.ascontiguousarray(a[:, k]) for k in range(7)]
    for c in cols:
        c.setflags(write=False)
    return GpsTrack(*cols, format=fmt, **kwargs)


# -- XML ------------------------------------------------------------------------
_ENCODING = re.compile(rb"""^\s*<\?xml[^>]*?encoding\s*=\s*["']([A-Za-z0-9._-]+)["']""")


def parse_xml(data: bytes, path, what: str = "XML"):
    """The root element of `data`, parsed without entities or external references.

    Raises
    ------
    InputError
        Not well-formed (a truncated file, say), or an entity declaration or
        external reference (refused, never expanded).
    """
    import defusedxml
    import defusedxml.ElementTree as DET

    try:
        return DET.fromstring(data, forbid_dtd=False, forbid_entities=True, forbid_external=True)
    except defusedxml.DefusedXmlException as exc:
        raise InputError(f"{path}: refused: {what} with an entity declaration or external reference "
                         f"({type(exc).__name__})") from None
    except DET.ParseError as exc:
        raise InputError(f"{path}: malformed or truncated {what} ({_one_line(exc)})") from None
    except (ValueError, LookupError, UnicodeError, RecursionError) as exc:
        raise InputError(f"{path}: unreadable {what} ({_one_line(exc)})") from None


def _xml_text(data: bytes, path) -> str:
    """`data` decoded by its XML declaration's encoding (default UTF-8)."""
    m = _ENCODING.match(data[:1024])
    encoding = m.group(1).decode("ascii") if m else "utf-8"
    if encoding.lower().replace("_", "-") in ("utf-8", "utf8"):
        encoding = "utf-8-sig"
    try:
        return data.decode(encoding)
    except LookupError:
        raise InputError(f"{path}: unknown XML encoding {encoding!r}") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not valid {encoding} text (byte {exc.start})") from None
    except (UnicodeError, ValueError, TypeError) as exc:  # odd codecs (idna, ...) fail in their own ways
        raise InputError(f"{path}: not valid {encoding} text ({_one_line(exc)})") from None


# -- GPX ------------------------------------------------------------------------
def parse_gpx(data: bytes, path="track.gpx") -> GpsTrack:
    """Read GPX bytes (see the module doc for what is read)."""
    import gpxpy
    import gpxpy.gpx

    root = parse_xml(data, path, "GPX")  # safety gate: gpxpy only sees XML that passed defusedxml
    if _local(root.tag) != "gpx":
        raise InputError(f"{path}: XML root element is <{_local(root.tag)}>, not <gpx>")
    text = _xml_text(data, path)
    try:
        gpx = gpxpy.parse(text)
    except gpxpy.gpx.GPXException as exc:
        raise InputError(f"{path}: malformed GPX ({_one_line(exc)})") from None
    except (ValueError, TypeError, AttributeError, IndexError, KeyError, OverflowError, RecursionError) as exc:
        raise InputError(f"{path}: malformed GPX ({_one_line(exc)})") from None

    pieces = [seg.points for trk in gpx.tracks for seg in trk.segments if seg.points]
    kind = "track"
    if not pieces:
        pieces = [rte.points for rte in gpx.routes if rte.points]
        kind = "route"
    if not pieces:
        raise InputError(f"{path}: no track or route points in this GPX file")
    rows = []
    for points in pieces:
        for p in points:
            ext = getattr(p, "extensions", None) or []
            rows.append((
                _number(p.latitude), _number(p.longitude), _number(p.elevation), _posix(p.time),
                _search(ext, _POWER_TAGS), _search(ext, _HR_TAGS), _search(ext, _CAD_TAGS),
            ))
    name = None
    for candidate in [t.name for t in gpx.tracks] + [r.name for r in gpx.routes] + [gpx.name]:
        if candidate and candidate.strip():
            name = " ".join(candidate.split())
            break
    return _finish(path, "gpx", rows, name=name, kind=kind, parts=len(pieces))


# -- TCX ------------------------------------------------------------------------
def _child(el, name):
    for c in el:
        if _local(c.tag) == name:
            return c
    return None


def parse_tcx(data: bytes, path="track.tcx") -> GpsTrack:
    """Read TCX bytes (see the module doc for what is read)."""
    root = parse_xml(data, path, "TCX")
    if _local(root.tag) != "TrainingCenterDatabase":
        raise InputError(f"{path}: XML root element is <{_local(root.tag)}>, not <TrainingCenterDatabase>")
    rows, skipped, tracks, name = [], 0, 0, None
    for el in root.iter():
        tag = _local(el.tag)
        if tag == "Track":
            tracks += 1
        elif name is None and tag in ("Id", "Name") and el.text and el.text.strip():
            name = " ".join(el.text.split())
        elif tag == "Trackpoint":
            pos = _child(el, "Position")
            if pos is None:
                skipped += 1
                continue
            lat_el, lon_el = _child(pos, "LatitudeDegrees"), _child(pos, "LongitudeDegrees")
            if lat_el is None or lon_el is None:
                skipped += 1
                continue
            alt, t, hr, cad, ext = (_child(el, k) for k in ("AltitudeMeters", "Time", "HeartRateBpm", "Cadence",
                                                             "Extensions"))
            lat, lon = _number(lat_el.text), _number(lon_el.text)
            if not (math.isfinite(lat) and math.isfinite(lon)):
                raise InputError(f"{path}: trackpoint {len(rows) + skipped + 1}: latitude {lat_el.text!r}, "
                                 f"longitude {lon_el.text!r} are not numbers")
            rows.append((
                lat, lon,
                _number(alt.text) if alt is not None else math.nan,
                _posix(t.text) if t is not None else math.nan,
                _search([ext], _POWER_TAGS) if ext is not None else math.nan,
                _search([hr], {"value"}) if hr is not None else math.nan,
                _number(cad.text) if cad is not None else math.nan,
            ))
    if not rows:
        what = f"{skipped} trackpoints, none with a position" if skipped else "no trackpoints"
        raise InputError(f"{path}: {what} in this TCX file")
    return _finish(path, "tcx", rows, name=name, kind="trackpoints", parts=max(tracks, 1),
                   points_without_position=skipped)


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

    rows, skipped, files = [], 0, 0
    try:
        with fitdecode.FitReader(_io.BytesIO(data), check_crc=fitdecode.CrcCheck.RAISE,
                                 error_handling=fitdecode.ErrorHandling.RAISE) as fit:
            for frame in fit:
                if isinstance(frame, fitdecode.FitHeader):
                    files += 1
                    continue
                if not isinstance(frame, fitdecode.FitDataMessage) or frame.name != "record":
                    continue
                lat = _fit_number(frame, "position_lat")
                lon = _fit_number(frame, "position_long")
                if not (math.isfinite(lat) and math.isfinite(lon)):
                    skipped += 1
                    continue
                rows.append((
                    lat * _SEMICIRCLE_DEG, lon * _SEMICIRCLE_DEG,
                    _fit_number(frame, "enhanced_altitude", "altitude"),
                    _posix(frame.get_value("timestamp", fallback=None)),
                    _fit_number(frame, "power"), _fit_number(frame, "heart_rate"), _fit_number(frame, "cadence"),
                ))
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
    if not rows:
        what = f"{skipped} records, none with a position" if skipped else "no records"
        raise InputError(f"{path}: {what} in this FIT file")
    return _finish(path, "fit", rows, name=None, kind="records", parts=max(files, 1),
                   points_without_position=skipped)


# -- more side data (ride files) -------------------------------------------------
def point_fields(data: bytes, path, fmt: str, fields: dict) -> dict:
    """Further recorded numbers of the points `parse_gpx` / `parse_tcx` keep, in their order.

    Used by `pacing.ride.read_ride` for the device's distance and speed,
    which a `GpsTrack` does not hold.

    Parameters
    ----------
    data : bytes
        The bytes given to `parse_gpx` or `parse_tcx` (call that first: it
        is the safety gate and the validation).
    path : str or Path
        For messages.
    fmt : str
        ``"gpx"`` or ``"tcx"``.
    fields : dict of str to set of str
        For each output name, the local tag names (lower case) to look for:
        under a GPX point's ``<extensions>``; anywhere under a TCX
        ``Trackpoint`` (``DistanceMeters`` is a child, ``Speed`` sits in the
        ``TPX`` extension).

    Returns
    -------
    dict of str to numpy.ndarray
        One array per field, one value per point of the track; NaN where absent.
    """
    if fmt == "gpx":
        import gpxpy

        parse_xml(data, path, "GPX")  # the defusedxml gate, here too: never feed gpxpy unchecked bytes
        gpx = gpxpy.parse(_xml_text(data, path))
        pieces = [seg.points for trk in gpx.tracks for seg in trk.segments if seg.points]
        if not pieces:
            pieces = [rte.points for rte in gpx.routes if rte.points]
        points = [getattr(p, "extensions", None) or [] for piece in pieces for p in piece]
    elif fmt == "tcx":
        points = []
        for el in parse_xml(data, path, "TCX").iter():
            if _local(el.tag) == "Trackpoint":
                pos = _child(el, "Position")
                if pos is not None and _child(pos, "LatitudeDegrees") is not None \
                        and _child(pos, "LongitudeDegrees") is not None:
                    points.append([el])
    else:
        raise InputError(f"{path}: no point fields for format {fmt!r}; expected 'gpx' or 'tcx'")
    return {key: np.array([_search(p, names) for p in points], dtype=float) for key, names in fields.items()}
