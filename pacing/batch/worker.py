"""What runs on a worker: one case, and a chunk of cases in a row.

A *job* is the plain dict a worker needs for one case: ``id``, ``rider``
(the rider's fields), ``method`` and ``options``.  The course travels
beside it as a `Course`, so workers need no access to the driver's files
(a Dask cluster on other machines).  `run_case` never raises: an
exception becomes an output with ``status = "error"``.

The warm start of a sweep: an NLP case starts from its neighbour's plan
(the case before it in its chunk) when that neighbour succeeded.  The
neighbour's plan is rebuilt from its rider and its powers by `simulate`
(a few milliseconds), the same whether the neighbour was solved a moment
ago in this process or read back from its case file by a rerun, so a
resumed batch makes exactly the same solves as an uninterrupted one.
"""
from __future__ import annotations

import os
import socket
import threading
import time

import numpy as np

from ..errors import PacingError

#: A Dask worker may run several threads.  Each cached NLP takes one thread at a time anyway
#: (`pacing.solvers.nlp`), but a case's CPU time is the process's, so one case at a time.
_SOLVE_LOCK = threading.Lock()


def pacing_version() -> str:
    """The pacing version of this process (the driver asks every Dask worker)."""
    from .. import __version__

    return __version__


def error_output(job_id: str, message: str, wall_time_s: float = 0.0) -> dict:
    return {"id": job_id, "status": "error", "message": message, "wall_time_s": wall_time_s,
            "worker": _worker_name()}


def run_case(job: dict, course, reuse: bool = True, warm_job: dict | None = None,
             warm_out: dict | None = None) -> dict:
    """Solve one case; the output holds the times, the plan's powers and the status.

    Parameters
    ----------
    job : dict
        ``id``, ``rider`` (fields of `pacing.Rider`), ``model`` (a model
        table: ``preset`` and fields), ``method``, ``options``.
    course : Course
    reuse : bool
        Share the cached NLP of this segment count and warm-start from the
        neighbour (False: build every NLP anew and start from constant power).
    warm_job, warm_out : dict, optional
        The neighbour's job and output (the warm start of an NLP case).

    Returns
    -------
    dict
        ``status`` is ``"ok"`` (a plan the solver vouches for), ``"failed"``
        (the solver ran and reports failure) or ``"error"`` (an exception).
    """
    t0 = time.perf_counter()
    try:
        with _SOLVE_LOCK:
            return _run(job, course, reuse, warm_job, warm_out, t0, time.process_time())
    except PacingError as exc:
        return error_output(job["id"], str(exc), time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - a failing case is a row, the batch goes on
        return error_output(job["id"], f"{type(exc).__name__}: {exc}", time.perf_counter() - t0)


def _run(job, course, reuse, warm_job, warm_out, t0, cpu0) -> dict:
    from ..rider import Rider
    from ..run import baseline, gain, solve
    from ..simulate import simulate
    from .manifest import NEIGHBOUR, build_model

    rider = Rider(**job["rider"])
    model = build_model(job.get("model", {}))
    method = job["method"]
    options = dict(job["options"])
    warm_from = None
    if method == "nlp":
        options["reuse"] = reuse
        if options.get("warm_start", NEIGHBOUR) == NEIGHBOUR:
            options.pop("warm_start", None)
            # a neighbour's plan on a refined course (inertia: docs/model.md, "Refinement") has more powers
            # than the course has segments; such a case starts from the default instead
            powers = (warm_out or {}).get("power_w") or []
            if reuse and (warm_out or {}).get("status") == "ok" and len(powers) == course.n_segments:
                neighbour = Rider(**warm_job["rider"])
                options["warm_start"] = simulate(course, neighbour, np.asarray(powers, dtype=float))
                warm_from = warm_job["id"]
    if method == "heuristic":
        options["progress"] = False
    base = baseline(course, rider, model=model)
    if method == "exact" and reuse:
        result = exact_solver(course, options, model).resolve(rider)
        if result.extras.get("warm") and warm_job is not None:
            warm_from = warm_job["id"]
    else:
        result = solve(course, rider, method, model=model, options=options)
    out = {
        "id": job["id"],
        "status": "ok" if result.success else "failed",
        "message": result.message,
        "total_time_s": result.total_time_s,
        "constant_time_s": base.total_time_s,
        **gain(result, base),
        "avg_power_w": result.avg_power_w,
        "final_exertion": result.final_exertion,
        "max_exertion": result.max_exertion,
        "iterations": int(result.nit),
        "warm_start": warm_from or (_warm_label(job) if method == "nlp" else ""),
        "wall_time_s": time.perf_counter() - t0,
        "cpu_time_s": time.process_time() - cpu0,  # of the worker process: less sensitive to a busy machine
        "worker": _worker_name(),
    }
    extras = result.extras
    for key in ("build_time_s", "sensitivities", "certified_global", "ipopt_status", "duality_gap", "arcs"):
        if key in extras:
            out[key] = extras[key]
    out["power_w"] = [float(p) for p in result.power_w]
    return out


#: The exact solvers of this process, by course and options (`exact_solver`).
_EXACT: dict = {}
_EXACT_KEPT = 4


def exact_solver(course, options: dict, model):
    """This process's `ExactSolver` for `course` and `options`: a sweep re-solves warm from its last plan.

    The solver keeps the contact set of its last solve; `ExactSolver.resolve`
    re-solves from it and falls back to the cold programme where it no
    longer holds, so the plan is the certified optimum whichever case came
    before (the times agree to rounding, 1e-12 relative).
    """
    import hashlib

    from ..batch.manifest import canonical
    from ..solvers.exact import ExactSolver

    digest = hashlib.sha256(np.ascontiguousarray(course.distance_m).tobytes()
                            + np.ascontiguousarray(course.grade).tobytes()).hexdigest()
    key = (digest, canonical(options), canonical(model.to_dict()))
    solver = _EXACT.pop(key, None) or ExactSolver(course, options, model=model)
    _EXACT[key] = solver  # most recent last
    while len(_EXACT) > _EXACT_KEPT:
        _EXACT.pop(next(iter(_EXACT)))
    return solver


def _warm_label(job) -> str:
    from .manifest import NEIGHBOUR

    warm = job["options"].get("warm_start", NEIGHBOUR)
    return "constant" if warm == NEIGHBOUR else warm


def _worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def resolve_warm(warm, previous):
    """The ``(warm_job, warm_out)`` a chunk item starts from (see `run_chunk`)."""
    if warm == "previous":
        return previous
    if warm is None:
        return None, None
    return warm


def run_chunk(items: list, course, reuse: bool, emit) -> None:
    """Run the jobs of one chunk in order, calling ``emit(output)`` after each.

    `items` are ``(job, warm)`` pairs; `warm` is None (start cold),
    ``"previous"`` (the neighbour is the item before, solved just now), or a
    ``(warm_job, warm_out)`` pair read back from a case file.
    """
    previous = (None, None)
    for job, warm in items:
        warm_job, warm_out = resolve_warm(warm, previous)
        out = run_case(job, course, reuse, warm_job, warm_out)
        emit(out)
        previous = (job, out)
