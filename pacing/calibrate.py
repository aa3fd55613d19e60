"""Rider calibration: drag area and rolling coefficient from a ride with power.

Robert Chung's virtual-elevation method [1]_.  Over a time step the energy
balance of rider and bicycle (Martin et al. [2]_; the package's
``P = m g (c_r + s) v + 1/2 rho c_wA v^3`` plus kinetic energy) is::

    eta P dt = m g dh + d(1/2 m_eff v^2) + 1/2 rho c_wA v^3 dt + c_r m g v dt

so the rise ``dh`` that balances the measured power at each step is::

    dh = [eta P dt - d(1/2 m_eff v^2) - 1/2 rho c_wA v^3 dt] / (m g) - c_r v dt

Summed from a start it is the *virtual elevation*: the road profile the
ride would have had if the guessed c_wA and c_r were the rider's.  With the
right values it lies on the recorded elevation; with too large a c_wA it
falls away wherever the rider is fast, with too large a c_r it falls away
in proportion to the distance ridden.  `fit_cda_crr` chooses the two (and,
on request, the mass) by least squares between the virtual and the
recorded profile.

What is fitted, and why so
--------------------------
* **Windows, each with its own offset.**  Chung's protocol rides laps of a
  loop and pins every lap to the same height.  The rides we have are road
  rides, one lap each, with barometric drift (weather moves a barometer by
  metres per hour) and winds that change with every turn of the road, so
  the profile is cut into windows of about `window_m` (default 1 km) and
  each window's virtual profile gets a free offset: an error of the energy
  balance (a gust, a brake the filters missed) then stops at the window's
  end instead of shifting everything after it.  Only an offset, no linear
  trend: a trend in distance is exactly what c_r does, so detrending would
  leave c_r undetermined; for the same reason a drift of the altimeter of
  D m/h biases c_r by about ``D / (3600 v)`` (0.0002 for 5 m/h at 7 m/s),
  whatever the window.  Longer windows hold more speed variation, which is
  what tells c_wA (``v^3``) from c_r (``v``), but fewer of them survive the
  filters whole; `docs/model.md` shows the fits at 1, 2 and 4 km.
* **Least squares, then trimmed.**  ``dh`` is linear in c_wA and c_r (and
  in 1/m), the offsets are eliminated by centring each window, and
  `scipy.optimize.least_squares` solves the small problem inside bounds.
  Windows whose residual RMS is more than `trim` times the median are then
  dropped and the fit repeated (a few rounds): these are the windows with
  braking, drafting or a gust, which least squares would otherwise let
  bend both values.
* **Kinetic energy as a difference of squares**, not ``m a v dt`` from a
  differentiated speed: it telescopes, so within a window only its end
  speeds count and speed noise is not amplified.
* **The mass.**  Only ``eta P / m``, ``c_wA / m`` and c_r enter the
  balance.  On a climb a mass too small by 10 % raises c_r by about 10 %
  of the grade (0.006 on 6 %), so the c_r of a hilly ride is only as good
  as the mass.  With ``fit_mass=True`` the mass is a third unknown: what is
  fitted is then ``m / (eta k)``, with k the power meter's scale error,
  c_r is free of both, and c_wA comes with the same factor, so that the
  fitted triple reproduces the ride's speeds from that power meter's
  watts.

Steps left out
--------------
A step (from one sample to the next) is used only when both its samples
have a time, distance, elevation, speed and power, and

* it is no longer than `max_dt_s` (default: 4 times the ride's median
  step, at least 5 s): a longer one is a pause or a lost signal;
* its mean speed is at least `min_speed_ms` (default 2.5 m/s): slower the
  power meter's noise and the wobble dominate, and zero speed is a stop;
* power is at most `max_power_w` (default 2000 W) at both ends (spikes);
* power is at least `min_power_w` (default 20 W) at both ends: a coasting
  rider is mostly descending and often braking, energy the model cannot
  see (it is one-sided: braking only ever lifts the virtual profile), and
  a power meter's "no pedalling" value is often held stale for minutes;
* the acceleration is within +-`max_accel_ms2` (default 2 m/s^2): harder
  braking than that, or a speed spike;
* the elevation changes by at most `max_grade` (default 0.3) of the step's
  length plus 0.5 m (the altimeter's jitter): more is an altimeter spike.

A left-out step ends a run of steps; a window never spans one, and runs
shorter than a quarter window are not used.

Speed: the device's speed where the ride has one, scaled so that it covers
the device's distance over the steps used (on the Slovenia ride the speed
channel is 4.5 % short of the distance, which agrees with the geodesic
length of the path within 0.2 %); otherwise the central difference of the
distance over about `speed_window_s` (default 4 s), because 1 Hz distance
steps are noisy and ``v^3`` of a noisy speed is biased upwards.  Power is
the mean of the step's two samples.  Air density is the package's
`pacing.model.air_density` at the recorded elevation (the standard
atmosphere, or `temperature_c` at the ride's start with the standard lapse
rate), unless `rho_kg_m3` is given.  Wind is not modelled; it
shows in the residual and, on average over a ride, in c_r and c_wA.

References
----------
.. [1] R. Chung, "Estimating CdA with a power meter", 2012 (the
   virtual-elevation method, also "Chung's method" or "aerolab").
.. [2] J. C. Martin, D. L. Milliken, J. E. Cobb, K. L. McFadden and
   A. R. Coggan, "Validation of a mathematical model for road cycling
   power", J. Appl. Biomech. 14, 276-291, 1998 (drivetrain efficiency
   0.976, wheels' moment of inertia 0.14 kg m^2, tyre radius 0.311 m).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .constants import DRIVETRAIN_EFFICIENCY, WHEEL_INERTIA_KG_M2, WHEEL_RADIUS_M
from .errors import InputError
from .limits import MAX_POWER_W
from .options import Options, option

#: Drivetrain efficiency of Martin et al. (1998) [-], as in `pacing.model.Model.realistic`.
EFFICIENCY = DRIVETRAIN_EFFICIENCY
#: Shortest window [m]: at least a dozen samples of a 1 Hz ride at 15 m/s.
MIN_WINDOW_M = 200.0
#: Most windows of a fit: the jackknife refits once per window, so the work grows with their square.
MAX_WINDOWS = 500

_SPEED_SOURCES = ("auto", "device", "distance")


@dataclass(frozen=True)
class CalibrationOptions(Options):
    """The numbers of a calibration (`fit_cda_crr`), each with its physical bounds.

    ``pacing calibrate`` derives its flags from the fields with one
    (``--mass``, ``--fit-mass``, ``--window``, ``--efficiency``,
    ``--temperature``, ``--rho``); the others are the step filters and the
    physics of `fit_cda_crr`.
    """

    label = "calibration option"

    mass_kg: float | None = option(None, "total mass of rider and bicycle (with --fit-mass: the start)",
                                   kind="float", unit="kg", low=10, high=300, flag="--mass")
    fit_mass: bool = option(False, "fit the mass too (what is fitted is mass / power-meter scale)")
    window_m: float = option(1000.0, "windows with their own elevation offset", unit="m", low=MIN_WINDOW_M,
                             high=100_000, flag="--window")
    efficiency: float = option(EFFICIENCY, "drivetrain efficiency; 1 for a hub power meter", unit="-", low=0.5,
                               high=1.0)
    temperature_c: float | None = option(None, "air temperature at the start, for the air density (default: "
                                         "the standard atmosphere's)", kind="float", unit="deg C", low=-60,
                                         high=60, flag="--temperature")
    rho_kg_m3: float | None = option(None, "a constant air density instead", kind="float", unit="kg/m^3",
                                     low=0.3, high=2.0, flag="--rho")
    min_speed_ms: float = option(2.5, "steps slower than this are left out", unit="m/s", low=0, high=20, flag="")
    min_power_w: float = option(20.0, "steps below this power (coasting) are left out", unit="W", low=0,
                                high=1000, flag="")
    max_dt_s: float | None = option(None, "steps longer than this are left out (default 4 median steps, "
                                    "at least 5 s)", kind="float", unit="s", low=0.1, high=3600, flag="")
    max_power_w: float = option(2000.0, "steps above this power (spikes) are left out", unit="W", low=100,
                                high=MAX_POWER_W, flag="")
    max_accel_ms2: float = option(2.0, "steps accelerating beyond +- this are left out", unit="m/s^2", low=0.1,
                                  high=20, flag="")
    max_grade: float = option(0.3, "steps whose elevation changes more than this grade are left out", unit="-",
                              low=0.01, high=1.0, flag="")
    speed_window_s: float = option(4.0, "span of the central difference of the distance", unit="s", low=0.5,
                                   high=60, flag="")
    wheel_inertia_kg_m2: float = option(WHEEL_INERTIA_KG_M2, "both wheels' moment of inertia", unit="kg m^2",
                                        low=0, high=1.0, flag="")
    wheel_radius_m: float = option(WHEEL_RADIUS_M, "tyre radius", unit="m", low=0.1, high=1.0, flag="")
    g_ms2: float = option(9.81, "gravitational acceleration", unit="m/s^2", low=1.0, high=30.0, flag="")


@dataclass(frozen=True)
class Calibration:
    """The drag area and rolling coefficient fitted to a ride.

    Attributes
    ----------
    cda_m2 : float
        Drag area c_wA [m^2].
    crr : float
        Rolling-resistance coefficient [-].
    rms_m : float
        RMS of virtual minus recorded elevation over the samples used,
        after each window's offset [m].
    n_samples : int
        Samples in the windows used.
    n_windows : int
        Windows used (after trimming).
    cda_se_m2, crr_se, mass_se_kg : float
        Jackknife standard errors over the windows (leave one window out)
        [m^2], [-], [kg]; NaN with fewer than 3 windows, ``mass_se_kg`` 0
        when the mass was given.  The samples of a window are strongly
        correlated, so this is the honest spread, not the least-squares one.
    mass_kg : float
        Total mass [kg]: the one given, or the fitted one (``fit_mass``).
    mass_fitted : bool
        Whether `mass_kg` was fitted.
    efficiency : float
        Drivetrain efficiency assumed [-].
    rho_kg_m3 : float
        Mean air density over the samples used [kg/m^3].
    window_m : float
        Window length asked for [m].
    notes : tuple of str
        What was filtered, trimmed or at a bound.
    """

    cda_m2: float
    crr: float
    rms_m: float
    n_samples: int
    n_windows: int
    cda_se_m2: float
    crr_se: float
    mass_se_kg: float
    mass_kg: float
    mass_fitted: bool
    efficiency: float
    rho_kg_m3: float
    window_m: float
    notes: tuple = field(default=())

    def summary(self) -> dict:
        """Plain types, for JSON (NaN as None)."""
        def plain(v):
            if isinstance(v, tuple):
                return list(v)
            return None if isinstance(v, float) and not math.isfinite(v) else v

        return {k: plain(v) for k, v in self.__dict__.items()}

    def to_text(self, name: str = "ride") -> str:
        """A few lines for the terminal."""
        def pm(value, se, fmt):
            return f"{value:{fmt}}" + ("" if not math.isfinite(se) else f" +- {se:{fmt}}")

        mass = (f"{pm(self.mass_kg, self.mass_se_kg, '.1f')} kg (fitted: mass / power-meter scale)"
                if self.mass_fitted else f"{self.mass_kg:.1f} kg (given)")
        lines = [
            f"ride        {name}",
            f"mass        {mass}",
            f"CdA         {pm(self.cda_m2, self.cda_se_m2, '.4f')} m^2",
            f"Crr         {pm(self.crr, self.crr_se, '.5f')}",
            f"residual    {self.rms_m:.3f} m RMS (virtual - recorded elevation), {self.n_samples} samples "
            f"in {self.n_windows} windows of {self.window_m:g} m",
            f"air         {self.rho_kg_m3:.3f} kg/m^3 (mean), drivetrain efficiency {self.efficiency:g}",
        ]
        lines += [f"note        {n}" for n in self.notes]
        return "\n".join(lines)


def virtual_elevation(ride, mass_kg: float, cda_m2: float, crr: float, **options) -> np.ndarray:
    """The virtual elevation at each sample for given c_wA, c_r and mass [m].

    Each run of usable steps (see the module doc) starts at the recorded
    elevation of its first sample; NaN at samples no step uses.  For plots
    and checks; `options` are the filter and physics options of
    `fit_cda_crr`.
    """
    steps = _prepare(ride, mass_kg, **options)
    z = steps["elevation_m"]
    out = np.full(len(z), np.nan)
    for a, b in steps["runs"]:
        dh = (steps["q"][a:b] - cda_m2 * steps["aero"][a:b]) / mass_kg - steps["ke"][a:b] - crr * steps["r"][a:b]
        out[a] = z[a]
        out[a + 1:b + 1] = z[a] + np.cumsum(dh)
    return out


def fit_cda_crr(ride, mass_kg: float, *, fit_mass: bool = False, rho_kg_m3: float | None = None,
                temperature_c: float | None = None, efficiency: float = EFFICIENCY, window_m: float = 1000.0,
                trim: float = 3.0, min_speed_ms: float = 2.5, min_power_w: float = 20.0,
                max_dt_s: float | None = None, max_power_w: float = 2000.0, max_accel_ms2: float = 2.0,
                max_grade: float = 0.3, speed_source: str = "auto", speed_window_s: float = 4.0,
                wheel_inertia_kg_m2: float = WHEEL_INERTIA_KG_M2, wheel_radius_m: float = WHEEL_RADIUS_M,
                g_ms2: float = 9.81, cda_bounds: tuple = (0.05, 1.5), crr_bounds: tuple = (0.0, 0.05),
                mass_bounds: tuple = (30.0, 300.0)) -> Calibration:
    """Fit drag area and rolling coefficient to a ride by virtual elevation.

    Parameters
    ----------
    ride : pandas.DataFrame or str or Path
        Samples as from `pacing.ride.read_ride` (columns ``time_s``,
        ``distance_m``, ``elevation_m``, ``speed_ms``, ``power_w``), or a
        ride file to read.
    mass_kg : float
        Total mass of rider and bicycle [kg]; the starting value when
        `fit_mass`.
    fit_mass : bool
        Fit the mass too (module doc: it is then ``m / (eta k)``, k the
        power meter's scale error).
    rho_kg_m3 : float, optional
        Constant air density [kg/m^3].  Default: `pacing.model.air_density`
        at each sample's recorded elevation.
    temperature_c : float, optional
        Air temperature [C] at the ride's start for that air density
        (standard lapse rate from there); default: the standard atmosphere's.
    efficiency : float
        Drivetrain efficiency [-]: the share of the recorded power that
        reaches the rear wheel (0.976 [2]_ for a crank or pedal meter; 1 for
        a hub).
    window_m : float
        Length of the windows, each with its own offset [m] (module doc);
        at least `MIN_WINDOW_M`, and at most `MAX_WINDOWS` of them.
    trim : float
        Windows whose residual RMS exceeds `trim` times the median are
        dropped and the fit repeated; ``inf`` keeps every window.
    min_speed_ms, min_power_w, max_dt_s, max_power_w, max_accel_ms2, max_grade : float
        The step filters of the module doc [m/s], [W], [s], [W], [m/s^2],
        [-]; ``min_power_w=0`` keeps coasting.
    speed_source : {"auto", "device", "distance"}
        ``"device"``: the recorded speed as it is; ``"distance"``: the
        central difference of the distance; ``"auto"`` (default): the
        recorded speed scaled to the distance when the ride has one, else
        the distance.
    speed_window_s : float
        Span of the central difference of the distance [s].
    wheel_inertia_kg_m2, wheel_radius_m : float
        Both wheels' moment of inertia [kg m^2] and the tyre radius [m]:
        the kinetic energy uses ``m_eff = m + I / r^2`` [2]_.
    g_ms2 : float
        Gravitational acceleration [m/s^2].
    cda_bounds, crr_bounds, mass_bounds : tuple of float
        Bounds of the fit [m^2], [-], [kg]; a value at a bound is named in
        `Calibration.notes`.

    Returns
    -------
    Calibration

    Raises
    ------
    InputError
        A parameter outside its bounds (`CalibrationOptions`), a ride
        without the columns, or too few usable samples (fewer than 2
        windows), or more than `MAX_WINDOWS` windows.

    References
    ----------
    .. [1] R. Chung, "Estimating CdA with a power meter", 2012.
    .. [2] J. C. Martin et al., "Validation of a mathematical model for
       road cycling power", J. Appl. Biomech. 14, 276-291, 1998.

    Examples
    --------
    >>> from pacing.ride import read_ride                          # doctest: +SKIP
    >>> fit = fit_cda_crr(read_ride("ride.tcx"), mass_kg=83.0)     # doctest: +SKIP
    >>> fit.cda_m2, fit.crr, fit.rms_m                             # doctest: +SKIP
    """
    from scipy.optimize import least_squares

    CalibrationOptions(mass_kg=mass_kg, fit_mass=fit_mass, rho_kg_m3=rho_kg_m3, temperature_c=temperature_c,
                       efficiency=efficiency, window_m=window_m, min_speed_ms=min_speed_ms, min_power_w=min_power_w,
                       max_dt_s=max_dt_s, max_power_w=max_power_w, max_accel_ms2=max_accel_ms2,
                       max_grade=max_grade, speed_window_s=speed_window_s, wheel_inertia_kg_m2=wheel_inertia_kg_m2,
                       wheel_radius_m=wheel_radius_m, g_ms2=g_ms2)  # every number within its bounds
    if mass_kg is None:
        raise InputError("calibration option mass_kg must be given (--mass)")
    if isinstance(trim, bool) or not isinstance(trim, (int, float)) or not trim > 1:
        raise InputError(f"trim must be a number above 1, got {trim!r}")
    bounds = {"cda_bounds": cda_bounds, "crr_bounds": crr_bounds, "mass_bounds": mass_bounds}
    for name, pair in bounds.items():
        try:
            lo, hi = (float(b) for b in pair)
        except (TypeError, ValueError):
            raise InputError(f"{name} must be a pair of numbers, got {pair!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
            raise InputError(f"{name} must be finite with 0 <= low < high, got {pair!r}")
    steps = _prepare(ride, mass_kg, rho_kg_m3=rho_kg_m3, temperature_c=temperature_c, efficiency=efficiency,
                     min_speed_ms=min_speed_ms, min_power_w=min_power_w, max_dt_s=max_dt_s,
                     max_power_w=max_power_w, max_accel_ms2=max_accel_ms2, max_grade=max_grade,
                     speed_source=speed_source, speed_window_s=speed_window_s,
                     wheel_inertia_kg_m2=wheel_inertia_kg_m2, wheel_radius_m=wheel_radius_m, g_ms2=g_ms2)
    notes = list(steps["notes"])
    windows = _windows(steps, window_m)
    if len(windows) < 2:
        raise InputError(f"{steps['name']}: only {len(windows)} window(s) of {window_m:g} m of usable samples; "
                         "a fit needs at least 2")
    if len(windows) > MAX_WINDOWS:
        used_m = float(sum(steps["r"][a:b].sum() for a, b in windows))
        raise InputError(f"{steps['name']}: {len(windows)} windows of {window_m:g} m, more than the "
                         f"{MAX_WINDOWS} a fit takes; choose a window of at least "
                         f"{math.ceil(used_m / MAX_WINDOWS / 100) * 100:g} m")
    blocks = [_block(steps, a, b) for a, b in windows]

    # -- unknowns: x = (c_wA, c_r[, m]); residual of the centred windows --------------
    lower = [cda_bounds[0], crr_bounds[0]] + ([mass_bounds[0]] if fit_mass else [])
    upper = [cda_bounds[1], crr_bounds[1]] + ([mass_bounds[1]] if fit_mass else [])
    margin = 1e-6 * np.subtract(upper, lower)  # least_squares wants a start strictly inside the bounds
    start = np.clip([0.3, 0.005] + ([mass_kg] if fit_mass else []), np.add(lower, margin), np.subtract(upper, margin))
    scale = [0.1, 0.001] + ([10.0] if fit_mass else [])

    def solve(keep):
        Q, A, K, R, Z = (np.concatenate([blocks[i][j] for i in keep]) for j in range(5))

        def residual(x):
            m = x[2] if fit_mass else mass_kg
            return (Q - x[0] * A) / m - K - x[1] * R - Z

        def jac(x):
            m = x[2] if fit_mass else mass_kg
            cols = [-A / m, -R] + ([-(Q - x[0] * A) / m ** 2] if fit_mass else [])
            return np.column_stack(cols)

        return least_squares(residual, start, jac=jac, bounds=(lower, upper), method="trf", x_scale=scale,
                             xtol=1e-12, ftol=1e-12, gtol=1e-12).x

    def window_rms(i, x):
        Q, A, K, R, Z = blocks[i]
        m = x[2] if fit_mass else mass_kg
        return float(np.sqrt(np.mean(((Q - x[0] * A) / m - K - x[1] * R - Z) ** 2)))

    keep = list(range(len(blocks)))
    x = solve(keep)
    for _ in range(5):  # trim: drop windows far worse than the median, refit
        rms = np.array([window_rms(i, x) for i in keep])
        bad = rms > trim * np.median(rms)
        if not bad.any() or len(keep) - bad.sum() < 2:
            break
        keep = [i for i, b in zip(keep, bad) if not b]
        x = solve(keep)
    if len(keep) < len(blocks):
        notes.append(f"{len(blocks) - len(keep)} of {len(blocks)} windows dropped: "
                     f"residual RMS above {trim:g} x the median")

    # -- post-processing: RMS, jackknife, bounds ---------------------------------------
    n_samples = int(sum(len(blocks[i][4]) for i in keep))
    rms_m = math.sqrt(sum(window_rms(i, x) ** 2 * len(blocks[i][4]) for i in keep) / n_samples)
    if len(keep) >= 3:
        jack = np.array([solve([j for j in keep if j != i]) for i in keep])
        k = len(keep)
        se = np.sqrt((k - 1) / k * ((jack - jack.mean(axis=0)) ** 2).sum(axis=0))
    else:
        se = np.full(len(x), np.nan)
    names = ["cda_m2", "crr"] + (["mass_kg"] if fit_mass else [])
    for value, lo, hi, name in zip(x, lower, upper, names):
        if min(value - lo, hi - value) <= 1e-4 * (hi - lo):
            notes.append(f"{name} = {value:.6g} is at its bound [{lo:g}, {hi:g}]: not determined by this ride")
    used = np.zeros(len(steps["r"]), dtype=bool)
    for i in keep:
        used[windows[i][0]:windows[i][1]] = True
    return Calibration(
        cda_m2=float(x[0]), crr=float(x[1]), rms_m=float(rms_m), n_samples=n_samples, n_windows=len(keep),
        cda_se_m2=float(se[0]), crr_se=float(se[1]), mass_se_kg=float(se[2]) if fit_mass else 0.0,
        mass_kg=float(x[2]) if fit_mass else float(mass_kg), mass_fitted=bool(fit_mass),
        efficiency=float(efficiency), rho_kg_m3=float(np.mean(steps["rho"][used])), window_m=float(window_m),
        notes=tuple(notes))


# -- steps, runs, windows ------------------------------------------------------------
def _block(steps, a, b):
    """Centred cumulative columns of the window of steps a..b-1 (samples a..b).

    Returns ``(Q, A, K, R, Z)``: with them the residual of virtual minus
    recorded elevation, after the window's least-squares offset, is
    ``(Q - c_wA A) / m - K - c_r R - Z`` (see `_prepare` for the columns).
    """
    def centred(col):
        c = np.concatenate([[0.0], np.cumsum(steps[col][a:b])])
        return c - c.mean()

    z = steps["elevation_m"][a:b + 1]
    return centred("q"), centred("aero"), centred("ke"), centred("r"), z - z.mean()


def _windows(steps, window_m: float):
    """Split each run of usable steps into windows of about `window_m` of distance."""
    out = []
    for a, b in steps["runs"]:
        cum = np.concatenate([[0.0], np.cumsum(steps["r"][a:b])])
        length = float(cum[-1])
        if length < 0.25 * window_m or b - a < 10:
            continue
        n = max(1, int(round(length / window_m)))
        cuts = [a] + [a + int(np.searchsorted(cum, length * k / n)) for k in range(1, n)] + [b]
        out.extend((lo, hi) for lo, hi in zip(cuts[:-1], cuts[1:]) if hi - lo >= 10)
    return out


def _ride_name(ride) -> str:
    attrs = getattr(ride, "attrs", None) or {}
    return str(attrs.get("source", "ride"))


def _column(ride, name, required=True):
    if name not in getattr(ride, "columns", ()):
        if not required:
            return None
        raise InputError(f"{_ride_name(ride)}: ride has no column {name!r}; expected "
                         "time_s, distance_m, elevation_m, speed_ms, power_w")
    try:
        return np.asarray(ride[name], dtype=float)
    except (ValueError, TypeError):
        raise InputError(f"{_ride_name(ride)}: ride column {name!r} is not numeric") from None


def _check_number(key, value, *, positive=True):
    ok = not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
    if not ok or (value <= 0 if positive else value < 0):
        raise InputError(f"{key} must be a {'positive' if positive else 'non-negative'} finite number, got {value!r}")


def _prepare(ride, mass_kg, *, rho_kg_m3=None, temperature_c=None, efficiency=EFFICIENCY, min_speed_ms=2.5,
             min_power_w=20.0, max_dt_s=None, max_power_w=2000.0, max_accel_ms2=2.0, max_grade=0.3,
             speed_source="auto", speed_window_s=4.0, wheel_inertia_kg_m2=WHEEL_INERTIA_KG_M2,
             wheel_radius_m=WHEEL_RADIUS_M, g_ms2=9.81) -> dict:
    """Per-step energy columns and the runs of usable steps.

    The rise over step k is ``(q_k - c_wA aero_k) / m - ke_k - c_r r_k`` with
    ``q = (eta P dt - J ke g) / g`` [kg m] (J = I / r^2 the wheels' mass
    equivalent), ``aero = 1/2 rho v^3 dt / g`` [kg/m], ``ke = d(v^2) / (2 g)``
    [m] and ``r = v dt`` [m], v the step's mean speed.
    """
    if isinstance(ride, (str, Path)):
        from .ride import read_ride

        ride = read_ride(ride)
    name = _ride_name(ride)
    for key, value in (("mass_kg", mass_kg), ("efficiency", efficiency), ("max_power_w", max_power_w),
                       ("max_accel_ms2", max_accel_ms2), ("max_grade", max_grade),
                       ("speed_window_s", speed_window_s), ("wheel_radius_m", wheel_radius_m), ("g_ms2", g_ms2)):
        _check_number(key, value)
    for key, value in (("min_speed_ms", min_speed_ms), ("min_power_w", min_power_w),
                       ("wheel_inertia_kg_m2", wheel_inertia_kg_m2)):
        _check_number(key, value, positive=False)
    if temperature_c is not None and (isinstance(temperature_c, bool) or not isinstance(temperature_c, (int, float))
                                      or not (math.isfinite(temperature_c) and temperature_c > -273.15)):
        raise InputError(f"temperature_c must be a finite temperature above -273.15 C, got {temperature_c!r}")
    if rho_kg_m3 is not None:
        _check_number("rho_kg_m3", rho_kg_m3)
    if max_dt_s is not None:
        _check_number("max_dt_s", max_dt_s)
    if efficiency > 1:
        raise InputError(f"efficiency must be at most 1, got {efficiency!r}")
    if speed_source not in _SPEED_SOURCES:
        raise InputError(f"unknown speed source {speed_source!r}; expected one of {', '.join(_SPEED_SOURCES)}")

    t, dist = _column(ride, "time_s"), _column(ride, "distance_m")
    z, power = _column(ride, "elevation_m"), _column(ride, "power_w")
    speed_rec = _column(ride, "speed_ms", required=False)
    n = len(t)
    if speed_rec is None:
        speed_rec = np.full(n, np.nan)
    if n < 3:
        raise InputError(f"{name}: {n} samples; a ride to calibrate from needs many more")
    if not np.isfinite(power).any():
        raise InputError(f"{name}: no power values; a ride to calibrate from needs a power meter's record")
    if not np.isfinite(t).all():
        raise InputError(f"{name}: sample {int(np.argmax(~np.isfinite(t))) + 1}: no time")
    if (np.diff(t) < 0).any():
        raise InputError(f"{name}: sample {int(np.argmax(np.diff(t) < 0)) + 2}: time runs backwards")
    notes = []

    dt = np.diff(t)
    median_dt = float(np.median(dt[dt > 0])) if (dt > 0).any() else 1.0
    if max_dt_s is None:
        max_dt_s = max(5.0, 4.0 * median_dt)

    # point speeds
    has_speed = np.isfinite(speed_rec).mean() >= 0.9
    if speed_source == "device" and not has_speed:
        raise InputError(f"{name}: speed_source 'device', but {100 * (1 - np.isfinite(speed_rec).mean()):.0f} % "
                         "of the samples have no speed")
    use_device = speed_source == "device" or (speed_source == "auto" and has_speed)
    if use_device:
        v = speed_rec.copy()
    else:
        ok = np.isfinite(dist)
        if ok.sum() < 2:
            raise InputError(f"{name}: no distance to take the speed from")
        lo = np.maximum(t - 0.5 * speed_window_s, t[0])
        hi = np.minimum(t + 0.5 * speed_window_s, t[-1])
        with np.errstate(invalid="ignore", divide="ignore"):
            v = (np.interp(hi, t[ok], dist[ok]) - np.interp(lo, t[ok], dist[ok])) / (hi - lo)
        v[~ok | ~(hi > lo)] = np.nan
        notes.append(f"speed from the distance (central difference over {speed_window_s:g} s)")
    vbar = 0.5 * (v[1:] + v[:-1])

    # step filters (each step counted under the first reason that hits it)
    finite = np.isfinite(z) & np.isfinite(power) & np.isfinite(v) & np.isfinite(dist)
    with np.errstate(invalid="ignore", divide="ignore"):
        accel = np.diff(v) / dt
        length = vbar * dt if use_device else np.diff(dist)
        spike = np.abs(np.diff(z)) > max_grade * np.abs(length) + 0.5
        reasons = [
            ("missing value", ~(finite[1:] & finite[:-1])),
            (f"pause or gap (> {max_dt_s:g} s)", ~((dt > 0) & (dt <= max_dt_s))),
            (f"slower than {min_speed_ms:g} m/s", ~(vbar >= min_speed_ms)),
            (f"power spike (above {max_power_w:g} W)", ~((power[1:] <= max_power_w) & (power[:-1] <= max_power_w))),
            (f"coasting (below {min_power_w:g} W)", ~((power[1:] >= min_power_w) & (power[:-1] >= min_power_w))),
            (f"acceleration beyond +-{max_accel_ms2:g} m/s^2", ~(np.abs(accel) <= max_accel_ms2)),
            (f"elevation spike (grade above {max_grade:g})", spike),
        ]
    good = np.ones(n - 1, dtype=bool)
    counts = []
    for label, bad in reasons:
        hit = good & bad
        if hit.any():
            counts.append(f"{int(hit.sum())} {label}")
        good &= ~bad
    if counts:
        notes.append(f"{int((~good).sum())} of {n - 1} steps left out: " + ", ".join(counts))
    if good.sum() < 10:
        raise InputError(f"{name}: only {int(good.sum())} usable steps of {n - 1} (see the filters of fit_cda_crr)")

    if use_device and speed_source == "auto":
        covered, rolled = float(np.sum(np.diff(dist)[good])), float(np.sum((vbar * dt)[good]))
        if rolled > 0 and covered > 0:
            factor = covered / rolled
            v, vbar = v * factor, vbar * factor
            notes.append(f"recorded speed scaled by {factor:.4f} to cover the recorded distance")

    # energy columns (see the docstring)
    if rho_kg_m3 is not None:
        rho = np.full(n, float(rho_kg_m3))
    else:
        from .model import air_density

        known = np.flatnonzero(np.isfinite(z))
        z_ref = float(z[known[0]]) if len(known) else 0.0
        rho = air_density(np.where(np.isfinite(z), z, z_ref), temperature_c=temperature_c, reference_m=z_ref)
    rho_step = 0.5 * (rho[1:] + rho[:-1])
    j_kg = wheel_inertia_kg_m2 / wheel_radius_m ** 2
    with np.errstate(invalid="ignore"):
        ke = 0.5 * (v[1:] ** 2 - v[:-1] ** 2) / g_ms2
        q = efficiency * 0.5 * (power[1:] + power[:-1]) * dt / g_ms2 - j_kg * ke
        aero = 0.5 * rho_step * vbar ** 3 * dt / g_ms2
        r = vbar * dt
    zero = ~good
    q[zero], aero[zero], ke[zero], r[zero] = 0.0, 0.0, 0.0, 0.0
    edges = np.diff(np.concatenate([[0], good.astype(int), [0]]))
    runs = list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))  # (first step, one past the last)
    return {"name": name, "q": q, "aero": aero, "ke": ke, "r": r, "rho": rho_step, "elevation_m": z,
            "runs": runs, "notes": notes, "good": good}
