"""Optimal pacing as a nonlinear program, solved by IPOPT through CasADi.

Two formulations of the same segment chain (`pacing.solvers.segments`):

* **(P, v, E)** for the steady models, the report's first: power P_i,
  speed v_i, exertion E_i after the segment::

      minimise    T = sum_i d_i / v_i
      subject to  1/2 rho c_wA v_i^3 + m g (c_r + s_i) v_i - P_i = 0     (power balance, eq. 7)
                  E_i >= E_{i-1} + R(P_i) d_i / v_i,  E_0 = 0           (exertion, eqs. 11-12)
                  0 <= E_i <= 1                                         (eq. 14)
                  P_min <= P_i <= P_max  (default P_max = 0.95 Pm, the MATLAB's cap)

  The inequality relaxes the floor ``E_i = max(0, E_{i-1} + R t)``
  exactly, and in segment times the report's problem is convex
  (docs/model.md, "Why the NLP's answer is the fastest plan").
* **(t, W, q, E)** for every model with inertia: segment time, the
  rider's work, the squared speed at the segment's end and exertion, with
  an energy inequality (its slack is braking), a kinematic inequality
  (tight unless the rider slows inside the segment), the perspective
  t R(W / t) of the exertion rate and linear power bounds.  Without wind
  and with CP3 it is a convex program (docs/model.md, "Realistic physics as
  a convex program"); segments where its one step is not the ride are cut
  and the problem solved again (`pacing.solvers.refine`), so the final plan
  is tight and `simulate` (the exact ride, `pacing.kinetics`) replays it.

W'bal (Skiba 2015) is not convex: it is solved from the convex CP3 optimum
and from the configured start, and the faster plan is kept.  Wind makes the
inertia program non-convex where the air pushes the rider; there the
certificate of `pacing.solvers.certify` decides.

Build once, solve many: `PacingNLP` holds the problem for one segment count
and structure with course and rider as parameters; `get_problem` keeps one
per (segment count, structure, IPOPT options) in a cache.  Solves from
several threads are safe: each problem takes one thread at a time
(`_serialized`), so threads solving on the same cached problem wait for
each other; processes (`pacing.batch`) or ``reuse=False`` solve side by
side.

References
----------
.. [1] ECMI Modelling Week 2009, group 10, sections 2-5.
.. [2] A. Waechter, L. T. Biegler, Math. Program. 106, 25-57, 2006 (IPOPT).
.. [3] J. A. E. Andersson et al., "CasADi: a software framework for
   nonlinear optimization and optimal control", Math. Prog. Comp. 11,
   1-36, 2019.
.. [4] P. F. Skiba et al., Eur. J. Appl. Physiol. 115, 703-713, 2015.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from functools import lru_cache, wraps

import numpy as np

from ..errors import InputError
from ..model import Model, segment_inputs
from ..result import Result
from ..simulate import simulate
from . import certify, refine
from .options import NLPOptions
from .segments import SCALARS, SEGMENT_PARAMETERS, SPEED_MIN_MS, SPEED_SCALE_MS, Structure, WorkTime
from .staged import StagedNLP

__all__ = ["DEFAULT_PMAX_FRACTION", "PacingNLP", "SCALARS", "SEGMENT_PARAMETERS", "SENSITIVITIES", "Structure",
           "default_ipopt_options", "get_problem", "initial_guess", "make_segment", "simulate_start", "solve"]


def _serialized(method):
    """`method` of a `PacingNLP` under the problem's own lock: one thread at a time in its CasADi solvers.

    CasADi releases the GIL while IPOPT runs, so a second thread could enter
    the same built solver: two threads solving on one cached problem aborted
    the interpreter (double free).  Different problems still solve side by
    side.
    """
    @wraps(method)
    def locked(self, *args, **kwargs):
        with self._lock:
            return method(self, *args, **kwargs)
    return locked


#: The MATLAB's cap: a segment is dropped when P + deltaP + 0.05 Pm > Pm.
DEFAULT_PMAX_FRACTION = 0.95
#: Parameters the sensitivities are taken with respect to: name, rider field, step per unit.
SENSITIVITIES = (
    ("s_per_w_cp", "cp_w", 1.0),                  # seconds gained per +1 W of critical power
    ("s_per_kj_awc", "awc_j", 1000.0),            # per +1 kJ of anaerobic work capacity
    ("s_per_kg_mass_loss", "mass_kg", -1.0),      # per -1 kg of mass
    ("s_per_0p01_m2_cda_loss", "cda_m2", -0.01),  # per -0.01 m^2 of drag area
)
#: Relative agreement of the NLP's time with `simulate`'s for the steady models (the same scheme):
#: IPOPT's tolerance; with braking, the NLP may spread it over segments that `simulate` brakes in one.
STEADY_RTOL = 1e-6
STEADY_BRAKE_RTOL = 1e-4


def make_segment(structure: Structure):
    """The segment function ``(w_prev, w, q, theta) -> (time term, constraints)`` of `structure`."""
    return structure.formulation.segment


def initial_guess(course, rider, model: Model, p_min_w: float = 0.0, p_max_w: float | None = None) -> Result:
    """The best constant power (`constant.best_power`, to 0.5 W), simulated under `model`.

    The plan that just exhausts the rider at the finish spreads exertion
    over the course as the optimum does, unlike critical power (E = 0
    throughout), and IPOPT usually needs fewer iterations from it
    (``benchmarks/bench_robustness.py`` measures both).  Under a convex
    model the optimum is the same from any start; under W'bal the start
    decides which local optimum IPOPT finds (`solve` tries two).  The
    search runs without inertia (vectorised, and the guess need not be
    exact); the guess is then ridden with inertia.
    """
    from .constant import best_power

    steady = model.replace(inertia=False)
    p_max_w = DEFAULT_PMAX_FRACTION * rider.pmax_w if p_max_w is None else p_max_w
    power_w = min(max(best_power(course, rider, model=steady, xtol_w=0.5), p_min_w), p_max_w)
    return simulate_start(course, rider, power_w, model, "constant")


def simulate_start(course, rider, power_w, model: Model, method: str) -> Result:
    """A start for IPOPT: `power_w` simulated under `model`, at steady speeds where the rider would stop with inertia."""
    try:
        return simulate(course, rider, power_w, model=model).replace(method=method)
    except InputError:
        if not model.inertia:
            raise
        return simulate(course, rider, power_w, model=model.replace(inertia=False)).replace(method=method)


def default_ipopt_options(tol: float = 1e-8, *, inertia: bool = False) -> dict:
    """IPOPT options: tight feasibility so that the re-check by simulate holds.

    * (P, v, E): ``mu_strategy`` adaptive with ``adaptive_mu_globalization``
      never-monotone-mode: from the best-constant guess (`initial_guess`)
      the default globalisation falls back to monotone mode on the
      non-convex extensions and crawls (docs/benchmarks.md, "NLP").
    * (t, W, q, E) (``inertia``): the monotone (Fiacco-McCormick) barrier
      update, which needs fewer iterations there (docs/benchmarks.md,
      "Realistic physics").
    * ``min_refinement_steps`` 0: IPOPT still checks each linear solve's
      residual and refines when it is too large, but skips the refinement
      step it otherwise always takes.
    * MUMPS with the AMD ordering (``mumps_pivot_order`` 0): the KKT matrix
      of a chain of segments is banded, and AMD finds its fill-free order
      cheaper than MUMPS's automatic choice (the same iterates).
    * ``mumps_mem_percent`` 20 (default 1000): MUMPS's workspace 20 %
      above its estimate instead of ten times it.  A chain's KKT matrix
      has little fill-in, so the smaller workspace is enough; allocating
      the default cost ~10 % of the realistic NLP's time (Ventoux at 100 m,
      `benchmarks/bench_realistic.py`), and IPOPT enlarges it and factors
      again if MUMPS ever asks for more.
    """
    options = {"tol": tol, "constr_viol_tol": 1e-10, "compl_inf_tol": 1e-9, "bound_relax_factor": 0.0,
               "print_level": 0, "sb": "yes", "max_iter": 3000, "mu_strategy": "adaptive",
               "adaptive_mu_globalization": "never-monotone-mode", "min_refinement_steps": 0,
               "linear_solver": "mumps", "mumps_pivot_order": 0, "mumps_mem_percent": 20}
    if inertia:
        options["mu_strategy"] = "monotone"
        del options["adaptive_mu_globalization"]
    return options


@dataclass
class WarmPoint:
    """A primal-dual start for IPOPT: scaled variables and multipliers of this problem's layout."""

    x: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    time_scale_s: float
    method: str
    mu_init: float = 1e-6

    @classmethod
    def of(cls, solution: "Solution") -> "WarmPoint":
        return cls(np.asarray(solution.sol["x"], dtype=float).ravel(),
                   np.asarray(solution.sol["lam_x"], dtype=float).ravel(),
                   np.asarray(solution.sol["lam_g"], dtype=float).ravel(),
                   float(solution.theta[SCALARS.index("time_scale_s")]), solution.warm_method)


@dataclass
class Solution:
    """One IPOPT solve: the decoded plan and what the post-processing needs."""

    course: object
    model: Model
    inputs: dict
    plan: dict
    converged: bool
    status_text: str
    nit: int
    sol: dict
    params: np.ndarray
    theta: np.ndarray
    g: np.ndarray
    lam_g: np.ndarray
    p_min_w: float
    p_max_w: float
    warm_method: str
    wall_time_s: float
    args: dict = field(default_factory=dict)
    formulation: object = None
    extras: dict = field(default_factory=dict)
    starts: np.ndarray | None = None


class PacingNLP:
    """The pacing NLP for `n` segments and one model structure.

    Course, rider and the model's numbers enter as parameters, so one
    instance serves every course, rider and model of that shape.

    Parameters
    ----------
    n : int
        Number of segments.
    structure : Structure
        Which formulation, variables and constraints (default: the report's).
    ipopt_options : dict
        Options for IPOPT (defaults: `default_ipopt_options`).
    """

    def __init__(self, n: int, structure: Structure | None = None, ipopt_options: dict | None = None):
        if n < 1:
            raise InputError("a course needs at least one segment")
        t0 = time.perf_counter()
        self._lock = threading.RLock()  # `_serialized`: solve calls finish, and both may come from any thread
        self.n = n
        self.structure = structure or Structure()
        self.formulation = self.structure.formulation
        self.ipopt_options = dict(ipopt_options or default_ipopt_options(inertia=self.structure.inertia))
        self.nlp = StagedNLP(self.formulation.segment, n, k=len(self.formulation.variables),
                             m=len(self.formulation.constraints), nq=len(SEGMENT_PARAMETERS), ntheta=len(SCALARS),
                             ipopt_options=self.ipopt_options)
        self.build_time_s = time.perf_counter() - t0

    # ---- one IPOPT solve -------------------------------------------------------
    @_serialized
    def solve_raw(self, course, rider, *, model: Model | None = None, p_min_w: float = 0.0,
                  p_max_w: float | None = None, warm=None, tight=None, start: WarmPoint | None = None,
                  starts=None, exertion_cap: float = 1.0) -> Solution:
        """IPOPT on this course, rider and model from `warm` (a `Result`); no re-check.

        `tight` (a boolean per segment, (t, W, q, E) only) makes those
        segments' kinematic inequality an equality; `start` is a primal-dual
        point of this problem (`WarmPoint`) to start from instead of `warm`;
        `starts` (held structure only) a boolean per segment, True where a
        section of one power starts (`section_starts`); `exertion_cap` the
        upper bound of the exertion (1: the rider's capacity; below it, a
        margin: `exertion_margin`).
        """
        t0 = time.perf_counter()
        model = model or Model()
        n, st, form = self.n, self.structure, self.formulation
        if course.n_segments != n:
            raise InputError(f"this NLP has {n} segments, the course {course.n_segments}")
        p_max_w = DEFAULT_PMAX_FRACTION * rider.pmax_w if p_max_w is None else float(p_max_w)
        if not 0 <= p_min_w < p_max_w < rider.pmax_w:
            raise InputError(f"need 0 <= p_min_w < p_max_w < Pm, got {p_min_w:g}, {p_max_w:g}, Pm={rider.pmax_w:g}")
        needs = Structure.of(model, p_min_w, work_time=st.work_time, held=st.held)
        if needs != st:
            raise InputError(f"this NLP has the structure {st}, the model needs {needs}")
        if st.held and (starts is None or len(starts) != n or not starts[0]):
            raise InputError("a held NLP needs a section start per segment, the first one True")
        if warm is None and start is None:
            warm = initial_guess(course, rider, model, p_min_w, p_max_w)
        inputs = segment_inputs(course, rider, model)
        # ---- parameters ------------------------------------------------
        if start is not None:
            time_scale = start.time_scale_s
        else:  # (t, W, q, E): a term per segment O(1)
            time_scale = warm.total_time_s / (n if isinstance(form, WorkTime) else 1)
        values = dict(rider.to_dict(), efficiency=model.efficiency, wheel_inertia_kg=model.wheel_inertia_kg,
                      power_scale_w=rider.cp_w, time_scale_s=time_scale, p_min_w=p_min_w, p_max_w=p_max_w)
        theta = np.array([values[k] for k in SCALARS], dtype=float)
        q = np.column_stack([inputs[k] for k in SEGMENT_PARAMETERS])
        w0 = np.zeros(len(form.variables))
        if "speed2" in form.variables:
            u0 = min(model.start_speed_ms, inputs["vmax_point_ms"][0])
            w0[form.variables.index("speed2")] = (u0 / SPEED_SCALE_MS) ** 2
        if st.held and "time" in form.variables:  # the held row of the first segment reads W / t before it
            w0[form.variables.index("time")] = 1.0
        params = self.nlp.pack_parameters(q, theta, w0)
        # ---- bounds and initial guess, variable by variable -----------------
        columns = form.columns(inputs, warm if start is None else None, rider, p_min_w, p_max_w)
        if st.held:  # the step of power: free where a section starts, 0 inside it
            free = np.where(np.asarray(starts, dtype=bool), np.inf, 0.0)
            power = (np.zeros(n) if start is not None or warm is None
                     else np.clip(warm.power_w, p_min_w, p_max_w) / rider.cp_w)
            step = np.diff(np.concatenate([[0.0], power]))
            columns["step"] = (-free, free, np.where(np.isfinite(free), 0.0, step))
        lbx, ubx, x0 = (np.column_stack([np.broadcast_to(columns[v][j], (n,)) for v in form.variables]).ravel()
                        for j in range(3))
        if exertion_cap < 1.0:
            ubx = ubx.reshape(n, -1)
            e = form.variables.index("exertion")
            ubx[:, e] = np.minimum(ubx[:, e], exertion_cap)
            ubx = ubx.ravel()
        if start is not None:
            x0 = np.clip(start.x, lbx, ubx)
        lbg, ubg = np.tile(form.lbg, n), np.tile(form.ubg, n)
        if tight is not None:
            rows = np.flatnonzero(tight) * len(form.constraints) + form.constraints.index("kinematics")
            lbg[rows] = 0.0
        # ---- solve -------------------------------------------------------
        args = dict(p=params, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        if start is None:
            solver = self.nlp.solver
            sol = solver(x0=x0, **args)
        else:
            solver = self.nlp.warm_solver(self.ipopt_options, start.mu_init)
            sol = solver(x0=x0, lam_x0=start.lam_x, lam_g0=start.lam_g, **args)
        stats = solver.stats()
        status_text = stats.get("return_status", "unknown")
        converged = bool(stats.get("success", False)) and status_text in ("Solve_Succeeded",
                                                                          "Solved_To_Acceptable_Level")
        m = len(form.constraints)
        x = np.asarray(sol["x"], dtype=float).reshape(n, len(form.variables))
        plan = form.decode(x, inputs, rider, w0)
        return Solution(course=course, model=model, inputs=inputs, plan=plan, converged=converged,
                        status_text=status_text, nit=int(stats.get("iter_count", 0)), sol=sol, params=params,
                        theta=theta, g=np.asarray(sol["g"], dtype=float).reshape(n, m),
                        lam_g=np.asarray(sol["lam_g"], dtype=float).reshape(n, m), p_min_w=p_min_w,
                        p_max_w=p_max_w, warm_method=warm.method if start is None else start.method, args=args,
                        formulation=form, starts=None if starts is None else np.asarray(starts, dtype=bool),
                        wall_time_s=time.perf_counter() - t0)

    @_serialized
    def solve(self, course, rider, *, model: Model | None = None, p_min_w: float = 0.0,
              p_max_w: float | None = None, warm=None, sensitivities: bool = True,
              replay_rtol: float = 1e-3, slack_rtol: float = 1e-4) -> Result:
        """Solve for one course, rider and model (no refinement); `warm` is a `Result` to start from."""
        t0 = time.perf_counter()
        solution = self.solve_raw(course, rider, model=model, p_min_w=p_min_w, p_max_w=p_max_w, warm=warm)
        result = self.finish(solution, rider, sensitivities=sensitivities, replay_rtol=replay_rtol,
                             slack_rtol=slack_rtol)
        return result.replace(wall_time_s=time.perf_counter() - t0)

    # ---- post-processing: every plan is re-checked by simulate ----------------
    @_serialized
    def finish(self, solution: Solution, rider, *, sensitivities: bool = True, replay_rtol: float = 1e-3,
               slack_rtol: float = 1e-4, nit: int | None = None, gap_rtol: float = 1e-4) -> Result:
        """The `Result` of a solve: the plan replayed by `simulate`, its certificate and sensitivities."""
        course, model, plan, st = solution.course, solution.model, solution.plan, self.structure
        p_min_w, p_max_w = solution.p_min_w, solution.p_max_w
        nlp_time = float(np.sum(plan["time_s"]))
        status_text, converged = solution.status_text, solution.converged
        extras = {"ipopt_status": solution.status_text, "build_time_s": self.build_time_s,
                  "warm_start": solution.warm_method, "p_max_w": p_max_w, "p_min_w": p_min_w,
                  "nlp_time_s": nlp_time,
                  "formulation": "(t, W, q, E)" if st.inertia else ("(t, W, E)" if st.work_time else "(P, v, E)")}
        extras.update(solution.extras)
        if isinstance(self.formulation, WorkTime):
            extras.update(self._tightness(solution, slack_rtol))
        rtol = replay_rtol if st.inertia else (STEADY_BRAKE_RTOL if st.brake else STEADY_RTOL)
        e_tol = replay_rtol if st.inertia else 1e-6
        replay = extras.pop("replay", None) or _replay(solution, rider)
        checked = replay["result"]
        if checked is None:
            feasible = False
            status_text += f"; plan failed the re-check by simulate: {replay['error']}"
        else:
            feasible = checked.max_exertion <= 1 + e_tol and abs(replay["rtol"]) <= rtol
            extras["replay_rtol"] = replay["rtol"]
            if converged and not feasible:
                status_text += (f"; plan failed the re-check by simulate (max exertion {checked.max_exertion:.8f}, "
                                f"time {checked.total_time_s:.6f} s vs {nlp_time:.6f} s)")
        success = converged and feasible
        extras["certified_global"] = bool(success and status_text == "Solve_Succeeded"
                                          and self._certified(solution, extras, slack_rtol, gap_rtol))
        if st.held:
            extras["sections"] = int(np.count_nonzero(solution.starts))
        if success and sensitivities and not st.held:
            extras["sensitivities"] = self._sensitivities(solution)
        status = 0 if success else (1 if not converged else 2)
        if checked is None:  # nothing to replay: the NLP's own arrays
            power = np.clip(plan["power_w"], p_min_w, p_max_w)
            checked = Result(course=course, rider=rider, power_w=power, speed_ms=course.distance_m / plan["time_s"],
                             time_s=plan["time_s"], exertion=np.clip(plan["exertion"], 0, None), model=model)
        return Result(course=course, rider=rider, power_w=checked.power_w, speed_ms=checked.speed_ms,
                      time_s=checked.time_s, exertion=checked.exertion, method="nlp", success=success,
                      status=status, message=status_text, nit=solution.nit if nit is None else nit, model=model,
                      wall_time_s=solution.wall_time_s, extras=extras, series=dict(checked.series))

    def _tightness(self, solution: Solution, slack_rtol: float) -> dict:
        """Kinematic slack, braking and the speed floor of a (t, W, q, E) solution, for the extras."""
        plan, form = solution.plan, self.formulation
        slack = plan["kinematic_slack_s"]
        rel = slack / plan["time_s"]
        unit = solution.theta[SCALARS.index("power_scale_w")] * solution.inputs["distance_m"] / SPEED_SCALE_MS
        braking = np.maximum(-solution.g[:, form.constraints.index("energy")] * unit, 0.0)
        low = min(np.min(plan["end_speed_ms"]), np.inf)
        return {"kinematic_slack_max_s": float(np.max(slack)), "kinematic_slack_max_rel": float(np.max(rel)),
                "kinematic_slack_total_s": float(np.sum(np.maximum(slack, 0.0))),
                "kinematic_slack_segments": int(np.sum(rel > slack_rtol)),
                "braking_energy_j": float(np.sum(braking)), "min_speed_ms": float(low)}

    def _certified(self, solution: Solution, extras: dict, slack_rtol: float, gap_rtol: float) -> bool:
        """Whether docs/model.md proves this solve's optimum global.

        (P, v, E): the report's model.  (t, W, q, E) with CP3: the relaxed
        program converged at full tolerance and is convex (no wind) or has
        a convex Lagrangian (`pacing.solvers.certify`), the final plan is
        tight (no slack left, off the speed floor), and its time is within
        ``gap_rtol`` of the relaxed optimum, a lower bound.
        """
        st, model = self.structure, solution.model
        if st.held:  # the held rows tie powers by equalities that are not convex in (t, W): never certified
            return False
        if st.work_time:  # the steady (t, W, E) program: convex without wind and W'bal
            return not st.wind and not st.wbal and extras["min_speed_ms"] > 1.001 * SPEED_MIN_MS
        if not st.inertia:
            return model.is_report
        if st.wbal or extras.get("relaxed_status") != "Solve_Succeeded":
            return False
        if extras["kinematic_slack_segments"] or extras["min_speed_ms"] <= 1.001 * SPEED_MIN_MS:
            return False
        if st.wind and not extras.get("wind_certificate", False):
            return False
        return extras.get("optimality_gap_s", np.inf) <= gap_rtol * extras["nlp_time_s"]

    def _sensitivities(self, solution: Solution) -> dict:
        """Seconds gained per unit change of rider parameters (envelope theorem).

        At the optimum, dT*/dtheta = d/dtheta [f + lam_g' g] with x and the
        multipliers held fixed; the objective is T / time_scale.
        """
        sol, theta = solution.sol, solution.theta
        grad = np.asarray(self.nlp.dlag_dtheta(sol["x"], solution.params, 1.0, sol["lam_g"]), dtype=float).ravel()
        grad *= theta[SCALARS.index("time_scale_s")]
        return {key: float(-grad[SCALARS.index(field)] * step) for key, field, step in SENSITIVITIES}


@lru_cache(maxsize=16)
def _cached_problem(n: int, structure: Structure, options: tuple) -> PacingNLP:
    return PacingNLP(n, structure, dict(options))


def get_problem(n: int, ipopt_options: dict | None = None, structure: Structure | None = None) -> PacingNLP:
    """The cached `PacingNLP` for `n` segments, this structure and these IPOPT options."""
    structure = structure or Structure()
    options = tuple(sorted((ipopt_options or default_ipopt_options(inertia=structure.inertia)).items()))
    return _cached_problem(n, structure, options)


def solve(course, rider, options: NLPOptions | dict | None = None, *, model: Model | None = None,
          **values) -> Result:
    """Fastest plan for `course` and `rider` (IPOPT through CasADi).

    Parameters
    ----------
    options : NLPOptions or mapping, optional
        ``warm_start`` ("constant": the best constant power, `initial_guess`;
        "heuristic": a run of the report's heuristic with
        ``heuristic_options``; or any `Result`), ``tol``, ``max_iter``,
        ``p_min_w`` and ``p_max_w`` [W] (default 0 and 0.95 Pm),
        ``ipopt_options`` (override `default_ipopt_options`),
        ``sensitivities``, ``reuse`` (the cached problem of this segment
        count), ``refine_rounds``, ``slack_rtol``, ``replay_rtol`` and
        ``wbal_cp3_start``; keywords change fields.  See `NLPOptions`.
    model : Model, optional
        Physics and fatigue options (default: the report's model).

    Returns
    -------
    Result
        ``status`` as in `pacing.result.STATUS`; ``extras`` holds
        ``ipopt_status``, ``certified_global``, the sensitivities and, with
        inertia, the refinement and the kinematic slack (docs/model.md,
        "Refinement").  With refinement the result's course is the refined
        course (more segments, the same road).
    """
    opts = NLPOptions.make(options, **values)
    t0 = time.perf_counter()
    model = model or Model()
    warm = _warm_start(course, rider, model, opts)
    starts = None if opts.sections_m is None else section_starts(course, opts.sections_m)
    if starts is not None and warm is not None:  # a start that holds each section's power
        warm = simulate_start(course, rider, held_power(warm.power_w, warm.time_s, starts), model, warm.method)
    structure = _structure(model, opts)
    if structure.wbal and opts.wbal_cp3_start:
        result = _solve_wbal(course, rider, model, opts, warm, starts)
    else:
        result = _solve_refined(course, rider, model, opts, warm, starts=starts)
    return result.replace(wall_time_s=time.perf_counter() - t0)


def _structure(model, opts: NLPOptions) -> Structure:
    return Structure.of(model, opts.p_min_w, work_time=opts.formulation == "work-time",
                        held=opts.sections_m is not None)


def section_starts(course, sections_m) -> np.ndarray:
    """True for each segment where a section starts; `sections_m` are section starts [m] along the course.

    Each start moves to the nearest segment end (a section is a run of whole
    segments); the first segment always starts one.
    """
    points = course.cumulative_m
    edges = np.asarray(sections_m, dtype=float)
    edges = edges[(edges > 0) & (edges < points[-1])]
    nearest = np.clip(np.searchsorted(points, edges), 1, len(points) - 1)
    nearest = np.where(np.abs(points[nearest - 1] - edges) < np.abs(points[nearest] - edges), nearest - 1, nearest)
    starts = np.zeros(course.n_segments, dtype=bool)
    starts[0] = True
    starts[nearest[(nearest > 0) & (nearest < course.n_segments)]] = True
    return starts


def held_power(power_w, time_s, starts) -> np.ndarray:
    """Each section's time-weighted mean of `power_w` [W], on every segment of the section."""
    section = np.cumsum(np.asarray(starts, dtype=bool)) - 1
    work = np.bincount(section, weights=np.asarray(power_w) * np.asarray(time_s))
    time = np.bincount(section, weights=np.asarray(time_s))
    return (work / time)[section]


def _ipopt(opts: NLPOptions, structure: Structure) -> dict:
    ipopt = default_ipopt_options(opts.tol, inertia=structure.inertia)
    ipopt["max_iter"] = opts.max_iter
    ipopt.update(opts.ipopt_options or {})
    return ipopt


def _warm_start(course, rider, model, opts):
    """The configured start as a `Result` on `course` (None: `initial_guess`)."""
    if isinstance(opts.warm_start, Result):
        warm = opts.warm_start
        if warm.course.n_segments != course.n_segments:
            raise InputError(f"the warm start has {warm.course.n_segments} segments, the course "
                             f"{course.n_segments}")
        if not model.is_report:  # re-simulate the warm start's powers under this model
            warm = simulate_start(course, rider, np.clip(warm.power_w, opts.p_min_w, None), model, warm.method)
        return warm
    if opts.warm_start == "heuristic":
        from .heuristic import solve as heuristic

        warm = heuristic(course, rider, opts.heuristic_options)
        if not model.is_report:
            warm = simulate_start(course, rider, warm.power_w, model, "heuristic")
        return warm
    if opts.warm_start == "exact":  # the certified optimum of the report's model (pacing.solvers.exact)
        from .exact import solve as exact

        warm = exact(course, rider, p_min_w=opts.p_min_w, p_max_w=opts.p_max_w)
        if not model.is_report:
            warm = simulate_start(course, rider, warm.power_w, model, "exact")
        return warm
    return None


def _solve_refined(course, rider, model, opts: NLPOptions, warm, start=None, starts=None) -> Result:
    """`refined_solution`, finished: the plan re-checked by simulate, certified, with its sensitivities."""
    problem, solution, nit, build = refined_solution(course, rider, model, opts, warm, start, starts)
    result = problem.finish(solution, rider, sensitivities=opts.sensitivities, replay_rtol=opts.replay_rtol,
                            slack_rtol=opts.slack_rtol, nit=nit, gap_rtol=opts.gap_rtol)
    return result.replace(extras={"build_time_s": build})


def carry_point(solution: Solution, formulation, rider, mu_init: float = 1e-4) -> WarmPoint:
    """A `Solution`'s primal-dual point in the layout of another formulation on the same course.

    Variables and constraints are matched by name; W'bal's surplus and
    deficit work come from the work and critical power (A - B = W - CP t),
    and its new rows start with zero multipliers.
    """
    source = solution_formulation(solution)
    n = solution.course.n_segments
    k0, m0 = len(source.variables), len(source.constraints)
    x0 = np.asarray(solution.sol["x"], dtype=float).reshape(n, k0)
    lx0 = np.asarray(solution.sol["lam_x"], dtype=float).reshape(n, k0)
    lg0 = np.asarray(solution.sol["lam_g"], dtype=float).reshape(n, m0)
    x = np.zeros((n, len(formulation.variables)))
    lam_x = np.zeros_like(x)
    lam_g = np.zeros((n, len(formulation.constraints)))
    for j, name in enumerate(formulation.variables):
        if name in source.variables:
            x[:, j], lam_x[:, j] = x0[:, source.variables.index(name)], lx0[:, source.variables.index(name)]
    if "surplus" in formulation.variables and "surplus" not in source.variables:
        diff = x0[:, source.variables.index("work")] - rider.cp_w / rider.cp_w * x0[:, source.variables.index("time")]
        x[:, formulation.variables.index("surplus")] = np.maximum(diff, 0.0)
        x[:, formulation.variables.index("deficit")] = np.maximum(-diff, 0.0)
    for j, name in enumerate(formulation.constraints):
        if name in source.constraints:
            lam_g[:, j] = lg0[:, source.constraints.index(name)]
    return WarmPoint(x.ravel(), lam_x.ravel(), lam_g.ravel(), float(solution.theta[SCALARS.index("time_scale_s")]),
                     solution.warm_method, mu_init=mu_init)


def solution_formulation(solution: Solution):
    """The formulation a `Solution` was solved in."""
    return solution.formulation


def refined_solution(course, rider, model, opts: NLPOptions, warm, start=None, starts=None):
    """The NLP, refined until `simulate` replays its plan (docs/model.md, "Refinement").

    Each round: the relaxed program; where kinematic slack is left, the
    same program with every kinematic inequality an equality, from the
    relaxed optimum (the relaxed time is a lower bound, the tight one a
    plan, their difference the optimality gap); the plan ridden by
    `simulate`.  If the ride's time and exertion are within ``replay_rtol``
    the round is the last; otherwise the segments where the NLP's step is
    not the ride, or is slack, are cut (`pacing.solvers.refine`) and the
    next round starts from the relaxed optimum carried over to the pieces.
    Returns (problem, solution, IPOPT iterations, build time); the
    solution's extras hold the refinement's record.  With held sections
    (`starts`), a cut segment's pieces belong to its section.
    """
    structure = _structure(model, opts)
    ipopt = _ipopt(opts, structure)
    rounds = opts.refine_rounds if structure.inertia else 0
    history, nit, build = [], 0, 0.0
    for k in range(rounds + 1):
        problem = (get_problem(course.n_segments, ipopt, structure) if opts.reuse
                   else PacingNLP(course.n_segments, structure, ipopt))
        build += problem.build_time_s
        relaxed = problem.solve_raw(course, rider, model=model, p_min_w=opts.p_min_w, p_max_w=opts.p_max_w,
                                    warm=warm, start=start, starts=starts)
        nit += relaxed.nit
        solution = relaxed
        if not structure.inertia or not relaxed.converged:
            break
        plan = relaxed.plan
        slack = plan["kinematic_slack_s"] > opts.slack_rtol * plan["time_s"]
        record = {"segments": int(course.n_segments), "iterations": relaxed.nit,
                  "relaxed_time_s": float(np.sum(plan["time_s"])), "slack_segments": int(slack.sum())}
        history.append(record)
        # 1. where the NLP's step is not the ride (slack aside): cut, and solve again
        defects, speed_defects = refine.local_defects(relaxed.inputs, rider, model, plan)
        defects, speed_defects = np.where(slack, 0.0, defects), np.where(slack, 0.0, speed_defects)
        cut = dict(inputs=relaxed.inputs, rider=rider, model=model, replay_rtol=opts.replay_rtol,
                   min_length_m=opts.refine_min_m)
        cuts = refine.choose_cuts(plan, defects, speed_defects, slack=None, **cut)
        slack_cuts = refine.choose_cuts(plan, 0 * defects, 0 * speed_defects, slack=slack, **cut) if slack.any() else {}
        if not slack.any() or not cuts or k == rounds:
            # 2. the plan: tight where the relaxation left slack; its ride; the gap
            if slack.any():
                tight = problem.solve_raw(course, rider, model=model, p_min_w=opts.p_min_w, p_max_w=opts.p_max_w,
                                          tight=np.ones(course.n_segments, dtype=bool), start=WarmPoint.of(relaxed),
                                          starts=starts)
                nit += tight.nit
                record["tight_iterations"] = tight.nit
                if tight.converged:
                    solution = tight
            nlp_time = float(np.sum(solution.plan["time_s"]))
            replay = _replay(solution, rider)
            solution.extras["replay"] = replay
            gap = nlp_time - record["relaxed_time_s"]
            record.update(nlp_time_s=nlp_time, replay_rtol=replay["rtol"], gap_s=gap,
                          replay_max_exertion=replay.get("max_exertion", np.inf))
            holds = (replay["ok"] and abs(replay["rtol"]) <= opts.replay_rtol
                     and replay["max_exertion"] <= 1 + opts.replay_rtol)
            if holds and gap <= opts.gap_rtol * nlp_time or k == rounds:
                break
            if not holds:  # the tight plan is not the ride somewhere: where its step is not
                t_def, u_def = refine.local_defects(solution.inputs, rider, model, solution.plan)
                cuts = refine.choose_cuts(solution.plan, t_def, u_def, slack=None, **cut)
        cuts = {**slack_cuts, **cuts}
        record["split"] = len(cuts)
        if not cuts:
            break
        course_next = refine.split_course(course, cuts)
        pieces = refine.counts(course.n_segments, cuts)
        model_next = refine.split_model(model, pieces)
        if starts is not None:  # each piece in its segment's section; only a first piece can start one
            held, starts = starts, np.zeros(int(pieces.sum()), dtype=bool)
            starts[np.cumsum(pieces) - pieces] = held
        start = refine.split_point(relaxed, problem.formulation, cuts, rider)
        warm = None
        course, model = course_next, model_next
    if structure.inertia and relaxed.converged:
        solution, extra_nit = exertion_margin(problem, solution, rider, opts, starts, tight=solution is not relaxed)
        nit += extra_nit
        extras = {"refinement": history, "refined_segments": int(course.n_segments),
                  "relaxed_status": relaxed.status_text, "relaxed_time_s": float(np.sum(relaxed.plan["time_s"])),
                  "tight_solve": solution is not relaxed}
        if structure.wind and not structure.wbal:
            ok, worst = certify.windy_lagrangian_convex(problem, relaxed)
            extras["wind_certificate"] = ok
            extras["wind_certificate_margin"] = worst
        extras["optimality_gap_s"] = float(np.sum(solution.plan["time_s"]) - extras["relaxed_time_s"])
        solution.extras.update(extras)
    return problem, solution, nit, build


#: Most re-solves of `exertion_margin`.
MARGIN_ROUNDS = 3


def exertion_margin(problem, solution: Solution, rider, opts: NLPOptions, starts=None,
                    tight: bool = False) -> tuple[Solution, int]:
    """Where simulate's ride of the plan overshoots only the exertion: the program again with E <= 1 - margin.

    The NLP's step and the exact ride (`exact_ride`) differ by a little
    time on each segment; summed with the exertion's rate where the rider
    rides above critical power, that can exceed the replay's tolerance of
    the exertion while the time is well within it, and cutting more
    segments then removes it only slowly.  The overshoot of the ride over
    the plan's exertion barely moves when the plan changes a little, so
    the program is solved again, from its own optimum, with the exertion
    bounded by 1 minus that overshoot (and a quarter of the tolerance),
    at most `MARGIN_ROUNDS` times.  The plan is the optimum of that
    program: a capacity held back, its cost in time in the optimality gap
    (and the certificate with it).  Returns the solution (``extras``
    ``exertion_cap`` where one was needed) and the IPOPT iterations spent;
    `tight`: the solution is the program with every kinematic row an
    equality, and so is the re-solve.
    """
    replay, cap, nit = solution.extras.get("replay"), 1.0, 0
    tight = np.ones(solution.course.n_segments, dtype=bool) if tight else None
    for _ in range(MARGIN_ROUNDS):
        if not replay or not replay["ok"] or abs(replay["rtol"]) > opts.replay_rtol:
            break
        excess = replay["max_exertion"] - 1.0
        if excess <= opts.replay_rtol:
            break
        cap -= excess + 0.25 * opts.replay_rtol
        again = problem.solve_raw(solution.course, rider, model=solution.model, p_min_w=solution.p_min_w,
                                  p_max_w=solution.p_max_w, tight=tight, start=WarmPoint.of(solution),
                                  starts=starts, exertion_cap=cap)
        nit += again.nit
        if not again.converged:
            break
        replay = _replay(again, rider)
        again.extras.update({**solution.extras, "replay": replay, "exertion_cap": cap})
        solution = again
    return solution, nit


def _replay(solution: Solution, rider) -> dict:
    """`simulate`'s ride of a (t, W, q, E) solution's plan: its result, time difference and whether it holds."""
    plan = solution.plan
    nlp_time = float(np.sum(plan["time_s"]))
    try:
        ride = simulate(solution.course, rider, np.clip(plan["power_w"], solution.p_min_w, solution.p_max_w),
                        model=solution.model)
    except InputError as exc:
        return {"ok": False, "rtol": np.inf, "result": None, "error": str(exc)}
    rtol = (ride.total_time_s - nlp_time) / nlp_time
    return {"ok": True, "rtol": float(rtol), "result": ride, "max_exertion": ride.max_exertion}


def _solve_wbal(course, rider, model, opts: NLPOptions, warm, held=None) -> Result:
    """W'bal from the convex CP3 optimum and from the configured start; the faster success wins.

    The CP3 optimum (refined, with inertia) is carried over to W'bal's
    variables (`carry_point`: the surplus and deficit work from W - CP t);
    without inertia its powers are simulated under W'bal.  The extras
    record each start's time, iterations and wall time.  `held`: the
    section starts of held sections (`section_starts`), or None.
    """
    t0 = time.perf_counter()
    cp3_model = model.replace(fatigue="cp3")
    structure = _structure(model, opts)
    starts, cost = {}, {}
    if structure.inertia or structure.work_time:
        problem, solution, nit, build = refined_solution(course, rider, cp3_model, opts, warm, starts=held)
        cp3 = problem.finish(solution, rider, sensitivities=False, replay_rtol=opts.replay_rtol,
                             slack_rtol=opts.slack_rtol, nit=nit, gap_rtol=opts.gap_rtol)
        if solution.converged:
            start = carry_point(solution, structure.formulation, rider)
            start.method = "cp3"
            t1 = time.perf_counter()
            starts["cp3"] = _solve_refined(solution.course, rider, refine_model_like(model, course, solution.course),
                                           opts, None, start, starts=solution.starts)
    else:
        cp3 = _solve_refined(course, rider, cp3_model, opts.replace(sensitivities=False), warm, starts=held)
        t1 = time.perf_counter()
        if cp3.success or cp3.status == 2:
            starts["cp3"] = _solve_refined(course, rider, model, opts,
                                           simulate_start(course, rider, cp3.power_w, model, "cp3"), starts=held)
    if "cp3" in starts:
        cost["cp3"] = (time.perf_counter() - t1, starts["cp3"].nit)
    t2 = time.perf_counter()
    starts["default"] = _solve_refined(course, rider, model, opts, warm, starts=held)
    cost["default"] = (time.perf_counter() - t2, starts["default"].nit)
    label = {"cp3": "cp3", "default": starts["default"].extras.get("warm_start", "constant")}
    times = {label[k]: (r.total_time_s if r.success else None) for k, r in starts.items()}
    ok = [k for k, r in starts.items() if r.success]
    best = min(ok, key=lambda k: starts[k].total_time_s) if ok else "default"
    result = starts[best]
    nit = cp3.nit + sum(r.nit for r in starts.values())
    return result.replace(nit=nit, wall_time_s=time.perf_counter() - t0, extras={
        "wbal_start": label[best], "wbal_start_times_s": times,
        "wbal_start_iterations": {label[k]: c[1] for k, c in cost.items()},
        "wbal_start_wall_s": {label[k]: c[0] for k, c in cost.items()},
        "cp3_time_s": cp3.total_time_s if cp3.success else None, "cp3_iterations": cp3.nit})


def refine_model_like(model: Model, course, refined) -> Model:
    """`model` on `refined` (a refinement of `course`): per-segment wind repeated over the pieces."""
    if not any(isinstance(getattr(model, k), tuple) for k in ("wind_speed_ms", "wind_from_deg")):
        return model
    edges = np.concatenate([[0.0], np.cumsum(course.distance_m)])
    mids = np.cumsum(refined.distance_m) - 0.5 * refined.distance_m
    owner = np.clip(np.searchsorted(edges, mids) - 1, 0, course.n_segments - 1)
    parts = np.bincount(owner, minlength=course.n_segments)
    return refine.split_model(model, parts)
