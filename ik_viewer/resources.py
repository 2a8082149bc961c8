"""Paths to the bundled data and shaders, for an installed wheel or a source checkout."""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def _first_existing(*candidates: Path) -> Path:
    for c in candidates:
        if c.exists():
            return c
    return candidates[0]


def data_dir() -> Path:
    """Folder of the bundled ASF/AMC files (``data/asf_amc`` in the source tree)."""
    return _first_existing(_PACKAGE / "data" / "asf_amc", _PACKAGE.parent / "data" / "asf_amc")


def shader_dir() -> Path:
    """Folder of the GLSL programs (``shaders/`` in the source tree)."""
    return _first_existing(_PACKAGE / "shaders", _PACKAGE.parent / "shaders")


def default_skeleton_path() -> Path:
    """The bundled humanoid skeleton."""
    return data_dir() / "humanoid.asf"


def default_motion_path() -> Path:
    """The bundled walk for :func:`default_skeleton_path`."""
    return data_dir() / "humanoid_walk.amc"
