"""The least-squares fit of c_wA, c_r (and the mass) to the windows of a ride."""
from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from . import steps as _steps
from .options import CalibrationOptions
from .result import Calibration

#: Rounds of trimming (drop the worst windows, refit).
TRIM_ROUNDS = 5


class _Problem:
    """The centred windows of a ride and the residual of virtual minus recorded elevation."""

    def __init__(self, blocks, mass_kg: float, options: CalibrationOptions):
        self.blocks = blocks
        self.mass_kg = float(mass_kg)
        self.fit_mass = options.fit_mass
        self.names = ["cda_m2", "crr"] + (["mass_kg"] if self.fit_mass else [])
        bounds = [options.cda_bounds, options.crr_bounds] + ([options.mass_bounds] if self.fit_mass else [])
        self.lower, self.upper = (np.array(b, dtype=float) for b in zip(*bounds))
        margin = 1e-6 * (self.upper - self.lower)  # least_squares wants a start strictly inside
        start = [0.3, 0.005] + ([self.mass_kg] if self.fit_mass else [])
        self.start = np.clip(start, self.lower + margin, self.upper - margin)
        self.scale = np.array([0.1, 0.001] + ([10.0] if self.fit_mass else []))

    def mass(self, x) -> float:
        return x[2] if self.fit_mass else self.mass_kg

    def residual(self, x, Q, A, K, R, Z):
        return (Q - x[0] * A) / self.mass(x) - K - x[1] * R - Z

    def jacobian(self, x, Q, A, K, R, Z):
        m = self.mass(x)
        cols = [-A / m, -R] + ([-(Q - x[0] * A) / m ** 2] if self.fit_mass else [])
        return np.column_stack(cols)

    def solve(self, keep) -> np.ndarray:
        """The least-squares values over the windows `keep`."""
        from scipy.optimize import least_squares

        cols = tuple(np.concatenate([self.blocks[i][j] for i in keep]) for j in range(5))
        fit = least_squares(self.residual, self.start, jac=self.jacobian, args=cols, bounds=(self.lower, self.upper),
                            method="trf", x_scale=self.scale, xtol=1e-12, ftol=1e-12, gtol=1e-12)
        return fit.x

    def window_rms(self, i, x) -> float:
        return float(np.sqrt(np.mean(self.residual(x, *self.blocks[i]) ** 2)))

    def n_samples(self, keep) -> int:
        return int(sum(len(self.blocks[i][4]) for i in keep))


def fit_cda_crr(ride, mass_kg: float, options: CalibrationOptions | dict | None = None, **fields) -> Calibration:
    """Fit drag area and rolling coefficient to a ride by virtual elevation.

    Parameters
    ----------
    ride : pandas.DataFrame or str or Path
        Samples as from `pacing.ride.read_ride` (columns ``time_s``,
        ``distance_m``, ``elevation_m``, ``speed_ms``, ``power_w``), or a
        ride file to read.
    mass_kg : float
        Total mass of rider and bicycle [kg]; the starting value when the
        mass is fitted.
    options : CalibrationOptions or mapping, optional
        The step filters, the physics and the bounds of the fit
        (`pacing.calibrate.CalibrationOptions`); keywords change fields.

    Returns
    -------
    Calibration

    Raises
    ------
    InputError
        A bad option, a ride without the columns, or too few usable
        samples (fewer than 2 windows).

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
    opts = CalibrationOptions.make(options, **fields)
    steps = _steps.prepare(ride, mass_kg, opts)
    windows = _steps.windows(steps, opts.window_m)
    if len(windows) < 2:
        raise InputError(f"{steps.name}: only {len(windows)} window(s) of {opts.window_m:g} m of usable samples; "
                         "a fit needs at least 2")
    problem = _Problem([_steps.block(steps, a, b) for a, b in windows], mass_kg, opts)
    notes = list(steps.notes)
    keep, x = _trimmed_fit(problem, opts.trim, notes)
    se = _jackknife(problem, keep)
    notes += _bound_notes(problem, x)
    used = np.zeros(len(steps.r), dtype=bool)
    for i in keep:
        used[windows[i][0]:windows[i][1]] = True
    n_samples = problem.n_samples(keep)
    rms_m = math.sqrt(sum(problem.window_rms(i, x) ** 2 * len(problem.blocks[i][4]) for i in keep) / n_samples)
    return Calibration(
        cda_m2=float(x[0]), crr=float(x[1]), rms_m=float(rms_m), n_samples=n_samples, n_windows=len(keep),
        cda_se_m2=float(se[0]), crr_se=float(se[1]), mass_se_kg=float(se[2]) if opts.fit_mass else 0.0,
        mass_kg=float(problem.mass(x)), mass_fitted=bool(opts.fit_mass), efficiency=float(opts.efficiency),
        rho_kg_m3=float(np.mean(steps.rho[used])), window_m=float(opts.window_m), notes=tuple(notes))


def _trimmed_fit(problem: _Problem, trim: float, notes: list):
    """Fit, drop the windows far worse than the median, refit (a few rounds)."""
    keep = list(range(len(problem.blocks)))
    x = problem.solve(keep)
    for _ in range(TRIM_ROUNDS):
        rms = np.array([problem.window_rms(i, x) for i in keep])
        bad = rms > trim * np.median(rms)
        if not bad.any() or len(keep) - bad.sum() < 2:
            break
        keep = [i for i, b in zip(keep, bad) if not b]
        x = problem.solve(keep)
    if len(keep) < len(problem.blocks):
        notes.append(f"{len(problem.blocks) - len(keep)} of {len(problem.blocks)} windows dropped: "
                     f"residual RMS above {trim:g} x the median")
    return keep, x


def _jackknife(problem: _Problem, keep) -> np.ndarray:
    """Leave-one-window-out standard errors (NaN with fewer than 3 windows)."""
    if len(keep) < 3:
        return np.full(len(problem.names), np.nan)
    jack = np.array([problem.solve([j for j in keep if j != i]) for i in keep])
    k = len(keep)
    return np.sqrt((k - 1) / k * ((jack - jack.mean(axis=0)) ** 2).sum(axis=0))


def _bound_notes(problem: _Problem, x) -> list[str]:
    out = []
    for value, lo, hi, name in zip(x, problem.lower, problem.upper, problem.names):
        if min(value - lo, hi - value) <= 1e-4 * (hi - lo):
            out.append(f"{name} = {value:.6g} is at its bound [{lo:g}, {hi:g}]: not determined by this ride")
    return out


def virtual_elevation(ride, mass_kg: float, cda_m2: float, crr: float, options=None, **fields) -> np.ndarray:
    """The virtual elevation at each sample for given c_wA, c_r and mass [m].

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
