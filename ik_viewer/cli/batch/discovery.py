"""A batch's inputs: the files and folders given, the motion files found in them, each motion's skeleton
(:func:`find_inputs`, :func:`skeleton_beside`) and where its outputs go under ``--out-dir`` (:class:`Found`)."""

from __future__ import annotations

import fnmatch
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ik_viewer.errors import IKViewerError

from .paths import identity

DEFAULT_GLOBS = ("*.amc", "*.bvh", "*.glb", "*.gltf", "*.vrm")
"""The files a folder is walked for, without ``--glob``."""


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
    skip_id = identity(skip) if skip is not None else None
    for top, dirs, files in os.walk(folder):
        kept = []
        for d in sorted(dirs):
            if d.startswith("."):
                continue
            if skip_id is not None and identity(Path(top, d)) == skip_id:
                continue
            kept.append(d)
        dirs[:] = kept
        for name in sorted(files):
            if not name.startswith(".") and _matches(name, patterns):
                path = Path(top, name)
                found.append(Found(path, path.relative_to(folder)))
    return found


def _is_skeleton(path: Path) -> bool:
    return path.suffix.lower() == ".asf"


def find_inputs(
    inputs: Sequence[str], patterns: Sequence[str] = DEFAULT_GLOBS, out_dir: Path | None = None
) -> tuple[Path | None, list[Found]]:
    """The named skeleton and the motion files of a batch's inputs.

    Args:
        inputs: Files and folders as given. An ``.asf`` file is the skeleton of every
            AMC (at most one); any other file is a motion (a ``.bvh`` or a glTF holds its own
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
    candidates = asfs(folder) if asfs is not None else asfs_in(folder)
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


def asfs_in(folder: Path) -> list[Path]:
    """The ``.asf`` files in ``folder`` (sorted, hidden names left out; none when it cannot be listed)."""
    try:
        names = sorted(os.listdir(folder or "."))
    except OSError:
        return []
    return [folder / n for n in names if n.lower().endswith(".asf") and not n.startswith(".")]
