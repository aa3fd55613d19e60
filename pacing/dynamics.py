"""Forces and the forward simulation of the extended model (`pacing.model`).

Resistive force at road speed v [m/s] on segment i::

    F(v) = m g (c_r + s_i) + 1/2 rho_i c_wA |v_a| (v + w_h,i)

with the air velocity ``v_a = (v + w_h, w_c)`` relative to the rider (w_h
the headwind, w_c the crosswind component).  The drag acts along the road
on the axial component, with a magnitude set by the whole air speed: a
yaw-independent c_wA, so a crosswind adds drag but no side force is
modelled.  Without wind this is the report's ``1/2 rho c_wA v^2``.

These functions take the math module as an argument (numpy or casadi) so
that `simulate` and the NLP evaluate the same expressions.
"""
from __future__ import annotations

import numpy as np

from .errors import InputError
from .physics import depressed_cubic_root

#: A floor under the air speed [m/s] that keeps |v_a| differentiable.
AIR_SPEED_FLOOR_MS = 1e-3


def drag_force(v, rho, cda_m2, headwind, crosswind, *, wind: bool, sqrt=np.sqrt):
    """Aerodynamic force against the motion [N]."""
    if not wind:
        return 0.5 * rho * cda_m2 * v * v
    axial = v + headwind
    return 0.5 * rho * cda_m2 * sqrt(axial * axial + crosswind * crosswind + AIR_SPEED_FLOOR_MS**2) * axial


def resistive_force(v, grade, rho, headwind, crosswind, *, mass_kg, crr, g_ms2, cda_m2, wind: bool, sqrt=np.sqrt):
    """Gravity, rolling and aerodynamic force against the motion [N]."""
    return mass_kg * g_ms2 * (crr + grade) + drag_force(v, rho, cda_m2, headwind, crosswind, wind=wind, sqrt=sqrt)


def _largest_root(fun, dfun, v0, iterations=100):
    """Largest positive root of an increasing, eventually convex function (vectorised Newton from the right)."""
    v = np.array(v0, dtype=float)
    for _ in range(iterations):
        f = fun(v)
        step = f / np.maximum(dfun(v), 1e-12)
        v_new = np.maximum(v - step, 0.5 * v)
        if np.all(np.abs(v_new - v) <= 1e-13 * np.maximum(v, 1.0)):
            v = v_new
            break
        v = v_new
    return v


def steady_speed(power_w, inputs, rider, model):
    """Steady speed per segment [m/s] where eta P = F(v) v (report model when no wind)."""
    p = model.efficiency * np.asarray(power_w, dtype=float)
    s, rho = inputs["grade"], inputs["rho_kg_m3"]
    b = rider.mass_kg * rider.g_ms2 * (rider.crr + s)
    if not model.has_wind:
        v = depressed_cubic_root(0.5 * rho * rider.cda_m2, b, p)
    else:
        wh, wc = inputs["headwind_ms"], inputs["crosswind_ms"]
        k = 0.5 * rho * rider.cda_m2
        eps2 = AIR_SPEED_FLOOR_MS**2

        def fun(v):
            a = v + wh
            return (b + k * np.sqrt(a * a + wc * wc + eps2) * a) * v - p

        def dfun(v):
            a = v + wh
            m = np.sqrt(a * a + wc * wc + eps2)
            return b + k * m * a + k * v * (m + a * a / m)

        v = _largest_root(fun, dfun, 60.0 + np.abs(wh) + np.abs(wc))
        v = np.where(np.abs(fun(v)) <= 1e-6 * np.maximum(p, 1.0), v, np.nan)
    bad = ~(v > 0)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"segment {i + 1}: the rider would stop (power {float(np.ravel(power_w)[i] if np.ndim(power_w) else power_w):g} W "
                         f"on grade {float(s[i]):.4f})")
    return v


def simulate_steady(power_w, inputs, rider, model):
    """Speeds, times and brake forces of the steady model with a speed limit."""
    v = steady_speed(power_w, inputs, rider, model)
    vmax = inputs["vmax_segment_ms"]
    limited = v > vmax
    v = np.where(limited, vmax, v)
    # brake force that holds the limit: eta P / v - F(v)
    force = resistive_force(v, inputs["grade"], inputs["rho_kg_m3"], inputs["headwind_ms"], inputs["crosswind_ms"],
                            mass_kg=rider.mass_kg, crr=rider.crr, g_ms2=rider.g_ms2, cda_m2=rider.cda_m2,
                            wind=model.has_wind)
    brake = np.where(limited, np.maximum(model.efficiency * np.asarray(power_w) / v - force, 0.0), 0.0)
    return {"speed_ms": v, "time_s": inputs["distance_m"] / v, "brake_n": brake, "end_speed_ms": v}


def simulate_inertia(power_w, inputs, rider, model):
    """Forward simulation of the kinetic-energy balance, segment by segment.

    Each segment is ridden at its constant power from the exit speed of the
    one before (`pacing.kinetics.SegmentRide.ride`): by the NLP's own step
    (v^2 linear in distance, the trapezoid rule for the drag) where that
    step is accurate, and by the exact solution of ``m_eff v dv/dx = eta P
    / v - F(v)`` within the segment where it is not, or everywhere with
    ``model.exact_ride`` (closed form without wind, quadrature with it).  So
    a rider entering a wall at speed slows inside it to the climbing speed,
    and at 0 W the rider coasts on momentum (and gravity, and a tailwind)
    as long as the speed stays positive; as the segments shrink the result
    converges to the ODE.  Where the exit speed would exceed the next
    point's limit the rider brakes to it with a constant force over the
    segment.

    Returns
    -------
    dict
        Per segment: ``speed_ms`` (mean speed d / t), ``time_s``, ``brake_n``
        (the brake force [N]), ``end_speed_ms``.

    Raises
    ------
    InputError
        Naming the segment, where the rider comes to a standstill
        (`pacing.kinetics.STANDSTILL_MS`): at 0 W without the momentum to
        finish it.
    """
    from .kinetics import SegmentRide, Standstill

    d = np.asarray(inputs["distance_m"], dtype=float)
    power = np.broadcast_to(np.asarray(power_w, dtype=float), d.shape)
    n = d.size
    s, rho, wh, wc, vmax = (np.asarray(inputs[k], dtype=float).tolist() for k in
                            ("grade", "rho_kg_m3", "headwind_ms", "crosswind_ms", "vmax_point_ms"))
    eta, wind, exact = float(model.efficiency), model.has_wind, model.exact_ride
    m_eff = rider.mass_kg + model.wheel_inertia_kg
    mg, k = rider.mass_kg * rider.g_ms2, 0.5 * rider.cda_m2
    time_s, end, brake = np.empty(n), np.empty(n), np.zeros(n)
    u = min(float(model.start_speed_ms), vmax[0])
    for i, (di, pw) in enumerate(zip(d.tolist(), power.tolist())):
        seg = SegmentRide(di, m_eff, k * rho[i], wh[i], wc[i], wind)
        force = mg * (rider.crr + s[i])
        try:
            u_next, t = seg.ride(u, eta * pw, force, exact=exact)
        except Standstill as stop:
            raise InputError(f"segment {i + 1}: at {pw:g} W the rider comes to a standstill {stop.x_m:.0f} m into "
                             f"it ({di:.0f} m at grade {s[i]:.4f}, entry speed {u:.2f} m/s); it needs more power "
                             f"or more speed at its start") from None
        if u_next > vmax[i + 1]:
            brake[i], t = seg.brake_to(u, eta * pw, force, vmax[i + 1], exact=exact)
            u_next = vmax[i + 1]
        time_s[i], end[i] = t, u_next
        u = u_next
    return {"speed_ms": d / time_s, "time_s": time_s, "brake_n": brake, "end_speed_ms": end}
