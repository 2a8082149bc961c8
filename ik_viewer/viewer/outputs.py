"""The file names a loaded file suggests for what the viewer writes (Save pose, Save motion, the
screenshot, the retarget's motion and map), and what the Save-as browser lists; GL-free.

Each file brings its own names, in its own folder (the working directory for the bundled data,
which is read from the package): a new file never inherits the last one's names, so a save can
never land on another motion's file by accident.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from .editing import is_bundled
from .state import ViewerState

POSE_EXTENSIONS = (".amc", ".bvh")
"""What Save pose writes (by the name's extension)."""
MOTION_EXTENSIONS = (".amc", ".bvh", ".glb", ".gltf")
"""What Save motion writes."""
SHOT_EXTENSIONS = (".png",)
MAP_EXTENSIONS = (".json",)


@dataclass(frozen=True)
class OutputNames:
    """The suggested output files of a loaded file, absolute paths.

    Attributes:
        pose: Save pose (``walk_pose.amc``; ``.bvh`` for a BVH skeleton).
        motion: Save motion (``walk_edited.amc``; ``walk_on_target.bvh`` for a retargeted motion).
        shot: The screenshot (``walk.png``).
        bone_map: The retarget's map (``walk_to_target.bonemap.json``).
        folder: Where they go: the motion's folder (the source motion's while retargeting), else the
            skeleton's, or the working directory for the bundled data.
    """

    pose: str
    motion: str
    shot: str
    bone_map: str
    folder: str


def _folder(path: str | None) -> Path:
    if path is None or is_bundled(path):
        return Path.cwd()
    return Path(os.path.abspath(path)).parent


def output_names(state: ViewerState) -> OutputNames:
    """The :class:`OutputNames` of the files ``state`` shows."""
    session = state.retarget
    source = session.source if session is not None else state
    src_file = source.motion_path or source.skeleton_path
    folder = _folder(src_file)
    stem = Path(src_file).stem
    ext = ".bvh" if state.skeleton_path.lower().endswith(".bvh") else ".amc"
    if session is not None:
        target = Path(session.target_path).stem
        motion, bone_map = f"{stem}_on_{target}{ext}", f"{stem}_to_{target}.bonemap.json"
    else:
        motion, bone_map = f"{stem}_edited{ext}", f"{stem}.bonemap.json"
    return OutputNames(
        pose=str(folder / f"{stem}_pose{ext}"),
        motion=str(folder / motion),
        shot=str(folder / f"{stem}.png"),
        bone_map=str(folder / bone_map),
        folder=str(folder),
    )


def files_key(state: ViewerState) -> tuple[str, str | None, str | None]:
    """What tells one loaded file (or retarget) from another: when it changes, so do the names."""
    target = state.retarget.target_path if state.retarget is not None else None
    return state.skeleton_path, state.motion_path, target


def save_path(folder: str | Path, name: str) -> str:
    """Where Save as writes ``name`` (typed or picked) in ``folder``: ``~`` expanded, a relative name in the folder."""
    p = Path(os.path.expanduser(name.strip()))
    return str(p if p.is_absolute() else Path(folder) / p)
