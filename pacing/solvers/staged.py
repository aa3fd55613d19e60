"""A CasADi NLP with a chain structure, built in O(1) symbolic work.

Segment i has k decision variables w_i and m constraints g_i that depend on
w_i and on the previous segment's w_{i-1} only (w_0 is a given parameter),
and adds f_i to the objective.  The Jacobian of the constraints is block
bidiagonal and the Hessian of the Lagrangian block tridiagonal.

CasADi's automatic derivatives of an n-segment graph cost O(n) symbolic
work at build time (tens of seconds at 100,000 segments).  Here the
per-segment function and its derivatives are formed once, symbolically, on
2k variables; ``Function.map`` evaluates them over all segments (in flat blocks of
`BLOCK` segments, which cuts the per-call overhead), and a
constant sparse matrix adds the local entries into the global Jacobian and
Hessian.  The result is handed to IPOPT through ``nlpsol``'s ``grad_f``,
``jac_g`` and ``hess_lag`` options.  Build time no longer grows with n
beyond the numpy index arithmetic.
"""
from __future__ import annotations

import casadi as ca
import numpy as np


def _selection(rows, cols, shape) -> ca.DM:
    """The 0/1 matrix with ones at the (unique) entries (rows, cols): it adds local entries into global ones."""
    return ca.DM(_pattern(np.asarray(rows), np.asarray(cols), shape)[0], 1.0)


def _pattern(rows, cols, shape):
    """CasADi sparsity with the given (unique) entries, and each entry's nonzero index."""
    order = np.lexsort((rows, cols))  # column-major, then row
    r, c = rows[order], cols[order]
    colptr = np.searchsorted(c, np.arange(shape[1] + 1))
    pattern = ca.Sparsity(shape[0], shape[1], colptr.tolist(), r.tolist())
    index = np.empty(len(rows), dtype=np.int64)
    index[order] = np.arange(len(rows))
    return pattern, index


#: Segments per flat SX block (see `_mapped`); the block size was chosen by
#: ``benchmarks/bench_nlp.py`` (docs/benchmarks.md, "NLP").
BLOCK = 32


def _mapped(fun: ca.Function, n: int, shared=(), block: int = BLOCK):
    """``fun`` evaluated on n columns, `block` columns at a time in one flat SX function.

    ``Function.map`` calls `fun` once per column; for a small segment
    function that per-call overhead outweighs the arithmetic.  One SX
    function of `block` columns (built once: O(block) symbolic work) is
    mapped over the n // block whole blocks and `fun` itself over the rest.
    Inputs listed in `shared` (by index) have one column used by all.
    Returns a function of the n-column inputs giving the n-column outputs.
    """
    n_blocks, rest = divmod(n, block)
    parts = []  # (first column, number of columns, mapped function)
    if n_blocks:
        sym = [ca.SX.sym(fun.name_in(i), fun.size1_in(i), 1 if i in shared else block) for i in range(fun.n_in())]
        out = fun.map(block)(*sym)
        flat = ca.Function(f"{fun.name()}_block", sym, list(out) if isinstance(out, (tuple, list)) else [out])
        parts.append((0, n_blocks * block, flat.map(n_blocks)))
    if rest:
        parts.append((n_blocks * block, rest, fun.map(rest)))

    def evaluate(*args):
        outs = []
        for start, cols, f in parts:
            outs.append(f(*[a if i in shared else a[:, start:start + cols] for i, a in enumerate(args)]))
        if len(parts) == 1:
            return outs[0]
        return tuple(ca.horzcat(*o) for o in zip(*outs)) if fun.n_out() > 1 else ca.horzcat(*outs)

    return evaluate


class StagedNLP:
    """Build the IPOPT solver for `n` chained segments.

    Parameters
    ----------
    segment : callable
        ``segment(w_prev, w, q, theta) -> (f, g)`` on SX symbols: the
        segment's objective term and constraint vector.
    n, k, m, nq, ntheta : int
        Segments, variables and constraints per segment, per-segment
        parameters, global parameters.
    ipopt_options : dict
        Options for IPOPT.
    block : int
        Segments per flat SX block of the mapped callbacks (`_mapped`).
    """

    def __init__(self, segment, n, k, m, nq, ntheta, ipopt_options=None, block=BLOCK):
        self.n, self.k, self.m, self.nq, self.ntheta = n, k, m, nq, ntheta
        # ---- one segment, symbolically ---------------------------------
        wp, w = ca.SX.sym("w_prev", k), ca.SX.sym("w", k)
        q, th = ca.SX.sym("q", nq), ca.SX.sym("theta", ntheta)
        sigma, lam = ca.SX.sym("sigma"), ca.SX.sym("lam", m)
        f, g = segment(wp, w, q, th)
        z = ca.vertcat(wp, w)
        gf = ca.gradient(f, z)
        jac = ca.jacobian(g, z)
        hess = ca.triu(ca.hessian(sigma * f + ca.dot(lam, g), z)[0])
        self.segment_function = ca.Function("segment", [wp, w, q, th], [f, g])
        jr, jc = jac.sparsity().get_triplet()
        hr, hc = hess.sparsity().get_triplet()
        # one mapped function per IPOPT callback, so none computes more than it returns
        objective = _mapped(ca.Function("objective", [wp, w, q, th], [f]), n, (3,), block)
        values = _mapped(ca.Function("values", [wp, w, q, th], [g]), n, (3,), block)
        grads = _mapped(ca.Function("grads", [wp, w, q, th], [f, gf]), n, (3,), block)
        jacs = _mapped(ca.Function("jacs", [wp, w, q, th], [g, jac.nz[:]]), n, (3,), block)
        hessians = _mapped(ca.Function("hessians", [wp, w, q, th, sigma, lam], [hess.nz[:]]), n, (3, 4), block)
        # evaluated once per solve: a plain map (no flat blocks to build)
        dthetas = ca.Function("dthetas", [wp, w, q, th, sigma, lam],
                              [ca.gradient(sigma * f + ca.dot(lam, g), th)]).map(n)
        # ---- global symbols -------------------------------------------
        W = ca.MX.sym("W", k, n)
        Q = ca.MX.sym("Q", nq, n)
        TH = ca.MX.sym("theta", ntheta)
        W0 = ca.MX.sym("w0", k)
        LF = ca.MX.sym("lam_f")
        LG = ca.MX.sym("lam_g", m * n)
        x = ca.vec(W)
        p = ca.vertcat(ca.vec(Q), TH, W0)
        WP = ca.horzcat(W0, W[:, :-1]) if n > 1 else W0
        F = objective(WP, W, Q, TH)
        G = values(WP, W, Q, TH)
        F2, GF = grads(WP, W, Q, TH)
        G2, J = jacs(WP, W, Q, TH)
        H = hessians(WP, W, Q, TH, LF, ca.reshape(LG, m, n))
        # ---- index arithmetic: local entries -> global nonzeros ----------
        seg = np.arange(n)

        def var_index(local_col):
            """Global variable of a local column (-1: a w_0 parameter)."""
            local_col = np.asarray(local_col)
            prev = local_col < k
            j = np.where(prev, local_col, local_col - k)
            s = seg[:, None] - prev[None, :]
            return np.where(s >= 0, s * k + j[None, :], -1)

        nx, ng = k * n, m * n
        # gradient of f: sum of local gradients
        gvar = var_index(np.arange(2 * k))                      # n x 2k
        keep = gvar.ravel() >= 0
        grad = ca.mtimes(_selection(gvar.ravel()[keep], np.flatnonzero(keep), (nx, n * 2 * k)), ca.vec(GF))
        # Jacobian of g: every local entry is its own global entry
        jrow = (seg[:, None] * m + np.asarray(jr)[None, :]).ravel()
        jcol = var_index(jc).ravel()
        keep = jcol >= 0
        jpat, jidx = _pattern(jrow[keep], jcol[keep], (ng, nx))
        jac_nz = ca.mtimes(_selection(jidx, np.flatnonzero(keep), (jpat.nnz(), len(jrow))), ca.vec(J))
        # Hessian: overlapping local blocks add up; keep the upper triangle
        hrow, hcol = var_index(hr).ravel(), var_index(hc).ravel()
        keep = (hrow >= 0) & (hcol >= 0)
        r, c = np.minimum(hrow, hcol)[keep], np.maximum(hrow, hcol)[keep]
        uniq, inverse = np.unique(r * nx + c, return_inverse=True)
        hpat, hidx = _pattern(uniq // nx, uniq % nx, (nx, nx))
        hess_nz = ca.mtimes(_selection(hidx[inverse], np.flatnonzero(keep), (hpat.nnz(), n * len(hr))), ca.vec(H))
        fsum = ca.sum2(F)
        gvec = ca.vec(G)
        opts = {
            "print_time": False,
            "calc_lam_p": False,  # the parametric multipliers are not used (the sensitivities are `dlag_dtheta`)
            "show_eval_warnings": False,  # a NaN evaluation is IPOPT's return status, reported once, not a stderr line
            "grad_f": ca.Function("grad_f", [x, p], [ca.sum2(F2), grad], ["x", "p"], ["f", "grad_f_x"]),
            "jac_g": ca.Function("jac_g", [x, p], [ca.vec(G2), ca.sparsity_cast(jac_nz, jpat)], ["x", "p"],
                                 ["g", "jac_g_x"]),
            "hess_lag": ca.Function("hess_lag", [x, p, LF, LG], [ca.sparsity_cast(hess_nz, hpat)],
                                    ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
            "ipopt": dict(ipopt_options or {}),
        }
        self.problem = {"x": x, "p": p, "f": fsum, "g": gvec}
        self._warm = {}
        self.options = {k: v for k, v in opts.items() if k != "ipopt"}
        self._ipopt_options = opts["ipopt"]
        self._solver = None
        # for post-processing (sensitivities): d(lagrangian)/d(theta), the sum of the segments' own
        self.dlag_dtheta = ca.Function("dlag_dtheta", [x, p, LF, LG],
                                       [ca.sum2(dthetas(WP, W, Q, TH, LF, ca.reshape(LG, m, n)))])

    @property
    def solver(self):
        """The IPOPT instance from a given primal start, made when first asked for (a refined course's problem
        is solved from a primal-dual start only: `warm_solver`)."""
        if self._solver is None:
            self._solver = ca.nlpsol("pacing", "ipopt", self.problem, {**self.options, "ipopt": self._ipopt_options})
        return self._solver

    def warm_solver(self, ipopt_options: dict, mu_init: float = 1e-6):
        """An IPOPT instance on the same problem that starts from given primal and dual values.

        ``warm_start_init_point`` with small pushes off the bounds and a
        small barrier parameter: for a start next to the solution (a
        re-solve with a tighter constraint, or a refined course).  Cached
        per option set.
        """
        key = (tuple(sorted(ipopt_options.items())), mu_init)
        if key not in self._warm:
            opts = dict(ipopt_options, warm_start_init_point="yes", mu_init=mu_init, warm_start_bound_push=1e-9,
                        warm_start_bound_frac=1e-9, warm_start_slack_bound_push=1e-9,
                        warm_start_slack_bound_frac=1e-9, warm_start_mult_bound_push=1e-9)
            self._warm[key] = ca.nlpsol("pacing_warm", "ipopt", self.problem, {**self.options, "ipopt": opts})
        return self._warm[key]

    def pack_parameters(self, q: np.ndarray, theta: np.ndarray, w0: np.ndarray) -> np.ndarray:
        """Parameter vector from per-segment q (n x nq), theta and w_0."""
        return np.concatenate([np.asarray(q, dtype=float).ravel(), np.asarray(theta, dtype=float), np.asarray(w0, dtype=float)])
