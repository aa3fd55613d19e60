"""Constant power: the report's baseline (critical power), or the best constant.

References
----------
.. [1] ECMI Modelling Week 2009, group 10, section 3 (constant 435 W is the
   critical power, T_2 = 1:29:10 on the report's track).
"""
from __future__ import annotations

import math
import time

from ..simulate import simulate
from .options import ConstantOptions

EPS = 2.220446049250313e-16  # the spacing of floats at 1


def best_power(course, rider, *, model=None, xtol_w: float = 1e-10) -> float:
    """The highest constant power [W] whose maximum exertion is at most 1.

    The root of ``max E(P) - 1`` between the critical power (which never
    exhausts, E = 0) and just below Pm (`bracketed_root`), to `xtol_w` [W].
    """
    f = lambda p: simulate(course, rider, p, model=model).max_exertion - 1.0  # noqa: E731
    hi = rider.pmax_w * (1 - 1e-9)
    if f(hi) <= 0:
        return hi
    return bracketed_root(f, rider.cp_w, hi, xtol=xtol_w, rtol=1e-14)


def bracketed_root(f, lo: float, hi: float, *, xtol: float, rtol: float = 4 * EPS, max_evals: int = 500) -> float:
    """A root of `f` between `lo` and `hi`, where it changes sign, to ``xtol + rtol |x|``: Brent's method [1]_.

    Inverse quadratic interpolation or the secant where it makes progress,
    bisection where it would not, so that it converges superlinearly on
    smooth functions and never slower than bisection.  (It does the job of
    scipy.optimize.brentq, whose import costs the command line more than
    the solve it starts.)

    .. [1] R. P. Brent, "Algorithms for Minimization without Derivatives",
       Prentice-Hall, 1973, chapter 4.
    """
    if not (xtol > 0 and rtol >= 4 * EPS):
        raise ValueError(f"xtol must be positive and rtol at least 4 eps, got {xtol}, {rtol}")
    a, b = float(lo), float(hi)
    fa, fb = f(a), f(b)
    if fa == 0:
        return a
    if fb != 0 and (fa > 0) == (fb > 0):
        raise ValueError(f"no sign change of f between {lo} and {hi}")
    c, fc = a, fa  # b is the best estimate, c the point across the root from it, a the previous b
    d = e = b - a
    for _ in range(max_evals):
        if (fb > 0) == (fc > 0):
            c, fc = a, fa
            d = e = b - a
        if abs(fc) < abs(fb):
            a, b, c = b, c, b
            fa, fb, fc = fb, fc, fb
        tol = (xtol + rtol * abs(b)) / 2
        m = (c - b) / 2
        if abs(m) <= tol or fb == 0:
            return b
        if abs(e) >= tol and abs(fa) > abs(fb):
            s = fb / fa
            if a == c:  # secant
                p, q = 2 * m * s, 1 - s
            else:  # inverse quadratic interpolation through a, b, c
                q, r = fa / fc, fb / fc
                p = s * (2 * m * q * (q - r) - (b - a) * (r - 1))
                q = (q - 1) * (r - 1) * (s - 1)
            if p > 0:
                q = -q
            p = abs(p)
            if 2 * p < min(3 * m * q - abs(tol * q), abs(e * q)):
                e, d = d, p / q
            else:
                d = e = m
        else:
            d = e = m
        a, fa = b, fb
        b += d if abs(d) > tol else math.copysign(tol, m)
        fb = f(b)
    raise RuntimeError(f"no root to {xtol:g} + {rtol:g} |x| in {max_evals} evaluations")


def solve(course, rider, options: ConstantOptions | dict | None = None, *, model=None, **values):
    """Ride at one power throughout.

    Parameters
    ----------
    options : ConstantOptions or mapping, optional
        ``power_w`` [W] (default the critical power ``rider.cp_w``), or
        ``best``: the highest constant power whose maximum exertion is 1
        (the root of ``max E(P) - 1``).  Keywords change fields.
    model : pacing.model.Model, optional
        Physics and fatigue model (default: the report's).

    Returns
    -------
    Result
        ``status`` 0, or 1 when the power exhausts the rider (`pacing.result.STATUS`).
    """
    opts = ConstantOptions.make(options, **values)
    t0 = time.perf_counter()
    power_w = best_power(course, rider, model=model) if opts.best else (opts.power_w or rider.cp_w)
    result = simulate(course, rider, float(power_w), model=model)
    exhausted = result.max_exertion > 1.0 + 1e-9
    message = (f"constant {power_w:g} W exhausts the rider (max exertion {result.max_exertion:.4f})" if exhausted
               else f"constant {power_w:.6g} W" + (" (best constant)" if opts.best else ""))
    return result.replace(method="constant", success=not exhausted, status=int(exhausted), message=message,
                          wall_time_s=time.perf_counter() - t0, extras={"constant_power_w": float(power_w)})
