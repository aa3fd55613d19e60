"""The road filter (pacing.roadprofile) against roads built by hand: straight grades, vertical curves, noise.

Each test builds a road whose profile is known exactly (straight grades
joined by vertical curves, the way roads are built), spoils a record of
it the way devices do, and checks what the filter recovers, with the
tolerance and its reason.  The linear program itself is checked against
an independent evaluation of its objective: no feasible perturbation of
the solution may lower it (the program is convex, so that is the optimum).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from pacing import InputError
from pacing import roadprofile
from pacing.roadprofile import road_profile, sample_weights, trend_weight


def road(s_m, grades, breaks_m, z0=500.0):
    """A profile of straight grades `grades` changing at `breaks_m` (sharp breaks), evaluated at `s_m`."""
    s = np.asarray(s_m, dtype=float)
    edges = np.concatenate([[0.0], breaks_m, [np.inf]])
    z = np.full(len(s), z0)
    for g, a, b in zip(grades, edges[:-1], edges[1:]):
        z += g * np.clip(s - a, 0.0, b - a)
    return z


def profile(s, z, **kw):
    opts = {"smooth_m": 100.0, "max_grade": 0.25, "curve_m": 3.0, **kw}
    grid, h, info = road_profile(s, z, **opts)
    return grid, h, info


def test_a_clean_road_comes_back():
    s = np.arange(0.0, 6000.0, 8.0)  # a 1 Hz record at 29 km/h
    z = road(s, [0.02, 0.08, -0.05, 0.0], [1500.0, 3000.0, 4500.0])
    grid, h, info = profile(s, z)
    truth = road(grid, [0.02, 0.08, -0.05, 0.0], [1500.0, 3000.0, 4500.0])
    # the filter rounds each grade break into a vertical curve of at most a few hundred metres
    # (the L1 trend term, not the bound K, sets its length): elsewhere the record is returned to a decimetre
    far = np.min(np.abs(grid[:, None] - np.array([1500.0, 3000.0, 4500.0])[None, :]), axis=1) > 200.0
    assert np.max(np.abs(h - truth)[far]) < 0.1
    assert np.max(np.abs(h - truth)) < 2.0
    assert info["down_weighted"] == 0.0  # a clean record is nowhere weighed as noise


def test_the_bounds_hold_on_the_grid():
    rng = np.random.default_rng(16)
    s = np.arange(0.0, 5000.0, 5.0)
    z = road(s, [0.30, -0.30, 0.30], [1000.0, 2500.0]) + rng.normal(0.0, 3.0, len(s))
    grid, h, _ = profile(s, z, max_grade=0.20, curve_m=5.0)
    g = np.diff(h) / np.diff(grid)
    assert np.max(np.abs(g)) <= 0.20 + 1e-9
    dx = grid[1] - grid[0]
    assert np.max(np.abs(np.diff(g))) <= dx / (100 * 5.0) + 1e-9


def test_undulations_shorter_than_smooth_m_go_longer_ones_stay():
    """The weight lam = W^2 / (8 pi): undulations of wavelength W/2 are taken out, 4 W kept."""
    s = np.arange(0.0, 8000.0, 5.0)
    W = 200.0
    for wavelength, kept in ((W / 2, False), (4 * W, True)):
        z = 300.0 + 3.0 * np.sin(2 * np.pi * s / wavelength)
        grid, h, _ = road_profile(s, z, smooth_m=W, max_grade=None, curve_m=None, steep_grade=None, adaptive=False)
        inner = (grid > 1000) & (grid < 7000)
        amplitude = 0.5 * np.ptp(h[inner])
        if kept:
            assert amplitude > 2.0, amplitude  # most of the 3 m stays
        else:
            assert amplitude < 0.5, amplitude  # next to nothing stays
    assert trend_weight(W) == pytest.approx(W * W / (8 * math.pi))


def test_spikes_steps_and_gaps_leave_no_wall():
    rng = np.random.default_rng(2026)
    s = np.arange(0.0, 10_000.0, 8.0)
    truth = road(s, [0.03, 0.06, 0.01], [3000.0, 6000.0])
    z = truth + rng.normal(0.0, 0.3, len(s))
    z[400] += 40.0  # a single bad sample
    z[700:703] -= 25.0  # a three-sample dip
    z[900:960] = np.nan  # 480 m without elevation
    grid, h, _ = profile(s, z)
    on = np.interp(s, grid, h)
    # the median ignores the spike and the dip: the profile stays within a metre of the road there
    for i in (400, 701):
        assert abs(on[i] - truth[i]) < 1.0
    # across the gap the road's own shape (a straight grade) carries it, to within the noise
    gap = slice(900, 960)
    assert np.max(np.abs(on[gap] - truth[gap])) < 1.0
    assert np.max(np.abs(np.diff(h) / np.diff(grid))) < 0.08  # no wall anywhere: the road's steepest is 6 %


@pytest.mark.parametrize("length_m, grade", [(200.0, 0.20), (600.0, 0.20), (1000.0, 0.25)])
def test_real_walls_stay(length_m, grade):
    """A wall of the record that holds over hundreds of metres is followed, however steep (within the cap)."""
    s = np.arange(0.0, 6000.0, 8.0)
    wall = road(s, [0.0, grade, 0.0], [1500.0, 1500.0 + length_m])
    grid, h, _ = profile(s, wall)
    g = np.diff(h) / np.diff(grid)
    assert np.max(g) == pytest.approx(grade, abs=0.005)
    top = np.interp(1500.0 + length_m + 300.0, grid, h)
    assert top == pytest.approx(500.0 + grade * length_m, abs=0.5)  # and the height it climbs


def test_a_step_is_no_wall():
    """A barometer re-calibrated by 20 m between two samples: spread within the steep-grade threshold, not a wall."""
    s = np.arange(0.0, 4000.0, 8.0)
    step = road(s, [0.0], []) + np.where(s > 2000, 20.0, 0.0)
    grid, h, _ = profile(s, step)
    assert np.max(np.abs(np.diff(h) / np.diff(grid))) <= roadprofile.STEEP_GRADE + 1e-6
    assert np.interp(3000.0, grid, h) == pytest.approx(520.0, abs=0.5)


def test_noisy_stretches_weigh_less():
    """Multipath of 12 m over 15 s in the middle third: there the road's shape decides, elsewhere the record."""
    rng = np.random.default_rng(5)
    s = np.arange(0.0, 15_000.0, 8.0)
    truth = road(s, [0.02, -0.03], [7500.0])
    wander = np.zeros(len(s))
    a = math.exp(-1 / 15.0)
    for i in range(1, len(s)):
        wander[i] = a * wander[i - 1] + rng.normal(0.0, 12.0 * math.sqrt(1 - a * a))
    bad = (s > 5000) & (s < 10_000)
    z = truth + np.where(bad, wander, 0.0) + rng.normal(0.0, 0.2, len(s))
    grid, h, info = profile(s, z)
    noise = np.interp(s, grid, info["noise_m"])
    assert np.median(noise[bad]) > 5.0 and np.median(noise[s < 4000]) == roadprofile.NOISE_FLOOR_M
    # grades over 100 m where the record wanders by +-12 m: the true ones are +2 and -3 %
    x = np.arange(5500.0, 9500.0, 100.0)
    true_g = np.where(x[:-1] < 7500, 0.02, -0.03)
    err = np.diff(np.interp(x, grid, h)) / 100.0 - true_g
    g_u, h_u, _ = road_profile(s, z, smooth_m=100.0, max_grade=0.25, curve_m=3.0, adaptive=False)
    err_u = np.diff(np.interp(x, g_u, h_u)) / 100.0 - true_g
    # weighed by the noise, the grades are within a few per cent (RMS 2 % with this seed); unweighted, the
    # profile follows the wander (RMS 9 %): the weighting is what helps, by a factor of more than 3
    assert np.sqrt(np.mean(err ** 2)) < 0.03
    assert np.sqrt(np.mean(err_u ** 2)) > 3 * np.sqrt(np.mean(err ** 2))


@pytest.mark.parametrize("block_m, block_samples", [(3000.0, 10 ** 9), (1e9, 250)])
def test_blocks_have_no_seams(block_m, block_samples, monkeypatch):
    """A course longer (3 km blocks) or denser (250 samples a block) than a block, with 1 km of look-ahead,
    against the one program of the whole."""
    rng = np.random.default_rng(9)
    s = np.arange(0.0, 12_000.0, 10.0)
    z = road(s, [0.04, -0.02, 0.05], [4000.0, 8000.0]) + rng.normal(0.0, 0.5, len(s))
    monkeypatch.setattr(roadprofile, "BLOCK_M", block_m)
    monkeypatch.setattr(roadprofile, "BLOCK_SAMPLES", block_samples)
    monkeypatch.setattr(roadprofile, "OVERLAP_M", 1000.0)
    calls = []
    monkeypatch.setattr(roadprofile, "_solve_block", lambda *a, _f=roadprofile._solve_block: calls.append(1) or _f(*a))
    grid, h, _ = profile(s, z, adaptive=False)
    assert len(calls) >= 4
    monkeypatch.setattr(roadprofile, "BLOCK_M", 1e9)
    monkeypatch.setattr(roadprofile, "BLOCK_SAMPLES", 10 ** 9)
    grid1, h1, _ = profile(s, z, adaptive=False)
    # the blocks see 1 km ahead; what lies beyond can only move the profile by a little
    assert np.max(np.abs(h - h1)) < 0.2
    g = np.diff(h) / np.diff(grid)
    assert np.max(np.abs(np.diff(g))) <= (grid[1] - grid[0]) / 300 + 1e-9  # the curve bound holds across seams


def _highs_profile(grid, s, z, w, lam, cap, bend, steep):
    """The same linear program written out for HiGHS (scipy.optimize.linprog): the oracle of the interior point."""
    import scipy.sparse as sp
    from scipy.optimize import linprog

    m, dx, n = len(grid) - 1, grid[1] - grid[0], len(s)
    nk = m - 1
    pos = np.clip((s - grid[0]) / dx, 0.0, m)
    j = np.minimum(np.floor(pos).astype(int), m - 1)
    f = pos - j
    rows = np.arange(n)
    A = sp.csr_matrix((np.r_[1 - f, f], (np.r_[rows, rows], np.r_[j, j + 1])), shape=(n, m + 1))
    D1 = sp.diags([-np.ones(m), np.ones(m)], [0, 1], shape=(m, m + 1)) / dx
    D2 = sp.diags([np.ones(nk), -2 * np.ones(nk), np.ones(nk)], [0, 1, 2], shape=(nk, m + 1)) / dx
    zero = lambda r, c: sp.csr_matrix((r, c))  # noqa: E731
    # variables: h (m + 1), misfits e+ e- (n), grade breaks k+ k- (nk), steepness u (m)
    a_eq = sp.vstack([sp.hstack([A, sp.identity(n), -sp.identity(n), zero(n, 2 * nk + m)]),
                      sp.hstack([D2, zero(nk, 2 * n), -sp.identity(nk), sp.identity(nk), zero(nk, m)])])
    pad = zero(m, 2 * n + 2 * nk)
    ub = sp.vstack([sp.hstack([D1, pad, zero(m, m)]), sp.hstack([-D1, pad, zero(m, m)]),
                    sp.hstack([D1, pad, -sp.identity(m)]), sp.hstack([-D1, pad, -sp.identity(m)])])
    rhs = np.r_[np.full(2 * m, cap), np.full(2 * m, steep[0])]
    bounds = [(None, None)] * (m + 1) + [(0, None)] * (2 * n) + [(0, bend)] * (2 * nk) + [(0, None)] * m
    cost = np.r_[np.zeros(m + 1), w, w, np.full(2 * nk, lam), np.full(m, steep[1] * dx)]
    res = linprog(cost, A_ub=ub.tocsc(), b_ub=rhs, A_eq=a_eq.tocsc(), b_eq=np.r_[z, np.zeros(nk)], bounds=bounds,
                  method="highs")
    assert res.status == 0, res.message
    return res.x[:m + 1]


@pytest.mark.parametrize("seed", [9, 10])
def test_a_long_course_is_one_program_at_its_optimum(seed):
    """12 km of a noisy road with a spike and a dip, as one program: its objective is HiGHS's to 1e-7."""
    rng = np.random.default_rng(seed)
    s = np.arange(0.0, 12_000.0, 7.0)
    z = road(s, [0.04, -0.02, 0.11], [4000.0, 8000.0]) + rng.normal(0.0, 1.5, len(s))
    z[300] += 40.0
    z[900:905] -= 20.0
    grid, h, _ = profile(s, z, adaptive=False)
    dx = grid[1] - grid[0]
    args = (s, z, sample_weights(s), trend_weight(100.0), 0.25, dx / 300.0,
            (roadprofile.STEEP_GRADE, roadprofile.STEEP_COST_M))
    best = _highs_profile(grid, *args)
    value, feasible = _objective(grid, h, *args)
    reference, _ = _objective(grid, best, *args)
    assert feasible
    assert value == pytest.approx(reference, rel=1e-7)
    assert np.max(np.abs(h - best)) < 0.5  # where the optimum is not unique the two may differ, not by metres


def _objective(grid, h, s, z, w, lam, cap, bend, steep):
    """The program's objective and feasibility, computed here without the solver."""
    dx = grid[1] - grid[0]
    g = np.diff(h) / dx
    k = np.diff(g)
    feasible = np.all(np.abs(g) <= cap + 1e-9) and np.all(np.abs(k) <= bend + 1e-9)
    value = (np.sum(w * np.abs(z - np.interp(s, grid, h))) + lam * np.sum(np.abs(k))
             + steep[1] * dx * np.sum(np.clip(np.abs(g) - steep[0], 0, None)))
    return value, feasible


def test_the_solution_is_optimal():
    rng = np.random.default_rng(1)
    s = np.sort(rng.uniform(0.0, 400.0, 60))
    s[0] = 0.0
    z = 100 + 0.1 * s + rng.normal(0.0, 2.0, len(s))
    z[20] += 15.0
    grid, h, _ = road_profile(s, z, smooth_m=50.0, max_grade=0.25, curve_m=2.0, adaptive=False)
    w = sample_weights(s)
    args = (s, z, w, trend_weight(50.0), 0.25, (grid[1] - grid[0]) / 200.0,
            (roadprofile.STEEP_GRADE, roadprofile.STEEP_COST_M))
    best, ok = _objective(grid, h, *args)
    assert ok
    for _ in range(3000):
        trial = h + rng.normal(0.0, 0.05, len(h)) * (rng.random(len(h)) < 0.2)
        value, feasible = _objective(grid, trial, *args)
        assert not feasible or value >= best - 1e-6


def test_no_elevation_is_an_error():
    with pytest.raises(InputError, match="no point has an elevation"):
        road_profile([0.0, 10.0, 20.0], [np.nan] * 3, smooth_m=100, max_grade=0.25, curve_m=3, name="c")


@pytest.mark.parametrize("n, size, chunk", [(1, 3, 1 << 20), (7, 29, 1 << 20), (5000, 101, 1 << 20), (5000, 101, 700)])
def test_the_running_median_is_scipys(n, size, chunk, monkeypatch):
    from scipy.ndimage import median_filter

    monkeypatch.setattr(roadprofile, "MEDIAN_CHUNK", chunk)  # 700: six windows at a time
    x = np.random.default_rng(n).normal(size=n)
    np.testing.assert_array_equal(roadprofile.running_median(x, size), median_filter(x, size=size, mode="nearest"))


def test_sample_weights_are_distances():
    np.testing.assert_allclose(sample_weights([0.0, 10.0, 30.0, 60.0]), [5.0, 15.0, 25.0, 15.0])


@pytest.mark.parametrize("gap_km", [30, 1100])
def test_a_long_gap_is_bridged_not_extrapolated(gap_km):
    """A recording gap longer than a block (a jump the cleaning bridges) is the straight line across it.

    Before, a block without samples carried on at the grade where the
    profile was: a 1,100 km jump on a 1 % climb rose 10 km (the fuzz test
    found it as 'z_m = 10001.7 m is outside ...').
    """
    near = np.arange(0.0, 2000.0, 10.0)
    s = np.concatenate([near, gap_km * 1000.0 + near])
    z = np.concatenate([500.0 + 0.01 * near, 520.0 + 0.01 * near])  # climbing at 1 % on both sides
    grid, h, _ = road_profile(s, z, smooth_m=150.0, max_grade=0.25, curve_m=None)
    inside = (grid > 2000.0) & (grid < gap_km * 1000.0)
    assert h[inside].min() >= 500.0 - 1.0 and h[inside].max() <= 540.0 + 1.0
    np.testing.assert_allclose(np.interp(s, grid, h), z, atol=1.0)


def test_altimeter_steps_go_and_walls_stay():
    # a 1 Hz record at 8 m/s of a rolling road with a wall of 22 % ridden at 3 m/s, and two altimeter
    # re-calibrations of +6 m and -4 m between consecutive samples on the flat
    s = np.concatenate([np.arange(0.0, 3000.0, 8.0), 3000.0 + np.arange(0.0, 300.0, 3.0),
                        3300.0 + np.arange(0.0, 4000.0, 8.0)])
    t = np.arange(len(s), dtype=float)
    truth = road(s, [0.01, 0.22, -0.02], [3000.0, 3300.0])
    z = truth + 6.0 * (s > 1500.0) - 4.0 * (s > 5000.0)
    z_out, steps = roadprofile.altimeter_steps(s, z, t)
    np.testing.assert_allclose(np.sort(steps), [-4.0, 6.0], atol=0.3)  # less the road's own 8 cm of grade
    assert np.max(np.abs(np.diff(z_out - truth))) < 0.3  # the record has the road's grades again, the wall's too
    # a route (no time stamps) keeps its elevations: the check needs the one-second interval of a recording
    z_route, none = roadprofile.altimeter_steps(s, z, np.full(len(s), np.nan))
    assert len(none) == 0 and np.array_equal(z_route, z)
    # a stretch of multipath (a jump every few samples) is noise, left to the reweighting, not a string of steps
    rng = np.random.default_rng(3)
    noisy = truth + np.where((s > 5500) & (s < 6500), rng.normal(0.0, 10.0, len(s)), 0.0)
    _, many = roadprofile.altimeter_steps(s, noisy, t)
    assert len(many) == 0


def test_a_step_does_not_become_a_ramp():
    # without the step removal the L1 fit follows a persistent step with a ramp of up to 25 % (the bound)
    s = np.arange(0.0, 4000.0, 8.0)
    z = road(s, [0.03], []) + 8.0 * (s > 2000.0)
    grid, h, _ = profile(s, roadprofile.altimeter_steps(s, z, np.arange(len(s), dtype=float))[0])
    assert np.max(np.abs(np.diff(h) / np.diff(grid) - 0.03)) < 0.005
    grid, h, _ = profile(s, z)
    assert np.max(np.diff(h) / np.diff(grid)) > 0.06  # the ramp the step made before


@pytest.mark.parametrize("name", ["riderman-itt-17km-course.gpx", "stuttgart-21km-power-hr.gpx",
                                  "nice-couillole-stage-course.gpx"])
def test_real_records_profile_with_any_options(name, monkeypatch):
    """A route and two rides, without smoothing and without bounds too: every program converges, feasible.

    Without smoothing the program is degenerate (the tie-break alone shapes the profile between samples);
    an interior-point run can jam at the boundary there, and ends at its best iterate (`banded_lp.LOOSE`).
    """
    from pacing import banded_lp, read_course

    from .conftest import shared_real

    records = []
    monkeypatch.setattr(roadprofile, "road_profile", lambda s, z, **kw: records.append((s, z)) or road_profile(s, z, **kw))
    read_course(shared_real(name), segment_length_m=100)
    monkeypatch.undo()
    s, z = records[0]
    solved = []
    monkeypatch.setattr(banded_lp, "solve", lambda *a, _f=banded_lp.solve, **k: solved.append(_f(*a, **k)) or solved[-1])
    for smooth, cap, curve in ((0.0, None, None), (0.0, 0.25, None), (0.0, 0.08, 3.0), (400.0, None, 20.0)):
        grid, h, _ = road_profile(s, z, smooth_m=smooth, max_grade=cap, curve_m=curve)
        g = np.diff(h) / np.diff(grid)
        assert np.isfinite(h).all()
        if cap:
            assert np.max(np.abs(g)) <= cap + 1e-6
        if curve:
            assert np.max(np.abs(np.diff(g))) <= (grid[1] - grid[0]) / (100 * curve) + 1e-6
    assert len(solved) == 8 and all(info["gap"] <= 1e-6 * max(1.0, abs(info["objective"])) for _, info in solved)


def test_a_first_block_without_elevations_is_level(monkeypatch):
    """Elevations only from 3.5 km on, blocks of 1 km: the stretch before is level at the first height."""
    monkeypatch.setattr(roadprofile, "BLOCK_M", 1000.0)
    monkeypatch.setattr(roadprofile, "OVERLAP_M", 1000.0)
    s = np.arange(0.0, 5000.0, 10.0)
    z = np.where(s < 3500, np.nan, 100 + 0.02 * s)
    grid, h, _ = road_profile(s, z, smooth_m=100, max_grade=0.25, curve_m=3, adaptive=False)
    assert np.all(h[grid < 2000] == 170.0) and abs(np.interp(4500.0, grid, h) - 190.0) < 0.5


def test_a_program_that_fails_is_a_one_line_input_error(monkeypatch):
    from pacing import banded_lp

    def fail(*a, **k):
        raise RuntimeError("banded LP: no convergence after 200 steps")

    monkeypatch.setattr(banded_lp, "solve", fail)
    with pytest.raises(InputError, match=r"^ride.gpx: the road profile's linear program failed .*--elevation savgol"):
        road_profile(np.arange(0.0, 500.0, 10.0), np.zeros(50), smooth_m=100, max_grade=0.25, curve_m=3, name="ride.gpx")
