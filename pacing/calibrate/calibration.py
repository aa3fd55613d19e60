"""`fit_cda_crr`: a ride in, a `Calibration` out (the steps of the package doc)."""
from __future__ import annotations

import types

import numpy as np

from ..ride import as_ride
from . import checks
from . import steps as _steps
from .fit import Outcome, fit_steps
from .options import CalibrationOptions
from .result import Calibration, Estimate


def fit_cda_crr(ride, mass_kg: float, options: CalibrationOptions | dict | None = None, **fields) -> Calibration:
    """Fit drag area, rolling coefficient, mass / power scale and wind to a ride by virtual elevation.

    Parameters
    ----------
    ride : pandas.DataFrame or str or Path
        Samples as from `pacing.ride.read_ride` (columns ``time_s``,
        ``distance_m``, ``elevation_m``, ``speed_ms``, ``power_w``, and
        ``lat_deg``, ``lon_deg`` for the wind and the held-out check), or a
        ride file to read.
    mass_kg : float
        Total mass of rider and bicycle [kg], the mean of its prior.
    options : CalibrationOptions or mapping, optional
        Step filters, physics, priors, wind model and bounds
        (`pacing.calibrate.CalibrationOptions`); keywords change fields.

    Returns
    -------
    Calibration
        With the warnings of `pacing.calibrate.checks` and, where the ride
        has positions, the held-out check.

    Raises
    ------
    InputError
        A bad option, a ride without the columns, or too few usable samples
        (fewer than 2 windows).

    References
    ----------
    .. [1] R. Chung, "Estimating CdA with a power meter", 2012.
    .. [2] J. C. Martin et al., "Validation of a mathematical model for
       road cycling power", J. Appl. Biomech. 14, 276-291, 1998.

    Examples
    --------
    >>> fit = fit_cda_crr("ride.tcx", mass_kg=83.0, wind="constant")   # doctest: +SKIP
    >>> fit.cda_m2, fit.crr, fit.warnings                               # doctest: +SKIP
    """
    opts = CalibrationOptions.make(options, **fields)
    ride = as_ride(ride)
    steps = _steps.prepare(ride, mass_kg, opts)
    notes = list(steps.notes)
    wind = opts.wind
    if wind != "none" and steps.heading_rad is None:
        notes.append("the ride has no positions: the wind is not fitted")
        wind = "none"
    outcome = fit_steps(steps, mass_kg, opts, wind)
    notes += outcome.notes
    grip = _ride_grip(ride, opts, steps, None)
    if grip is not None:
        notes.append(grip.describe())
    calibration = _calibration(steps, outcome, mass_kg, opts, wind, notes, grip)
    holdout, in_sample = (), (float("nan"), float("nan"))
    if opts.holdout and steps.heading_rad is not None:
        holdout = checks.holdout_check(
            ride, steps, mass_kg, opts, wind, outcome,
            lambda half, span: _calibration(steps, half, mass_kg, opts, wind, [], _ride_grip(ride, opts, steps, span)))
        in_sample = checks.replay_errors(ride, calibration, mass_kg, opts)
    elif opts.holdout:
        notes.append("the ride has no positions: no held-out check (it needs a replay of the course)")
    drag = (calibration.drag_speed_kmh, calibration.drag_force_n, calibration.drag_force_se_n)
    warnings = checks.warnings_of(outcome, calibration.estimates, opts, mass_kg, drag, holdout)
    return _replace(calibration, holdout=holdout, replay_error_pct=in_sample[0],
                    textbook_replay_error_pct=in_sample[1], warnings=tuple(warnings), notes=tuple(notes))


def _ride_grip(ride, opts, steps, span_m):
    """The cornering grip of the ride (or of a span of it), None without positions or with ``ride_grip`` off."""
    from ..cornering import ride_grip
    from ..errors import InputError
    from ..pieces import cut_ride

    if not opts.ride_grip or steps.heading_rad is None:
        return None
    try:
        return ride_grip(cut_ride(ride, span_m=span_m))
    except InputError:
        return None


def _replace(calibration, **changes):
    import dataclasses

    return dataclasses.replace(calibration, **changes)


def _estimates(outcome: Outcome) -> dict:
    p = outcome.problem
    out = {}
    for k, name in enumerate(p.names):
        has = bool(np.isfinite(p.prior_sd[k]))
        out[name] = Estimate(value=float(outcome.x[k]), se=outcome.se(name), data_value=float(outcome.x_data[k]),
                             data_se=outcome.se(name, data=True),
                             prior_mean=float(p.prior_mean[k]) if has else None,
                             prior_sd=float(p.prior_sd[k]) if has else None)
    return out


def _calibration(steps, outcome: Outcome, mass_kg, opts, wind, notes, grip=None) -> Calibration:
    p = outcome.problem
    names = p.names
    pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1:] if not b.startswith("sector_")]
    used = np.zeros(len(steps.r), dtype=bool)
    for i in outcome.keep:
        used[p.windows[i][0]:p.windows[i][1]] = True
    speed, force, force_se = checks.drag_at_median_speed(outcome, steps, mass_kg)
    left = {}
    for reason in steps.reason[~steps.good]:
        left[reason] = left.get(reason, 0) + 1
    return Calibration(
        ride=steps.name, estimates=types.MappingProxyType(_estimates(outcome)), mass_given_kg=float(mass_kg),
        correlations=types.MappingProxyType({f"{a}/{b}": outcome.correlation(a, b) for a, b in pairs}),
        drag_speed_kmh=speed, drag_force_n=force, drag_force_se_n=force_se, rms_m=outcome.rms_m(),
        n_samples=p.n_samples(outcome.keep), n_windows=len(outcome.keep), windows_total=len(p.windows),
        window_m=float(opts.window_m), inflation=outcome.inflation, steps_total=int(len(steps.good)),
        steps_used=int(used.sum()), steps_left_out=types.MappingProxyType(left), efficiency=float(opts.efficiency),
        wheel_inertia_kg=float(opts.wheel_inertia_kg), rho_kg_m3=float(np.mean(steps.rho[used])),
        temperature_c=opts.temperature_c, rho_given_kg_m3=opts.rho_kg_m3, wind_model=wind,
        wind_sectors=int(opts.wind_sectors), grip=None if grip is None else grip.grip,
        grip_corners=0 if grip is None else grip.corners, notes=tuple(notes))


def virtual_elevation(ride, mass_kg: float, cda_m2: float, crr: float, options=None, **fields) -> np.ndarray:
    """The virtual elevation at each sample for given c_wA, c_r and mass, without wind [m].

    Each run of usable steps (`pacing.calibrate.steps`) starts at the
    recorded elevation of its first sample; NaN at samples no step uses.
    For plots and checks; `options` as in `fit_cda_crr`.
    """
    steps = _steps.prepare(ride, mass_kg, CalibrationOptions.make(options, **fields))
    z = steps.elevation_m
    out = np.full(len(z), np.nan)
    for a, b in steps.runs:
        dh = (steps.q[a:b] - cda_m2 * steps.aero[a:b]) / mass_kg - steps.ke[a:b] - crr * steps.r[a:b]
        out[a] = z[a]
        out[a + 1:b + 1] = z[a] + np.cumsum(dh)
    return out
