"""The ``ik-viewer`` command line: :func:`main` and the one parser (:func:`build_parser`).

Each command is a module with one ``run(args) -> int``: :mod:`~ik_viewer.cli.view`
(the default), :mod:`~ik_viewer.cli.fk`, :mod:`~ik_viewer.cli.solve`,
:mod:`~ik_viewer.cli.render`, :mod:`~ik_viewer.cli.convert`, and the motion edits
:mod:`~ik_viewer.cli.contacts`, :mod:`~ik_viewer.cli.clean_feet` and
:mod:`~ik_viewer.cli.edit`; what they share is :mod:`~ik_viewer.cli.common`, and the
commands that write motions run many files with ``--out-dir`` through :mod:`~ik_viewer.cli.batch`. Every
error a user can cause is an :class:`~ik_viewer.errors.IKViewerError`, printed as
one line, ``error: FILE:LINE: message`` for a bad file, to stderr, with exit
status 2 (:func:`~ik_viewer.cli.common.error`).
"""

from __future__ import annotations

import argparse
import gc
import sys
import warnings
from collections.abc import Callable, Sequence

from ik_viewer.edit import CleanFeet, KeyPose
from ik_viewer.errors import IKViewerError
from ik_viewer.formats.bvh import ORDERS
from ik_viewer.ik import METHODS, IKSettings
from ik_viewer.model.skeleton import DEFAULT_FPS as FPS

from . import clean_feet, contacts, convert, edit, fk, render, retarget, solve, view
from .batch import executors
from .common import Parser, UsageError, error, lock_argument, parse_size, show_warning
from .fk import fk_json

__all__ = ["SUBCOMMANDS", "UsageError", "build_parser", "fk_json", "main"]

SUBCOMMANDS = ("view", "fk", "solve", "render", "convert", "contacts", "clean-feet", "retarget", "edit")
SOLVER_DEFAULTS = IKSettings()  # shown in --help only; the defaults themselves are IKSettings'
CLEAN = CleanFeet()  # the same for the cleanup's and the contacts' (and KeyPose's for a key)

GC_THRESHOLD = executors.GC_THRESHOLD  # (defined there: the batch workers apply it too)


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command; each subparser's ``func`` is its module's ``run``."""
    parser: argparse.ArgumentParser = Parser(
        prog="ik-viewer",
        description="Inverse-kinematics viewer for Acclaim ASF/AMC skeletons. "
        "With no subcommand, opens the viewer on the bundled skeleton.",
    )
    sub = parser.add_subparsers(dest="command", metavar="{" + ",".join(SUBCOMMANDS) + "}")

    def command(
        name: str, run: Callable[[argparse.Namespace], int], help: str, description: str | None = None
    ) -> argparse.ArgumentParser:
        p: argparse.ArgumentParser = sub.add_parser(name, help=help, description=description)
        p.set_defaults(func=run)
        return p

    def files(p: argparse.ArgumentParser, motion: bool = True) -> None:
        p.add_argument(
            "skeleton", nargs="?", metavar="SKELETON.asf|FILE.bvh", help="default: bundled humanoid; a .bvh holds both"
        )
        if motion:
            p.add_argument("motion", nargs="?", metavar="MOTION.amc")

    def edit_files(p: argparse.ArgumentParser, several: bool = False) -> None:
        if several:
            p.add_argument("skeleton", metavar="SKELETON.asf|FILE.bvh|FOLDER")
            p.add_argument("motions", nargs="*", metavar="MOTION.amc|FILE.bvh|FOLDER")
        else:
            p.add_argument("skeleton", metavar="SKELETON.asf|FILE.bvh")
            p.add_argument("motion", nargs="?", metavar="MOTION.amc")

    def per_bone(
        p: argparse.ArgumentParser, flag: str, values: Sequence[str], text: str, required: bool = False
    ) -> None:
        """A repeatable ``FLAG BONE V1 V2 V3``."""
        p.add_argument(flag, nargs=4, action="append", required=required, metavar=("BONE", *values), help=text)

    def lock(p: argparse.ArgumentParser) -> None:
        p.add_argument("--lock", action="append", type=lock_argument, default=[], metavar="BONE:rx,ry")

    def animation(p: argparse.ArgumentParser) -> None:
        """``--animation``: which of a glTF file's animations is the motion (every command that reads one)."""
        p.add_argument(
            "--animation",
            metavar="NAME|INDEX",
            help="a glTF file's animation, by name or 0-based index (default: the first)",
        )

    def json_flag(p: argparse.ArgumentParser) -> None:
        p.add_argument("--json", action="store_true", help="print one JSON object")

    def bones_only(p: argparse.ArgumentParser) -> None:
        """``--bones-only``: a glTF character drawn as its skeleton, without its mesh (``view``, ``render``)."""
        p.add_argument(
            "--bones-only", action="store_true", help="a glTF character's skeleton only, without its skinned mesh"
        )

    def batch_options(p: argparse.ArgumentParser, outputs: str = "the outputs", force: str = "") -> None:
        """The batch runner's options (``cli.batch.run_batch``): many files and folders into ``--out-dir``."""
        g = p.add_argument_group("many files (cli.batch)")
        g.add_argument("--out-dir", metavar="DIR", help=f"folder for {outputs}, mirroring the inputs' folders")
        g.add_argument(
            "--glob",
            action="append",
            metavar="PATTERN",
            help="file names to take from input folders, any case; repeat for several (default: *.amc and *.bvh)",
        )
        g.add_argument("--jobs", type=int, default=1, metavar="N", help="local processes (1; at most the CPUs)")
        g.add_argument(
            "--scheduler", metavar="tcp://HOST:PORT", help="run on this Dask cluster (pip install 'ik-viewer[cluster]')"
        )
        g.add_argument("--force", action="store_true", help="redo files whose outputs are up to date" + force)

    def detection(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--points", metavar="BONE,...", help="foot bones whose end points are tracked (default: balls and toe tips)"
        )
        p.add_argument("--height", type=float, metavar="M", help=f"metres above the ground ({CLEAN.height:g})")
        p.add_argument("--speed", type=float, metavar="M/S", help=f"horizontal speed ({CLEAN.speed:g})")
        p.add_argument("--fps", type=float, metavar="F", help=f"frames per second (default: a BVH's own, else {FPS:g})")

    p = command("view", view.run, help="open the interactive viewer (the default)")
    files(p)
    p.add_argument("--end", metavar="BONE", help="effector bone")
    p.add_argument("--start", metavar="BONE", help="last movable bone of the chain")
    p.add_argument("--target", nargs=3, type=float, metavar=("X", "Y", "Z"), help="target, file units")
    lock(p)
    p.add_argument(
        "--size", type=parse_size, metavar="WxH", help="window size (default: the size it had last, else 1280x720)"
    )
    p.add_argument("--no-vsync", action="store_true", help="do not wait for vertical sync")
    p.add_argument("--dump-state", metavar="FILE", help="write the final state as JSON on exit")
    p.add_argument("--verbose", action="store_true", help="print the median frame time on exit")
    animation(p)
    bones_only(p)

    p = command("fk", fk.run, help="print world joint positions for one frame")
    files(p)
    p.add_argument("--frame", type=int, metavar="N", help="frame number as written in the AMC (BVH: 1..N)")
    animation(p)
    json_flag(p)

    p = command("solve", solve.run, help="solve IK once and print the result")
    files(p, motion=False)
    p.add_argument("--amc", metavar="MOTION.amc", help="start from a frame of this motion")
    p.add_argument("--frame", type=int, metavar="N", help="frame number as written in the AMC (BVH: 1..N)")
    animation(p)
    per_bone(p, "--target", "XYZ", "effector bone and its target, file units; repeat for several effectors")
    per_bone(
        p,
        "--orient",
        ("RX", "RY", "RZ"),
        "orientation target of the bone's frame: XYZ Euler degrees about the world axes, x first "
        "(as the ASF axis line); alone or with --target for the same bone",
    )
    per_bone(
        p, "--pole", "XYZ", "pole target: the joint at BONE's start (elbow, knee) bends towards the point, file units"
    )
    p.add_argument(
        "--stiffness",
        action="append",
        metavar="BONE=VALUE",
        help="stiffness of the bone's DOFs (> 0; 1: normal); spine bones default to "
        f"{SOLVER_DEFAULTS.spine_stiffness:g}",
    )
    p.add_argument(
        "--orientation-weight",
        type=float,
        help=f"metres per radian of orientation error, default: {SOLVER_DEFAULTS.orientation_weight}",
    )
    p.add_argument(
        "--spine-stiffness",
        type=float,
        help=f"default stiffness of spine bones, default: {SOLVER_DEFAULTS.spine_stiffness:g}",
    )
    p.add_argument("--start", metavar="BONE", help="last movable bone (default: root)")
    lock(p)
    # Every solver option defaults to None: unset ones keep IKSettings' own defaults.
    p.add_argument("--method", choices=METHODS, help=f"default: {SOLVER_DEFAULTS.method}")
    p.add_argument("--step", type=float, help=f"in (0, 1], default: {SOLVER_DEFAULTS.step}")
    p.add_argument("--epsilon", type=float, help=f"file units, default: {SOLVER_DEFAULTS.epsilon}")
    p.add_argument("--max-iterations", type=int, help=f"default: {SOLVER_DEFAULTS.max_iterations}")
    p.add_argument("--damping", type=float, help=f"dls damping factor, default: {SOLVER_DEFAULTS.damping}")
    p.add_argument("--no-limits", action="store_true", help="ignore the ASF joint limits")
    json_flag(p)
    p.add_argument(
        "--out",
        "--out-amc",
        dest="out",
        metavar="FILE",
        help="write the solved pose as a one-frame .amc, .bvh, .glb or .gltf",
    )

    p = command("render", render.run, help="draw the scene to a PNG offscreen (no display needed)")
    files(p)
    p.add_argument("--frame", type=int, metavar="N", help="frame number as written in the AMC")
    p.add_argument("--target", nargs=3, type=float, metavar=("X", "Y", "Z"))
    p.add_argument("--out", required=True, metavar="FILE.png")
    animation(p)
    p.add_argument("--size", type=parse_size, default=(1280, 720), metavar="WxH")
    bones_only(p)

    p = command(
        "convert",
        convert.run,
        help="convert between ASF/AMC and BVH, or either to glTF 2.0",
        description="Convert ASF/AMC to BVH, BVH to BVH (another rotation order or names), BVH to ASF/AMC, "
        "or either to glTF 2.0 (.glb, or .gltf with a .bin beside it: joints, skin, animation, a simple body). "
        "FK of the result equals FK of the input to rounding.",
    )
    p.add_argument(
        "inputs",
        nargs="+",
        metavar="IN.asf [IN.amc] | IN.bvh | FOLDER",
        help="an ASF and its AMC, or a BVH file; with --out-dir, any number of files and folders",
    )
    p.add_argument("--out", metavar="OUT.bvh|OUT.asf|OUT.glb|OUT.gltf")
    p.add_argument("--amc", metavar="OUT.amc", help="with --out OUT.asf: where the motion goes")
    p.add_argument(
        "--fps", type=float, help="BVH or glTF frames per second (default: the BVH's own Frame Time, else 120)"
    )
    p.add_argument("--no-mesh", action="store_true", help="glTF: the skeleton and its animation without the body")
    p.add_argument(
        "--into",
        metavar="CHARACTER.glb",
        help="glTF output: the character's own file (meshes, materials, skins kept) with the motion added as an "
        "animation; the motion's skeleton names the character's joints (a BVH converted from it)",
    )
    animation(p)
    p.add_argument(
        "--order",
        type=str.upper,
        choices=ORDERS,
        help="BVH rotation channel order (default: ZYX from ASF; a BVH keeps its own channels)",
    )
    p.add_argument(
        "--names", choices=("asf", "motionbuilder"), default="asf", help="BVH joint names (default: as written)"
    )
    batch_options(p, "the converted files", "; also (one file too) replace a .bin that no .gltf there names")
    p.add_argument(
        "--to",
        choices=("bvh", "asf", "glb", "gltf"),
        help="with --out-dir: the format of each output: bvh, asf (an .asf and its .amc; from BVH input), "
        "glb or gltf (with its .bin)",
    )
    json_flag(p)

    p = command("contacts", contacts.run, help="print the planted spans of each foot point")
    edit_files(p)
    detection(p)
    animation(p)
    json_flag(p)

    p = command("clean-feet", clean_feet.run, help="pin planted feet that slide (foot-skate cleanup)")
    edit_files(p, several=True)
    p.add_argument(
        "--out",
        metavar="OUT.amc|OUT.bvh|OUT.glb",
        help="the cleaned motion (one motion): AMC, BVH or glTF by extension",
    )
    batch_options(p, "the cleaned motions")
    detection(p)
    p.add_argument("--blend", type=float, metavar="SECONDS", help=f"fade around each span ({CLEAN.blend:g})")
    p.add_argument(
        "--root",
        action="store_true",
        help="let the root drop where a held foot is out of the leg's reach (off: the root is never moved)",
    )
    p.add_argument("--no-root", action="store_true", help="never move the root (the default)")
    animation(p)
    p.add_argument("--json", action="store_true", help="print one JSON line per motion")

    p = command("retarget", retarget.run, help="put a motion on another character's skeleton, feet kept planted")
    p.add_argument(
        "source",
        nargs="+",
        metavar="SOURCE",
        help="SOURCE.asf SOURCE.amc, or SOURCE.bvh; with --out-dir, files and folders",
    )
    p.add_argument(
        "--to",
        required=True,
        metavar="TARGET.bvh|TARGET.asf|CHARACTER.glb",
        help="the character's skeleton, or its glTF/VRM file",
    )
    p.add_argument(
        "--out",
        metavar="OUT.bvh|OUT.amc|OUT.glb",
        help="the target's motion, one source (AMC for an ASF target; a glTF character's own file with the "
        "motion added, for .glb/.gltf)",
    )
    p.add_argument(
        "--replace-animations",
        action="store_true",
        help="a glTF character written as .glb/.gltf: drop its own animations (default: kept)",
    )
    p.add_argument("--map", metavar="MAP.json", help='bone map {"map": {"<source bone>": "<target bone>"}}')
    p.add_argument("--save-map", metavar="MAP.json", help="write the map used (the automatic one, or --map's)")
    p.add_argument("--no-feet", action="store_true", help="do not pin the target's feet on the source's contacts")
    p.add_argument("--hands", action="store_true", help="hold the hands on the source's hand paths, scaled")
    p.add_argument(
        "--root-motion",
        choices=("ground", "hips"),
        help="a target with a ground root above its pelvis: it carries the path and heading (ground, the "
        "default unless the map maps it), or stays at rest and the pelvis carries all (hips)",
    )
    p.add_argument("--limits", action="store_true", help="hold an ASF target's joint limits (counted either way)")
    p.add_argument("--fps", type=float, metavar="F", help="frames per second (default: a BVH's own, else 120)")
    animation(p)
    batch_options(p, "the retargeted motions")
    json_flag(p)

    p = command("edit", edit.run, help="key one frame with IK, faded over a window of frames")
    edit_files(p, several=True)
    p.add_argument("--frame", type=int, required=True, metavar="N", help="frame number as written")
    per_bone(p, "--target", "XYZ", "file units", required=True)
    p.add_argument("--start", metavar="BONE", help="last movable bone (default: root)")
    lock(p)
    p.add_argument(
        "--window", nargs=2, type=int, metavar=("BEFORE", "AFTER"), help="frames ({} {})".format(*KeyPose.window)
    )
    p.add_argument("--out", metavar="OUT.amc|OUT.bvh|OUT.glb", help="AMC, BVH or glTF (.glb, .gltf)")
    animation(p)
    batch_options(p, "the edited motions")
    json_flag(p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ik-viewer`` (``argv`` default: ``sys.argv[1:]``; no known command first: ``view``); the exit status."""
    warnings.showwarning = show_warning
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0] not in SUBCOMMANDS and argv[0] not in ("-h", "--help")):
        argv.insert(0, "view")
    thresholds = gc.get_threshold()
    gc.set_threshold(GC_THRESHOLD, *thresholds[1:])
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args))
    except UsageError as e:
        command = f"ik-viewer {argv[0]}" if argv[0] in SUBCOMMANDS else "ik-viewer"
        return error(f"{e} (see {command} --help)")
    except IKViewerError as e:
        return error(e)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0
    finally:
        gc.set_threshold(*thresholds)


if __name__ == "__main__":
    sys.exit(main())
