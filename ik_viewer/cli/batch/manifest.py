"""``DIR/manifest.jsonl``, what resuming reads from it, and the inputs' content hashes it records.

* :class:`Manifest`: the log, a JSON line appended and flushed at a time: a line when a run starts, one per
  file (:func:`file_line`), one when it ends or stops. A line cut short (a killed run) is ignored when read.
* :func:`up_to_date`: whether a file's outputs need not be made again (its last line, the outputs' times,
  the command's :func:`settings_digest`, its inputs' content).
* :class:`Fingerprint`: an input's size, times, inode and SHA-256 (read in 1 MB blocks), as a file line's
  ``sources`` records it (:func:`fingerprints`); :func:`current` tells whether a file is still what was
  recorded, hashing it again only when its size, times or inode differ (a ``cp -p`` or ``touch -r`` that
  restored an old mtime changes its ctime, which no user can set).
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, TextIO

from ik_viewer.errors import IKViewerError
from ik_viewer.files import not_regular

from .paths import absolute
from .task import Batch, Task

MANIFEST = "manifest.jsonl"
"""The manifest's name in ``--out-dir``."""

BLOCK = 1 << 20
"""Bytes read at a time when hashing an input."""


def settings_digest(batch: Batch) -> str:
    """What a file's manifest line says it was made with: the command, its settings and shared reads."""
    text = json.dumps(
        {"command": batch.command, "settings": batch.settings, "reads": [absolute(r) for r in batch.reads]},
        sort_keys=True,
    )
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def timestamp() -> str:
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

    def check(self) -> None:
        """Refuse a manifest that is there and is not a regular file (a FIFO would block the run).

        Raises:
            IKViewerError: Saying what it is.
        """
        try:
            st = os.stat(self.path)
        except FileNotFoundError:
            return
        except OSError as e:
            raise IKViewerError(f"cannot read {self.path}: {e.strerror or e}") from None
        self._refuse(not_regular(st))

    def _refuse(self, why: str | None) -> None:
        if why is not None:
            raise IKViewerError(f"{self.path}: is {why}; the batch's manifest goes there (remove it)")

    def last_lines(self) -> dict[str, dict[str, Any]]:
        """Each output's last file line, by the output's absolute path."""
        last: dict[str, dict[str, Any]] = {}
        try:
            fd = os.open(self.path, os.O_RDONLY | os.O_NONBLOCK)
        except FileNotFoundError:
            return last
        except OSError as e:
            raise IKViewerError(f"cannot read {self.path}: {e.strerror or e}") from None
        with open(fd, encoding="utf-8", errors="replace") as f:
            self._refuse(not_regular(os.fstat(fd)))
            for line in f:
                try:
                    obj = json.loads(line)
                except ValueError:
                    continue
                if isinstance(obj, dict) and isinstance(obj.get("output"), str):
                    last[obj["output"]] = obj
        return last

    def open(self) -> None:
        """Open for appending (the file is created with the umask's mode; a FIFO is refused, not waited on)."""
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_APPEND | os.O_CREAT | os.O_NONBLOCK, 0o666)
            f = open(fd, "a+", encoding="utf-8")
            why = not_regular(os.fstat(fd))
            if why is not None:
                f.close()
                self._refuse(why)
            self._file = f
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


def up_to_date(
    task: Task, last: Mapping[str, Any] | None, digest: str, reads: Sequence[str]
) -> dict[str, Fingerprint] | None:
    """The inputs' fingerprints now when ``task``'s outputs need not be made again, else None.

    Every output exists and is no older than every input (the motion, its skeleton,
    ``reads``), its last manifest line is ``done`` or ``skipped`` from the same
    input and skeleton with the same settings, and each input's content is the one that
    line records (its ``sources``; a line without them, of an older version, is redone).
    Outputs are written atomically, so one that exists is whole.
    """
    if last is None or last.get("status") not in ("done", "skipped") or last.get("settings") != digest:
        return None
    if last.get("input") != task.motion or last.get("skeleton") != task.skeleton:
        return None
    made = [_mtime(o) for o in task.outputs]
    if any(m is None for m in made):
        return None
    names = [s for s in (task.motion, task.skeleton, *reads) if s is not None]
    stamps = [_mtime(s) for s in names]
    if any(s is None for s in stamps):
        return None
    if min(m for m in made if m is not None) < max(s for s in stamps if s is not None):
        return None
    recorded = last.get("sources")
    now: dict[str, Fingerprint] = {}
    for name in names:
        was = Fingerprint.from_json(recorded.get(name)) if isinstance(recorded, Mapping) else None
        found = current(name, was) if was is not None else None
        if was is None or found is None or found.sha256 != was.sha256:
            return None
        now[name] = found
    return now


def file_line(task: Task, digest: str, outcome: Mapping[str, Any], reads: Mapping[str, Any]) -> dict[str, Any]:
    """A file's manifest line (``reads``: the shared inputs' fingerprints, taken once at the start)."""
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
    if outcome.get("sources") is not None:
        line["sources"] = {**outcome["sources"], **reads}
    return line


def fingerprints(paths: Iterable[str | None]) -> dict[str, dict[str, Any]]:
    """The manifest's ``sources``: each readable input's :class:`Fingerprint`."""
    out = {}
    for p in paths:
        found = fingerprint(p) if p is not None else None
        if p is not None and found is not None:
            out[p] = found.as_json()
    return out


@dataclass(frozen=True)
class Fingerprint:
    """An input file as a run found it: ``size`` (bytes), ``mtime_ns`` and ``ctime_ns``, ``inode``, and
    ``sha256`` (hex) of its content."""

    size: int
    mtime_ns: int
    ctime_ns: int
    inode: int
    sha256: str

    def as_json(self) -> dict[str, Any]:
        return {
            "size": self.size,
            "mtime_ns": self.mtime_ns,
            "ctime_ns": self.ctime_ns,
            "inode": self.inode,
            "sha256": self.sha256,
        }

    @classmethod
    def from_json(cls, obj: object) -> Fingerprint | None:
        """A manifest's record, or None for anything else (a manifest of an older version: the file is redone)."""
        if not isinstance(obj, dict):
            return None
        size, mtime, ctime, inode, digest = (obj.get(k) for k in ("size", "mtime_ns", "ctime_ns", "inode", "sha256"))
        if not all(isinstance(v, int) for v in (size, mtime, ctime, inode)) or not isinstance(digest, str):
            return None
        return cls(int(size), int(mtime), int(ctime), int(inode), digest)  # type: ignore[arg-type]

    def same_stat(self, st: os.stat_result) -> bool:
        return (st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino) == (
            self.size,
            self.mtime_ns,
            self.ctime_ns,
            self.inode,
        )


def fingerprint(path: str) -> Fingerprint | None:
    """The fingerprint of a regular file (its content hashed in :data:`BLOCK` pieces); None for anything
    else or a file that cannot be read (the job then says why)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError:
        return None
    with open(fd, "rb", closefd=True) as f:
        try:
            st = os.fstat(fd)
            if not stat.S_ISREG(st.st_mode):
                return None
            h = hashlib.sha256()
            while block := f.read(BLOCK):
                h.update(block)
        except OSError:
            return None
    return Fingerprint(st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino, h.hexdigest())


def current(path: str, recorded: Fingerprint) -> Fingerprint | None:
    """``path``'s fingerprint now, without reading it when its status is the one recorded; None when it
    cannot be read."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    if stat.S_ISREG(st.st_mode) and recorded.same_stat(st):
        return recorded
    if stat.S_ISREG(st.st_mode) and st.st_size != recorded.size:  # changed, no need to read it
        return Fingerprint(st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino, "")
    return fingerprint(path)
