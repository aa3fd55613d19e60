"""The physics a plan is computed with: the report's, or more.

`Model()` is the report's model: steady speed per segment, no wind,
constant air density, efficiency 1, the three-parameter critical-power
fatigue model, no speed limit.  `Model.realistic()` switches every
extension on (acceleration, W'bal, drivetrain efficiency, air density from
altitude, cornering limits).  `make_model` builds a model from a preset and
changes, as the CLI's ``--model realistic --wind 4@270`` does.
`segment_inputs` turns a course, rider and model into the per-segment
arrays that `simulate` and the NLP share, so both see the same physics.

The pieces live by topic: air density in `pacing.atmosphere`, wind in
`pacing.wind`, turn radii in `pacing.curvature`, forces in
`pacing.dynamics`, published constants in `pacing.constants`.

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
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .atmosphere import air_density
from .constants import DRIVETRAIN_EFFICIENCY, WHEEL_MASS_EQUIVALENT_KG
from .curvature import turn_radius_m
from .errors import InputError
from .options import Options, option
from .validate import check_array, check_number
from .wind import wind_components

FATIGUE_MODELS = ("cp3", "wbal")
AIR_DENSITY_MODELS = ("constant", "altitude")
#: Wind speeds beyond this are not riding weather [m/s] (a storm, Beaufort 10).
MAX_WIND_MS = 30.0
#: The lowest finish speed [m/s]: a rider still pedalling cannot arrive at zero speed.
MIN_FINISH_SPEED_MS = 1.0


@dataclass(frozen=True)
class Model(Options):
    """Which physics `simulate` and the solvers use.

    Parameters
    ----------
    inertia : bool
        Speed is a state at segment boundaries and each segment obeys the
        kinetic-energy balance (docs/model.md, "Acceleration").  Off: the
        report's steady speed per segment.
    wheel_inertia_kg : float
        Equivalent mass of the rotating wheels, sum of I / r^2 [kg], added
        to the mass in the kinetic energy (m_eff = m + this).
    start_speed_ms : float
        Speed at the start [m/s] with inertia on (0: standing start).
    finish_speed_ms : float or None
        With inertia, the highest speed at the finish [m/s]: a course that
        ends at a stop (a junction, traffic lights, a replayed piece of a
        ride that ends where the rider stood) is ridden braking to it.
        None: any speed.
    exact_ride : bool
        With inertia, `simulate` rides every segment by the exact solution
        of the ODE within it (`pacing.kinetics`); off, by the NLP's own
        step, and exactly only where one step is not accurate to
        `pacing.kinetics.STEP_RTOL` (a wall entered at speed, a coast to a
        stop, a standing start).  The NLP cuts its segments until
        `simulate` replays its plan either way (docs/model.md,
        "Refinement").
    efficiency : float
        Drivetrain efficiency eta in [0.5, 1]: power at the wheel is eta P.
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
        from north]; a scalar, or one value per segment (a wind file).
    grip : float or None
        Tyre-road friction coefficient mu for the cornering limit
        ``v_max = sqrt(mu g r)`` with r the radius of the x, y polyline.
    max_speed_ms : float or None
        A global speed cap [m/s] (a technical or wet descent).
    curvature_window_m : float
        Half-width of the chord used to measure the radius [m].
    name : str
    """

    label = "model field"

    inertia: bool = option(False, "acceleration: speed as a state at segment boundaries", label="Inertia")
    wheel_inertia_kg: float = option(0.0, "wheels' moment of inertia as a mass, I / r^2", unit="kg", low=0,
                                     high=10, label="Wheel inertia")
    start_speed_ms: float = option(0.0, "start speed with inertia (0: standing start)", unit="m/s", low=0,
                                   high=30, flag="--start-speed", label="Start speed")
    finish_speed_ms: float | None = option(None, "with inertia: the highest speed at the finish (a stop: 1, the "
                                           "lowest): the rider brakes to it", kind="float", unit="m/s",
                                           low=MIN_FINISH_SPEED_MS, high=30,
                                           flag="--finish-speed", label="Finish speed")
    exact_ride: bool = option(False, "with inertia: ride each segment by the exact solution of the ODE (default: "
                              "the NLP's step where it is accurate)", label="Exact ride")
    efficiency: float = option(1.0, "drivetrain efficiency (0.976 for a clean chain)", unit="-", low=0.5,
                               high=1.0, label="Drivetrain efficiency")
    fatigue: str = option("cp3", "exertion model: the report's (cp3) or Skiba's W'bal (wbal)",
                          choices=FATIGUE_MODELS, label="Fatigue model")
    air_density: str = option("constant", "air density: the rider's, or from altitude (ISA)",
                              choices=AIR_DENSITY_MODELS, label="Air density")
    temperature_c: float | None = option(None, "air temperature at the start", kind="float", unit="deg C",
                                         low=-60, high=60, flag="--temperature", label="Temperature")
    pressure_pa: float | None = option(None, "station pressure at the start", kind="float", unit="Pa",
                                       low=30_000, high=110_000, flag="--pressure", label="Pressure")
    wind_speed_ms: float | tuple = option(0.0, "wind speed", kind="any", unit="m/s", low=0, high=MAX_WIND_MS,
                                          flag="", label="Wind speed")
    wind_from_deg: float | tuple = option(0.0, "direction the wind blows from, clockwise from north", kind="any",
                                          unit="deg", low=-360, high=720, flag="", label="Wind from")
    grip: float | None = option(None, "tyre grip mu for the cornering limit sqrt(mu g r)", kind="float", unit="-",
                                low=0.05, high=2.0, label="Tyre grip")
    max_speed_ms: float | None = option(None, "a global speed cap", kind="float", unit="m/s", low=1.0,
                                        high=40.0, label="Speed cap", flag="--max-speed-kmh", cli_unit="km/h",
                                        cli_scale=1 / 3.6)
    curvature_window_m: float = option(15.0, "half-chord over which a turn's radius is measured", unit="m",
                                       low=1.0, high=200.0, flag="", label="Curvature window")
    name: str = option("report", "a label", flag="", label="Name")

    def _check(self):
        for key in ("wind_speed_ms", "wind_from_deg"):
            spec = self.specs()[key]
            value = getattr(self, key)
            if np.ndim(value) > 0:
                values = check_array(np.ravel(value), key, low=spec.low, high=spec.high)
                object.__setattr__(self, key, tuple(float(x) for x in values))
            else:
                object.__setattr__(self, key, check_number(value, f"model field {key}", low=spec.low,
                                                           high=spec.high, unit=spec.unit))

    # ---- presets ---------------------------------------------------------
    @classmethod
    def report(cls) -> "Model":
        """The 2009 report's model (the default)."""
        return cls()

    @classmethod
    def realistic(cls, **changes) -> "Model":
        """Every extension on, with published values.

        Drivetrain efficiency 0.976 and wheel inertia 0.14 kg m^2 for two
        wheels of 0.311 m radius (I / r^2 = 1.45 kg) from Martin et al. 1998
        (`pacing.constants`); a standing start; Skiba's W'bal; air density
        from altitude (ISA); tyre grip mu = 0.6 for the cornering limit (a
        cautious dry-road value for a bicycle); no wind unless given.
        """
        values = dict(inertia=True, wheel_inertia_kg=WHEEL_MASS_EQUIVALENT_KG, start_speed_ms=0.0,
                      efficiency=DRIVETRAIN_EFFICIENCY, fatigue="wbal", air_density="altitude", grip=0.6,
                      name="realistic")
        cls.check_keys(changes)
        values.update(changes)
        return cls(**values)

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
        return (self.grip is not None or self.max_speed_ms is not None
                or (self.inertia and self.finish_speed_ms is not None))

    def to_dict(self) -> dict:
        out = super().to_dict()
        for key in ("wind_speed_ms", "wind_from_deg"):
            if isinstance(out[key], tuple):
                out[key] = list(out[key])
        return out

    def describe(self) -> dict:
        """`to_dict` with per-segment wind shortened, for summaries."""
        out = self.to_dict()
        for key in ("wind_speed_ms", "wind_from_deg"):
            if isinstance(out[key], list):
                out[key] = f"per segment ({len(out[key])} values)"
        return out


#: Model presets by name (the CLI's ``--model``).
PRESETS = {"report": Model.report, "realistic": Model.realistic}


def get_model(name: str) -> Model:
    """The preset model called `name`."""
    try:
        return PRESETS[name]()
    except (KeyError, TypeError):
        raise InputError(f"unknown model preset {name!r}; expected one of {', '.join(PRESETS)}") from None


def make_model(preset: str | Model | None = "report", **changes) -> Model:
    """A model from a preset (or a `Model`) with some fields changed.

    The name becomes ``custom`` when a field of the report's model takes
    another value, so a summary never calls a changed model "report" (and
    a form that sends every field at its preset value keeps the preset's
    name).  Unknown fields are an `InputError` naming them.
    """
    base = preset if isinstance(preset, Model) else get_model("report" if preset is None else preset)
    if not changes:
        return base
    new = base.replace(**changes)
    if "name" in changes or new == base:
        return new
    return new.replace(name=base.name if base.name != "report" else "custom")


def segment_inputs(course, rider, model: Model) -> dict:
    """Per-segment (and per-point) inputs shared by `simulate` and the NLP.

    Returns
    -------
    dict
        ``distance_m``, ``grade``, ``rho_kg_m3`` (per segment),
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
    if model.inertia and model.finish_speed_ms is not None:
        vmax[-1] = min(vmax[-1], model.finish_speed_ms)
    return {"distance_m": course.distance_m, "grade": course.grade, "rho_kg_m3": rho,
            "headwind_ms": head, "crosswind_ms": cross, "vmax_point_ms": vmax,
            "vmax_segment_ms": np.minimum(vmax[:-1], vmax[1:])}
