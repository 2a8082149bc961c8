"""The ``ik-viewer`` command line.

Subcommands: ``view`` (the default), ``fk``, ``solve``, ``render``, ``convert``
(:mod:`ik_viewer.cli.convert`), and the motion edits ``contacts``, ``clean-feet``
and ``edit`` (:mod:`ik_viewer.cli.edit`). Every
error a user can cause prints one line, ``error: FILE:LINE: message`` for a
bad file, to stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence
from typing import NoReturn

from ik_viewer.errors import IKViewerError
from ik_viewer.formats.inputs import LockSpec, load_inputs, parse_lock, start_pose
from ik_viewer.ik import METHODS, IKSettings
from ik_viewer.model.fk import bone_frames
from ik_viewer.model.skeleton import Pose, Skeleton

from .convert import add_parser as add_convert_parser
from .edit import add_parsers as add_edit_parsers
from .solve import add_pose_arguments, print_json, run_solve

SUBCOMMANDS = ("view", "fk", "solve", "render", "convert", "contacts", "clean-feet", "edit")
SOLVER_DEFAULTS = IKSettings()  # shown in --help only; the defaults themselves are IKSettings'


def lock_argument(text: str) -> LockSpec:
    """``--lock BONE:rx,ry`` for argparse (:func:`~ik_viewer.formats.inputs.parse_lock`; names are checked later)."""
    try:
        return parse_lock(text)
    except IKViewerError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


MAX_SIZE = 16384
"""The largest ``--size`` side: the largest image OpenGL drivers commonly allow
(``render`` also checks the driver's own limits)."""


def parse_size(text: str) -> tuple[int, int]:
    """``"1280x720"`` -> ``(1280, 720)``; each side 1 to :data:`MAX_SIZE`."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive size, got {text!r}")
    if w > MAX_SIZE or h > MAX_SIZE:
        raise argparse.ArgumentTypeError(f"expected at most {MAX_SIZE}x{MAX_SIZE}, got {text!r}")
    return w, h


def _xyz(values: Sequence[float] | None) -> tuple[float, float, float] | None:
    return None if values is None else (values[0], values[1], values[2])


def _end_bone(skel: Skeleton, index: int) -> int:
    """The bone whose end is where ``fk`` reports bone ``index`` ending.

    A bone with length, or an ASF bone, ends at its own end. A BVH joint whose
    children sit at different offsets has length zero (see ``ik_viewer.formats.bvh``):
    it ends at its End Site if it has one, else at its first child's position
    (the end of the helper leading there, or its own end for a child at offset zero).
    """
    b = skel.bones[index]
    kids = [skel.bones[c] for c in skel.children(index)]
    if b.length > 0 or not kids:
        return index
    ends = [k for k in kids if k.helper == "end"]
    first = ends[0] if ends else kids[0]
    return first.index if first.helper else index


def fk_json(skel: Skeleton, pose: Pose, frame: int | None) -> dict[str, object]:
    """The ``ik-viewer fk --json`` object: ``{"frame", "bones": {name: {"start", "end"}}}``.

    One entry per bone as the file names it (ASF bones, BVH joints; never the
    BVH reader's helper bones).
    """
    fr = bone_frames(skel, pose.values)
    bones = {
        b.name: {"start": fr.start_world[b.index].tolist(), "end": fr.end_world[_end_bone(skel, b.index)].tolist()}
        for b in skel.bones
        if not b.helper
    }
    return {"frame": frame, "bones": bones}


def _cmd_fk(args: argparse.Namespace) -> int:
    inputs = load_inputs(args.skeleton, args.motion)
    start = start_pose(inputs.skeleton, inputs.motion, args.frame)
    out = fk_json(inputs.skeleton, start.pose, start.frame)
    if inputs.warning:  # a BVH file without frames: the rest pose
        print(f"warning: {inputs.warning}", file=sys.stderr)
    if args.json:
        print_json(out)
    else:
        bones: dict[str, dict[str, list[float]]] = out["bones"]  # type: ignore[assignment]
        for name, se in bones.items():
            end = se["end"]
            print(f"{name:>20s}  {end[0]: .6f} {end[1]: .6f} {end[2]: .6f}")
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    from ik_viewer.viewer.app import run_view  # GL and the window load only for this command

    frame_ms = run_view(
        args.skeleton,
        args.motion,
        end=args.end,
        start=args.start,
        target=_xyz(args.target),
        locks=tuple(args.lock),
        size=args.size,
        vsync=not args.no_vsync,
        dump_state=args.dump_state,
    )
    print(f"median frame time {frame_ms:.2f} ms", file=sys.stderr)
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from ik_viewer.viewer.render.offscreen import render_png  # GL loads only for this command

    warned = render_png(
        args.skeleton, args.motion, frame=args.frame, target=_xyz(args.target), out=args.out, size=args.size
    )
    for warning in warned:
        print(f"warning: {warning}", file=sys.stderr)
    print(f"wrote {args.out} ({args.size[0]}x{args.size[1]})", file=sys.stderr)
    return 0


class UsageError(IKViewerError):
    """A command line that argparse rejects (an unknown option, ``--frame 1.5``)."""


class _Parser(argparse.ArgumentParser):
    """argparse that raises :class:`UsageError` instead of printing the usage and exiting,
    so a mistake is one ``error:`` line like every other (subparsers are of this class too)."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    parser: argparse.ArgumentParser = _Parser(
        prog="ik-viewer",
        description="Inverse-kinematics viewer for Acclaim ASF/AMC skeletons. "
        "With no subcommand, opens the viewer on the bundled skeleton.",
    )
    sub = parser.add_subparsers(dest="command", metavar="{" + ",".join(SUBCOMMANDS) + "}")

    def files(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "skeleton", nargs="?", metavar="SKELETON.asf|FILE.bvh", help="default: bundled humanoid; a .bvh holds both"
        )
        p.add_argument("motion", nargs="?", metavar="MOTION.amc")

    view = sub.add_parser("view", help="open the interactive viewer (the default)")
    files(view)
    view.add_argument("--end", metavar="BONE", help="effector bone")
    view.add_argument("--start", metavar="BONE", help="last movable bone of the chain")
    view.add_argument("--target", nargs=3, type=float, metavar=("X", "Y", "Z"), help="target, file units")
    view.add_argument("--lock", action="append", type=lock_argument, default=[], metavar="BONE:rx,ry")
    view.add_argument("--size", type=parse_size, default=(1280, 720), metavar="WxH")
    view.add_argument("--no-vsync", action="store_true", help="do not wait for vertical sync")
    view.add_argument("--dump-state", metavar="FILE", help="write the final state as JSON on exit")
    view.set_defaults(func=_cmd_view)

    fk = sub.add_parser("fk", help="print world joint positions for one frame")
    files(fk)
    fk.add_argument("--frame", type=int, metavar="N", help="frame number as written in the AMC (BVH: 1..N)")
    fk.add_argument("--json", action="store_true", help="print one JSON object")
    fk.set_defaults(func=_cmd_fk)

    solve = sub.add_parser("solve", help="solve IK once and print the result")
    solve.add_argument(
        "skeleton", nargs="?", metavar="SKELETON.asf|FILE.bvh", help="default: bundled humanoid; a .bvh holds both"
    )
    solve.add_argument("--amc", metavar="MOTION.amc", help="start from a frame of this motion")
    solve.add_argument("--frame", type=int, metavar="N", help="frame number as written in the AMC (BVH: 1..N)")
    solve.add_argument(
        "--target",
        nargs=4,
        action="append",
        metavar=("BONE", "X", "Y", "Z"),
        help="effector bone and its target, file units; repeat for several effectors",
    )
    add_pose_arguments(solve)
    solve.add_argument("--start", metavar="BONE", help="last movable bone (default: root)")
    solve.add_argument("--lock", action="append", type=lock_argument, default=[], metavar="BONE:rx,ry")
    # Every solver option defaults to None: unset ones keep IKSettings' own defaults.
    solve.add_argument("--method", choices=METHODS, help=f"default: {SOLVER_DEFAULTS.method}")
    solve.add_argument("--step", type=float, help=f"in (0, 1], default: {SOLVER_DEFAULTS.step}")
    solve.add_argument("--epsilon", type=float, help=f"file units, default: {SOLVER_DEFAULTS.epsilon}")
    solve.add_argument("--max-iterations", type=int, help=f"default: {SOLVER_DEFAULTS.max_iterations}")
    solve.add_argument("--damping", type=float, help=f"dls damping factor, default: {SOLVER_DEFAULTS.damping}")
    solve.add_argument("--no-limits", action="store_true", help="ignore the ASF joint limits")
    solve.add_argument("--json", action="store_true", help="print one JSON object")
    solve.add_argument(
        "--out", "--out-amc", dest="out", metavar="FILE", help="write the solved pose as a one-frame .amc or .bvh"
    )
    solve.set_defaults(func=run_solve)

    render = sub.add_parser("render", help="draw the scene to a PNG offscreen (no display needed)")
    files(render)
    render.add_argument("--frame", type=int, metavar="N", help="frame number as written in the AMC")
    render.add_argument("--target", nargs=3, type=float, metavar=("X", "Y", "Z"))
    render.add_argument("--out", required=True, metavar="FILE.png")
    render.add_argument("--size", type=parse_size, default=(1280, 720), metavar="WxH")
    render.set_defaults(func=_cmd_render)

    add_convert_parser(sub)
    add_edit_parsers(sub, lock_argument)
    return parser


def _warn_in_one_line(message: Warning | str, category: type[Warning], *_: object, **__: object) -> None:
    """Warnings (a BVH file with several ROOTs, say) as ``warning: message``, not Python's two lines."""
    print(f"warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    warnings.showwarning = _warn_in_one_line
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0] not in SUBCOMMANDS and argv[0] not in ("-h", "--help")):
        argv.insert(0, "view")
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args))
    except UsageError as e:
        command = f"ik-viewer {argv[0]}" if argv[0] in SUBCOMMANDS else "ik-viewer"
        print(f"error: {e} (see {command} --help)", file=sys.stderr)
        return 2
    except IKViewerError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
