"""Where a batch's tasks run, each result recorded as it arrives: here (:func:`run_here`), a local process
pool (:func:`run_pool`, :func:`worker_count`) or an existing Dask cluster (:func:`run_dask`, ``distributed``
imported only then, the scheduler probed first by :mod:`~ik_viewer.cli.batch.scheduler`). Each runs a task
through :func:`run_task`, so a bad file fails alone wherever it runs.
"""

from __future__ import annotations

import contextlib
import gc
import os
import signal
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from ik_viewer.errors import IKViewerError

from .manifest import fingerprints
from .scheduler import probe
from .task import Job, Task

GC_THRESHOLD = 100_000
"""The garbage collector's first threshold while a command runs (Python's default: 700).

A command builds large acyclic structures: a skeleton of 70,000 joints, its tokens, bones,
FK lists and glTF nodes, are millions of objects that all stay alive. With the default, a
full collection scans that growing heap every time it grows by a quarter, so a 4x larger
skeleton cost 6-14x the collector's work and the whole command x4.8-5.3
(``tests/formats/test_big_skeletons.py`` counts the objects full collections examine).
Collections still run, a hundred times less often."""

POOL_TRIES = 3
"""How often a file is sent to the local pool when a worker process dies (its own or another's file)."""

CONNECT_SECONDS = 10.0
"""How long to wait for a Dask scheduler to answer."""


def run_task(job: Job, task: Task) -> dict[str, Any]:
    """Run one job where it is sent (a pool process, a Dask worker): ``{"status": "done", "report",
    "seconds"}``, or ``{"status": "error", "error": one line}`` for a bad file (never raised, so one
    file never stops the others)."""
    t0 = time.perf_counter()
    sources = fingerprints([task.motion, task.skeleton])  # before it is read: a change meanwhile redoes it
    try:
        report = job(task)
    except IKViewerError as e:
        return {"status": "error", "error": str(e), "seconds": time.perf_counter() - t0}
    except Exception as e:  # a bug shows on its file's line, the others go on
        return {"status": "error", "error": f"{type(e).__name__}: {e}", "seconds": time.perf_counter() - t0}
    return {"status": "done", "report": report, "seconds": time.perf_counter() - t0, "sources": sources}


def failed(message: str) -> dict[str, Any]:
    """The outcome of a file that could not be run (no skeleton found, its worker died too often)."""
    return {"status": "error", "error": message, "seconds": 0.0}


Record = Callable[[Task, Mapping[str, Any]], None]


def worker_count(asked: int, files: int) -> int:
    """Processes for ``--jobs``: ``min(asked, files, CPUs this process may use)``."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cpus = os.cpu_count() or 1
    return max(1, min(asked, files, cpus))


def run_here(job: Job, tasks: Sequence[Task], record: Record) -> None:
    """Run the tasks one after the other in this process."""
    for task in tasks:
        record(task, run_task(job, task))


def _stderr(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _start_worker() -> None:
    """A pool process's start: Ctrl-C is the parent's to handle (it lets the running files finish), and
    the garbage collector's threshold is ``cli.main``'s (:data:`~ik_viewer.cli.GC_THRESHOLD`), which a
    worker, not started through ``cli.main``, would not have."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    gc.set_threshold(GC_THRESHOLD, *gc.get_threshold()[1:])


def run_task_on_cluster(job: Job, task: Task) -> dict[str, Any]:
    """:func:`run_task` on a Dask worker, under ``cli.main``'s garbage-collector threshold while it runs
    (the worker's own restored after: the process is the cluster's)."""
    thresholds = gc.get_threshold()
    gc.set_threshold(GC_THRESHOLD, *thresholds[1:])
    try:
        return run_task(job, task)
    finally:
        gc.set_threshold(*thresholds)


def run_pool(
    job: Job, tasks: Sequence[Task], workers: int, record: Record, say: Callable[[str], None] | None = None
) -> None:
    """Run the tasks in a pool of ``workers`` processes; each result recorded as it arrives.

    A worker process that dies breaks the pool: the files not finished are sent to a new
    one, each up to :data:`POOL_TRIES` times. On Ctrl-C (the pool's processes ignore it),
    files not started are dropped, the ones being written finish and are recorded (``say``
    tells how many: by default a line on stderr), and it is raised again.

    Raises:
        IKViewerError: The pool could not start its processes.
    """
    tries = dict.fromkeys(range(len(tasks)), 0)
    todo = list(range(len(tasks)))
    while todo:
        try:
            pool = ProcessPoolExecutor(max_workers=workers, initializer=_start_worker)
        except OSError as e:
            raise IKViewerError(f"cannot run {workers} worker processes: {e.strerror or e}") from None
        again: list[int] = []
        futures: dict[Future[dict[str, Any]], int] = {}
        pending: set[Future[dict[str, Any]]] = set()
        try:
            try:
                for i in todo:
                    futures[pool.submit(run_task, job, tasks[i])] = i
            except OSError as e:
                raise IKViewerError(f"cannot run {workers} worker processes: {e.strerror or e}") from None
            pending = set(futures)
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in finished:
                    i = futures[f]
                    try:
                        outcome = f.result()
                    except BrokenProcessPool:
                        tries[i] += 1
                        if tries[i] < POOL_TRIES:
                            again.append(i)
                            continue
                        outcome = failed(f"a worker process died while on it ({POOL_TRIES} times)")
                    record(tasks[i], outcome)
        except KeyboardInterrupt:  # the files being written finish; the others are not started
            for f in futures:
                f.cancel()
            running = [f for f in pending if not f.cancelled()]
            if running:
                (say or _stderr)(f"stopping: {len(running)} files being written finish first")
            for f in running:
                try:
                    outcome = f.result()
                except BrokenProcessPool:
                    continue
                record(tasks[futures[f]], outcome)
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        todo = sorted(again)


def run_dask(job: Job, tasks: Sequence[Task], address: str, record: Record, name: str = "ik-viewer") -> None:
    """Send the tasks to the Dask cluster at ``address``; each result recorded as it arrives.

    The scheduler sends a file whose worker died to another worker (Dask's
    ``distributed.scheduler.allowed-failures`` times, then its line is an error); the
    atomic writer keeps a dead worker's half file out of sight. On Ctrl-C the files
    not finished are cancelled and it is raised again.

    Raises:
        IKViewerError: Dask is not installed, or no scheduler answers at ``address`` within
            :data:`CONNECT_SECONDS` (:func:`~ik_viewer.cli.batch.scheduler.probe` asks first).
    """
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise IKViewerError("--scheduler needs Dask: pip install 'ik-viewer[cluster]'") from None
    probe(address, CONNECT_SECONDS)
    try:
        client = Client(address, timeout=CONNECT_SECONDS, set_as_default=False)
    except Exception as e:  # whatever a scheduler that passed the probe then does wrong: one line
        _close_unmade(e, Client)
        # Its streams too, now: under cli.main's raised GC threshold they would wait for a later collection,
        # whose finalizers print "Closing dangling stream" after the one error line.
        gc.collect()
        why = f"no answer within {CONNECT_SECONDS:g} s" if isinstance(e, TimeoutError) and not str(e) else str(e)
        raise IKViewerError(f"cannot reach the Dask scheduler at {address}: {why or type(e).__name__}") from None
    try:
        stamp = f"{os.getpid()}-{time.time_ns()}"
        keys = [f"{name}-{stamp}-{i}-{Path(t.motion).name}" for i, t in enumerate(tasks)]
        futures = client.map(run_task_on_cluster, [job] * len(tasks), tasks, key=keys, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for f in as_completed(futures, loop=client.loop):
                i = index[f.key]
                try:
                    outcome = f.result()
                except Exception as e:  # KilledWorker: the file took its workers down too often
                    outcome = failed(f"on the cluster: {type(e).__name__}: {e}")
                record(tasks[i], outcome)
                f.release()
        except KeyboardInterrupt:
            client.cancel(futures)
            raise
    finally:
        client.close()


def _close_unmade(error: BaseException, client_type: type[Any]) -> None:
    """Close the client whose constructor raised ``error`` (found in its traceback), so that its
    ``__del__`` has nothing left to do (it would print "Exception ignored" lines at exit)."""
    tb = error.__traceback__
    while tb is not None:
        made = tb.tb_frame.f_locals.get("self")
        if isinstance(made, client_type):
            with contextlib.suppress(Exception):  # it never connected: nothing of it is left to close
                made.close(timeout=1)
            return
        tb = tb.tb_next
