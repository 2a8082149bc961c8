"""Undo bookkeeping: which intents are one undo step each, and the state to and from a
:class:`~ik_viewer.viewer.history.Snapshot`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ik_viewer.model.skeleton import Pose
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.editing import contacts_to_show
from ik_viewer.viewer.history import Snapshot
from ik_viewer.viewer.state import NO_BONE, PoseFrames, ViewerState

from .build import show_edit

UNDOABLE = (
    it.SetEffector,
    it.SetStart,
    it.SetTarget,
    it.SetLock,
    it.AddLocks,
    it.LockAll,
    it.UnlockAll,
    it.StepSolver,
    it.Solve,
    it.ResetPose,
    it.AddPin,
    it.RemovePin,
    it.ClearPins,
    it.SetFrame,
    it.StepFrame,
    it.JumpToEnd,
    it.JumpToKey,
    it.RotateBone,
    it.CleanFootSkate,
    it.KeyCurrentPose,
    it.RemoveEdit,
    it.SetOrientationTarget,
    it.SetOrientation,
    it.SetPole,
    it.SetStiffness,
    it.SetFootPoints,
    it.SetRetargetBone,
    it.SetRetargetOptions,
    it.LoadBoneMap,
)
"""User actions that are one undo step each (outside a drag or a held widget, which are one step as a whole)."""


def _frame(s: ViewerState) -> str:
    """The frame shown, as the file numbers it."""
    if s.motion is None:
        return "the rest pose"
    return f"frame {int(s.motion.frame_numbers[s.frame_index])}"


def step_label(intent: it.Intent, s: ViewerState) -> str:
    """What an undo step did, in a few words, read after it was applied (``key pose at frame 150``)."""
    match intent:
        case it.SetEffector(bone):
            return f"effector {s.end_bone}"
        case it.SetStart(bone):
            return f"start bone {s.start_bone}"
        case it.SetTarget():
            return "target moved"
        case it.SetLock(bone, dof, locked):
            return f"{'lock' if locked else 'unlock'} {bone} {dof}"
        case it.AddLocks():
            return "locks added"
        case it.LockAll():
            return "lock all"
        case it.UnlockAll():
            return "unlock all"
        case it.StepSolver():
            return "solver step"
        case it.Solve():
            return "solve"
        case it.ResetPose():
            return "reset pose"
        case it.AddPin():
            return f"pin {s.end_bone}"
        case it.RemovePin(bone):
            return f"unpin {bone}"
        case it.ClearPins():
            return "clear pins"
        case it.SetFrame() | it.StepFrame() | it.JumpToEnd() | it.JumpToKey():
            return f"go to {_frame(s)}"
        case it.RotateBone(bone):
            return f"turn {bone}"
        case it.CleanFootSkate():
            return "clean foot skate"
        case it.KeyCurrentPose():
            return f"key pose at {_frame(s)}"
        case it.RemoveEdit(index):
            return f"remove edit {index + 1}"
        case it.SetOrientationTarget(bone, on):
            return f"orientation target {'on' if on else 'off'} for {bone}"
        case it.SetOrientation(bone):
            return f"turn the orientation goal of {bone}"
        case it.SetPole(bone, position):
            return f"pole of {bone} {'moved' if position is not None else 'removed'}"
        case it.SetStiffness(bone):
            return f"stiffness of {bone}"
        case it.SetFootPoints():
            return "foot points"
        case it.SetRetargetBone(target, source):
            return f"map {target} to {source or NO_BONE}"
        case it.SetRetargetOptions():
            return "retarget options"
        case it.LoadBoneMap(path):
            return f"load the bone map {Path(path).name}"
    return type(intent).__name__


def gesture_label(last: it.Intent | None, s: ViewerState) -> str:
    """What a whole drag or held widget did, by the last change it made."""
    match last:
        case it.SetTarget():
            return "drag the target"
        case it.SetPole(bone):
            return f"drag the pole of {bone}"
        case None:
            return "drag"
    return step_label(last, s)


def snapshot(s: ViewerState) -> Snapshot:
    """What undo keeps of the state: the pose, the chain, target, locks, pins, goals and the edits."""
    return Snapshot(
        pose_values=s.pose.values,  # frozen arrays: shared, not copied
        base_values=s.base.pose.values,
        frame_index=s.frame_index,
        target_world=np.array(s.target, dtype=np.float64),
        end_bone=s.end_bone,
        start_bone=s.start_bone,
        locked=dict(s.locked),
        pins=tuple((b, (float(p[0]), float(p[1]), float(p[2]))) for b, p in s.pins.items()),
        edit=s.edit,
        orientations=tuple(
            (b, tuple(np.asarray(R, dtype=np.float64).reshape(9).tolist())) for b, R in s.orientations.items()
        ),
        poles=tuple((b, (float(p[0]), float(p[1]), float(p[2]))) for b, p in s.poles.items()),
        stiffness=tuple(s.stiffness.items()),
        foot_points=s.foot_points,
        retarget=s.retarget,
    )


def restore(s: ViewerState, snap: Snapshot) -> None:
    """Put a snapshot back: the pose (and motion edits) as they were, paused, with nothing to solve."""
    if not np.array_equal(snap.base_values, s.base.pose.values):
        s.base = PoseFrames.of(s.skeleton, Pose(snap.base_values))
    s.shown = (
        s.base
        if np.array_equal(snap.pose_values, snap.base_values)
        else PoseFrames.of(s.skeleton, Pose(snap.pose_values))
    )
    s.frame_index = snap.frame_index
    s.target = np.array(snap.target_world)
    s.end_bone, s.start_bone = snap.end_bone, snap.start_bone
    s.locked = dict(snap.locked)
    s.pins = {b: np.array(p, dtype=np.float64) for b, p in snap.pins}
    s.orientations = {b: np.array(R, dtype=np.float64).reshape(3, 3) for b, R in snap.orientations}
    s.poles = {b: np.array(p, dtype=np.float64) for b, p in snap.poles}
    s.stiffness = dict(snap.stiffness)
    points_changed = snap.foot_points != s.foot_points
    s.foot_points = snap.foot_points
    s.retarget = snap.retarget  # a map edit comes back with its motion (the same skeleton: loads forget history)
    if snap.edit is not s.edit and snap.edit is not None:
        show_edit(s, snap.edit)  # its results are cached: no solve
    elif points_changed and s.edit is not None:
        s.contacts = contacts_to_show(s.skeleton, s.edit, s.edit_reports, s.foot_points, s.cleanup)
    s.playing = False
    s.needs_solve = False  # the pose is the one that went with this target
