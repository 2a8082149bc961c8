"""Foot-skate cleanup: each planted foot point held at one world position per span.

For every span of every point (:mod:`ik_viewer.edit.contacts`) there is a *pin*, the one
world position the point is held at. The points of one foot (points whose
bones lie on one path, such as ankle, ball and toe) move together: in each
frame the foot takes the rigid move (a rotation and a shift) that best fits
its planted points to their pins, weighted by the spans' weights (1 on the
span, fading to 0 over ``blend`` seconds on each side with
:func:`~ik_viewer.edit.falloff.span_weights`; the fades of two spans of one
point never overlap), and each planted point is then pulled the rest of the
way onto its own pin by its weight (:func:`~ik_viewer.edit.feet.targets.foot_targets`). A foot that turns
or rolls on the floor therefore keeps its shape, its targets do not
contradict one another, and a foot with no span near keeps its original
position.

All the frames whose weights are not all zero are solved together by
:func:`~ik_viewer.ik.solve_ik_lanes` (the one solver loop over numpy lanes),
each from its original pose, with no pull to mid-range and no re-seeding;
the solved change is then low-passed in time and solved a few iterations
more from there (:func:`~ik_viewer.edit.feet.solve.solve_cleanup`), so that it is a displacement map
that is smooth in time rather than a slightly different compromise in each
frame. The chain runs from the root to the points: the legs' DOFs, and the
root translation when ``root`` is true; the root rotation is locked. Every
other value is copied bit for bit, and so is every frame outside the spans
and their fades.

The modules: :mod:`~ik_viewer.edit.feet.targets` (the pins and the targets),
:mod:`~ik_viewer.edit.feet.solve` (the solve of every frame at once) and
:mod:`~ik_viewer.edit.feet.report` (what a cleanup did); :func:`clean_foot_skate`
here runs the three.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ik_viewer.edit.contacts import (
    Contacts,
    check_fps,
    check_motion,
    detect_contacts,
    metres_per_unit_of,
    point_positions,
)
from ik_viewer.errors import IKViewerError, SettingsError
from ik_viewer.ik import IKSettings
from ik_viewer.model.skeleton import Motion, Skeleton

from .report import CleanupReport, cleanup_report, slide_mm
from .solve import Solver, cleanup_settings, solve_cleanup, solve_lanes
from .targets import FootTargets, foot_moves, foot_targets

__all__ = [
    "CleanupReport",
    "FootTargets",
    "Solver",
    "clean_foot_skate",
    "cleanup_report",
    "cleanup_settings",
    "foot_moves",
    "foot_targets",
    "slide_mm",
    "solve_cleanup",
    "solve_lanes",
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
        root: Let the root translation move too (a leg that cannot reach still can).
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
    goal = foot_targets(skel, contacts, before, blend * contacts.fps)
    lanes = np.flatnonzero(goal.weights.max(axis=1) > 0.0) if goal.weights.size else np.zeros(0, dtype=np.int64)
    values = values0.copy()
    if lanes.size:
        values[lanes] = solve_cleanup(
            skel, values0, lanes, contacts.points, goal.targets[lanes], root, contacts.fps,
            settings if settings is not None else cleanup_settings(skel, root, metres),
        )  # fmt: skip
    out = Motion(values, motion.frame_numbers, motion.frame_time)
    return out, cleanup_report(skel, contacts, values0, values, lanes, before, goal.pins, metres, t0)
