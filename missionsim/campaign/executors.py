"""Executors: run specs somewhere and yield one record per run as runs finish.

Two executors share one interface (``run(specs)`` yields :class:`RunRecord` in completion
order; ``close()``) and one unit of work (:func:`~missionsim.campaign.worker.execute`):

* :class:`ProcessPool` (default): N supervised worker processes on this machine.  The parent
  knows which run each worker is on, so a worker that dies (``os._exit``, a segfault, SIGKILL,
  the OOM killer) fails exactly that run; the rest of its chunk goes back to the queue and a
  fresh worker takes its place.
* :class:`DaskPool`: Dask distributed, on a scheduler at an address or on a ``LocalCluster``.
  Dask retries a task whose worker died on other workers; a chunk that still kills its workers
  is split into single runs, and a single run that does is recorded as failed.
"""

from __future__ import annotations

import logging
import math
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Iterator, Sequence
from multiprocessing import connection
from typing import Any

from missionsim import plugins
from missionsim.campaign.model import RunSpec
from missionsim.campaign.worker import (
    Job,
    RunRecord,
    WorkerStartError,
    execute,
    prepare,
    run_chunk,
)
from missionsim.errors import MissionsimError, describe
from missionsim.interrupts import reset_in_worker, timeout_text

#: Modules the fork server imports once, so that every worker forks with them loaded.
PRELOAD = ("missionsim.campaign.worker", "missionsim.kernel.mission", *plugins.DEFAULT_PLUGINS)


def chunked(specs: Sequence[RunSpec], workers: int, most: int = 8) -> list[list[RunSpec]]:
    """Split runs into chunks: at least sixteen per worker, at most ``most`` runs each."""
    size = max(1, min(most, math.ceil(len(specs) / (16 * max(1, workers)))))
    return [list(specs[i:i + size]) for i in range(0, len(specs), size)]


def how_it_ended(exitcode: int | None) -> str:
    """``exit code 3`` or ``killed by signal SIGKILL``."""
    if exitcode is not None and exitcode < 0:
        try:
            return f"killed by signal {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"killed by signal {-exitcode}"
    return f"exit code {exitcode}"


def died(exitcode: int | None) -> str:
    """The error text of a run whose worker process died."""
    return f"WorkerDied: the worker process died while running this run ({how_it_ended(exitcode)})"


# ---- process pool -----------------------------------------------------------------------------

#: This process's ends of the worker pipes: a worker made by fork closes its copies of them, so
#: that every worker sees end-of-file on its pipe as soon as the campaign process is gone.
_PARENT_ENDS: list[connection.Connection] = []


def _worker_main(conn: connection.Connection, job: Job) -> None:
    """A worker process: prepare once, then run chunks and send one record per run."""
    reset_in_worker()  # the parent handles Ctrl-C; SIGTERM ends a worker
    for end in _PARENT_ENDS:
        end.close()
    try:
        prepare(job)
    except BaseException as exc:
        conn.send(("init_error", str(exc) if isinstance(exc, MissionsimError) else describe(exc)))
        return
    conn.send(("ready", None))
    while True:
        try:
            chunk = conn.recv()
        except (EOFError, OSError):  # the parent is gone
            return
        if chunk is None:
            return
        for spec in chunk:
            record = execute(spec, job)
            try:
                conn.send(("done", record))
            except (BrokenPipeError, OSError):
                return


def _context() -> Any:
    """fork while this process has one thread (no lock can be held), else a fork server."""
    methods = mp.get_all_start_methods()
    if sys.platform.startswith("linux") and "fork" in methods and threading.active_count() == 1:
        return mp.get_context("fork")
    if "forkserver" in methods:
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(list(PRELOAD))
        return ctx
    return mp.get_context("spawn")  # pragma: no cover


class _Slot:
    """A worker process, its pipe, and the chunks sent to it that it has not finished."""

    def __init__(self, job: Job) -> None:
        ctx = _context()
        self.conn: connection.Connection
        self.conn, child = ctx.Pipe(duplex=True)
        _PARENT_ENDS.append(self.conn)
        self.proc = ctx.Process(target=_worker_main, args=(child, job), daemon=True,
                                name="missionsim-worker")
        self.proc.start()
        child.close()
        self.ready = False
        self.chunks: deque[list[RunSpec]] = deque()
        self.done = 0  # runs finished of the first chunk
        self.since = math.inf  # when its current run started (monotonic seconds)

    def give(self, chunk: list[RunSpec]) -> None:
        self.chunks.append(chunk)
        try:
            self.conn.send(chunk)
        except OSError:  # it died since its last message: its sentinel says so, and the pool
            pass         # then fails the run it was on and requeues the rest, this chunk too

    def unfinished(self) -> list[RunSpec]:
        """The runs sent to this worker that it has not reported, in order."""
        runs = [spec for chunk in self.chunks for spec in chunk]
        return runs[self.done:]

    def current(self) -> RunSpec | None:
        """The run it is on (None before it is ready or with nothing left)."""
        runs = self.unfinished() if self.ready else []
        return runs[0] if runs else None

    def stop(self, timeout: float = 5.0) -> None:
        if self.proc.is_alive():
            try:
                self.conn.send(None)
            except OSError:
                pass
            self.proc.join(timeout)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(timeout)
        if self.proc.is_alive():  # pragma: no cover
            self.proc.kill()
            self.proc.join()
        self.close()

    def close(self) -> None:
        self.conn.close()
        if self.conn in _PARENT_ENDS:
            _PARENT_ENDS.remove(self.conn)


class ProcessPool:
    """``workers`` supervised processes on this machine.

    Each worker has up to :attr:`AHEAD` chunks in its pipe, so it never waits for the next.
    A chunk is a batch of runs (:func:`chunked`: at least sixteen chunks per worker, at most
    eight runs each, so that both workers stay busy to the end); a worker still reports every
    run as it finishes, so a worker that dies fails the one run it was on.
    Workers are forked from this process while it has a single thread (the engine and the
    plugins are already loaded), else from a fork server that preloads them.
    """

    name = "process"
    AHEAD = 2

    def __init__(self, workers: int, job: Job, chunk: int | None = None) -> None:
        if workers < 1:
            raise MissionsimError(f"--workers: must be >= 1, got {workers}")
        self.workers = workers
        self.job = job
        self.chunk = chunk  # runs per chunk; None: chosen by the number of runs
        self._slots: list[_Slot] = []

    def run(self, specs: Sequence[RunSpec]) -> Iterator[RunRecord]:
        chunks = (chunked(specs, self.workers) if self.chunk is None else
                  [list(specs[i:i + self.chunk]) for i in range(0, len(specs), self.chunk)])
        queue: deque[list[RunSpec]] = deque(chunks)
        slots = self._slots
        try:
            for _ in range(min(self.workers, len(queue))):
                self._start(queue)
            while slots:
                by_obj: dict[Any, _Slot] = {}
                for s in slots:
                    by_obj[s.conn] = s
                    by_obj[s.proc.sentinel] = s
                for obj in connection.wait(list(by_obj), timeout=self._next_deadline()):
                    slot = by_obj[obj]
                    if slot not in slots:
                        continue  # its pipe and its sentinel were both ready
                    from_pipe = obj is slot.conn
                    if from_pipe:
                        try:
                            message = slot.conn.recv()
                        except (EOFError, OSError):
                            yield from self._lost(slot, queue)
                            continue
                        yield from self._handle(slot, message, queue)
                    else:  # the process ended: take what it sent first, then account for it
                        alive = True
                        while alive and slot in slots and slot.conn.poll():
                            try:
                                message = slot.conn.recv()
                            except (EOFError, OSError):
                                alive = False
                            else:
                                yield from self._handle(slot, message, queue)
                        if slot in slots:
                            yield from self._lost(slot, queue)
                yield from self._stop_overdue(queue)
        finally:
            self.close()

    #: Seconds past a run's ``limits.run_seconds`` before its worker is killed: the mission's
    #: own timer (:func:`missionsim.interrupts.time_limit`) fails it cleanly first
    GRACE = 1.0

    def _run_seconds(self, spec: RunSpec) -> float | None:
        """The run's ``limits.run_seconds`` (a case or a sweep may set it)."""
        value = spec.overrides.get("limits.run_seconds", self.job.base.limits.run_seconds)
        return None if value is None else float(value)

    def _deadline(self, slot: _Slot) -> float:
        spec = slot.current()
        limit = None if spec is None else self._run_seconds(spec)
        return math.inf if limit is None else slot.since + limit + self.GRACE

    def _next_deadline(self) -> float | None:
        """Seconds to the first deadline of a running run (None: no run has one)."""
        first = min((self._deadline(s) for s in self._slots), default=math.inf)
        return None if first == math.inf else max(0.0, first - time.monotonic())

    def _stop_overdue(self, queue: deque) -> Iterator[RunRecord]:
        """Kill the worker of every run past its deadline, fail that run, replace the worker."""
        now = time.monotonic()
        for slot in [s for s in self._slots if self._deadline(s) <= now]:
            while slot in self._slots and slot.conn.poll():  # it finished after all
                try:
                    message = slot.conn.recv()
                except (EOFError, OSError):
                    break
                yield from self._handle(slot, message, queue)
            if slot not in self._slots or self._deadline(slot) > now:
                continue
            spec = slot.current()
            assert spec is not None
            slot.proc.kill()
            why = timeout_text(self._run_seconds(spec) or 0.0)
            yield from self._lost(slot, queue, f"RunTimeout: {why}; its worker did not stop and "
                                  "was killed")

    def _start(self, queue: deque) -> None:
        slot = _Slot(self.job)
        self._slots.append(slot)
        self._top_up(slot, queue)

    def _top_up(self, slot: _Slot, queue: deque) -> None:
        while queue and len(slot.chunks) < self.AHEAD:
            slot.give(queue.popleft())
        if not slot.chunks:  # nothing left for it
            self._slots.remove(slot)
            slot.stop()

    def _handle(self, slot: _Slot, message: tuple, queue: deque) -> Iterator[RunRecord]:
        kind, payload = message
        if kind == "init_error":
            raise MissionsimError(f"a campaign worker could not start: {payload}")
        if kind == "ready":
            slot.ready = True
            slot.since = time.monotonic()
            return
        slot.done += 1
        slot.since = time.monotonic()
        if slot.done == len(slot.chunks[0]):
            slot.chunks.popleft()
            slot.done = 0
            self._top_up(slot, queue)
        yield payload

    def _lost(self, slot: _Slot, queue: deque, error: str | None = None) -> Iterator[RunRecord]:
        """A worker died (or was killed: ``error`` says why): fail the run it was on, requeue
        the rest of its runs, replace it."""
        slot.proc.join(5.0)
        code = slot.proc.exitcode
        self._slots.remove(slot)
        slot.close()
        if not slot.ready:
            raise MissionsimError(f"a campaign worker died while starting ({how_it_ended(code)})")
        unfinished = slot.unfinished()
        if unfinished:
            if unfinished[1:]:
                queue.appendleft(unfinished[1:])
            yield RunRecord.failed(unfinished[0], error or died(code))
        if queue and len(self._slots) < self.workers:
            self._start(queue)

    def close(self) -> None:
        while self._slots:
            self._slots.pop().stop(timeout=1.0)


# ---- Dask distributed -------------------------------------------------------------------------

class DaskPool:
    """Runs chunks as Dask tasks on a scheduler (``address``) or on a loopback LocalCluster."""

    name = "dask"

    def __init__(self, workers: int, job: Job, address: str | None = None,
                 runs: int | None = None) -> None:
        try:
            import distributed
        except ImportError:
            raise MissionsimError("--executor dask needs Dask distributed: "
                                  "python -m pip install 'missionsim[dask]'") from None
        self._distributed = distributed
        self.workers = workers
        self.job = job
        self.cluster = None
        if address:
            try:
                self.client = distributed.Client(address, timeout="10s")
            except (OSError, TimeoutError, ValueError) as e:
                raise MissionsimError(f"--scheduler {address}: cannot connect: {e}") from None
            n = len(self.client.scheduler_info().get("workers", {}))
            self.workers = max(1, n)
        else:
            if workers < 1:
                raise MissionsimError(f"--workers: must be >= 1, got {workers}")
            most = local_dask_workers()
            if workers > most:
                raise MissionsimError(f"--workers: a local Dask cluster takes at most {most} "
                                      f"workers here (the CPUs available, at least 2; each is "
                                      f"a process of its own), got {workers}; use --workers "
                                      f"{most} or a --scheduler")
            workers = self.workers = max(1, min(workers, runs if runs is not None else workers))
            self.cluster = distributed.LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                dashboard_address=None, silence_logs=logging.ERROR)
            self.client = distributed.Client(self.cluster)

    def run(self, specs: Sequence[RunSpec]) -> Iterator[RunRecord]:
        d = self._distributed
        pending: dict[Any, list[RunSpec]] = {}
        done = d.as_completed()

        def submit(chunk: list[RunSpec]) -> None:
            future = self.client.submit(run_chunk, chunk, self.job, pure=False)
            pending[future] = chunk
            done.add(future)

        try:
            for chunk in chunked(specs, self.workers):
                submit(chunk)
            for future in done:
                chunk = pending.pop(future)
                try:
                    records = future.result()
                except WorkerStartError as e:  # every worker would fail alike: stop here
                    raise MissionsimError(f"a campaign worker could not start: {e}") from None
                except d.KilledWorker as e:
                    if len(chunk) > 1:  # find the culprit: one run per task
                        for spec in chunk:
                            submit([spec])
                        continue
                    why = str(e).split(". ")[0]  # Dask's first sentence: how many workers died
                    records = [RunRecord.failed(chunk[0], "WorkerDied: the worker process died "
                                                f"while running this run (dask: {why})")]
                except Exception as e:
                    records = [RunRecord.failed(spec, describe(e)) for spec in chunk]
                yield from records
        finally:
            for future in pending:
                future.cancel()

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def local_dask_workers() -> int:
    """The most workers of a local Dask cluster: the CPUs this process may use, at least 2
    (every worker is an interpreter of its own, a few hundred MB; more than the CPUs only
    takes memory)."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover
        cpus = os.cpu_count() or 1
    return max(2, cpus)


def make_executor(kind: str, workers: int, job: Job, scheduler: str | None = None,
                  runs: int | None = None) -> ProcessPool | DaskPool:
    """The executor named ``kind`` (``process`` or ``dask``); ``runs``: how many runs it will
    get (a local Dask cluster starts no more workers than that)."""
    if scheduler and kind != "dask":
        raise MissionsimError("--scheduler needs --executor dask")
    if kind == "process":
        return ProcessPool(workers, job)
    if kind == "dask":
        return DaskPool(workers, job, scheduler, runs)
    raise MissionsimError(f"--executor: must be process or dask, got {kind!r}")
