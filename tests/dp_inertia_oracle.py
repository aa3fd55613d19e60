"""An independent dynamic program over (E, u) for the (t, W, q, E) program with inertia: a feasible time.

Test oracle for `pacing.solvers.nlp` with inertia, CP3 fatigue and no
wind.  It shares no code with the package: the segment's energy balance,
its time and the exertion rate are written out here.

The state at each point is the speed u (a grid of speeds, with the start
speed on it) and the exertion E (the grid j / M).  Riding segment i from u
to u' takes, with v^2 linear in distance (the NLP's step with its
kinematic inequality tight),

    t = 2 d / (u + u'),
    W = max(p_min t, (1/2 m_eff (u'^2 - u^2) + d (m g (c_r + s) + 1/2 rho c_wA (u^2 + u'^2) / 2)) / eta),

(more work than the balance needs is impossible, less is braking), which
is allowed when W / t <= p_max and u' is within the limit of the point; the
exertion becomes max(0, E + t R(W / t)), R the three-parameter rate.

The program keeps, per state, the least time to reach it with exertion at
most E, and rounds every exertion up to the grid, so each of its paths is a
plan of the NLP's program whose true exertion stays at most 1: its answer
is the time of a feasible plan, at least the NLP's optimum.  The grid error
(the speed grid restricts the plan; rounding costs exertion) shrinks as the
grids do.

References
----------
.. [1] R. Bellman, Dynamic Programming, Princeton University Press, 1957.
.. [2] ECMI Modelling Week 2009, group 10, eq. (11) (the rate).
"""
from __future__ import annotations

import numpy as np


class InertiaDP:
    """The dynamic program of the module docstring for one small course.

    Parameters
    ----------
    distance_m, grade, rho_kg_m3 : array_like
        Per segment: length [m], grade [-] (the force is m g (c_r + grade)), air density [kg/m^3].
    vmax_point_ms : array_like
        Speed limit at each of the n + 1 points [m/s] (inf: none).
    rider : anything with mass_kg, crr, cda_m2, g_ms2, pmax_w, cp_w, awc_j
    m_eff_kg, efficiency, start_speed_ms : float
    p_min_w, p_max_w : float
        Power bounds [W].
    speeds, grid : int
        Points of the speed grid (between `speed_lo_ms` and `speed_hi_ms`) and exertion steps M.
    """

    def __init__(self, distance_m, grade, rho_kg_m3, vmax_point_ms, rider, *, m_eff_kg, efficiency, start_speed_ms,
                 p_min_w, p_max_w, speeds=80, grid=400, speed_lo_ms=0.5, speed_hi_ms=20.0):
        self.d = np.asarray(distance_m, dtype=float)
        self.s = np.asarray(grade, dtype=float)
        self.rho = np.asarray(rho_kg_m3, dtype=float)
        self.vmax = np.asarray(vmax_point_ms, dtype=float)
        self.r = rider
        self.m_eff, self.eta, self.u0 = float(m_eff_kg), float(efficiency), float(start_speed_ms)
        self.p_min, self.p_max = float(p_min_w), float(p_max_w)
        self.u = np.unique(np.concatenate([np.linspace(speed_lo_ms, speed_hi_ms, speeds), [self.u0]]))
        self.M = int(grid)

    def rate(self, p):
        """R(P) = (Pm - P0)(P - P0) / (A (Pm - P)) [1/s]."""
        r = self.r
        return (r.pmax_w - r.cp_w) * (p - r.cp_w) / (r.awc_j * (r.pmax_w - p))

    def segment(self, i):
        """Time t, exertion increment h and feasibility over all (u, u') pairs of segment i."""
        r, u = self.r, self.u
        a, b = u[:, None], u[None, :]
        t = 2.0 * self.d[i] / np.maximum(a + b, 1e-12)
        force = r.mass_kg * r.g_ms2 * (r.crr + self.s[i])
        drag = 0.25 * self.rho[i] * r.cda_m2 * (a * a + b * b)
        need = (0.5 * self.m_eff * (b * b - a * a) + self.d[i] * (force + drag)) / self.eta
        work = np.maximum(need, self.p_min * t)
        power = work / t
        ok = (power <= self.p_max) & (b <= self.vmax[i + 1] * (1 + 1e-12)) & (a + b > 0)
        h = t * self.rate(np.where(ok, power, 0.0))
        return t, h, ok

    def solve(self) -> float:
        """The least time of a grid plan [s] (inf if none is feasible)."""
        K, M = len(self.u), self.M
        e = np.arange(M + 1)
        best = np.full((K, M + 1), np.inf)      # least time with exertion at most e / M, at speed u
        best[np.flatnonzero(self.u == self.u0)[0], :] = 0.0
        for i in range(len(self.d)):
            t, h, ok = self.segment(i)
            c = np.ceil(h * M - 1e-9).astype(int)  # exertion steps the segment costs, rounded up
            new = np.full((K, M + 1), np.inf)
            for j in range(K):                   # from speed u_j
                if not np.isfinite(best[j]).any():
                    continue
                src = e[None, :] - c[j][:, None]   # to reach at most e' one may start with at most e' - c
                valid = ok[j][:, None] & (src >= 0)
                src = np.clip(src, 0, M)
                cand = np.where(valid, best[j][src] + t[j][:, None], np.inf)
                new = np.minimum(new, cand)
            best = np.minimum.accumulate(new, axis=1)  # at most e: more room never hurts
        return float(np.min(best[:, M]))
