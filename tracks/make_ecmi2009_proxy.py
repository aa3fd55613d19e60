#!/usr/bin/env python3
"""Build ``pacing/data/ecmi2009-proxy.csv`` (``tracks/ecmi2009-proxy.csv`` links to it), a stand-in for the report's course.

The 2009 report's track (its figure 1) was never published.  This script
builds a deterministic synthetic course of 1,000 segments and calibrates it
so that the report's rider (preset ``ecmi2009``) at constant 550, 435 and
300 W finishes in the report's 1:19:05, 1:29:10 and 1:49:50 (section 3).

Shape: a seeded sequence of climbs (1-3 km), flats and descents (short, with
a steepest grade of 21 %, so that speeds reach the report's "up
to 100 km/h").  Climb grades are ``alpha * g**gamma`` of a base profile
0 <= g <= 1; the course length L, the climb scale alpha and the exponent
gamma are the three unknowns fitted to the three timings with
``scipy.optimize.least_squares``.

Run from the repository root with the package installed (``make venv``):
``.venv/bin/python tracks/make_ecmi2009_proxy.py``.
The output is deterministic (seed 2009) up to the last printed digit of a
coordinate (1e-6 m: the fit's last bits can differ between runs); the test
suite checks the timings.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from pacing.course import Course
from pacing.rider import PRESETS
from pacing.simulate import simulate

SEED = 2009
N_SEGMENTS = 1000
TARGETS_S = {550.0: 1 * 3600 + 19 * 60 + 5, 435.0: 1 * 3600 + 29 * 60 + 10, 300.0: 1 * 3600 + 49 * 60 + 50}
OUT = Path(__file__).resolve().parents[1] / "pacing" / "data" / "ecmi2009-proxy.csv"


def base_grades(rng: np.random.Generator, n: int) -> np.ndarray:
    """A base grade profile on n equal segments: climbs, then steep descents."""
    grades = []
    while len(grades) < n:
        climb = int(rng.integers(20, 60))    # 1-3 km
        descent = int(rng.integers(8, 20))   # 0.4-1 km
        flat = int(rng.integers(0, 20))
        peak = rng.uniform(0.5, 1.0)
        grades += list(peak * np.sin(np.linspace(0, np.pi, climb)) ** 0.5)
        grades += list(np.zeros(flat))
        grades += list(-rng.uniform(0.55, 1.0) * np.sin(np.linspace(0, np.pi, descent)) ** 0.5)
    return np.array(grades[:n])


def build(length_m: float, alpha: float, gamma: float, g0: np.ndarray, descent_max: float = 0.21) -> Course:
    g = np.where(g0 > 0, alpha * np.abs(g0) ** gamma, descent_max * g0)
    dx = length_m / len(g)  # horizontal step
    x = np.concatenate([[0.0], np.cumsum(np.full(len(g), dx))])
    z = 200.0 + np.concatenate([[0.0], np.cumsum(g * dx)])
    z = z - z.min() + 150.0
    return Course.from_profile(x, z, name="ecmi2009-proxy")


def residuals(params, g0):
    course = build(*params, g0)
    rider = PRESETS["ecmi2009"]
    return [simulate(course, rider, p).total_time_s - t for p, t in TARGETS_S.items()]


def main() -> int:
    g0 = base_grades(np.random.default_rng(SEED), N_SEGMENTS)
    fit = least_squares(residuals, x0=[54000.0, 0.08, 1.0], args=(g0,),
                        bounds=([40000, 0.01, 0.3], [70000, 0.3, 3.0]), xtol=1e-14, ftol=1e-14)
    course = build(*fit.x, g0)
    res = residuals(fit.x, g0)
    rows = "\n".join(f"{x:.6f},{y:.1f},{z:.6f}" for x, y, z in course.points())
    OUT.write_text("x_m,y_m,z_m\n" + rows + "\n")
    print(f"L = {fit.x[0]:.1f} m, alpha = {fit.x[1]:.5f}, gamma = {fit.x[2]:.4f}")
    print("residuals [s]:", ", ".join(f"{r:+.3f}" for r in res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
