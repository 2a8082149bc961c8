"""``ik-viewer render``: the scene drawn to a PNG offscreen (no display needed)."""

from __future__ import annotations

import argparse
import sys

from ik_viewer.errors import shown_path

from .common import warn, xyz


def run(args: argparse.Namespace) -> int:
    """Run ``ik-viewer render``; returns the exit status."""
    from ik_viewer.viewer.render.offscreen import render_png  # GL loads only for this command

    warned = render_png(
        args.skeleton,
        args.motion,
        frame=args.frame,
        target=xyz(args.target),
        out=args.out,
        size=args.size,
        animation=args.animation,
        mesh=not args.bones_only,
    )
    for warning in warned:
        warn(warning)
    print(f"wrote {shown_path(args.out)} ({args.size[0]}x{args.size[1]})", file=sys.stderr)
    return 0
