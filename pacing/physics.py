"""Steady-state power balance of a cyclist (pure numpy functions).

The report's equation (7), with no acceleration and no wind::

    P = m g (c_r + s) v + 1/2 rho c_wA v^3

For P > 0 the cubic has exactly one positive root for every grade s: the
polynomial is negative at v = 0 and, whatever the sign of its linear
coefficient, crosses zero once on v > 0.  For P = 0 it has a positive root
only on a descent steeper than the rolling resistance (s < -c_r), the
terminal speed ``sqrt(-2 m g (c_r + s) / (rho c_wA))``.

References
----------
.. [1] ECMI Modelling Week 2009, group 10, eq. (7) and MATLAB ``vel_i``.
.. [2] J. C. Martin et al., "Validation of a mathematical model for road
   cycling power", J. Appl. Biomech. 14, 276-291, 1998.
"""
from __future__ import annotations

import numpy as np

from .errors import InputError


_F32 = np.float32
_THIRD32 = _F32(1.0 / 3.0)
_ONE32 = _F32(1.0)
# arccosh is ~7x slower at exactly 1 (a scalar slow path); the c > 1 branch
# reads max(c, 1 + 2**-22) instead, which moves t by at most 2**-22 / 9 < 3e-8
# relative for c in (1, 1 + 2**-22]: far inside what the Newton steps repair.
_ONE_UP32 = _F32(1.0 + 2.0**-22)


def depressed_cubic_root(a, b, power_w):
    """Positive root v of ``a v^3 + b v - P = 0`` for a > 0, P >= 0.

    With ``p = b / a``, ``Q = P / a``, ``r = sqrt(|p| / 3)`` and
    ``c = Q / (2 r^3)``, the root is ``v = 2 r t(c)`` where t is
    ``sinh(asinh(c) / 3)`` for p > 0, and for p < 0 ``cos(acos(c) / 3)``
    (c <= 1, three real roots) or ``cosh(acosh(c) / 3)`` (c > 1): forms
    without the cancellation of Cardano's sum of cube roots.  Where ``|p|``
    is so small against ``Q**(2/3)`` that c exceeds 1e30 (or overflows, or
    p = 0) the root is ``cbrt(Q)`` to within a relative 2e-20 (``sqrt(-p)``
    if Q = 0).

    Speed: t(c) is evaluated in float32 (numpy's float32 transcendentals
    are SIMD, 5-15x faster than float64), for every element and every branch,
    and the right branch is picked by multiplying with 0/1 masks (exact,
    and unlike ``np.where`` free of branch mispredictions on mixed grades).
    The float32 guess is good to ~2e-6 relative for c <= 1e30.  Two Newton
    steps in float64 then give full double precision: at the largest root
    ``v^2 >= -p``, so the relative error obeys ``e' <= 3 v^2 e^2 / (3 v^2 + p)
    <= 1.5 e^2`` (2e-6 -> 6e-12 -> 1e-22, i.e. rounding); where p > 0 and c
    is tiny (float32 subnormal) the factor ``3 v^2 / (3 v^2 + p) ~ c^2``
    makes any guess converge at once.  Where no positive root exists (P = 0
    and b >= 0) the result is NaN.

    Parameters
    ----------
    a : array_like
        Cubic coefficient, 1/2 rho c_wA [kg/m].
    b : array_like
        Linear coefficient, m g (c_r + s) [N].
    power_w : array_like
        Power [W], >= 0.

    Returns
    -------
    numpy.ndarray
        Speed [m/s], in the broadcast shape of the inputs.
    """
    a, b, q = (np.asarray(x, dtype=float) for x in (a, b, power_w))
    p = b / a  # v^3 + p v - Q = 0
    Q = q / a
    shape = np.broadcast_shapes(p.shape, Q.shape)
    p = np.broadcast_to(p, shape).reshape(-1)
    Q = np.broadcast_to(Q, shape).reshape(-1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        r = np.abs(p)
        r *= 1.0 / 3.0
        np.sqrt(r, out=r)
        c = r * r
        c *= r
        c *= 2.0
        np.divide(Q, c, out=c)  # c = Q / (2 r^3)
        huge = ~(c <= 1e30)  # also NaN (Q = r = 0)
        # -- float32 guess t(c), all three branches on the whole array
        c32 = c.astype(_F32)
        pos = p > 0
        t = np.arcsinh(c32)
        t *= _THIRD32
        np.sinh(t, out=t)  # p > 0
        lo = c32 <= _ONE32
        w = np.minimum(c32, _ONE32)
        np.arccos(w, out=w)
        w *= _THIRD32
        np.cos(w, out=w)  # p < 0, c <= 1
        u = np.maximum(c32, _ONE_UP32)
        np.arccosh(u, out=u)
        u *= _THIRD32
        np.cosh(u, out=u)  # p < 0, c > 1
        # exact selection: where c <= 1e30 all three are finite, and x * 0 = 0
        t *= pos
        w *= lo & ~pos
        u *= ~(lo | pos)
        t += w
        t += u
        v = t.astype(float)
        v *= r
        v *= 2.0
        # p = 0 (c = inf), or |p| so small that r**3 underflows (c = inf, or
        # 0/0 = NaN when also Q = 0).  For Q > 0, v**3 + p v = Q is then
        # v = cbrt(Q) (1 - p / (3 Q**(2/3))), and c > 1e30 bounds that
        # correction by 3 (2e30)**(-2/3) < 2e-20; for Q = 0, v = sqrt(-p).
        if huge.any():
            v = np.where(huge, np.where(Q > 0, np.cbrt(Q), np.sqrt(-p)), v)
        # -- two Newton steps in float64, in place: v -= (v^3 + p v - Q) / (3 v^2 + p);
        # at the largest root 3 v^2 + p > 0, so the step is well defined
        f, d = r, c  # reuse the buffers
        for _ in range(2):
            np.multiply(v, v, out=d)  # v^2
            np.add(d, p, out=f)
            f *= v
            f -= Q  # v (v^2 + p) - Q
            d *= 3.0
            d += p  # 3 v^2 + p
            f /= d
            v -= f
    stuck = (Q <= 0) & (p >= 0)
    if stuck.any():
        v = np.where(stuck, np.nan, v)
    return v.reshape(shape)


def speed_from_power(power_w, grade, *, mass_kg, crr, cda_m2, rho_kg_m3=1.2, g_ms2=9.81):
    """Steady speed [m/s] at power `power_w` [W] on grade `grade` [-].

    Parameters
    ----------
    power_w : array_like
        Power at the wheel [W], >= 0.
    grade : array_like
        Grade s [-] (the report's tan of the road angle).
    mass_kg, crr, cda_m2, rho_kg_m3, g_ms2 : float or array_like
        Total mass [kg], rolling coefficient [-], drag area [m^2], air
        density [kg/m^3], gravity [m/s^2].

    Returns
    -------
    numpy.ndarray
        The unique positive root of eq. (7) [m/s].

    Raises
    ------
    InputError
        For negative or non-finite power, a non-finite grade, or a segment
        where the rider would stop (zero power where gravity does not beat
        rolling resistance); the message names the first such segment
        (1-based).  Also for non-positive mass, gravity, drag area or air
        density.
    """
    power = np.asarray(power_w, dtype=float)
    s = np.asarray(grade, dtype=float)
    shape = np.broadcast_shapes(power.shape, s.shape)
    if not (np.isfinite(power).all() and (power >= 0).all()):
        flat_p = np.ravel(np.broadcast_to(power, shape))
        i = int(np.argmax(~np.isfinite(flat_p) | (flat_p < 0)))
        raise InputError(f"segment {i + 1}: power must be finite and non-negative, got {float(flat_p[i])!r}")
    if not np.isfinite(s).all():
        flat_s = np.ravel(np.broadcast_to(s, shape))
        i = int(np.argmax(~np.isfinite(flat_s)))
        raise InputError(f"segment {i + 1}: grade must be finite, got {float(flat_s[i])!r}")
    a = 0.5 * np.asarray(rho_kg_m3, dtype=float) * np.asarray(cda_m2, dtype=float)
    mg = np.asarray(mass_kg, dtype=float) * np.asarray(g_ms2, dtype=float)
    if not (np.isfinite(a).all() and np.isfinite(mg).all() and (a > 0).all() and (mg > 0).all()):
        raise InputError("mass, gravity, drag area and air density must be positive and finite")
    b = mg * (crr + s)
    v = depressed_cubic_root(a, b, power)
    if not (v > 0).all():
        i = int(np.argmax(~(v > 0).ravel()))
        pw = np.ravel(np.broadcast_to(power, v.shape))[i]
        sl = np.ravel(np.broadcast_to(s, v.shape))[i]
        raise InputError(f"segment {i + 1}: the rider would stop: power {pw:g} W on grade {sl:.6g}, "
                         "not a descent steep enough to overcome rolling resistance")
    return v


def power_from_speed(speed_ms, grade, *, mass_kg, crr, cda_m2, rho_kg_m3=1.2, g_ms2=9.81):
    """Power [W] needed to hold `speed_ms` [m/s] on `grade` [-], eq. (7).

    May be negative on a descent: the rider would have to brake.
    """
    v = np.asarray(speed_ms, dtype=float)
    s = np.asarray(grade, dtype=float)
    return mass_kg * g_ms2 * (crr + s) * v + 0.5 * rho_kg_m3 * cda_m2 * v**3


def rider_speed(power_w, grade, rider):
    """`speed_from_power` with the physics fields of a `Rider`."""
    return speed_from_power(power_w, grade, mass_kg=rider.mass_kg, crr=rider.crr, cda_m2=rider.cda_m2,
                            rho_kg_m3=rider.rho_kg_m3, g_ms2=rider.g_ms2)


def rider_power(speed_ms, grade, rider):
    """`power_from_speed` with the physics fields of a `Rider`."""
    return power_from_speed(speed_ms, grade, mass_kg=rider.mass_kg, crr=rider.crr, cda_m2=rider.cda_m2,
                            rho_kg_m3=rider.rho_kg_m3, g_ms2=rider.g_ms2)
