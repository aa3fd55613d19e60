"""The options of a calibration: which steps count, the physics, the bounds of the fit.

One frozen dataclass, `CalibrationOptions`, is the one home of every
default; `pacing calibrate`'s flags are derived from its fields
(`pacing.cli.args.add_options`), as every other command's are.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..constants import DRIVETRAIN_EFFICIENCY, WHEEL_MASS_EQUIVALENT_KG
from ..errors import InputError
from ..options import Options, option

SPEED_SOURCES = ("auto", "device", "distance")
WIND_MODELS = ("none", "constant", "sectors")

#: Rolling coefficient of a tyre class on a smooth hard surface [-]: casing losses as drum tests measure
#: them (race tyres 0.0025-0.0035, endurance and training tyres 0.004-0.006, wide gravel tyres 0.005-0.008).
TYRE_CRR = {"race": 0.0030, "training": 0.0045, "gravel": 0.0060}
#: Factor of the road surface on that value [-]: the "impedance" of roughness, which on rough asphalt and chip
#: seal doubles the rolling resistance a rider feels.
SURFACE_FACTOR = {"smooth": 1.0, "road": 1.3, "rough": 1.8, "gravel": 3.0}
#: Relative standard deviation of the Crr prior [-]: tyre pressure, temperature, wear and the surface within
#: its class.
CRR_PRIOR_REL_SD = 0.35


@dataclass(frozen=True)
class CalibrationOptions(Options):
    """How `pacing.calibrate.fit_cda_crr` reads a ride and fits it.

    The step filters (`min_speed_ms` ... `max_grade`) decide which steps of
    the ride the energy balance is trusted on (`pacing.calibrate.steps`);
    the physics fields are those of `pacing.model.Model.realistic`; the
    bounds keep the least squares inside physical values (a value at a
    bound is reported as not determined).
    """

    label = "calibration option"

    # -- what is fitted, and what is known before -------------------------------------
    wind: str = option("constant", "the wind as unknowns: none, one constant wind, or a constant wind plus a "
                       "headwind per heading sector", choices=WIND_MODELS)
    wind_sectors: int = option(8, "heading sectors of --wind sectors", low=2, high=36)
    wind_sd_ms: float = option(4.0, "prior spread of each component of the constant wind", unit="m/s", low=0.1,
                               high=30.0, flag="--wind-sd")
    sector_sd_ms: float = option(1.5, "prior spread of each sector's headwind about the constant wind", unit="m/s",
                                 low=0.1, high=10.0, flag="--sector-sd")
    max_wind_ms: float = option(15.0, "bound on each wind component of the fit", unit="m/s", low=1.0, high=30.0,
                                flag="")
    tyre: str = option("race", "tyre class for the Crr prior (race, training, gravel)", choices=tuple(TYRE_CRR))
    surface: str = option("road", "road surface for the Crr prior (smooth, road, rough, gravel)",
                          choices=tuple(SURFACE_FACTOR))
    crr_prior: bool = option(True, "use the Crr prior of --tyre and --surface (--no-crr-prior: the ride alone)")
    mass_sd_kg: float = option(2.0, "uncertainty of the given mass (rider, bicycle, kit, bottles)", unit="kg",
                               low=0, high=50, flag="--mass-sd")
    power_scale_sd: float = option(0.03, "uncertainty of the power meter's scale (and of the efficiency)",
                                   unit="-", low=0, high=0.5, flag="--power-scale-sd")
    fit_mass: bool = option(False, "fit the mass freely, without the prior of --mass, --mass-sd and "
                            "--power-scale-sd (what is fitted is mass / power-meter scale)")
    holdout: bool = option(True, "check the fit: fit each half of the ride, predict the other (a replay)")
    ride_grip: bool = option(True, "replay with the cornering grip the ride shows at its turns (pacing.cornering; "
                             "--no-ride-grip: the preset's 0.6)")
    max_correlation: float = option(0.9, "parameters whose estimates correlate more are called confounded",
                                    unit="-", low=0.5, high=0.999, flag="")
    window_m: float = option(1000.0, "windows of the ride, each with its own elevation offset", unit="m",
                             low=50.0, high=100_000.0, flag="--window")
    trim: float = option(3.0, "windows whose residual RMS exceeds this many times the median are dropped "
                         "(a large number keeps all)", unit="-", low=1.0, low_open=True, high=1e6)
    # -- which steps count (pacing.calibrate.steps) --------------------------------
    min_speed_ms: float = option(2.5, "slower steps are left out (stops, wobble)", unit="m/s", low=0, high=30,
                                 flag="--min-speed")
    min_power_w: float = option(20.0, "steps with less power at either end are left out (coasting, braking)",
                                unit="W", low=0, high=2000, flag="--min-power")
    max_power_w: float = option(2000.0, "steps with more power at either end are left out (spikes)", unit="W",
                                low=1, high=5000, flag="--max-power")
    max_dt_s: float | None = option(None, "longer steps are left out: pauses, lost signal (default 4 median "
                                    "steps, at least 5 s)", kind="float", unit="s", low=0, low_open=True,
                                    high=3600, flag="--max-dt")
    max_accel_ms2: float = option(2.0, "steps with a harder acceleration or braking are left out", unit="m/s^2",
                                  low=0, low_open=True, high=20, flag="--max-accel")
    max_grade: float = option(0.3, "elevation steps steeper than this (plus 0.5 m) are altimeter spikes",
                              unit="-", low=0, low_open=True, high=2)
    speed_source: str = option("auto", "the device's speed scaled to its distance (auto, when it has one), "
                               "as it is (device), or from the distance", choices=SPEED_SOURCES)
    speed_window_s: float = option(4.0, "span of the central difference of the distance", unit="s", low=0,
                                   low_open=True, high=120, flag="--speed-window")
    # -- physics ------------------------------------------------------------------
    efficiency: float = option(DRIVETRAIN_EFFICIENCY, "drivetrain efficiency (1 for a hub power meter)", unit="-",
                               low=0.5, high=1.0)
    wheel_inertia_kg: float = option(WHEEL_MASS_EQUIVALENT_KG, "wheels' moment of inertia as a mass, I / r^2",
                                     unit="kg", low=0, high=10)
    temperature_c: float | None = option(None, "air temperature at the start, for the air density (default: "
                                         "the standard atmosphere's)", kind="float", unit="deg C", low=-60,
                                         high=60, flag="--temperature")
    rho_kg_m3: float | None = option(None, "a constant air density instead of the one from altitude",
                                     kind="float", unit="kg/m^3", low=0.3, high=2.0, flag="--rho")
    g_ms2: float = option(9.81, "gravitational acceleration", unit="m/s^2", low=1, high=30, flag="")
    # -- bounds of the fit ----------------------------------------------------------
    cda_min_m2: float = option(0.05, "lowest drag area of the fit", unit="m^2", low=0.01, high=2.0, flag="")
    cda_max_m2: float = option(1.5, "highest drag area of the fit", unit="m^2", low=0.01, high=5.0, flag="")
    crr_min: float = option(0.0, "lowest rolling coefficient of the fit", unit="-", low=0, high=0.1, flag="")
    crr_max: float = option(0.05, "highest rolling coefficient of the fit", unit="-", low=0, high=0.2, flag="")
    mass_min_kg: float = option(30.0, "lowest mass of the fit", unit="kg", low=10, high=300, flag="")
    mass_max_kg: float = option(300.0, "highest mass of the fit", unit="kg", low=10, high=1000, flag="")

    def _check(self) -> None:
        for low, high in (("cda_min_m2", "cda_max_m2"), ("crr_min", "crr_max"), ("mass_min_kg", "mass_max_kg")):
            if not getattr(self, low) < getattr(self, high):
                raise InputError(f"calibration option {low} = {getattr(self, low):g} must be below "
                                 f"{high} = {getattr(self, high):g}")

    def crr_prior_mean_sd(self) -> tuple[float, float] | None:
        """Mean and standard deviation of the Crr prior, None without one."""
        if not self.crr_prior:
            return None
        mean = TYRE_CRR[self.tyre] * SURFACE_FACTOR[self.surface]
        return mean, CRR_PRIOR_REL_SD * mean

    def mass_prior_sd(self, mass_kg: float) -> float | None:
        """Standard deviation of the prior on mass / (eta k) [kg] about the given mass; None when fitted freely.

        The mass and the power meter's scale enter the balance only as
        their ratio, so their uncertainties add (in quadrature) into one.
        """
        if self.fit_mass:
            return None
        return float(mass_kg * ((self.mass_sd_kg / mass_kg) ** 2 + self.power_scale_sd ** 2) ** 0.5)

    @property
    def cda_bounds(self) -> tuple[float, float]:
        return self.cda_min_m2, self.cda_max_m2

    @property
    def crr_bounds(self) -> tuple[float, float]:
        return self.crr_min, self.crr_max

    @property
    def mass_bounds(self) -> tuple[float, float]:
        return self.mass_min_kg, self.mass_max_kg
