"""An independent dynamic program for the pacing problem: a bracket on the optimal time.

Test oracle for `pacing.solvers.nlp`.  It shares no code with the package:
the power balance (eq. 7), the exertion rate (eq. 11) and every root are
written out here with plain bisection.

The state is the exertion E after a segment, on the grid E = j / M,
j = 0..M.  Written in segment times (docs/model.md), a segment that goes
from exertion a to exertion b may be ridden in any time t with
``h_i(t) <= b - a``, where ``h_i(t) = t R(P_i(d_i / t))`` is the segment's
exertion increment (the relaxation of the max(0, .) floor, exact by
docs/model.md).  h_i is strictly decreasing in t (docs/model.md, "h is
decreasing"), so the fastest such time is

    tau_i(delta) = t_lo                 if delta >= h_i(t_lo)
                 = h_i^{-1}(delta)       if h_i(t_hi) <= delta < h_i(t_lo)
                 = +inf                  if delta < h_i(t_hi)

with [t_lo, t_hi] the segment times the power bounds allow.  tau_i is
non-increasing in delta.

Two dynamic programs over the grid::

    upper:  V_i(b) = min_a V_{i-1}(a) + tau_i(b - a)
    lower:  V_i(b) = min_a V_{i-1}(a) + tau_i(b - a + 1/M)

with V_0 = 0 at E = 0 and +inf elsewhere, and the answer min_b V_n(b).

Why they bracket the true optimum T* (the grid error, reasoned)
----------------------------------------------------------------
*Upper >= T*.*  Every path of the upper program is a plan of the continuous
problem: its grid exertions satisfy ``E_i >= E_{i-1} + h_i(t_i)`` and
``0 <= E_i <= 1``, so its time is one the NLP could choose.

*Lower <= T*.*  Take an optimal continuous plan (t*, E*) and round every
exertion up to the grid, ``E'_i = ceil(M E*_i) / M`` (so E'_0 = 0 and
E'_i <= 1).  Then ``E'_i - E'_{i-1} + 1/M >= E*_i - E*_{i-1} >=
h_i(t*_i)``, so the lower program may ride segment i in t*_i: its optimum
is at most T*.

So ``lower <= T* <= upper``, with no assumption on smoothness; the width
``upper - lower`` is the grid error, and it shrinks like 1/M (the lower
program gets at most n / M extra exertion in all).  The times themselves
are exact up to the bisection (relative 1e-13), far below the width.

References
----------
.. [1] ECMI Modelling Week 2009, group 10, eqs. (7)-(14).
.. [2] R. Bellman, Dynamic Programming, Princeton University Press, 1957.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The NLP's own lower speed bound (pacing.solvers.nlp.SPEED_MIN_MS), part of
#: the problem it solves; it never binds on a course a rider can climb.
SPEED_MIN_MS = 0.1


def _bisect(f, lo, hi, iterations=200):
    """Vectorised bisection for an increasing f with f(lo) <= 0 <= f(hi)."""
    lo, hi = np.array(lo, dtype=float), np.array(hi, dtype=float)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        up = f(mid) > 0
        hi = np.where(up, mid, hi)
        lo = np.where(up, lo, mid)
        if np.all(hi - lo <= 1e-15 * hi):
            break
    return 0.5 * (lo + hi)


@dataclass
class Physics:
    """Eq. (7) and eq. (11) for one rider, written out."""

    mass_kg: float
    crr: float
    cda_m2: float
    rho_kg_m3: float
    g_ms2: float
    pmax_w: float
    cp_w: float
    awc_j: float

    @classmethod
    def of(cls, rider):
        return cls(*(float(getattr(rider, k)) for k in cls.__dataclass_fields__))

    def power(self, v, grade):
        """P(v) = 1/2 rho cwA v^3 + m g (cr + s) v [W]."""
        return 0.5 * self.rho_kg_m3 * self.cda_m2 * v**3 + self.mass_kg * self.g_ms2 * (self.crr + grade) * v

    def rate(self, p):
        """R(P) = (Pm - P0)(P - P0) / (A (Pm - P)) [1/s]."""
        return (self.pmax_w - self.cp_w) * (p - self.cp_w) / (self.awc_j * (self.pmax_w - p))

    def speed(self, p, grade):
        """The speed at power p >= 0 [m/s]: the largest root of P(v) = p (0 if none is positive).

        P(v)/v is increasing, so above the point where P turns positive P is
        increasing; bracket [v0, v0 + 200] with v0 = the positive zero of P.
        """
        p, grade = np.broadcast_arrays(np.asarray(p, dtype=float), np.asarray(grade, dtype=float))
        b = self.mass_kg * self.g_ms2 * (self.crr + grade)
        a = 0.5 * self.rho_kg_m3 * self.cda_m2
        v0 = np.sqrt(np.maximum(-b / a, 0.0))
        v = _bisect(lambda v: self.power(v, grade) - p, v0, v0 + 200.0)
        return np.where(p > 0, v, v0)


class ExertionDP:
    """The bracket of the module docstring for one course and rider.

    Parameters
    ----------
    distance_m, grade : array_like
        Segments: length d_i [m] and grade s_i [-].
    rider : pacing.Rider (or anything with its fields)
    p_min_w, p_max_w : float
        Power bounds [W] (the NLP's defaults: 0 and 0.95 Pm).
    grid : int
        M, the number of exertion steps on [0, 1].
    """

    def __init__(self, distance_m, grade, rider, p_min_w=0.0, p_max_w=None, grid=2000):
        self.d = np.asarray(distance_m, dtype=float)
        self.s = np.asarray(grade, dtype=float)
        self.ph = Physics.of(rider)
        self.p_min_w = float(p_min_w)
        self.p_max_w = 0.95 * self.ph.pmax_w if p_max_w is None else float(p_max_w)
        self.M = int(grid)
        v_hi = self.ph.speed(self.p_max_w, self.s)
        v_lo = np.maximum(self.ph.speed(self.p_min_w, self.s), SPEED_MIN_MS)
        self.t_lo, self.t_hi = self.d / v_hi, self.d / v_lo
        # tau_i(k / M) for k = -M .. M + 1 (the lower program needs one more)
        self.k = np.arange(-self.M, self.M + 2)
        self.tau = self._tau(self.k / self.M)

    def h(self, t, i=slice(None)):
        """Exertion increment of segment(s) i ridden in time t [-]."""
        v = self.d[i] / t
        return t * self.ph.rate(self.ph.power(v, self.s[i]))

    def _tau(self, delta):
        """Fastest time of each segment for each allowed increment: n x len(delta)."""
        n = len(self.d)
        t_lo = np.repeat(self.t_lo[:, None], len(delta), axis=1)
        t_hi = np.repeat(self.t_hi[:, None], len(delta), axis=1)
        dd = np.repeat(self.d[:, None], len(delta), axis=1)
        ss = np.repeat(self.s[:, None], len(delta), axis=1)
        target = np.broadcast_to(delta[None, :], (n, len(delta)))

        def excess(t):  # increasing in t: target - h(t)
            v = dd / t
            return target - t * self.ph.rate(self.ph.power(v, ss))

        h_lo = self.h(self.t_lo)[:, None]
        h_hi = self.h(self.t_hi)[:, None]
        inner = _bisect(excess, t_lo, t_hi)
        return np.where(target >= h_lo, t_lo, np.where(target < h_hi, np.inf, inner))

    def _run(self, shift):
        M = self.M
        j = np.arange(M + 1)
        diff = j[:, None] - j[None, :] + shift + M  # index into self.k for b - a + shift
        value = np.full(M + 1, np.inf)
        value[0] = 0.0
        for i in range(len(self.d)):
            value = np.min(value[None, :] + self.tau[i][diff], axis=1)
        return float(np.min(value))

    def upper(self) -> float:
        """Time of the best grid plan [s]: a feasible plan, so >= T*."""
        return self._run(0)

    def lower(self) -> float:
        """Optimum with 1/M extra exertion per segment [s]: <= T*."""
        return self._run(1)

    def monotone(self) -> bool:
        """h_i is strictly decreasing on [t_lo, t_hi] (checked on a grid; tau relies on it)."""
        u = np.linspace(0.0, 1.0, 401)[:, None]
        t = self.t_lo[None, :] + u * (np.minimum(self.t_hi, 50 * self.t_lo)[None, :] - self.t_lo[None, :])
        return bool(np.all(np.diff(self.h(t), axis=0) < 0))
