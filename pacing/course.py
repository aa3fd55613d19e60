"""A course: a polyline of points (x, y, z) [m] cut into straight segments.

Segment i joins point i and point i+1.  Its length is the 3-D distance, its
grade follows the report's MATLAB ``calculate_trackdata``: the angle is
``asin(dz / d)`` and the grade used in the power balance is
``s = tan(asin(dz / d))``, which is the rise over the *horizontal* run.

References
----------
.. [1] ECMI Modelling Week 2009, group 10, section 3 and appendix A
   (``calculate_trackdata``, ``calculate_data``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .errors import InputError
from .limits import MAX_COORDINATE_M, MAX_ELEVATION_M, MAX_LENGTH_M, MAX_SEGMENTS

GRADE_METHODS = ("report", "rise_over_run", "sine")


def _readonly(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def check_size(n_segments: int, length_m: float = 0.0, *, name: str = "course") -> None:
    """`InputError` when a course has more segments or length than `pacing.limits` allows.

    Called before a course is built (by the readers and the resampling), so
    that no work is spent on a course the solvers would refuse.
    """
    if n_segments > MAX_SEGMENTS:
        raise InputError(f"{name}: {n_segments:,} segments, more than the limit of {MAX_SEGMENTS:,}; "
                         "resample it with longer segments (--segment-length)")
    if length_m > MAX_LENGTH_M:
        raise InputError(f"{name}: the course is {length_m / 1000:,.0f} km long, more than the limit of "
                         f"{MAX_LENGTH_M / 1000:,.0f} km")


def check_points(x_m, y_m, z_m, *, name: str = "course", label: Callable[[int], str] | None = None) -> None:
    """`InputError` naming the first point that no course may have.

    A point must be finite and inside the physical bounds
    (`pacing.limits`: east and north within half the equator, elevation
    within 10 km), and differ from the point before it, not only in
    elevation.  The checks run without overflow (the bounds come first), so
    the message names what is wrong, never a symptom of it.

    Parameters
    ----------
    x_m, y_m, z_m : numpy.ndarray
        The points [m], in order.
    name : str
        Named first in the message (the file).
    label : callable, optional
        ``label(i)`` names point i (``"row 17"`` for a CSV file); default
        ``"point {i + 1}"``.
    """
    label = label or (lambda i: f"point {i + 1}")
    columns = (("x_m", x_m, MAX_COORDINATE_M), ("y_m", y_m, MAX_COORDINATE_M), ("z_m", z_m, MAX_ELEVATION_M))
    with np.errstate(invalid="ignore"):
        bad = ~((np.abs(x_m) <= MAX_COORDINATE_M) & (np.abs(y_m) <= MAX_COORDINATE_M)
                & (np.abs(z_m) <= MAX_ELEVATION_M))
    if bad.any():
        i = int(np.argmax(bad))
        for key, a, limit in columns:
            if not np.isfinite(a[i]):
                raise InputError(f"{name}: {label(i)} has a missing or non-finite coordinate ({key} = {float(a[i])!r})")
        for key, a, limit in columns:
            if not abs(a[i]) <= limit:
                raise InputError(f"{name}: {label(i)}: {key} = {a[i]:g} m is outside -{limit:,.0f}..{limit:,.0f} m")
    dx, dy, dz = np.diff(x_m), np.diff(y_m), np.diff(z_m)
    horiz = np.hypot(dx, dy)
    zero = (horiz == 0) & (dz == 0)
    if zero.any():
        i = int(np.argmax(zero))
        raise InputError(f"{name}: {label(i + 1)} duplicates the point before it (zero-length segment)")
    vertical = horiz <= 1e-9 * np.abs(dz)
    if vertical.any():
        i = int(np.argmax(vertical))
        raise InputError(f"{name}: {label(i + 1)} is straight above or below the point before it, "
                         f"{abs(dz[i]):g} m up or down over {horiz[i]:.3g} m (vertical segment)")


@dataclass(frozen=True, eq=False)
class Course:
    """A course of ``n`` segments between ``n + 1`` points.

    Parameters
    ----------
    x_m, y_m, z_m : array_like
        Point coordinates [m]: east, north, elevation.
    name : str
        A label (usually the file name).
    grade_method : {"report", "rise_over_run", "sine"}
        ``"report"``: ``tan(asin(dz/d))`` exactly as the report's MATLAB;
        ``"rise_over_run"``: ``dz / horizontal distance`` (the same number,
        computed directly); ``"sine"``: ``dz / d``, rise over path length.
    meta : dict
        What produced the course (reader, cleaning report); free form.
    """

    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    name: str = "course"
    grade_method: str = "report"
    meta: dict = field(default_factory=dict)
    point_label: Callable[[int], str] | None = field(default=None, repr=False)

    def __post_init__(self):
        label = self.point_label or (lambda i: f"point {i + 1}")
        arrays = []
        for key in ("x_m", "y_m", "z_m"):
            a = np.asarray(getattr(self, key), dtype=float).ravel()
            arrays.append(a)
        if not (len(arrays[0]) == len(arrays[1]) == len(arrays[2])):
            raise InputError(f"{self.name}: x, y and z have different lengths")
        if len(arrays[0]) < 2:
            raise InputError(f"{self.name}: a course needs at least 2 points, got {len(arrays[0])}")
        check_size(len(arrays[0]) - 1, name=self.name)
        if self.grade_method not in GRADE_METHODS:
            raise InputError(f"unknown grade method {self.grade_method!r}; expected one of {', '.join(GRADE_METHODS)}")
        check_points(*arrays, name=self.name, label=label)
        check_size(len(arrays[0]) - 1, float(np.sqrt(np.diff(arrays[0]) ** 2 + np.diff(arrays[1]) ** 2
                                                     + np.diff(arrays[2]) ** 2).sum()), name=self.name)
        for key, a in zip(("x_m", "y_m", "z_m"), arrays):
            object.__setattr__(self, key, _readonly(a))
        object.__setattr__(self, "point_label", None)

    # -- constructors -----------------------------------------------------
    @classmethod
    def from_points(cls, points, name: str = "course", **kwargs) -> "Course":
        """From an (n+1, 3) matrix of x, y, z [m], the report's ``points``."""
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise InputError(f"{name}: points must be an (n, 3) matrix of x, y, z, got shape {pts.shape}")
        return cls(pts[:, 0], pts[:, 1], pts[:, 2], name=name, **kwargs)

    @classmethod
    def from_profile(cls, distance_m, elevation_m, name: str = "course", **kwargs) -> "Course":
        """From cumulative horizontal distance [m] and elevation [m] (a straight road).

        The road runs east (heading pi/2) along x = `distance_m`, y = 0.

        Raises
        ------
        InputError
            Different lengths, or a distance that decreases (naming the point).
        """
        d = np.asarray(distance_m, dtype=float).ravel()
        z = np.asarray(elevation_m, dtype=float).ravel()
        if d.shape != z.shape:
            raise InputError(f"{name}: distance and elevation have different lengths")
        with np.errstate(invalid="ignore"):
            back = np.diff(d) < 0
        if back.any():
            i = int(np.argmax(back)) + 1
            label = kwargs.get("point_label") or (lambda k: f"point {k + 1}")
            raise InputError(f"{name}: {label(i)}: distance_m decreases ({d[i]:g} < {d[i - 1]:g})")
        return cls(d, np.zeros_like(d), z, name=name, **kwargs)

    # -- geometry ---------------------------------------------------------
    @property
    def n_segments(self) -> int:
        return len(self.x_m) - 1

    @property
    def horizontal_m(self) -> np.ndarray:
        """Horizontal length of each segment [m]."""
        return np.hypot(np.diff(self.x_m), np.diff(self.y_m))

    @property
    def rise_m(self) -> np.ndarray:
        """Elevation change of each segment [m] (positive uphill)."""
        return np.diff(self.z_m)

    @property
    def distance_m(self) -> np.ndarray:
        """3-D length d_i of each segment [m], as the report's ``norm``."""
        return np.sqrt(self.horizontal_m**2 + self.rise_m**2)

    @property
    def grade(self) -> np.ndarray:
        """Grade s_i of each segment [-] by `grade_method` (see class doc)."""
        d, dz = self.distance_m, self.rise_m
        if self.grade_method == "report":
            return np.tan(np.arcsin(dz / d))
        if self.grade_method == "rise_over_run":
            return dz / self.horizontal_m
        return dz / d

    @property
    def slope(self) -> np.ndarray:
        """Alias of `grade` (the name of pacing 0.1; rise over run as well)."""
        return self.grade

    @property
    def heading_rad(self) -> np.ndarray:
        """Direction of travel of each segment [rad], clockwise from north (+y)."""
        return np.mod(np.arctan2(np.diff(self.x_m), np.diff(self.y_m)), 2 * np.pi)

    @property
    def start_m(self) -> np.ndarray:
        """Distance along the course at the start of each segment [m]."""
        return np.concatenate([[0.0], np.cumsum(self.distance_m)[:-1]])

    @property
    def cumulative_m(self) -> np.ndarray:
        """Distance along the course at every point [m] (length n + 1)."""
        return np.concatenate([[0.0], np.cumsum(self.distance_m)])

    @property
    def length_m(self) -> float:
        return float(self.distance_m.sum())

    @property
    def ascent_m(self) -> float:
        """Sum of positive elevation steps [m]."""
        return float(np.clip(self.rise_m, 0, None).sum())

    def resample(self, segment_length_m: float) -> "Course":
        """Points every `segment_length_m` of horizontal distance (linear in x, y, z)."""
        if not segment_length_m > 0:
            raise InputError(f"segment length must be positive, got {segment_length_m!r}")
        s = np.concatenate([[0.0], np.cumsum(self.horizontal_m)])
        n = max(1, int(round(s[-1] / segment_length_m)))
        grid = np.linspace(0.0, s[-1], n + 1)
        return Course(
            np.interp(grid, s, self.x_m), np.interp(grid, s, self.y_m), np.interp(grid, s, self.z_m),
            name=self.name, grade_method=self.grade_method,
            meta={**self.meta, "resampled_m": float(segment_length_m)},
        )

    def with_elevation(self, z_m) -> "Course":
        """Same plan view, new elevations [m]."""
        return Course(self.x_m, self.y_m, z_m, name=self.name, grade_method=self.grade_method, meta=dict(self.meta))

    def points(self) -> np.ndarray:
        """The (n+1, 3) point matrix."""
        return np.column_stack([self.x_m, self.y_m, self.z_m])
