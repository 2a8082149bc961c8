"""``ik-viewer retarget``: a motion put on another character's skeleton, its feet kept planted.

::

    ik-viewer retarget SOURCE.asf SOURCE.amc | SOURCE.bvh --to TARGET.bvh|TARGET.asf --out OUT.bvh|OUT.amc|OUT.glb
                       [--map MAP.json] [--save-map MAP.json] [--no-feet] [--hands] [--fps F] [--json]
    ik-viewer retarget SOURCES... FOLDERS... --to TARGET --out-dir DIR [--jobs N | --scheduler tcp://...]

The retarget itself is :func:`ik_viewer.edit.retarget.retarget`; this module turns the command line
into that call, one file with ``--out`` (every input and output checked before anything is
written), or many through the batch runner (:mod:`~ik_viewer.cli.batch`) with ``--out-dir``: each
output is named after its source, ``.bvh`` for a BVH target and ``.amc`` for an ASF one.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ik_viewer.edit.retarget import BoneMap, RetargetReport, auto_map, retarget
from ik_viewer.errors import IKViewerError
from ik_viewer.formats.inputs import check_outputs, is_bvh_path, load_inputs, motion_format, write_motion

from .batch import Batch, Task, refuse_batch_options, run_batch
from .common import detection_fps, motion_inputs, print_json


def retarget_file(
    skeleton: str | None, motion_path: str, out: str, settings: dict[str, Any], save_map: str | None = None
) -> dict[str, Any]:
    """Retarget one motion and write it; the ``retarget --json`` object."""
    inputs, motion = motion_inputs(skeleton, motion_path)
    target = load_inputs(settings["to"], None).skeleton
    motion_format(out, target)  # a bad output name fails before the work
    bone_map = BoneMap.load(settings["map"]) if settings["map"] else auto_map(inputs.skeleton, target)
    fps = detection_fps(settings["fps"], motion)
    result, report = retarget(
        inputs.skeleton, motion, target, bone_map, feet=settings["feet"], hands=settings["hands"], fps=fps
    )
    write_motion(out, target, result, fps=fps if is_bvh_path(out) else None)
    if save_map:
        bone_map.save(save_map)
    return {"motion": motion_path, **report_json(report, out)}


def retarget_task(task: Task) -> dict[str, Any]:
    """:func:`retarget_file` of one file of a batch."""
    return retarget_file(task.skeleton, task.motion, task.out, dict(task.settings))


def _summary(r: dict[str, Any]) -> str:
    return (
        f"{r['out']}: {r['frames']} frames, {len(r['mapped'])} segments mapped, scale {r['scale']:.3f}, "
        f"feet slide {r['slide_source_mm']:.2f} -> {r['slide_target_mm']:.2f} mm per planted frame"
    )


def run(args: argparse.Namespace) -> int:
    """Run ``ik-viewer retarget``: one motion with ``--out``, or many (files, folders) with ``--out-dir``."""
    settings: dict[str, Any] = {
        "to": str(Path(args.to).resolve()),
        "map": str(Path(args.map).resolve()) if args.map else None,
        "feet": not args.no_feet,
        "hands": args.hands,
        "fps": args.fps,
    }
    if args.out_dir:
        if args.save_map:
            raise IKViewerError("--save-map goes with one motion (--out); a batch uses one map for every file")
        suffix = ".bvh" if is_bvh_path(args.to) else ".amc"
        reads = tuple(p for p in (settings["to"], settings["map"]) if p)
        batch = Batch(
            "retarget", retarget_task, settings, _summary, outputs=lambda p: (p.with_suffix(suffix),), reads=reads
        )
        return run_batch(args, batch, list(args.source))
    refuse_batch_options(args)
    if not args.out:
        raise IKViewerError("--out OUT.bvh (one motion) or --out-dir DIR (many) is needed")
    sources: list[str] = list(args.source)
    if len(sources) == 1 and not is_bvh_path(sources[0]):
        raise IKViewerError(f"{sources[0]}: an ASF source needs its AMC motion (SOURCE.asf SOURCE.amc)")
    if len(sources) > 2 or (len(sources) == 2 and is_bvh_path(sources[0])):
        raise IKViewerError("one source motion: SOURCE.asf SOURCE.amc, or SOURCE.bvh")
    skeleton, motion_path = (None, sources[0]) if len(sources) == 1 else (sources[0], sources[1])
    check_outputs([args.out, args.save_map], [skeleton, motion_path, args.to, args.map])
    r = retarget_file(skeleton, motion_path, args.out, settings, args.save_map)
    if args.json:
        print_json(r)
    else:
        print(_summary(r))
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
