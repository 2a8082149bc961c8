"""Paths to the bundled data and shaders, for an installed wheel or a source checkout."""

from __future__ import annotations

import os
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


def skate_motion_path() -> Path:
    """The bundled walk with its root moving 10 % too fast: feet that slide, for the cleanup."""
    return data_dir() / "humanoid_skate.amc"


#: Environment variable naming each folder of real sample files, by kind.
SAMPLES_ENV = {
    "asf_amc": "IK_VIEWER_SAMPLES",
    "bvh": "IK_VIEWER_BVH_SAMPLES",
    "rigs": "IK_VIEWER_RIGS",
    "characters": "IK_VIEWER_CHARACTERS",
}


def samples_dir(kind: str = "asf_amc") -> Path:
    """The folder of real sample files (CMU and others) that the tests and benchmarks read.

    They are not part of the project: ``$IK_VIEWER_SAMPLES`` (``asf_amc``),
    ``$IK_VIEWER_BVH_SAMPLES`` (``bvh``), ``$IK_VIEWER_RIGS`` (``rigs``: one real BVH per
    rig family from other studios) or ``$IK_VIEWER_CHARACTERS`` (``characters``: glTF
    characters), else ``../shared/<kind>`` next to the source checkout. The folder may not exist.
    """
    env = os.environ.get(SAMPLES_ENV[kind])
    return Path(env) if env else _PACKAGE.parent.parent / "shared" / kind
