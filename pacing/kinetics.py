"""One segment ridden at constant power: the exact solution within the segment.

On a segment of length d [m] with constant power P [W], the kinetic-energy
balance of the extended model (`pacing.dynamics`) is the ODE in distance

    m_eff v dv/dx = eta P / v - f - D(v),      v(0) = u_0,

with f = m g (c_r + s) + B the force that does not depend on speed (B a
brake force [N]) and D(v) the drag.  `SegmentRide` returns the exit speed
u_1 = v(d) and the time t = int_0^d dx / v:

* **No wind** (D = k v^2, k = 1/2 rho c_wA): separable,
  ``dx = m_eff v^2 dv / c(v)`` and ``dt = m_eff v dv / c(v)`` with the
  cubic ``c(v) = p - f v - k v^3`` (p = eta P).  For p > 0, c has one
  positive root r (the steady speed); with the other two roots in the
  quadratic factor, partial fractions give x(v) and t(v) in closed form
  (logarithms and an arctangent), and ``x(u_1) = d`` is solved by Newton's
  method in ``z = ln|u_1 - r|``, in which it is smooth however close the
  speed comes to r.  At p = 0 the ODE is linear in q = v^2:
  ``q(x) = -f/k + (q_0 + f/k) exp(-2 k x / m_eff)``.
* **Wind** (D with the crosswind, `pacing.dynamics.drag_force`): no closed
  form; steps of the NLP's own scheme (`SegmentRide.step`), halved where
  one step and two half steps disagree by more than `STEP_RTOL`.

Both are exact up to rounding (respectively the tolerance), whatever the
segment length: a rider entering a wall at speed slows within it to the
climbing speed, a rider coasting at 0 W rolls on as long as momentum (or
gravity, or a tailwind) carries, and stops where it does not (`Standstill`).

References
----------
.. [1] J. C. Martin et al., "Validation of a mathematical model for road
   cycling power", J. Appl. Biomech. 14, 276-291, 1998 (the balance).
.. [2] M. Abramowitz, I. A. Stegun, Handbook of Mathematical Functions,
   1964, 3.3.20-3.3.21 (integrals of rational functions).
"""
from __future__ import annotations

import math

import numpy as np

from .dynamics import AIR_SPEED_FLOOR_MS

#: The NLP's one step is not a ride where it passes the steady speed by more than this share of it [-].
STEP_OVERSHOOT = 0.2
#: Relative error of one panel of the windy quadrature (Gauss-Kronrod 7-15) [-].
PANEL_RTOL = 1e-10
#: Below this speed [m/s] the rider has come to a standstill.
STANDSTILL_MS = 1e-3


class Standstill(Exception):
    """The rider stops `x_m` [m] into the segment."""

    def __init__(self, x_m: float):
        super().__init__(x_m)
        self.x_m = x_m


def steady_root(k: float, f: float, p: float) -> float:
    """The positive root r of ``k r^3 + f r - p = 0`` for k, p > 0 [m/s] (trigonometric form, then Newton)."""
    a, q = f / k, p / k
    if a > 0:
        s = math.sqrt(a / 3.0)
        r = 2.0 * s * math.sinh(math.asinh(q / (2.0 * s**3)) / 3.0)
    elif a < 0:
        s = math.sqrt(-a / 3.0)
        c = q / (2.0 * s**3)
        r = 2.0 * s * (math.cosh(math.acosh(c) / 3.0) if c > 1.0 else math.cos(math.acos(c) / 3.0))
    else:
        r = q ** (1.0 / 3.0)
    for _ in range(4):
        slope = 3.0 * r * r + a
        if slope <= 0.0:
            break
        step = ((r * r + a) * r - q) / slope
        r -= step
        if abs(step) <= 1e-16 * r:
            break
    return r


def coast(u0: float, d: float, m: float, f: float, k: float) -> tuple[float, float]:
    """Exit speed [m/s] and time [s] at 0 W without wind; `Standstill` where the rider stops."""
    a, g, q0 = -f / k, 2.0 * k / m, u0 * u0
    q1 = a + (q0 - a) * math.exp(-g * d)
    if q1 <= (STANDSTILL_MS * STANDSTILL_MS if a <= 0 else 0.0):
        x_stop = math.log((q0 - a) / (STANDSTILL_MS**2 - a)) / g if a < 0 and q0 > STANDSTILL_MS**2 else 0.0
        raise Standstill(x_stop)
    u1 = math.sqrt(q1)
    # t = int dx / sqrt(q(x)); with y = sqrt(q): dt = -2 dy / (g (y^2 - a))
    if a > 0:
        ra = math.sqrt(a)
        if abs(u0 - ra) <= 1e-15 * ra:
            return u1, d / ra
        t = (math.log(abs((u0 - ra) / (u0 + ra))) - math.log(abs((u1 - ra) / (u1 + ra)))) / (g * ra)
    elif a < 0:
        ra = math.sqrt(-a)
        t = 2.0 / (g * ra) * math.atan(ra * (u0 - u1) / (ra * ra + u0 * u1))
    else:
        t = 2.0 / (g * u0) * math.expm1(0.5 * g * d)
    return u1, t


def ride_calm(u0: float, d: float, m: float, p: float, f: float, k: float) -> tuple[float, float]:
    """Exit speed [m/s] and time [s] at constant work rate p = eta P > 0 without wind (closed form)."""
    r = steady_root(k, f, p)
    if abs(u0 - r) <= 1e-15 * r:
        return r, d / r
    # c(v) = -k (v - r)(v^2 + r v + e), e = r^2 + f/k; Q = 3 r^2 + f/k = -c'(r)/k > 0
    e = r * r + f / k
    big_q = 3.0 * r * r + f / k
    alpha = r * r / big_q                  # v^2 / ((v - r)(v^2 + r v + e)) = alpha/(v - r) + (beta v + gamma)/(...)
    beta, gamma = 1.0 - alpha, r * (1.0 - 2.0 * alpha)
    a_t, b_t, g_t = r / big_q, -r / big_q, e / big_q   # the same for v / (...), the time
    delta = e - 0.25 * r * r               # v^2 + r v + e = (v + r/2)^2 + delta, > 0 for v >= 0
    y0 = u0 + 0.5 * r
    n0 = u0 * u0 + r * u0 + e
    sign = 1.0 if u0 > r else -1.0
    z0 = math.log(abs(u0 - r))

    def smooth(v):
        """ln((v^2 + r v + e) / n0) and int_{u0}^{v} dw / ((w + r/2)^2 + delta)."""
        log_ratio = math.log1p((v - u0) * (v + u0 + r) / n0)
        yv = v + 0.5 * r
        if delta > 0:
            sd = math.sqrt(delta)
            arc = math.atan(sd * (v - u0) / (delta + yv * y0)) / sd
        elif delta < 0:
            sg = math.sqrt(-delta)
            arc = math.log1p(2.0 * sg * (v - u0) / ((yv + sg) * (y0 - sg))) / (2.0 * sg)
        else:
            arc = (v - u0) / (yv * y0)
        return log_ratio, arc

    # x(v) = -(m / k) [alpha (z - z0) + beta/2 log_ratio + (gamma - beta r / 2) arc]; solve x = d:
    # G(z) = alpha (z - z0) + S(v(z)) - target = 0 with target = -k d / m and dG/dz = v^2 / (v^2 + r v + e)
    target = -k * d / m

    def big_g(z):
        v = r + sign * math.exp(z)
        log_ratio, arc = smooth(v)
        return alpha * (z - z0) + 0.5 * beta * log_ratio + (gamma - 0.5 * beta * r) * arc - target, v

    def time(z, log_ratio, arc):
        return -(m / k) * (a_t * (z - z0) + 0.5 * b_t * log_ratio + (g_t - 0.5 * b_t * r) * arc)

    # where the speed is r to rounding, G is linear in z: its root there
    far_log, far_arc = smooth(r)
    z_far = z0 + (target - 0.5 * beta * far_log - (gamma - 0.5 * beta * r) * far_arc) / alpha
    lo, hi = min(z_far, z0) - 40.0, z0
    if z_far <= math.log(1e-17 * r) or big_g(lo)[0] >= 0.0:
        z = min(z_far, z0)
        return r, time(z, far_log, far_arc)
    # first guess: an explicit Euler step in q = v^2, inside the bracket
    q_e = u0 * u0 + 2.0 * d / m * (p / (u0 if u0 > 0 else r) - f - k * u0 * u0)
    gap = (math.sqrt(max(q_e, 0.0)) - r) * sign
    z = min(max(math.log(gap) if gap > 0 else z0 + target / alpha, lo), hi)

    def newton(z):  # G and its Newton step (dG/dz = v^2 / (v^2 + r v + e))
        g, v = big_g(z)
        return g, (-g * (v * v + r * v + e) / (v * v) if v > 0 else -math.inf)

    z = bracketed_newton(newton, z, lo, hi, increasing=True)
    v = r + sign * math.exp(z)
    return v, time(z, *smooth(v))


# Gauss-Kronrod 7-15 on [-1, 1]: the 15 Kronrod nodes, their weights, and the weights of the
# 7 Gauss nodes among them (every other node, from the second); Piessens et al., QUADPACK, 1983.
_GK_X = np.array([0.991455371120812639, 0.949107912342758525, 0.864864423359769073, 0.741531185599394440,
                  0.586087235467691130, 0.405845151377397167, 0.207784955007898468, 0.0])
_GK_W = np.array([0.022935322010529225, 0.063092092629978553, 0.104790010322250184, 0.140653259715525919,
                  0.169004726639267903, 0.190350578064785410, 0.204432940075298892, 0.209482141084727828])
_G_W = np.array([0.129484966168869693, 0.279705391489276668, 0.381830050505118945, 0.417959183673469388])
_NODES = np.concatenate([-_GK_X[:-1], _GK_X[::-1]])          # ascending, 15 nodes
_WK = np.concatenate([_GK_W[:-1], _GK_W[::-1]])
_WG = np.zeros(15)
_WG[1::2] = np.concatenate([_G_W, _G_W[-2::-1]])


def _panel(fun, lo, hi):
    """Gauss-Kronrod 7-15 of the vector function `fun` over [lo, hi]: (Kronrod sums, error estimate)."""
    half, mid = 0.5 * (hi - lo), 0.5 * (hi + lo)
    values = fun(mid + half * _NODES)                         # shape (k, 15)
    kronrod = half * values @ _WK
    gauss = half * values @ _WG
    return kronrod, np.abs(kronrod - gauss)


def steady_speed_windy(p: float, f: float, k: float, wh: float, wc: float):
    """The steady speed [m/s] with wind: the positive root of ``p = (f + D(r)) r``; None if there is none.

    For p > 0 it is unique (c(0) = p > 0, and where f + D > 0 the product
    (f + D(v)) v increases); at p = 0 it is where f + D(r) = 0 (a descent
    or a tailwind that pushes).
    """
    sig2 = wc * wc + AIR_SPEED_FLOOR_MS**2

    def resist(w):  # (f + D(w), its derivative)
        a = w + wh
        s = math.sqrt(a * a + sig2)
        return f + k * s * a, k * (2.0 * a * a + sig2) / s

    if p <= 0.0 and resist(0.0)[0] >= 0.0:
        return None

    def c(w):  # the excess power and its derivative
        fw, dfw = resist(w)
        return (p - fw * w, -fw - dfw * w) if p > 0.0 else (-fw, -dfw)

    lo, hi = 0.0, 1.0
    while c(hi)[0] > 0.0:
        lo, hi = hi, 2.0 * hi

    def newton(w):  # c decreases through its root; no Newton step where it does not
        value, slope = c(w)
        return value, (-value / slope if slope < 0.0 else math.nan)

    return bracketed_newton(newton, hi, lo, hi, increasing=False)


def bracketed_newton(fun, x: float, lo: float, hi: float, increasing: bool, rtol: float = 1e-15,
                     max_iter: int = 200) -> float:
    """The root of a monotone scalar function in [lo, hi] by Newton's method, safeguarded by bisection.

    ``fun(x)`` returns (value, Newton step); a step that leaves the bracket
    (or is nan) is replaced by bisection.  `increasing` says on which side
    of the root the value is positive.  Stops when the step or the bracket
    is below ``rtol max(1, |x|)``.
    """
    for _ in range(max_iter):
        value, step = fun(x)
        if (value > 0.0) == increasing:
            hi = x
        else:
            lo = x
        tol = rtol * max(1.0, abs(x))
        if abs(step) <= tol:
            return x + step
        new = x + step
        if not lo < new < hi:  # also for a nan step
            new = 0.5 * (lo + hi)
            if hi - lo <= tol:
                return new
        x = new
    return x


def ride_windy(u0: float, d: float, m: float, p: float, f: float, k: float, wh: float, wc: float):
    """Exit speed [m/s] and time [s] at work rate p >= 0 with the drag ``k |v_a| (v + wh)`` of a wind.

    The ODE ``m v^2 dv/dx = c(v)``, ``c(v) = p - (f + D(v)) v``, is a
    quadrature in v.  Where c has a positive root r (the steady speed),
    in ``z = ln|v - r|`` it reads ``dx/dz = -m v^2 / psi(v)`` and
    ``dt/dz = -m v / psi(v)`` with ``psi(v) = c(v) / (r - v) > 0``, smooth
    and bounded however close v comes to r; otherwise (no power, nothing
    pushing) the rider slows to a stop and x, t are quadratures in v.
    Panels of Gauss-Kronrod 7-15, halved where their two rules disagree
    (`PANEL_RTOL`), accumulate x until it reaches d.
    """
    sig2 = wc * wc + AIR_SPEED_FLOOR_MS**2

    def force(w):  # f + D(w), for floats or arrays
        a = w + wh
        return f + k * np.sqrt(a * a + sig2) * a

    def c(w):
        a = w + wh
        s = math.sqrt(a * a + sig2)
        dd = k * (2.0 * a * a + sig2) / s
        return p - (f + k * s * a) * w, -(f + k * s * a) - dd * w, -2.0 * dd - k * a * (2.0 * a * a + 3.0 * sig2) / s**3 * w

    if p <= 0.0 and force(0.0) >= 0.0:  # nothing pushes: the rider slows to a stop
        return _coast_to_stop(u0, d, m, force)
    r = steady_speed_windy(p, f, k, wh, wc)
    if abs(u0 - r) <= 1e-15 * r:
        return r, d / r
    _, c1, c2 = c(r)
    sign = 1.0 if u0 > r else -1.0
    z0 = math.log(abs(u0 - r))

    def integrands(z):
        gap = np.exp(z)
        v = r + sign * gap
        psi = np.where(gap < 1e-4 * r, -c1 - 0.5 * c2 * (sign * gap),
                       (p - force(v) * v) / np.where(gap < 1e-4 * r, 1.0, -sign * gap))
        return np.array([m * v * v / psi, m * v / psi])

    return _accumulate(integrands, z0, -1.0, d, lambda z: r + sign * math.exp(z),
                       stop=lambda z: z <= math.log(1e-16 * r), rest=lambda x: (d - x) / r, width=1.0)


def _accumulate(integrands, start, direction, d, speed, stop, rest, width):
    """Integrate (dx, dt) from `start` in `direction` by Gauss-Kronrod panels until x reaches d.

    `integrands(s)` gives the two rates at the nodes s; `speed(s)` the speed
    there; `stop(s)` is true where the rest is covered at once, in time
    `rest(x)`.  Returns (speed, time); None where x never reaches d.
    """
    x = t = 0.0
    s_from = start
    for _ in range(100_000):
        if stop(s_from):
            return (speed(s_from), t + rest(x)) if rest is not None else None
        lo, hi = sorted((s_from, s_from + direction * width))
        sums, err = _panel(integrands, lo, hi)
        if not (err[0] <= PANEL_RTOL * abs(sums[0])) and width > 1e-12:
            width *= 0.5
            continue
        if x + sums[0] >= d:  # the exit lies in this panel: Newton on its far end
            s = s_from + direction * width * (d - x) / sums[0]
            for _ in range(50):
                part, _ = _panel(integrands, *sorted((s_from, s)))
                rate = integrands(np.array([s]))[0, 0]
                step = -direction * (x + part[0] - d) / rate
                s = min(max(s + step, lo), hi)
                if abs(step) <= 1e-15 * max(1.0, abs(s)):
                    break
            part, _ = _panel(integrands, *sorted((s_from, s)))
            return speed(s), t + part[1]
        x, t = x + sums[0], t + sums[1]
        s_from, width = s_from + direction * width, 2.0 * width
    raise RuntimeError("ride_windy: the quadrature did not converge")


def _coast_to_stop(u0, d, m, force):
    """At 0 W with nothing pushing: ``dx = m v dv / (f + D(v))`` down from u0; `Standstill` before d."""
    def integrands(v):
        fv = force(v)
        return np.array([m * v / fv, m / fv])

    out = _accumulate(integrands, u0, -1.0, d, speed=lambda v: v, stop=lambda v: v <= STANDSTILL_MS, rest=None,
                      width=max(0.25 * u0, 1e-3))
    if out is None:
        raise Standstill(_coast_distance(integrands, u0))
    return out


def _coast_distance(integrands, u0):
    """Distance [m] from u0 down to `STANDSTILL_MS` (for the message)."""
    if u0 <= STANDSTILL_MS:
        return 0.0
    return float(_panel(integrands, STANDSTILL_MS, u0)[0][0])


class SegmentRide:
    """One segment: exit speed and time at constant power, and braking to a limit.

    Parameters
    ----------
    d_m : float
        Length [m].
    m_eff : float
        Mass plus the wheels' inertia [kg].
    k : float
        1/2 rho c_wA [kg/m].
    headwind_ms, crosswind_ms : float
        Wind components [m/s] (`pacing.wind.wind_components`).
    wind : bool
        Whether the drag includes the wind (else D = k v^2).
    """

    __slots__ = ("d", "m", "k", "wh", "wc", "wind")

    def __init__(self, d_m, m_eff, k, headwind_ms=0.0, crosswind_ms=0.0, wind=False):
        self.d, self.m, self.k = float(d_m), float(m_eff), float(k)
        self.wh, self.wc, self.wind = float(headwind_ms), float(crosswind_ms), bool(wind)

    # ---- the scheme of the NLP: one step ---------------------------------
    def drag(self, u):
        """Drag force D(u) [N] and dD/du."""
        if not self.wind:
            return self.k * u * u, 2.0 * self.k * u
        a = u + self.wh
        s = math.sqrt(a * a + self.wc * self.wc + AIR_SPEED_FLOOR_MS**2)
        return self.k * s * a, self.k * (s + a * a / s)

    def step(self, u0, h, work_rate, force, guess=None):
        """Exit speed [m/s] of one step of the NLP's scheme, or None where it cannot carry the rider.

        The step of length h has v^2 linear in distance (t = 2 h / (u_0 +
        u_1)) and the trapezoid rule of the resistive force::

            1/2 m (u_1^2 - u_0^2) + h (f + (D(u_0) + D(u_1)) / 2) = p 2 h / (u_0 + u_1)

        Times u_0 + u_1 it is H(u_1) = 0 with H increasing beyond its one
        positive root; safeguarded Newton steps find it.
        """
        m = self.m
        base = -0.5 * m * u0 * u0 + h * (force + 0.5 * self.drag(u0)[0])
        work = 2.0 * work_rate * h

        def balance(u):
            du, ddu = self.drag(u)
            b = base + 0.5 * m * u * u + 0.5 * h * du
            return b * (u0 + u) - work, (m * u + 0.5 * h * ddu) * (u0 + u) + b

        if u0 > 0.0 or work_rate > 0.0:
            if balance(0.0)[0] >= 0.0:
                return None
        elif base + 0.5 * h * self.drag(0.0)[0] >= 0.0:
            return None  # from rest without power it rolls only where gravity (or the wind) pushes
        lo, hi = 0.0, max(guess or 0.0, u0, 1.0)
        while balance(hi)[0] <= 0.0:
            lo, hi = hi, 2.0 * hi
        u = guess if guess is not None and 0.0 < guess and lo <= guess <= hi else hi
        for _ in range(200):
            value, slope = balance(u)
            if value > 0.0:
                hi = u
            elif u > 0.0:
                lo = u
            if slope > 0.0 and abs(value) <= 4e-16 * u * slope:
                return u - value / slope  # converged: a Newton step below the last digit (the bracket would bisect)
            new = u - value / slope if slope > 0.0 else 0.5 * (lo + hi)
            if not lo < new < hi:
                new = 0.5 * (lo + hi)
            if abs(new - u) <= 4e-16 * u or hi - lo <= 4e-16 * hi:
                return new
            u = new
        return u

    # ---- the exact ride --------------------------------------------------
    def steady(self, work_rate, force):
        """The steady speed r [m/s], where eta P = (f + D(r)) r; None where the rider can only slow to a stop."""
        if not self.wind:
            if work_rate > 0.0:
                return steady_root(self.k, force, work_rate)
            return math.sqrt(-force / self.k) if force < 0.0 else None
        return steady_speed_windy(work_rate, force, self.k, self.wh, self.wc)

    def ride(self, u0, work_rate, force, exact: bool = True):
        """Exit speed [m/s] and time [s] at work rate eta P [W] against force f [N].

        `exact`: `ride_calm` and `coast` without wind, `ride_windy` with it.
        Otherwise the NLP's one step (`step`) where it is a ride
        (`accurate_step`), and the exact ride where it is not (a wall
        entered at speed on a long segment, a coast to a stop).
        `Standstill` where the rider stops at 0 W.
        """
        if not exact:
            one = self.accurate_step(u0, work_rate, force)
            if one is not None:
                return one, 2.0 * self.d / (u0 + one)
        if not self.wind:
            if work_rate > 0.0:
                return ride_calm(u0, self.d, self.m, work_rate, force, self.k)
            return coast(u0, self.d, self.m, force, self.k)
        return ride_windy(u0, self.d, self.m, work_rate, force, self.k, self.wh, self.wc)

    def accurate_step(self, u0, work_rate, force):
        """The exit speed of the NLP's one step where it is a ride, else None.

        The ODE's speed moves monotonically towards the steady speed r and
        never passes it.  One step (an implicit scheme) passes it where the
        segment is longer than about twice the distance over which the
        speed settles, and cannot carry the rider at all where it is much
        longer and the speed would have to fall far (a wall entered at
        speed).  It is not taken where it passes r by more than
        `STEP_OVERSHOOT` of r, cannot carry the rider, or coasts to a stop.
        """
        one = self.step(u0, self.d, work_rate, force, guess=u0)
        if one is None or u0 + one <= 0.0 or (one < STANDSTILL_MS and work_rate <= 0.0):
            return None
        r = self.steady(work_rate, force)
        if r is not None and (u0 - r) * (one - r) < 0.0 and abs(one - r) > STEP_OVERSHOOT * r:
            return None
        return one

    def profile(self, u0, work_rate, force, pieces: int = 16):
        """Distances [m] and squared speeds [m^2/s^2] of the exact ride at `pieces` + 1 equally spaced points.

        Ends early (shorter arrays) where the rider stops.
        """
        h = self.d / pieces
        part = SegmentRide(h, self.m, self.k, self.wh, self.wc, self.wind)
        x, q, u = [0.0], [u0 * u0], u0
        for j in range(pieces):
            try:
                u = part.ride(u, work_rate, force)[0]
            except Standstill:
                break
            x.append((j + 1) * h)
            q.append(u * u)
        return np.array(x), np.array(q)

    def brake_to(self, u0, work_rate, force, limit, exact: bool = True):
        """Brake force [N] and time [s] that bring the rider to `limit` [m/s] at the segment's end.

        A constant brake force over the segment (the rider arrives at the
        limit, as with the NLP's energy inequality).  Not `exact`: that of
        the NLP's one step where that step is accurate (`accurate_step`).
        Otherwise found by regula falsi (Illinois) on the exact exit speed,
        which falls as the brake force grows.
        """
        d = self.d
        t_lin = 2.0 * d / (u0 + limit)
        guess = ((work_rate * t_lin - 0.5 * self.m * (limit * limit - u0 * u0)) / d - force
                 - 0.5 * (self.drag(u0)[0] + self.drag(limit)[0]))
        if not exact and guess >= 0.0 and self.accurate_step(u0, work_rate, force + guess) is not None:
            return guess, t_lin

        def excess(brake):
            try:
                u, t = self.ride(u0, work_rate, force + brake)
            except Standstill:
                return -limit, math.inf
            return u - limit, t

        lo, f_lo = 0.0, excess(0.0)[0]
        hi = max(guess, 1e-6 * (abs(force) + 1.0))
        f_hi, t_hi = excess(hi)
        while f_hi > 0.0:
            lo, f_lo, hi = hi, f_hi, 2.0 * hi
            f_hi, t_hi = excess(hi)
        side, best = 0, (abs(f_hi), hi, t_hi)
        for _ in range(200):
            if f_hi == 0.0 or hi - lo <= 1e-13 * hi:
                break
            brake = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
            if not lo < brake < hi:
                brake = 0.5 * (lo + hi)
            value, t = excess(brake)
            best = min(best, (abs(value), brake, t))
            if abs(value) <= 1e-13 * limit:
                break
            if value > 0.0:
                lo, f_lo = brake, value
                if side == -1:
                    f_hi *= 0.5
                side = -1
            else:
                hi, f_hi = brake, value
                if side == 1:
                    f_lo *= 0.5
                side = 1
        return best[1], best[2]


# ---- many windless segments at once: the NLP's one step, vectorised -----------
def steady_roots(k, f, p) -> np.ndarray:
    """`steady_root` of each element (k, p > 0) [m/s]."""
    k, f, p = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (k, f, p)))
    a, q = f / k, p / k
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        s = np.sqrt(np.abs(a) / 3.0)
        c = q / (2.0 * s**3)
        up = 2.0 * s * np.sinh(np.arcsinh(c) / 3.0)
        down = 2.0 * s * np.where(c > 1.0, np.cosh(np.arccosh(np.maximum(c, 1.0)) / 3.0),
                                  np.cos(np.arccos(np.clip(c, -1.0, 1.0)) / 3.0))
        r = np.where(a > 0, up, np.where(a < 0, down, np.power(q, 1.0 / 3.0)))
    done = np.zeros(r.shape, dtype=bool)
    for _ in range(4):
        slope = 3.0 * r * r + a
        done |= slope <= 0.0
        step = np.where(done, 0.0, ((r * r + a) * r - q) / np.where(done, 1.0, slope))
        r = r - step
        done |= np.abs(step) <= 1e-16 * r
    return r


def calm_steps(u0, d, m, k, work_rate, force) -> np.ndarray:
    """`SegmentRide.step` (guess u0) of many windless segments at once: exit speeds [m/s], NaN where it is None.

    The same safeguarded Newton iteration element by element, with the same
    stopping rules and the same floating-point operations, so each exit speed is the scalar one, bit for bit.
    """
    u0, d, m, k, wr, f = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (u0, d, m, k, work_rate, force)))
    base = -0.5 * m * u0 * u0 + d * (f + 0.5 * (k * u0 * u0))  # the scalar's association, bit for bit
    work = 2.0 * wr * d

    def balance(u):
        b = base + 0.5 * m * u * u + 0.5 * d * (k * u * u)
        return b * (u0 + u) - work, (m * u + 0.5 * d * (2.0 * k * u)) * (u0 + u) + b

    moving = (u0 > 0.0) | (wr > 0.0)
    bad = np.where(moving, balance(np.zeros_like(u0))[0] >= 0.0, base >= 0.0)
    lo, hi = np.zeros_like(u0), np.maximum(u0, 1.0)
    low = ~bad & (balance(hi)[0] <= 0.0)
    while low.any():
        lo, hi = np.where(low, hi, lo), np.where(low, 2.0 * hi, hi)
        low &= balance(hi)[0] <= 0.0
    u = np.where((u0 > 0.0) & (lo <= u0) & (u0 <= hi), u0, hi)
    out = np.full(u0.shape, np.nan)
    active = ~bad
    for _ in range(200):
        if not active.any():
            break
        value, slope = balance(u)
        hi = np.where(active & (value > 0.0), u, hi)
        lo = np.where(active & (value <= 0.0) & (u > 0.0), u, lo)
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = u - value / slope
        landed = active & (slope > 0.0) & (np.abs(value) <= 4e-16 * u * slope)
        out[landed] = newton[landed]
        active &= ~landed
        new = np.where(slope > 0.0, newton, 0.5 * (lo + hi))
        new = np.where((lo < new) & (new < hi), new, 0.5 * (lo + hi))
        still = active & ((np.abs(new - u) <= 4e-16 * u) | (hi - lo <= 4e-16 * hi))
        out[still] = new[still]
        active &= ~still
        u = np.where(active, new, u)
    out[active] = u[active]
    return out


def calm_accurate_steps(u0, d, m, k, work_rate, force) -> np.ndarray:
    """`SegmentRide.accurate_step` of many windless segments at once: NaN where it is None."""
    u0, d, m, k, wr, f = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (u0, d, m, k, work_rate, force)))
    one = calm_steps(u0, d, m, k, wr, f)
    with np.errstate(invalid="ignore"):
        bad = np.isnan(one) | (u0 + one <= 0.0) | ((one < STANDSTILL_MS) & (wr <= 0.0))
    r = np.full(u0.shape, np.nan)
    up = wr > 0.0
    r[up] = steady_roots(k[up], f[up], wr[up])
    down = ~up & (f < 0.0)
    r[down] = np.sqrt(-f[down] / k[down])
    with np.errstate(invalid="ignore"):
        passes = ~np.isnan(r) & ((u0 - r) * (one - r) < 0.0) & (np.abs(one - r) > STEP_OVERSHOOT * r)
    return np.where(bad | passes, np.nan, one)
