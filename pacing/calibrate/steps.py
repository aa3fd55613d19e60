"""The steps of a ride the energy balance is trusted on, and their energy columns.

A *step* joins two consecutive samples of a ride.  `prepare` computes, for
every step, the columns of the virtual-elevation balance (package doc) and
whether the step is used; a step left out is counted under the first
filter that hits it (`FILTERS` lists them in order).  A left-out step ends
a *run* of steps; `windows` cuts the runs into windows of about
``window_m`` and `block` gives a window's centred columns for the fit.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
import numpy as np

from ..errors import InputError
from ..ride import as_ride, path_m, ride_name
from .options import CalibrationOptions

#: Baseline of the direction of travel of a step [m]: GPS positions 1 s apart are too noisy for it.
HEADING_BASE_M = 20.0
#: The step filters in the order they are applied (the label each left-out step is counted under).
FILTERS = ("missing value", "pause or gap", "slow", "power spike", "coasting", "acceleration", "elevation spike")


@dataclass(frozen=True, eq=False)
class Steps:
    """Per-step energy columns of a ride and which steps are used.

    The rise over step k is ``(q_k - c_wA aero_k) / m - ke_k - c_r r_k``
    with ``q = (eta P dt - J ke g) / g`` [kg m] (J the wheels' mass
    equivalent), ``aero = 1/2 rho v^3 dt / g`` [kg/m], ``ke = d(v^2) /
    (2 g)`` [m] and ``r = v dt`` [m], v the step's mean speed; all four are
    0 where the step is not used.

    Attributes
    ----------
    name : str
        The ride's source, for messages.
    q, aero, ke, r, rho : numpy.ndarray
        The columns above (n - 1 steps); ``rho`` the step's air density [kg/m^3].
    elevation_m : numpy.ndarray
        Recorded elevation at the n samples [m].
    good : numpy.ndarray of bool
        Whether each step is used.
    reason : numpy.ndarray of str
        The filter that left each step out (`FILTERS`), "" where used.
    runs : list of (int, int)
        Runs of used steps: first step, one past the last.
    v, dt : numpy.ndarray
        The step's mean speed [m/s] and duration [s].
    heading_rad : numpy.ndarray or None
        Direction of travel of each step [rad, clockwise from north], from
        the positions over `HEADING_BASE_M`; None for a ride without
        positions (then no wind can be fitted).
    path_m : numpy.ndarray
        Distance along the recorded path at each sample [m] (`pacing.ride.path_m`).
    notes : tuple of str
        What was filtered, how the speed was taken.
    """

    name: str
    q: np.ndarray
    aero: np.ndarray
    ke: np.ndarray
    r: np.ndarray
    rho: np.ndarray
    elevation_m: np.ndarray
    good: np.ndarray
    reason: np.ndarray
    runs: list
    v: np.ndarray
    dt: np.ndarray
    heading_rad: np.ndarray | None
    path_m: np.ndarray
    notes: tuple = field(default=())

    def restrict(self, lo_m: float, hi_m: float) -> "Steps":
        """The same steps with only those between `lo_m` and `hi_m` along the path used (a half of the ride)."""
        inside = (self.path_m[:-1] >= lo_m) & (self.path_m[1:] <= hi_m)
        good = self.good & inside
        return dataclasses.replace(self, good=good, runs=_runs_of(good))


def prepare(ride, mass_kg: float, options: CalibrationOptions) -> Steps:
    """The `Steps` of `ride` (a table as from `pacing.ride.read_ride`, or a file)."""
    from ..validate import check_number

    ride = as_ride(ride)
    check_number(mass_kg, "mass_kg", low=0, low_open=True, high=1000, unit="kg")
    name = ride_name(ride)
    t, dist, z, power, speed_rec = _columns(ride, name)
    dt = np.diff(t)
    max_dt_s = options.max_dt_s
    if max_dt_s is None:
        median_dt = float(np.median(dt[dt > 0])) if (dt > 0).any() else 1.0
        max_dt_s = max(5.0, 4.0 * median_dt)
    notes = []
    v, use_device = _point_speeds(t, dist, speed_rec, options, name, notes)
    vbar = 0.5 * (v[1:] + v[:-1])
    good, reason = _filters(t, dist, z, power, v, vbar, use_device, max_dt_s, options, notes)
    if good.sum() < 10:
        raise InputError(f"{name}: only {int(good.sum())} usable steps of {len(t) - 1} "
                         "(see the step filters of pacing calibrate)")
    if use_device and options.speed_source == "auto":
        covered, rolled = float(np.sum(np.diff(dist)[good])), float(np.sum((vbar * dt)[good]))
        if rolled > 0 and covered > 0:
            factor = covered / rolled
            v, vbar = v * factor, vbar * factor
            notes.append(f"recorded speed scaled by {factor:.4f} to cover the recorded distance")
    q, aero, ke, r, rho = _energy_columns(t, z, power, v, vbar, options)
    q[~good], aero[~good], ke[~good], r[~good] = 0.0, 0.0, 0.0, 0.0
    path = path_m(ride)
    return Steps(name=name, q=q, aero=aero, ke=ke, r=r, rho=rho, elevation_m=z, good=good, reason=reason,
                 runs=_runs_of(good), v=np.where(good, vbar, 0.0), dt=dt, heading_rad=_headings(ride, path),
                 path_m=path, notes=tuple(notes))


def _runs_of(good) -> list[tuple[int, int]]:
    edges = np.diff(np.concatenate([[0], good.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def _headings(ride, path) -> np.ndarray | None:
    """Direction of travel of each step from the positions `HEADING_BASE_M` apart about its middle."""
    if not {"lat_deg", "lon_deg"} <= set(getattr(ride, "columns", ())):
        return None
    lat, lon = np.asarray(ride["lat_deg"], dtype=float), np.asarray(ride["lon_deg"], dtype=float)
    if not (np.isfinite(lat).all() and np.isfinite(lon).all()) or path[-1] <= 0:
        return None
    from ..geodesy import local_east_north

    x, y = local_east_north(lat, lon)
    s, first = np.unique(path, return_index=True)
    mid = 0.5 * (path[1:] + path[:-1])
    half = 0.5 * HEADING_BASE_M
    dx = np.interp(mid + half, s, x[first]) - np.interp(mid - half, s, x[first])
    dy = np.interp(mid + half, s, y[first]) - np.interp(mid - half, s, y[first])
    return np.mod(np.arctan2(dx, dy), 2 * np.pi)


# -- the pieces of prepare -----------------------------------------------------------
def _column(ride, name, source, required=True):
    if name not in getattr(ride, "columns", ()):
        if not required:
            return None
        raise InputError(f"{source}: ride has no column {name!r}; expected "
                         "time_s, distance_m, elevation_m, speed_ms, power_w")
    try:
        return np.asarray(ride[name], dtype=float)
    except (ValueError, TypeError):
        raise InputError(f"{source}: ride column {name!r} is not numeric") from None


def _columns(ride, name):
    """time, distance, elevation, power and recorded speed, checked."""
    t, dist = _column(ride, "time_s", name), _column(ride, "distance_m", name)
    z, power = _column(ride, "elevation_m", name), _column(ride, "power_w", name)
    speed = _column(ride, "speed_ms", name, required=False)
    n = len(t)
    if speed is None:
        speed = np.full(n, np.nan)
    if n < 3:
        raise InputError(f"{name}: {n} samples; a ride to calibrate from needs many more")
    if not np.isfinite(power).any():
        raise InputError(f"{name}: no power values; a ride to calibrate from needs a power meter's record")
    if not np.isfinite(t).all():
        raise InputError(f"{name}: sample {int(np.argmax(~np.isfinite(t))) + 1}: no time")
    if (np.diff(t) < 0).any():
        raise InputError(f"{name}: sample {int(np.argmax(np.diff(t) < 0)) + 2}: time runs backwards")
    return t, dist, z, power, speed


def _point_speeds(t, dist, speed_rec, options, name, notes):
    """Speed at each sample [m/s], and whether it is the device's."""
    has_speed = np.isfinite(speed_rec).mean() >= 0.9
    source = options.speed_source
    if source == "device" and not has_speed:
        raise InputError(f"{name}: speed_source 'device', but {100 * (1 - np.isfinite(speed_rec).mean()):.0f} % "
                         "of the samples have no speed")
    if source == "device" or (source == "auto" and has_speed):
        return speed_rec.copy(), True
    ok = np.isfinite(dist)
    if ok.sum() < 2:
        raise InputError(f"{name}: no distance to take the speed from")
    half = 0.5 * options.speed_window_s
    lo, hi = np.maximum(t - half, t[0]), np.minimum(t + half, t[-1])
    with np.errstate(invalid="ignore", divide="ignore"):
        v = (np.interp(hi, t[ok], dist[ok]) - np.interp(lo, t[ok], dist[ok])) / (hi - lo)
    v[~ok | ~(hi > lo)] = np.nan
    notes.append(f"speed from the distance (central difference over {options.speed_window_s:g} s)")
    return v, False


def _filters(t, dist, z, power, v, vbar, use_device, max_dt_s, o, notes):
    """Which steps are used, and the first filter that hit each of the others."""
    dt = np.diff(t)
    finite = np.isfinite(z) & np.isfinite(power) & np.isfinite(v) & np.isfinite(dist)
    with np.errstate(invalid="ignore", divide="ignore"):
        accel = np.diff(v) / dt
        length = vbar * dt if use_device else np.diff(dist)
        tests = [
            ("missing value", "missing value", ~(finite[1:] & finite[:-1])),
            ("pause or gap", f"pause or gap (> {max_dt_s:g} s)", ~((dt > 0) & (dt <= max_dt_s))),
            ("slow", f"slower than {o.min_speed_ms:g} m/s", ~(vbar >= o.min_speed_ms)),
            ("power spike", f"power spike (above {o.max_power_w:g} W)",
             ~((power[1:] <= o.max_power_w) & (power[:-1] <= o.max_power_w))),
            ("coasting", f"coasting (below {o.min_power_w:g} W)",
             ~((power[1:] >= o.min_power_w) & (power[:-1] >= o.min_power_w))),
            ("acceleration", f"acceleration beyond +-{o.max_accel_ms2:g} m/s^2", ~(np.abs(accel) <= o.max_accel_ms2)),
            ("elevation spike", f"elevation spike (grade above {o.max_grade:g})",
             np.abs(np.diff(z)) > o.max_grade * np.abs(length) + 0.5),
        ]
    good = np.ones(len(dt), dtype=bool)
    reason = np.full(len(dt), "", dtype=object)
    counts = []
    for key, label, bad in tests:
        hit = good & bad
        if hit.any():
            counts.append(f"{int(hit.sum())} {label}")
            reason[hit] = key
        good &= ~bad
    if counts:
        notes.append(f"{int((~good).sum())} of {len(dt)} steps left out: " + ", ".join(counts))
    return good, reason


def _energy_columns(t, z, power, v, vbar, o):
    """The columns q, aero, ke, r of `Steps` and the air density of each step."""
    n = len(t)
    if o.rho_kg_m3 is not None:
        rho = np.full(n, float(o.rho_kg_m3))
    else:
        from ..atmosphere import air_density

        known = np.flatnonzero(np.isfinite(z))
        z_ref = float(z[known[0]]) if len(known) else 0.0
        rho = air_density(np.where(np.isfinite(z), z, z_ref), temperature_c=o.temperature_c, reference_m=z_ref)
    rho_step = 0.5 * (rho[1:] + rho[:-1])
    dt = np.diff(t)
    with np.errstate(invalid="ignore"):
        ke = 0.5 * (v[1:] ** 2 - v[:-1] ** 2) / o.g_ms2
        q = o.efficiency * 0.5 * (power[1:] + power[:-1]) * dt / o.g_ms2 - o.wheel_inertia_kg * ke
        aero = 0.5 * rho_step * vbar ** 3 * dt / o.g_ms2
        r = vbar * dt
    return q, aero, ke, r, rho_step


# -- windows -------------------------------------------------------------------------
def windows(steps: Steps, window_m: float) -> list[tuple[int, int]]:
    """Each run of used steps cut into windows of about `window_m` of distance (steps a..b-1)."""
    out = []
    for a, b in steps.runs:
        cum = np.concatenate([[0.0], np.cumsum(steps.r[a:b])])
        length = float(cum[-1])
        if length < 0.25 * window_m or b - a < 10:
            continue
        n = max(1, int(round(length / window_m)))
        cuts = [a] + [a + int(np.searchsorted(cum, length * k / n)) for k in range(1, n)] + [b]
        out.extend((lo, hi) for lo, hi in zip(cuts[:-1], cuts[1:]) if hi - lo >= 10)
    return out


def block(steps: Steps, a: int, b: int):
    """Centred cumulative columns ``(Q, A, K, R, Z)`` of the window of steps a..b-1 (samples a..b).

    With them the residual of virtual minus recorded elevation, after the
    window's least-squares offset, is ``(Q - c_wA A) / m - K - c_r R - Z``.
    """
    def centred(col):
        c = np.concatenate([[0.0], np.cumsum(col[a:b])])
        return c - c.mean()

    z = steps.elevation_m[a:b + 1]
    return centred(steps.q), centred(steps.aero), centred(steps.ke), centred(steps.r), z - z.mean()
