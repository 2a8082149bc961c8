"""``ik-viewer convert``: ASF/AMC to BVH, BVH to BVH, BVH to ASF/AMC, and either to glTF 2.0.

::

    ik-viewer convert IN.asf IN.amc --out OUT.bvh [--fps F] [--order ZYX] [--names asf|motionbuilder]
    ik-viewer convert IN.bvh --out OUT.bvh [--order ...]
    ik-viewer convert IN.bvh --out OUT.asf --amc OUT.amc
    ik-viewer convert IN.asf IN.amc --out OUT.glb|OUT.gltf [--fps F] [--no-mesh]
    ik-viewer convert IN.bvh --out OUT.glb|OUT.gltf [--no-mesh]

The conversions themselves are :mod:`ik_viewer.formats.bvh`'s and
:mod:`ik_viewer.formats.gltf`'s; this module only turns
the command line into those calls. Every user error is an
:class:`~ik_viewer.errors.IKViewerError` (``cli.main`` prints it and exits 2).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ik_viewer.errors import IKViewerError
from ik_viewer.formats.bvh import frame_time_of, to_acclaim, write_asf
from ik_viewer.formats.gltf import GLTF_SUFFIXES, output_paths
from ik_viewer.formats.inputs import check_outputs, load_inputs, write_acclaim, write_motion
from ik_viewer.model.skeleton import Motion, Pose


def run(args: argparse.Namespace) -> int:
    """Run ``ik-viewer convert``; returns the exit status.

    Every option and output name is checked before anything is written: no
    output may be an input (or the other output), ``--fps`` must give a finite
    ``Frame Time``, and the ASF/AMC pair is written both or neither. A BVH
    input without frames converts to a BVH without frames; to ASF/AMC it is
    refused with ``--amc`` (an AMC needs a frame), and gives the ASF alone without it;
    to glTF it is refused (an animation needs a key). ``--no-mesh`` applies to glTF only.
    """
    if args.amc and Path(args.amc).suffix.lower() != ".amc":
        raise IKViewerError(f"{args.amc}: --amc expects an .amc file name")
    if args.fps is not None:
        frame_time_of(args.fps)
    inputs = load_inputs(args.input, args.motion)
    check_outputs([args.out, args.amc], [inputs.skeleton_path, inputs.motion_path])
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
    if args.no_mesh and suffix not in GLTF_SUFFIXES:
        raise IKViewerError("--no-mesh applies to glTF output (.glb, .gltf) only")
    if suffix in GLTF_SUFFIXES:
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
        if not inputs.is_bvh:
            raise IKViewerError(f"{args.input}: already ASF/AMC; convert writes ASF/AMC from a BVH file")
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
    print("wrote " + ", ".join(str(p.resolve()) for p in written), file=sys.stderr)
    return 0
