"""Undo and redo: what a user's action changed, as small snapshots; GL-free.

A :class:`Snapshot` holds only what posing and editing change: the pose
values, the motion frame and its base pose, the target, the chain, the locks,
the pins (a few hundred numbers, never the skeleton or the motion) and the
motion's frozen edit list. The
controller takes one before each user action and, when the action changed
something, :meth:`History.record` keeps it; a whole drag or slider move is
one action (a *gesture*: one snapshot at the press, recorded at the release).
"""

from __future__ import annotations

from collections import deque
from collections.abc import MutableSequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ik_viewer.edit import MotionEdit
from ik_viewer.formats.start import Locks

if TYPE_CHECKING:
    from .state import RetargetSession

UNDO_LIMIT = 200
"""Steps kept; the oldest are dropped first."""


@dataclass(frozen=True, eq=False)
class Snapshot:
    """What one undo step gives back.

    Attributes:
        pose_values: ``(n_dofs,)`` the pose shown (the skeleton's layout).
        base_values: ``(n_dofs,)`` the pose Reset pose returns to (the motion frame or the rest pose).
        frame_index: The motion frame shown (0-based).
        target_world: ``(3,)`` the effector's target, world, file units.
        end_bone, start_bone: The chain.
        locked: Locked DOFs per bone.
        pins: ``((bone, (x, y, z)), ...)`` pinned positions, world, file units.
        edit: The motion's edits (frozen, its results cached: keeping it costs nothing).
        orientations: ``((bone, 9 floats row-major), ...)`` orientation targets.
        poles: ``((bone, (x, y, z)), ...)`` pole targets.
        stiffness: ``((bone, k), ...)`` the user's stiffness.
        foot_points: The cleanup's foot points (None: the skeleton's defaults).
        retarget: The retarget's map and report (frozen), which a map edit changes with the edit.
        label: What the step did, as the status bar says it after an undo or a redo
            (``key pose at frame 150``); not part of what is given back.
    """

    pose_values: NDArray[np.float64]
    base_values: NDArray[np.float64]
    frame_index: int
    target_world: NDArray[np.float64]
    end_bone: str
    start_bone: str
    locked: Locks
    pins: tuple[tuple[str, tuple[float, float, float]], ...]
    edit: MotionEdit | None = None
    orientations: tuple[tuple[str, tuple[float, ...]], ...] = ()
    poles: tuple[tuple[str, tuple[float, float, float]], ...] = ()
    stiffness: tuple[tuple[str, float], ...] = ()
    foot_points: tuple[str, ...] | None = None
    retarget: RetargetSession | None = None
    label: str = ""

    def same_as(self, other: Snapshot) -> bool:
        """True when both give back exactly the same thing (bit for bit)."""
        return (
            np.array_equal(self.pose_values, other.pose_values)
            and np.array_equal(self.base_values, other.base_values)
            and np.array_equal(self.target_world, other.target_world)
            and (self.frame_index, self.end_bone, self.start_bone, self.pins, self.orientations, self.poles)
            == (other.frame_index, other.end_bone, other.start_bone, other.pins, other.orientations, other.poles)
            and self.stiffness == other.stiffness
            and self.foot_points == other.foot_points
            and self.locked == other.locked
            and self.edit is other.edit
            and self.retarget is other.retarget
        )


class History:
    """Two bounded stacks of snapshots: what undo and redo give back."""

    def __init__(self, limit: int = UNDO_LIMIT) -> None:
        self._undo: deque[Snapshot] = deque(maxlen=limit)
        self._redo: list[Snapshot] = []

    @property
    def undo_depth(self) -> int:
        """How many steps can be undone."""
        return len(self._undo)

    @property
    def redo_depth(self) -> int:
        """How many undone steps can be redone."""
        return len(self._redo)

    def record(self, before: Snapshot, after: Snapshot, label: str = "") -> bool:
        """Keep ``before`` as one step (called ``label``) when an action changed the state to ``after``;
        a new step clears redo."""
        if before.same_as(after):
            return False
        self._undo.append(replace(before, label=label))
        self._redo.clear()
        return True

    def undo(self, now: Snapshot) -> Snapshot | None:
        """The state before the last step (``now`` goes to redo), or None when there is none."""
        return _step(self._undo, self._redo, now)

    def redo(self, now: Snapshot) -> Snapshot | None:
        """The state the last undo left (``now`` goes back to undo), or None."""
        return _step(self._redo, self._undo, now)

    def clear(self) -> None:
        """Forget every step (a file was loaded)."""
        self._undo.clear()
        self._redo.clear()


def _step(back: MutableSequence[Snapshot], forth: MutableSequence[Snapshot], now: Snapshot) -> Snapshot | None:
    """The last snapshot of ``back``, taken off it, with ``now`` kept on ``forth`` under its label
    (so that the step back is named as the one it undoes); None when ``back`` is empty."""
    if not back:
        return None
    snap = back.pop()
    forth.append(replace(now, label=snap.label))
    return snap
