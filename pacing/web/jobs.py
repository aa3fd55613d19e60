"""Solves for the web page: the CLI's code in a child process, a bounded pool, a time limit.

`run_solve` is what one request asks for: read the course file, build the
rider and the model, solve with the method, and turn the `Result` into
plain data for the page.  It calls the library layer as ``pacing solve``
does (`pacing.io.read_course`, `pacing.model.make_model`, `pacing.run.solve`
and `pacing.run.baseline` with their defaults, `pacing.output.write_result`),
so the page and the command line give the same plan for the same file.

`SolvePool` runs each solve in its own child process, at most `workers` at
a time.  A request that finds every slot taken is refused at once
(`PoolFull`, HTTP 503) rather than queued; a solve that runs past the time
limit is killed, which a thread could not be.  Children come from a
``forkserver`` that has already imported CasADi, pandas and the solvers, so
a solve starts in milliseconds, and none is forked from the server's own
threads.
"""
from __future__ import annotations

import json
import math
import multiprocessing
import shutil
import sys
import tempfile
import threading
import time
import traceback
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Callable

import numpy as np

from ..result import hms

#: Modules the forkserver imports once, so that every child starts warm (scipy.signal, CasADi and
#: pandas alone take over a second to import).
PRELOAD = ["pacing.web.jobs", "pacing.run", "pacing.io", "pacing.cleaning", "pacing.gps", "pacing.output",
           "pacing.plan", "pacing.solvers.constant", "pacing.solvers.heuristic", "pacing.solvers.nlp",
           "pacing.export.fit", "pacing.export.indoor", "fit_tool.fit_file_builder"]


class PoolFull(Exception):
    """Every solve slot is taken; the request is refused, not queued."""


# -- the work, in the child --------------------------------------------------

def _plain(obj):
    """JSON-safe plain data: numpy scalars and arrays unwrapped, NaN and inf as None."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, np.generic):
        return _plain(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, (str, int, bool)) or obj is None:
        return obj
    return str(obj)


def _rounded(a, digits: int) -> list:
    return [round(float(x), digits) for x in np.asarray(a, dtype=float)]


def _cleaning_notes(report: dict | None, job: dict) -> dict:
    """The CLI's cleaning line and the cleaning's warnings, naming the file as the user knows it."""
    if not report:
        return {}
    from ..cleaning import report_line

    def named(text: str) -> str:
        return text.replace(str(job["path"]), job["display_name"])

    line = report_line(report)
    return {"cleaning_line": named(f"Cleaning: {line}."), "warnings": [named(w) for w in report.get("warnings", ())]}


def run_solve(job: dict) -> dict:
    """Solve one course for the page (runs in a child process).

    Parameters
    ----------
    job : dict
        ``path`` (the server's copy of the course file), ``display_name``
        (what the user calls it), ``rider`` (`pacing.rider.Rider` fields),
        ``model`` (``preset`` and the `pacing.model.Model` fields changed)
        and ``method`` (one of `pacing.solvers.METHODS`); optionally
        ``plan`` (``"km"``, the default, or ``"climb"``: the sections of
        `pacing.plan.power_plan`) and ``export`` (`pacing.export.ExportOptions`
        fields).

    Returns
    -------
    dict
        Plain JSON data: ``summary`` (the CLI's ``--json`` object),
        ``baseline`` (constant critical power under the same model),
        ``gain_s``, ``gain_pct``, ``profile`` (per-segment arrays), ``plan``
        (its rows), ``export`` (FTP and notes of the head-unit files) and
        ``files``: the texts of ``plan.csv``, ``segments.csv`` and
        ``summary.json``, and the files of `pacing.export.FILES` (bytes for
        FIT, text for the others), all as ``pacing solve FILE --out DIR
        --export fit,zwo,erg,mrc`` writes them.

    Raises
    ------
    InputError, SolveError
        As the CLI would: a bad file, an impossible rider, a failed solve.
    """
    from ..errors import SolveError
    from ..export import FORMATS, export_plan
    from ..io import read_course
    from ..model import make_model
    from ..output import write_result
    from ..rider import Rider
    from ..run import baseline, gain, solve
    from ..targets import CURVE_COUNTS, OPTIMA, gain_kept_curve, rideable_plan

    method = job["method"]
    rider = Rider(**job["rider"])
    changes = dict(job.get("model") or {})
    model = make_model(changes.pop("preset", "report"), **changes)
    course = read_course(job["path"])
    result = solve(course, rider, method, model=model)
    if not result.success:
        raise SolveError(f"{method} on {job['display_name']}: {result.message} (status {result.status})")
    base = result if method == "constant" else baseline(course, rider, model=model)

    summary = result.summary()
    summary["course"] = job["display_name"]
    rideable = rideable_plan(result, by=job.get("plan") or "climb", targets=job.get("targets"), base=base)
    plan = rideable.table
    summary["targets"] = {"by": plan.attrs["by"], "sections": len(plan), **rideable.kept}
    curve = None
    if result.method in OPTIMA:  # what 5..200 targets keep, so the rider can choose how many to hold
        curve = gain_kept_curve(result, base, [n for n in CURVE_COUNTS if n <= course.n_segments])
    exported = export_plan(plan, course, rider, tuple(FORMATS), job.get("export") or {},
                           name=job["display_name"])
    out_dir = tempfile.mkdtemp(prefix="pacing-web-out-")
    try:
        # the files of `pacing solve FILE --out DIR`, written by the same functions
        written = write_result(result.replace(extras={"targets": summary["targets"]}), out_dir, plan=plan)
        files: dict = {p.name: p.read_text(encoding="utf-8") for p in written}
        if curve is not None:
            files["targets.csv"] = curve.to_csv(index=False, float_format="%.10g")
    finally:
        shutil.rmtree(out_dir, ignore_errors=True)
    # summary.json names the server's temporary copy; the user knows the file by its own name
    files["summary.json"] = json.dumps(_plain(summary), indent=2) + "\n"
    for name, data in exported.files.items():  # FIT stays bytes; the text formats are UTF-8
        files[name] = data if name.endswith(".fit") else data.decode("utf-8")
    c = course
    return {**_plain({
        "summary": summary,
        "baseline": {"method": "constant", "total_time_s": base.total_time_s, "time_hms": hms(base.total_time_s),
                     "power_w": float(base.power_w[0])},
        **gain(result, base),
        "model": model.describe(),
        "course": {"name": job["display_name"], "length_m": c.length_m, "ascent_m": c.ascent_m,
                   "segments": c.n_segments, "cleaned": "cleaning" in c.meta,
                   **_cleaning_notes(c.meta.get("cleaning"), job)},
        "profile": {
            "distance_km": _rounded(c.cumulative_m / 1000.0, 5),
            "elevation_m": _rounded(c.z_m, 2),
            "grade_pct": _rounded(100.0 * c.grade, 2),
            "power_w": _rounded(result.power_w, 1),
            "speed_kmh": _rounded(3.6 * result.speed_ms, 2),
            "exertion": _rounded(result.exertion, 4),
        },
        "plan_by": plan.attrs["by"],
        "targets": summary["targets"],
        "gain_kept": [] if curve is None else curve.to_dict(orient="records"),
        "plan_columns": list(plan.columns),
        "plan": plan.to_dict(orient="records"),
        "export": {"ftp_w": exported.ftp_w, "origin": list(exported.origin), "notes": list(exported.notes)},
    }), "files": files}


#: Address space a solve's child process may use [bytes] (``RLIMIT_AS``): the readers and the
#: segment limit keep a solve far below it (docs/benchmarks.md, "Memory"); it is the guard should
#: something not, so that one request can never take the server's memory.
SOLVE_MEMORY_BYTES = 3 * 1024**3


def _limit_memory(limit: int) -> None:
    try:
        import resource
    except ImportError:  # pragma: no cover - not POSIX
        return
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    if soft == resource.RLIM_INFINITY or soft > limit:
        resource.setrlimit(resource.RLIMIT_AS, (limit, hard))


def _child(target: Callable[[dict], dict], job: dict, conn, memory_bytes: int = SOLVE_MEMORY_BYTES) -> None:
    """Body of a child process: run `target` within `memory_bytes` of address space, send back ``(kind, value)``."""
    from ..errors import InputError, PacingError, SolveError

    _limit_memory(memory_bytes)
    try:
        outcome = ("ok", target(job))
    except MemoryError:
        outcome = ("input", f"the solve needed more memory than the {memory_bytes / 2**30:g} GB a solve may use")
    except SolveError as exc:
        outcome = ("solve", str(exc))
    except (InputError, PacingError) as exc:
        outcome = ("input", str(exc))
    except Exception as exc:  # a bug: the log gets the traceback, the page a line
        traceback.print_exc(file=sys.stderr)
        outcome = ("error", f"{type(exc).__name__}: {exc}")
    try:
        conn.send(outcome)
    finally:
        conn.close()


def _noop(job: dict) -> dict:
    return {}


# -- the pool, in the server ---------------------------------------------------

class SolvePool:
    """At most `workers` solves at a time, each in a child process killed after `time_limit_s`.

    Parameters
    ----------
    workers : int
        Solves that may run at once; one more is refused (`PoolFull`).
    time_limit_s : float
        Wall time [s] a solve may take before its process is killed.
    target : callable
        The function a child runs on the job (module level, picklable);
        `run_solve` unless a test wants something slower.
    memory_bytes : int
        Address space of each child [bytes] (`SOLVE_MEMORY_BYTES`); a solve
        that needs more ends with an "input" outcome saying so.
    """

    def __init__(self, workers: int = 2, time_limit_s: float = 60.0, target: Callable[[dict], dict] = run_solve,
                 memory_bytes: int = SOLVE_MEMORY_BYTES):
        if workers < 1:
            raise ValueError(f"workers must be at least 1, got {workers!r}")
        if not time_limit_s > 0:
            raise ValueError(f"time_limit_s must be positive, got {time_limit_s!r}")
        self.workers = int(workers)
        self.time_limit_s = float(time_limit_s)
        self.target = target
        self.memory_bytes = int(memory_bytes)
        self._slots = threading.BoundedSemaphore(self.workers)
        self._lock = threading.Lock()
        self._running: set = set()
        self._busy = 0
        self._closed = False
        self._ctx = multiprocessing.get_context("forkserver")
        self._ctx.set_forkserver_preload(PRELOAD)
        self._threads = ThreadPoolExecutor(max_workers=self.workers, thread_name_prefix="pacing-solve")

    @property
    def busy(self) -> int:
        """Slots taken now."""
        return self._busy

    def warm_up(self) -> None:
        """Start the forkserver (it imports the solvers once) before the first request."""
        self._run(_noop, {}, 60.0)

    def submit(self, job: dict, cleanup: Callable[[], None] | None = None) -> Future:
        """Start a solve; a future of ``(kind, value)``.

        ``kind`` is ``"ok"`` (value: `run_solve`'s dict), ``"input"``,
        ``"solve"``, ``"timeout"`` or ``"error"`` (value: a message).
        `cleanup` runs when the child has ended, whatever happened to the
        request meanwhile.

        Raises
        ------
        PoolFull
            Every slot is taken (or the pool is closed).
        """
        if self._closed or not self._slots.acquire(blocking=False):
            raise PoolFull(f"the server is busy: all {self.workers} solve slot(s) are taken; try again in a minute")
        with self._lock:
            self._busy += 1
        try:
            return self._threads.submit(self._run_and_release, job, cleanup)
        except BaseException:
            self._release()
            raise

    def _release(self) -> None:
        with self._lock:
            self._busy -= 1
        self._slots.release()

    def _run_and_release(self, job, cleanup):
        try:
            return self._run(self.target, job, self.time_limit_s)
        finally:
            try:
                if cleanup is not None:
                    cleanup()
            finally:
                self._release()

    def _run(self, target, job, limit_s):
        recv, send = self._ctx.Pipe(duplex=False)
        proc = self._ctx.Process(target=_child, args=(target, job, send, self.memory_bytes), daemon=True,
                                 name="pacing-solve")
        try:
            proc.start()
        finally:
            send.close()
        with self._lock:
            self._running.add(proc)
        answered = False
        try:
            t0 = time.monotonic()
            if recv.poll(limit_s):  # a message, or the child died (EOF)
                answered = True
                try:
                    return recv.recv()
                except EOFError:
                    proc.join(5.0)
                    return "error", f"the solver process ended without an answer (exit code {proc.exitcode})"
            return "timeout", (f"the solve took longer than the limit of {limit_s:g} s and was stopped "
                               f"after {time.monotonic() - t0:.0f} s")
        finally:
            if answered:  # the child only has to exit
                proc.join(5.0)
            if proc.is_alive():
                proc.kill()
                proc.join()
            recv.close()
            with self._lock:
                self._running.discard(proc)

    def close(self) -> None:
        """Refuse new solves and kill the running ones."""
        self._closed = True
        with self._lock:
            running = list(self._running)
        for proc in running:
            if proc.is_alive():
                proc.kill()
        self._threads.shutdown(wait=True)
