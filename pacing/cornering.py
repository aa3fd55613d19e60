"""The cornering grip a rider used, read off a recorded ride.

The model caps the speed through a turn at ``sqrt(mu g r)``
(`pacing.model.Model.grip`), with r the radius of the course polyline
(`pacing.curvature.turn_radius_m`).  The preset's mu = 0.6 is a cautious
limit of the tyres on dry asphalt; a rider in traffic, or one who brakes
early, takes turns far slower, and a replay that corners at the tyres'
limit is fast wherever the ride turns.

`ride_grip` measures instead what the rider did, at the turns that set the
rider's speed: the course points of the ride's moving pieces
(`pacing.pieces`) with a radius below `CORNER_RADIUS_M` where the
recorded speed was below `SLOWED_FRACTION` of the speed `APPROACH_M`
before and after (the rider slowed for the turn).  Each gives the lateral
acceleration ``v^2 / (g r)`` the rider chose there, and mu is their median.
A turn the rider did not slow for says nothing of the limit (on a climb
the power sets the speed through a hairpin, and counting it would teach
the model to crawl down the same hairpins), so it is not counted.  The
radius is measured on the same polyline and with the same chord as the
model's, so that mu is the number that makes the model's cap reproduce
the ride's corner speeds, GPS geometry included.

It is learnt from the speeds of the turns alone, never by fitting the
ride's time, so a replay's error stays an honest measure of the model.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .curvature import turn_radius_m

#: Course points with a smaller radius [m] are turns (a cap of sqrt(0.6 g r) < 13 m/s).
CORNER_RADIUS_M = 30.0
#: A turn set the speed when the rider was slower there than this fraction of the speed `APPROACH_M` before
#: and after it.
SLOWED_FRACTION = 0.9
#: Distance before and after a turn at which its approach and exit speeds are read [m].
APPROACH_M = 40.0
#: Turns ridden slower than this [m/s] are manoeuvres (a U-turn, walking the bike), not cornering.
MIN_CORNER_SPEED_MS = 2.0
#: Fewer turns than this say nothing of the rider's cornering.
MIN_CORNERS = 5
#: The grip is kept inside the model's bounds for it (`pacing.model.Model.grip`).
GRIP_RANGE = (0.05, 2.0)


@dataclass(frozen=True)
class RideGrip:
    """What a ride says of its rider's cornering.

    Attributes
    ----------
    grip : float or None
        mu [-], the median of ``v^2 / (g r)`` over the turns that set the
        speed; None with fewer than `MIN_CORNERS` of them.
    corners : int
        The turns that set the speed (module doc); course points closer
        than two half-chords are one turn, measured at its tightest point.
    spread : (float, float)
        Quartiles of ``v^2 / (g r)`` over them [-] (NaN without turns).
    """

    grip: float | None
    corners: int
    spread: tuple = (float("nan"), float("nan"))

    def describe(self) -> str:
        where = f"turns tighter than {CORNER_RADIUS_M:g} m that the rider slowed for"
        if self.grip is None:
            return f"cornering: {self.corners} {where}, too few to tell (the model's grip is kept)"
        return (f"cornering grip {self.grip:.2f}, the median of v^2 / (g r) at {self.corners} {where} "
                f"(quartiles {self.spread[0]:.2f}-{self.spread[1]:.2f})")


def ride_grip(pieces, g_ms2: float = 9.81, window_m: float = 15.0) -> RideGrip:
    """The grip the rider cornered at on a ride (module doc).

    Parameters
    ----------
    pieces : RidePieces
        The ride's moving pieces (`pacing.pieces.cut_ride`).
    g_ms2 : float
        Gravitational acceleration [m/s^2].
    window_m : float
        Half-chord of the radius [m], the model's ``curvature_window_m``.

    Returns
    -------
    RideGrip
    """
    lateral = [np.empty(0)]
    for piece in pieces.pieces:
        radius = turn_radius_m(piece.course, window_m)
        at = piece.point_m
        speed = piece.recorded_speed_at(at)
        around = np.minimum(piece.recorded_speed_at(at - APPROACH_M), piece.recorded_speed_at(at + APPROACH_M))
        turn = np.flatnonzero((radius < CORNER_RADIUS_M) & (speed >= MIN_CORNER_SPEED_MS)
                              & (speed < SLOWED_FRACTION * around))
        # points closer than a chord belong to one turn; its tightest point is where the cap binds
        for group in np.split(turn, np.flatnonzero(np.diff(at[turn]) > 2 * window_m) + 1):
            if group.size:
                k = group[np.argmin(radius[group])]
                lateral.append(np.array([speed[k] ** 2 / (g_ms2 * radius[k])]))
    values = np.concatenate(lateral)
    if values.size < MIN_CORNERS:
        return RideGrip(None, int(values.size))
    q1, q2, q3 = np.quantile(values, [0.25, 0.5, 0.75])
    return RideGrip(round(float(np.clip(q2, *GRIP_RANGE)), 3), int(values.size), (float(q1), float(q3)))
