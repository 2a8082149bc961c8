"""``ik-viewer retarget``: a motion put on another character's skeleton, its feet kept planted.

::

    ik-viewer retarget SOURCE.asf SOURCE.amc | SOURCE.bvh --to TARGET.bvh|TARGET.asf --out OUT.bvh|OUT.amc|OUT.glb
                       [--map MAP.json] [--save-map MAP.json] [--no-feet] [--hands] [--fps F] [--json]
                       [--root-motion ground|hips] [--limits]
    ik-viewer retarget SOURCE.bvh --to CHARACTER.glb|.gltf|.vrm --out OUT.glb|OUT.gltf [--replace-animations]
    ik-viewer retarget SOURCES... FOLDERS... --to TARGET --out-dir DIR [--jobs N | --scheduler tcp://...]

The retarget itself is :func:`ik_viewer.edit.retarget.retarget`; this module turns the command line
into that call, one file with ``--out`` (every input and output checked before anything is
written), or many through the batch runner (:mod:`~ik_viewer.cli.batch`) with ``--out-dir``: each
output is named after its source, ``.bvh`` for a BVH target, ``.amc`` for an ASF one and ``.glb``
for a glTF character. Onto a character (``--to`` a glTF or VRM file) a ``.glb``/``.gltf`` output is
the character's own file with the motion added as an animation named after the source
(:func:`~ik_viewer.formats.gltf.write_into`), and its feet stand on the floor by its mesh: the soles at
rest (:func:`~ik_viewer.formats.gltf.sole_heights`), and the feet's lowest vertex at each planted frame
(:func:`~ik_viewer.formats.gltf.lowest_foot_vertex`).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ik_viewer.edit.retarget import (
    BoneMap,
    RetargetReport,
    auto_map,
    describe_limits,
    describe_root_motion,
    retarget,
)
from ik_viewer.errors import IKViewerError, ParseError
from ik_viewer.files import check_writable, written_together
from ik_viewer.formats.gltf import GLTF_SUFFIXES, feet_mesh, lowest_foot_vertex, output_paths, rest_soles, write_into
from ik_viewer.formats.inputs import (
    check_outputs,
    holds_skeleton,
    is_bvh_path,
    is_gltf_path,
    load_inputs,
    motion_format,
    write_motion,
)

from .batch import Batch, Task, run_batch
from .common import batch_run_options, detection_fps, motion_inputs, print_json, refuse_batch_options, warn


def retarget_file(
    skeleton: str | None, motion_path: str, out: str, settings: dict[str, Any], save_map: str | None = None
) -> dict[str, Any]:
    """Retarget one motion and write it (and the map to ``save_map``: both or neither); the ``retarget --json``
    object."""
    inputs, motion = motion_inputs(skeleton, motion_path, settings.get("animation"), settings["fps"])
    target_inputs = load_inputs(settings["to"], None)
    target = target_inputs.skeleton
    check_outputs([out], inputs.files + target_inputs.files)  # a .gltf's buffers are inputs too
    motion_format(out, target)  # a bad output name fails before the work
    bone_map = BoneMap.load(settings["map"]) if settings["map"] else auto_map(inputs.skeleton, target)
    fps = detection_fps(settings["fps"], motion)
    soles: dict[str, float] | None = None
    lowest: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None
    if is_gltf_path(settings["to"]):  # a character: its feet stand on the floor by its mesh
        try:
            feet = feet_mesh(settings["to"], target)
        except ParseError as e:
            warn(f"{e}; the feet stand by their joints")
        else:
            if feet.feet:
                soles, lowest = rest_soles(feet), partial(lowest_foot_vertex, feet)
    result, report = retarget(
        inputs.skeleton,
        motion,
        target,
        bone_map,
        feet=settings["feet"],
        hands=settings["hands"],
        fps=fps,
        root_motion=settings.get("root_motion"),
        limits=bool(settings.get("limits")),
        target_soles=soles,
        target_lowest=lowest,
    )
    into = is_gltf_path(settings["to"]) and Path(out).suffix.lower() in GLTF_SUFFIXES
    if settings.get("replace_animations") and not into:
        raise IKViewerError("--replace-animations applies to a glTF character (--to) written as .glb or .gltf")
    animation = None
    with written_together():
        if into:  # the character's own file, the motion added as an animation named after the source
            name = Path(motion_path).stem
            written = write_into(
                out,
                settings["to"],
                target,
                result,
                name=name,
                replace_animations=bool(settings.get("replace_animations")),
            )
            animation = written.animation
        else:
            write_motion(out, target, result, fps=fps if is_bvh_path(out) else None)
        if save_map:
            bone_map.save(save_map)
    extra = {"animation": animation} if into else {}
    return {"motion": motion_path, **report_json(report, out), **extra}


def check_shared(target_path: str, map_path: str | None) -> None:
    """What every file of a batch reads, checked once before the run: the target skeleton, and the map
    (readable, and naming only bones the target has); a bad one is one error, not one per file.

    Raises:
        IKViewerError: Naming the file and what is wrong.
    """
    target = load_inputs(target_path, None).skeleton
    if map_path is None:
        return
    bone_map = BoneMap.load(map_path)
    missing = [t for _, t in bone_map.pairs if (i := target.find(t)) is None or target.bones[i].helper]
    if missing:
        shown = ", ".join(repr(t) for t in missing[:5]) + (f", ... ({len(missing)} in all)" if len(missing) > 5 else "")
        raise IKViewerError(f"{map_path}: names target bones that {target_path} does not have: {shown}")


def retarget_task(task: Task) -> dict[str, Any]:
    """:func:`retarget_file` of one file of a batch."""
    return retarget_file(task.skeleton, task.motion, task.out, dict(task.settings))


def _summary(r: dict[str, Any]) -> str:
    return (
        f"{r['out']}: {r['frames']} frames, {len(r['mapped'])} segments mapped, scale {r['scale']:.3f}, "
        f"feet slide {r['slide_source_mm']:.2f} -> {r['slide_target_mm']:.2f} mm per planted frame; "
        f"{describe_root_motion(r['root_motion'], r['ground_root'])}; "
        f"{describe_limits(r['limit_frames'], len(r['limit_breaks']), r['limits_held'])}"
    )


def run(args: argparse.Namespace) -> int:
    """Run ``ik-viewer retarget``: one motion with ``--out``, or many (files, folders) with ``--out-dir``."""
    settings: dict[str, Any] = {
        "to": str(Path(args.to).resolve()),
        "map": str(Path(args.map).resolve()) if args.map else None,
        "feet": not args.no_feet,
        "hands": args.hands,
        "fps": args.fps,
        "root_motion": args.root_motion,
        "limits": args.limits,
        "replace_animations": args.replace_animations,
    }
    if args.out_dir:
        if args.save_map:
            raise IKViewerError("--save-map goes with one motion (--out); a batch uses one map for every file")
        check_shared(args.to, args.map)
        suffix = ".bvh" if is_bvh_path(args.to) else ".glb" if is_gltf_path(args.to) else ".amc"
        reads = tuple(p for p in (settings["to"], settings["map"]) if p)
        batch = Batch(
            "retarget", retarget_task, settings, _summary, outputs=lambda p: (p.with_suffix(suffix),), reads=reads
        )
        return run_batch(batch_run_options(args), batch, list(args.source))
    refuse_batch_options(args)
    settings["animation"] = args.animation  # one source: which of a glTF file's animations
    if not args.out:
        raise IKViewerError("--out OUT.bvh (one motion) or --out-dir DIR (many) is needed")
    sources: list[str] = list(args.source)
    if len(sources) == 1 and not holds_skeleton(sources[0]):
        raise IKViewerError(f"{sources[0]}: an ASF source needs its AMC motion (SOURCE.asf SOURCE.amc)")
    if len(sources) > 2 or (len(sources) == 2 and holds_skeleton(sources[0])):
        raise IKViewerError("one source motion: SOURCE.asf SOURCE.amc, or SOURCE.bvh (or .glb, .gltf, .vrm)")
    skeleton, motion_path = (None, sources[0]) if len(sources) == 1 else (sources[0], sources[1])
    # An early check of the named files; retarget_file checks again with a .gltf input's buffers, and the .bin beside.
    check_outputs([args.out, args.save_map], [skeleton, motion_path, args.to, args.map], replace_bin=True)
    check_writable(*output_paths(args.out), args.save_map)  # a missing folder found before the work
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
        "root_motion": report.root_motion,
        "ground_root": report.ground_root,
        "limit_frames": report.limit_frames,
        "limit_breaks": report.limit_breaks,
        "limits_held": report.limits_held,
        "seconds": report.seconds,
    }
