"""The plan of a batch, made and checked before anything is written: each found motion's :class:`Task`
(its skeleton, its outputs under ``--out-dir``; :func:`plan`), and no two inputs with one output, no output
that is an input (:func:`check_plan`)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ik_viewer.errors import IKViewerError
from ik_viewer.formats.inputs import holds_skeleton

from .discovery import Found, asfs_in, skeleton_beside
from .paths import absolute, identity
from .task import Batch, Task


@dataclass(frozen=True)
class Planned:
    """A file of the batch: its task, or why it cannot run (no skeleton found)."""

    task: Task
    problem: str | None = None


def plan(batch: Batch, named: Path | None, found: Sequence[Found], out_dir: Path) -> list[Planned]:
    """Each found motion's task: its skeleton (named, or beside it) and its outputs under ``out_dir``."""
    cache: dict[Path, list[Path]] = {}

    def asfs(folder: Path) -> list[Path]:
        if folder not in cache:
            cache[folder] = asfs_in(folder)
        return cache[folder]

    out: list[Planned] = []
    for f in found:
        outputs = tuple(absolute(p) for p in batch.outputs(out_dir / f.rel))
        skeleton: str | None = None
        problem = None
        if not holds_skeleton(f.motion):  # an AMC: its skeleton is named, or the ASF beside it
            if named is not None:
                skeleton = absolute(named)
            else:
                try:
                    skeleton = absolute(skeleton_beside(Path(absolute(f.motion)), asfs))
                except IKViewerError as e:
                    problem = str(e)
        out.append(Planned(Task(absolute(f.motion), skeleton, outputs, batch.settings), problem))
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
        ident = identity(Path(name))
        if ident is not None:
            by_id.setdefault(ident, name)
        by_path.setdefault(key(name), name)
    if key(str(manifest)) in by_path:
        raise IKViewerError(f"{manifest}: is an input; the batch's manifest goes there (choose another --out-dir)")
    written: dict[str, str] = {key(str(manifest)): "the manifest"}
    for p in planned:
        for out in p.task.outputs:
            k = key(out)
            ident = identity(Path(out))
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
