"""`Calibration`: what a fit gives, as a rider, a model, text and JSON."""
from __future__ import annotations

import math
import types
from dataclasses import dataclass, field

import numpy as np

#: How the text and the warnings call each unknown.
LABELS = {"cda_m2": "CdA", "crr": "Crr", "mass_kg": "mass / power scale", "wind_east_ms": "wind (east)",
          "wind_north_ms": "wind (north)"}
#: The textbook rider the held-out check compares with: road bike on the drops, good tyres.
TEXTBOOK_CDA_M2, TEXTBOOK_CRR = 0.32, 0.004


def label(name: str) -> str:
    return LABELS.get(name, name.replace("sector_", "headwind sector ").replace("_ms", ""))


@dataclass(frozen=True)
class Estimate:
    """One unknown: the answer with the priors, the ride alone, and the prior.

    Attributes
    ----------
    value, se : float
        With the priors: the value and its standard error.
    data_value, data_se : float
        From the ride alone: the value and its jackknife standard error
        (NaN with fewer than 3 windows).
    prior_mean, prior_sd : float or None
        The prior, None without one.
    """

    value: float
    se: float
    data_value: float
    data_se: float
    prior_mean: float | None = None
    prior_sd: float | None = None

    def to_dict(self) -> dict:
        return {k: _plain(v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class HoldOut:
    """A half of the ride predicted by the fit on the other half (a replay of it).

    Attributes
    ----------
    fit_km, predict_km : (float, float)
        The halves [km along the ride's path].
    error_pct : float
        Predicted minus recorded moving time of the predicted half, per cent
        of the recorded (negative: the model is too fast); NaN if the half
        could not be fitted.
    textbook_error_pct : float
        The same for the textbook rider (CdA 0.32, Crr 0.004, the given
        mass, no wind) under the same physics.
    cda_m2, crr, mass_kg, wind_speed_ms : float
        What the half's fit gave.
    grip : float or None
        The half's cornering grip (None: the preset's).
    message : str
        Why the half could not be fitted, or "".
    """

    fit_km: tuple
    predict_km: tuple
    error_pct: float
    textbook_error_pct: float
    cda_m2: float = float("nan")
    crr: float = float("nan")
    mass_kg: float = float("nan")
    wind_speed_ms: float = float("nan")
    grip: float | None = None
    message: str = ""

    def to_dict(self) -> dict:
        return {k: _plain(v) for k, v in self.__dict__.items()}


@dataclass(frozen=True, eq=False)
class Calibration:
    """The drag area, rolling coefficient, mass and wind fitted to a ride.

    Attributes
    ----------
    ride : str
    estimates : mapping of str to Estimate
        ``cda_m2`` [m^2], ``crr`` [-], ``mass_kg`` [kg] (mass / power-meter
        scale; absent when the mass is known exactly), ``wind_east_ms``,
        ``wind_north_ms`` [m/s] (the velocity of the air), ``sector_K_ms``.
    mass_given_kg : float
        The mass given [kg].
    correlations : mapping of str to float
        Correlations of the estimates from the ride alone, ``"a/b"``.
    drag_speed_kmh, drag_force_n, drag_force_se_n : float
        The resistive force ``1/2 rho c_wA v^2 + c_r m g`` at the ride's
        median speed of the steps used [km/h], [N]: what a ride determines
        when it cannot tell c_wA from c_r.
    rms_m : float
        RMS of virtual minus recorded elevation over the windows used [m].
    n_samples, n_windows, windows_total : int
    window_m : float
    inflation : float
        Samples per independent one (`pacing.calibrate.fit`, step 2).
    steps_total, steps_used : int
    steps_left_out : mapping of str to int
        Steps left out, by filter (`pacing.calibrate.steps.FILTERS`).
    efficiency, wheel_inertia_kg, rho_kg_m3 : float
        The physics: drivetrain efficiency, the wheels' mass equivalent [kg],
        the mean air density of the steps used [kg/m^3].
    temperature_c, rho_given_kg_m3 : float or None
        What the air density was computed from.
    wind_model : str
    wind_sectors : int
    grip : float or None
        The cornering grip mu the rider used on the ride's turns
        (`pacing.cornering.ride_grip`), which `model` replays with; None:
        the preset's.
    grip_corners : int
        The turns it was read from.
    replay_error_pct, textbook_replay_error_pct : float
        The whole ride replayed (`pacing.replay`) with the fit, and with the
        textbook rider: the in-sample error [%] (NaN without the check).
    holdout : tuple of HoldOut
    warnings : tuple of str
        Where the fit cannot be trusted as it stands: confounded unknowns,
        a prior that decides, a Crr outside the road range, a held-out
        error above 5 % (`pacing.calibrate.checks`).
    notes : tuple of str
        What was filtered and trimmed.
    """

    ride: str
    estimates: types.MappingProxyType
    mass_given_kg: float
    correlations: types.MappingProxyType
    drag_speed_kmh: float
    drag_force_n: float
    drag_force_se_n: float
    rms_m: float
    n_samples: int
    n_windows: int
    windows_total: int
    window_m: float
    inflation: float
    steps_total: int
    steps_used: int
    steps_left_out: types.MappingProxyType
    efficiency: float
    wheel_inertia_kg: float
    rho_kg_m3: float
    temperature_c: float | None
    rho_given_kg_m3: float | None
    wind_model: str
    wind_sectors: int
    grip: float | None = None
    grip_corners: int = 0
    replay_error_pct: float = float("nan")
    textbook_replay_error_pct: float = float("nan")
    holdout: tuple = field(default=())
    warnings: tuple = field(default=())
    notes: tuple = field(default=())

    # -- the values -----------------------------------------------------------------------
    def _get(self, name, attr="value", default=float("nan")) -> float:
        est = self.estimates.get(name)
        return default if est is None else getattr(est, attr)

    @property
    def cda_m2(self) -> float:
        return self._get("cda_m2")

    @property
    def crr(self) -> float:
        return self._get("crr")

    @property
    def mass_kg(self) -> float:
        """The fitted mass / (eta k) [kg], or the given mass when it is known exactly."""
        return self._get("mass_kg", default=self.mass_given_kg)

    @property
    def mass_fitted(self) -> bool:
        return "mass_kg" in self.estimates

    @property
    def cda_se_m2(self) -> float:
        return self._get("cda_m2", "se")

    @property
    def crr_se(self) -> float:
        return self._get("crr", "se")

    @property
    def mass_se_kg(self) -> float:
        return self._get("mass_kg", "se", default=0.0)

    @property
    def wind_vector_ms(self) -> tuple[float, float]:
        """The air's velocity, east and north [m/s] (0, 0 without a wind)."""
        return self._get("wind_east_ms", default=0.0), self._get("wind_north_ms", default=0.0)

    @property
    def wind_speed_ms(self) -> float:
        return float(math.hypot(*self.wind_vector_ms))

    @property
    def wind_from_deg(self) -> float:
        """Direction the fitted wind blows from [deg, clockwise from north]."""
        east, north = self.wind_vector_ms
        return float(np.degrees(np.arctan2(-east, -north)) % 360.0) if self.wind_speed_ms > 0 else 0.0

    @property
    def sector_headwinds_ms(self) -> tuple:
        return tuple(self._get(f"sector_{k + 1}_ms") for k in range(self.wind_sectors)) \
            if self.wind_model == "sectors" else ()

    # -- as a rider and a model --------------------------------------------------------------
    def rider(self, base=None, name: str | None = None):
        """A `Rider` with the fitted mass, drag area and rolling coefficient (the rest from `base`)."""
        from ..rider import resolve_rider

        base = resolve_rider(base)
        changes = {"mass_kg": self.mass_kg, "cda_m2": self.cda_m2, "crr": self.crr,
                   "name": name or f"calibrated-{self.ride.rsplit('/', 1)[-1].split('.')[0]}"}
        if self.rho_given_kg_m3 is not None:
            changes["rho_kg_m3"] = self.rho_given_kg_m3
        return base.replace(**changes)

    def model(self, preset: str = "realistic"):
        """The physics the fit was made with: `preset` with its efficiency, wheels, air density and wind,
        and the cornering grip the ride showed.

        A per-sector wind depends on the course's headings: pass
        `wind_for` to `pacing.replay.replay` for it.
        """
        from ..model import make_model

        changes = {"efficiency": self.efficiency, "wheel_inertia_kg": self.wheel_inertia_kg,
                   "air_density": "constant" if self.rho_given_kg_m3 is not None else "altitude",
                   "temperature_c": self.temperature_c}
        if self.wind_speed_ms > 0 and self.wind_model == "constant":
            changes.update(wind_speed_ms=round(self.wind_speed_ms, 6), wind_from_deg=round(self.wind_from_deg, 6))
        if self.grip is not None:
            changes["grip"] = self.grip
        return make_model(preset, **changes)

    def wind_for(self, course):
        """The fitted wind on each segment of `course`: (speed [m/s], from [deg]) per segment."""
        east, north = self.wind_vector_ms
        h = course.heading_rad
        head = -(east * np.sin(h) + north * np.cos(h))
        if self.wind_model == "sectors":
            width = 2 * np.pi / self.wind_sectors
            sector = np.floor(np.mod(h + 0.5 * width, 2 * np.pi) / width).astype(int) % self.wind_sectors
            head = head + np.asarray(self.sector_headwinds_ms)[sector]
        cross = east * np.cos(h) - north * np.sin(h)
        speed = np.hypot(head, cross)
        return speed, np.mod(np.degrees(h + np.arctan2(-cross, head)), 360.0)

    # -- text and JSON ------------------------------------------------------------------------
    def summary(self) -> dict:
        """Plain types, for JSON (NaN as None)."""
        out = {k: _plain(getattr(self, k)) for k in (
            "ride", "cda_m2", "crr", "mass_kg", "mass_fitted", "mass_given_kg", "cda_se_m2", "crr_se",
            "mass_se_kg", "wind_model", "wind_speed_ms", "wind_from_deg", "drag_speed_kmh", "drag_force_n",
            "drag_force_se_n", "rms_m", "n_samples", "n_windows", "windows_total", "window_m", "inflation",
            "steps_total", "steps_used", "efficiency", "wheel_inertia_kg", "rho_kg_m3", "temperature_c",
            "rho_given_kg_m3", "grip", "grip_corners", "replay_error_pct", "textbook_replay_error_pct")}
        out["sector_headwinds_ms"] = [_plain(v) for v in self.sector_headwinds_ms]
        out["estimates"] = {k: v.to_dict() for k, v in self.estimates.items()}
        out["correlations"] = {k: _plain(v) for k, v in self.correlations.items()}
        out["steps_left_out"] = dict(self.steps_left_out)
        out["holdout"] = [h.to_dict() for h in self.holdout]
        out["warnings"], out["notes"] = list(self.warnings), list(self.notes)
        return out

    def to_text(self) -> str:
        """The fit for a terminal: values, the ride alone, the checks, the warnings."""
        from .text import calibration_text

        return calibration_text(self)


def _plain(v):
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    if isinstance(v, (np.floating, np.integer)):
        v = v.item()
    return None if isinstance(v, float) and not math.isfinite(v) else v
