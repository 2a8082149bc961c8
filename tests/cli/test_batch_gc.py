"""A batch's worker processes, which do not start through ``cli.main``, run under its garbage-collector
threshold (``cli.GC_THRESHOLD``): a pool process from its initializer, a task on a Dask worker while it
runs. Counted: each worker reports the threshold it runs under."""

from __future__ import annotations

import gc
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ik_viewer.cli import GC_THRESHOLD
from ik_viewer.cli.batch.executors import run_pool, run_task_on_cluster
from ik_viewer.cli.batch.task import Task

DEFAULT = 700  # Python's


def report_threshold(task: Task) -> dict[str, Any]:
    """A job that reports the collector's first threshold in the process that runs it."""
    return {"threshold": gc.get_threshold()[0], "motion": task.motion}


def _tasks(folder: Path, n: int) -> list[Task]:
    tasks = []
    for i in range(n):
        motion = folder / f"m{i}.bvh"
        motion.write_text("not read\n")
        tasks.append(Task(str(motion), None, (str(folder / f"o{i}.bvh"),), {}))
    return tasks


def test_every_pool_process_runs_under_the_raised_threshold(tmp_path: Path) -> None:
    got: list[Mapping[str, Any]] = []
    saved = gc.get_threshold()
    gc.set_threshold(DEFAULT, *saved[1:])  # the parent's own, so a forked worker inherits nothing raised
    try:
        run_pool(report_threshold, _tasks(tmp_path, 4), 2, lambda task, outcome: got.append(outcome))
    finally:
        gc.set_threshold(*saved)
    assert [o["status"] for o in got] == ["done"] * 4, got
    assert [o["report"]["threshold"] for o in got] == [GC_THRESHOLD] * 4


def test_a_dask_task_runs_under_the_raised_threshold_and_gives_the_worker_its_own_back(tmp_path: Path) -> None:
    saved = gc.get_threshold()
    gc.set_threshold(DEFAULT, *saved[1:])  # a Dask worker's
    try:
        outcome = run_task_on_cluster(report_threshold, _tasks(tmp_path, 1)[0])
        after = gc.get_threshold()[0]
    finally:
        gc.set_threshold(*saved)
    assert outcome["status"] == "done" and outcome["report"]["threshold"] == GC_THRESHOLD
    assert after == DEFAULT
