"""The library layer: what the CLI, batch and the web page do, as functions.

Everything a front end offers is here, so a notebook cell can do what a
command does::

    import pacing
    course = pacing.read_course("tracks/ecmi2009-proxy.csv")
    rider = pacing.get_preset("ecmi2009")
    model = pacing.Model.realistic(wind_speed_ms=4, wind_from_deg=270)
    best = pacing.solve(course, rider, "nlp", model=model)
    table = pacing.compare(course, rider, model=model)

* `solve`: any method under any model.  The heuristic is the report's
  algorithm on the report's physics; under another model its plan is
  re-simulated there and fails (status 3) if it exhausts the rider.
* `baseline` and `gain`: constant critical power under the same model,
  and the time a plan gains over it.
* `compare`: the methods side by side, as a `pandas.DataFrame`.
* `pacing.model.make_model`: a model from a preset plus changes.

References
----------
.. [1] ECMI Modelling Week 2009, group 10, "How to finish a cycling race in
   shortest possible time?", sections 3, 5 and 6.
"""
from __future__ import annotations

import time


from .model import Model
from .result import Result
from .simulate import simulate
from .solvers import method_module, method_options, methods_for


def solve(course, rider, method: str = "nlp", *, model: Model | None = None, options=None, **values) -> Result:
    """The plan of `method` for `course` and `rider` under `model`.

    Parameters
    ----------
    course : Course
    rider : Rider
    method : {"constant", "heuristic", "nlp", "exact"}
        ``"exact"``: the report's model only (`pacing.solvers.exact`).
    model : Model, optional
        The physics (default: the report's model).
    options : options instance or mapping, optional
        The method's options (`pacing.solvers.OPTIONS`); keywords change
        fields.  An unknown key is an `InputError` naming it.

    Returns
    -------
    Result
        A new result; ``status`` as in `pacing.result.STATUS`.
    """
    opts = method_options(method, options, **values)
    solver = method_module(method)
    if method != "heuristic" or model is None or model.is_report:
        return solver.solve(course, rider, opts, model=model)
    t0 = time.perf_counter()
    plan = solver.solve(course, rider, opts)
    again = simulate(course, rider, plan.power_w, model=model)
    holds = plan.success and again.max_exertion <= 1 + 1e-9
    status = 0 if holds else (plan.status or 3)
    message = (f"{plan.message}; plan of the report's model re-simulated under model {model.name!r}"
               + ("" if holds or plan.status else f": max exertion {again.max_exertion:.4f} > 1"))
    return again.replace(method="heuristic", success=holds, status=status, message=message, nit=plan.nit,
                         wall_time_s=time.perf_counter() - t0, extras=dict(plan.extras))


def baseline(course, rider, *, model: Model | None = None) -> Result:
    """Constant critical power under `model`: the report's baseline (its T_2)."""
    return solve(course, rider, "constant", model=model)


def gain(result: Result, base: Result) -> dict:
    """Seconds and per cent `result` gains over `base` (positive: faster)."""
    gained = base.total_time_s - result.total_time_s
    return {"gain_s": gained, "gain_pct": 100.0 * gained / base.total_time_s}


COMPARE_COLUMNS = ["method", "success", "status", "total_time_s", "time_hms", "gain_s", "gain_pct",
                   "avg_power_w", "final_exertion", "max_exertion", "iterations", "wall_time_s"]


def compare(course, rider, *, model: Model | None = None, methods=None, options: dict | None = None,
            results: dict | None = None) -> pd.DataFrame:
    """The methods side by side, with the gain over constant critical power.

    Parameters
    ----------
    methods : sequence of str
        Methods to run, in order (default: every method that covers the
        model, `pacing.solvers.methods_for`: the exact solver on the
        report's model only).
    options : dict, optional
        Options per method name (instances or mappings).
    results : dict, optional
        Filled with the `Result` of each method, if given.

    Returns
    -------
    pandas.DataFrame
        One row per method, `COMPARE_COLUMNS`; ``attrs`` hold the course,
        rider and model names and ``required``: whether every method whose
        success matters (all but the heuristic under a model that is not
        the report's) succeeded.
    """
    methods = methods_for(model) if methods is None else tuple(methods)
    options = dict(options or {})
    unknown = sorted(set(options) - set(methods))
    if unknown:
        from .errors import InputError

        raise InputError(f"options for {', '.join(unknown)}, which is not among the methods {', '.join(methods)}")
    base = baseline(course, rider, model=model)
    done = {} if results is None else results
    rows = []
    for method in methods:
        opts = method_options(method, options.get(method))
        r = base if method == "constant" and opts == type(opts)() else solve(course, rider, method, model=model,
                                                                             options=opts)
        done[method] = r
        s = r.summary()
        rows.append({**{k: s[k] for k in ("method", "success", "status", "total_time_s", "time_hms", "avg_power_w",
                                          "final_exertion", "max_exertion", "iterations", "wall_time_s")},
                     **gain(r, base)})
    import pandas as pd  # on demand: a solve that writes no table need not import it

    frame = pd.DataFrame(rows, columns=COMPARE_COLUMNS)
    report = model is None or model.is_report
    frame.attrs.update(course=course.name, rider=rider.name, model="report" if model is None else model.name,
                       required=bool(all(r["success"] for r in rows if report or r["method"] != "heuristic")))
    return frame
