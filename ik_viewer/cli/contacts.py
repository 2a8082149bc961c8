"""``ik-viewer contacts``: the planted spans of each foot point."""

from __future__ import annotations

import argparse

from ik_viewer.edit import detect_contacts

from .common import detection_fps, foot_points, motion_inputs, print_json


def run(args: argparse.Namespace) -> int:
    """Run ``ik-viewer contacts``; returns the exit status."""
    inputs, motion = motion_inputs(args.skeleton, args.motion, args.animation, args.fps)
    given = {k: getattr(args, k) for k in ("height", "speed") if getattr(args, k) is not None}
    contacts = detect_contacts(
        inputs.skeleton, motion, foot_points(args.points), fps=detection_fps(args.fps, motion), **given
    )
    spans = contacts.frame_numbers(motion)
    if args.json:
        print_json({"fps": contacts.fps, "points": spans})
        return 0
    for point, frames in spans.items():
        text = ", ".join(f"{a}-{b}" for a, b in frames) or "none"
        print(f"{point:>12s}  {len(frames)} spans: {text}")
    return 0
