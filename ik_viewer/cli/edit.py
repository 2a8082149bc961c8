"""``ik-viewer edit``: key one frame with IK, the change faded over a window of frames."""

from __future__ import annotations

import argparse

from ik_viewer.edit import solve_key
from ik_viewer.errors import IKViewerError
from ik_viewer.formats.inputs import check_outputs, motion_format, resolve_locks, write_motion
from ik_viewer.model.fk import forward_kinematics

from .common import motion_inputs, parse_targets, print_json


def run(args: argparse.Namespace) -> int:
    """Run ``ik-viewer edit``; returns the exit status."""
    inputs, motion = motion_inputs(args.skeleton, args.motion)
    skel = inputs.skeleton
    before, after = args.window
    if before < 0 or after < 0:
        raise IKViewerError(f"--window must be two frame counts >= 0, got {before} {after}")
    index = motion.index_of_frame(args.frame)
    targets = parse_targets(args.target)
    motion_format(args.out, skel)  # a bad output name fails before the solve
    check_outputs([args.out], [inputs.skeleton_path, inputs.motion_path])
    key = solve_key(
        skel,
        motion,
        index,
        targets,
        start=args.start,
        locked=resolve_locks(skel, args.lock),
        window=(before, after),
    )
    write_motion(args.out, skel, key.motion)
    ends = forward_kinematics(skel, key.motion[index])
    numbers = motion.frame_numbers
    out = {
        "frame": args.frame,
        "converged": key.ik.converged,
        "error": key.ik.error,
        "effectors": {
            skel.bones[skel.index(b)].name: {"target": list(t), "position": ends[skel.index(b)].tolist()}
            for b, t in targets.items()
        },
        "window": [before, after],
        "changed": [int(numbers[key.first]), int(numbers[key.last])],
        "out": args.out,
    }
    if args.json:
        print_json(out)
    else:
        status = "met" if key.ik.converged else "not met"
        print(
            f"frame {args.frame}: target {status} (error {key.ik.error:.3g}); frames "
            f"{out['changed'][0]}..{out['changed'][1]} may change; wrote {args.out}"
        )
    return 0
