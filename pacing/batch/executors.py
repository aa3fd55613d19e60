"""Executors: run chunks of cases on local processes or on a Dask cluster.

Both take the same *tasks*, one per chunk: ``(course, items)`` with the
items of `pacing.batch.worker.run_chunk`, and yield one output per case
as soon as it is finished; the driver writes it at once.  The chunks are
made from the manifest alone (`pacing.batch.make_chunks`), so every
executor and every ``--jobs`` makes the same solves from the same warm
starts and gives the same numbers.

`ProcessExecutor` starts its own worker processes (``spawn``): a worker
takes a whole chunk, so the chunk's cases share the worker's built NLP
and each warm-starts from the one before.  A worker that dies (a crash in
a native library, the OOM killer) costs the case it was solving, which
becomes an error row; the rest of its chunk goes back to the queue and a
new worker is started.  Workers ignore SIGINT, so Ctrl-C in a terminal
reaches only the driver, which stops them; an idle worker whose driver was
killed outright (SIGKILL) exits within a second instead of lingering.

`DaskExecutor` submits each chunk as a chain of tasks, each case a task
that depends on the one before it (its warm start), so the scheduler keeps
a chain on one worker (the data is there) and the driver still hears of
every case as it finishes.  ``"local"`` starts a `distributed.LocalCluster`
of `jobs` worker processes with one thread each.
"""
from __future__ import annotations

import logging
import multiprocessing as mp
import os
import queue
import signal
from contextlib import contextmanager
from multiprocessing import connection as mp_connection

from ..errors import InputError
from .worker import error_output, pacing_version, resolve_warm, run_case, run_chunk

POLL_S = 0.2


def default_jobs() -> int:
    """All the cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


@contextmanager
def _sigint_ignored():
    """Children started inside inherit SIGINT ignored (Ctrl-C goes to the driver only)."""
    try:
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: nothing to protect
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _worker_main(inbox, conn, reuse: bool, driver: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        try:
            item = inbox.get(timeout=1.0)
        except queue.Empty:
            if os.getppid() != driver:  # the driver was killed (SIGKILL): do not linger
                break
            continue
        if item is None:
            break
        index, course, items = item
        run_chunk(items, course, reuse, lambda out: conn.send(("done", out)))
        conn.send(("chunk", index))
    conn.close()


class ProcessExecutor:
    """A pool of `jobs` local worker processes, each taking whole chunks.

    Each worker has its own inbox (a queue) and its own pipe back to the
    driver, so a worker killed in the middle of a message cannot block the
    others, and its end of file tells the driver at once that it died.
    """

    name = "processes"

    def __init__(self, jobs: int | None = None, reuse: bool = True):
        self.jobs = default_jobs() if jobs is None else int(jobs)
        if self.jobs < 1:
            raise InputError(f"--jobs must be at least 1, got {self.jobs}")
        self.reuse = reuse
        self.workers = {}  # slot -> (process, inbox, reader)
        self.description = f"{self.jobs} local process{'es' if self.jobs > 1 else ''}"

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def close(self) -> None:
        """Stop the workers (those still solving are terminated: the driver writes every file)."""
        for proc, _, _ in self.workers.values():
            if proc.is_alive():
                proc.terminate()
        for proc, inbox, reader in self.workers.values():
            proc.join(timeout=10)
            if proc.is_alive():  # pragma: no cover - a worker that ignores SIGTERM
                proc.kill()
                proc.join()
            reader.close()
            inbox.close()
            inbox.join_thread()
        self.workers = {}

    def _start(self, slot: int) -> None:
        inbox = self._ctx.Queue()
        reader, writer = self._ctx.Pipe(duplex=False)
        proc = self._ctx.Process(target=_worker_main, args=(inbox, writer, self.reuse, os.getpid()),
                                 name=f"pacing-batch-{slot}", daemon=True)
        with _sigint_ignored():
            proc.start()
        writer.close()  # the worker holds the only write end: its death is end of file here
        self.workers[slot] = (proc, inbox, reader)

    def run(self, tasks: list):
        """Yield the output of every case of `tasks` as it finishes."""
        if not tasks:
            return
        self._ctx = mp.get_context("spawn")
        chunks = {i: (course, list(items)) for i, (course, items) in enumerate(tasks)}
        todo = list(chunks)  # in the driver's order: the longest chunks first
        pending = {job["id"] for _, items in chunks.values() for job, _ in items}
        holding = {}  # slot -> index of the chunk it is working on

        def assign(slot):
            if todo:
                index = todo.pop(0)
                holding[slot] = index
                self.workers[slot][1].put((index, *chunks[index]))

        for slot in range(min(self.jobs, len(chunks))):
            self._start(slot)
            assign(slot)
        next_slot = len(self.workers)
        while pending:
            readers = {reader: slot for slot, (_, _, reader) in self.workers.items()}
            for reader in mp_connection.wait(list(readers), timeout=POLL_S):
                slot = readers[reader]
                try:
                    kind, payload = reader.recv()
                except (EOFError, OSError):
                    # the worker died: its current case is an error row, the rest of its chunk is queued again
                    proc, inbox, _ = self.workers.pop(slot)
                    proc.join(timeout=10)
                    reader.close()
                    inbox.close()
                    index = holding.pop(slot, None)
                    if index is not None:
                        course, items = chunks[index]
                        left = [(job, warm) for job, warm in items if job["id"] in pending]
                        if left:
                            pending.discard(left[0][0]["id"])
                            yield error_output(left[0][0]["id"], f"the worker process died (exit code "
                                                                 f"{proc.exitcode}) while solving this case")
                        rest = left[1:]
                        if rest:
                            rest[0] = (rest[0][0], None)  # its neighbour failed: start cold
                            chunks[index] = (course, rest)
                            todo.insert(0, index)
                    if todo:
                        self._start(next_slot)
                        assign(next_slot)
                        next_slot += 1
                    continue
                if kind == "chunk":
                    holding.pop(slot, None)
                    assign(slot)
                elif kind == "done" and payload["id"] in pending:
                    pending.discard(payload["id"])
                    yield payload
        for _, inbox, _ in self.workers.values():
            inbox.put(None)
        for proc, _, _ in self.workers.values():
            proc.join(timeout=10)


class DaskExecutor:
    """Chains of tasks on a Dask cluster: an address, or ``"local"`` for a LocalCluster."""

    name = "dask"

    def __init__(self, address: str, jobs: int | None = None, reuse: bool = True):
        if not address or not isinstance(address, str):
            raise InputError("--dask needs a scheduler address (tcp://host:8786) or 'local'")
        self.address = address
        self.jobs = default_jobs() if jobs is None else int(jobs)
        if self.jobs < 1:
            raise InputError(f"--jobs must be at least 1, got {self.jobs}")
        self.reuse = reuse
        self.client = self.cluster = None
        self.futures = {}
        self.description = (f"Dask LocalCluster, {self.jobs} worker process{'es' if self.jobs > 1 else ''} x 1 thread"
                            if address == "local" else f"Dask cluster at {address}")

    def __enter__(self):
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise InputError("--dask needs dask and distributed: pip install 'pacing[batch]'") from None
        try:
            if self.address == "local":
                with _sigint_ignored():
                    # no dashboard, and its HTTP server (health checks) on a free port, not 8787
                    self.cluster = LocalCluster(n_workers=self.jobs, threads_per_worker=1, processes=True,
                                                dashboard_address=None, scheduler_kwargs={"dashboard_address": ":0"},
                                                silence_logs=logging.ERROR)
                self.client = Client(self.cluster)
            else:
                self.client = Client(self.address, timeout="20s")
        except OSError as exc:
            self.close()
            raise InputError(f"--dask {self.address}: cannot connect to the scheduler ({exc})") from None
        self._check_workers()
        return self

    def _check_workers(self) -> None:
        try:
            versions = self.client.run(pacing_version)
        except Exception as exc:  # noqa: BLE001 - a worker without pacing fails to unpickle the function
            self.close()
            raise InputError(f"--dask {self.address}: the workers cannot run pacing ({type(exc).__name__}: {exc}); "
                             f"install the same pacing on every worker") from None
        mine = pacing_version()
        other = {w: v for w, v in versions.items() if v != mine}
        if other:
            self.close()
            worker, version = next(iter(other.items()))
            raise InputError(f"--dask {self.address}: worker {worker} has pacing {version}, this is {mine}")

    def __exit__(self, *exc):
        self.close()
        return False

    def close(self) -> None:
        if self.client is not None:
            if self.futures:
                try:
                    self.client.cancel(list(self.futures.values()))
                except Exception:  # noqa: BLE001 - closing anyway
                    pass
            self.futures = {}
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None

    def run(self, tasks: list):
        """Yield the output of every case of `tasks` as it finishes."""
        if not tasks:
            return
        from distributed import as_completed

        client = self.client
        scattered = {}
        ids = {}
        for course, items in tasks:
            if id(course) not in scattered:
                scattered[id(course)] = client.scatter(course, broadcast=True, hash=False)
            course_future = scattered[id(course)]
            previous = (None, None)
            for job, warm in items:
                warm_job, warm_out = resolve_warm(warm, previous)
                future = client.submit(run_case, job, course_future, self.reuse, warm_job, warm_out, pure=False,
                                       key=f"pacing-case-{job['id']}-{os.urandom(4).hex()}")
                self.futures[future.key] = future
                ids[future.key] = job["id"]
                previous = (job, future)
        for future in as_completed(list(self.futures.values())):
            try:
                out = future.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker, or the neighbour's task failed
                out = error_output(ids[future.key], f"Dask task failed: {type(exc).__name__}: {exc}")
            self.futures.pop(future.key, None)  # the chain's next task still holds its neighbour
            yield out
        for future in scattered.values():
            future.release()
