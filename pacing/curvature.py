"""The radius of a course's turns, for the cornering speed limit sqrt(mu g r)."""
from __future__ import annotations

import numpy as np


def turn_radius_m(course, window_m: float = 15.0) -> np.ndarray:
    """Radius of the x, y polyline at each point [m] (inf on a straight).

    The circumradius of the points `window_m` [m] before and after each
    point along the horizontal distance, so that the radius does not depend
    on the point spacing.  The end points get the radius of their
    neighbours.
    """
    s = np.concatenate([[0.0], np.cumsum(course.horizontal_m)])
    x, y = course.x_m, course.y_m
    a_s, b_s = np.clip(s - window_m, 0, s[-1]), np.clip(s + window_m, 0, s[-1])
    ax, ay = np.interp(a_s, s, x), np.interp(a_s, s, y)
    bx, by = np.interp(b_s, s, x), np.interp(b_s, s, y)
    la = np.hypot(x - ax, y - ay)
    lb = np.hypot(bx - x, by - y)
    lc = np.hypot(bx - ax, by - ay)
    cross = np.abs((x - ax) * (by - ay) - (y - ay) * (bx - ax))
    with np.errstate(divide="ignore", invalid="ignore"):
        radius = la * lb * lc / (2.0 * cross)
    radius[~np.isfinite(radius) | (cross <= 1e-9 * np.maximum(la * lb, 1e-300))] = np.inf
    return radius
