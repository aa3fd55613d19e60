"""One segment at constant power (pacing.kinetics) and simulate with inertia, against independent values.

The reference is scipy's Radau integration of the ODE in distance,
``m v^2 dv/dx = eta P - (f + D(v)) v`` with ``dt/dx = 1/v``, at rtol 1e-12:
an implicit method of order 5, independent of the closed forms and the
quadrature under test.
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pacing import Course, get_preset, simulate
from pacing.errors import InputError
from pacing.kinetics import STANDSTILL_MS, SegmentRide, Standstill, coast, ride_calm, ride_windy, steady_root
from pacing.model import Model


def radau(u0, d, m, p, f, drag):
    """Exit speed and time by Radau; None where the speed falls to the standstill threshold."""
    def rhs(x, y):
        v = y[0]
        return [(p - (f + drag(v)) * v) / (m * v * v), 1.0 / v]

    stop = lambda x, y: y[0] - STANDSTILL_MS  # noqa: E731
    stop.terminal, stop.direction = True, -1
    sol = solve_ivp(rhs, (0.0, d), [max(u0, 1e-7), 0.0], method="Radau", rtol=1e-12, atol=1e-14, events=stop)
    if sol.status == 1:
        return None
    t = sol.y[1, -1]
    if u0 == 0.0:  # the first 1e-7 m/s from rest: v^3 = 3 p x / m, so t(v) = m v^2 / (2 p)
        t += m * 1e-14 / (2 * p)
    return sol.y[0, -1], t


def calm_drag(k):
    return lambda v: k * v * v


def wind_drag(k, wh, wc):
    return lambda v: k * math.sqrt((v + wh) ** 2 + wc * wc + 1e-6) * (v + wh)


CALM = [  # (u0, d, m, p, f, k): accelerating, decelerating into a wall, descents, tiny power, standing starts
    (5.0, 100.0, 84.0, 250.0, 40.0, 0.19), (9.0, 20.0, 84.0, 300.0, 3.3, 0.19), (12.0, 100.0, 84.0, 10.0, -100.0, 0.19),
    (10.8, 102.0, 84.5, 372.0, 207.0, 0.2), (0.1, 24.0, 84.5, 354.0, 170.0, 0.2), (0.0, 100.0, 84.0, 300.0, 3.3, 0.19),
    (0.0, 1.5, 108.6, 60.1, -124.0, 0.237), (28.1, 3.66, 99.8, 0.46, 289.9, 0.202), (2.7, 895.0, 108.3, 1175.9, -146.6, 0.158),
    (16.2, 168.0, 64.8, 0.45, 72.0, 0.256), (1.2, 85.6, 98.4, 952.6, -210.6, 0.169), (5.0, 2000.0, 84.0, 250.0, 40.0, 0.19),
]


@pytest.mark.parametrize("case", CALM, ids=lambda c: "u0=%g,d=%g,p=%g,f=%g" % (c[0], c[1], c[3], c[4]))
def test_calm_ride_is_the_ode(case):
    u0, d, m, p, f, k = case
    u1, t = ride_calm(u0, d, m, p, f, k)
    ref = radau(u0, d, m, p, f, calm_drag(k))
    # closed form against Radau at rtol 1e-12: agreement to 1e-9 (rounding in the partial fractions)
    assert u1 == pytest.approx(ref[0], rel=1e-9)
    assert t == pytest.approx(ref[1], rel=1e-9)


def test_steady_speed_is_the_root_of_the_power_balance():
    for k, f, p in ((0.19, 40.0, 250.0), (0.2, -150.0, 5.0), (0.25, 0.0, 100.0), (0.19, 300.0, 1e-3)):
        r = steady_root(k, f, p)
        assert k * r**3 + f * r == pytest.approx(p, rel=1e-12)


@pytest.mark.parametrize("u0, d, f", [(10.0, 200.0, 3.3), (4.0, 50.0, 40.0), (3.0, 300.0, -60.0), (12.0, 80.0, -200.0)])
def test_coasting_at_zero_watts_is_the_ode(u0, d, f):
    m, k = 84.0, 0.19
    ref = radau(u0, d, m, 0.0, f, calm_drag(k))
    if ref is None:  # the rider stops first: the closed form says where
        with pytest.raises(Standstill) as stop:
            coast(u0, d, m, f, k)
        # the stop where q = v^2, linear in x: q(x) = -f/k + (q0 + f/k) e^(-2kx/m), reaches the threshold
        x = m / (2 * k) * math.log((u0 * u0 + f / k) / (STANDSTILL_MS**2 + f / k))
        assert stop.value.x_m == pytest.approx(x, rel=1e-9)
    else:
        u1, t = coast(u0, d, m, f, k)
        assert u1 == pytest.approx(ref[0], rel=1e-9) and t == pytest.approx(ref[1], rel=1e-9)


WINDY = [  # (u0, d, p, f, wh, wc): headwind, tailwind faster than the rider, yaw, standing start, coasting
    (5.0, 100.0, 250.0, 40.0, 3.0, 2.0), (9.0, 20.0, 250.0, 3.3, -3.0, 1.0), (2.0, 100.0, 300.0, 200.0, -4.0, 3.0),
    (12.0, 50.0, 0.0, -100.0, 2.0, 2.0), (0.0, 30.0, 400.0, 5.0, 5.0, 0.0), (1.5, 150.0, 150.0, 160.0, -6.0, 0.5),
    (4.6, 1.1, 0.0, -63.9, 7.4, -5.3), (3.0, 400.0, 200.0, 30.0, -8.0, 0.0),
]


@pytest.mark.parametrize("case", WINDY, ids=lambda c: "u0=%g,p=%g,wh=%g,wc=%g" % (c[0], c[2], c[4], c[5]))
def test_windy_ride_is_the_ode(case):
    u0, d, p, f, wh, wc = case
    m, k = 84.0, 0.19
    u1, t = ride_windy(u0, d, m, p, f, k, wh, wc)
    ref = radau(u0, d, m, p, f, wind_drag(k, wh, wc))
    # Gauss-Kronrod panels to 1e-10 and a Newton step on the exit: agreement to 1e-7
    assert u1 == pytest.approx(ref[0], rel=1e-7)
    assert t == pytest.approx(ref[1], rel=1e-7)


@pytest.mark.parametrize("case", CALM[:8], ids=lambda c: "u0=%g,p=%g" % (c[0], c[3]))
def test_the_quadrature_without_wind_is_the_closed_form(case):
    u0, d, m, p, f, k = case
    assert ride_windy(u0, d, m, p, f, k, 0.0, 0.0) == pytest.approx(ride_calm(u0, d, m, p, f, k), rel=1e-7)


def test_one_step_is_the_nlps_segment_at_tight_kinematics():
    """SegmentRide.step solves the NLP's energy equality with t = 2 d / (u0 + u1)."""
    seg = SegmentRide(60.0, 85.45, 0.5 * 1.1 * 0.32)
    f, p = 83.0 * 9.81 * (0.004 + 0.05), 0.976 * 300.0
    u0 = 6.0
    u1 = seg.step(u0, seg.d, p, f)
    t = 2 * seg.d / (u0 + u1)
    energy = 0.5 * seg.m * (u1**2 - u0**2) + seg.d * (f + seg.k * (u0**2 + u1**2) / 2) - p * t
    assert abs(energy) <= 1e-9 * p * t



def test_one_step_converges_in_a_few_newton_steps():
    # Newton's last step is below the last digit; it used to fall on the
    # bracket's end and hand over to bisection, which then crawled 40-50
    # halvings to the same root (most of simulate's time on 10,000 segments)
    class Counted(SegmentRide):
        __slots__ = ("calls",)

        def drag(self, u):
            self.calls += 1
            return super().drag(u)

    rng = np.random.default_rng(7)
    worst = 0
    for _ in range(300):
        seg = Counted(float(rng.uniform(2, 100)), 85.45, 0.5 * 1.2 * 0.3)
        seg.calls = 0
        f = 83.0 * 9.81 * (0.004 + float(rng.uniform(-0.05, 0.08)))
        p, u0 = float(rng.uniform(50, 500)), float(rng.uniform(3, 15))
        u1 = seg.step(u0, seg.d, p, f, guess=u0)
        if u1 is None:
            continue
        worst = max(worst, seg.calls)
        t = 2 * seg.d / (u0 + u1)
        energy = 0.5 * seg.m * (u1**2 - u0**2) + seg.d * (f + seg.k * (u0**2 + u1**2) / 2) - p * t
        assert abs(energy) <= 1e-9 * p * t
    assert worst <= 15

def flat(length_m=2000.0, n=200, grades=None):
    x = np.linspace(0, length_m, n + 1)
    z = np.zeros_like(x) if grades is None else np.concatenate([[0.0], np.cumsum(np.diff(x) * grades)])
    return Course.from_profile(x, z, name="flat")


def test_exact_ride_does_not_depend_on_how_the_course_is_cut():
    """exact_ride: 10 segments of 100 m or 1,000 of 1 m at the same power give the same ride."""
    rider = get_preset("ecmi2009")
    grades = np.repeat([0.0, 0.08, -0.05, 0.15, 0.02], 200)
    fine = flat(1000.0, 1000, grades)
    coarse = Course(fine.x_m[::100], fine.y_m[::100], fine.z_m[::100], name="coarse")
    model = Model(inertia=True, exact_ride=True, start_speed_ms=0.0)
    a = simulate(coarse, rider, 400.0, model=model)
    b = simulate(fine, rider, 400.0, model=model)
    # both are exact; the sum over 1,000 closed forms rounds at about 1e-12 each
    assert a.total_time_s == pytest.approx(b.total_time_s, rel=1e-9)
    assert a.series["end_speed_ms"][-1] == pytest.approx(b.series["end_speed_ms"][-1], rel=1e-9)


def test_step_ride_converges_to_the_ode_at_second_order():
    rider = get_preset("ecmi2009")
    grades = np.repeat([0.0, 0.06, -0.04, 0.1], 8)
    exact = Model(inertia=True, exact_ride=True, start_speed_ms=4.0)
    errors = []
    for n in (32, 64, 128):
        course = flat(3200.0, n, np.repeat(grades, n // 32))
        t_step = simulate(course, rider, 350.0, model=exact.replace(exact_ride=False)).total_time_s
        t_exact = simulate(course, rider, 350.0, model=exact).total_time_s
        errors.append(abs(t_step - t_exact))
    # halving the segments divides the error by about 4 (second order); 3 allows for the pieces near the grade changes
    assert errors[0] / errors[1] > 3 and errors[1] / errors[2] > 3


def test_wall_after_a_descent_slows_inside_the_segment():
    """A 200 m wall at 25 % after 1 km at -12 %: one step cannot carry the rider, the exact ride does."""
    rider = get_preset("ecmi2009")
    grades = np.r_[np.full(5, -0.12), 0.25, np.full(3, 0.02)]
    course = flat(1800.0, 9, grades)
    model = Model(inertia=True)
    ride = simulate(course, rider, 150.0, model=model)
    seg = SegmentRide(course.distance_m[5], rider.mass_kg, 0.5 * rider.rho_kg_m3 * rider.cda_m2)
    f = rider.mass_kg * rider.g_ms2 * (rider.crr + course.grade[5])
    u_in = ride.series["end_speed_ms"][4]
    assert seg.step(u_in, seg.d, 150.0, f) is None          # the NLP's one step stalls here
    u1, t = ride_calm(u_in, seg.d, rider.mass_kg, 150.0, f, seg.k)
    assert ride.series["end_speed_ms"][5] == pytest.approx(u1, rel=1e-12)
    assert ride.time_s[5] == pytest.approx(t, rel=1e-12)
    # it settles at the steady climbing speed of 150 W on the wall
    assert u1 == pytest.approx(steady_root(seg.k, f, 150.0), rel=1e-3)


def test_coasting_with_momentum_and_the_standstill():
    rider = get_preset("ecmi2009")
    course = flat(600.0, 6)
    model = Model(inertia=True, start_speed_ms=10.0)
    power = np.array([0.0, 0.0, 0.0, 300.0, 300.0, 300.0])
    ride = simulate(course, rider, power, model=model)   # 300 m of coasting from 10 m/s on the flat
    assert 0 < ride.series["end_speed_ms"][2] < 10.0
    with pytest.raises(InputError, match=r"^segment 3: at 0 W the rider comes to a standstill"):
        simulate(course, rider, np.r_[0.0, 0.0, 0.0, 0.0, 300.0, 300.0], model=model.replace(start_speed_ms=5.0))


def test_braking_to_a_speed_limit():
    """A descent into a 10 m/s limit: the exit is the limit, the brake force closes the energy balance."""
    rider = get_preset("ecmi2009")
    course = flat(400.0, 4, np.full(4, -0.1))
    model = Model(inertia=True, max_speed_ms=10.0, start_speed_ms=8.0)
    for exact in (False, True):
        ride = simulate(course, rider, 0.0, model=model.replace(exact_ride=exact))
        end = ride.series["end_speed_ms"]
        assert np.all(end <= 10.0 + 1e-9) and end[-1] == pytest.approx(10.0, rel=1e-12)
        braked = ride.series["brake_n"] > 0
        assert braked.any()
        i = int(np.argmax(braked))
        # with the brake force the exact ride of that segment ends at the limit
        seg = SegmentRide(course.distance_m[i], rider.mass_kg, 0.5 * rider.rho_kg_m3 * rider.cda_m2)
        f = rider.mass_kg * rider.g_ms2 * (rider.crr + course.grade[i]) + ride.series["brake_n"][i]
        u_in = model.start_speed_ms if i == 0 else end[i - 1]
        u1 = seg.ride(u_in, 0.0, f, exact=exact)[0]
        assert u1 == pytest.approx(10.0, rel=1e-9)


def test_the_vectorised_step_is_the_scalar_one():
    """calm_accurate_steps and steady_roots against SegmentRide.accurate_step and steady_root, element by element:
    climbs, descents, coasting at 0 W, standing starts, walls the step cannot carry and steps that pass r."""
    from pacing.kinetics import calm_accurate_steps, steady_root, steady_roots

    rng = np.random.default_rng(0)
    n = 4000
    u0 = np.where(rng.random(n) < 0.05, 0.0, rng.uniform(0.5, 25.0, n))
    d, m, k = rng.uniform(1.0, 300.0, n), rng.uniform(60.0, 100.0, n), rng.uniform(0.1, 0.4, n)
    wr = np.where(rng.random(n) < 0.1, 0.0, rng.uniform(0.0, 600.0, n))
    f = rng.uniform(-60.0, 120.0, n)
    vector = calm_accurate_steps(u0, d, m, k, wr, f)
    scalar = np.array([np.nan if (x := SegmentRide(d[i], m[i], k[i]).accurate_step(u0[i], wr[i], f[i])) is None
                       else x for i in range(n)])
    np.testing.assert_array_equal(np.isnan(vector), np.isnan(scalar))
    assert 0.05 * n < np.isnan(scalar).sum() < 0.5 * n  # both kinds are there
    np.testing.assert_array_equal(vector, scalar)  # bit for bit: a last digit could flip a test on the exit speed
    up = wr > 0
    f[np.flatnonzero(up)[:50]] = 0.0  # the cube root where f = 0
    np.testing.assert_array_equal(steady_roots(k[up], f[up], wr[up]),
                                  [steady_root(k[i], f[i], wr[i]) for i in np.flatnonzero(up)])
