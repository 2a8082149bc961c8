"""``ik-viewer clean-feet``: pin planted feet that slide (foot-skate cleanup), one motion or several.

With several motions, a bad file is reported on its own ``error:`` line
(:func:`~ik_viewer.cli.common.error`) and the others go on; the command then
exits with status 2. With one, its error is the command's.
"""

from __future__ import annotations

import argparse
import os
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from ik_viewer.edit import clean_foot_skate, detect_contacts
from ik_viewer.errors import IKViewerError
from ik_viewer.formats.inputs import check_outputs, is_bvh_path, motion_format, write_motion

from .common import detection_fps, error, foot_points, motion_inputs, print_json

Job = tuple[str, str, str, list[str] | None, dict[str, Any]]
"""One ``clean-feet`` file: skeleton, motion, output, foot points, settings."""


def clean_file(
    skeleton: str, motion_path: str, out: str, points: list[str] | None, settings: dict[str, Any]
) -> dict[str, Any]:
    """Clean one motion and write it; the ``clean-feet --json`` object (a process pool worker)."""
    inputs, motion = motion_inputs(skeleton, motion_path)
    motion_format(out, inputs.skeleton)  # a bad output name fails before the cleanup
    fps = detection_fps(settings["fps"], motion)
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


def _outputs(args: argparse.Namespace, motions: list[str]) -> list[str]:
    """The output of each motion: ``--out`` for one, ``--out-dir`` (created) for several."""
    if len(motions) > 1 or args.out_dir:
        if args.out or not args.out_dir:
            raise IKViewerError("several motions need --out-dir DIR (and no --out)")
        out_dir = Path(args.out_dir)
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise IKViewerError(f"cannot create {out_dir}: {e.strerror or e}") from None
        return [str(out_dir / Path(m).name) for m in motions]
    if not args.out:
        raise IKViewerError("--out OUT.amc is needed")
    return [args.out]


def run(args: argparse.Namespace) -> int:
    """Run ``ik-viewer clean-feet``: one motion with ``--out``, or several with ``--out-dir``."""
    motions: list[str] = list(args.motions)
    if is_bvh_path(args.skeleton):  # BVH files each hold their own skeleton
        motions.insert(0, args.skeleton)
    if not motions:
        raise IKViewerError("a motion (AMC) file is needed")
    outs = _outputs(args, motions)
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
    jobs = [(args.skeleton, m, o, foot_points(args.points), settings) for m, o in zip(motions, outs)]
    if len(jobs) == 1:  # one file: its error is the command's error
        results: list[dict[str, Any] | str] = [clean_file(*jobs[0])]
    elif (workers := worker_count(args.jobs, len(jobs))) == 1:
        results = [_clean_or_error(j) for j in jobs]
    else:
        results = _in_pool(workers, jobs)
    status = 0
    for r in results:
        if isinstance(r, str):
            status = error(r)
        elif args.json:
            print_json(r)
        else:
            print(_summary(r))
    return status
