"""``ik-viewer fk``: world joint positions of one frame."""

from __future__ import annotations

import argparse

from ik_viewer.formats.inputs import is_bvh_path, load_inputs
from ik_viewer.formats.start import start_pose
from ik_viewer.model.fk import bone_frames
from ik_viewer.model.skeleton import Pose, Skeleton

from .common import print_json, warn


def _end_point(skel: Skeleton, index: int, bvh: bool) -> tuple[int, str]:
    """Where ``fk`` reports bone ``index`` ending: ``(bone, "start" or "end")``, a point of :func:`bone_frames`.

    An ASF bone ends at its own end. A BVH joint ends at its End Site if it has one
    (the joint's own end, or the end of its ``helper="end"`` bone when it has several
    children), else at its first child joint's position, where that joint is at this
    frame (its start: position channels move it off its OFFSET, which is where the
    joint's own end or the helper leading there ends), else (a leaf) at itself.
    """
    kids = [skel.bones[c] for c in skel.children(index)]
    if not bvh or not kids:
        return index, "end"
    ends = [k for k in kids if k.helper == "end"]
    if ends:
        return ends[0].index, "end"
    first = kids[0]
    while first.helper == "offset":  # an offset helper leads to one joint
        first = skel.bones[skel.children(first.index)[0]]
    return first.index, "start"


def fk_json(skel: Skeleton, pose: Pose, frame: int | None, *, bvh: bool | None = None) -> dict[str, object]:
    """The ``ik-viewer fk --json`` object: ``{"frame", "bones": {name: {"start", "end"}}}``.

    One entry per bone as the file names it (ASF bones, BVH joints; never the
    BVH reader's helper bones). ``bvh``: the skeleton is a BVH file's, whose joints
    end at their End Site or their first child joint (see :func:`_end_point`); None:
    whether it was read from a ``.bvh`` file (``skel.path``).
    """
    if bvh is None:
        bvh = is_bvh_path(skel.path)
    fr = bone_frames(skel, pose.values)
    points = {"start": fr.start_world, "end": fr.end_world}
    bones = {}
    for b in skel.bones:
        if b.helper:
            continue
        end, which = _end_point(skel, b.index, bvh)
        bones[b.name] = {"start": fr.start_world[b.index].tolist(), "end": points[which][end].tolist()}
    return {"frame": frame, "bones": bones}


def run(args: argparse.Namespace) -> int:
    """Run ``ik-viewer fk``; returns the exit status."""
    inputs = load_inputs(args.skeleton, args.motion, animation=args.animation)
    start = start_pose(inputs.skeleton, inputs.motion, args.frame)
    out = fk_json(inputs.skeleton, start.pose, start.frame, bvh=inputs.is_bvh)
    if inputs.gltf is not None:  # which animation, at which rate
        g = inputs.gltf
        out["animation"] = {
            "index": g.animation,
            "name": g.animation_name,
            "fps": None if g.frame_time is None else 1.0 / g.frame_time,
            "rate": g.rate,
            "frames": None if inputs.motion is None else len(inputs.motion),
        }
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
