"""What a folder holds, to compare before and after a write: its files' bytes, and the temporary files left."""

from __future__ import annotations

from pathlib import Path


def snapshot(folder: Path) -> dict[str, bytes]:
    """``{name: bytes}`` of the regular files directly in ``folder``."""
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def leftovers(folder: Path) -> list[str]:
    """The names in ``folder`` that look like a writer's temporary or backup file (``.tmp``, ``.old-``)."""
    return [p.name for p in folder.iterdir() if ".tmp" in p.name or ".old-" in p.name]
