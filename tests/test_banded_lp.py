"""The banded interior-point method (pacing.banded_lp) against dense algebra and HiGHS.

The bands are checked against the dense matrices they stand for, and the
solver against scipy's HiGHS on the same program written out as a dense
linear program here: the optimal values must agree, and the solution must
be feasible.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

from pacing import banded_lp as bl


def dense(band: bl.Band, size: int) -> np.ndarray:
    out = np.zeros((len(band.start), size))
    for r, (j, c) in enumerate(zip(band.start, band.coef)):
        out[r, j:j + len(c)] = c
    return out


def test_bands_are_their_matrices():
    rng = np.random.default_rng(3)
    size = 12
    s = np.sort(rng.uniform(0.0, 11.0, 9))
    for band in (bl.interpolation(0.0, 1.0, size, s), bl.difference(size, 1), bl.difference(size, 2)):
        B, h, y, omega = dense(band, size), rng.normal(size=size), rng.normal(size=len(band.start)), \
            rng.uniform(0.1, 2.0, len(band.start))
        np.testing.assert_allclose(band(h), B @ h)
        np.testing.assert_allclose(band.transpose(y, size), B.T @ y)
        ab = np.zeros((3, size))
        band.add_gram(ab, omega)
        full = B.T @ np.diag(omega) @ B
        for d in range(3):  # LAPACK's upper band storage: ab[2 - d, j] = full[j - d, j]
            np.testing.assert_allclose(ab[2 - d, d:], np.diag(full, d), atol=1e-12)
    np.testing.assert_allclose(bl.interpolation(0.0, 2.0, 4, [0.0, 3.0, 6.0])(np.array([0.0, 2.0, 4.0, 6.0])),
                               [0.0, 3.0, 6.0])


def highs(size, penalties, bounds):
    """The program of `solve` as a dense LP in (h, v): HiGHS's optimal value."""
    blocks, rhs, costs, nv = [], [], [], sum(len(p.target) for p in penalties)
    at = 0
    for p in penalties:
        B, n = dense(p.band, size), len(p.target)
        e = np.zeros(n) if p.excess is None else np.asarray(p.excess)
        V = np.zeros((n, nv))
        V[np.arange(n), at + np.arange(n)] = 1.0
        blocks += [np.hstack([B, -V]), np.hstack([-B, -V])]
        rhs += [p.target + e, e - p.target]
        if p.excess is not None:
            blocks.append(np.hstack([np.zeros((n, size)), -V]))
            rhs.append(np.zeros(n))
        costs.append(np.broadcast_to(p.cost, (n,)))
        at += n
    for b in bounds:
        B = dense(b.band, size)
        blocks += [np.hstack([B, np.zeros((len(B), nv))]), np.hstack([-B, np.zeros((len(B), nv))])]
        rhs += [b.limit + b.target, b.limit - b.target]
    res = linprog(np.r_[np.zeros(size), np.concatenate(costs)], A_ub=np.vstack(blocks), b_ub=np.concatenate(rhs),
                  bounds=[(None, None)] * (size + nv), method="highs")
    assert res.status == 0, res.message
    return res.fun


def value(h, penalties):
    return sum(float(np.sum(p.cost * np.maximum(np.abs(p.band(h) - p.target)
                                                 - (0.0 if p.excess is None else p.excess), 0.0))) for p in penalties)


@pytest.mark.parametrize("seed", range(6))
def test_the_optimum_is_highs(seed):
    """Random programs of the road profile's shape: a misfit, grade breaks, steep grades beyond an excess, bounds."""
    rng = np.random.default_rng(seed)
    size = int(rng.integers(20, 80))
    n = int(rng.integers(5, 3 * size))
    s = np.sort(rng.uniform(0.0, size - 1.0, n))
    z = np.cumsum(rng.normal(0.0, 1.0, size))[np.minimum(s.astype(int), size - 1)] + rng.normal(0.0, 2.0, n)
    d1, d2 = bl.difference(size, 1), bl.difference(size, 2)
    penalties = [bl.Penalty(bl.interpolation(0.0, 1.0, size, s), z, rng.uniform(0.1, 3.0, n)),
                 bl.Penalty(d2, np.zeros(size - 2), np.full(size - 2, rng.uniform(0.5, 20.0)))]
    if seed % 2:
        penalties.append(bl.Penalty(d1, np.zeros(size - 1), np.full(size - 1, 10.0), np.full(size - 1, 0.5)))
    bounds = [bl.Bound(d1, np.zeros(size - 1), np.full(size - 1, 1.0))]
    if seed % 3:
        bounds.append(bl.Bound(d2, np.zeros(size - 2), np.full(size - 2, 0.3)))
    h, info = bl.solve(size, penalties, bounds)
    assert value(h, penalties) == pytest.approx(highs(size, penalties, bounds), rel=1e-7, abs=1e-7)
    assert info["objective"] == pytest.approx(value(h, penalties), rel=1e-6)
    for b in bounds:
        assert np.all(np.abs(b.band(h) - b.target) <= b.limit + 1e-7)


def test_infeasible_bounds_are_an_error():
    size = 5
    d1 = bl.difference(size, 1)
    # a height that must be 10 at both ends, grades at most 1 and at least ... an interpolation pinned far away
    pin = bl.interpolation(0.0, 1.0, size, [0.0, 4.0])
    bounds = [bl.Bound(d1, np.zeros(size - 1), np.full(size - 1, 1.0)),
              bl.Bound(pin, np.array([0.0, 100.0]), np.full(2, 0.1))]
    with pytest.raises(RuntimeError, match="no convergence"):
        bl.solve(size, [bl.Penalty(d1, np.zeros(size - 1), np.ones(size - 1))], bounds, max_steps=60)


def test_empty_and_free_rows_change_nothing():
    """Rows of zero cost and terms without rows are left out; a cost below zero is an error."""
    size = 6
    rng = np.random.default_rng(4)
    z = rng.normal(size=size)
    pin = bl.interpolation(0.0, 1.0, size, np.arange(size, dtype=float))
    d2 = bl.difference(size, 2)
    cost = np.ones(size)
    h, _ = bl.solve(size, [bl.Penalty(pin, z, cost), bl.Penalty(d2, np.zeros(size - 2), np.full(size - 2, 0.1))])
    cost0 = np.r_[cost, 0.0]
    pin0 = bl.interpolation(0.0, 1.0, size, np.r_[np.arange(size, dtype=float), 2.5])
    empty = bl.Penalty(bl.difference(2, 2), np.zeros(0), np.zeros(0))
    h0, _ = bl.solve(size, [bl.Penalty(pin0, np.r_[z, 50.0], cost0), empty,
                            bl.Penalty(d2, np.zeros(size - 2), np.full(size - 2, 0.1))])
    np.testing.assert_allclose(h0, h, atol=1e-6)
    with pytest.raises(ValueError, match="negative"):
        bl.solve(size, [bl.Penalty(pin, z, -cost)])
    with pytest.raises(ValueError, match="not positive"):
        bl.solve(size, [bl.Penalty(pin, z, cost)], [bl.Bound(d2, np.zeros(size - 2), np.zeros(size - 2))])


def test_the_same_bits_whatever_blas_threads():
    """A program of 30,000 rows solved under 1 and under 2 OpenBLAS threads gives the same heights, bit for bit:
    the run's reductions do not go through BLAS, which splits a long dot product over its threads."""
    import os
    import subprocess
    import sys

    code = """
import hashlib, numpy as np
from pacing import banded_lp as bl
rng = np.random.default_rng(5)
n = 12000
s = np.sort(rng.uniform(0, n - 1, n))
z = np.cumsum(rng.normal(0, 0.3, n)) + np.where(rng.uniform(size=n) < 0.01, 30.0, 0.0)
h, info = bl.solve(n, [bl.Penalty(bl.interpolation(0.0, 1.0, n, s), z, np.ones(n)),
                       bl.Penalty(bl.difference(n, 2), np.zeros(n - 2), np.full(n - 2, 5.0))],
                   [bl.Bound(bl.difference(n, 1), np.zeros(n - 1), np.full(n - 1, 2.0))])
print(info["steps"], hashlib.sha256(h.tobytes()).hexdigest())
"""
    runs = []
    for threads in ("1", "2"):
        env = dict(os.environ, OPENBLAS_NUM_THREADS=threads, OMP_NUM_THREADS=threads)
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
        assert out.returncode == 0, out.stderr
        runs.append(out.stdout.strip())
    assert runs[0] == runs[1]
