"""Constant power: the report's baseline (critical power), or the best constant.

References
----------
.. [1] ECMI Modelling Week 2009, group 10, section 3 (constant 435 W is the
   critical power, T_2 = 1:29:10 on the report's track).
"""
from __future__ import annotations

import time

from scipy.optimize import brentq

from ..errors import InputError, SolveError
from ..simulate import simulate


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


def solve(course, rider, *, power_w: float | None = None, best: bool = False, model=None, **_ignored):
    """Ride at one power throughout.

    Parameters
    ----------
    power_w : float, optional
        The power [W]; default the critical power ``rider.cp_w``.
    best : bool
        Instead, the highest constant power whose maximum exertion is 1
        (found by Brent's method on ``max E(P) - 1``).
    model : pacing.model.Model, optional
        Physics and fatigue model (default: the report's).
    """
    t0 = time.perf_counter()
    if best:
        power_w = best_power(course, rider, model=model)
    elif power_w is None:
        power_w = rider.cp_w
    if not power_w > 0:
        raise InputError(f"constant power must be positive, got {power_w!r}")
    result = simulate(course, rider, float(power_w), model=model, method="constant")
    result.wall_time_s = time.perf_counter() - t0
    if result.max_exertion > 1.0 + 1e-9:
        result.success = False
        result.status = 1
        result.message = f"constant {power_w:g} W exhausts the rider (max exertion {result.max_exertion:.4f})"
    else:
        result.message = f"constant {power_w:.6g} W" + (" (best constant)" if best else "")
    result.extras["constant_power_w"] = float(power_w)
    return result
