"""Optimal pacing as a nonlinear program, solved by IPOPT through CasADi.

Decision variables per segment i = 1..n: power P_i [W], speed v_i [m/s]
and exertion E_i [-] after the segment.  The problem::

    minimise    T = sum_i d_i / v_i
    subject to  1/2 rho c_wA v_i^3 + m g (c_r + s_i) v_i - P_i = 0     (power balance, eq. 7)
                E_i >= E_{i-1} + R(P_i) d_i / v_i,  E_0 = 0           (exertion, eqs. 11-12)
                0 <= E_i <= 1                                         (eq. 14)
                P_min <= P_i <= P_max  (default P_max = 0.95 Pm, the MATLAB's cap)

The inequality relaxes the floor ``E_i = max(0, E_{i-1} + R t)`` exactly
(docs/model.md), and written in segment times t_i = d_i / v_i the problem
is convex, so IPOPT's local optimum is the global one (``certified_global``).

Build once, solve many: `PacingNLP` holds the symbolic problem for one
segment count with course and rider as parameters of the NLP; `solve`
keeps one per segment count in a cache, so batch runs do not rebuild it.

References
----------
.. [1] ECMI Modelling Week 2009, group 10, sections 2-5.
.. [2] A. Waechter, L. T. Biegler, "On the implementation of an
   interior-point filter line-search algorithm for large-scale nonlinear
   programming", Math. Program. 106, 25-57, 2006 (IPOPT).
.. [3] J. A. E. Andersson et al., "CasADi: a software framework for
   nonlinear optimization and optimal control", Math. Prog. Comp. 11,
   1-36, 2019.
"""
from __future__ import annotations

import time
from functools import lru_cache

import casadi as ca
import numpy as np

from ..errors import InputError
from ..physics import rider_speed
from ..result import Result
from ..simulate import simulate
from .staged import StagedNLP

#: The MATLAB's cap: a segment is dropped when P + deltaP + 0.05 Pm > Pm.
DEFAULT_PMAX_FRACTION = 0.95
#: Variable scales: exertion is O(1), speed O(10), power O(100).
SPEED_SCALE_MS = 10.0
SPEED_MIN_MS = 0.1
#: The scalar parameters, in the order of the parameter vector.
SCALARS = ("mass_kg", "crr", "cda_m2", "rho_kg_m3", "g_ms2", "pmax_w", "cp_w", "awc_j", "p_min_w", "p_max_w",
           "power_scale_w", "time_scale_s")
#: Parameters the sensitivities are taken with respect to: name, rider field, step per unit.
SENSITIVITIES = (
    ("s_per_w_cp", "cp_w", 1.0),            # seconds gained per +1 W of critical power
    ("s_per_kj_awc", "awc_j", 1000.0),      # per +1 kJ of anaerobic work capacity
    ("s_per_kg_mass_loss", "mass_kg", -1.0),  # per -1 kg of mass
    ("s_per_0p01_m2_cda_loss", "cda_m2", -0.01),  # per -0.01 m^2 of drag area
)


def report_segment(w_prev, w, q, theta):
    """One segment of the report's model: objective term and constraints.

    w = (P / power_scale, v / SPEED_SCALE_MS, E), q = (d [m], s [-]).
    Returns the segment time over time_scale and the constraints
    (power balance, eq. 7, scaled by power_scale; exertion, eqs. 11-12).
    """
    par = {k: theta[i] for i, k in enumerate(SCALARS)}
    power = par["power_scale_w"] * w[0]
    speed = SPEED_SCALE_MS * w[1]
    seg_time = q[0] / speed
    aero = 0.5 * par["rho_kg_m3"] * par["cda_m2"]
    resist = par["mass_kg"] * par["g_ms2"] * (par["crr"] + q[1])
    balance = (aero * speed**3 + resist * speed - power) / par["power_scale_w"]
    rate = (par["pmax_w"] - par["cp_w"]) * (power - par["cp_w"]) / (par["awc_j"] * (par["pmax_w"] - power))
    exertion = w[2] - w_prev[2] - rate * seg_time
    return seg_time / par["time_scale_s"], ca.vertcat(balance, exertion)


def default_ipopt_options(tol: float = 1e-8) -> dict:
    """IPOPT options: tight feasibility so that the re-check by simulate holds."""
    return {"tol": tol, "constr_viol_tol": 1e-10, "compl_inf_tol": 1e-9, "bound_relax_factor": 0.0,
            "print_level": 0, "sb": "yes", "max_iter": 3000, "mu_strategy": "adaptive", "linear_solver": "mumps"}


class PacingNLP:
    """The pacing NLP for `n` segments, built once, solved many times.

    Course (d_i, s_i) and rider enter as parameters, so one instance serves
    every course and rider with `n` segments.

    Parameters
    ----------
    n : int
        Number of segments.
    ipopt_options : dict
        Options for IPOPT (defaults: `default_ipopt_options`).
    """

    def __init__(self, n: int, ipopt_options: dict | None = None):
        if n < 1:
            raise InputError("a course needs at least one segment")
        t0 = time.perf_counter()
        self.n = n
        self.ipopt_options = dict(ipopt_options or default_ipopt_options())
        # decision variables per segment: w = (P / scale, v / 10, E)
        # dynamics and path constraints: report_segment
        self.nlp = StagedNLP(report_segment, n, k=3, m=2, nq=2, ntheta=len(SCALARS),
                             ipopt_options=self.ipopt_options)
        self.build_time_s = time.perf_counter() - t0

    def solve(self, course, rider, *, p_min_w: float = 0.0, p_max_w: float | None = None,
              warm=None, sensitivities: bool = True) -> Result:
        """Solve for one course and rider; `warm` is a `Result` to start from."""
        t0 = time.perf_counter()
        n = self.n
        if course.n_segments != n:
            raise InputError(f"this NLP has {n} segments, the course {course.n_segments}")
        p_max_w = DEFAULT_PMAX_FRACTION * rider.pmax_w if p_max_w is None else float(p_max_w)
        if not 0 <= p_min_w < p_max_w < rider.pmax_w:
            raise InputError(f"need 0 <= p_min_w < p_max_w < Pm, got {p_min_w:g}, {p_max_w:g}, Pm={rider.pmax_w:g}")
        if warm is None:
            warm = simulate(course, rider, min(max(rider.cp_w, p_min_w), p_max_w))
        # ---- parameters ------------------------------------------------
        scale_p = rider.cp_w
        values = dict(rider.to_dict(), p_min_w=p_min_w, p_max_w=p_max_w, power_scale_w=scale_p,
                      time_scale_s=warm.total_time_s)
        theta = np.array([values[k] for k in SCALARS], dtype=float)
        params = self.nlp.pack_parameters(np.column_stack([course.distance_m, course.slope]), theta, [0.0, 0.0, 0.0])
        # ---- bounds ------------------------------------------------------
        ones = np.ones(n)
        lbx = np.column_stack([ones * p_min_w / scale_p, ones * SPEED_MIN_MS / SPEED_SCALE_MS, 0 * ones]).ravel()
        ubx = np.column_stack([ones * p_max_w / scale_p, ones * np.inf, ones]).ravel()
        lbg = np.zeros(2 * n)
        ubg = np.column_stack([0 * ones, ones * np.inf]).ravel()
        # ---- initial guess ----------------------------------------------
        x0 = np.column_stack([np.clip(warm.power_w, p_min_w, p_max_w) / scale_p, warm.speed_ms / SPEED_SCALE_MS,
                              np.clip(warm.exertion, 0.0, 1.0)]).ravel()
        # ---- solve -------------------------------------------------------
        solver = self.nlp.solver
        sol = solver(x0=x0, p=params, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        stats = solver.stats()
        status_text = stats.get("return_status", "unknown")
        converged = bool(stats.get("success", False)) and status_text in ("Solve_Succeeded",
                                                                          "Solved_To_Acceptable_Level")
        x = np.asarray(sol["x"], dtype=float).reshape(n, 3)
        power = x[:, 0] * scale_p
        nlp_time = float(np.sum(course.distance_m / (x[:, 1] * SPEED_SCALE_MS)))
        extras = {"ipopt_status": status_text, "build_time_s": self.build_time_s, "warm_start": warm.method,
                  "p_max_w": p_max_w, "p_min_w": p_min_w, "nlp_time_s": nlp_time}
        # ---- post-processing: every plan is re-checked by simulate --------
        try:
            checked = simulate(course, rider, np.clip(power, p_min_w, p_max_w), method="nlp")
            feasible = (checked.max_exertion <= 1 + 1e-6
                        and abs(nlp_time - checked.total_time_s) <= 1e-6 * nlp_time)
            if converged and not feasible:
                status_text += (f"; plan failed the re-check by simulate (max exertion {checked.max_exertion:.8f}, "
                                f"time {checked.total_time_s:.6f} s vs {nlp_time:.6f} s)")
        except InputError as exc:
            checked, feasible = warm, False
            status_text += f"; plan failed the re-check by simulate: {exc}"
        success = converged and feasible
        extras["certified_global"] = bool(success)  # convex in segment times: docs/model.md
        if success and sensitivities:
            extras["sensitivities"] = self._sensitivities(sol, params, theta)
        return Result(course=course, rider=rider, power_w=checked.power_w, speed_ms=checked.speed_ms,
                      time_s=checked.time_s, exertion=checked.exertion, method="nlp", success=success,
                      status=0 if success else 1, message=status_text, nit=int(stats.get("iter_count", 0)),
                      wall_time_s=time.perf_counter() - t0, extras=extras)

    def _sensitivities(self, sol, params, theta) -> dict:
        """Seconds gained per unit change of rider parameters (envelope theorem).

        At the optimum, dT*/dtheta = d/dtheta [f + lam_g' g] with x and the
        multipliers held fixed; the objective is T / time_scale.
        """
        grad = np.asarray(self.nlp.dlag_dtheta(sol["x"], params, 1.0, sol["lam_g"]), dtype=float).ravel()
        grad *= theta[SCALARS.index("time_scale_s")]
        return {key: float(-grad[SCALARS.index(field)] * step) for key, field, step in SENSITIVITIES}


@lru_cache(maxsize=16)
def _cached_problem(n: int, options: tuple) -> PacingNLP:
    return PacingNLP(n, dict(options))


def get_problem(n: int, ipopt_options: dict | None = None) -> PacingNLP:
    """The cached `PacingNLP` for `n` segments and these IPOPT options (build once, solve many)."""
    return _cached_problem(n, tuple(sorted((ipopt_options or default_ipopt_options()).items())))


def solve(course, rider, *, warm_start="constant", tol: float = 1e-8, p_min_w: float = 0.0,
          p_max_w: float | None = None, ipopt_options: dict | None = None, sensitivities: bool = True,
          heuristic_options: dict | None = None, reuse: bool = True, **_ignored) -> Result:
    """Fastest plan for `course` and `rider` (IPOPT through CasADi).

    Parameters
    ----------
    warm_start : {"constant", "heuristic"} or Result
        Initial guess: constant critical power, a run of the report's
        heuristic (with `heuristic_options`), or any `Result`.
    tol : float
        IPOPT's ``tol``.
    p_min_w, p_max_w : float
        Power bounds [W]; default 0 and 0.95 Pm.
    ipopt_options : dict
        Passed to IPOPT (override the defaults).
    sensitivities : bool
        Add seconds gained per unit of CP, W', mass and drag area.
    reuse : bool
        Use the cached problem for this segment count (False: build anew).
    """
    t0 = time.perf_counter()
    if isinstance(warm_start, Result):
        warm = warm_start
    elif warm_start == "constant":
        warm = None
    elif warm_start == "heuristic":
        from .heuristic import solve as heuristic

        options = dict(heuristic_options or {})
        options.setdefault("loops", 1)
        warm = heuristic(course, rider, **options)
    else:
        raise InputError(f"unknown warm start {warm_start!r}; expected 'constant', 'heuristic' or a Result")
    options = default_ipopt_options(tol)
    options.update(ipopt_options or {})
    problem = get_problem(course.n_segments, options) if reuse else PacingNLP(course.n_segments, options)
    result = problem.solve(course, rider, p_min_w=p_min_w, p_max_w=p_max_w, warm=warm, sensitivities=sensitivities)
    result.wall_time_s = time.perf_counter() - t0
    return result
