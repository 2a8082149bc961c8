"""``ik-viewer clean-feet``: pin planted feet that slide (foot-skate cleanup), one motion or many.

One motion with ``--out``: its error is the command's (status 2). Many, or folders,
with ``--out-dir DIR``: the batch runner (:mod:`~ik_viewer.cli.batch`) runs
:func:`clean_task` on each file, locally or on a Dask cluster; a bad file fails alone.
"""

from __future__ import annotations

import argparse
from typing import Any

from ik_viewer.edit import CleanFeet, CleanupReport
from ik_viewer.edit.session import run_op
from ik_viewer.errors import IKViewerError
from ik_viewer.formats.inputs import check_outputs, holds_skeleton, motion_format, write_motion

from .batch import Batch, Task, run_batch
from .common import batch_run_options, detection_fps, foot_points, motion_inputs, print_json, refuse_batch_options


def clean_file(
    skeleton: str | None, motion_path: str, out: str, points: list[str] | None, settings: dict[str, Any]
) -> dict[str, Any]:
    """Clean one motion and write it; the ``clean-feet --json`` object."""
    inputs, motion = motion_inputs(skeleton, motion_path, settings.get("animation"), settings["fps"])
    check_outputs([out], inputs.files)  # a .gltf's buffers are inputs too
    motion_format(out, inputs.skeleton)  # a bad output name fails before the cleanup
    fps = detection_fps(settings["fps"], motion)
    given = {k: settings[k] for k in ("height", "speed", "blend", "root") if settings.get(k) is not None}
    op = CleanFeet(points=None if points is None else tuple(points), **given)  # unset: CleanFeet's defaults
    cleaned, report = run_op(op, inputs.skeleton, motion, fps)
    assert isinstance(report, CleanupReport)
    contacts = report.contacts
    write_motion(out, inputs.skeleton, cleaned)
    return {
        "motion": motion_path,
        "out": out,
        "frames": len(motion),
        "fps": contacts.fps,
        "spans": contacts.n_spans,
        "contacts": contacts.frame_numbers(motion),
        "slide_before_mm": report.slide_before_mm,
        "slide_after_mm": report.slide_after_mm,
        "max_drift_mm": report.max_drift_mm,
        "changed_frames": report.changed_frames,
        "max_angle_change_deg": report.max_angle_change_deg,
        "seconds": report.seconds,
    }


def clean_task(task: Task) -> dict[str, Any]:
    """:func:`clean_file` of one file of a batch (the settings carry the foot points)."""
    settings = dict(task.settings)
    return clean_file(task.skeleton, task.motion, task.out, settings.pop("points"), settings)


def _summary(r: dict[str, Any]) -> str:
    return (
        f"{r['motion']}: {r['frames']} frames, {r['spans']} planted spans, slide "
        f"{r['slide_before_mm']:.3g} -> {r['slide_after_mm']:.3g} mm per planted frame, "
        f"{r['changed_frames']} frames changed, {r['seconds']:.2f} s; wrote {r['out']}"
    )


def _root(args: argparse.Namespace) -> bool:
    if args.root and args.no_root:
        raise IKViewerError("--root and --no-root cannot both be given")
    return bool(args.root)


def run(args: argparse.Namespace) -> int:
    """Run ``ik-viewer clean-feet``: one motion with ``--out``, or many (files, folders) with ``--out-dir``."""
    settings: dict[str, Any] = {
        "points": foot_points(args.points),
        "height": args.height,
        "speed": args.speed,
        "fps": args.fps,
        "blend": args.blend,
        "root": _root(args),
    }
    inputs = [args.skeleton, *args.motions]
    if args.out_dir:
        return run_batch(batch_run_options(args), Batch("clean-feet", clean_task, settings, _summary), inputs)
    refuse_batch_options(args)
    settings["animation"] = args.animation  # one file: which of a glTF file's animations
    motions: list[str] = list(args.motions)
    if holds_skeleton(args.skeleton):  # a BVH or glTF file holds its own skeleton
        motions.insert(0, args.skeleton)
    if not motions:
        raise IKViewerError("a motion (AMC) file is needed")
    if len(motions) > 1:
        raise IKViewerError("several motions need --out-dir DIR (and no --out)")
    if not args.out:
        raise IKViewerError("--out OUT.amc is needed")
    skeleton = None if holds_skeleton(args.skeleton) else args.skeleton
    # An early check of the named files; clean_file checks again with a .gltf input's buffers, and the .bin beside.
    check_outputs([args.out], [skeleton, motions[0]], replace_bin=True)
    points = settings.pop("points")
    r = clean_file(skeleton, motions[0], args.out, points, settings)
    if args.json:
        print_json(r)
    else:
        print(_summary(r))
    return 0
