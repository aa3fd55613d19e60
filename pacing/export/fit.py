"""FIT workout and course files of a plan, encoded with fit-tool.

Why fit-tool
------------
Two encoders on PyPI are kept up: Garmin's ``garmin-fit-sdk`` and the
community's ``fit-tool``.  Garmin's is licensed under the "FIT Protocol
License Agreement": a non-transferable, non-sublicensable licence "for
Licensee's internal business purposes" that forbids benchmarking, can be
ended by Garmin with 30 days' notice and treats the SDK as Garmin's
confidential information.  An MIT package that depended on it would pass
those terms to every user, so it is not used.  ``fit-tool`` is BSD-3-Clause,
pure Python without dependencies, checks every value against its base
type's range (and rounds when scaling), computes the header and file CRCs,
and has its own decoder, which the tests use beside ``fitdecode``.
(``docs/cli.md`` records the choice.)

Two traits of fit-tool this module guards against: its message classes
name some fields differently from the FIT profile (``workout_name`` for
``wkt_name``), and an assignment to a name a class does not have is
silently kept as a plain attribute, so `_set` refuses any name that is not
a field property; and a field whose meaning depends on another (the
``duration_value`` subfields) is resolved by the value already set, so the
type fields are set first.

The files follow the FIT SDK's file types: a 14-byte header with its CRC
and protocol version 2.0, messages with time stamps in time order.

References
----------
.. [1] Garmin, "FIT SDK: File Types, Workout and Course files", and
   "Encoding FIT Workout Files", "Encoding FIT Course Files" (cookbook),
   developer.garmin.com/fit.
.. [2] Garmin, FIT Profile (``Profile.xlsx``): ``workout_step``
   ``custom_target_value_low``: "0 - 1000 % FTP, > 1000 watts + 1000".
"""
from __future__ import annotations

from datetime import datetime

import numpy as np

from ..errors import InputError
from ..geodesy import east_north_to_lat_lon

#: Added to watts in a workout step's power target (values up to 1000 are percent of FTP).
FIT_WATTS_OFFSET = 1000
#: Course capabilities written: processed, valid, time, distance, position.
COURSE_CAPABILITIES = 0x01 | 0x02 | 0x04 | 0x08 | 0x10
#: Longest string (name) kept under one message definition [bytes]; longer ones get their own.
_STRING_SIZE = 32
_SERIAL_NUMBER = 1


def _set(message, **values) -> None:
    """Set fit-tool message fields by name, in the order given; refuse a name that is not a field."""
    cls = type(message)
    for name, value in values.items():
        if not isinstance(getattr(cls, name, None), property):
            raise AttributeError(f"{cls.__name__} has no field {name!r}")  # fit-tool would keep it silently
        setattr(message, name, value)


def _ms(t: datetime) -> int:
    """fit-tool's time stamps: milliseconds since 1970 (FIT stores whole seconds since 1989-12-31)."""
    return int(round(t.timestamp())) * 1000


def _file_id(file_type, created: datetime):
    from fit_tool.profile.messages.file_id_message import FileIdMessage
    from fit_tool.profile.profile_type import Manufacturer

    m = FileIdMessage()
    _set(m, type=file_type, manufacturer=Manufacturer.DEVELOPMENT.value, product=0, serial_number=_SERIAL_NUMBER,
         time_created=_ms(created))
    return m


def _encode(messages) -> bytes:
    """FIT bytes: a 14-byte header with CRC (protocol 2.0), the messages, the file CRC."""
    from fit_tool.exceptions import FitError
    from fit_tool.fit_file import FitFile
    from fit_tool.fit_file_builder import FitFileBuilder
    from fit_tool.fit_file_header import FitFileHeader, ProtocolVersion

    try:
        builder = FitFileBuilder(auto_define=True, min_string_size=_STRING_SIZE)
        builder.add_all(messages)
        header = FitFileHeader(records_size=0, protocol_version=ProtocolVersion(2, 0), gen_crc=True)
        return FitFile(header, builder.records).to_bytes()
    except FitError as exc:  # a value outside its FIT range that the checks before missed
        raise InputError(f"cannot encode the FIT file: {exc}") from None


def band_w(power_w: float, band_pct: float, band_min_w: float) -> tuple[int, int]:
    """The power target band [W, W] of a step: target -+ max(band_pct % of it, band_min_w), at least 1 W.

    Whole watts (FIT's unit).  The low edge is at least 1 W because 0 W plus
    the offset (1000) would read as 1000 % of FTP.
    """
    half = max(band_pct / 100.0 * power_w, band_min_w)
    low = max(1, int(round(power_w - half)))
    high = max(low, int(round(power_w + half)))
    return low, high


def workout_fit(sections, *, name: str, band_pct: float, band_min_w: float, created: datetime) -> bytes:
    """``workout.fit``: one distance step per section with a power band in watts.

    Parameters
    ----------
    sections : pacing.export.Sections
    name : str
        The workout's name on the device.
    band_pct, band_min_w : float
        The band's half width [%] of the target and its least value [W] (`band_w`).
    created : datetime
        ``file_id.time_created``.
    """
    from fit_tool.profile.messages.workout_message import WorkoutMessage
    from fit_tool.profile.messages.workout_step_message import WorkoutStepMessage
    from fit_tool.profile.profile_type import FileType, Intensity, Sport, WorkoutStepDuration, WorkoutStepTarget

    if len(sections) > 0xFFFE:
        raise InputError(f"a FIT workout holds at most {0xFFFE} steps; the plan has {len(sections)}")
    workout = WorkoutMessage()
    _set(workout, workout_name=name, sport=Sport.CYCLING, num_valid_steps=len(sections))
    messages = [_file_id(FileType.WORKOUT, created), workout]
    for i in range(len(sections)):
        low, high = band_w(float(sections.power_w[i]), band_pct, band_min_w)
        step = WorkoutStepMessage()
        # the type fields first: they select the meaning (subfield) of the values after them
        _set(step, message_index=i, workout_step_name=sections.name(i),
             duration_type=WorkoutStepDuration.DISTANCE, target_type=WorkoutStepTarget.POWER,
             duration_distance=float(sections.distance_m[i]),
             target_value=0,  # 0: a custom band, not a power zone
             custom_target_power_low=low + FIT_WATTS_OFFSET, custom_target_power_high=high + FIT_WATTS_OFFSET,
             intensity=Intensity.ACTIVE, notes=_step_notes(sections, i))
        messages.append(step)
    return _encode(messages)


def _step_notes(sections, i: int) -> str:
    from ..result import hms

    grade = sections.grade_pct[i]
    grade_text = f", {grade:+.1f} %" if np.isfinite(grade) else ""
    return (f"km {sections.start_m[i] / 1000:.2f}-{sections.end_m[i] / 1000:.2f}{grade_text}, "
            f"{sections.power_w[i]:.0f} W for {hms(sections.split_s[i])}")


def course_fit(sections, course, origin, *, name: str, start_time: datetime) -> bytes:
    """``course.fit``: the course's points as records and a course point at each section start.

    Records carry position, altitude, distance along the course (3-D, as in
    ``plan.csv``) and the time at which the plan passes them: the section's
    planned time, spread over the section in proportion to distance (its
    mean speed), so that each section start is passed at the plan's elapsed
    time.

    Parameters
    ----------
    sections : pacing.export.Sections
    course : Course
    origin : tuple of float
        Latitude and longitude of the course's x = y = 0 [degrees].
    name : str
        The course's name on the device.
    start_time : datetime
        The time stamp of the start.
    """
    from fit_tool.profile.messages.course_message import CourseMessage
    from fit_tool.profile.messages.course_point_message import CoursePointMessage
    from fit_tool.profile.messages.event_message import EventMessage
    from fit_tool.profile.messages.lap_message import LapMessage
    from fit_tool.profile.messages.record_message import RecordMessage
    from fit_tool.profile.profile_type import CoursePoint, Event, EventType, FileType, Sport

    from . import FIT_ALTITUDE_RANGE_M

    lo, hi = FIT_ALTITUDE_RANGE_M
    z = course.z_m
    if z.min() < lo or z.max() > hi:
        i = int(np.argmin(z) if z.min() < lo else np.argmax(z))
        raise InputError(f"{course.name}: point {i + 1} is at {z[i]:g} m; a FIT course holds elevations in "
                         f"{lo:g}..{hi:g} m")
    s = course.cumulative_m
    lat, lon = east_north_to_lat_lon(course.x_m, course.y_m, *origin)
    t = np.interp(s, sections.edges_m, sections.edge_time_s)  # planned time at every point [s]
    edge_x, edge_y = (np.interp(sections.start_m, s, v) for v in (course.x_m, course.y_m))
    edge_lat, edge_lon = east_north_to_lat_lon(edge_x, edge_y, *origin)
    t0 = _ms(start_time)
    total_s = float(sections.elapsed_s[-1])

    head = CourseMessage()
    _set(head, course_name=name, sport=Sport.CYCLING, capabilities=COURSE_CAPABILITIES)
    start = EventMessage()
    _set(start, timestamp=t0, event=Event.TIMER, event_type=EventType.START, event_group=0)
    timed = []  # (time [ms], order, message): records and course points in time order
    for i in range(len(s)):
        r = RecordMessage()
        _set(r, timestamp=t0 + int(round(1000 * t[i])), position_lat=float(lat[i]), position_long=float(lon[i]),
             altitude=float(z[i]), distance=float(s[i]))
        timed.append((r.timestamp, 0, i, r))
    for i in range(len(sections)):
        p = CoursePointMessage()
        ts = t0 + int(round(1000 * sections.edge_time_s[i]))
        _set(p, message_index=i, timestamp=ts, position_lat=float(edge_lat[i]),
             position_long=float(edge_lon[i]), distance=float(sections.start_m[i]), type=CoursePoint.GENERIC,
             course_point_name=sections.name(i))
        timed.append((p.timestamp, 1, i, p))
    timed.sort(key=lambda item: item[:3])
    end_ms = t0 + int(round(1000 * total_s))
    stop = EventMessage()
    _set(stop, timestamp=end_ms, event=Event.TIMER, event_type=EventType.STOP_DISABLE_ALL, event_group=0)
    lap = LapMessage()
    _set(lap, timestamp=end_ms, start_time=t0, start_position_lat=float(lat[0]), start_position_long=float(lon[0]),
         end_position_lat=float(lat[-1]), end_position_long=float(lon[-1]), total_elapsed_time=total_s,
         total_timer_time=total_s, total_distance=float(s[-1]),
         total_ascent=int(round(float(np.clip(np.diff(z), 0, None).sum()))),
         total_descent=int(round(float(np.clip(-np.diff(z), 0, None).sum()))))
    messages = [_file_id(FileType.COURSE, start_time), head, start, *(m for *_, m in timed), stop, lap]
    return _encode(messages)
