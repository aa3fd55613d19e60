"""The plan on the bike: FIT workout and course files, and indoor trainer files.

A plan table (`pacing.plan.power_plan`, or any table with its columns) is
what a rider can hold: one target power per section.  `export_plan` turns it
into the files head units and trainer apps read:

``workout.fit``
    A FIT workout (file type 5): one **distance** step per section, with a
    power target band in **watts** and the step name ``"<section> <kind>
    <target>W"``.  Outdoors the step ends when the rider has covered the
    section's distance, whatever the speed, so the targets stay on the
    terrain they were made for.
``course.fit``
    A FIT course (file type 6): one record per course point with position,
    altitude and distance, time-stamped with the plan's own elapsed time (a
    Garmin's Virtual Partner then rides the plan), and a course point at
    each section start named ``"<section> <kind> <target>W"``.
``workout.zwo``, ``workout.erg``, ``workout.mrc``
    For indoor rehearsal on a smart trainer: **time** steps of each
    section's planned split.  ZWO (Zwift) and MRC give power as a fraction
    and a percentage of FTP, ERG in watts.

The FIT files are encoded by ``fit-tool`` (BSD-3-Clause; `pacing.export.fit`
says why it and not Garmin's own SDK).  Every file is built in memory;
`write_exports` writes them atomically (`pacing.output`).

What a FIT reader takes for a power target
------------------------------------------
A workout step's ``custom_target_value_low``/``_high`` hold **either** a
percentage of FTP (0-1000) **or** watts plus 1000 (above 1000): 250 W is
written 1250; a plain 250 would ask for 250 % of FTP.  So 0 W cannot be
written as watts (1000 reads as 1000 %): the lowest band edge written is
1 W (1001).

FTP
---
The percentages of ZWO and MRC (and the FTP line of an ERG file) refer to
`ExportOptions.ftp_w`, by default the rider's critical power: both name the
power a rider can sustain for a long time, and the watts of the plan are
then reproduced exactly by a trainer app that is set to the same FTP.  A
rider whose app uses another FTP gives it (``--ftp``), so that the trainer
asks for the plan's watts.

Where the course is on the map
------------------------------
A course read from a GPX, TCX or FIT file keeps its origin (the first
point, ``course.meta["origin"]``) and its points go back to their latitude
and longitude exactly (`pacing.geodesy.east_north_to_lat_lon`).  A CSV
course has no geodetic origin: it is placed with its point x = y = 0 at
`ExportOptions.origin_lat_deg` / ``origin_lon_deg`` when given, else at
`NOMINAL_ORIGIN`, 0 N 0 E, on the equator in the Gulf of Guinea, where no
road is, so that the file cannot be mistaken for a real road; the export
then says so in its `Exported.notes`.  Its distances, elevations, course
points and Virtual Partner are right wherever it is placed; navigation is
not.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

import numpy as np

from ..errors import InputError
from ..options import Options, option

#: Each --export format and the files it makes.
FORMATS: Mapping[str, tuple[str, ...]] = MappingProxyType({
    "fit": ("workout.fit", "course.fit"),
    "zwo": ("workout.zwo",),
    "erg": ("workout.erg",),
    "mrc": ("workout.mrc",),
})
#: Every file an export can make, in the order they are written.
FILES = tuple(name for names in FORMATS.values() for name in names)
#: Where a course without geodetic origin is placed (latitude, longitude) [degrees]: 0 N 0 E, at sea.
NOMINAL_ORIGIN = (0.0, 0.0)
#: The columns of a plan table every export reads (`pacing.plan.COLUMNS` has them all).
PLAN_COLUMNS = ("section", "kind", "start_km", "end_km", "distance_m", "target_power_w", "split_time_s",
                "elapsed_s")
#: Course elevations a FIT record can hold [m] (altitude: uint16, scale 5, offset 500).
FIT_ALTITUDE_RANGE_M = (-500.0, 12_000.0)


@dataclass(frozen=True)
class ExportOptions(Options):
    """How the plan is written for head units and trainers (`export_plan`)."""

    label = "export option"

    ftp_w: float | None = option(None, "FTP that ZWO and MRC percentages refer to (default: the rider's critical "
                                 "power)", kind="float", unit="W", low=10, high=3000, flag="--ftp", label="FTP")
    band_pct: float = option(5.0, "half width of workout.fit's power target band, in percent of the target",
                             unit="%", low=0, high=50, flag="--power-band", cli_unit="percent",
                             label="Power band ±")
    band_min_w: float = option(5.0, "least half width of workout.fit's power target band", unit="W", low=0,
                               high=200, flag="--power-band-min", label="Least power band ±")
    origin_lat_deg: float | None = option(None, "latitude of the course's point x = y = 0 in course.fit, for a "
                                          "course without one (CSV)", kind="float", unit="deg", low=-90, high=90,
                                          flag="--origin-lat", label="Origin latitude")
    origin_lon_deg: float | None = option(None, "longitude of that point", kind="float", unit="deg", low=-180,
                                          high=180, flag="--origin-lon", label="Origin longitude")

    def _check(self):
        if (self.origin_lat_deg is None) != (self.origin_lon_deg is None):
            raise InputError("export options origin_lat_deg and origin_lon_deg go together: give both or neither")


@dataclass(frozen=True)
class Sections:
    """The columns of a plan table the exports read, checked (`read_sections`).

    Attributes
    ----------
    section : numpy.ndarray of int
    kind : tuple of str
    start_m, end_m, distance_m : numpy.ndarray
        Where each section starts and ends along the course, and its length [m].
    power_w : numpy.ndarray
        Target power [W].
    split_s, elapsed_s : numpy.ndarray
        Planned time of each section and at its end [s].
    grade_pct : numpy.ndarray
        Mean grade [%] (NaN when the table has no ``grade_pct``).
    """

    section: np.ndarray
    kind: tuple
    start_m: np.ndarray
    end_m: np.ndarray
    distance_m: np.ndarray
    power_w: np.ndarray
    split_s: np.ndarray
    elapsed_s: np.ndarray
    grade_pct: np.ndarray

    def __len__(self) -> int:
        return len(self.power_w)

    @property
    def edges_m(self) -> np.ndarray:
        """Section edges along the course [m], n + 1 of them."""
        return np.append(self.start_m, self.end_m[-1])

    @property
    def edge_time_s(self) -> np.ndarray:
        """Planned time at each edge [s], n + 1 of them (0 at the start)."""
        return np.concatenate([[0.0], self.elapsed_s])

    def name(self, i: int) -> str:
        """The short label of section `i` (0-based) on a head unit: ``"12 climb 412W"``."""
        return f"{self.section[i]} {self.kind[i]} {self.power_w[i]:.0f}W"


@dataclass(frozen=True)
class Exported:
    """What `export_plan` made.

    Attributes
    ----------
    files : mapping of str to bytes
        File name (one of `FILES`) to its content.
    ftp_w : float
        The FTP the percentages refer to [W].
    origin : tuple of float
        Latitude and longitude of the course's x = y = 0 [degrees].
    notes : tuple of str
        What a user should know (a nominal origin, say), one line each.
    """

    files: Mapping[str, bytes]
    ftp_w: float
    origin: tuple
    notes: tuple = field(default=())


def parse_formats(text) -> tuple[str, ...]:
    """The formats of ``--export fit,zwo`` (a string or a sequence), checked, in `FORMATS` order.

    Raises
    ------
    InputError
        An empty list or an unknown format, naming it.
    """
    items = text.split(",") if isinstance(text, str) else list(text)
    chosen = []
    for item in items:
        name = str(item).strip().lower()
        if not name:
            continue
        if name not in FORMATS:
            raise InputError(f"--export: unknown format {str(item).strip()!r}; expected one or more of "
                             f"{', '.join(FORMATS)} (comma-separated)")
        chosen.append(name)
    if not chosen:
        raise InputError(f"--export: no format given; expected one or more of {', '.join(FORMATS)}")
    return tuple(f for f in FORMATS if f in chosen)


def read_sections(plan, course=None) -> Sections:
    """The plan table's sections, checked: contiguous from 0, times and distances consistent.

    Parameters
    ----------
    plan : pandas.DataFrame
        A plan table with at least `PLAN_COLUMNS` (``grade_pct`` is used
        when present), one row per section in course order.
    course : Course, optional
        When given, the plan must end at its length.

    Raises
    ------
    InputError
        A missing column, a non-finite or impossible value, sections that do
        not join, or a plan of another course; naming the section.
    """
    missing = [c for c in PLAN_COLUMNS if c not in getattr(plan, "columns", ())]
    if missing:
        raise InputError(f"plan table: missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)}")
    if len(plan) == 0:
        raise InputError("plan table: no sections")

    def numbers(column):
        try:
            a = np.asarray(plan[column], dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"plan table: column {column} is not numeric") from None
        bad = ~np.isfinite(a)
        if bad.any():
            raise InputError(f"plan table: section {int(np.argmax(bad)) + 1}: {column} is not a finite number")
        return a

    start_m, end_m = numbers("start_km") * 1000.0, numbers("end_km") * 1000.0
    distance, power, split, elapsed = (numbers(c) for c in ("distance_m", "target_power_w", "split_time_s",
                                                             "elapsed_s"))
    section = numbers("section")
    grade = numbers("grade_pct") if "grade_pct" in plan.columns else np.full(len(power), np.nan)
    scale = max(1.0, float(end_m[-1]))
    tol_m = 1e-3 + 1e-9 * scale

    def first(bad, what):
        if np.any(bad):
            raise InputError(f"plan table: section {int(np.argmax(bad)) + 1}: {what}")

    first(section != np.arange(1, len(section) + 1), "sections must be numbered 1, 2, ... in order")
    first(distance <= 0, "distance_m must be positive")
    first(np.abs(end_m - start_m - distance) > tol_m, "distance_m is not end_km - start_km")
    first(power < 0, "target_power_w must be >= 0")
    first(split <= 0, "split_time_s must be positive")
    if abs(start_m[0]) > tol_m:
        raise InputError(f"plan table: section 1 starts at km {start_m[0] / 1000:g}, not at 0")
    first(np.concatenate([[False], np.abs(start_m[1:] - end_m[:-1]) > tol_m]),
          "does not start where the section before it ends")
    first(np.abs(np.cumsum(split) - elapsed) > 1e-6 * np.maximum(1.0, elapsed), "elapsed_s is not the sum of "
          "the splits up to it")
    if course is not None and abs(end_m[-1] - course.length_m) > 1e-3 + 1e-9 * course.length_m:
        raise InputError(f"plan table ends at km {end_m[-1] / 1000:.4f}, but course {course.name} is "
                         f"{course.length_m / 1000:.4f} km long: the plan is not for this course")
    return Sections(section.astype(int), tuple(str(k) for k in plan["kind"]), start_m, end_m, distance, power,
                    split, elapsed, grade)


def course_origin(course, options: ExportOptions, *,
                  shown: str | None = None) -> tuple[tuple[float, float], str | None]:
    """Latitude and longitude of the course's x = y = 0 [degrees], and a note when it is not the course's own.

    `shown` is how messages name the course (default: its name).

    Raises
    ------
    InputError
        An origin given for a course that has its own (a GPS file).
    """
    own = course.meta.get("origin") if isinstance(course.meta, Mapping) else None
    given = options.origin_lat_deg is not None
    shown = course.name if shown is None else shown
    if own is not None:
        if given:
            raise InputError(f"{shown}: the course has its own position from its GPS file; "
                             "--origin-lat/--origin-lon are only for a course without one (CSV)")
        return (float(own["lat_deg"]), float(own["lon_deg"])), None
    if given:
        return (options.origin_lat_deg, options.origin_lon_deg), None
    lat, lon = NOMINAL_ORIGIN
    return NOMINAL_ORIGIN, (f"course.fit: {shown} has no latitude and longitude (a CSV course); it is placed "
                            f"at the nominal origin {lat:g} N {lon:g} E, at sea: its distances, elevations and "
                            "course points are right, its map position is not (an origin latitude and longitude "
                            "place it)")


def title(file_name: str) -> str:
    """A course file's name without its extensions (``"ecmi2009-proxy"``), for workout and course names."""
    name = Path(str(file_name)).name
    known = {".gz", ".csv", ".gpx", ".tcx", ".fit"}
    while Path(name).suffix.lower() in known and Path(name).stem:
        name = Path(name).stem
    return name or "course"


def export_plan(plan, course, rider=None, formats=tuple(FORMATS), options=None, *, name: str | None = None,
                start_time: datetime | None = None, **fields) -> Exported:
    """The files of `formats` for `plan`, in memory.

    Parameters
    ----------
    plan : pandas.DataFrame
        A plan table with `PLAN_COLUMNS` (`pacing.plan.power_plan`'s, or
        targets solved another way), for `course`.
    course : Course
        The course of the plan (``course.fit`` draws it; every file checks
        that the plan ends at its length).
    rider : Rider, optional
        Its critical power is the FTP unless `options` give one.
    formats : str or sequence of str
        Keys of `FORMATS` (``"fit"`` makes ``workout.fit`` and ``course.fit``).
    options : ExportOptions or mapping, optional
        `ExportOptions`; keywords (`fields`) change fields.
    name : str, optional
        What the user calls the course (a file name), for messages; the
        workout and the course are named on the device by it without its
        extensions (`title`).  Default: ``course.name``.
    start_time : datetime, optional
        Creation time of the FIT files and start of the course's time stamps
        (default: now, UTC, to the second).

    Returns
    -------
    Exported

    Raises
    ------
    InputError
        A bad plan or option, no FTP, an elevation a FIT course cannot hold.
    """
    from . import fit, indoor

    opts = ExportOptions.make(options, **fields)
    chosen = parse_formats(formats)
    sections = read_sections(plan, course)
    if opts.ftp_w is not None:
        ftp_w = opts.ftp_w
    elif rider is not None:
        ftp_w = float(rider.cp_w)
    else:
        raise InputError("export: no FTP: give a rider (its critical power is the FTP) or the ftp_w option")
    if start_time is None:
        start_time = datetime.now(timezone.utc).replace(microsecond=0)
    elif start_time.tzinfo is None:
        start_time = start_time.replace(tzinfo=timezone.utc)
    shown = course.name if name is None else str(name)
    name = title(shown)
    attrs = dict(getattr(plan, "attrs", {}) or {})
    description = _description(sections, attrs, ftp_w)
    origin, note = course_origin(course, opts, shown=shown)
    files: dict[str, bytes] = {}
    notes = []
    for fmt in chosen:
        if fmt == "fit":
            files["workout.fit"] = fit.workout_fit(sections, name=name, band_pct=opts.band_pct,
                                                   band_min_w=opts.band_min_w, created=start_time)
            files["course.fit"] = fit.course_fit(sections, course, origin, name=name, start_time=start_time)
            if note:
                notes.append(note)
        elif fmt == "zwo":
            files["workout.zwo"] = indoor.zwo(sections, ftp_w, name=name, description=description)
        elif fmt == "erg":
            files["workout.erg"] = indoor.erg(sections, ftp_w, name=name, description=description)
        elif fmt == "mrc":
            files["workout.mrc"] = indoor.mrc(sections, ftp_w, name=name, description=description)
        else:  # parse_formats only returns keys of FORMATS
            raise InputError(f"unknown export format {fmt!r}; expected one of {', '.join(FORMATS)}")
    return Exported(MappingProxyType(files), float(ftp_w), origin, tuple(notes))


def _description(sections: Sections, attrs: dict, ftp_w: float) -> str:
    by = {"km": "per km", "climb": "per climb, descent and flat"}.get(attrs.get("by"), "")
    who = ", ".join(x for x in (f"rider {attrs['rider']}" if attrs.get("rider") else "",
                                f"{attrs['method']} plan" if attrs.get("method") else "") if x)
    from ..result import hms

    parts = [f"{len(sections)} targets {by}".rstrip(), who, f"planned {hms(sections.elapsed_s[-1])}",
             f"FTP {ftp_w:g} W", "made by pacing"]
    return "; ".join(p for p in parts if p)


def write_exports(exported: Exported, out_dir: str | Path) -> list[Path]:
    """Write every file of `exported` into `out_dir`, each atomically (`pacing.output.write_bytes_atomic`)."""
    from ..output import write_bytes_atomic

    out_dir = Path(out_dir)
    return [write_bytes_atomic(out_dir / name, data) for name, data in exported.files.items()]


__all__ = ["FORMATS", "FILES", "NOMINAL_ORIGIN", "PLAN_COLUMNS", "ExportOptions", "Exported", "Sections",
           "course_origin", "export_plan", "parse_formats", "read_sections", "title", "write_exports"]
