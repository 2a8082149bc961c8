"""Batch jobs: one command over many motion files into ``--out-dir DIR``, here or on a Dask cluster.

The one runner of every command that writes motions (``clean-feet``, ``convert``,
``edit``). What it does, for each command alike:

* **Inputs** (:func:`find_inputs`): files and folders; folders are walked (sorted,
  hidden names and ``DIR`` itself left out) for the ``--glob`` patterns, ``*.amc``
  and ``*.bvh`` by default. An AMC's skeleton is the ``.asf`` among the inputs, else
  the one ``.asf`` beside it (:func:`skeleton_beside`).
* **Outputs** mirror the inputs' folders under ``DIR`` (a folder's files keep their
  paths relative to it, a file given by itself goes to ``DIR/NAME``); two inputs
  with one output, or an output that is an input, are refused before anything is
  written (:func:`check_plan`).
* **Resumable**: a file whose outputs exist, are newer than its inputs and were made
  with the same command and settings (its last line in the manifest says so) is
  skipped; ``--force`` redoes it (:func:`up_to_date`).
* **Manifest** ``DIR/manifest.jsonl`` (:class:`Manifest`): a line when a run starts
  (the command and its settings), one per file (input, output, status ``done``,
  ``skipped`` or ``error`` with its message, seconds, the command's report), and one
  when it ends or stops (Ctrl-C: what was left). ``--json`` prints the file lines.
* **Progress** on stderr (:class:`Progress`): a bar on a terminal, a line per 10 % otherwise.
* **Where**: a local process pool (``--jobs N``, :func:`worker_count`), or an existing
  Dask cluster (``--scheduler tcp://HOST:PORT``, imported only then; the workers
  name the files by the same paths).

A command plugs in with a :class:`Batch` (its name, its job, its settings, its
one-line summary) and :func:`run_batch`; its subparser gets the options from
``cli.build_parser``'s ``batch_options``. The job is a module-level function (so a
process pool and Dask can send it by name) that takes a :class:`Task` and returns
the command's ``--json`` fields, including ``"frames"``; a bad file raises
:class:`~ik_viewer.errors.IKViewerError` and fails alone.

Exit status: 0 when every file is done or skipped, 1 when some failed (stderr says
how many), 2 for a bad command line (nothing run).
"""

from __future__ import annotations

import argparse
import fnmatch
import hashlib
import json
import math
import os
import signal
import stat
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, TextIO

from ik_viewer.errors import IKViewerError

MANIFEST = "manifest.jsonl"
"""The manifest's name in ``--out-dir``."""

DEFAULT_GLOBS = ("*.amc", "*.bvh")
"""The files a folder is walked for, without ``--glob``."""

EXIT_FAILED = 1
"""The exit status of a batch in which some files failed (the others done or skipped)."""

POOL_TRIES = 3
"""How often a file is sent to the local pool when a worker process dies (its own or another's file)."""

CONNECT_SECONDS = 10.0
"""How long to wait for a Dask scheduler to answer."""


@dataclass(frozen=True)
class Task:
    """One file of a batch: what a job reads and writes (absolute paths).

    Attributes:
        motion: The motion file (``.amc``, or a ``.bvh`` that holds its own skeleton).
        skeleton: The ASF of an AMC; ``None`` for a BVH file.
        outputs: The files the job writes, the motion's first (convert to ASF/AMC
            writes an ``.asf`` and its ``.amc``).
        settings: The command's settings (JSON values), as the manifest records them.
    """

    motion: str
    skeleton: str | None
    outputs: tuple[str, ...]
    settings: Mapping[str, Any]

    @property
    def out(self) -> str:
        """The first output."""
        return self.outputs[0]


Job = Callable[[Task], dict[str, Any]]
"""A command's per-file job: a module-level function, the task in, its ``--json`` fields out."""


def _same(path: Path) -> tuple[Path, ...]:
    return (path,)


@dataclass(frozen=True)
class Batch:
    """A command as the runner runs it.

    Attributes:
        command: Its name (``"clean-feet"``), in the manifest and the messages.
        job: The per-file job (see :data:`Job`).
        settings: The command's options that shape its outputs, JSON values; recorded
            in the manifest, and a change of any redoes every file.
        summary: One line of a done file's report, printed without ``--json``.
        outputs: The files written for an input mirrored to ``DIR/REL``: by default that
            path itself (a motion keeps its name and format); ``convert`` changes the suffix.
        reads: Files that every job reads besides its own input (a target skeleton): they
            count as inputs (newer ones redo every file; none may be an output).
    """

    command: str
    job: Job
    settings: Mapping[str, Any]
    summary: Callable[[dict[str, Any]], str]
    outputs: Callable[[Path], tuple[Path, ...]] = _same
    reads: tuple[str, ...] = ()


# ---- inputs ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Found:
    """A motion file found among the inputs, and where its outputs go.

    Attributes:
        motion: Its path, as given or as found in a given folder.
        rel: Its path under ``--out-dir``: relative to the folder it was found in, or its name.
    """

    motion: Path
    rel: Path


def _matches(name: str, patterns: Sequence[str]) -> bool:
    low = name.lower()
    return any(fnmatch.fnmatchcase(low, p.lower()) for p in patterns)


def _walk(folder: Path, patterns: Sequence[str], skip: Path | None) -> list[Found]:
    """The files under ``folder`` whose names match ``patterns`` (any case), sorted; hidden names
    and the folder ``skip`` (the outputs') left out."""
    found: list[Found] = []
    skip_id = _identity(skip) if skip is not None else None
    for top, dirs, files in os.walk(folder):
        kept = []
        for d in sorted(dirs):
            if d.startswith("."):
                continue
            if skip_id is not None and _identity(Path(top, d)) == skip_id:
                continue
            kept.append(d)
        dirs[:] = kept
        for name in sorted(files):
            if not name.startswith(".") and _matches(name, patterns):
                path = Path(top, name)
                found.append(Found(path, path.relative_to(folder)))
    return found


def _identity(path: Path) -> tuple[int, int] | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_dev, st.st_ino


def _is_skeleton(path: Path) -> bool:
    return path.suffix.lower() == ".asf"


def find_inputs(
    inputs: Sequence[str], patterns: Sequence[str] = DEFAULT_GLOBS, out_dir: Path | None = None
) -> tuple[Path | None, list[Found]]:
    """The named skeleton and the motion files of a batch's inputs.

    Args:
        inputs: Files and folders as given. An ``.asf`` file is the skeleton of every
            AMC (at most one); any other file is a motion (a ``.bvh`` holds its own
            skeleton); a folder is walked for ``patterns``.
        patterns: ``fnmatch`` patterns of file names (any case).
        out_dir: The outputs' folder, left out of every walk.

    Returns:
        The named skeleton (or None) and the motions, in the order given, each file once.

    Raises:
        IKViewerError: Two skeletons, or no motion file at all.
    """
    skeleton: Path | None = None
    found: list[Found] = []
    for text in inputs:
        path = Path(text)
        if path.is_dir():
            found += _walk(path, patterns, out_dir)
        elif _is_skeleton(path):
            if skeleton is not None:
                raise IKViewerError(
                    f"{skeleton} and {path}: two skeletons; name one .asf (or none: each beside its .amc)"
                )
            skeleton = path
        else:
            found.append(Found(path, Path(path.name)))
    seen: set[str] = set()
    unique = []
    for f in found:  # a file given and also found in a given folder is one file
        key = os.path.normcase(os.path.realpath(f.motion))
        if key not in seen:
            seen.add(key)
            unique.append(f)
    if not unique:
        where = ", ".join(inputs)
        raise IKViewerError(f"no motion files in {where} (looked for {' '.join(patterns)}; see --glob)")
    return skeleton, unique


def skeleton_beside(motion: Path, asfs: Callable[[Path], list[Path]] | None = None) -> Path:
    """The ``.asf`` beside an AMC: the one in its folder, or with several, the one named as
    the AMC's name up to its first ``_`` (CMU: ``07.asf`` for ``07_05.amc``).

    Raises:
        IKViewerError: None there, or several and none named so.
    """
    folder = motion.parent
    candidates = asfs(folder) if asfs is not None else _asfs_in(folder)
    if len(candidates) == 1:
        return candidates[0]
    if not candidates:
        raise IKViewerError(f"{motion}: no .asf beside it; name the skeleton (an .asf among the inputs)")
    stem = motion.stem.split("_")[0].lower()
    named = [c for c in candidates if c.stem.lower() == stem]
    if len(named) == 1:
        return named[0]
    names = ", ".join(c.name for c in candidates)
    raise IKViewerError(f"{motion}: {len(candidates)} .asf files beside it ({names}); name the skeleton")


def _asfs_in(folder: Path) -> list[Path]:
    try:
        names = sorted(os.listdir(folder or "."))
    except OSError:
        return []
    return [folder / n for n in names if n.lower().endswith(".asf") and not n.startswith(".")]


# ---- the plan -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Planned:
    """A file of the batch: its task, or why it cannot run (no skeleton found)."""

    task: Task
    problem: str | None = None


def _absolute(path: Path | str) -> str:
    return os.path.abspath(os.fspath(path))


def plan(batch: Batch, named: Path | None, found: Sequence[Found], out_dir: Path) -> list[Planned]:
    """Each found motion's task: its skeleton (named, or beside it) and its outputs under ``out_dir``."""
    cache: dict[Path, list[Path]] = {}

    def asfs(folder: Path) -> list[Path]:
        if folder not in cache:
            cache[folder] = _asfs_in(folder)
        return cache[folder]

    out: list[Planned] = []
    for f in found:
        outputs = tuple(_absolute(p) for p in batch.outputs(out_dir / f.rel))
        skeleton: str | None = None
        problem = None
        if f.motion.suffix.lower() != ".bvh":
            if named is not None:
                skeleton = _absolute(named)
            else:
                try:
                    skeleton = _absolute(skeleton_beside(Path(_absolute(f.motion)), asfs))
                except IKViewerError as e:
                    problem = str(e)
        out.append(Planned(Task(_absolute(f.motion), skeleton, outputs, batch.settings), problem))
    return out


def check_plan(planned: Sequence[Planned], reads: Sequence[str], manifest: Path) -> None:
    """Refuse, before anything is written, two inputs with one output and an output that is an input.

    Linear in the files (a set of each input's device and inode, and of its resolved path).

    Raises:
        IKViewerError: Naming the files.
    """
    by_id: dict[tuple[int, int], str] = {}
    by_path: dict[str, str] = {}

    def key(path: str) -> str:
        return os.path.normcase(os.path.realpath(path))

    for name in [*(p.task.motion for p in planned), *(p.task.skeleton for p in planned), *reads]:
        if name is None:
            continue
        ident = _identity(Path(name))
        if ident is not None:
            by_id.setdefault(ident, name)
        by_path.setdefault(key(name), name)
    if key(str(manifest)) in by_path:
        raise IKViewerError(f"{manifest}: is an input; the batch's manifest goes there (choose another --out-dir)")
    written: dict[str, str] = {key(str(manifest)): "the manifest"}
    for p in planned:
        for out in p.task.outputs:
            k = key(out)
            ident = _identity(Path(out))
            source = by_id.get(ident) if ident is not None else None
            source = source or by_path.get(k)
            if source is not None:
                raise IKViewerError(
                    f"{out}: is the input {source}; refusing to overwrite an input (choose another name)"
                )
            other = written.setdefault(k, p.task.motion)
            if other != p.task.motion:
                raise IKViewerError(
                    f"{other} and {p.task.motion} would both be written to {out}; "
                    "give the motions different names (nothing was written)"
                )


# ---- the manifest ---------------------------------------------------------------------------


def settings_digest(batch: Batch) -> str:
    """What a file's manifest line says it was made with: the command, its settings and shared reads."""
    text = json.dumps(
        {"command": batch.command, "settings": batch.settings, "reads": [_absolute(r) for r in batch.reads]},
        sort_keys=True,
    )
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


class Manifest:
    """``DIR/manifest.jsonl``: a log of JSON lines, appended one line at a time and flushed.

    Lines with an ``"input"`` are files; ``"run"`` starts a run, ``"finished"`` or
    ``"stopped"`` ends one. A line cut short (a killed process) is ignored when read,
    and the next run starts on a line of its own.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self._file: TextIO | None = None

    def last_lines(self) -> dict[str, dict[str, Any]]:
        """Each output's last file line, by the output's absolute path."""
        last: dict[str, dict[str, Any]] = {}
        try:
            f = open(self.path, encoding="utf-8", errors="replace")
        except FileNotFoundError:
            return last
        except OSError as e:
            raise IKViewerError(f"cannot read {self.path}: {e.strerror or e}") from None
        with f:
            for line in f:
                try:
                    obj = json.loads(line)
                except ValueError:
                    continue
                if isinstance(obj, dict) and isinstance(obj.get("output"), str):
                    last[obj["output"]] = obj
        return last

    def open(self) -> None:
        """Open for appending (the file is created with the umask's mode)."""
        try:
            self._file = open(self.path, "a+", encoding="utf-8")
            self._file.seek(0, os.SEEK_END)
            if self._file.tell() > 0:  # a line cut short by a killed run: start a new one
                self._file.seek(self._file.tell() - 1)
                if self._file.read(1) != "\n":
                    self._file.write("\n")
        except OSError as e:
            raise IKViewerError(f"cannot write {self.path}: {e.strerror or e}") from None

    def write(self, obj: Mapping[str, Any]) -> str:
        """Append one line and flush it; the line (a report with a non-finite number is left out, and the
        line says so: JSON has no such numbers)."""
        assert self._file is not None
        try:
            text = json.dumps(obj, allow_nan=False)
        except ValueError:
            text = json.dumps({**obj, "report": None, "note": "the report held a non-finite number"}, allow_nan=False)
        try:
            self._file.write(text + "\n")
            self._file.flush()
        except OSError as e:
            raise IKViewerError(f"cannot write {self.path}: {e.strerror or e}") from None
        return text

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def _mtime(path: str) -> int | None:
    """A regular file's modification time (ns), else None."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_mtime_ns if stat.S_ISREG(st.st_mode) else None


def up_to_date(task: Task, last: Mapping[str, Any] | None, digest: str, reads: Sequence[str]) -> bool:
    """True when ``task``'s outputs need not be made again.

    Every output exists and is no older than every input (the motion, its skeleton,
    ``reads``), and its last manifest line is ``done`` or ``skipped`` from the same
    input and skeleton with the same settings. Outputs are written atomically, so one
    that exists is whole.
    """
    if last is None or last.get("status") not in ("done", "skipped") or last.get("settings") != digest:
        return False
    if last.get("input") != task.motion or last.get("skeleton") != task.skeleton:
        return False
    made = [_mtime(o) for o in task.outputs]
    if any(m is None for m in made):
        return False
    sources = [_mtime(s) for s in (task.motion, task.skeleton, *reads) if s is not None]
    if any(s is None for s in sources):
        return False
    return min(m for m in made if m is not None) >= max(s for s in sources if s is not None)


# ---- running one file -----------------------------------------------------------------------


def run_task(job: Job, task: Task) -> dict[str, Any]:
    """Run one job where it is sent (a pool process, a Dask worker): ``{"status": "done", "report",
    "seconds"}``, or ``{"status": "error", "error": one line}`` for a bad file (never raised, so one
    file never stops the others)."""
    t0 = time.perf_counter()
    try:
        report = job(task)
    except IKViewerError as e:
        return {"status": "error", "error": str(e), "seconds": time.perf_counter() - t0}
    except Exception as e:  # a bug shows on its file's line, the others go on
        return {"status": "error", "error": f"{type(e).__name__}: {e}", "seconds": time.perf_counter() - t0}
    return {"status": "done", "report": report, "seconds": time.perf_counter() - t0}


def _failed(message: str) -> dict[str, Any]:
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


def _ignore_interrupts() -> None:
    """A pool process's start: Ctrl-C is the parent's to handle (it lets the running files finish)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_pool(job: Job, tasks: Sequence[Task], workers: int, record: Record) -> None:
    """Run the tasks in a pool of ``workers`` processes; each result recorded as it arrives.

    A worker process that dies breaks the pool: the files not finished are sent to a new
    one, each up to :data:`POOL_TRIES` times. On Ctrl-C (the pool's processes ignore it),
    files not started are dropped, the ones being written finish and are recorded, and
    it is raised again.

    Raises:
        IKViewerError: The pool could not start its processes.
    """
    tries = dict.fromkeys(range(len(tasks)), 0)
    todo = list(range(len(tasks)))
    while todo:
        try:
            pool = ProcessPoolExecutor(max_workers=workers, initializer=_ignore_interrupts)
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
                        outcome = _failed(f"a worker process died while on it ({POOL_TRIES} times)")
                    record(tasks[i], outcome)
        except KeyboardInterrupt:  # the files being written finish; the others are not started
            for f in futures:
                f.cancel()
            running = [f for f in pending if not f.cancelled()]
            if running:
                print(f"stopping: {len(running)} files being written finish first", file=sys.stderr, flush=True)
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
        IKViewerError: Dask is not installed, or no scheduler answers at ``address``.
    """
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise IKViewerError("--scheduler needs Dask: pip install 'ik-viewer[cluster]'") from None
    try:
        client = Client(address, timeout=CONNECT_SECONDS, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as e:
        raise IKViewerError(f"cannot reach the Dask scheduler at {address}: {e}") from None
    try:
        stamp = f"{os.getpid()}-{time.time_ns()}"
        keys = [f"{name}-{stamp}-{i}-{Path(t.motion).name}" for i, t in enumerate(tasks)]
        futures = client.map(run_task, [job] * len(tasks), tasks, key=keys, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for f in as_completed(futures, loop=client.loop):
                i = index[f.key]
                try:
                    outcome = f.result()
                except Exception as e:  # KilledWorker: the file took its workers down too often
                    outcome = _failed(f"on the cluster: {type(e).__name__}: {e}")
                record(tasks[i], outcome)
                f.release()
        except KeyboardInterrupt:
            client.cancel(futures)
            raise
    finally:
        client.close()


# ---- progress -------------------------------------------------------------------------------


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    h, rest = divmod(s, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60}:{rest % 60:02d}"


@dataclass
class Progress:
    """Files done, failed and skipped, frames per second and time left, on ``stream``.

    On a terminal, one line redrawn in place (at most 10 times a second); otherwise a
    line each time another 10 % of the files is through. Time left is reckoned from the
    input bytes still to read at the rate so far.
    """

    command: str
    total: int
    total_bytes: int
    stream: TextIO
    tty: bool
    done: int = 0
    failed: int = 0
    skipped: int = 0
    frames: int = 0
    read_bytes: int = 0
    started: float = field(default_factory=time.perf_counter)
    _tenths: int = 0
    _drawn: float = 0.0
    _shown: bool = False

    def add(self, status: str, frames: int = 0, nbytes: int = 0) -> None:
        """One more file through."""
        if status == "done":
            self.done += 1
        elif status == "skipped":
            self.skipped += 1
        else:
            self.failed += 1
        if status != "skipped":
            self.frames += frames
            self.read_bytes += nbytes
        self._show()

    def line(self) -> str:
        """The progress as one line."""
        through = self.done + self.failed + self.skipped
        pct = 100.0 * through / self.total if self.total else 100.0
        elapsed = time.perf_counter() - self.started
        rate = self.frames / elapsed if elapsed > 0 else 0.0
        text = (
            f"{self.command}: {pct:3.0f}% {through}/{self.total} files "
            f"({self.done} done, {self.failed} failed, {self.skipped} skipped), {rate:,.0f} frames/s"
        )
        left = self.total_bytes - self.read_bytes
        if through < self.total and self.read_bytes > 0 and left > 0:
            text += f", {_clock(elapsed * left / self.read_bytes)} left"
        elif through < self.total:
            text += ", time left unknown"
        else:
            text += f", {_clock(elapsed)}"
        return text

    def _show(self, force: bool = False) -> None:
        through = self.done + self.failed + self.skipped
        if self.tty:
            now = time.perf_counter()
            if force or through == self.total or now - self._drawn >= 0.1:
                self._drawn = now
                self._draw()
            return
        tenths = math.floor(10 * through / self.total) if self.total else 10
        if tenths > self._tenths:
            self._tenths = tenths
            print(self.line(), file=self.stream, flush=True)

    def _draw(self) -> None:
        through = self.done + self.failed + self.skipped
        width = 20
        filled = int(width * through / self.total) if self.total else width
        bar = "#" * filled + "-" * (width - filled)
        text = self.line().replace(f"{self.command}: ", f"{self.command}: [{bar}] ", 1)
        columns = _columns(self.stream)
        self.stream.write("\r" + text[: columns - 1] + "\x1b[K")
        self.stream.flush()
        self._shown = True

    def say(self, text: str) -> None:
        """Print a line (an error) without breaking the bar."""
        if self.tty and self._shown:
            self.stream.write("\r\x1b[K")
        print(text, file=self.stream, flush=True)
        if self.tty and self._shown:
            self._draw()

    def close(self) -> None:
        """End the bar's line."""
        if self.tty and self._shown:
            self._draw()
            self.stream.write("\n")
            self.stream.flush()
            self._shown = False


def _columns(stream: TextIO) -> int:
    try:
        return os.get_terminal_size(stream.fileno()).columns
    except (OSError, ValueError, AttributeError):
        return 100


def refuse_batch_options(args: argparse.Namespace) -> None:
    """For one file (no ``--out-dir``): the options that only a batch reads are a mistake, not ignored.

    Raises:
        IKViewerError: ``--glob``, ``--scheduler`` or ``--force`` without ``--out-dir``.
    """
    given = [
        flag
        for flag, value in (("--glob", args.glob), ("--scheduler", args.scheduler), ("--force", args.force))
        if value
    ]
    if given:
        raise IKViewerError(f"{' and '.join(given)} go with --out-dir DIR (many files)")


# ---- the run --------------------------------------------------------------------------------


def _size(path: str) -> int:
    try:
        return os.stat(path).st_size
    except OSError:
        return 0


def _remove_leftovers(outputs: Iterable[str]) -> None:
    """Remove the hidden temporary files (``.NAME.tmp-XXXXXXXX``, :mod:`ik_viewer.formats._files`)
    that a killed worker left beside the given finished outputs; one listing per folder."""
    by_folder: dict[str, set[str]] = {}
    for out in outputs:
        folder, name = os.path.split(out)
        by_folder.setdefault(folder, set()).add(name)
    for folder, names in by_folder.items():
        try:
            entries = os.listdir(folder)
        except OSError:
            continue
        for entry in entries:
            if entry.startswith(".") and ".tmp-" in entry and entry[1 : entry.rfind(".tmp-")] in names:
                try:
                    os.unlink(os.path.join(folder, entry))
                except OSError:
                    pass


def _line(task: Task, digest: str, outcome: Mapping[str, Any]) -> dict[str, Any]:
    """A file's manifest line."""
    line: dict[str, Any] = {"input": task.motion, "skeleton": task.skeleton, "output": task.out}
    if len(task.outputs) > 1:
        line["outputs"] = list(task.outputs)
    line["status"] = outcome["status"]
    if outcome["status"] == "error":
        line["error"] = outcome["error"]
    line["seconds"] = round(float(outcome.get("seconds", 0.0)), 6)
    line["settings"] = digest
    if outcome.get("report") is not None:
        line["report"] = outcome["report"]
    return line


def _frames(outcome: Mapping[str, Any]) -> int:
    report = outcome.get("report")
    frames = report.get("frames", 0) if isinstance(report, Mapping) else 0
    return frames if isinstance(frames, int) else 0


def run_batch(args: argparse.Namespace, batch: Batch, inputs: Sequence[str]) -> int:
    """Run ``batch`` over ``inputs`` (files and folders) into ``args.out_dir``.

    ``args`` has the options that ``cli.build_parser`` gives every batch command
    (``batch_options``): ``out_dir``, ``glob``, ``jobs``, ``scheduler``, ``force``, ``json``.

    Returns:
        0 when every file is done or skipped, :data:`EXIT_FAILED` when some failed.

    Raises:
        IKViewerError: A bad command line or inputs (before anything is written),
            or a pool or a cluster that cannot be had.
        KeyboardInterrupt: Ctrl-C, once the manifest says where it stopped.
    """
    if getattr(args, "out", None):
        raise IKViewerError("--out is for one motion; with --out-dir each output is named after its input")
    if args.jobs < 1:
        raise IKViewerError(f"--jobs must be >= 1, got {args.jobs}")
    out_dir = Path(args.out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise IKViewerError(f"--out-dir {out_dir}: is not a folder")
    named, found = find_inputs(inputs, args.glob or DEFAULT_GLOBS, out_dir if out_dir.exists() else None)
    planned = plan(batch, named, found, out_dir)
    manifest = Manifest(out_dir / MANIFEST)
    check_plan(planned, batch.reads, manifest.path)
    try:
        for folder in sorted({os.path.dirname(o) for p in planned for o in p.task.outputs}):
            os.makedirs(folder, exist_ok=True)
    except OSError as e:
        raise IKViewerError(f"cannot create {e.filename}: {e.strerror or e}") from None

    digest = settings_digest(batch)
    reads = [_absolute(r) for r in batch.reads]
    last = {} if args.force else manifest.last_lines()
    skipped, todo, broken = [], [], []
    for p in planned:
        if p.problem is not None:
            broken.append(p)
        elif up_to_date(p.task, last.get(p.task.out), digest, reads):
            skipped.append(p.task)
        else:
            todo.append(p.task)
    where = args.scheduler or "local"
    workers = worker_count(args.jobs, len(todo)) if not args.scheduler else None
    progress = Progress(
        batch.command, len(planned), sum(_size(t.motion) for t in todo), sys.stderr, sys.stderr.isatty()
    )
    finished: list[str] = []  # the outputs done in this run
    recorded: set[str] = set()  # the outputs with a line in this run, whatever its status
    status = {"failed": 0}

    def record(task: Task, outcome: Mapping[str, Any]) -> None:
        text = manifest.write(_line(task, digest, outcome))
        recorded.add(task.out)
        if args.json:
            print(text, flush=True)
        if outcome["status"] == "error":
            status["failed"] += 1
            message = str(outcome["error"])
            progress.say(f"error: {message}" if task.motion in message else f"error: {task.motion}: {message}")
        elif outcome["status"] == "done":
            finished.append(task.out)
            if not args.json:
                print(batch.summary(outcome["report"]), flush=True)
        elif not args.json:
            print(f"{task.motion}: up to date; kept {task.out}", flush=True)
        progress.add(outcome["status"], _frames(outcome), _size(task.motion))

    manifest.open()
    try:
        manifest.write(
            {
                "run": batch.command,
                "started": _now(),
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
            record(p.task, _failed(p.problem or ""))
        for task in skipped:
            previous = last[task.out]
            record(task, {"status": "skipped", "seconds": 0.0, "report": previous.get("report")})
        t0 = time.perf_counter()
        try:
            if not todo:
                pass
            elif args.scheduler:
                run_dask(batch.job, todo, args.scheduler, record, name=batch.command)
            elif workers == 1:
                run_here(batch.job, todo, record)
            else:
                assert workers is not None
                run_pool(batch.job, todo, workers, record)
        except (KeyboardInterrupt, IKViewerError) as e:
            _remove_leftovers(finished)
            progress.close()
            left = [t.motion for t in todo if t.out not in recorded]
            manifest.write(
                {
                    "stopped": _now(),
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
        _remove_leftovers(finished)
        progress.close()
        seconds = time.perf_counter() - t0
        manifest.write(
            {
                "finished": _now(),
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
