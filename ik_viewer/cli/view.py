"""``ik-viewer view`` (the default command): the interactive viewer."""

from __future__ import annotations

import argparse
import sys

from .common import xyz


def run(args: argparse.Namespace) -> int:
    """Run ``ik-viewer view``; returns the exit status once the window is closed."""
    from ik_viewer.viewer.app import run_view  # GL and the window load only for this command

    frame_ms = run_view(
        args.skeleton,
        args.motion,
        end=args.end,
        start=args.start,
        target=xyz(args.target),
        locks=tuple(args.lock),
        size=args.size,
        vsync=not args.no_vsync,
        dump_state=args.dump_state,
        animation=args.animation,
        mesh=not args.bones_only,
    )
    if args.verbose:
        print(f"median frame time {frame_ms:.2f} ms", file=sys.stderr)
    return 0
