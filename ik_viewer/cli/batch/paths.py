"""How the batch runner names and compares files: absolute paths, a file's identity (device and inode)
and its size, each of a file that may be missing."""

from __future__ import annotations

import os
from pathlib import Path


def absolute(path: Path | str) -> str:
    """``path`` made absolute as text (not resolved: a link stays the name given)."""
    return os.path.abspath(os.fspath(path))


def identity(path: Path) -> tuple[int, int] | None:
    """``(device, inode)`` of the file at ``path`` (links followed), or None when there is none."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_dev, st.st_ino


def size(path: str) -> int:
    """The file's size in bytes; 0 when it cannot be had."""
    try:
        return os.stat(path).st_size
    except OSError:
        return 0
