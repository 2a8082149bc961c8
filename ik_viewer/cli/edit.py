"""``ik-viewer edit``: key one frame with IK, the change faded over a window of frames.

One motion with ``--out``; the same key on many (files, folders) with ``--out-dir DIR``
through the batch runner (:mod:`~ik_viewer.cli.batch`, :func:`edit_task`).
"""

from __future__ import annotations

import argparse
from typing import Any

from ik_viewer.edit import KeyPose, solve_key
from ik_viewer.errors import IKViewerError
from ik_viewer.formats.inputs import check_outputs, motion_format, write_motion
from ik_viewer.formats.start import resolve_locks
from ik_viewer.model.fk import forward_kinematics

from .batch import Batch, Task, run_batch
from .common import batch_run_options, motion_inputs, parse_targets, print_json, refuse_batch_options

SETTINGS = ("frame", "target", "start", "lock", "window")
"""The options that shape an edit's output (the batch manifest records them)."""


def run(args: argparse.Namespace) -> int:
    """Run ``ik-viewer edit``: one motion with ``--out``, or many (files, folders) with ``--out-dir``."""
    _window(args)
    if args.out_dir:
        parse_targets(args.target)  # a bad coordinate is the command line's error, before any file
        settings = {k: getattr(args, k) for k in SETTINGS}
        settings["lock"] = [[bone, list(dofs)] for bone, dofs in args.lock]
        return run_batch(
            batch_run_options(args), Batch("edit", edit_task, settings, _summary), [args.skeleton, *args.motions]
        )
    refuse_batch_options(args)
    if len(args.motions) > 1:
        raise IKViewerError("several motions need --out-dir DIR (and no --out)")
    if not args.out:
        raise IKViewerError("--out OUT.amc|OUT.bvh is needed (or --out-dir DIR for many files)")
    args.motion = args.motions[0] if args.motions else None
    out = key_file(args)
    if args.json:
        print_json(out)
    else:
        print(_summary(out))
    return 0


def _window(args: argparse.Namespace) -> tuple[int, int]:
    before, after = KeyPose.window if args.window is None else args.window
    if before < 0 or after < 0:
        raise IKViewerError(f"--window must be two frame counts >= 0, got {before} {after}")
    return before, after


def edit_task(task: Task) -> dict[str, Any]:
    """One file of a batch: :func:`key_file` with the batch's settings; the manifest's report."""
    s = task.settings
    args = argparse.Namespace(
        **{k: s[k] for k in SETTINGS if k != "lock"},
        lock=[(bone, tuple(dofs)) for bone, dofs in s["lock"]],
        skeleton=task.skeleton or task.motion,
        motion=task.motion if task.skeleton else None,
        out=task.out,
    )
    return key_file(args)


def _summary(out: dict[str, Any]) -> str:
    status = "met" if out["converged"] else "not met"
    return (
        f"frame {out['frame']}: target {status} (error {out['error']:.3g}); frames "
        f"{out['changed'][0]}..{out['changed'][1]} may change; wrote {out['out']}"
    )


def key_file(args: argparse.Namespace) -> dict[str, Any]:
    """Key ``args.motion`` (of ``args.skeleton``) and write ``args.out``; the ``edit --json`` object."""
    inputs, motion = motion_inputs(args.skeleton, args.motion, getattr(args, "animation", None))
    skel = inputs.skeleton
    before, after = _window(args)
    index = motion.index_of_frame(args.frame)
    targets = parse_targets(args.target)
    motion_format(args.out, skel)  # a bad output name fails before the solve
    check_outputs([args.out], inputs.files)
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
        "motion": inputs.motion_path,
        "out": args.out,
        "frames": len(motion),
    }
    return out
