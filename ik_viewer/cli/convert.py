"""``ik-viewer convert``: ASF/AMC to BVH, BVH to BVH, BVH to ASF/AMC, and either to glTF 2.0.

::

    ik-viewer convert IN.asf IN.amc --out OUT.bvh [--fps F] [--order ZYX] [--names asf|motionbuilder]
    ik-viewer convert IN.bvh --out OUT.bvh [--order ...]
    ik-viewer convert IN.bvh --out OUT.asf --amc OUT.amc
    ik-viewer convert IN.asf IN.amc --out OUT.glb|OUT.gltf [--fps F] [--no-mesh]
    ik-viewer convert IN.bvh --out OUT.glb|OUT.gltf [--no-mesh]
    ik-viewer convert IN.bvh --into CHARACTER.glb --out OUT.glb|OUT.gltf   # into the character's own file
    ik-viewer convert FILES_OR_FOLDERS... --out-dir DIR [--to bvh|asf|glb|gltf] [--jobs N | --scheduler tcp://HOST:PORT]

The conversions themselves are :mod:`ik_viewer.formats.bvh`'s and
:mod:`ik_viewer.formats.gltf`'s; this module only turns
the command line into those calls. Every user error is an
:class:`~ik_viewer.errors.IKViewerError` (``cli.main`` prints it and exits 2).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ik_viewer.errors import IKViewerError, shown_path
from ik_viewer.formats.bvh import frame_time_of, to_acclaim, write_asf
from ik_viewer.formats.gltf import GLTF_SUFFIXES, output_paths, write_into
from ik_viewer.formats.inputs import check_outputs, check_sidecars, load_inputs, write_acclaim, write_motion
from ik_viewer.model.skeleton import Motion, Pose

from .batch import Batch, Task, run_batch
from .common import batch_run_options, print_json, refuse_batch_options

SETTINGS = ("fps", "order", "names", "no_mesh")
"""The options that shape a conversion's output (the batch manifest records them)."""


def run(args: argparse.Namespace) -> int:
    """Run ``ik-viewer convert``: one file with ``--out``, or many (files, folders) with ``--out-dir``."""
    if args.into and args.out_dir:
        raise IKViewerError("--into goes with one file (--out); not with --out-dir")
    if args.out_dir:
        if args.amc:
            raise IKViewerError("--amc is for one file; with --out-dir --to asf, each .amc is named after its input")
        to = args.to or "bvh"
        _check_to(args, to)
        settings = {**{k: getattr(args, k) for k in SETTINGS}, "to": to}
        batch = Batch("convert", convert_task, settings, _summary, outputs=_OUTPUTS[to], check_outputs=_check_bins)
        return run_batch(batch_run_options(args), batch, args.inputs)
    refuse_batch_options(args, force=True)
    if len(args.inputs) > 2:
        raise IKViewerError("several inputs need --out-dir DIR (and no --out)")
    if not args.out:
        raise IKViewerError("--out OUT.bvh|OUT.asf|OUT.glb|OUT.gltf is needed (or --out-dir DIR for many files)")
    if args.to:
        raise IKViewerError("--to goes with --out-dir; with --out the extension says the format")
    args.input, args.motion = args.inputs[0], (args.inputs[1] if len(args.inputs) == 2 else None)
    written, frames = convert(args)
    if args.json:
        print_json({"input": args.motion or args.input, "frames": frames, "written": [str(p) for p in written]})
    print("wrote " + ", ".join(shown_path(p.resolve()) for p in written), file=sys.stderr)
    return 0


_OUTPUTS = {
    "bvh": lambda p: (p.with_suffix(".bvh"),),
    "asf": lambda p: (p.with_suffix(".asf"), p.with_suffix(".amc")),
    "glb": lambda p: tuple(output_paths(p.with_suffix(".glb"))),
    "gltf": lambda p: tuple(output_paths(p.with_suffix(".gltf"))),  # and its .bin
}
"""``--to``: the files written for an input mirrored to ``DIR/REL``."""


def _check_to(args: argparse.Namespace, to: str) -> None:
    """The options that ``--to`` cannot take, refused before any file (as :func:`convert` would refuse each)."""
    if to == "asf" and (args.order or args.fps is not None or args.names != "asf" or args.no_mesh):
        raise IKViewerError("--order, --fps and --names apply to BVH output only, --no-mesh to glTF")
    if to in ("glb", "gltf") and (args.order or args.names != "asf"):
        raise IKViewerError("--order and --names apply to BVH output only")
    if to == "bvh" and args.no_mesh:
        raise IKViewerError("--no-mesh applies to glTF output (--to glb, --to gltf) only")


def _check_bins(outputs: Sequence[str], force: bool) -> None:
    """A batch's ``.gltf`` outputs: no ``.bin`` of another file replaced without ``--force``."""
    if not force:
        check_sidecars(outputs, "--force")


def convert_task(task: Task) -> dict[str, Any]:
    """One file of a batch: :func:`convert` with the batch's settings; the manifest's report."""
    s = task.settings
    out, amc = task.outputs[0], (task.outputs[1] if s["to"] == "asf" else None)
    args = argparse.Namespace(
        **{k: s[k] for k in SETTINGS}, input=task.skeleton or task.motion, out=out, amc=amc, force=True
    )  # the run checked the .bin files before it started
    args.motion = task.motion if task.skeleton else None
    written, frames = convert(args)
    return {"input": task.motion, "frames": frames, "written": [str(p) for p in written]}


def _summary(report: dict[str, Any]) -> str:
    return f"{report['input']}: {report['frames']} frames; wrote {', '.join(report['written'])}"


def convert(args: argparse.Namespace) -> tuple[list[Path], int]:
    """Convert ``args.input`` (and ``args.motion``) to ``args.out`` (and ``args.amc``); the files written
    and the motion's frames (a pose: 1).

    Every option and output name is checked before anything is written: no
    output may be an input (or the other output), nor a ``.bin`` that is not the replaced
    ``.gltf``'s own (unless ``args.force``), ``--fps`` must give a finite
    ``Frame Time``, and the ASF/AMC pair is written both or neither. A BVH
    input without frames converts to a BVH without frames; to ASF/AMC it is
    refused with ``--amc`` (an AMC needs a frame), and gives the ASF alone without it;
    to glTF it is refused (an animation needs a key). ``--no-mesh`` applies to glTF only.
    """
    if args.amc and Path(args.amc).suffix.lower() != ".amc":
        raise IKViewerError(f"{args.amc}: --amc expects an .amc file name")
    if args.fps is not None:
        frame_time_of(args.fps)
    inputs = load_inputs(args.input, args.motion, animation=getattr(args, "animation", None), fps=args.fps)
    into = getattr(args, "into", None)
    character = load_inputs(into, None).files if into else ()
    check_outputs(
        [args.out, args.amc], inputs.files + character, replace_bin=args.force, force_flag="--force"
    )  # a .gltf's buffers are inputs too
    skel = inputs.skeleton
    motion: Motion | Pose
    if inputs.motion is not None:
        motion = inputs.motion
    elif inputs.is_bvh:  # a BVH file without frames
        motion = Motion(np.zeros((0, skel.n_dofs)), np.zeros(0, dtype=np.int64), frame_time=inputs.frame_time)
    else:
        motion = skel.rest_pose()
    out = Path(args.out)
    suffix = out.suffix.lower()
    written: list[Path] = [out]
    if args.no_mesh and (suffix not in GLTF_SUFFIXES or into):
        raise IKViewerError("--no-mesh applies to glTF output (.glb, .gltf) of our own body only, not with --into")
    if into:
        if suffix not in GLTF_SUFFIXES or args.amc or args.order or args.names != "asf":
            raise IKViewerError("--into writes the character's own glTF file: --out OUT.glb or OUT.gltf, alone")
        if not isinstance(motion, Motion):
            motion = Motion(motion.values[None], np.ones(1, dtype=np.int64))
        if len(motion) == 0:
            raise IKViewerError(f"{args.input}: has no frames, and a glTF animation needs at least one")
        if args.fps is not None:
            motion = Motion(motion.values, motion.frame_numbers, frame_time_of(args.fps))
        write_into(out, into, skel, motion, name=Path(args.motion or args.input).stem)
        written = output_paths(out)
    elif suffix in GLTF_SUFFIXES:
        if args.amc:
            raise IKViewerError("--amc goes with --out OUT.asf; a glTF file holds its own motion")
        if args.order or args.names != "asf":
            raise IKViewerError("--order and --names apply to BVH output only")
        if isinstance(motion, Motion) and len(motion) == 0:
            raise IKViewerError(f"{args.input}: has no frames, and a glTF animation needs at least one")
        write_motion(out, skel, motion, fps=args.fps, mesh=not args.no_mesh)
        written = output_paths(out)
    elif suffix == ".bvh":
        if args.amc:
            raise IKViewerError("--amc goes with --out OUT.asf; a BVH file holds its own motion")
        names = None if args.names == "asf" else args.names
        write_motion(out, skel, motion, order=args.order, fps=args.fps, names=names)
    elif suffix == ".asf":
        if not inputs.is_bvh and inputs.gltf is None:
            raise IKViewerError(f"{args.input}: already ASF/AMC; convert writes ASF/AMC from a BVH or glTF file")
        if args.order or args.fps is not None or args.names != "asf":
            raise IKViewerError("--order, --fps and --names apply to BVH output only")
        asf_skel = to_acclaim(skel)
        if args.amc:
            if isinstance(motion, Motion) and len(motion) == 0:
                raise IKViewerError(
                    f"{args.input}: has no frames, and an AMC needs at least one; give no --amc to write the ASF alone"
                )
            write_acclaim(out, args.amc, asf_skel, motion)
            written.append(Path(args.amc))
        else:
            write_asf(out, asf_skel)
            print("note: no --amc given, so the motion was not written", file=sys.stderr)
    else:
        raise IKViewerError(f"{args.out}: expected an output file ending in .bvh, .asf, .glb or .gltf")
    return written, len(motion) if isinstance(motion, Motion) else 1
