"""What a command gives the batch runner: a :class:`Batch` (its name, its per-file :data:`Job`, its settings,
its summary line), and what each job is given: a :class:`Task`, one file's paths and the settings."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any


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
        check_outputs: Called once before the run with every output to be written and ``--force``;
            raises to refuse them (``convert --to gltf``: a ``.bin`` that is not its ``.gltf``'s).
    """

    command: str
    job: Job
    settings: Mapping[str, Any]
    summary: Callable[[dict[str, Any]], str]
    outputs: Callable[[Path], tuple[Path, ...]] = _same
    reads: tuple[str, ...] = ()
    check_outputs: Callable[[Sequence[str], bool], None] | None = None
