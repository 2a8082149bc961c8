"""``ik-viewer contacts``, ``clean-feet`` and ``edit``: motion editing from the command line.

Every user error is an :class:`~ik_viewer.errors.IKViewerError`, which
``cli.main`` prints as one ``error: ...`` line with status 2. With several
motions, ``clean-feet`` reports a bad file on its own line and goes on with
the others, then exits with status 2.
"""

from __future__ import annotations

import argparse
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from ik_viewer.edit import clean_foot_skate, detect_contacts, solve_key
from ik_viewer.errors import IKViewerError
from ik_viewer.formats.bvh import frame_time_of
from ik_viewer.formats.inputs import (
    Inputs,
    check_outputs,
    is_bvh_path,
    load_inputs,
    motion_format,
    resolve_locks,
    write_motion,
)
from ik_viewer.model.fk import forward_kinematics
from ik_viewer.model.skeleton import Motion

from .solve import parse_targets, print_json

DEFAULT_FPS = 120.0
Job = tuple[str, str, str, list[str] | None, dict[str, Any]]
"""One ``clean-feet`` file: skeleton, motion, output, foot points, settings."""


def _points(text: str | None) -> list[str] | None:
    return None if text is None else [p.strip() for p in text.split(",") if p.strip()]


def _motion_inputs(skeleton: str | None, motion: str | None) -> tuple[Inputs, Motion]:
    """The skeleton and the motion: an ASF and an AMC, or one BVH file (given as either)."""
    if motion is not None and is_bvh_path(motion):
        skeleton, motion = motion, None
    inputs = load_inputs(skeleton, motion)
    return inputs, inputs.require_motion()


def _fps(given: float | None, motion: Motion) -> float:
    """``--fps`` (checked as ``convert`` checks it: a finite frame time), else the motion's own rate
    (a BVH ``Frame Time``), else 120."""
    if given is not None:
        frame_time_of(given)
        return given
    return 1.0 / motion.frame_time if motion.frame_time else DEFAULT_FPS


def _detect(args: argparse.Namespace, inputs: Inputs, motion: Motion) -> Any:
    return detect_contacts(
        inputs.skeleton, motion, _points(args.points), height=args.height, speed=args.speed, fps=_fps(args.fps, motion)
    )


def cmd_contacts(args: argparse.Namespace) -> int:
    """``ik-viewer contacts``."""
    inputs, motion = _motion_inputs(args.skeleton, args.motion)
    contacts = _detect(args, inputs, motion)
    spans = contacts.frame_numbers(motion)
    if args.json:
        print_json({"fps": contacts.fps, "points": spans})
        return 0
    for point, frames in spans.items():
        text = ", ".join(f"{a}-{b}" for a, b in frames) or "none"
        print(f"{point:>12s}  {len(frames)} spans: {text}")
    return 0


def clean_file(
    skeleton: str, motion_path: str, out: str, points: list[str] | None, settings: dict[str, Any]
) -> dict[str, Any]:
    """Clean one motion and write it; the ``clean-feet --json`` object (a process pool worker)."""
    inputs, motion = _motion_inputs(skeleton, motion_path)
    motion_format(out, inputs.skeleton)  # a bad output name fails before the cleanup
    fps = _fps(settings["fps"], motion)
    contacts = detect_contacts(
        inputs.skeleton, motion, points, height=settings["height"], speed=settings["speed"], fps=fps
    )
    cleaned, report = clean_foot_skate(inputs.skeleton, motion, contacts, settings["blend"], settings["root"])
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


def _clean_or_error(job: Job) -> dict[str, Any] | str:
    try:
        return clean_file(*job)
    except IKViewerError as e:
        return str(e)


def worker_count(asked: int, files: int) -> int:
    """Processes for ``clean-feet --jobs``: ``min(asked, files, CPUs this process may use)``."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cpus = os.cpu_count() or 1
    return max(1, min(asked, files, cpus))


def _in_pool(workers: int, jobs: list[Job]) -> list[dict[str, Any] | str]:
    """Each job's result (or error text) from a pool of ``workers`` processes.

    Raises:
        IKViewerError: The pool could not start its processes, or one died.
    """
    try:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            return list(pool.map(_clean_or_error, jobs))
    except (OSError, BrokenProcessPool) as e:
        raise IKViewerError(f"cannot run {workers} worker processes: {getattr(e, 'strerror', None) or e}") from None


def _summary(r: dict[str, Any]) -> str:
    return (
        f"{r['motion']}: {r['frames']} frames, {r['spans']} planted spans, slide "
        f"{r['slide_before_mm']:.3g} -> {r['slide_after_mm']:.3g} mm per planted frame, "
        f"{r['changed_frames']} frames changed, {r['seconds']:.2f} s; wrote {r['out']}"
    )


def cmd_clean_feet(args: argparse.Namespace) -> int:
    """``ik-viewer clean-feet``: one motion with ``--out``, or several with ``--out-dir``."""
    motions: list[str] = list(args.motions)
    if is_bvh_path(args.skeleton):  # BVH files each hold their own skeleton
        motions.insert(0, args.skeleton)
    if not motions:
        raise IKViewerError("a motion (AMC) file is needed")
    if len(motions) > 1 or args.out_dir:
        if args.out or not args.out_dir:
            raise IKViewerError("several motions need --out-dir DIR (and no --out)")
        out_dir = Path(args.out_dir)
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise IKViewerError(f"cannot create {out_dir}: {e.strerror or e}") from None
        outs = [str(out_dir / Path(m).name) for m in motions]
    elif not args.out:
        raise IKViewerError("--out OUT.amc is needed")
    else:
        outs = [args.out]
    if args.jobs < 1:
        raise IKViewerError(f"--jobs must be >= 1, got {args.jobs}")
    # Before anything is written: no two motions go to one output (A/walk.amc and
    # B/walk.amc), and no output is an input (an --out-dir that is the inputs' folder).
    first_to: dict[str, str] = {}
    for m, o in zip(motions, outs):
        other = first_to.setdefault(os.path.normcase(os.path.abspath(o)), m)
        if other != m:
            raise IKViewerError(
                f"{other} and {m} would both be written to {o}; give the motions different names (nothing was written)"
            )
    check_outputs(outs, [None if is_bvh_path(args.skeleton) else args.skeleton, *motions])
    settings = {
        "height": args.height,
        "speed": args.speed,
        "fps": args.fps,
        "blend": args.blend,
        "root": not args.no_root,
    }
    jobs = [(args.skeleton, m, o, _points(args.points), settings) for m, o in zip(motions, outs)]
    if len(jobs) == 1:  # one file: its error is the command's error
        results: list[dict[str, Any] | str] = [clean_file(*jobs[0])]
    elif (workers := worker_count(args.jobs, len(jobs))) == 1:
        results = [_clean_or_error(j) for j in jobs]
    else:
        results = _in_pool(workers, jobs)
    failed = 0
    for r in results:
        if isinstance(r, str):
            print(f"error: {r}", file=sys.stderr)
            failed += 1
        elif args.json:
            print_json(r)
        else:
            print(_summary(r))
    return 2 if failed else 0


def cmd_edit(args: argparse.Namespace) -> int:
    """``ik-viewer edit``: key one frame with IK, the change faded over a window."""
    inputs, motion = _motion_inputs(args.skeleton, args.motion)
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


def add_parsers(sub: Any, lock_argument: Any) -> None:
    """The subparsers of ``contacts``, ``clean-feet`` and ``edit`` (``sub`` from ``add_subparsers``)."""

    def detection(p: argparse.ArgumentParser) -> None:
        p.add_argument("--points", metavar="BONE,...", help="foot bones whose end points are tracked")
        p.add_argument("--height", type=float, default=0.05, metavar="M", help="metres above the ground (0.05)")
        p.add_argument("--speed", type=float, default=0.5, metavar="M/S", help="horizontal speed (0.5)")
        p.add_argument("--fps", type=float, metavar="F", help="frames per second (default: a BVH's own, else 120)")

    contacts = sub.add_parser("contacts", help="print the planted spans of each foot point")
    contacts.add_argument("skeleton", metavar="SKELETON.asf|FILE.bvh")
    contacts.add_argument("motion", nargs="?", metavar="MOTION.amc")
    detection(contacts)
    contacts.add_argument("--json", action="store_true", help="print one JSON object")
    contacts.set_defaults(func=cmd_contacts)

    clean = sub.add_parser("clean-feet", help="pin planted feet that slide (foot-skate cleanup)")
    clean.add_argument("skeleton", metavar="SKELETON.asf|FILE.bvh")
    clean.add_argument("motions", nargs="*", metavar="MOTION.amc|FILE.bvh")
    clean.add_argument(
        "--out", metavar="OUT.amc|OUT.bvh", help="the cleaned motion (one motion), AMC or BVH by extension"
    )
    clean.add_argument("--out-dir", metavar="DIR", help="folder for the cleaned motions (several)")
    clean.add_argument("--jobs", type=int, default=1, metavar="N", help="processes for several motions (1)")
    detection(clean)
    clean.add_argument("--blend", type=float, default=0.1, metavar="SECONDS", help="fade around each span (0.1)")
    clean.add_argument("--no-root", action="store_true", help="keep the root translation")
    clean.add_argument("--json", action="store_true", help="print one JSON line per motion")
    clean.set_defaults(func=cmd_clean_feet)

    edit = sub.add_parser("edit", help="key one frame with IK, faded over a window of frames")
    edit.add_argument("skeleton", metavar="SKELETON.asf|FILE.bvh")
    edit.add_argument("motion", nargs="?", metavar="MOTION.amc")
    edit.add_argument("--frame", type=int, required=True, metavar="N", help="frame number as written")
    edit.add_argument(
        "--target", nargs=4, action="append", required=True, metavar=("BONE", "X", "Y", "Z"), help="file units"
    )
    edit.add_argument("--start", metavar="BONE", help="last movable bone (default: root)")
    edit.add_argument("--lock", action="append", type=lock_argument, default=[], metavar="BONE:rx,ry")
    edit.add_argument(
        "--window", nargs=2, type=int, default=[30, 30], metavar=("BEFORE", "AFTER"), help="frames (30 30)"
    )
    edit.add_argument("--out", required=True, metavar="OUT.amc|OUT.bvh")
    edit.add_argument("--json", action="store_true", help="print one JSON object")
    edit.set_defaults(func=cmd_edit)
