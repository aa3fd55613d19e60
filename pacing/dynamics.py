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
    """Forward integration of the kinetic-energy balance, segment by segment.

    For the mean speed v of segment i entered at u_i, ``G(v) = 2 m_eff v^2
    (v - u_i) / d + F(v) v - eta P = 0`` (the balance times v, with
    u_{i+1} = 2 v - u_i); its largest root is found by Newton's method from
    the right.  Where u_{i+1} would exceed the point's limit the rider
    brakes to it within the segment.
    """
    p = model.efficiency * np.asarray(power_w, dtype=float)
    n = p.size
    d, s, rho = inputs["distance_m"], inputs["grade"], inputs["rho_kg_m3"]
    wh, wc, vmax = inputs["headwind_ms"], inputs["crosswind_ms"], inputs["vmax_point_ms"]
    m_eff = rider.mass_kg + model.wheel_inertia_kg
    mg = rider.mass_kg * rider.g_ms2
    k = 0.5 * rider.cda_m2
    wind = model.has_wind
    eps2 = AIR_SPEED_FLOOR_MS**2
    speed = np.empty(n)
    end = np.empty(n)
    brake = np.zeros(n)
    u = min(model.start_speed_ms, vmax[0])
    for i in range(n):
        di, bi, ki = d[i], mg * (rider.crr + s[i]), k * rho[i]
        v = max(2.0 * u, 60.0) + abs(wh[i]) + abs(wc[i])  # start right of the root
        for _ in range(200):
            if wind:
                a = v + wh[i]
                mag = (a * a + wc[i] * wc[i] + eps2) ** 0.5
                drag, ddrag = ki * mag * a, ki * (mag + a * a / mag)
            else:
                drag, ddrag = ki * v * v, 2.0 * ki * v
            g = 2.0 * m_eff * v * v * (v - u) / di + (bi + drag) * v - p[i]
            dg = 2.0 * m_eff * (3.0 * v * v - 2.0 * u * v) / di + bi + drag + ddrag * v
            step = g / dg if dg > 0 else -0.5 * v
            v_new = max(v - step, 0.5 * v)
            if abs(v_new - v) <= 1e-14 * max(v, 1.0):
                v = v_new
                break
            v = v_new
        u_next = 2.0 * v - u
        if not (v > 0 and u_next >= 0 and np.isfinite(v)):
            pw = power_w[i] if np.ndim(power_w) else power_w
            raise InputError(f"segment {i + 1}: with inertia, one step cannot carry the entry speed {u:.2f} m/s "
                             f"over {di:.0f} m at grade {s[i]:.4f} and {pw:g} W (the speed would reach zero within "
                             f"the segment); use shorter segments (--segment-length) or more power")
        if u_next > vmax[i + 1]:
            u_next = vmax[i + 1]
            v = 0.5 * (u + u_next)
            if wind:
                a = v + wh[i]
                drag = k * rho[i] * (a * a + wc[i] * wc[i] + eps2) ** 0.5 * a
            else:
                drag = k * rho[i] * v * v
            brake[i] = max(p[i] / v - (bi + drag) - 0.5 * m_eff * (u_next**2 - u**2) / di, 0.0)
        speed[i], end[i] = v, u_next
        u = u_next
    return {"speed_ms": speed, "time_s": d / speed, "brake_n": brake, "end_speed_ms": end}
