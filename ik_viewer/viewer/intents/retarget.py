"""Retargeting onto another skeleton and its bone map (:mod:`ik_viewer.viewer.controller.retarget`)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RetargetTo:
    """Put the motion shown on another character: ``path`` is the target's skeleton (an ASF, or a
    BVH file, whose own motion is not used). The target and the retargeted motion become the
    skeleton and motion shown; the source is kept beside them. In retarget mode the source stays
    the one first retargeted."""

    path: str


@dataclass(frozen=True)
class SetRetargetBone:
    """Which source bone the ``target`` bone's segment follows (None: none); the retarget runs again."""

    target: str
    source: str | None


@dataclass(frozen=True)
class SetRetargetOptions:
    """The retarget's options (as ``ik-viewer retarget``'s ``--no-feet`` and ``--hands``); it runs again."""

    feet: bool = True
    hands: bool = False


@dataclass(frozen=True)
class LoadBoneMap:
    """Read a bone map file (``{"map": {source: target}}``) and retarget with it."""

    path: str


@dataclass(frozen=True)
class SaveBoneMap:
    """Write the retarget's bone map to a JSON file."""

    path: str


@dataclass(frozen=True)
class LeaveRetarget:
    """Back to the source: the skeleton, motion and edits shown before the retarget."""
