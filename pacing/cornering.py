"""The cornering grip a rider used, read off a recorded ride.

The model caps the speed through a turn at ``sqrt(mu g r)``
(`pacing.model.Model.grip`), with r the radius of the course polyline
(`pacing.curvature.turn_radius_m`).  The preset's mu = 0.6 is a cautious
limit of the tyres on dry asphalt; a rider in traffic, or one who brakes
early, takes turns far slower, and a replay that corners at the tyres'
limit is fast wherever the ride turns.

`ride_grip` measures instead what the rider did.  Each turn of the ride's
moving pieces (`pacing.pieces`: course points with a radius below
`CORNER_RADIUS_M`, those closer than two half-chords one turn, measured
at its tightest point) gives the lateral acceleration ``v^2 / (g r)`` the
rider took it at.  The cap applies at every turn, so it must not be below
what the rider did at almost any of them: mu is the `GRIP_QUANTILE`
quantile over the turns.  It is read only where the ride shows the rider
limited by turns: at least `MIN_CORNERS` turns where the recorded speed
fell below `SLOWED_FRACTION` of the speed `APPROACH_M` before and after.
On a climb the power sets the speed through every hairpin and the turns
say nothing of the limit (counting them would teach the model to crawl
down the same hairpins), so such a ride keeps the model's grip.  The
radius is measured on the same polyline and with the same chord as the
model's, so that mu is the number that makes the model's cap reproduce
the ride's corner speeds, GPS geometry included.

It is learnt from the speeds of the turns alone, never by fitting the
ride's time, so a replay's error stays a measure of the model.  One mu
for a whole ride is the model's limit: a rider who takes junctions in
traffic at 0.15 g may take a descent's open bends at 0.4 g.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .curvature import turn_radius_m

#: Course points with a smaller radius [m] are turns (a cap of sqrt(0.6 g r) < 13 m/s).
CORNER_RADIUS_M = 30.0
#: The rider slowed for a turn when slower there than this fraction of the speed `APPROACH_M` before and
#: after it.
SLOWED_FRACTION = 0.9
#: Distance before and after a turn at which its approach and exit speeds are read [m].
APPROACH_M = 40.0
#: Turns ridden slower than this [m/s] are manoeuvres (a U-turn, walking the bike), not cornering.
MIN_CORNER_SPEED_MS = 2.0
#: Fewer turns the rider slowed for than this say nothing of the rider's cornering limit.
MIN_CORNERS = 5
#: The quantile of the turns' lateral accelerations taken as the grip (the cap the rider's turns keep under).
GRIP_QUANTILE = 0.9
#: The grip is kept inside the model's bounds for it (`pacing.model.Model.grip`).
GRIP_RANGE = (0.05, 2.0)


@dataclass(frozen=True)
class RideGrip:
    """What a ride says of its rider's cornering.

    Attributes
    ----------
    grip : float or None
        mu [-], the `GRIP_QUANTILE` quantile of ``v^2 / (g r)`` over the
        turns; None with fewer than `MIN_CORNERS` turns the rider slowed
        for.
    corners : int
        The turns (module doc).
    slowed : int
        The turns among them the rider slowed for.
    """

    grip: float | None
    corners: int
    slowed: int = 0

    def describe(self) -> str:
        where = f"{self.corners} turns tighter than {CORNER_RADIUS_M:g} m ({self.slowed} the rider slowed for)"
        if self.grip is None:
            return f"cornering: {where}, too few slowed for to tell a limit (the model's grip is kept)"
        return (f"cornering grip {self.grip:.2f}, the {100 * GRIP_QUANTILE:g}th percentile of v^2 / (g r) over "
                f"{where}")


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
    lateral, slowed = [np.empty(0)], [np.empty(0, dtype=bool)]
    for piece in pieces.pieces:
        radius = turn_radius_m(piece.course, window_m)
        at = piece.point_m
        speed = piece.recorded_speed_at(at)
        around = np.minimum(piece.recorded_speed_at(at - APPROACH_M), piece.recorded_speed_at(at + APPROACH_M))
        tight = np.flatnonzero((radius < CORNER_RADIUS_M) & (speed >= MIN_CORNER_SPEED_MS))
        # points closer than two half-chords are one turn; its tightest point is where the cap binds
        for group in np.split(tight, np.flatnonzero(np.diff(at[tight]) > 2 * window_m) + 1):
            if group.size:
                k = group[np.argmin(radius[group])]
                lateral.append(np.array([speed[k] ** 2 / (g_ms2 * radius[k])]))
                slowed.append(np.array([bool(np.any(speed[group] < SLOWED_FRACTION * around[group]))]))
    values, limited = np.concatenate(lateral), np.concatenate(slowed)
    if limited.sum() < MIN_CORNERS:
        return RideGrip(None, int(values.size), int(limited.sum()))
    grip = float(np.clip(np.quantile(values, GRIP_QUANTILE), *GRIP_RANGE))
    return RideGrip(round(grip, 3), int(values.size), int(limited.sum()))
