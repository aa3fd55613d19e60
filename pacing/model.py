"""Model options beyond the report: acceleration, wind, W'bal, efficiency,
air density from altitude, and braking for a cornering speed limit.

`Model()` is the report's model: steady speed per segment, no wind,
constant air density, efficiency 1, the three-parameter critical-power
fatigue model, no speed limit.  `Model.realistic()` switches every
extension on.  `segment_inputs` turns a course, rider and model into the
per-segment arrays that `simulate` and the NLP share, so both see the same
physics.

References
----------
.. [1] J. C. Martin, D. L. Milliken, J. E. Cobb, K. L. McFadden, A. R.
   Coggan, "Validation of a mathematical model for road cycling power",
   J. Appl. Biomech. 14, 276-291, 1998 (wheel inertia, drivetrain
   efficiency 0.976, air speed).
.. [2] P. F. Skiba, S. Fulford, D. C. Clarke, A. Vanhatalo, A. M. Jones,
   "Intramuscular determinants of the ability to recover work capacity
   above critical power", Eur. J. Appl. Physiol. 115, 703-713, 2015
   (differential W'bal).
.. [3] ISO 2533:1975, Standard Atmosphere (barometric formula).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .errors import InputError

FATIGUE_MODELS = ("cp3", "wbal")
AIR_DENSITY_MODELS = ("constant", "altitude")

# International Standard Atmosphere, troposphere
R_DRY_AIR = 287.05287  # specific gas constant of dry air [J/(kg K)]
LAPSE_RATE = 0.0065    # temperature lapse rate [K/m]
ISA_T0_K = 288.15      # sea-level temperature [K]
ISA_P0_PA = 101325.0   # sea-level pressure [Pa]


@dataclass(frozen=True)
class Model:
    """Which physics `simulate` and the NLP use.

    Parameters
    ----------
    inertia : bool
        Speed is a state at segment boundaries and each segment obeys the
        kinetic-energy balance ``1/2 m_eff (u_{i+1}^2 - u_i^2) =
        (eta P_i / v_i - F(v_i) - B_i) d_i`` with the mean speed
        ``v_i = (u_i + u_{i+1}) / 2`` and ``t_i = d_i / v_i``.  Off: the
        report's steady speed per segment.
    wheel_inertia_kg : float
        Equivalent mass of the rotating wheels, sum of I / r^2 [kg], added
        to the mass in the kinetic energy (m_eff = m + this).
    start_speed_ms : float
        Speed at the start [m/s] with inertia on (0: standing start).
    efficiency : float
        Drivetrain efficiency eta in (0, 1]: power at the wheel is eta P.
    fatigue : {"cp3", "wbal"}
        The report's three-parameter critical-power exertion, or Skiba's
        differential W'bal (W' = the rider's ``awc_j``, CP = ``cp_w``).
    air_density : {"constant", "altitude"}
        The rider's ``rho_kg_m3``, or the barometric formula at each
        segment's elevation from `temperature_c` and `pressure_pa` at the
        course's start (ISA values where not given).
    temperature_c, pressure_pa : float or None
        Air temperature [deg C] and station pressure [Pa] at the start.
    wind_speed_ms, wind_from_deg : float or sequence
        Wind speed [m/s] and the direction it blows FROM [deg, clockwise
        from north]; a scalar, or one value per segment (``wind_csv``).
    grip : float or None
        Tyre-road friction coefficient mu for the cornering limit
        ``v_max = sqrt(mu g r)`` with r the radius of the x, y polyline.
    max_speed_ms : float or None
        A global speed cap [m/s] (a technical or wet descent).
    curvature_window_m : float
        Half-width of the chord used to measure the radius [m].
    name : str
    """

    inertia: bool = False
    wheel_inertia_kg: float = 0.0
    start_speed_ms: float = 0.0
    efficiency: float = 1.0
    fatigue: str = "cp3"
    air_density: str = "constant"
    temperature_c: float | None = None
    pressure_pa: float | None = None
    wind_speed_ms: float | tuple = 0.0
    wind_from_deg: float | tuple = 0.0
    grip: float | None = None
    max_speed_ms: float | None = None
    curvature_window_m: float = 15.0
    name: str = "report"

    def __post_init__(self):
        for key in ("wind_speed_ms", "wind_from_deg"):
            value = getattr(self, key)
            if np.ndim(value) > 0:
                object.__setattr__(self, key, tuple(float(x) for x in np.ravel(value)))
        if self.fatigue not in FATIGUE_MODELS:
            raise InputError(f"unknown fatigue model {self.fatigue!r}; expected one of {', '.join(FATIGUE_MODELS)}")
        if self.air_density not in AIR_DENSITY_MODELS:
            raise InputError(f"unknown air density model {self.air_density!r}; "
                             f"expected one of {', '.join(AIR_DENSITY_MODELS)}")
        if not 0 < self.efficiency <= 1:
            raise InputError(f"efficiency must be in (0, 1], got {self.efficiency!r}")
        if self.wheel_inertia_kg < 0 or not math.isfinite(self.wheel_inertia_kg):
            raise InputError(f"wheel_inertia_kg must be non-negative, got {self.wheel_inertia_kg!r}")
        if self.start_speed_ms < 0 or not math.isfinite(self.start_speed_ms):
            raise InputError(f"start speed must be non-negative, got {self.start_speed_ms!r}")
        if self.grip is not None and not self.grip > 0:
            raise InputError(f"grip must be positive, got {self.grip!r}")
        if self.max_speed_ms is not None and not self.max_speed_ms > 0:
            raise InputError(f"max speed must be positive, got {self.max_speed_ms!r}")
        if self.temperature_c is not None and not -80 < self.temperature_c < 60:
            raise InputError(f"temperature {self.temperature_c!r} deg C is outside -80..60")
        if self.pressure_pa is not None and not 30_000 < self.pressure_pa < 110_000:
            raise InputError(f"pressure {self.pressure_pa!r} Pa is outside 30,000..110,000")
        speeds = np.atleast_1d(self.wind_speed_ms)
        if not np.all(np.isfinite(speeds)) or np.any(speeds < 0) or not np.all(np.isfinite(self.wind_from_deg)):
            raise InputError("wind speed must be finite and non-negative and its direction finite")

    # ---- presets ---------------------------------------------------------
    @classmethod
    def report(cls) -> "Model":
        """The 2009 report's model (the default)."""
        return cls()

    @classmethod
    def realistic(cls, **changes) -> "Model":
        """Every extension on, with published values.

        Drivetrain efficiency 0.976 and wheel inertia 0.14 kg m^2 for two
        wheels of 0.311 m radius (I / r^2 = 1.45 kg) from Martin et al. 1998;
        a standing start; Skiba's W'bal; air density from altitude (ISA);
        tyre grip mu = 0.6 for the cornering limit (a cautious dry-road
        value for a bicycle); no wind unless given.
        """
        values = dict(inertia=True, wheel_inertia_kg=0.14 / 0.311**2, start_speed_ms=0.0, efficiency=0.976,
                      fatigue="wbal", air_density="altitude", grip=0.6, name="realistic")
        values.update(changes)
        return cls(**values)

    def replace(self, **changes) -> "Model":
        return dataclasses.replace(self, **changes)

    @property
    def is_report(self) -> bool:
        """True when every option is the report's (the convex, certified case)."""
        return (not self.inertia and self.efficiency == 1.0 and self.fatigue == "cp3"
                and self.air_density == "constant" and not self.has_wind and not self.has_speed_limit)

    @property
    def has_wind(self) -> bool:
        return bool(np.any(np.atleast_1d(self.wind_speed_ms) > 0))

    @property
    def has_speed_limit(self) -> bool:
        return self.grip is not None or self.max_speed_ms is not None

    def to_dict(self) -> dict:
        out = dataclasses.asdict(self)
        for key in ("wind_speed_ms", "wind_from_deg"):
            if isinstance(out[key], tuple):
                out[key] = f"per segment ({len(out[key])} values)"
        return out


PRESETS = {"report": Model.report, "realistic": Model.realistic}


def get_model(name: str) -> Model:
    try:
        return PRESETS[name]()
    except KeyError:
        raise InputError(f"unknown model preset {name!r}; expected one of {', '.join(PRESETS)}") from None


def air_density(elevation_m, *, temperature_c=None, pressure_pa=None, reference_m=0.0):
    """Air density [kg/m^3] at `elevation_m` by the barometric formula.

    Temperature [deg C] and pressure [Pa] are given at `reference_m` [m];
    where absent, the International Standard Atmosphere's values there.
    Dry air, troposphere (linear lapse rate 6.5 K/km).
    """
    g0, molar = 9.80665, 0.0289644
    exponent = g0 * molar / (8.31446 * LAPSE_RATE)
    t_ref = ISA_T0_K - LAPSE_RATE * reference_m if temperature_c is None else temperature_c + 273.15
    p_ref = ISA_P0_PA * (1 - LAPSE_RATE * reference_m / ISA_T0_K) ** exponent if pressure_pa is None else pressure_pa
    t = t_ref - LAPSE_RATE * (np.asarray(elevation_m, dtype=float) - reference_m)
    p = p_ref * (t / t_ref) ** exponent
    return p / (R_DRY_AIR * t)


def wind_components(heading_rad, wind_speed_ms, wind_from_deg):
    """Headwind and crosswind [m/s] on segments with `heading_rad` (clockwise from north).

    The headwind is the wind's component against the direction of travel,
    ``W cos(from - heading)``; the crosswind the component across it.
    """
    rel = np.deg2rad(np.asarray(wind_from_deg, dtype=float)) - np.asarray(heading_rad, dtype=float)
    w = np.asarray(wind_speed_ms, dtype=float)
    return w * np.cos(rel), w * np.sin(rel)


def turn_radius_m(course, window_m: float = 15.0) -> np.ndarray:
    """Radius of the x, y polyline at each point [m] (inf on a straight).

    The circumradius of the points `window_m` before and after each point
    along the horizontal distance, so that the radius does not depend on the
    point spacing.  The end points get the radius of their neighbours.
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


def segment_inputs(course, rider, model: Model) -> dict:
    """Per-segment (and per-point) inputs shared by `simulate` and the NLP.

    Returns
    -------
    dict
        ``distance_m``, ``slope``, ``rho_kg_m3`` (per segment),
        ``headwind_ms``, ``crosswind_ms`` (per segment), ``vmax_point_ms``
        (n + 1 points, inf where unlimited), ``vmax_segment_ms`` (n).
    """
    n = course.n_segments
    mid_z = 0.5 * (course.z_m[:-1] + course.z_m[1:])
    if model.air_density == "altitude":
        rho = air_density(mid_z, temperature_c=model.temperature_c, pressure_pa=model.pressure_pa,
                          reference_m=float(course.z_m[0]))
    else:
        rho = np.full(n, rider.rho_kg_m3)
    speed, direction = (np.broadcast_to(np.asarray(v, dtype=float), (n,)) if np.ndim(v) == 0 else np.asarray(v)
                        for v in (model.wind_speed_ms, model.wind_from_deg))
    if speed.shape != (n,) or direction.shape != (n,):
        raise InputError(f"wind has {speed.size} values but the course {course.name!r} has {n} segments")
    head, cross = wind_components(course.heading_rad, speed, direction)
    vmax = np.full(n + 1, np.inf)
    if model.grip is not None:
        vmax = np.sqrt(model.grip * rider.g_ms2 * turn_radius_m(course, model.curvature_window_m))
    if model.max_speed_ms is not None:
        vmax = np.minimum(vmax, model.max_speed_ms)
    return {"distance_m": course.distance_m, "slope": course.slope, "rho_kg_m3": rho,
            "headwind_ms": head, "crosswind_ms": cross, "vmax_point_ms": vmax,
            "vmax_segment_ms": np.minimum(vmax[:-1], vmax[1:])}


def read_wind_csv(path, n_segments: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-segment wind from a CSV with header ``wind_speed_ms,wind_from_deg``."""
    import csv
    from pathlib import Path

    path = Path(path)
    try:
        rows = [r for r in csv.reader(path.read_text(encoding="utf-8-sig").splitlines()) if r]
    except FileNotFoundError:
        raise InputError(f"{path}: wind file not found") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a UTF-8 text wind file") from None
    if not rows or [h.strip() for h in rows[0]] != ["wind_speed_ms", "wind_from_deg"]:
        raise InputError(f"{path}: row 1: expected the header 'wind_speed_ms,wind_from_deg'")
    values = []
    for i, row in enumerate(rows[1:], start=2):
        try:
            w, d = (float(c) for c in row)
        except ValueError:
            raise InputError(f"{path}: row {i}: expected two numbers, got {','.join(row)!r}") from None
        if not (math.isfinite(w) and math.isfinite(d)) or w < 0:
            raise InputError(f"{path}: row {i}: wind speed must be finite and >= 0, direction finite")
        values.append((w, d))
    if len(values) != n_segments:
        raise InputError(f"{path}: {len(values)} rows of wind for a course of {n_segments} segments")
    arr = np.array(values)
    return arr[:, 0], arr[:, 1]
