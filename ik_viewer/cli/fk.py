"""``ik-viewer fk``: world joint positions of one frame."""

from __future__ import annotations

import argparse

from ik_viewer.formats.inputs import load_inputs, start_pose
from ik_viewer.model.fk import bone_frames
from ik_viewer.model.skeleton import Pose, Skeleton

from .common import print_json, warn


def _end_bone(skel: Skeleton, index: int) -> int:
    """The bone whose end is where ``fk`` reports bone ``index`` ending.

    A bone with length, or an ASF bone, ends at its own end. A BVH joint whose
    children sit at different offsets has length zero (see ``ik_viewer.formats.bvh``):
    it ends at its End Site if it has one, else at its first child's position
    (the end of the helper leading there, or its own end for a child at offset zero).
    """
    b = skel.bones[index]
    kids = [skel.bones[c] for c in skel.children(index)]
    if b.length > 0 or not kids:
        return index
    ends = [k for k in kids if k.helper == "end"]
    first = ends[0] if ends else kids[0]
    return first.index if first.helper else index


def fk_json(skel: Skeleton, pose: Pose, frame: int | None) -> dict[str, object]:
    """The ``ik-viewer fk --json`` object: ``{"frame", "bones": {name: {"start", "end"}}}``.

    One entry per bone as the file names it (ASF bones, BVH joints; never the
    BVH reader's helper bones).
    """
    fr = bone_frames(skel, pose.values)
    bones = {
        b.name: {"start": fr.start_world[b.index].tolist(), "end": fr.end_world[_end_bone(skel, b.index)].tolist()}
        for b in skel.bones
        if not b.helper
    }
    return {"frame": frame, "bones": bones}


def run(args: argparse.Namespace) -> int:
    """Run ``ik-viewer fk``; returns the exit status."""
    inputs = load_inputs(args.skeleton, args.motion)
    start = start_pose(inputs.skeleton, inputs.motion, args.frame)
    out = fk_json(inputs.skeleton, start.pose, start.frame)
    if inputs.warning:  # a BVH file without frames: the rest pose
        warn(inputs.warning)
    if args.json:
        print_json(out)
    else:
        bones: dict[str, dict[str, list[float]]] = out["bones"]  # type: ignore[assignment]
        for name, se in bones.items():
            end = se["end"]
            print(f"{name:>20s}  {end[0]: .6f} {end[1]: .6f} {end[2]: .6f}")
    return 0
