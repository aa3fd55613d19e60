"""Batch runs: many cases from a TOML manifest, on local processes or a Dask cluster.

``pacing batch MANIFEST --out DIR`` (or `run_batch`) expands the manifest
(`pacing.batch.manifest`) into cases with stable ids, skips the cases
whose files are already in ``DIR/cases``, runs the others and writes

``DIR/cases/<id>.json``
    one file per case, written (atomically) the moment the case finishes:
    the inputs, the status (``ok``, ``failed``, ``error``), times, the
    gain over constant critical power, IPOPT's diagnostics and the plan's
    powers per segment;
``DIR/results.csv``
    one row per case, sorted by id, rewritten atomically from the case
    files at the start, at the end and after an interrupt;
``DIR/batch.json``
    what the last run did: executor, counts, wall time, cases per second.

Reuse: the cases are grouped by course, method and options and cut into
chunks of at most ``chunk_size`` (the manifest's ``[batch]``; default 10)
neighbouring cases (a sweep in serpentine order, `manifest.snake`).  A
chunk runs on one worker in order: its cases share the worker's built NLP
(`pacing.solvers.nlp.get_problem`) and each NLP case warm-starts from the
plan of the case before it; exact cases share the worker's `ExactSolver`
of the course, which re-solves from the previous case's contact set
(`pacing.batch.worker.exact_solver`).  The chunks depend on the manifest only, not
on ``--jobs`` or the executor, so every way of running a manifest makes
the same solves from the same starting points, and a rerun after an
interrupt warm-starts a case from its neighbour's case file exactly as
the uninterrupted run did.

Nothing is lost: a failing case is an error row and the batch goes on; a
rerun retries the error rows and skips the others; Ctrl-C or SIGTERM stop
the workers, leave only whole case files, rewrite results.csv and exit
with 130 or 143.

Why Dask: `distributed` is the standard way to spread Python tasks over a
cluster (SSH, SLURM, Kubernetes, cloud) with the same code as on a laptop;
``--dask local`` is the same path on one machine.  Why tqdm: a progress bar
with count, rate and ETA, already used by the heuristic.
"""
from __future__ import annotations

import datetime as _dt
import math
import signal
import sys
import threading
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

from ..errors import InputError
from ..limits import MAX_JOBS
from ..validate import check_number
from ..output import stale_temporaries, write_json_atomic
from .manifest import ID_LENGTH, Case, Manifest, expand, load_manifest, snake, sweep_values
from .results import case_record, compare_results, load_record, read_results, row, write_results

__all__ = ["run_batch", "load_manifest", "expand", "make_chunks", "compare_results", "read_results",
           "BatchSummary", "Manifest", "Case", "snake", "sweep_values"]

#: Cost of a case by method, to start the longest chunks first.
_WEIGHT = {"nlp": 3, "heuristic": 2, "constant": 1, "exact": 1}


@dataclass
class BatchSummary:
    """What one run of a batch did."""

    manifest: str
    out: str
    executor: str
    reuse: bool
    cases: int
    skipped: int
    run: int
    ok: int
    failed: int
    errors: int
    pending: int
    wall_time_s: float
    interrupted: str | None = None

    @property
    def cases_per_s(self) -> float:
        return self.run / self.wall_time_s if self.wall_time_s > 0 else math.nan

    def line(self) -> str:
        head = (f"{self.cases} cases ({self.run} run now, {self.skipped} already done): {self.ok} ok, "
                f"{self.failed} failed, {self.errors} error{'' if self.errors == 1 else 's'}")
        if self.pending:
            head += f", {self.pending} not run"
        rate = f"{self.cases_per_s:.2f} cases/s" if self.run else "nothing to run"
        return f"{head}; {self.wall_time_s:.1f} s, {rate} on {self.executor}; {Path(self.out) / 'results.csv'}"


def make_chunks(cases: list[Case], chunk_size: int) -> list[list[Case]]:
    """Cut the cases into chunks of neighbours that run in a row on one worker.

    Cases are grouped by course, method and options (in manifest order);
    a group of n cases becomes ceil(n / chunk_size) chunks of nearly equal
    size.  Cases that cannot run (`Case.error`) are left out.
    """
    groups: dict[tuple, list[Case]] = {}
    for case in cases:
        if case.error is None:
            groups.setdefault(case.group_key(), []).append(case)
    chunks = []
    for group in groups.values():
        k = math.ceil(len(group) / chunk_size)
        size = math.ceil(len(group) / k)
        chunks.extend(group[i:i + size] for i in range(0, len(group), size))
    return chunks


def job(case: Case) -> dict:
    """What a worker needs of a case (besides its course)."""
    return {"id": case.id, "rider": case.rider, "model": case.model, "method": case.method, "options": case.options}


class BatchInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM during a batch."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class _Signals:
    """SIGINT and SIGTERM raise `BatchInterrupted` once; after that, or after `hold`, they are ignored.

    Inside `deferred` a signal waits for the block's end, so that a case file is written whole (or not begun):
    raised between ``mkstemp`` and the ``try`` that removes its file on failure, it would leave a temporary
    file behind.
    """

    def __init__(self):
        self.fired = []
        self.deferring = False
        self.pending = None

    def hold(self) -> None:
        self.fired.append(None)

    def handler(self, signum, frame):
        if self.fired:
            return
        if self.deferring:
            if self.pending is None:
                self.pending = signum
            return
        self.fired.append(signum)
        raise BatchInterrupted(signum)

    @contextmanager
    def deferred(self):
        """Signals wait until the block ends (then the first of them is raised)."""
        self.deferring = True
        try:
            yield
        finally:
            self.deferring = False
        if self.pending is not None and not self.fired:
            self.fired.append(self.pending)
            raise BatchInterrupted(self.pending)


@contextmanager
def _interrupts():
    state = _Signals()
    if threading.current_thread() is not threading.main_thread():
        yield state
        return
    old = {s: signal.signal(s, state.handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield state
    finally:
        for s, h in old.items():
            signal.signal(s, h)


@contextmanager
def _lock(out: Path):
    """One batch at a time writes to a folder."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    fh = open(out / ".lock", "a")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise InputError(f"{out}: another pacing batch is writing to this folder") from None
        yield
    finally:
        fh.close()


def _executor(jobs, dask, reuse):
    from .executors import DaskExecutor, ProcessExecutor

    if jobs is not None:
        check_number(jobs, "--jobs", low=1, high=MAX_JOBS, integer=True)
    if dask is not None:
        return DaskExecutor(dask, jobs, reuse)
    return ProcessExecutor(jobs, reuse)


def run_batch(manifest: str | Path, out: str | Path, *, jobs: int | None = None, dask: str | None = None,
              quiet: bool = False, reuse: bool = True) -> BatchSummary:
    """Run (or resume) the batch of `manifest`, writing into the folder `out`.

    Parameters
    ----------
    manifest : path
        The TOML manifest (`pacing.batch.manifest`).
    out : path
        Output folder: ``cases/<id>.json``, ``results.csv``, ``batch.json``.
    jobs : int, optional
        Worker processes (local pool, or a Dask LocalCluster); default all cores.
    dask : str, optional
        A Dask scheduler address, or ``"local"`` for a LocalCluster; default
        the local process pool.
    quiet : bool
        No progress bar (there is none either when stderr is not a terminal).
    reuse : bool
        Share built NLPs and warm-start from neighbours (False: build every
        NLP anew and start from constant power; for benchmarks).

    Returns
    -------
    BatchSummary
        ``interrupted`` names the signal if the run was stopped.

    Raises
    ------
    InputError
        A malformed manifest, a bad ``--jobs``, an unreachable cluster.
    """
    t0 = time.perf_counter()
    executor = _executor(jobs, dask, reuse)  # the flags first: they are cheap to check
    m = load_manifest(manifest)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder")
    cases_dir = out / "cases"
    cases_dir.mkdir(parents=True, exist_ok=True)
    with _lock(out):
        return _run(m, out, cases_dir, executor, quiet, reuse, t0)


def _run(m: Manifest, out: Path, cases_dir: Path, executor, quiet: bool, reuse: bool, t0: float) -> BatchSummary:
    # what a driver killed with SIGKILL left: only our own temporary files, never the user's
    for stale in (stale_temporaries(cases_dir, r"[0-9a-f]{%d}\.json" % ID_LENGTH)
                  + stale_temporaries(out, r"results\.csv|batch\.json")):
        stale.unlink(missing_ok=True)
    by_id = {c.id: c for c in m.cases}
    records = {}
    for case in m.cases:
        record = load_record(cases_dir / f"{case.id}.json")
        if record is not None and record.get("id") == case.id and record["status"] in ("ok", "failed"):
            records[case.id] = record
    for case in m.cases:  # cases that cannot run are error rows at once
        if case.error is not None:
            records[case.id] = case_record(case, m.courses.get(case.course),
                                           {"id": case.id, "status": "error", "message": case.error})
            write_json_atomic(cases_dir / f"{case.id}.json", records[case.id])
    skipped = sum(1 for c in m.cases if c.id in records and c.error is None)
    tasks = []
    for chunk in make_chunks(m.cases, m.chunk_size):
        items = []
        for pos, case in enumerate(chunk):
            if case.id in records:
                continue
            warm = None
            if pos > 0:
                before = chunk[pos - 1]
                if before.id not in records:
                    warm = "previous"
                elif records[before.id]["status"] == "ok":
                    warm = (job(before), {"status": "ok", "power_w": records[before.id].get("power_w")})
            items.append((job(case), warm))
        if items:
            tasks.append((m.courses[chunk[0].course], items))
    tasks.sort(key=lambda t: -_WEIGHT[t[1][0][0]["method"]])  # stable: manifest order within a method
    _write_table(m, cases_dir, out)

    from tqdm.auto import tqdm

    n_run, interrupted = 0, None
    bar = tqdm(total=len(m.cases), initial=len(records), unit="case", desc=m.name, smoothing=0.05,
               disable=quiet or not sys.stderr.isatty(), file=sys.stderr, dynamic_ncols=True)
    with _interrupts() as signals:
        try:
            with executor:
                for output in executor.run(tasks):
                    case = by_id[output["id"]]
                    record = case_record(case, m.courses[case.course], output)
                    with signals.deferred():  # the case file whole, and counted
                        write_json_atomic(cases_dir / f"{case.id}.json", record)
                        records[case.id] = record
                        n_run += 1
                    bar.update(1)
        except BatchInterrupted as exc:
            interrupted = signal.Signals(exc.signum).name
        finally:
            signals.hold()  # from here on the driver only tidies up
            bar.close()
            final = _write_table(m, cases_dir, out)
    counts = {s: sum(1 for r in final if r["status"] == s) for s in ("ok", "failed", "error", "pending")}
    summary = BatchSummary(manifest=str(m.path), out=str(out), executor=executor.description, reuse=reuse,
                           cases=len(m.cases), skipped=skipped, run=n_run, ok=counts["ok"], failed=counts["failed"],
                           errors=counts["error"], pending=counts["pending"],
                           wall_time_s=time.perf_counter() - t0, interrupted=interrupted)
    from .. import __version__

    write_json_atomic(out / "batch.json", {**asdict(summary), "cases_per_s": summary.cases_per_s, "name": m.name,
                                           "pacing_version": __version__,
                                           "finished": _dt.datetime.now().isoformat(timespec="seconds")})
    return summary


def _write_table(m: Manifest, cases_dir: Path, out: Path) -> list[dict]:
    """results.csv from the case files on disk: one row per case of the manifest."""
    rows = []
    for case in m.cases:
        record = load_record(cases_dir / f"{case.id}.json")
        if record is not None and record.get("id") != case.id:
            record = None
        rows.append(row(case, record, m.courses.get(case.course)))
    write_results(out / "results.csv", rows)
    return rows
