"""Shared helpers for the benchmark scripts: sample paths and timing."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from pathlib import Path

from ik_viewer.resources import samples_dir

REPO = Path(__file__).resolve().parents[1]
SAMPLES = samples_dir()


def median_seconds(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``repeats`` calls of ``fn``, after one warm-up call."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def alternating_medians(fns: list[Callable[[], object]], repeats: int) -> list[float]:
    """Median wall time of each function, calling them in turn ``repeats`` times (after one warm-up each),
    so that all of them see the same machine (a shared one is noisy)."""
    for fn in fns:
        fn()
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(repeats):
        for fn, out in zip(fns, times):
            t0 = time.perf_counter()
            fn()
            out.append(time.perf_counter() - t0)
    return [statistics.median(t) for t in times]
