"""Foot-skate cleanup: each planted foot point held at one world position per span.

For every span of every point (:mod:`ik_viewer.edit.contacts`) there is a *pin*, the median of
the point's positions over the span; the point's target eases from where the foot is to the pin
over the span's first and last frames, and the points of one foot move together, rigidly
(:mod:`~ik_viewer.edit.feet.targets`). Each leg is then solved alone, from its thigh to its
points, each frame from its own original pose and to convergence, limits inside the solve; the
root moves only where a pin is out of the leg's reach with its knee bent, by one smooth offset
per run of planted frames; and the joint change fades in and out over ``blend`` around each run
(:mod:`~ik_viewer.edit.feet.solve`). The upper body and the root rotation are never changed, and
every frame further than ``blend`` from a span (and from a root offset) keeps every value bit for bit.

The modules: :mod:`~ik_viewer.edit.feet.targets` (the feet, the pins and the targets),
:mod:`~ik_viewer.edit.feet.solve` (the legs' solves and the fades) and
:mod:`~ik_viewer.edit.feet.report` (what a cleanup did); :func:`clean_foot_skate` here runs the three.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ik_viewer.edit.contacts import Contacts, check_fps, check_motion, detect_contacts, point_positions
from ik_viewer.errors import IKViewerError, SettingsError
from ik_viewer.ik import IKSettings
from ik_viewer.model.humanoid import metres_per_unit_of
from ik_viewer.model.skeleton import Motion, Skeleton

from .report import CleanupReport, cleanup_report, slide_mm
from .solve import ROOT_FADE_SECONDS, ROOT_SLACK_M, cleanup_settings, root_offsets, shift_root, solve_legs
from .targets import Foot, FootTargets, feet_of, foot_moves, foot_targets

__all__ = [
    "CleanupReport",
    "Foot",
    "FootTargets",
    "clean_foot_skate",
    "cleanup_report",
    "cleanup_settings",
    "feet_of",
    "foot_moves",
    "foot_targets",
    "slide_mm",
    "root_offsets",
    "solve_legs",
]


def clean_foot_skate(
    skel: Skeleton,
    motion: Motion,
    contacts: Contacts | None = None,
    blend: float = 0.1,
    root: bool = True,
    *,
    fps: float = 120.0,
    settings: IKSettings | None = None,
) -> tuple[Motion, CleanupReport]:
    """Pin the planted feet: the cleanup of the module docstring.

    Args:
        skel: The skeleton.
        motion: The motion (not changed).
        contacts: The spans to pin; default :func:`detect_contacts` with its defaults at ``fps``.
        blend: Seconds over which the change fades in before and out after each span.
        root: Let the root translation move where a pin is out of the leg's reach with its knee
            bent (one smooth offset per run of planted frames); off, the root never moves.
        fps: Frames per second, when ``contacts`` is None (otherwise ``contacts.fps``).
        settings: Solver settings; default :func:`cleanup_settings`.

    Returns:
        The cleaned motion (same frame numbers) and a :class:`CleanupReport`.

    Raises:
        SettingsError: A negative or non-finite ``blend``, or a bad ``fps``.
        IKViewerError: A motion without frames, or contacts of another motion.
    """
    t0 = time.perf_counter()
    check_motion(motion)
    if not (math.isfinite(blend) and blend >= 0.0):
        raise SettingsError(f"blend must be a number of seconds >= 0, got {blend}")
    if contacts is None:
        contacts = detect_contacts(skel, motion, fps=check_fps(fps))
    if contacts.n_frames != len(motion):
        raise IKViewerError(f"the contacts are for {contacts.n_frames} frames, the motion has {len(motion)}")
    metres = metres_per_unit_of(skel)
    values0 = motion.values
    before = point_positions(skel, values0, contacts.points)
    feet = feet_of(skel, contacts.points)
    frames = blend * contacts.fps
    goal = foot_targets(skel, contacts, feet, before, before, frames)
    cfg = settings if settings is not None else cleanup_settings(skel, metres)
    values = solve_legs(skel, values0, contacts.points, feet, goal, cfg)
    if root:
        fade = ROOT_FADE_SECONDS * contacts.fps
        offsets = root_offsets(skel, values, contacts.points, feet, goal, fade, ROOT_SLACK_M / metres, contacts.up)
        moved = np.any(offsets != 0.0, axis=1)
        if moved.any():  # those frames again, the feet brought onto their pins from where the root now puts them
            start = shift_root(skel, values0, offsets)
            again = foot_targets(skel, contacts, feet, before, point_positions(skel, start, contacts.points), frames)
            values[moved] = solve_legs(skel, start, contacts.points, feet, again, cfg, moved)[moved]
    out = Motion(values, motion.frame_numbers, motion.frame_time)
    changed = np.flatnonzero(np.any(values != values0, axis=1))
    return out, cleanup_report(skel, contacts, values0, values, changed, before, goal.pins, metres, t0)
