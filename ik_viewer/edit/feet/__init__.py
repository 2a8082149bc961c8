"""Foot-skate cleanup: each planted foot held as a rigid body, its knee keeping its bend.

For each foot (its points: the ball and the toe tip, or the ankle and the foot's end on a rig without
toes; :mod:`ik_viewer.edit.contacts`) the foot keeps the input's turn in every frame and is moved along
the ground as a whole, so that the point it stands on stays where it was put down: the ball while it is
planted (the foot flat, or its heel off), else the toe tip (the toe off); its heading is softly held
while flat; the move fades in before and out after each step over ``blend``
(:mod:`~ik_viewer.edit.feet.targets`). Each leg is then solved in closed form, every frame at once: the
knee turns about its hinge and the hip swings, the leg never longer than the input's own longest and the
knee keeping most of its bend, the foot's world turn kept (:mod:`~ik_viewer.edit.feet.legs`; a leg the
rig does not name is solved by IK, :mod:`~ik_viewer.edit.feet.solve`). A held point follows the input's
glitches (a jump in one frame, :data:`~ik_viewer.edit.feet.targets.GLITCH_M_S`), and where the input's leg pops as
its foot lifts, the change passes through the pop smoothly (:func:`~ik_viewer.edit.feet.solve.ease_pops`).
No foot goes lower than the input
put it. With ``root`` the root may drop where a held foot is out of reach (off by default: the upper body
and the root are never changed), and every frame further than ``blend`` from a step keeps every value bit
for bit.

The modules: :mod:`~ik_viewer.edit.feet.targets` (the feet, the holds and the targets),
:mod:`~ik_viewer.edit.feet.legs` (the closed-form leg), :mod:`~ik_viewer.edit.feet.solve` (the legs'
solves and the root) and :mod:`~ik_viewer.edit.feet.report` (what a cleanup did); :func:`clean_foot_skate`
here runs them.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ik_viewer.edit.contacts import Contacts, check_motion, detect_contacts, point_positions
from ik_viewer.edit.ops import CleanFeet
from ik_viewer.errors import IKViewerError, SettingsError
from ik_viewer.ik import IKSettings
from ik_viewer.model.humanoid import metres_per_unit
from ik_viewer.model.skeleton import Motion, Skeleton

from .report import CleanupReport, cleanup_report, slide_mm
from .solve import (
    POP_EASE_SECONDS,
    ROOT_FADE_SECONDS,
    ROOT_SLACK_M,
    carried_goal,
    cleanup_settings,
    ease_pops,
    free_frames,
    root_offsets,
    shift_root,
    solve_legs,
)
from .targets import Foot, FootTargets, feet_of, foot_targets, hold_offsets

__all__ = [
    "CleanupReport",
    "Foot",
    "FootTargets",
    "clean_foot_skate",
    "cleanup_report",
    "cleanup_settings",
    "ease_pops",
    "free_frames",
    "feet_of",
    "hold_offsets",
    "foot_targets",
    "slide_mm",
    "root_offsets",
    "solve_legs",
]


def clean_foot_skate(
    skel: Skeleton,
    motion: Motion,
    contacts: Contacts | None = None,
    blend: float = CleanFeet.blend,
    root: bool = CleanFeet.root,
    *,
    carry: bool = False,
    fps: float | None = None,
    settings: IKSettings | None = None,
) -> tuple[Motion, CleanupReport]:
    """Pin the planted feet: the cleanup of the module docstring.

    Args:
        skel: The skeleton.
        motion: The motion (not changed).
        contacts: The spans to pin; default :func:`detect_contacts` with its defaults at ``fps``.
        blend: Seconds over which the change fades in before and out after each span.
        root: Let the root translation drop where a held foot is out of the leg's reach (one smooth
            offset per run of held frames, the other foot kept at its height); off (the default), the root
            never moves.
        carry: Carry the root along the ground with the held feet (:func:`~ik_viewer.edit.feet.targets.carry_path`):
            a held leg keeps the input's shape and the body moves over the held foot instead (the retarget's
            choice: a source's slide is taken out of its legs' pose and its path, not bent into the knees); off
            (the default), the root never moves along the ground.
        fps: Frames per second, when ``contacts`` is None (otherwise ``contacts.fps``); None: the
            motion's own (:attr:`~ik_viewer.model.skeleton.Motion.fps`).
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
        contacts = detect_contacts(skel, motion, fps=fps)
    if contacts.n_frames != len(motion):
        raise IKViewerError(f"the contacts are for {contacts.n_frames} frames, the motion has {len(motion)}")
    metres = metres_per_unit(skel)
    values0 = motion.values
    before = point_positions(skel, values0, contacts.points)
    feet = feet_of(skel, contacts.points)
    frames = blend * contacts.fps
    goal = foot_targets(skel, contacts, feet, before, before, frames, carry)
    cfg = settings if settings is not None else cleanup_settings(skel, metres)
    start = values0
    if goal.carry is not None:  # the root moved along the ground over the held feet first, the legs solved from there
        start = shift_root(skel, values0, goal.carry)
        goal = carried_goal(goal, goal.carry)
    values = solve_legs(skel, start, contacts.points, feet, goal, cfg)
    if root:
        fade = ROOT_FADE_SECONDS * contacts.fps
        offsets = root_offsets(skel, values, contacts.points, feet, goal, fade, ROOT_SLACK_M / metres, contacts.up)
        moved = np.any(offsets != 0.0, axis=1)
        if moved.any():  # those frames again, the feet brought onto their pins from where the root now puts them
            dropped = shift_root(skel, start, offsets)
            again = carried_goal(goal, offsets)
            values[moved] = solve_legs(skel, dropped, contacts.points, feet, again, cfg, moved)[moved]
    free = free_frames(skel, contacts.points, feet, goal)
    values = ease_pops(skel, values0, values, free, max(2, round(POP_EASE_SECONDS * contacts.fps)), contacts.fps)
    out = Motion(values, motion.frame_numbers, motion.frame_time)
    changed = np.flatnonzero(np.any(values != values0, axis=1))
    pins = np.where(goal.holds[:, :, None] >= 0.5, goal.pins, np.nan)
    return out, cleanup_report(skel, contacts, values0, values, changed, before, pins, metres, t0)
