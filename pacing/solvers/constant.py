"""Constant power: the report's baseline (critical power), or the best constant.

References
----------
.. [1] ECMI Modelling Week 2009, group 10, section 3 (constant 435 W is the
   critical power, T_2 = 1:29:10 on the report's track).
"""
from __future__ import annotations

import time

from scipy.optimize import brentq

from ..simulate import simulate
from .options import ConstantOptions


def best_power(course, rider, *, model=None, xtol_w: float = 1e-10) -> float:
    """The highest constant power [W] whose maximum exertion is at most 1.

    Brent's method on ``max E(P) - 1`` between the critical power (which
    never exhausts, E = 0) and just below Pm, to `xtol_w` [W].
    """
    f = lambda p: simulate(course, rider, p, model=model).max_exertion - 1.0  # noqa: E731
    hi = rider.pmax_w * (1 - 1e-9)
    if f(hi) <= 0:
        return hi
    return float(brentq(f, rider.cp_w, hi, xtol=xtol_w, rtol=1e-14))


def solve(course, rider, options: ConstantOptions | dict | None = None, *, model=None, **values):
    """Ride at one power throughout.

    Parameters
    ----------
    options : ConstantOptions or mapping, optional
        ``power_w`` [W] (default the critical power ``rider.cp_w``), or
        ``best``: the highest constant power whose maximum exertion is 1
        (Brent's method on ``max E(P) - 1``).  Keywords change fields.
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
