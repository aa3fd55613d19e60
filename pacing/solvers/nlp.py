"""Optimal pacing as a nonlinear program, solved by IPOPT through CasADi.

The report's model (``Model()``): decision variables per segment i = 1..n
are power P_i [W], speed v_i [m/s] and exertion E_i [-] after the segment::

    minimise    T = sum_i d_i / v_i
    subject to  1/2 rho c_wA v_i^3 + m g (c_r + s_i) v_i - P_i = 0     (power balance, eq. 7)
                E_i >= E_{i-1} + R(P_i) d_i / v_i,  E_0 = 0           (exertion, eqs. 11-12)
                0 <= E_i <= 1                                         (eq. 14)
                P_min <= P_i <= P_max  (default P_max = 0.95 Pm, the MATLAB's cap)

The inequality relaxes the floor ``E_i = max(0, E_{i-1} + R t)`` exactly
(docs/model.md), and written in segment times t_i = d_i / v_i the problem
is convex, so IPOPT's local optimum is the global one (``certified_global``).

Extensions (`pacing.model.Model`), each a change of the same segment:

* inertia: the speed variable is the speed u_{i+1} at the segment's end,
  t_i = d_i / v_i with v_i = (u_i + u_{i+1}) / 2, and the balance becomes
  ``1/2 m_eff (u_{i+1}^2 - u_i^2) v_i / d_i + F(v_i) v_i + B_i v_i - eta P_i = 0``;
* braking: a brake force B_i >= 0 [N] and speed bounds from the cornering
  limit;
* W'bal: a surplus a_i >= 0 and a deficit b_i >= 0 with
  ``P_i - CP = a_i - b_i`` and ``E_i >= E_{i-1} exp(-b_i t_i / W') + a_i t_i / W'``;
* wind, air density, efficiency: in F and eta, through parameters.

Build once, solve many: `PacingNLP` holds the problem for one segment count
and model structure with course and rider as parameters; `solve` keeps one
per (segment count, structure, IPOPT options) in a cache.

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

import time
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ..dynamics import resistive_force
from ..errors import InputError
from ..fatigue import cp3_rate
from ..model import Model, segment_inputs
from ..result import Result
from ..simulate import simulate
from .options import NLPOptions
from .staged import StagedNLP

#: The MATLAB's cap: a segment is dropped when P + deltaP + 0.05 Pm > Pm.
DEFAULT_PMAX_FRACTION = 0.95
#: Variable scales: exertion is O(1), speed O(10), power O(100), force O(m g).
SPEED_SCALE_MS = 10.0
SPEED_MIN_MS = 0.1
#: The scalar parameters, in the order of the parameter vector.
SCALARS = ("mass_kg", "crr", "cda_m2", "g_ms2", "pmax_w", "cp_w", "awc_j", "efficiency", "wheel_inertia_kg",
           "power_scale_w", "time_scale_s")
#: Per-segment parameters.
SEGMENT_PARAMETERS = ("distance_m", "grade", "rho_kg_m3", "headwind_ms", "crosswind_ms")
#: Parameters the sensitivities are taken with respect to: name, rider field, step per unit.
SENSITIVITIES = (
    ("s_per_w_cp", "cp_w", 1.0),                  # seconds gained per +1 W of critical power
    ("s_per_kj_awc", "awc_j", 1000.0),            # per +1 kJ of anaerobic work capacity
    ("s_per_kg_mass_loss", "mass_kg", -1.0),      # per -1 kg of mass
    ("s_per_0p01_m2_cda_loss", "cda_m2", -0.01),  # per -0.01 m^2 of drag area
)


@dataclass(frozen=True)
class Structure:
    """What changes the shape of the NLP (the rest are parameter values)."""

    inertia: bool = False
    wbal: bool = False
    brake: bool = False
    wind: bool = False
    held: bool = False

    @classmethod
    def of(cls, model: Model, held: bool = False) -> "Structure":
        return cls(inertia=model.inertia, wbal=model.fatigue == "wbal", brake=model.has_speed_limit,
                   wind=model.has_wind, held=held)

    @property
    def variables(self) -> tuple[str, ...]:
        """Names of the per-segment decision variables, in order."""
        names = ["power", "end_speed" if self.inertia else "speed", "exertion"]
        if self.wbal:
            names += ["surplus", "deficit"]
        if self.brake:
            names.append("brake")
        if self.held:
            names.append("step")
        return tuple(names)

    @property
    def n_constraints(self) -> int:
        return 2 + int(self.wbal) + int(self.held)


def make_segment(structure: Structure):
    """The segment function ``(w_prev, w, q, theta) -> (time term, constraints)``."""
    index = {name: i for i, name in enumerate(structure.variables)}

    def segment(w_prev, w, q, theta):
        par = {k: theta[i] for i, k in enumerate(SCALARS)}
        seg = {k: q[i] for i, k in enumerate(SEGMENT_PARAMETERS)}
        ps = par["power_scale_w"]
        mg = par["mass_kg"] * par["g_ms2"]
        power = ps * w[index["power"]]
        # ---- speed and time ------------------------------------------------
        if structure.inertia:
            u_prev = SPEED_SCALE_MS * w_prev[index["end_speed"]]
            u = SPEED_SCALE_MS * w[index["end_speed"]]
            speed = 0.5 * (u_prev + u)
        else:
            speed = SPEED_SCALE_MS * w[index["speed"]]
        seg_time = seg["distance_m"] / speed
        # ---- dynamics: power balance --------------------------------------
        force = resistive_force(speed, seg["grade"], seg["rho_kg_m3"], seg["headwind_ms"], seg["crosswind_ms"],
                                mass_kg=par["mass_kg"], crr=par["crr"], g_ms2=par["g_ms2"], cda_m2=par["cda_m2"],
                                wind=structure.wind, sqrt=ca.sqrt)
        if structure.brake:
            force = force + mg * w[index["brake"]]
        balance = force * speed - par["efficiency"] * power
        if structure.inertia:
            m_eff = par["mass_kg"] + par["wheel_inertia_kg"]
            balance = balance + 0.5 * m_eff * (u * u - u_prev * u_prev) * speed / seg["distance_m"]
        constraints = [balance / ps]
        # ---- path constraints: exertion ------------------------------------
        e, e_prev = w[index["exertion"]], w_prev[index["exertion"]]
        if structure.wbal:
            # P - CP = a - b with a, b >= 0: the surplus above CP is spent, the deficit below recovers
            a, b = ps * w[index["surplus"]], ps * w[index["deficit"]]
            spend = a * seg_time / par["awc_j"]
            constraints.append(e - e_prev * ca.exp(-b * seg_time / par["awc_j"]) - spend)
            constraints.append((a - b - power + par["cp_w"]) / ps)
        else:
            rate = cp3_rate(power, par["pmax_w"], par["cp_w"], par["awc_j"])
            constraints.append(e - e_prev - rate * seg_time)
        # ---- held sections: the power may change only where the step variable is free ----
        if structure.held:
            constraints.append(w[index["power"]] - w_prev[index["power"]] - w[index["step"]])
        return seg_time / par["time_scale_s"], ca.vertcat(*constraints)

    return segment


def initial_guess(course, rider, model: Model, p_min_w: float = 0.0, p_max_w: float | None = None) -> Result:
    """The best constant power (`constant.best_power`, to 0.5 W), simulated under `model`.

    The plan that just exhausts the rider at the finish spreads exertion
    over the course as the optimum does, unlike critical power (E = 0
    throughout), and IPOPT usually needs fewer iterations from it
    (``benchmarks/bench_robustness.py`` measures both).  Under the report's model the
    optimum is the same from any start; under the non-convex extensions the
    start decides which local optimum IPOPT finds, and neither start finds
    the better one everywhere (``benchmarks/bench_robustness.py`` compares
    them).  The search runs without inertia (vectorised, and the guess
    need not be exact).  With inertia, one mean-speed step cannot
    carry a high entry speed up a long steep segment at constant power (the
    speed would change sign within the step); the optimum avoids such
    states, so a steady-speed start is good enough for IPOPT.
    """
    from .constant import best_power

    steady = model.replace(inertia=False)
    p_max_w = DEFAULT_PMAX_FRACTION * rider.pmax_w if p_max_w is None else p_max_w
    power_w = min(max(best_power(course, rider, model=steady, xtol_w=0.5), p_min_w), p_max_w)
    return simulate_start(course, rider, power_w, model, "constant")


def simulate_start(course, rider, power_w, model: Model, method: str) -> Result:
    """A start for IPOPT: `power_w` simulated under `model`, without inertia where one step cannot carry it."""
    try:
        return simulate(course, rider, power_w, model=model).replace(method=method)
    except InputError:
        if not model.inertia:
            raise
        return simulate(course, rider, power_w, model=model.replace(inertia=False)).replace(method=method)


def default_ipopt_options(tol: float = 1e-8) -> dict:
    """IPOPT options: tight feasibility so that the re-check by simulate holds.

    * ``mu_strategy`` adaptive with ``adaptive_mu_globalization``
      never-monotone-mode: from the best-constant guess (`initial_guess`)
      the default globalisation falls back to monotone mode on the
      non-convex extensions and crawls (docs/benchmarks.md, "NLP").
    * ``min_refinement_steps`` 0: IPOPT still checks each linear solve's
      residual and refines when it is too large, but skips the refinement
      step it otherwise always takes.
    * MUMPS with the AMD ordering (``mumps_pivot_order`` 0): the KKT matrix
      of a chain of segments is banded, and AMD finds its fill-free order
      cheaper than MUMPS's automatic choice (the same iterates).
    """
    return {"tol": tol, "constr_viol_tol": 1e-10, "compl_inf_tol": 1e-9, "bound_relax_factor": 0.0,
            "print_level": 0, "sb": "yes", "max_iter": 3000, "mu_strategy": "adaptive",
            "adaptive_mu_globalization": "never-monotone-mode", "min_refinement_steps": 0,
            "linear_solver": "mumps", "mumps_pivot_order": 0}


class PacingNLP:
    """The pacing NLP for `n` segments and one model structure.

    Course, rider and the model's numbers enter as parameters, so one
    instance serves every course, rider and model of that shape.

    Parameters
    ----------
    n : int
        Number of segments.
    structure : Structure
        Which variables and constraints a segment has (default: the report's).
    ipopt_options : dict
        Options for IPOPT (defaults: `default_ipopt_options`).
    """

    def __init__(self, n: int, structure: Structure | None = None, ipopt_options: dict | None = None):
        if n < 1:
            raise InputError("a course needs at least one segment")
        t0 = time.perf_counter()
        self.n = n
        self.structure = structure or Structure()
        self.ipopt_options = dict(ipopt_options or default_ipopt_options())
        self.nlp = StagedNLP(make_segment(self.structure), n, k=len(self.structure.variables),
                             m=self.structure.n_constraints, nq=len(SEGMENT_PARAMETERS), ntheta=len(SCALARS),
                             ipopt_options=self.ipopt_options)
        self.build_time_s = time.perf_counter() - t0

    def solve(self, course, rider, *, model: Model | None = None, p_min_w: float = 0.0,
              p_max_w: float | None = None, warm=None, sensitivities: bool = True, starts=None) -> Result:
        """Solve for one course, rider and model; `warm` is a `Result` to start from.

        `starts` (held structure only): a bool per segment, True where a
        section starts; the power is one value per section.
        """
        t0 = time.perf_counter()
        model = model or Model()
        n, st = self.n, self.structure
        if course.n_segments != n:
            raise InputError(f"this NLP has {n} segments, the course {course.n_segments}")
        if Structure.of(model, held=st.held) != st:
            raise InputError(f"this NLP has the structure {st}, the model needs {Structure.of(model, st.held)}")
        if st.held and (starts is None or len(starts) != n or not starts[0]):
            raise InputError("a held NLP needs a section start per segment, the first one True")
        p_max_w = DEFAULT_PMAX_FRACTION * rider.pmax_w if p_max_w is None else float(p_max_w)
        if not 0 <= p_min_w < p_max_w < rider.pmax_w:
            raise InputError(f"need 0 <= p_min_w < p_max_w < Pm, got {p_min_w:g}, {p_max_w:g}, Pm={rider.pmax_w:g}")
        if warm is None:
            warm = initial_guess(course, rider, model, p_min_w, p_max_w)
        inputs = segment_inputs(course, rider, model)
        # ---- parameters ------------------------------------------------
        ps = rider.cp_w
        mg = rider.mass_kg * rider.g_ms2
        values = dict(rider.to_dict(), efficiency=model.efficiency, wheel_inertia_kg=model.wheel_inertia_kg,
                      power_scale_w=ps, time_scale_s=warm.total_time_s)
        theta = np.array([values[k] for k in SCALARS], dtype=float)
        q = np.column_stack([inputs[k] for k in SEGMENT_PARAMETERS])
        w0 = np.zeros(len(st.variables))
        if st.inertia:
            w0[st.variables.index("end_speed")] = min(model.start_speed_ms, inputs["vmax_point_ms"][0]) / SPEED_SCALE_MS
        params = self.nlp.pack_parameters(q, theta, w0)
        # ---- bounds and initial guess, variable by variable -----------------
        inf, ones = np.inf, np.ones(n)
        speed_ub = inputs["vmax_point_ms"][1:] if st.inertia else inputs["vmax_segment_ms"]
        speed_lb = 2 * SPEED_MIN_MS if st.inertia else SPEED_MIN_MS
        warm_speed = warm.series.get("end_speed_ms", warm.speed_ms) if st.inertia else warm.speed_ms
        columns = {
            "power": (p_min_w / ps * ones, p_max_w / ps * ones, np.clip(warm.power_w, p_min_w, p_max_w) / ps),
            "speed": (speed_lb / SPEED_SCALE_MS * ones, speed_ub / SPEED_SCALE_MS,
                      np.minimum(warm_speed, speed_ub) / SPEED_SCALE_MS),
            "exertion": (0 * ones, ones, np.clip(warm.exertion, 0.0, 1.0)),
            "surplus": (0 * ones, inf * ones, np.maximum(warm.power_w - rider.cp_w, 0.0) / ps),
            "deficit": (0 * ones, inf * ones, np.maximum(rider.cp_w - warm.power_w, 0.0) / ps),
            "brake": (0 * ones, inf * ones, warm.series.get("brake_n", 0 * ones) / mg),
        }
        if st.held:
            free = np.where(np.asarray(starts, dtype=bool), inf, 0.0)
            warm_power = columns["power"][2]
            step = np.diff(np.concatenate([[0.0], warm_power]))
            columns["step"] = (-free, free, np.where(np.isfinite(free), step, 0.0))
        columns["end_speed"] = columns["speed"]
        lbx, ubx, x0 = (np.column_stack([columns[v][j] for v in st.variables]).ravel() for j in range(3))
        lbg = np.zeros(st.n_constraints * n)
        ubg = np.column_stack([0 * ones, inf * ones] + ([0 * ones] if st.wbal else [])
                              + ([0 * ones] if st.held else [])).ravel()
        # ---- solve -------------------------------------------------------
        solver = self.nlp.solver
        sol = solver(x0=x0, p=params, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        stats = solver.stats()
        status_text = stats.get("return_status", "unknown")
        converged = bool(stats.get("success", False)) and status_text in ("Solve_Succeeded",
                                                                          "Solved_To_Acceptable_Level")
        x = np.asarray(sol["x"], dtype=float).reshape(n, len(st.variables))
        power = x[:, 0] * ps
        speed_var = x[:, 1] * SPEED_SCALE_MS
        if st.inertia:
            mean = 0.5 * (np.concatenate([[w0[1] * SPEED_SCALE_MS], speed_var[:-1]]) + speed_var)
        else:
            mean = speed_var
        nlp_time = float(np.sum(course.distance_m / mean))
        extras = {"ipopt_status": status_text, "build_time_s": self.build_time_s, "warm_start": warm.method,
                  "p_max_w": p_max_w, "p_min_w": p_min_w, "nlp_time_s": nlp_time}
        # ---- post-processing: every plan is re-checked by simulate --------
        rtol = 1e-6 if not st.brake else 1e-4  # braking spread over segments vs braking at the limit point
        try:
            checked = simulate(course, rider, np.clip(power, p_min_w, p_max_w), model=model)
            feasible = (checked.max_exertion <= 1 + 1e-6
                        and abs(nlp_time - checked.total_time_s) <= rtol * nlp_time)
            if converged and not feasible:
                status_text += (f"; plan failed the re-check by simulate (max exertion {checked.max_exertion:.8f}, "
                                f"time {checked.total_time_s:.6f} s vs {nlp_time:.6f} s)")
        except InputError as exc:
            checked, feasible = warm, False
            status_text += f"; plan failed the re-check by simulate: {exc}"
        success = converged and feasible
        # convex in segment times (docs/model.md): certified at IPOPT's full tolerance, not an "acceptable" stop
        # (held sections tie the powers by equalities that are not convex in the segment times: never certified)
        extras["certified_global"] = bool(success and model.is_report and not st.held
                                          and status_text == "Solve_Succeeded")
        if st.held:
            extras["sections"] = int(np.count_nonzero(starts))
        if success and sensitivities:
            extras["sensitivities"] = self._sensitivities(sol, params, theta)
        status = 0 if success else (1 if not converged else 2)
        return Result(course=course, rider=rider, power_w=checked.power_w, speed_ms=checked.speed_ms,
                      time_s=checked.time_s, exertion=checked.exertion, method="nlp", success=success,
                      status=status, message=status_text, nit=int(stats.get("iter_count", 0)), model=model,
                      wall_time_s=time.perf_counter() - t0, extras=extras, series=dict(checked.series))

    def _sensitivities(self, sol, params, theta) -> dict:
        """Seconds gained per unit change of rider parameters (envelope theorem).

        At the optimum, dT*/dtheta = d/dtheta [f + lam_g' g] with x and the
        multipliers held fixed; the objective is T / time_scale.
        """
        grad = np.asarray(self.nlp.dlag_dtheta(sol["x"], params, 1.0, sol["lam_g"]), dtype=float).ravel()
        grad *= theta[SCALARS.index("time_scale_s")]
        return {key: float(-grad[SCALARS.index(field)] * step) for key, field, step in SENSITIVITIES}


@lru_cache(maxsize=16)
def _cached_problem(n: int, structure: Structure, options: tuple) -> PacingNLP:
    return PacingNLP(n, structure, dict(options))


def get_problem(n: int, ipopt_options: dict | None = None, structure: Structure | None = None) -> PacingNLP:
    """The cached `PacingNLP` for `n` segments, this structure and these IPOPT options."""
    options = tuple(sorted((ipopt_options or default_ipopt_options()).items()))
    return _cached_problem(n, structure or Structure(), options)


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
        ``sensitivities`` and ``reuse`` (the cached problem of this segment
        count); keywords change fields.  See `NLPOptions`.
    model : Model, optional
        Physics and fatigue options (default: the report's model).

    Returns
    -------
    Result
        ``status`` as in `pacing.result.STATUS`; ``extras`` holds
        ``ipopt_status``, ``certified_global`` and the sensitivities.
    """
    opts = NLPOptions.make(options, **values)
    t0 = time.perf_counter()
    model = model or Model()
    if isinstance(opts.warm_start, Result):
        warm = opts.warm_start
        if not model.is_report:  # re-simulate the warm start's powers under this model
            warm = simulate_start(course, rider, np.clip(warm.power_w, opts.p_min_w, None), model, warm.method)
    elif opts.warm_start == "heuristic":
        from .heuristic import solve as heuristic

        warm = heuristic(course, rider, opts.heuristic_options)
        if not model.is_report:
            warm = simulate_start(course, rider, warm.power_w, model, "heuristic")
    elif opts.warm_start == "exact":  # the certified optimum of the report's model (pacing.solvers.exact)
        from .exact import solve as exact

        warm = exact(course, rider, p_min_w=opts.p_min_w, p_max_w=opts.p_max_w)
        if not model.is_report:
            warm = simulate_start(course, rider, warm.power_w, model, "exact")
    else:
        warm = None
    starts = None if opts.sections_m is None else section_starts(course, opts.sections_m)
    if starts is not None and warm is not None:  # a start that holds each section's power
        warm = simulate_start(course, rider, held_power(warm.power_w, warm.time_s, starts), model, warm.method)
    ipopt = default_ipopt_options(opts.tol)
    ipopt["max_iter"] = opts.max_iter
    ipopt.update(opts.ipopt_options or {})
    structure = Structure.of(model, held=starts is not None)
    problem = (get_problem(course.n_segments, ipopt, structure) if opts.reuse
               else PacingNLP(course.n_segments, structure, ipopt))
    result = problem.solve(course, rider, model=model, p_min_w=opts.p_min_w, p_max_w=opts.p_max_w, warm=warm,
                           sensitivities=opts.sensitivities and starts is None, starts=starts)
    return result.replace(wall_time_s=time.perf_counter() - t0)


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
