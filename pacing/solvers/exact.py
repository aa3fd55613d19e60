"""The exact O(n) solver of the report's model, with a duality certificate per solve.

For the report's model (``Model()``) the fastest plan is the solution of a
convex program in the segment times (docs/model.md, "Why the NLP's answer
is the fastest plan").  Its Lagrange dual in the prices y_i >= 0 of the
exertion constraints separates by segment: at price y a segment is ridden
at the speed that minimises ``t + y * exertion``, one scalar equation, and
the coupling of the prices is a one-sided total variation.  A backward
dynamic programme over *arcs* (runs of segments between contacts of the
exertion with 1 or 0, each at one price) solves the dual exactly; the plan
at the optimal prices is the primal optimum.  docs/model.md, "The exact
solver", has the derivation and the proof; the loops are compiled
(`pacing.solvers.exact_kernel`, numba).

Every solve reports its own certificate: the dual bound D(y) at the prices
found is a lower bound on every feasible plan's time (weak duality), and
the plan, re-simulated by `simulate`, is feasible, so the relative gap
``(T - D) / T`` bounds how far T can be from the optimum.  The plan is
``certified_global`` when that gap is below `CERTIFIED_GAP`.

`ExactSolver` keeps one course's tables between solves: `ExactSolver.resolve`
re-solves for another rider (a sweep) from the last solve's contact set,
re-solving each arc's price on its own segments, and falls back to the
cold dynamic programme where the contact set no longer holds.

Covered: the report's model only, with power bounds p_min_w < CP and
p_max_w < Pm.  Not covered (an `InputError` naming the field): any other
model field.  Acceleration couples neighbouring segments through the speed,
so a segment's time no longer depends on its own price only; W'bal's
exertion update is not convex; wind, air density by altitude, efficiency
and speed limits would need their own per-segment equation.  Those stay
with the NLP (``--method nlp``).

References
----------
.. [1] ECMI Modelling Week 2009, group 10, eqs. (7)-(14).
.. [2] S. Boyd, L. Vandenberghe, Convex Optimization, Cambridge University
   Press, 2004, sections 5.2-5.5 (the dual, strong duality, KKT).
.. [3] R. J. Tibshirani, H. Hoefling, R. Tibshirani, "Nearly-isotonic
   regression", Technometrics 53(1), 54-61, 2011.
.. [4] N. A. Johnson, "A dynamic programming algorithm for the fused lasso
   and L0-segmentation", J. Comput. Graph. Stat. 22(2), 246-260, 2013.
"""
from __future__ import annotations

import time

import numpy as np

from ..errors import InputError
from ..model import Model
from ..result import Result
from ..simulate import simulate
from .options import ExactOptions

#: The relative duality gap below which a plan is certified globally optimal.
CERTIFIED_GAP = 1e-9
#: The report's power cap as a fraction of Pm (the NLP's default, `nlp.DEFAULT_PMAX_FRACTION`).
DEFAULT_PMAX_FRACTION = 0.95
#: The speed floor of the NLP [m/s] (`nlp.SPEED_MIN_MS`): the same problem, the same optimum.
SPEED_FLOOR_MS = 0.1


#: The model fields that change the report's physics, in the order a refusal names them
#: (the others, such as the wheel inertia without `inertia`, change nothing on their own).
MODEL_SWITCHES = ("inertia", "efficiency", "fatigue", "air_density", "wind_speed_ms", "grip", "max_speed_ms")


def check_covered(model) -> Model:
    """The report's model (`Model.is_report`), or an `InputError` naming the field the method does not cover."""
    if model is None:
        return Model()
    if not isinstance(model, Model):
        raise InputError(f"method exact: model must be a pacing.Model, got {type(model).__name__}")
    if model.is_report:
        return model
    report, given = Model().to_dict(), model.to_dict()
    key = next(k for k in MODEL_SWITCHES if given[k] != report[k])
    raise InputError(f"method exact covers the report's model only; model field {key} = {given[key]!r} is not "
                     f"covered (the report's: {report[key]!r}); use --method nlp")


class ExactSolver:
    """The exact solver for one course: `solve` cold, `resolve` warm for the next rider of a sweep.

    Parameters
    ----------
    course : Course
    options : ExactOptions or mapping, optional
        ``tol``, ``max_iter``, ``p_min_w``, ``p_max_w`` (`ExactOptions`);
        keywords change fields.
    model : Model, optional
        Must be the report's (`check_covered`).

    Examples
    --------
    >>> solver = ExactSolver(course)                           # doctest: +SKIP
    >>> plans = [solver.resolve(rider.replace(cp_w=cp)) for cp in range(380, 481)]  # doctest: +SKIP
    """

    def __init__(self, course, options: ExactOptions | dict | None = None, *, model: Model | None = None, **values):
        from . import exact_kernel as K

        self.options = ExactOptions.make(options, **values)
        self.model = check_covered(model)
        self.course = course
        n = self.n = int(course.n_segments)
        if n < 1:
            raise InputError("a course needs at least one segment")
        self._distance = np.ascontiguousarray(course.distance_m, dtype=float)
        self._grade = np.ascontiguousarray(course.grade, dtype=float)
        self._S = np.empty((n, K.NCOL))
        self._V = np.zeros((n, 3))  # per segment: the last speed, its price, dv/dy (Newton starts)
        self._p0c = np.empty(n + 1)
        self._p1c = np.empty(n + 1)
        self._price = np.zeros(n)
        self._speed = np.zeros(n)
        self._arc_end = np.zeros(n + 1, dtype=np.int64)
        self._arc_level = np.zeros(n + 1)
        self._n_arcs = 0  # 0: no solve to start from

    # ---- the rider's tables ---------------------------------------------------
    def _prepare(self, rider):
        from . import exact_kernel as K

        opts = self.options
        p_max_w = DEFAULT_PMAX_FRACTION * rider.pmax_w if opts.p_max_w is None else opts.p_max_w
        if not p_max_w < rider.pmax_w:
            raise InputError(f"exact option p_max_w {p_max_w:g} W must be below the rider's maximum power "
                             f"{rider.pmax_w:g} W")
        if not opts.p_min_w < p_max_w:
            raise InputError(f"exact options: p_min_w {opts.p_min_w:g} W must be below p_max_w {p_max_w:g} W")
        if not opts.p_min_w < rider.cp_w:
            raise InputError(f"exact option p_min_w {opts.p_min_w:g} W must be below the critical power "
                             f"{rider.cp_w:g} W (a rider who cannot recover is not covered; use --method nlp)")
        par = np.zeros(6)
        par[K.A_] = 0.5 * rider.rho_kg_m3 * rider.cda_m2
        par[K.PM], par[K.P0], par[K.AWC] = rider.pmax_w, rider.cp_w, rider.awc_j
        par[K.DELTA] = rider.pmax_w - rider.cp_w
        par[K.CC] = par[K.DELTA] / rider.awc_j
        b = rider.mass_kg * rider.g_ms2 * (rider.crr + self._grade)
        K.prepare(self._distance, b, par, float(opts.p_min_w), float(p_max_w), SPEED_FLOOR_MS, self._S)
        return par, float(p_max_w)

    # ---- solves ------------------------------------------------------------------
    def solve(self, rider) -> Result:
        """The certified optimum for `rider` by the cold dynamic programme."""
        return self._solve(rider, warm=False)

    def resolve(self, rider) -> Result:
        """The optimum for `rider`, warm from the last solve's contact set (cold if there is none or it fails).

        ``extras["warm"]`` says whether the kept contact set held (each
        arc's price re-solved on its own segments, the KKT conditions
        checked) or the cold programme ran.
        """
        return self._solve(rider, warm=self._n_arcs > 0)

    def _solve(self, rider, warm: bool) -> Result:
        from . import exact_kernel as K

        t0 = time.perf_counter()
        opts = self.options
        par, p_max_w = self._prepare(rider)
        stats = np.zeros(K.NSTATS, dtype=np.int64)
        held = False
        if warm:
            n_arcs = int(K.warm_arcs(self._S, par, self._V, self._price, self._arc_end, self._arc_level,
                                     self._n_arcs, opts.tol, opts.max_iter, stats))
            held = n_arcs > 0
            if held:
                self._n_arcs = n_arcs
        converged = True
        if not held:
            if not warm:
                self._V[:] = 0.0  # Newton starts from the middle of each segment's speed bounds
            n_arcs, converged = K.dual_dp(self._S, par, self._V, self._p0c, self._p1c, self._price, self._arc_end,
                                          self._arc_level, opts.tol, opts.max_iter, stats)
            self._n_arcs = int(n_arcs) if converged else 0
        dual_s, stationarity = K.primal(self._S, par, self._V, self._price, self._speed, stats)
        return self._result(rider, par, p_max_w, stats, dual_s, stationarity, converged, warm, held, t0)

    def _result(self, rider, par, p_max_w, stats, dual_s, stationarity, converged, warm, held, t0) -> Result:
        from . import exact_kernel as K

        opts = self.options
        speed = self._speed
        b = self._S[:, K.B]
        power = np.clip((par[K.A_] * speed * speed + b) * speed, opts.p_min_w, p_max_w)
        kernel_time_s = float(np.sum(self._distance / speed))
        checked = simulate(self.course, rider, power)
        total = checked.total_time_s
        gap = (total - dual_s) / total
        kkt = self._kkt(checked, stationarity)
        feasible = (checked.max_exertion <= 1 + 1e-9 and abs(total - kernel_time_s) <= 1e-9 * total)
        certified = bool(converged and feasible and gap <= CERTIFIED_GAP)
        if not converged:
            status, message = 1, "the dual dynamic programme did not converge (Newton iteration limit max_iter)"
        elif not feasible:
            status, message = 2, (f"the plan failed the re-check by simulate (max exertion {checked.max_exertion:.12f}, "
                                  f"time {total:.9f} s vs {kernel_time_s:.9f} s)")
        elif not certified:
            status, message = 3, f"duality gap {gap:.2e} is above {CERTIFIED_GAP:g}: not certified"
        else:
            # the numbers are in extras: the message stays the same whatever the rounding (batch tables compare it)
            status, message = 0, f"certified optimum: duality gap below {CERTIFIED_GAP:g}, re-checked by simulate"
        extras = {
            "duality_gap": float(gap),
            "dual_bound_s": float(dual_s),
            "kkt_residual": float(kkt),
            "arcs": int(self._n_arcs),
            "cp_arcs": int(stats[K.CP_ARCS]),
            "certified_global": certified,
            "warm": bool(held),
            "segment_evaluations": int(stats[K.EVALS]),
            "p_min_w": float(opts.p_min_w),
            "p_max_w": p_max_w,
        }
        nit = int(stats[K.SCANS])
        return checked.replace(method="exact", success=certified, status=status, message=message, nit=nit,
                               model=self.model, wall_time_s=time.perf_counter() - t0, extras=extras,
                               series={"exertion_price_s": self._price.copy()})

    def _kkt(self, checked: Result, stationarity: float) -> float:
        """The largest violation of the KKT conditions, dimensionless (docs/model.md, "The exact solver").

        Stationarity in t (1 - y psi(v) inside the bounds, its sign at a
        bound), exertion above 1 or below 0, and complementarity: the price
        of a slack exertion constraint, and the price steps against the
        exertion, ``(y_{i+1} - y_i)^+ E_i + (y_{i+1} - y_i)^- (1 - E_i)``,
        both relative to the largest price.
        """
        y = self._price
        e = checked.exertion
        rate = (checked.rider.pmax_w - checked.rider.cp_w) * (checked.power_w - checked.rider.cp_w) / (
            checked.rider.awc_j * (checked.rider.pmax_w - checked.power_w))
        increment = rate * checked.time_s
        slack = e - np.concatenate([[0.0], e[:-1]]) - increment
        step = np.concatenate([y[1:], [0.0]]) - y
        comp = y * np.abs(slack) + np.maximum(step, 0) * e + np.maximum(-step, 0) * (1 - e)
        scale = max(float(np.max(y)), 1e-300)
        feas = max(0.0, float(np.max(e)) - 1.0, -float(np.min(e)))
        return float(max(stationarity, feas, float(np.max(comp)) / scale))


def solve(course, rider, options: ExactOptions | dict | None = None, *, model: Model | None = None,
          **values) -> Result:
    """The certified fastest plan for `course` and `rider` under the report's model.

    Parameters
    ----------
    options : ExactOptions or mapping, optional
        ``tol``, ``max_iter``, ``p_min_w`` and ``p_max_w`` [W] (default 0
        and 0.95 Pm, as the NLP); keywords change fields.
    model : Model, optional
        The report's model only; any other field is an `InputError` naming it.

    Returns
    -------
    Result
        ``status`` as in `pacing.result.STATUS`; ``extras`` hold
        ``duality_gap``, ``dual_bound_s``, ``kkt_residual``, ``arcs``,
        ``certified_global``; ``series["exertion_price_s"]`` the prices.
    """
    return ExactSolver(course, options, model=model, **values).solve(rider)
