"""`speed_from_power` and `power_from_speed` against values computed independently.

The references never call `pacing.physics`:

* `speed_decimal`: 50-digit `decimal` arithmetic, Cardano's real formula
  where the cubic has one real root, and Newton's method from above where
  it has three (Cardano would need complex cube roots there);
* `speed_cardano_complex`: plain Cardano in double-precision complex
  arithmetic, all three roots, keeping the positive real one;
* closed forms: the flat road without rolling resistance, the terminal
  speed of a coasting descent, a case worked by hand.

Tolerance: the issue asks for 1e-9 relative.  The decimal reference is good
to ~1e-45, so any failure is ours; the double-precision Cardano carries its
own cancellation error (up to ~1e-12 on this grid, where the tiny speeds of
steep climbs at low power cancel its two cube roots), still well inside 1e-9.
"""
from __future__ import annotations

import cmath
import math
from decimal import Decimal, localcontext

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pacing import InputError, get_preset
from pacing.physics import depressed_cubic_root, power_from_speed, rider_power, rider_speed, speed_from_power

RTOL = 1e-9  # issue 2, item 4
ECMI = dict(mass_kg=80.0, crr=0.003, cda_m2=0.39, rho_kg_m3=1.2, g_ms2=9.81)


def speed_decimal(power_w, grade, *, mass_kg, crr, cda_m2, rho_kg_m3, g_ms2, digits=50):
    """Positive root of ``1/2 rho cda v^3 + m g (crr + s) v - P = 0`` in `digits`-digit decimal.

    Depressed form ``v^3 + p v - Q = 0`` with ``p = b/a``, ``Q = P/a``.  With
    ``D = (Q/2)^2 + (p/3)^3 >= 0`` there is one real root, Cardano's
    ``u + w`` with ``u = cbrt(Q/2 + sqrt(D))`` and ``w = -p / (3 u)``,
    written as ``Q / (u^2 - u w + w^2)`` (as ``u^3 + w^3 = Q``): the plain
    sum cancels to nothing, even at 50 digits, when Q is tiny (v ~ Q/p) and
    ``Q/2 - sqrt(D)`` does when Q is huge; this form has neither.  With D < 0
    (three real roots: a descent at low power) Newton's method starts above
    the largest root, ``v0 = sqrt(|p|) + cbrt(Q) + 1`` (there
    ``v0 (v0^2 - |p|) >= cbrt(Q)^3`` so f(v0) >= 0), and f is convex and
    increasing on [root, v0], so the iterates fall monotonically onto it.
    """
    with localcontext() as ctx:
        ctx.prec = digits + 10
        D_ = Decimal
        a = D_(rho_kg_m3) * D_(cda_m2) / 2
        b = D_(mass_kg) * D_(g_ms2) * (D_(crr) + D_(grade))
        p, Q = b / a, D_(power_w) / a
        disc = (Q / 2) ** 2 + (p / 3) ** 3

        def cbrt(x):
            if x == 0:
                return D_(0)
            y = abs(x) ** (D_(1) / 3)
            return y if x > 0 else -y

        if disc >= 0:
            u = cbrt(Q / 2 + disc.sqrt())
            w = -p / (3 * u)
            return float(Q / (u * u - u * w + w * w))
        f = lambda v: v * v * v + p * v - Q  # noqa: E731
        v = abs(p).sqrt() + cbrt(Q) + 1
        assert f(v) >= 0
        for _ in range(500):
            step = f(v) / (3 * v * v + p)
            v -= step
            if abs(step) <= D_(10) ** -(digits + 5) * v:
                return float(v)
        raise AssertionError("decimal Newton did not converge")


def speed_cardano_complex(power_w, grade, *, mass_kg, crr, cda_m2, rho_kg_m3, g_ms2):
    """Plain Cardano with complex cube roots (double precision), the positive real root."""
    a = 0.5 * rho_kg_m3 * cda_m2
    p = mass_kg * g_ms2 * (crr + grade) / a
    q = -power_w / a  # v^3 + p v + q = 0
    disc = (q / 2) ** 2 + (p / 3) ** 3
    u3 = -q / 2 + cmath.sqrt(disc)
    if u3 == 0:
        u3 = -q / 2 - cmath.sqrt(disc)
    u = u3 ** (1 / 3)
    roots = [w - p / (3 * w) for w in (u * cmath.exp(2j * math.pi * k / 3) for k in range(3))]
    real = [z.real for z in roots if abs(z.imag) <= 1e-7 * abs(z) and z.real > 0]
    assert real, roots
    return max(real)


def grid(n_slope=61, n_power=61):
    """Slopes -30 % .. +30 % and powers 0 .. 1200 W, without the stopping cases."""
    s, p = np.meshgrid(np.linspace(-0.30, 0.30, n_slope), np.linspace(0.0, 1200.0, n_power))
    s, p = s.ravel(), p.ravel()
    keep = ~((p == 0) & (s >= -ECMI["crr"]))
    return p[keep], s[keep]


def test_grid_against_decimal_cardano():
    power, grade = grid()
    assert (power == 0).sum() > 20  # coasting descents are in the grid
    got = speed_from_power(power, grade, **ECMI)
    want = np.array([speed_decimal(pw, sl, **ECMI) for pw, sl in zip(power, grade)])
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=0)


def test_grid_against_complex_cardano():
    power, grade = grid(41, 41)
    got = speed_from_power(power, grade, **ECMI)
    want = np.array([speed_cardano_complex(pw, sl, **ECMI) for pw, sl in zip(power, grade)])
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=0)


@pytest.mark.parametrize("power_w, grade", [
    (1e-6, 0.30),          # a crawl: v ~ P / (m g (crr + s)), Cardano's worst cancellation
    (0.5, 0.15),
    (3000.0, -0.30),       # far beyond the grid
    (1e-3, -0.30),         # three real roots, next to the coasting speed
    (435.0, -0.003),       # crr + s = 0 exactly: v = cbrt(2 P / (rho cda))
    (435.0, -0.003 + 1e-12),  # crr + s tiny and positive
    (435.0, -0.003 - 1e-12),  # crr + s tiny and negative
    (0.0, -0.003 - 1e-9),  # coasting on the gentlest descent that rolls
    (435.0, 1.5),          # a wall: 56 degrees
])
def test_edge_cases_against_decimal(power_w, grade):
    got = float(speed_from_power(power_w, grade, **ECMI))
    assert got == pytest.approx(speed_decimal(power_w, grade, **ECMI), rel=RTOL, abs=0)


@pytest.mark.parametrize("sign", [1, -1])
def test_whole_range_of_the_scaled_parameter(sign):
    # v^3 + p v - Q = 0 with p = +-3 (r = 1) and Q = 2c: the root is 2 t(c),
    # so this sweeps the one parameter the solution depends on, across the
    # places where the float32 first guess is weakest: c a float32
    # subnormal (1e-45..1e-38) or zero, c at 1 (where the three-root and
    # one-root forms meet), around the 1e30 switch to cbrt(Q), and beyond
    # float32's range (3.4e38)
    c = np.concatenate([
        np.logspace(-300, 40, 120), np.logspace(-46, -37, 20), [0.0],
        1 + np.logspace(-16, -1, 16), 1 - np.logspace(-16, -1, 16),
        [1e30 * (1 - 1e-15), 1e30, 1e30 * (1 + 1e-15), 3.4e38, 3.5e38],
    ])
    if sign > 0:
        c = c[c > 0]  # p > 0 and Q = 0: no positive root
    got = depressed_cubic_root(1.0, 3.0 * sign, 2 * c)
    kw = dict(mass_kg=1.0, crr=0.0, cda_m2=2.0, rho_kg_m3=1.0, g_ms2=3.0)  # a = 1, b = 3 s
    want = np.array([speed_decimal(2 * x, float(sign), **kw) for x in c])
    np.testing.assert_allclose(got, want, rtol=1e-15, atol=0)  # full double precision


def test_edge_with_no_rolling_resistance_and_tiny_slope():
    # crr = 0 and a grade of 1e-300: |p| ~ 1e-297, so r^3 underflows; the
    # root is cbrt(2 P / (rho cda)) to ~1e-200 relative.  (This used to be
    # reported as "the rider would stop".)
    kw = dict(ECMI, crr=0.0)
    for grade in (1e-300, -1e-300, 5e-324, 1e-200, 1e-160):
        want = (2 * 100.0 / (1.2 * 0.39)) ** (1 / 3)
        assert float(speed_from_power(100.0, grade, **kw)) == pytest.approx(want, rel=1e-15)


def test_flat_road_without_rolling_resistance_closed_form():
    # crr = 0, s = 0: P = 1/2 rho cda v^3, v = (2 P / (rho cda))^(1/3)
    power = np.array([1.0, 100.0, 250.0, 435.0, 1200.0])
    want = np.cbrt(2 * power / (1.2 * 0.39))
    got = speed_from_power(power, 0.0, **dict(ECMI, crr=0.0))
    np.testing.assert_allclose(got, want, rtol=1e-14)  # a few ulps: cbrt and one multiply


def test_flat_road_real_cardano_closed_form():
    # s = 0, crr > 0: p > 0 so D > 0, one real root; real Cardano in double
    # precision has no harmful cancellation at these powers (c = O(1)).
    a, b = 0.5 * 1.2 * 0.39, 80 * 9.81 * 0.003
    for power in (50.0, 200.0, 435.0, 1000.0):
        p, q = b / a, power / a
        d = math.sqrt((q / 2) ** 2 + (p / 3) ** 3)
        want = math.cbrt(q / 2 + d) + math.cbrt(q / 2 - d)
        assert float(speed_from_power(power, 0.0, **ECMI)) == pytest.approx(want, rel=1e-12)


def test_coasting_descent_is_terminal_speed():
    # P = 0: v (m g (crr + s) + 1/2 rho cda v^2) = 0, v = sqrt(2 m g (-(crr + s)) / (rho cda))
    grade = np.linspace(-0.30, -0.004, 50)
    want = np.sqrt(2 * 80 * 9.81 * (-(0.003 + grade)) / (1.2 * 0.39))
    got = speed_from_power(np.zeros_like(grade), grade, **ECMI)
    np.testing.assert_allclose(got, want, rtol=1e-14)  # sqrt and a Newton step: ulps


def test_hand_computed_case():
    # 5 % climb at 5 m/s with the report's rider:
    #   rolling + gravity: m g (crr + s) v = 80 * 9.81 * 0.053 * 5
    #                    = 784.8 * 0.053 * 5 = 41.5944 * 5 = 207.972 W
    #   air:             1/2 rho cda v^3 = 0.5 * 1.2 * 0.39 * 125 = 0.234 * 125 = 29.25 W
    #   total P = 237.222 W, so 237.222 W on 5 % gives 5 m/s.
    assert float(speed_from_power(237.222, 0.05, **ECMI)) == pytest.approx(5.0, rel=1e-12)
    assert float(power_from_speed(5.0, 0.05, **ECMI)) == pytest.approx(237.222, rel=1e-12)
    # -10 % descent at 20 m/s:
    #   784.8 * (0.003 - 0.1) * 20 = 784.8 * -0.097 * 20 = -76.1256 * 20 = -1522.512 W
    #   0.234 * 8000 = 1872 W;  P = 349.488 W
    assert float(speed_from_power(349.488, -0.10, **ECMI)) == pytest.approx(20.0, rel=1e-12)


def test_power_from_speed_round_trip():
    power, grade = grid()
    speed = speed_from_power(power, grade, **ECMI)
    back = power_from_speed(speed, grade, **ECMI)
    # the two terms of eq. (7) can cancel (a coasting descent: +-12 kW making
    # 0 W); the round-trip error is ulps of the terms, not of P
    scale = np.abs(80 * 9.81 * (0.003 + grade) * speed) + 0.234 * speed**3
    assert np.all(np.abs(back - power) <= 1e-12 * scale)
    # and the other way, speeds 1 .. 30 m/s wherever they need power >= 0
    v, s = np.meshgrid(np.linspace(1, 30, 30), np.linspace(-0.3, 0.3, 31))
    p = power_from_speed(v, s, **ECMI)
    ok = p >= 0
    np.testing.assert_allclose(speed_from_power(p[ok], s[ok], **ECMI), v[ok], rtol=1e-12)


def test_power_from_speed_may_be_negative_on_descent():
    # 30 m/s on -20 %: 784.8 * -0.197 * 30 + 0.234 * 27000 = -4638.168 + 6318 = 1679.832 W
    assert float(power_from_speed(30.0, -0.2, **ECMI)) == pytest.approx(1679.832, rel=1e-12)
    # 10 m/s on -20 %: -1546.056 + 234 = -1312.056 W: the rider must brake
    assert float(power_from_speed(10.0, -0.2, **ECMI)) == pytest.approx(-1312.056, rel=1e-12)


def test_rider_wrappers_use_rider_fields():
    rider = get_preset("ecmi2009").replace(mass_kg=70.0, cda_m2=0.3, crr=0.004)
    kw = dict(mass_kg=70.0, crr=0.004, cda_m2=0.3, rho_kg_m3=1.2, g_ms2=9.81)
    assert float(rider_speed(300.0, 0.02, rider)) == float(speed_from_power(300.0, 0.02, **kw))
    assert float(rider_power(8.0, 0.02, rider)) == float(power_from_speed(8.0, 0.02, **kw))


def test_zero_power_where_rider_would_stop_names_segment():
    power = [300.0, 0.0, 0.0, 0.0]
    grade = [0.05, -0.05, 0.01, 0.0]  # segment 3 is a climb at zero power
    with pytest.raises(InputError, match=r"^segment 3: the rider would stop"):
        speed_from_power(power, grade, **ECMI)
    # s = -crr exactly: gravity balances rolling resistance, no motion
    with pytest.raises(InputError, match=r"^segment 2: "):
        speed_from_power([0.0, 0.0], [-0.1, -0.003], **ECMI)


@pytest.mark.parametrize("power, grade, msg", [
    ([100.0, -1.0], [0.0, 0.0], r"^segment 2: power must be finite and non-negative, got -1.0$"),
    ([100.0, 100.0, np.nan], 0.0, r"^segment 3: power must be finite and non-negative, got nan$"),
    (np.inf, [0.0, 0.1], r"^segment 1: power .* got inf$"),
    ([100.0, 100.0], [0.0, np.nan], r"^segment 2: grade must be finite, got nan$"),
])
def test_bad_power_or_slope_names_segment(power, grade, msg):
    with pytest.raises(InputError, match=msg):
        speed_from_power(power, grade, **ECMI)


@pytest.mark.parametrize("field", ["mass_kg", "cda_m2", "rho_kg_m3", "g_ms2"])
def test_non_positive_parameters_rejected(field):
    with pytest.raises(InputError, match="must be positive"):
        speed_from_power(100.0, 0.0, **dict(ECMI, **{field: 0.0}))


def test_broadcasting_and_shape():
    v = speed_from_power(np.full((3, 4), 300.0), np.linspace(-0.1, 0.1, 4), **ECMI)
    assert v.shape == (3, 4)
    np.testing.assert_array_equal(v[0], v[2])
    assert np.ndim(speed_from_power(300.0, 0.0, **ECMI)) == 0


# -- properties ------------------------------------------------------------
riders = st.fixed_dictionaries({
    "mass_kg": st.floats(40, 150),
    "crr": st.floats(0.0, 0.02),
    "cda_m2": st.floats(0.15, 0.8),
    "rho_kg_m3": st.floats(0.9, 1.4),
    "g_ms2": st.just(9.81),
})
# zero, or at least 1 mW: at subnormal powers (5e-324 W) the speed itself
# underflows to 0 and the rider is, numerically, stopped
powers = st.one_of(st.just(0.0), st.floats(1e-3, 2000.0))
grades = st.floats(-0.5, 0.5)


def _moving(power, grade, kw):
    return power > 0 or grade < -kw["crr"]


@settings(max_examples=200, deadline=None)
@given(kw=riders, power=powers, grade=grades)
def test_speed_positive_finite_and_a_root(kw, power, grade):
    if not _moving(power, grade, kw):
        with pytest.raises(InputError, match="would stop"):
            speed_from_power(power, grade, **kw)
        return
    v = float(speed_from_power(power, grade, **kw))
    assert math.isfinite(v) and v > 0
    lin = kw["mass_kg"] * kw["g_ms2"] * (kw["crr"] + grade) * v
    cub = 0.5 * kw["rho_kg_m3"] * kw["cda_m2"] * v**3
    # residual of eq. (7) within ulps of its terms
    assert abs(lin + cub - power) <= 1e-12 * (abs(lin) + cub + power)


@settings(max_examples=200, deadline=None)
@given(kw=riders, p1=powers, p2=powers, grade=grades)
def test_speed_increases_with_power(kw, p1, p2, grade):
    lo, hi = sorted((p1, p2))
    if not _moving(lo, grade, kw) or hi - lo <= 1e-9 * hi:
        return
    v_lo, v_hi = speed_from_power([lo, hi], grade, **kw)
    assert v_hi > v_lo


@settings(max_examples=200, deadline=None)
@given(kw=riders, power=powers, s1=grades, s2=grades)
def test_speed_decreases_with_slope(kw, power, s1, s2):
    lo, hi = sorted((s1, s2))
    if not _moving(power, hi, kw) or hi - lo <= 1e-9:
        return
    v_lo, v_hi = speed_from_power(power, [lo, hi], **kw)
    assert v_lo > v_hi


@settings(max_examples=50, deadline=None)
@given(kw=riders, data=st.lists(st.tuples(st.floats(1.0, 2000.0), grades), min_size=1, max_size=50))
def test_vectorised_equals_elementwise(kw, data):
    power, grade = map(np.array, zip(*data))
    v = speed_from_power(power, grade, **kw)
    one = [float(speed_from_power(p, s, **kw)) for p, s in data]
    np.testing.assert_allclose(v, one, rtol=1e-15)
