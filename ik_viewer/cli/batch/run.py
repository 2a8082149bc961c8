"""The run of a batch, :func:`run_batch`: inputs found, the plan checked, the out-dir locked, the files to do
chosen from the manifest, handed to an executor, each outcome recorded, printed and counted."""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from ik_viewer.errors import IKViewerError
from ik_viewer.files import remove_leftovers
from ik_viewer.model.skeleton import check_fps

from . import executors
from .discovery import find_inputs
from .lock import OutDirLock
from .manifest import MANIFEST, Fingerprint, Manifest, file_line, fingerprints, settings_digest, timestamp, up_to_date
from .options import BatchOptions
from .paths import absolute, size
from .plan import Planned, check_plan, plan
from .progress import Progress
from .task import Batch, Task

EXIT_FAILED = 1
"""The exit status of a batch in which some files failed (the others done or skipped)."""


def _frames(outcome: Mapping[str, Any]) -> int:
    report = outcome.get("report")
    frames = report.get("frames", 0) if isinstance(report, Mapping) else 0
    return frames if isinstance(frames, int) else 0


def run_batch(options: BatchOptions, batch: Batch, inputs: Sequence[str]) -> int:
    """Run ``batch`` over ``inputs`` (files and folders) into ``options.out_dir``.

    Returns:
        0 when every file is done or skipped, :data:`EXIT_FAILED` when some failed.

    Raises:
        IKViewerError: Bad inputs or outputs (before anything is written), another run
            in the out-dir, or a pool or a cluster that cannot be had.
        KeyboardInterrupt: Ctrl-C, once the manifest says where it stopped.
    """
    if batch.settings.get("fps") is not None:  # a setting every file shares is refused once, before the run
        check_fps(batch.settings["fps"])
    out_dir = options.out_dir
    if out_dir.exists() and not out_dir.is_dir():
        raise IKViewerError(f"--out-dir {out_dir}: is not a folder")
    named, found = find_inputs(inputs, options.globs, out_dir if out_dir.exists() else None)
    planned = plan(batch, named, found, out_dir)
    manifest = Manifest(out_dir / MANIFEST)
    check_plan(planned, batch.reads, manifest.path)
    manifest.check()
    _make_folders([str(out_dir)])
    with OutDirLock(out_dir):  # a second run into DIR refuses here, before it writes anything
        _make_folders(sorted({os.path.dirname(o) for p in planned for o in p.task.outputs}))
        return _run_locked(options, batch, planned, manifest)


def _make_folders(folders: Iterable[str]) -> None:
    try:
        for folder in folders:
            os.makedirs(folder, exist_ok=True)
    except OSError as e:
        raise IKViewerError(f"cannot create {e.filename}: {e.strerror or e}") from None


def _run_locked(options: BatchOptions, batch: Batch, planned: Sequence[Planned], manifest: Manifest) -> int:
    """:func:`run_batch` once it holds the out-dir's lock: which files to do, the run, the manifest."""
    scheduler = options.scheduler
    digest = settings_digest(batch)
    reads = [absolute(r) for r in batch.reads]
    read_prints = fingerprints(reads)
    last = {} if options.force else manifest.last_lines()
    skipped: list[tuple[Task, dict[str, Fingerprint]]] = []
    todo: list[Task] = []
    broken: list[Planned] = []
    for p in planned:
        if p.problem is not None:
            broken.append(p)
        elif (now := up_to_date(p.task, last.get(p.task.out), digest, reads)) is not None:
            skipped.append((p.task, now))
        else:
            todo.append(p.task)
    if batch.check_outputs is not None:
        batch.check_outputs([o for t in todo for o in t.outputs], options.force)
    where = scheduler or "local"
    workers = executors.worker_count(options.jobs, len(todo)) if scheduler is None else None
    progress = Progress(batch.command, len(planned), sum(size(t.motion) for t in todo), sys.stderr, sys.stderr.isatty())
    finished: list[str] = []  # the outputs done in this run
    recorded: set[str] = set()  # the outputs with a line in this run, whatever its status
    status = {"failed": 0}

    def record(task: Task, outcome: Mapping[str, Any]) -> None:
        text = manifest.write(file_line(task, digest, outcome, read_prints))
        recorded.add(task.out)
        if options.json:
            progress.say(text, sys.stdout)
        if outcome["status"] == "error":
            status["failed"] += 1
            message = str(outcome["error"])
            progress.say(f"error: {message}" if task.motion in message else f"error: {task.motion}: {message}")
        elif outcome["status"] == "done":
            finished.append(task.out)
            if not options.json:
                progress.say(batch.summary(outcome["report"]), sys.stdout)
        elif not options.json:
            progress.say(f"{task.motion}: up to date; kept {task.out}", sys.stdout)
        progress.add(outcome["status"], _frames(outcome), size(task.motion))

    manifest.open()
    try:
        manifest.write(
            {
                "run": batch.command,
                "started": timestamp(),
                "settings": batch.settings,
                "digest": digest,
                "reads": reads,
                "files": len(planned),
                "to_do": len(todo),
                "where": where,
                "workers": workers,
            }
        )
        for p in broken:
            record(p.task, executors.failed(p.problem or ""))
        for task, now in skipped:
            previous = last[task.out]
            sources = {name: found.as_json() for name, found in now.items()}
            record(task, {"status": "skipped", "seconds": 0.0, "report": previous.get("report"), "sources": sources})
        t0 = time.perf_counter()
        try:
            if todo:  # a run again that skips every file hands nothing out (and never reaches for a cluster)
                if scheduler is not None:
                    executors.run_dask(batch.job, todo, scheduler, record, name=batch.command)
                elif workers == 1:
                    executors.run_here(batch.job, todo, record)
                else:
                    assert workers is not None
                    executors.run_pool(batch.job, todo, workers, record, say=progress.say)
        except (KeyboardInterrupt, IKViewerError) as e:
            remove_leftovers(finished)
            progress.close()
            left = [t.motion for t in todo if t.out not in recorded]
            manifest.write(
                {
                    "stopped": timestamp(),
                    "why": str(e) if isinstance(e, IKViewerError) else "interrupted (Ctrl-C)",
                    "done": progress.done,
                    "failed": progress.failed,
                    "skipped": progress.skipped,
                    "not_finished": left,
                }
            )
            if isinstance(e, KeyboardInterrupt):
                print(
                    f"{batch.command}: stopped; {progress.done} done, {len(left)} not finished "
                    f"(a run again goes on from there); manifest {manifest.path}",
                    file=sys.stderr,
                )
            raise
        remove_leftovers(finished)
        progress.close()
        seconds = time.perf_counter() - t0
        manifest.write(
            {
                "finished": timestamp(),
                "done": progress.done,
                "failed": progress.failed,
                "skipped": progress.skipped,
                "seconds": round(seconds, 3),
                "frames": progress.frames,
            }
        )
    finally:
        manifest.close()
    print(
        f"{batch.command}: {len(planned)} files: {progress.done} done, {progress.skipped} skipped, "
        f"{progress.failed} failed; manifest {manifest.path}",
        file=sys.stderr,
    )
    return EXIT_FAILED if status["failed"] else 0
