"""The compiled loops of the exact solver (`pacing.solvers.exact`); docs/model.md, "The exact solver".

Every loop over segments of the method lives here, compiled by numba
(`pacing.jit.jit`).  Notation (docs/model.md):

* segment i has length d_i, b_i = m g (c_r + s_i), a = rho c_wA / 2, the
  power P_i(v) = a v^3 + b_i v, speed bounds [vlo_i, vhi_i] (the power
  bounds and the NLP's 0.1 m/s floor);
* the exertion price y >= 0 [s] (the multiplier of segment i's exertion
  constraint); at price y the segment rides the speed v_i(y) that
  minimises t + y h_i(t), the root of ``psi_i(v) = 1 / y`` with
  ``psi_i(v) = R'(P) P'(v) v - R(P)`` increasing in v, clipped to the
  bounds; x_i(y) = h_i(t_i(y)) is its exertion, decreasing in y;
* node k = 0..n is the point after k segments (E_k); e_k(y) is the
  message derivative of the dual's forward dynamic programme,
  e_0 = 0, e_k(y) = x_k(y) + clip(e_{k-1}(y), 0, 1): the exertion at node k
  of a ride at the one price y, clipped to [0, 1] at every earlier node.

The layout of the per-segment table ``S`` (one row per segment, so one
segment's numbers share a cache line) is given by the column constants.
"""
from __future__ import annotations

import math

import numpy as np

from ..jit import jit

# ---- columns of the segment table S -----------------------------------------
D, B, VLO, VHI, YSLOW, YFAST, YCP, VCP = range(8)
NCOL = 8
# ---- the scalar parameters, in the vector `par` ----------------------------
A_, PM, P0, AWC, DELTA, CC = range(6)
# ---- counters, in the vector `stats` -----------------------------------------
EVALS, SCANS, ARCS, CP_ARCS, NEWTON, FAILS, BISECT, ARC_ITER, RUN_EVALS, RUN_SCANS = range(10)
NSTATS = 10


@jit
def cubic_speed(a, b, power):
    """The positive root v of a v^3 + b v = power (a > 0, power >= 0), or 0 if none.

    Newton from above the root: v0 = cbrt(2 power / a) + sqrt(2 max(-b, 0) / a)
    exceeds it, and a v^3 + b v - power is convex and increasing beyond
    sqrt(-b / 3a) < v0, so the iterates fall monotonically to the root.
    """
    if power <= 0.0 and b >= 0.0:
        return 0.0
    v = (2.0 * power / a) ** (1.0 / 3.0) + math.sqrt(2.0 * max(-b, 0.0) / a)
    for _ in range(100):
        f = (a * v * v + b) * v - power
        fp = 3.0 * a * v * v + b
        if fp <= 0.0:
            break
        step = f / fp
        v -= step
        if step <= 1e-15 * v:
            break
    return v


@jit
def psi(a, b, pm, delta, cc, v):
    """psi_i(v) = R'(P) P'(v) v - R(P) [1/s] at speed v (P < Pm)."""
    p = (a * v * v + b) * v
    pp = 3.0 * a * v * v + b
    q = pm - p
    return cc * (delta * v * pp / (q * q) + 1.0 - delta / q)


@jit
def prepare(distance_m, b, par, p_min_w, p_max_w, v_floor, S):
    """Fill the segment table S from the course and rider (see the module doc)."""
    a, pm, p0, awc, delta, cc = par[A_], par[PM], par[P0], par[AWC], par[DELTA], par[CC]
    n = distance_m.shape[0]
    for i in range(n):
        bi = b[i]
        vhi = cubic_speed(a, bi, p_max_w)
        vlo = max(cubic_speed(a, bi, p_min_w), v_floor)
        if vlo > vhi:
            vlo = vhi
        S[i, D] = distance_m[i]
        S[i, B] = bi
        S[i, VLO] = vlo
        S[i, VHI] = vhi
        S[i, YSLOW] = 1.0 / psi(a, bi, pm, delta, cc, vlo)  # at this price or above: the slowest speed
        S[i, YFAST] = 1.0 / psi(a, bi, pm, delta, cc, vhi)  # at this price or below: the fastest
        # the price at which the optimal power is exactly CP (psi = v P'(v) / A there), if CP is inside the bounds
        # (+inf: the segment never rides below CP, x >= 0 at every price; -inf: never above it)
        vcp = cubic_speed(a, bi, p0)
        S[i, VCP] = min(max(vcp, vlo + 0.01 * (vhi - vlo)), vhi - 0.01 * (vhi - vlo))  # a cold Newton start
        if vcp <= vlo:
            S[i, YCP] = np.inf
        elif vcp >= vhi:
            S[i, YCP] = -np.inf
        else:
            S[i, YCP] = awc / (vcp * (3.0 * a * vcp * vcp + bi))


@jit
def seg_exertion(S, i, y, par, V, stats):
    """Exertion x_i(y) = R(P) d / v of segment i at price y, and dx_i / dy [1/s]; the speed is V[i, 0].

    Inside the bounds the speed v solves the pole-free form of psi(v) = 1 / y,
    with w = 1 / (cc y) and Q = Pm - P(v) > 0 (P < P_max < Pm on the bracket):

        F(v) = Delta v P'(v) + (1 - w) Q^2 - Delta Q = 0,

    whose sign is that of psi(v) - 1 / y (F = Q^2 (psi / cc - w)), by
    Newton's method safeguarded by bisection on the bracket [vlo, vhi].
    The start is the last solve of the segment moved along its tangent,
    v + dv/dy (y - y_last) (V[i] = v, y_last, dv/dy); the iteration stops
    after a Newton step below 1e-9 v plus one more step, which leaves an
    error of order (1e-9)^2 relative: rounding.  Then

        dx/dy = -d / (y^3 v^3 phi''(v)),  phi'' = R''(P) P'^2 + R'(P) P''

    (zero at a bound).
    """
    stats[EVALS] += 1
    a, pm, p0, delta, cc = par[A_], par[PM], par[P0], par[DELTA], par[CC]
    d = S[i, D]
    b = S[i, B]
    if y >= S[i, YSLOW] or y <= S[i, YFAST]:
        v = S[i, VLO] if y >= S[i, YSLOW] else S[i, VHI]
        p = (a * v * v + b) * v
        return d * cc * (p - p0) / ((pm - p) * v), 0.0
    lo = S[i, VLO]
    hi = S[i, VHI]
    w = 1.0 / (cc * y)
    if V[i, 1] > 0.0:
        v = V[i, 0] + V[i, 2] * (y - V[i, 1])
        if not (lo < v < hi):
            v = V[i, 0]
    else:
        v = S[i, VCP]
    if not (lo < v < hi):
        v = S[i, VCP]
    polish = False
    for _ in range(100):
        stats[NEWTON] += 1
        v2 = v * v
        pp = 3.0 * a * v2 + b
        q = pm - (a * v2 + b) * v
        f = delta * v * pp + (1.0 - w) * q * q - delta * q
        if f > 0.0:
            hi = v
        elif f < 0.0:
            lo = v
        else:
            break
        fp = delta * (2.0 * pp + 6.0 * a * v2) - 2.0 * (1.0 - w) * q * pp
        vn = v - f / fp if fp > 0.0 else np.nan
        step = abs(vn - v)
        if step <= 1e-9 * v:  # converged (False for NaN): one more step, unless this one was within rounding
            if lo <= vn <= hi:
                v = vn
            if polish or step <= 1e-15 * v:
                break
            polish = True
            continue
        if not (lo < vn < hi):
            vn = 0.5 * (lo + hi)
        v = vn
    v2 = v * v
    pp = 3.0 * a * v2 + b
    p = (a * v2 + b) * v
    q = pm - p
    phi2 = cc * delta * (2.0 * pp * pp / (q * q * q) + 6.0 * a * v / (q * q))
    dvdy = -1.0 / (y * y * v * phi2)
    V[i, 0] = v
    V[i, 1] = y
    V[i, 2] = dvdy
    return d * cc * (p - p0) / (q * v), -d / (y * y * y * v2 * v * phi2)


@jit
def seg_speed(S, i, y, par, V, stats):
    """Speed v_i(y) [m/s] (`seg_exertion`) and whether it is at a bound."""
    if y >= S[i, YSLOW]:
        return S[i, VLO], True
    if y <= S[i, YFAST]:
        return S[i, VHI], True
    seg_exertion(S, i, y, par, V, stats)
    return V[i, 0], False


@jit
def eval_node(j, y, S, par, V, P0C, P1C, stats, tol):
    """e_j(y) and de_j/dy, and the last clipped node c < j at price y with its level.

    Monotone certificates: P0C[k] is the lowest price at which e_k <= 0 was
    seen, so e_k(y) <= 0 for every y >= P0C[k] (e_k is non-increasing);
    P1C[k] the highest price at which e_k >= 1 was seen, so e_k(y) >= 1
    for y <= P1C[k].  The evaluation starts at the latest node whose
    certificate covers y (node 0, E_0 = 0, covers every price), not at the
    start of the course, and records the certificates it meets.

    A node whose e is within `tol` of 1 (of 0) counts as clipped: rounding
    must not turn a run held at E = 1 into a long arc at 1 - 1e-17.

    Returns (e_j, de_j, c, level_c, e_c, de_c): e_c and de_c are the
    unclipped value and derivative at node c (the start of the next
    arc's Newton iteration; NaN where the scan did not compute them).
    """
    stats[SCANS] += 1
    k = j - 1
    while True:
        if P0C[k] <= y:
            z = 0.0
            break
        if P1C[k] >= y:
            z = 1.0
            break
        k -= 1
    c = k
    level = z
    ec = np.nan  # the unclipped value at a certified start is not known
    dec = np.nan
    dz = 0.0
    e = z
    de = 0.0
    for node in range(k + 1, j + 1):
        # a clipped node stays clipped while the next segment rides at or above CP (E at 1) or at or
        # below it (E at 0): x_i(y) >= 0 for y <= YCP_i, <= 0 for y >= YCP_i, no need to compute it
        if node < j:
            ycp = S[node - 1, YCP]
            if z == 1.0 and dz == 0.0 and y <= ycp:
                if y > P1C[node]:
                    P1C[node] = y
                c, level, ec, dec = node, 1.0, np.nan, np.nan
                continue
            if z == 0.0 and dz == 0.0 and y >= ycp:
                if y < P0C[node]:
                    P0C[node] = y
                c, level, ec, dec = node, 0.0, np.nan, np.nan
                continue
        x, dx = seg_exertion(S, node - 1, y, par, V, stats)
        e = z + x
        de = dz + dx
        if e >= 1.0 - tol:
            if y > P1C[node]:
                P1C[node] = y
            if node < j:
                c, level, ec, dec = node, 1.0, e, de
                z, dz = 1.0, 0.0
        elif e <= tol:
            if y < P0C[node]:
                P0C[node] = y
            if node < j:
                c, level, ec, dec = node, 0.0, e, de
                z, dz = 0.0, 0.0
        else:
            z, dz = e, de
    return e, de, c, level, ec, dec


@jit
def solve_arc(j, level, lo, hi, y, f, df, tol, max_iter, S, par, V, P0C, P1C, stats):
    """The price y of the arc that ends at node j: e_j(y) = level, by safeguarded Newton on y.

    The bracket [lo, hi] has e_j(lo) >= level >= e_j(hi) (e_j is
    non-increasing and continuous); (y, f, df) is a point already
    evaluated, f = e_j(y) - level.  With lo = 0 and e_j(0) <= level the
    answer is y = 0 (the dual's bound y >= 0).  Returns (y, c, level_c,
    e_c, de_c, converged).
    """
    if not (f == f and df == df):  # the start's value is not known (its node was a certified start)
        e, df, c, lc, ec, dec = eval_node(j, y, S, par, V, P0C, P1C, stats, tol)
        f = e - level
    if abs(f) <= tol:  # the start is the root already (a contact reached at its level)
        e, de, c, lc, ec, dec = eval_node(j, y, S, par, V, P0C, P1C, stats, tol)
        return y, c, lc, ec, dec, True
    c, lc, ec, dec = -1, 0.0, 0.0, 0.0
    for it in range(max_iter):
        stats[ARC_ITER] += 1
        yn = y - f / df if df < 0.0 else -1.0
        if not (lo < yn < hi):
            if lo == 0.0 and yn <= 0.0 and f < 0.0:
                yn = 0.0
            else:
                yn = 0.5 * (lo + hi)
                stats[BISECT] += 1
        e, de, c, lc, ec, dec = eval_node(j, yn, S, par, V, P0C, P1C, stats, tol)
        f = e - level
        if yn == 0.0 and f <= 0.0:
            return 0.0, c, lc, ec, dec, True
        if abs(f) <= tol:
            return yn, c, lc, ec, dec, True
        if f > 0.0:
            lo = yn
        else:
            hi = yn
        if hi - lo <= 4e-16 * hi:
            return yn, c, lc, ec, dec, True
        y, df = yn, de
    return y, c, lc, ec, dec, False


@jit
def run_valid(s, level, tol, S, par, V, P0C, P1C, stats):
    """Whether segment s (1-based) at its CP price is a one-segment arc: node s-1 clipped at `level`."""
    ycp = S[s - 1, YCP]
    if s == 1:
        return level == 0.0, 0.0, 0.0
    e0 = stats[EVALS]
    e, de, c, lc, ec, dec = eval_node(s - 1, ycp, S, par, V, P0C, P1C, stats, tol)
    stats[RUN_EVALS] += stats[EVALS] - e0
    stats[RUN_SCANS] += 1
    ok = e >= 1.0 - tol if level == 1.0 else e <= tol
    return ok, e, de


@jit
def dual_dp(S, par, V, P0C, P1C, price, arc_end, arc_level, tol, max_iter, stats):
    """The optimal prices by the backward dynamic programme of the dual (docs/model.md).

    The last arc's price solves e_n(y) = 1 (or is 0 if e_n(0) <= 1); an
    arc that ends at a clipped node c, level L, is the arc before: its
    price solves e_c(y) = L.  Runs of segments at critical power with E
    held at L (one-segment arcs at the closed-form price YCP) are accepted
    in bulk: along a run whose CP prices are monotone in the right
    direction, one evaluation at its first segment proves all of them
    (otherwise a bisection finds where the run really starts).

    Fills price (per segment), arc_end[k] / arc_level[k] (the end node and
    its level of each arc, last arc first; level -1: the free end of a
    price-0 last arc).  Returns (number of arcs, converged).
    """
    n = S.shape[0]
    ymax = 0.0
    for i in range(n):
        if S[i, YSLOW] > ymax:
            ymax = S[i, YSLOW]
    ymax *= 1.0 + 1e-12
    for k in range(n + 1):
        P0C[k] = np.inf
        P1C[k] = -np.inf
    P0C[0] = -np.inf  # E_0 = 0 at every price
    n_arcs = 0
    ok = True
    # ---- the last arc --------------------------------------------------------
    e, de, c, lc, ec, dec = eval_node(n, 0.0, S, par, V, P0C, P1C, stats, tol)
    if e <= 1.0 + tol:
        y = 0.0
        arc_level[0] = -1.0 if e < 1.0 - tol else 1.0
    else:
        y, c, lc, ec, dec, conv = solve_arc(n, 1.0, 0.0, ymax, 0.0, e - 1.0, de, tol, max_iter,
                                            S, par, V, P0C, P1C, stats)
        ok = ok and conv
        arc_level[0] = 1.0
    for i in range(c, n):
        price[i] = y
    arc_end[0] = n
    n_arcs = 1
    j, level, ynext, ej, dej = c, lc, y, ec, dec
    # ---- backwards, arc by arc --------------------------------------------------
    while j > 0:
        # a run at CP ending at node j: segments m+1..j whose CP prices are monotone
        m = j
        yprev = ynext
        while m > 0:
            ycp = S[m - 1, YCP]
            if not math.isfinite(ycp):  # CP outside the segment's power bounds: no arc at CP
                break
            # monotone up to rounding: equal grades give CP prices equal to a few ulps
            if (level == 1.0 and ycp < yprev * (1.0 - 1e-13)) or (level == 0.0 and ycp > yprev * (1.0 + 1e-13)):
                break
            yprev = ycp
            m -= 1
        if m < j:
            good, e_s, de_s = run_valid(j, level, tol, S, par, V, P0C, P1C, stats)
            if good:
                first = j  # the first valid segment of the run: validity holds from it to j
                good, e_m, de_m = run_valid(m + 1, level, tol, S, par, V, P0C, P1C, stats)
                if good:
                    first, e_s, de_s = m + 1, e_m, de_m
                else:
                    bad = m + 1
                    while first - bad > 1:
                        mid = (first + bad) // 2
                        g2, e2, de2 = run_valid(mid, level, tol, S, par, V, P0C, P1C, stats)
                        if g2:
                            first, e_s, de_s = mid, e2, de2
                        else:
                            bad = mid
                for s in range(j, first - 1, -1):  # last arc first, as every arc is listed
                    price[s - 1] = S[s - 1, YCP]
                    arc_end[n_arcs] = s
                    arc_level[n_arcs] = level
                    n_arcs += 1
                    stats[CP_ARCS] += 1
                j = first - 1
                ynext = S[first - 1, YCP]
                ej, dej = e_s, de_s
                if j == 0:
                    break
        # ---- a general arc ending at node j ------------------------------------
        if level == 1.0:
            lo, hi = ynext, ymax
        else:
            lo, hi = 0.0, ynext
        y, c, lc, ec, dec, conv = solve_arc(j, level, lo, hi, ynext, ej - level, dej, tol, max_iter,
                                            S, par, V, P0C, P1C, stats)
        ok = ok and conv
        for i in range(c, j):
            price[i] = y
        arc_end[n_arcs] = j
        arc_level[n_arcs] = level
        n_arcs += 1
        j, level, ynext, ej, dej = c, lc, y, ec, dec
    stats[ARCS] = n_arcs
    return n_arcs, ok


@jit
def primal(S, par, V, price, speed, stats):
    """The plan at the prices: speed per segment, and the per-segment dual terms.

    Returns (dual bound D [s], stationarity residual): D = sum_i g_i(y_i) -
    sum_i (y_i - y_{i+1})^+ with y_{n+1} = 0 and g_i(y) = min_t t + y h_i(t)
    evaluated at the minimiser; the residual is the largest violation of
    the projected stationarity of t_i, |1 - y psi(v)| inside the bounds.
    """
    a, pm, p0, delta, cc = par[A_], par[PM], par[P0], par[DELTA], par[CC]
    n = S.shape[0]
    dual = 0.0
    comp = 0.0  # Kahan summation: a million terms
    stat = 0.0
    for i in range(n):
        y = price[i]
        v, bound = seg_speed(S, i, y, par, V, stats)
        speed[i] = v
        p = (a * v * v + S[i, B]) * v
        x = S[i, D] * cc * (p - p0) / ((pm - p) * v)
        term = S[i, D] / v + y * x
        ynext = price[i + 1] if i + 1 < n else 0.0
        if y > ynext:
            term -= y - ynext
        t = term - comp
        s = dual + t
        comp = (s - dual) - t
        dual = s
        r = 1.0 - y * psi(a, S[i, B], pm, delta, cc, v)
        if v <= S[i, VLO]:
            r = max(r, 0.0)   # at the slowest speed only a positive derivative (slower would help) is a violation
        elif v >= S[i, VHI]:
            r = min(r, 0.0)
        r = abs(r)
        if r > stat:
            stat = r
    return dual, stat


@jit
def arc_price(start, end, l_start, l_end, y0, ymax, tol, max_iter, S, par, V, stats):
    """The price of the arc of segments start..end-1 (0-based) from level l_start to l_end, or -1 if none.

    A one-segment arc between equal levels is at its CP price (closed
    form); otherwise l_start + sum x_i(y) = l_end by safeguarded Newton on
    [0, ymax] from y0.
    """
    if end - start == 1 and l_start == l_end:
        y = S[start, YCP]
        return y if math.isfinite(y) else -1.0
    lo, hi = 0.0, ymax
    y = min(max(y0, 0.0), ymax)
    for it in range(max_iter):
        e, de = l_start, 0.0
        for i in range(start, end):
            x, dx = seg_exertion(S, i, y, par, V, stats)
            e += x
            de += dx
        f = e - l_end
        if abs(f) <= tol:
            return y
        if f > 0.0:
            lo = y
        else:
            hi = y
        if hi - lo <= 4e-16 * hi:
            return y if abs(f) <= 1e3 * tol else -1.0
        yn = y - f / de if de < 0.0 else -1.0
        if not (lo < yn < hi):
            yn = 0.5 * (lo + hi)
        y = yn
    return -1.0


@jit
def warm_arcs(S, par, V, price, arc_end, arc_level, n_arcs, tol, max_iter, stats):
    """Re-solve from the last solve's contact set; the new number of arcs, or 0 if the cold programme must run.

    arc_end / arc_level (last arc first, as `dual_dp` leaves them) give the
    arcs.  Going forwards, each arc's price is re-solved on its own
    segments (`arc_price`), and where the junction with the arc before
    fails (after E = 1 the price must not rise, after E = 0 not fall) the
    two arcs are pooled into one and re-solved, as often as needed: pool
    adjacent violators, so a repair grows a window only where the junction
    conditions fail.  The result is kept only if every junction holds and
    the exertion stays inside [0, 1] within every arc: then prices and plan
    satisfy the KKT conditions, so they are optimal (docs/model.md).
    """
    n = S.shape[0]
    ymax = 0.0
    for i in range(n):
        if S[i, YSLOW] > ymax:
            ymax = S[i, YSLOW]
    ymax *= 1.0 + 1e-12
    st_start = np.empty(n_arcs, dtype=np.int64)
    st_end = np.empty(n_arcs, dtype=np.int64)
    st_l0 = np.empty(n_arcs)
    st_l1 = np.empty(n_arcs)
    st_y = np.empty(n_arcs)
    top = 0
    for k in range(n_arcs - 1, -1, -1):  # forwards: the first arc is listed last
        end = arc_end[k]
        start = arc_end[k + 1] if k + 1 < n_arcs else 0
        l_start = arc_level[k + 1] if k + 1 < n_arcs else 0.0
        l_end = arc_level[k]
        if l_end < 0.0:  # the free end: price 0 (full power), valid if E stays below 1
            y = 0.0
        else:
            y = arc_price(start, end, l_start, l_end, price[end - 1], ymax, tol, max_iter, S, par, V, stats)
            if y < 0.0:
                stats[FAILS] = 1
                return 0
        while top > 0:
            yb = st_y[top - 1]
            lc = l_start  # the level at the junction
            if (lc == 1.0 and y <= yb * (1.0 + 1e-12)) or (lc == 0.0 and y >= yb * (1.0 - 1e-12)):
                break
            # pool with the arc before
            top -= 1
            start = st_start[top]
            l_start = st_l0[top]
            if l_end < 0.0:
                stats[FAILS] = 2
                return 0
            y = arc_price(start, end, l_start, l_end, y, ymax, tol, max_iter, S, par, V, stats)
            if y < 0.0:
                stats[FAILS] = 3
                return 0
        st_start[top] = start
        st_end[top] = end
        st_l0[top] = l_start
        st_l1[top] = l_end
        st_y[top] = y
        top += 1
    # exertion inside [0, 1] at the nodes inside every arc (its ends are at their levels by construction)
    for k in range(top):
        e = st_l0[k]
        for i in range(st_start[k], st_end[k] - 1):
            x, dx = seg_exertion(S, i, st_y[k], par, V, stats)
            e += x
            if e > 1.0 + tol or e < -tol:
                stats[FAILS] = 5
                return 0
        if st_l1[k] < 0.0:
            x, dx = seg_exertion(S, st_end[k] - 1, 0.0, par, V, stats)
            if e + x > 1.0 + tol:
                stats[FAILS] = 6
                return 0
    for k in range(top):
        for i in range(st_start[k], st_end[k]):
            price[i] = st_y[k]
        arc_end[top - 1 - k] = st_end[k]
        arc_level[top - 1 - k] = st_l1[k]
    stats[ARCS] = top
    return top
