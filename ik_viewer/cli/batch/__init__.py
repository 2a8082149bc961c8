"""Batch jobs: one command over many motion files into ``--out-dir DIR``, here or on a Dask cluster.

The one runner of every command that writes motions (``clean-feet``, ``convert``, ``edit``, ``retarget``).
A command plugs in with a :class:`~.task.Batch` (its name, its job, its settings, its one-line summary) and
:func:`~.run.run_batch`, driven by a :class:`~.options.BatchOptions` that the command line builds once from
its namespace (:func:`ik_viewer.cli.common.batch_run_options`); nothing in this package reads argparse. Its
subparser gets the options from ``cli.build_parser``'s ``batch_options``. The job is a module-level function
(so a process pool and Dask can send it by name) that takes a :class:`~.task.Task` and returns the command's
``--json`` fields, including ``"frames"``; a bad file raises :class:`~ik_viewer.errors.IKViewerError` and
fails alone. What it does, for each command alike, module by module:

* :mod:`~.discovery`, **inputs**: files and folders; folders are walked (sorted, hidden names and ``DIR``
  itself left out) for the ``--glob`` patterns, ``*.amc`` and ``*.bvh`` by default. An AMC's skeleton is the
  ``.asf`` among the inputs, else the one ``.asf`` beside it.
* :mod:`~.plan`, **outputs** mirror the inputs' folders under ``DIR`` (a folder's files keep their paths
  relative to it, a file given by itself goes to ``DIR/NAME``); two inputs with one output, or an output that
  is an input, are refused before anything is written.
* :mod:`~.lock`, **one run at a time** in ``DIR``: a run holds ``DIR/.ik-viewer.lock``; a second one refuses,
  naming the first's PID.
* :mod:`~.manifest`, **resumable**: ``DIR/manifest.jsonl`` has a line when a run starts (the command and its
  settings), one per file (input, output, status ``done``, ``skipped`` or ``error`` with its message, seconds,
  the command's report, each input's SHA-256), and one when it ends or stops (Ctrl-C: what was left). A file
  whose outputs exist, are newer than its inputs, were made with the same command and settings and from
  inputs of the same content is skipped; ``--force`` redoes it. ``--json`` prints the file lines.
* :mod:`~.executors`, **where**: here, a local process pool (``--jobs N``), or an existing Dask cluster
  (``--scheduler tcp://HOST:PORT``, imported only then and :mod:`~.scheduler` probed first; the workers name
  the files by the same paths).
* :mod:`~.progress` on stderr: a bar on a terminal, a line per 10 % otherwise.
* :mod:`~.run`, the run itself. Exit status: 0 when every file is done or skipped, 1 when some failed (stderr
  says how many), 2 for a bad command line (nothing run).
"""

from .discovery import DEFAULT_GLOBS, Found, find_inputs, skeleton_beside
from .executors import worker_count
from .manifest import MANIFEST
from .options import BatchOptions
from .plan import Planned, check_plan, plan
from .run import EXIT_FAILED, run_batch
from .task import Batch, Job, Task

__all__ = [
    "DEFAULT_GLOBS",
    "EXIT_FAILED",
    "MANIFEST",
    "Batch",
    "BatchOptions",
    "Found",
    "Job",
    "Planned",
    "Task",
    "check_plan",
    "find_inputs",
    "plan",
    "run_batch",
    "skeleton_beside",
    "worker_count",
]
