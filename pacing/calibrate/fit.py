"""The procedure of a calibration: what the ride alone says, then the ride with what is known.

1. **The ride alone.**  Every unknown free inside its bounds (only the
   sectors' spread about the constant wind is kept, since without it a
   constant wind and the sectors say the same thing twice); windows whose
   residual RMS exceeds `trim` times the median are dropped and the fit
   repeated.  Its jackknife over the windows (leave one out) gives the
   honest spread of each unknown *from the ride* and their correlations:
   the confounding the warnings report (`pacing.calibrate.checks`).
2. **The data weight.**  The samples of a window are strongly correlated,
   so the least-squares covariance ``sigma^2 (J^T J)^-1`` is too small;
   the factor ``f`` by which the jackknife variances exceed it (the median
   over the unknowns) counts how many samples make one independent one.
   The data enter the next step with weight ``1 / (sigma sqrt(f))``.
   (A jackknife of step 3 itself would understate its spread wherever a
   prior decides, because every replicate holds the same prior; its
   Gauss-Newton covariance, with the weight of step 2, does not.)
3. **The ride with the priors.**  The weighted windows and one row per
   prior (Crr from the tyre and surface, the mass with its uncertainty,
   the wind's spread): the answer, with its own jackknife.  Where the
   ride determines an unknown the prior hardly moves it; where it does
   not, the prior decides, and the warnings say so.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from . import steps as _steps
from .options import CalibrationOptions
from .problem import Problem

#: Rounds of trimming (drop the worst windows, refit).
TRIM_ROUNDS = 5
#: The jackknife leaves out one of at most this many groups of neighbouring windows (delete-a-group).
JACKKNIFE_GROUPS = 12


@dataclass(frozen=True, eq=False)
class Outcome:
    """What `fit_steps` found (the raw material of a `Calibration`)."""

    problem: Problem
    keep: list
    x: np.ndarray            # with the priors
    cov: np.ndarray          # its covariance: Gauss-Newton of the weighted problem with the priors
    x_data: np.ndarray       # the ride alone
    cov_data: np.ndarray     # its jackknife covariance
    replicates_data: np.ndarray
    weight: float
    inflation: float
    sigma_m: float
    notes: tuple

    @property
    def names(self):
        return self.problem.names

    def value(self, name, data=False) -> float:
        return float((self.x_data if data else self.x)[self.names.index(name)])

    def se(self, name, data=False) -> float:
        cov = self.cov_data if data else self.cov
        return float(np.sqrt(cov[self.names.index(name), self.names.index(name)]))

    def correlation(self, a: str, b: str) -> float:
        """Correlation of two unknowns' estimates from the ride alone (jackknife)."""
        i, j = self.names.index(a), self.names.index(b)
        denom = math.sqrt(self.cov_data[i, i] * self.cov_data[j, j])
        return float(self.cov_data[i, j] / denom) if denom > 0 else float("nan")

    def rms_m(self) -> float:
        p = self.problem
        total = sum(p.window_rms(self.x, i) ** 2 * len(p.z_centred[i]) for i in self.keep)
        return math.sqrt(total / p.n_samples(self.keep))


def fit_steps(steps, mass_kg: float, options: CalibrationOptions, wind: str, *, weight: float | None = None,
              jackknife: bool = True) -> Outcome:
    """Fit the windows of `steps` (module doc); `weight` given: skip step 2 and use it (a half of a ride)."""
    windows = _steps.windows(steps, options.window_m)
    if len(windows) < 2:
        raise InputError(f"{steps.name}: only {len(windows)} window(s) of {options.window_m:g} m of usable samples; "
                         "a fit needs at least 2")
    problem = Problem(steps, windows, mass_kg, options, wind)
    notes = []
    keep, x_data = _trimmed(problem, options.trim, notes)
    reps_data = _replicates(problem, keep, x_data, weight=1.0, prior="model") if jackknife else None
    cov_data = _jack_cov(reps_data, len(x_data))
    sigma = math.sqrt(np.mean(problem.residual(x_data, keep, 1.0, "none") ** 2))
    inflation = 1.0
    if weight is None:
        inflation = _inflation(problem, keep, x_data, sigma, cov_data)
        weight = 1.0 / (max(sigma, 1e-6) * math.sqrt(inflation))
    x = problem.solve(keep, weight=weight, prior="all", start=x_data)
    cov = problem.gauss_newton_cov(x, keep, weight, "all")
    return Outcome(problem=problem, keep=keep, x=x, cov=cov, x_data=x_data, cov_data=cov_data,
                   replicates_data=reps_data, weight=weight, inflation=inflation, sigma_m=sigma,
                   notes=tuple(notes))


def _trimmed(problem: Problem, trim: float, notes: list):
    """The ride alone: fit, drop the windows far worse than the median, refit (a few rounds)."""
    keep = list(range(len(problem.windows)))
    x = problem.solve(keep, prior="model")
    for _ in range(TRIM_ROUNDS):
        rms = np.array([problem.window_rms(x, i) for i in keep])
        bad = rms > trim * np.median(rms)
        if not bad.any() or len(keep) - bad.sum() < 2:
            break
        keep = [i for i, b in zip(keep, bad) if not b]
        x = problem.solve(keep, prior="model", start=x)
    dropped = [i for i in range(len(problem.windows)) if i not in keep]
    if dropped:
        where = ", ".join(f"km {problem.steps.path_m[problem.windows[i][0]] / 1000:.1f}" for i in dropped[:8])
        notes.append(f"{len(dropped)} of {len(problem.windows)} windows dropped (residual RMS above {trim:g} x the "
                     f"median: braking, drafting, a gust): at {where}{' ...' if len(dropped) > 8 else ''}")
    return keep, x


def _replicates(problem: Problem, keep, x, *, weight: float, prior: str):
    """The values with each group of neighbouring windows left out (None with fewer than 3 windows)."""
    if len(keep) < 3:
        return None
    groups = np.array_split(np.array(keep), min(len(keep), JACKKNIFE_GROUPS))
    return np.array([problem.solve([j for j in keep if j not in g], weight=weight, prior=prior, start=x)
                     for g in groups])


def _jack_cov(replicates, n: int | None = None) -> np.ndarray:
    """The delete-a-group jackknife covariance of `replicates` (NaN without them)."""
    if replicates is None:
        return np.full((n or 2, n or 2), np.nan)
    k = len(replicates)
    d = replicates - replicates.mean(axis=0)
    return (k - 1) / k * d.T @ d


def _inflation(problem: Problem, keep, x, sigma, cov_data) -> float:
    """How much the jackknife variances exceed the least-squares ones (median over the unknowns, at least 1)."""
    if not np.isfinite(cov_data).all():
        return 1.0
    gn = sigma ** 2 * np.diag(problem.gauss_newton_cov(x, keep, 1.0, "model"))
    ratio = np.diag(cov_data)[gn > 0] / gn[gn > 0]
    ratio = ratio[np.isfinite(ratio) & (ratio > 0)]
    return float(max(1.0, np.median(ratio))) if len(ratio) else 1.0
