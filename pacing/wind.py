"""Wind on a course: headwind and crosswind per segment, and per-segment wind files."""
from __future__ import annotations

import numpy as np

from .errors import InputError

#: Wind file header.
WIND_HEADER = ("wind_speed_ms", "wind_from_deg")


def wind_components(heading_rad, wind_speed_ms, wind_from_deg):
    """Headwind and crosswind [m/s] on segments with `heading_rad` (clockwise from north).

    The headwind is the wind's component against the direction of travel,
    ``W cos(from - heading)``; the crosswind the component across it.
    """
    rel = np.deg2rad(np.asarray(wind_from_deg, dtype=float)) - np.asarray(heading_rad, dtype=float)
    w = np.asarray(wind_speed_ms, dtype=float)
    return w * np.cos(rel), w * np.sin(rel)


def read_wind_csv(path, n_segments: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-segment wind from a CSV with header ``wind_speed_ms,wind_from_deg`` (one row a segment)."""
    from .io import read_number_table

    from .model import MAX_WIND_MS

    table = read_number_table(path, WIND_HEADER, what="wind file", max_rows=n_segments,
                              bounds={"wind_speed_ms": (0.0, MAX_WIND_MS, "m/s"),
                                      "wind_from_deg": (-360.0, 720.0, "deg")})
    if len(table) != n_segments:
        count = f"more than {n_segments}" if len(table) > n_segments else str(len(table))
        raise InputError(f"{path}: {count} rows of wind for a course of {n_segments} segments")
    return table[:, 0], table[:, 1]
