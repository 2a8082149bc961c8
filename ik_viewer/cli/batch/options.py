"""How a batch runs, typed: :class:`BatchOptions`. The command line builds it once
(:func:`ik_viewer.cli.common.batch_run_options`, which checks the values); nothing in this package reads argparse."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .discovery import DEFAULT_GLOBS


@dataclass(frozen=True)
class BatchOptions:
    """The options that ``cli.build_parser`` gives every batch command, as the runner reads them.

    Attributes:
        out_dir: ``--out-dir``: the outputs' folder; they mirror the inputs' folders under it.
        globs: ``--glob``: the file names taken from input folders (``fnmatch`` patterns, any case).
        jobs: ``--jobs``: local processes asked for, at least 1 (:func:`~.executors.worker_count` caps them).
        scheduler: ``--scheduler``: the address of a Dask scheduler to run on, checked
            (:func:`~.scheduler.scheduler_address`); None to run locally.
        force: ``--force``: redo the files whose outputs are up to date.
        json: ``--json``: print each file's manifest line on stdout, not its summary.
    """

    out_dir: Path
    globs: tuple[str, ...] = DEFAULT_GLOBS
    jobs: int = 1
    scheduler: str | None = None
    force: bool = False
    json: bool = False
