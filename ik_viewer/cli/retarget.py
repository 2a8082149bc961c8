"""``ik-viewer retarget``: a motion put on another character's skeleton, its feet kept planted.

::

    ik-viewer retarget SOURCE.asf SOURCE.amc | SOURCE.bvh --to TARGET.bvh|TARGET.asf --out OUT.bvh|OUT.amc|OUT.glb
                       [--map MAP.json] [--save-map MAP.json] [--no-feet] [--hands] [--fps F] [--json]

The retarget itself is :func:`ik_viewer.edit.retarget.retarget`; this module turns the command line
into that call. Every input and output is checked before anything is written.
"""

from __future__ import annotations

import argparse
from typing import Any

from ik_viewer.edit.retarget import BoneMap, RetargetReport, auto_map, retarget
from ik_viewer.errors import IKViewerError
from ik_viewer.formats.inputs import check_outputs, is_bvh_path, load_inputs, motion_format, write_motion

from .common import detection_fps, motion_inputs, print_json


def run(args: argparse.Namespace) -> int:
    """Run ``ik-viewer retarget``; returns the exit status."""
    sources: list[str] = list(args.source)
    if len(sources) == 1 and not is_bvh_path(sources[0]):
        raise IKViewerError(f"{sources[0]}: an ASF source needs its AMC motion (SOURCE.asf SOURCE.amc)")
    if len(sources) > 2 or (len(sources) == 2 and is_bvh_path(sources[0])):
        raise IKViewerError("one source motion: SOURCE.asf SOURCE.amc, or SOURCE.bvh")
    inputs, motion = motion_inputs(sources[0], sources[1] if len(sources) == 2 else None)
    target = load_inputs(args.to, None).skeleton
    motion_format(args.out, target)  # a bad output name fails before the work
    check_outputs([args.out, args.save_map], [inputs.skeleton_path, inputs.motion_path, args.to, args.map])
    bone_map = BoneMap.load(args.map) if args.map else auto_map(inputs.skeleton, target)
    fps = detection_fps(args.fps, motion)
    result, report = retarget(
        inputs.skeleton, motion, target, bone_map, feet=not args.no_feet, hands=args.hands, fps=fps
    )
    write_motion(args.out, target, result, fps=fps if is_bvh_path(args.out) else None)
    if args.save_map:
        bone_map.save(args.save_map)
    if args.json:
        print_json(report_json(report, args.out))
    else:
        print(
            f"{args.out}: {report.frames} frames, {len(report.mapped)} segments mapped, scale {report.scale:.3f}, "
            f"feet slide {report.slide_source_mm:.2f} -> {report.slide_target_mm:.2f} mm per planted frame"
        )
    return 0


def report_json(report: RetargetReport, out: str) -> dict[str, Any]:
    """The ``--json`` object of a retarget."""
    return {
        "out": out,
        "frames": report.frames,
        "mapped": {s: t for s, t in report.mapped},
        "unmapped": list(report.unmapped),
        "scale": report.scale,
        "angle_p95_deg": report.angle_p95_deg,
        "slide_source_mm": report.slide_source_mm,
        "slide_target_mm": report.slide_target_mm,
        "seconds": report.seconds,
    }
