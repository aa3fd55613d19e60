"""Exertion of the three-parameter critical-power model (report section 4).

The rate is checked against values worked by hand; the vectorised Lindley
recursion against the plain loop and against a port of the report's MATLAB
``isExhaustion`` (appendix A), which knows nothing of the recursion.
"""
from __future__ import annotations

import numpy as np
import pytest

from pacing import Course, InputError, get_preset, simulate
from pacing.fatigue import cumulative_exertion, exertion_rate, exertion_recursive, rider_exertion_rate

ECMI = dict(pmax_w=1234.0, cp_w=435.0, awc_j=1.243e4)


def is_exhaustion(E) -> bool:
    """The report's MATLAB ``isExhaustion``, line by line, given ``E = t .* R``.

    ::

        n = length(E);
        for i = 1:n
           if any(cumsum(E(i:n)) > 1)
               bool = 1; return
           else
               bool = 0;
           end
        end
    """
    E = np.asarray(E, dtype=float)
    n = len(E)
    for i in range(n):
        if np.any(np.cumsum(E[i:n]) > 1):
            return True
    return False


# -- rate ------------------------------------------------------------------
def test_rate_by_hand():
    # R(P) = (Pm - P0)(P - P0) / (A (Pm - P)), Pm - P0 = 799 W, A = 12430 J
    # P = P0: no exertion
    assert exertion_rate(435.0, **ECMI) == 0.0
    # P = 834.5 W, half-way: P - P0 = Pm - P = 399.5, R = 799 / 12430 = 0.0642799678...
    assert exertion_rate(834.5, **ECMI) == pytest.approx(799 / 12430, rel=1e-15)
    # P = 600 W: 799 * 165 / (12430 * 634) = 131835 / 7880620 = 0.0167290137...
    assert exertion_rate(600.0, **ECMI) == pytest.approx(131835 / 7880620, rel=1e-15)
    assert exertion_rate(600.0, **ECMI) == pytest.approx(0.0167290137, rel=1e-9)
    # so eq. (10) gives 7880620 / 131835 = 59.7764 s to exhaustion at 600 W
    assert 1 / exertion_rate(600.0, **ECMI) == pytest.approx(59.7764, abs=1e-4)
    # P = 0: recovery, 799 * (-435) / (12430 * 1234) = -347565 / 15338620 = -0.0226594...
    assert exertion_rate(0.0, **ECMI) == pytest.approx(-347565 / 15338620, rel=1e-15)
    # 300 W: 799 * (-135) / (12430 * 934) = -107865 / 11609620 = -0.00929100...
    assert exertion_rate(300.0, **ECMI) == pytest.approx(-107865 / 11609620, rel=1e-15)


def test_rate_vectorised_and_rider_wrapper():
    power = np.array([0.0, 300.0, 435.0, 600.0, 834.5])
    want = np.array([exertion_rate(p, **ECMI) for p in power])
    np.testing.assert_array_equal(exertion_rate(power, **ECMI), want)
    np.testing.assert_array_equal(rider_exertion_rate(power, get_preset("ecmi2009")), want)


def test_rate_increases_towards_pmax():
    power = np.linspace(0, 1233.9, 500)
    assert np.all(np.diff(exertion_rate(power, **ECMI)) > 0)


def test_rate_at_or_above_pmax_names_segment():
    with pytest.raises(InputError, match=r"^segment 3: power 1234 W reaches the maximum power 1234 W"):
        exertion_rate([400.0, 1000.0, 1234.0, 1300.0], **ECMI)


# -- recursion -------------------------------------------------------------
def test_cumulative_exertion_by_hand():
    # E = max(0, E + x): 0.5; max(0, -0.5) = 0; 0.3; 0.3 + 0.8 = 1.1; 1.1 - 0.2 = 0.9
    x = [0.5, -1.0, 0.3, 0.8, -0.2]
    want = [0.5, 0.0, 0.3, 1.1, 0.9]
    np.testing.assert_allclose(cumulative_exertion(x), want, rtol=0, atol=1e-15)
    np.testing.assert_allclose(exertion_recursive(x), want, rtol=0, atol=1e-15)
    assert cumulative_exertion([-1.0, -2.0]).tolist() == [0.0, 0.0]
    assert cumulative_exertion([]).shape == (0,)


def _random_increments(rng, n):
    """Mixed efforts and recoveries, scaled so the max window sum is O(1)."""
    kind = rng.integers(0, 3)
    if kind == 0:
        x = rng.normal(0.0, 1.0, n)
    elif kind == 1:
        x = rng.uniform(-1.0, 1.0, n) + rng.normal(0.0, 0.2)
    else:  # long efforts with bursts of recovery
        x = np.where(rng.random(n) < 0.8, rng.exponential(1.0, n), -rng.exponential(3.0, n))
    return x * rng.uniform(0.01, 0.5)


def test_vectorised_equals_loop_on_random_data():
    rng = np.random.default_rng(20090731)
    for _ in range(300):
        x = _random_increments(rng, int(rng.integers(1, 400)))
        fast, loop = cumulative_exertion(x), exertion_recursive(x)
        # the closed form subtracts partial sums, the loop adds; they differ
        # by rounding of sums of O(100) terms of O(1): allow 1e-12 absolute
        np.testing.assert_allclose(fast, loop, rtol=0, atol=1e-12)
        assert np.all(fast >= 0)


def test_max_exertion_above_one_iff_matlab_is_exhaustion():
    """Away from the threshold: any float data, a margin of 1e-9 decides."""
    rng = np.random.default_rng(7)
    seen = {True: 0, False: 0}
    for _ in range(400):
        x = _random_increments(rng, int(rng.integers(1, 120)))
        m = cumulative_exertion(x).max()
        if abs(m - 1.0) < 1e-9:
            continue  # too close to call in floating point; see the exact test
        verdict = is_exhaustion(x)
        assert (m > 1.0) == verdict
        seen[verdict] += 1
    assert min(seen.values()) > 100  # both outcomes are well represented


def test_max_exertion_iff_is_exhaustion_at_the_threshold_exactly():
    """Near the threshold with dyadic data, where every sum is exact.

    Increments are integers times 2**-j (j <= 40, |k| < 2**19), so every
    partial or window sum of up to 200 of them is exact in binary floating
    point: both checks see the same numbers, and the largest window sum can
    be put exactly on 1 - 2**-20, 1 (not exhausted: MATLAB tests "> 1") or
    1 + 2**-20 (exhausted).
    """
    rng = np.random.default_rng(1234)
    unit = 2.0**-20
    seen = {"below": 0, "at": 0, "above": 0}
    for _ in range(300):
        n = int(rng.integers(1, 200))
        x = rng.integers(-(2**19), 2**19, n) * unit
        if cumulative_exertion(x).max() <= 0:
            x[0] = unit  # at least one positive window
        target = 1.0 + int(rng.integers(-1, 2)) * unit
        # halve (exact) until the worst window is at most the target ...
        while cumulative_exertion(x).max() > target:
            x = x / 2
        e = cumulative_exertion(x)
        # ... then raise the last increment of the worst window onto it: the
        # windows through that segment rise by the same amount, the rest
        # stay below, so the largest window sum is the target exactly
        x[int(np.argmax(e))] += target - e.max()
        m = cumulative_exertion(x).max()
        assert m == target
        assert exertion_recursive(x).max() == m  # exact arithmetic: identical
        assert (m > 1.0) == is_exhaustion(x)
        seen["below" if m < 1 else "at" if m == 1 else "above"] += 1
    assert min(seen.values()) > 60


def test_final_and_max_exertion_of_a_simulation_by_hand():
    # flat 1000 m then a 1000 m climb of 8 % (horizontal), at P0 then 600 W
    course = Course([0.0, 1000.0, 2000.0], [0.0, 0.0, 0.0], [0.0, 0.0, 80.0])
    rider = get_preset("ecmi2009")
    result = simulate(course, rider, [435.0, 600.0])
    # at critical power exertion stays 0; on the climb E = R(600) t_2
    t2 = result.time_s[1]
    assert result.exertion[0] == 0.0
    assert result.final_exertion == pytest.approx(131835 / 7880620 * t2, rel=1e-13)
    assert result.max_exertion == result.final_exertion
    # recovery afterwards: 300 W on a third, flat, segment lowers E but not below 0
    course3 = Course([0.0, 1000.0, 2000.0, 2500.0], [0.0] * 4, [0.0, 0.0, 80.0, 80.0])
    r3 = simulate(course3, rider, [435.0, 600.0, 300.0])
    assert r3.max_exertion == pytest.approx(result.final_exertion, rel=1e-13)
    want = max(0.0, result.final_exertion - 107865 / 11609620 * r3.time_s[2])
    assert r3.final_exertion == pytest.approx(want, rel=1e-13, abs=1e-15)
    assert 0 < r3.final_exertion < r3.max_exertion
