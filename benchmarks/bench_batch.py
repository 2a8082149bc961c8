"""Batch jobs at scale: frames per second per core of each batch command on a folder of the shared clips
tiled to about 100 files, on the local pool with 1 and 2 workers and on a loopback Dask cluster of 2 workers,
against the command's per-file job called in a plain loop in this process (the baseline, same run); the
time of a run again that skips every file; and the projected time of 4 M frames (the CMU database) on 1, 2
and 64 cores.

A script, not a test: ``python benchmarks/bench_batch.py [--files N] [--repeats R] [--quick]``
(``--quick``: 20 files, one repeat). Needs the samples (``../shared``) and, for the cluster, the
``cluster`` extra (``pip install -e '.[cluster]'``); without Dask the cluster rows say so.

Each command is one entry of :data:`COMMANDS` (its ``ik-viewer`` arguments and its batch job):
``clean-feet``, ``convert`` and ``retarget`` (onto ``bvh_example.bvh``'s skeleton).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import shutil
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

from ik_viewer.cli import batch, main
from ik_viewer.cli.clean_feet import clean_task
from ik_viewer.cli.convert import convert_task
from ik_viewer.cli.retarget import retarget_task
from ik_viewer.resources import samples_dir

CLIPS = [  # (folder in the samples, files): clips whose foot bones the cleanup finds, each with its skeleton
    ("asf_amc/cmu_07", ["07-walk.asf", "07_05-walk.amc"]),
    ("asf_amc/crlf_walk", ["walk.asf", "walk_01.amc"]),
    ("asf_amc/cmu_11", ["11.asf", "11_01.amc"]),
    ("asf_amc/charleston", ["charleston.asf", "charleston1.amc"]),
    ("asf_amc/nctu_hw3", ["skeleton.asf", "../nctu_hw2/running.amc"]),
    ("bvh", ["bvh_example.bvh", "cmu_12_01_walk.bvh"]),
]

DATABASE_FRAMES = 4_000_000
"""The CMU database: 2,605 clips, about 4 M frames."""


@dataclass(frozen=True)
class Command:
    """A batch command as the benchmark runs it."""

    name: str
    argv: list[str]  # after the inputs: the command's own options
    job: Callable[[batch.Task], dict[str, Any]]
    settings: dict[str, Any]  # what the job gets (as the command builds them)
    outputs: Callable[[Path], tuple[Path, ...]] = lambda p: (p,)


COMMANDS = [
    Command(
        "clean-feet",
        [],
        clean_task,
        {"points": None, "height": 0.05, "speed": 0.5, "fps": None, "blend": 0.1, "root": True},
    ),
    Command(
        "convert",
        ["--order", "ZYX"],
        convert_task,
        {"fps": None, "order": "ZYX", "names": "asf", "no_mesh": False, "to": "bvh"},
        lambda p: (p.with_suffix(".bvh"),),
    ),
    Command(
        "retarget",
        ["--to", str(samples_dir("bvh") / "bvh_example.bvh")],
        retarget_task,
        {
            "to": str((samples_dir("bvh") / "bvh_example.bvh").resolve()),
            "map": None,
            "feet": True,
            "hands": False,
            "fps": None,
        },
        lambda p: (p.with_suffix(".bvh"),),
    ),
]


def tiled_database(root: Path, files: int) -> tuple[Path, int]:
    """``root/db``: the clips copied into ``tile_NN`` folders until there are ``files`` motions; the frames."""
    from ik_viewer.formats.inputs import load_inputs

    samples = samples_dir().parent
    motions: list[tuple[Path, Path | None]] = []
    for folder, names in CLIPS:
        src = samples / folder
        asf = next((src / n for n in names if n.endswith(".asf")), None)
        motions += [(src / n, asf) for n in names if not n.endswith(".asf")]
    frames_of = {}
    for m, asf in motions:
        inputs = load_inputs(str(m), None) if asf is None else load_inputs(str(asf), str(m))
        frames_of[m] = len(inputs.require_motion())
    db = root / "db"
    total = 0
    for k in range(files):
        m, asf = motions[k % len(motions)]
        tile = db / f"tile_{k // len(motions):02d}" / m.parent.name
        tile.mkdir(parents=True, exist_ok=True)
        shutil.copy(m, tile / m.name)
        if asf is not None and not (tile / asf.name).exists():
            shutil.copy(asf, tile / asf.name)
        total += frames_of[m]
    return db, total


def quiet_main(argv: list[str]) -> int:
    """``ik-viewer ARGV`` with its stdout and stderr kept."""
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()) as err:
        code = main(argv)
    if code != 0:
        raise SystemExit(f"ik-viewer {' '.join(argv)}: status {code}\n{err.getvalue()[-2000:]}")
    return code


def seconds_of(fn: Callable[[], object]) -> float:
    """Wall time of one call (a configuration's run is seconds long: no warm-up is needed beyond the first round)."""
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def loop_baseline(command: Command, db: Path, out: Path) -> None:
    """The command's per-file job over the same files in a plain loop, here (no runner, no manifest)."""
    named, found = batch.find_inputs([str(db)])
    probe = batch.Batch(command.name, command.job, command.settings, str, command.outputs)
    for p in batch.plan(probe, named, found, out):
        for o in p.task.outputs:
            os.makedirs(os.path.dirname(o), exist_ok=True)
        command.job(p.task)


def start_cluster() -> Any:
    try:
        from distributed import LocalCluster
    except ImportError:
        return None
    return LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None, timeout=60
    )


def _spin(n: int) -> int:
    total = 0
    for i in range(n):
        total += i
    return total


def parallel_control(n: int = 10_000_000) -> float:
    """How much of two cores is free now: two pure-Python loops in 2 processes over the same two in a row
    (0.5 on an idle 2-core machine; near 1.0 when other work holds a core, which then caps the pool too)."""
    t0 = time.perf_counter()
    _spin(n)
    _spin(n)
    serial = time.perf_counter() - t0
    with ProcessPoolExecutor(2) as pool:
        list(pool.map(_spin, [1, 1]))
        t0 = time.perf_counter()
        list(pool.map(_spin, [n, n]))
        return (time.perf_counter() - t0) / serial


def hms(seconds: float) -> str:
    h, rest = divmod(int(round(seconds)), 3600)
    return f"{h:d}:{rest // 60:02d}:{rest % 60:02d}"


def main_bench() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--files", type=int, default=100, help="motion files in the tiled folder (100)")
    parser.add_argument("--repeats", type=int, default=2, help="rounds, each running every configuration (2)")
    parser.add_argument("--quick", action="store_true", help="20 files, one repeat")
    args = parser.parse_args()
    if args.quick:
        args.files, args.repeats = 20, 1
    cpus = batch.worker_count(1 << 30, 1 << 30)
    with tempfile.TemporaryDirectory(prefix="bench_batch-") as tmp:
        root = Path(tmp)
        db, frames = tiled_database(root, args.files)
        print(f"folder: {args.files} files tiled from the shared clips, {frames} frames; {cpus} CPUs here")
        print(
            f"control: two pure-Python loops in 2 processes take {parallel_control():.2f}x "
            "their serial time (0.5: 2 free cores)"
        )
        print(
            f"each configuration: median of {args.repeats} rounds (--force), seconds; rate: frames/s per core\n",
            flush=True,
        )
        cluster = start_cluster()
        try:
            for command in COMMANDS:
                out = root / f"out-{command.name}"
                base = [command.name, str(db), "--out-dir", str(out), *command.argv]
                configs: list[tuple[str, Callable[[], object], int]] = [
                    ("job in a loop here (baseline)", partial(loop_baseline, command, db, root / "loop"), 1),
                    ("local pool, --jobs 1", partial(quiet_main, [*base, "--jobs", "1", "--force"]), 1),
                    ("local pool, --jobs 2", partial(quiet_main, [*base, "--jobs", "2", "--force"]), min(2, cpus)),
                    ("run again, every file skipped", partial(quiet_main, [*base, "--jobs", "2"]), 1),
                ]
                if cluster is not None:
                    address = cluster.scheduler_address
                    dask = partial(quiet_main, [*base, "--scheduler", address, "--force"])
                    configs.append(("Dask, 2 workers on 127.0.0.1", dask, 2))
                times: dict[str, list[float]] = {label: [] for label, _, _ in configs}
                for _ in range(args.repeats):  # each round runs every configuration back to back (a shared machine)
                    for label, fn, _ in configs:
                        times[label].append(seconds_of(fn))
                medians = {label: statistics.median(t) for label, t in times.items()}
                loop = medians[configs[0][0]]
                resume = medians.pop("run again, every file skipped")
                rows = [(label, medians[label], cores) for label, _, cores in configs if label in medians]
                print(f"{command.name}:", flush=True)
                for label, seconds, cores in rows:
                    rate = frames / seconds / cores
                    print(
                        f"  {label:<32s} {seconds:8.2f} s  {frames / seconds:9,.0f} frames/s  "
                        f"{rate:9,.0f} per core  {seconds / loop:5.2f}x the baseline"
                    )
                if cluster is None:
                    print("  Dask, 2 workers: not run (pip install -e '.[cluster]')")
                first = medians["local pool, --jobs 2"]
                print(
                    f"  run again, every file skipped    {resume:8.2f} s  {resume / first:5.3f}x the --jobs 2 run "
                    "(target < 0.5x)"
                )
                one = frames / rows[1][1]
                two = frames / rows[2][1]
                per_core = frames / rows[-1][1] / rows[-1][2]
                print(f"  projected, {DATABASE_FRAMES:,} frames:")
                print(f"    1 core   {hms(DATABASE_FRAMES / one):>9s}  (local pool, --jobs 1: {one:,.0f} frames/s)")
                print(f"    2 cores  {hms(DATABASE_FRAMES / two):>9s}  (local pool, --jobs 2: {two:,.0f} frames/s)")
                print(
                    f"    64 cores {hms(DATABASE_FRAMES / (64 * per_core)):>9s}  "
                    f"({rows[-1][0]}: {per_core:,.0f} frames/s per core, times 64; assumes linear scaling)\n",
                    flush=True,
                )
        finally:
            if cluster is not None:
                cluster.close(timeout=30)
    print(f"control at the end: {parallel_control():.2f}x")


if __name__ == "__main__":
    sys.exit(main_bench())
