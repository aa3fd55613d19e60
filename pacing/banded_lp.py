"""Piecewise-linear penalties of banded maps of one vector: a linear program solved in O(n) per step.

The road profile (`pacing.roadprofile`) is the minimiser over heights h of

    sum_k c_k max(0, |(B h)_k - a_k| - e_k)      subject to   |(C h)_l - b_l| <= r_l

with B and C banded (each row touches a few neighbouring heights: an
interpolation between two grid nodes, a first or a second difference).
Written as a linear program in epigraph form, one auxiliary variable
v_k >= |(B h)_k - a_k| - e_k (and v_k >= 0 where an excess is given) per penalty
row, it is solved here by Mehrotra's primal-dual interior-point method
[1]_ from an infeasible start.  The auxiliary variables enter the Newton
system of each step through their own rows only, so they are eliminated
row by row, and what remains is ``sum B^T diag(omega) B``: a symmetric
positive definite band matrix of the heights' size, factored by LAPACK's
band Cholesky once per step (band LU where rounding breaks it) and used
for the predictor and the corrector.  A step costs O(n) time and memory
for n heights and rows, as in l1 trend filtering [2]_, and 15 to 70 steps
reach a duality gap of `TOLERANCE` of the objective (the road profiles of
the shared real files, with and without added noise).  A run that jams at
the boundary of the positive orthant, which rounding can do near the
optimum of a degenerate program, ends at its best iterate if that is
within `LOOSE` times the tolerance.

Where the optimum is not unique (a median between two samples), the
interior-point method ends near the centre of the optimal face, not at a
vertex as the simplex method would.

References
----------
.. [1] S. Mehrotra, "On the implementation of a primal-dual interior point
   method", SIAM J. Optimization 2(4), 575-601, 1992; J. Nocedal and
   S. J. Wright, "Numerical Optimization", 2nd ed., Springer, 2006,
   section 14.2 (the predictor-corrector algorithm).
.. [2] S.-J. Kim, K. Koh, S. Boyd and D. Gorinevsky, "l1 trend filtering",
   SIAM Review 51(2), 339-360, 2009.
.. [3] N. J. Higham, "Accuracy and Stability of Numerical Algorithms",
   2nd ed., SIAM, 2002, chapter 12 (iterative refinement).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Stop when the duality gap (relative to the objective), the largest primal residual (to the largest right-hand
#: side) and the dual residual (its 2-norm, to the costs' 2-norm) are below this.
TOLERANCE = 1e-8
#: Steps before giving up.
MAX_STEPS = 200
#: Steps of iterative refinement of each Newton solve (while they halve its residual).
REFINEMENTS = 2
#: Steps shorter than this (primal and dual) end the run: it is jammed at the boundary ...
JAMMED = 1e-10
#: ... or out of steps; then its best iterate is the answer if it is within this many times the tolerance.
LOOSE = 100.0
#: Fraction of the step to the boundary of the positive orthant.
STEP_FRACTION = 0.995


@dataclass(frozen=True)
class Band:
    """The banded map y = B h: row r is ``coef[r] @ h[start[r]:start[r] + width]``."""

    start: np.ndarray  # int, one per row, non-decreasing
    coef: np.ndarray  # (rows, width)

    def __post_init__(self):
        # rows r = 0, 1, ... starting at r (a difference): slices instead of gathers and scatters
        object.__setattr__(self, "regular", bool(len(self.start) == 0 or (self.start[0] == 0 and np.all(
            np.diff(self.start) == 1))))

    @property
    def width(self) -> int:
        return self.coef.shape[1]

    def __call__(self, h: np.ndarray) -> np.ndarray:
        n = len(self.start)
        if self.regular:
            return sum(self.coef[:, a] * h[a:a + n] for a in range(self.width))
        return sum(self.coef[:, a] * h[self.start + a] for a in range(self.width))

    def transpose(self, y: np.ndarray, size: int) -> np.ndarray:
        """B^T y, of length `size`."""
        if self.regular:
            out, n = np.zeros(size), len(self.start)
            for a in range(self.width):
                out[a:a + n] += self.coef[:, a] * y
            return out
        return sum(np.bincount(self.start + a, self.coef[:, a] * y, minlength=size) for a in range(self.width))

    def add_gram(self, ab: np.ndarray, omega: np.ndarray) -> None:
        """Add B^T diag(omega) B to `ab`, a symmetric band matrix in LAPACK's upper storage."""
        u, size, n = ab.shape[0] - 1, ab.shape[1], len(self.start)
        for a in range(self.width):
            for b in range(a, self.width):
                w = omega * self.coef[:, a] * self.coef[:, b]
                if self.regular:  # entry (r + a, r + b), stored at ab[u - (b - a), r + b]
                    ab[u - (b - a), b:b + n] += w
                else:
                    ab[u - (b - a)] += np.bincount(self.start + b, w, minlength=size)


def interpolation(grid_start: float, dx: float, nodes: int, s: np.ndarray) -> Band:
    """The linear interpolation at `s` of values on the regular grid ``grid_start + dx * arange(nodes)``."""
    pos = np.clip((np.asarray(s, dtype=float) - grid_start) / dx, 0.0, nodes - 1)
    j = np.minimum(np.floor(pos).astype(int), nodes - 2)
    f = pos - j
    return Band(j, np.column_stack([1.0 - f, f]))


def difference(nodes: int, order: int) -> Band:
    """The `order`-th difference (1 or 2) of values on `nodes` grid nodes (not divided by the spacing)."""
    coef = {1: [-1.0, 1.0], 2: [1.0, -2.0, 1.0]}[order]
    rows = nodes - order
    return Band(np.arange(rows), np.tile(coef, (rows, 1)))


@dataclass(frozen=True)
class Penalty:
    """``cost * max(0, |B h - target| - excess)``, row by row (cost > 0, excess >= 0)."""

    band: Band
    target: np.ndarray
    cost: np.ndarray
    excess: np.ndarray | None = None  # None: 0


@dataclass(frozen=True)
class Bound:
    """``|B h - target| <= limit``, row by row (limit > 0)."""

    band: Band
    target: np.ndarray
    limit: np.ndarray


class _Rows:
    """One term's rows in the epigraph form G x <= f: + (``B h - v <= target + excess``), - (``-B h - v <= excess -
    target``) and, for a penalty with an excess, 0 (``-v <= 0``); a bound has no v.

    Their slacks s and multipliers l live in the run's vectors of all rows, term after term and block after
    block (`slices` of them), so that what is done row by row is one operation for every row; the auxiliary
    variables v of a penalty are the term's own.
    """

    def __init__(self, term, offset: int):
        self.term, self.band = term, term.band
        self.penalty = isinstance(term, Penalty)
        self.n = n = len(term.target)
        self.floor = self.penalty and term.excess is not None
        self.blocks = 3 if self.floor else 2
        self.slices = [slice(offset + k * n, offset + (k + 1) * n) for k in range(self.blocks)]
        self.end = offset + self.blocks * n
        self.excess = np.asarray(term.excess, dtype=float) if self.floor else (0.0 if self.penalty else term.limit)
        hi, lo = self.excess + term.target, self.excess - term.target  # right-hand sides of the rows + and -
        self.f = [np.broadcast_to(hi, (n,)), np.broadcast_to(lo, (n,))] + ([np.zeros(n)] if self.floor else [])
        self.cost = np.broadcast_to(np.asarray(term.cost, dtype=float), (n,)) if self.penalty else None
        self.v = np.zeros(n)

    def start(self, h, scale, s, l) -> None:
        """The starting point: v above the excess of B h by `scale`, slacks at least `scale` (into s and l)."""
        y = self.band(h)
        if self.penalty:
            self.v = np.maximum(np.abs(y - self.term.target) - self.excess, 0.0) + scale
            zero = 0.01 * self.cost if self.floor else 0.0
            for k in range(2):
                l[self.slices[k]] = (self.cost - zero) / 2
            if self.floor:
                l[self.slices[2]] = zero
        else:
            for k in range(2):
                l[self.slices[k]] = 1e-3 * scale
        for k, g in enumerate(self.lhs(y)):
            s[self.slices[k]] = np.maximum(self.f[k] - g, scale)

    def lhs(self, y):
        """G x of each block."""
        if not self.penalty:
            return [y, -y]
        return [y - self.v, -y - self.v] + ([-self.v] if self.floor else [])

    def blocks_of(self, a):
        """The views of this term's blocks in `a`, a vector of all rows."""
        return [a[k] for k in self.slices]

    def objective(self) -> float:
        return _dot(self.cost, self.v) if self.penalty else 0.0

    def dual_v(self, l):
        """The dual residual of v: its cost less the multipliers of its rows (each row has -1 on v)."""
        return self.cost - sum(self.blocks_of(l)) if self.penalty else None


def _factor(ab: np.ndarray):
    """A solver of ``A x = b`` for the symmetric band matrix A in LAPACK's upper storage `ab`.

    Band Cholesky; where rounding makes a pivot of a nearly singular matrix
    negative (near the optimum the rows' weights span twenty orders of
    magnitude), band LU with partial pivoting, which is backward stable
    without definiteness.  Each solve is refined against A itself while
    that halves the residual [3]_.
    """
    from numpy.linalg import LinAlgError
    from scipy.linalg import cho_solve_banded, cholesky_banded
    from scipy.linalg.lapack import dgbtrf, dgbtrs

    u, n = ab.shape[0] - 1, ab.shape[1]
    try:
        factor = cholesky_banded(ab, lower=False, check_finite=False)
        raw = lambda b: cho_solve_banded((factor, False), b, check_finite=False)  # noqa: E731
    except LinAlgError:
        general = np.zeros((3 * u + 1, n))  # LAPACK's general band storage, u rows for the fill-in on top
        for d in range(u + 1):
            general[2 * u - d, d:] = ab[u - d, d:]  # A[j - d, j]
            general[2 * u + d, :n - d] = ab[u - d, d:]  # A[j + d, j] = A[j, j + d]
        lu, pivots, info = dgbtrf(general, u, u)
        if info != 0:
            raise RuntimeError("banded LP: the Newton system is singular") from None
        raw = lambda b: dgbtrs(lu, u, u, b[:, None], pivots)[0][:, 0]  # noqa: E731

    def solve(b):
        """`raw`, and up to `REFINEMENTS` steps of iterative refinement while each halves the residual."""
        x = raw(b)
        r = b - _band_times(ab, x)
        size = math.sqrt(_dot(r, r))
        for _ in range(REFINEMENTS):
            trial = x + raw(r)
            r_trial = b - _band_times(ab, trial)
            if not math.sqrt(_dot(r_trial, r_trial)) < 0.5 * size:
                break
            x, r, size = trial, r_trial, math.sqrt(_dot(r_trial, r_trial))
        return x

    return solve


def _band_times(ab: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A x for the symmetric band matrix A in LAPACK's upper storage `ab`."""
    u = ab.shape[0] - 1
    y = ab[u] * x
    for d in range(1, u + 1):
        y[:-d] += ab[u - d, d:] * x[d:]
        y[d:] += ab[u - d, d:] * x[:-d]
    return y


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """The dot product by numpy's pairwise summation, not BLAS: the same bits whatever BLAS's thread count.

    OpenBLAS splits a long dot product over its threads (the vectors of all rows pass 10,000 entries), and
    the order of the partial sums then moves the last bits of the iterates with the number of threads, so a
    profile read by the CLI and by the web's worker could differ.
    """
    return float(np.add.reduce(a * b))


def _longest(values: np.ndarray, steps: np.ndarray) -> float:
    """The largest step (inf where none is in the way) that keeps every value (all positive) non-negative."""
    # v + a dv >= 0 while a (-dv / v) <= 1; fmax passes over 0 / 0 (a value at 0 that does not move)
    worst = float(np.fmax.reduce(-steps / values))
    return math.inf if worst <= 0.0 else 1.0 / worst


def _nonempty(terms, kind):
    """The terms with their rows of zero cost dropped (they do not change the optimum) and empty terms left out."""
    out = []
    for term in terms:
        if isinstance(term, Penalty):
            cost = np.broadcast_to(np.asarray(term.cost, dtype=float), np.shape(term.target))
            if not np.all(np.isfinite(cost)) or (cost < 0).any():
                raise ValueError(f"banded LP: a {kind} cost is negative or not finite")
            keep = cost > 0
            if not keep.all():
                excess = None if term.excess is None else np.broadcast_to(term.excess, keep.shape)[keep]
                term = Penalty(Band(term.band.start[keep], term.band.coef[keep]), np.asarray(term.target)[keep],
                               cost[keep], excess)
        elif not np.all(np.asarray(term.limit) > 0):
            raise ValueError("banded LP: a bound's limit is not positive (an equality has no interior)")
        if len(term.target):
            out.append(term)
    return out


def solve(size: int, penalties, bounds=(), *, start=None, tolerance: float = TOLERANCE,
          max_steps: int = MAX_STEPS) -> tuple[np.ndarray, dict]:
    """The minimiser h of the sum of `penalties` subject to `bounds` (module doc).

    Parameters
    ----------
    size : int
        Length of h.
    penalties, bounds : sequence of Penalty, Bound
        The terms; their bands' rows index h.
    start : array_like, optional
        Where the method starts (default zeros); it need not be feasible.

    Returns
    -------
    h : numpy.ndarray
        The minimiser.
    info : dict
        ``objective``, ``steps``, ``gap`` (the duality gap), ``primal`` (the largest primal residual) and
        ``dual`` (the 2-norm of the dual residual); ``loose`` where a run that jammed (steps shorter
        than `JAMMED`), ran out of steps, met a singular system or values that are not finite ended at
        its best iterate, within `LOOSE` times the tolerance.

    Raises
    ------
    RuntimeError
        No iterate within `LOOSE` times the tolerance, or a diverging run (the bounds may be infeasible).
    ValueError
        A cost that is negative or not finite, or a limit that is not positive.
    """

    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # a diverging run ends in the check below
        return _solve(size, penalties, bounds, start, tolerance, max_steps)


def _solve(size, penalties, bounds, start, tolerance, max_steps):
    h = np.zeros(size) if start is None else np.array(start, dtype=float)
    terms = _nonempty(penalties, "penalty") + _nonempty(bounds, "bound")
    if not terms:
        return h, {"objective": 0.0, "steps": 0, "gap": 0.0, "primal": 0.0, "dual": 0.0}
    rows, offset = [], 0
    for t in terms:
        rows.append(_Rows(t, offset))
        offset = rows[-1].end
    count = offset
    s, l = np.empty(count), np.empty(count)
    for r in rows:
        r.start(h, 1.0, s, l)
    f = np.concatenate([b for r in rows for b in r.f])
    width = max(r.band.width for r in rows)
    cost_scale = 1.0 + math.sqrt(sum(_dot(r.cost, r.cost) for r in rows if r.penalty))
    rhs_scale = 1.0 + max(float(np.max(np.abs(b))) for r in rows for b in r.f[:2])
    best, jammed = (math.inf, h, {}), False  # (merit, h, info) of the best iterate so far
    for step in range(max_steps + 1):
        ys = [r.band(h) for r in rows]
        rp = np.concatenate([g for r, y in zip(rows, ys) for g in r.lhs(y)]) + s - f
        rv = [r.dual_v(l) for r in rows]
        rh = sum(r.band.transpose(l[r.slices[0]] - l[r.slices[1]], size) for r in rows)
        gap = _dot(s, l)
        objective = sum(r.objective() for r in rows)
        primal = float(np.max(np.abs(rp)))
        dual = math.sqrt(_dot(rh, rh) + sum(_dot(v, v) for v in rv if v is not None))
        info = {"objective": objective, "steps": step, "gap": gap, "primal": primal, "dual": dual}
        if not np.isfinite([gap, primal, dual]).all() or not np.isfinite(h).all():
            break
        merit = max(gap / max(1.0, abs(objective)), primal / rhs_scale, dual / cost_scale) / tolerance
        if merit <= 1.0:
            return h, info
        if merit < best[0]:
            best = (merit, h.copy(), info)
        if step == max_steps or jammed:
            break
        mu = gap / count
        # Eliminate v row by row: D = l / s per row; kappa, delta and omega per term row (module doc).
        ds = l / s
        ab = np.zeros((width, size))
        ab[-1] += 1e-12 * cost_scale  # keeps the factor definite where no row touches a height
        parts = []
        for r in rows:
            d = r.blocks_of(ds)
            d0 = d[2] if r.floor else 0.0
            if r.penalty:
                delta = d[0] + d[1] + d0
                parts.append((d[1] - d[0], delta))
                r.band.add_gram(ab, (4 * d[0] * d[1] + (d[0] + d[1]) * d0) / delta)
            else:
                parts.append(None)
                r.band.add_gram(ab, d[0] + d[1])
        try:
            solve_h = _factor(ab)
        except RuntimeError:  # singular even for band LU: the best iterate, if it is good enough
            break

        def direction(rc):
            """The Newton direction (dh; dv per term; dl and ds of all rows) for complementarity residuals `rc`."""
            rho_all = rp - rc / l
            rhs, kept = -rh, []
            for r, v, part in zip(rows, rv, parts):
                d, rho = r.blocks_of(ds), r.blocks_of(rho_all)
                beta = None
                if part is not None:
                    beta = -v + d[0] * rho[0] + d[1] * rho[1] + (d[2] * rho[2] if r.floor else 0.0)
                    rhs = rhs - r.band.transpose(part[0] * beta / part[1] + d[0] * rho[0] - d[1] * rho[1], size)
                else:
                    rhs = rhs - r.band.transpose(d[0] * rho[0] - d[1] * rho[1], size)
                kept.append((d, rho, beta))
            dh = solve_h(rhs)
            dl, dvs = np.empty(count), []
            for r, (d, rho, beta), part in zip(rows, kept, parts):
                dy = r.band(dh)
                b = r.slices
                if part is not None:
                    dv = (beta - part[0] * dy) / part[1]
                    dl[b[0]] = d[0] * (dy - dv + rho[0])
                    dl[b[1]] = d[1] * (-dy - dv + rho[1])
                    if r.floor:
                        dl[b[2]] = d[2] * (-dv + rho[2])
                else:
                    dv = None
                    dl[b[0]] = d[0] * (dy + rho[0])
                    dl[b[1]] = d[1] * (-dy + rho[1])
                dvs.append(dv)
            return dh, dvs, dl, -(rc + s * dl) / l

        # Predictor (affine scaling), then Mehrotra's centring and second-order corrector.
        _, _, dl_aff, ds_aff = direction(s * l)
        alpha_p, alpha_d = min(1.0, _longest(s, ds_aff)), min(1.0, _longest(l, dl_aff))
        mu_aff = _dot(s + alpha_p * ds_aff, l + alpha_d * dl_aff) / count
        sigma = (mu_aff / mu) ** 3
        dh, dvs, dl, dsl = direction(s * l + ds_aff * dl_aff - sigma * mu)
        # a fraction of the step to the boundary, never a full step: on these degenerate programs a full step can
        # bring slacks so near zero that the next run of steps jams
        alpha_p, alpha_d = STEP_FRACTION * min(1.0, _longest(s, dsl)), STEP_FRACTION * min(1.0, _longest(l, dl))
        jammed = max(alpha_p, alpha_d) < JAMMED
        h = h + alpha_p * dh
        for r, dv in zip(rows, dvs):
            if dv is not None:
                r.v = r.v + alpha_p * dv
        s = s + alpha_p * dsl
        l = l + alpha_d * dl
    if best[0] <= LOOSE:
        return best[1], {**best[2], "loose": True}
    raise RuntimeError(f"banded LP: no convergence after {info['steps']} steps (gap {info['gap']:.3g}, primal residual "
                       f"{info['primal']:.3g}, dual residual {info['dual']:.3g}); are the bounds feasible?")
