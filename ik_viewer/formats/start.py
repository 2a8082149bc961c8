"""What a solve starts from, as the command line and the viewer are given it: the start pose and the DOF locks.

Core (numpy and the standard library only). Each rule is written here once and
used by ``fk``, ``solve``, ``view`` and ``render`` alike:

* :func:`start_pose`: a frame numbered as written in the AMC, its first frame,
  or the rest pose.
* :func:`parse_lock` and :func:`resolve_locks`: ``BONE:rx,ry`` text to a
  checked ``{bone: frozenset(dofs)}`` that :func:`~ik_viewer.solve_ik` takes as
  it is.

Lock conventions: a :data:`LockSpec` is what a user writes, ``(bone, dofs)``
with an empty ``dofs`` meaning every DOF of the bone (``solve_ik``'s own
convention for ``locked``). :func:`resolve_locks` turns specs into
:data:`Locks`: canonical bone names, every locked DOF listed explicitly, no
empty sets, so one DOF of a whole-locked bone can be freed again.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from ik_viewer.errors import ChainError, IKViewerError
from ik_viewer.model.skeleton import Motion, Pose, Skeleton

LockSpec = tuple[str, tuple[str, ...]]
"""One lock as a user gives it: ``(bone, (dof, ...))``; no DOFs locks every DOF of the bone."""

Locks = dict[str, frozenset[str]]
"""Resolved locks: ``{bone name as written: locked DOF tokens}``, never an empty set."""


@dataclass(frozen=True)
class StartPose:
    """The pose to start from.

    Attributes:
        pose: The pose.
        index: Its 0-based index in the motion, or ``None`` for the rest pose.
        frame: Its frame number as written in the AMC, or ``None`` for the rest pose.
    """

    pose: Pose
    index: int | None
    frame: int | None


def start_pose(skel: Skeleton, motion: Motion | None, frame: int | None) -> StartPose:
    """The frame numbered ``frame`` (as written), else the motion's first frame, else the rest pose.

    Raises:
        IKViewerError: ``frame`` without a motion, or a frame number the motion does not have.
    """
    if motion is None:
        if frame is not None:
            raise IKViewerError("--frame needs a motion (AMC) file")
        return StartPose(skel.rest_pose(), None, None)
    index = 0 if frame is None else motion.index_of_frame(frame)
    return StartPose(motion[index], index, int(motion.frame_numbers[index]))


def parse_lock(text: str) -> LockSpec:
    """``"BONE:rx,ry"`` -> ``("BONE", ("rx", "ry"))``; ``"BONE"`` alone locks every DOF.

    Only the syntax: names are checked against a skeleton by :func:`resolve_locks`.

    Raises:
        IKViewerError: No bone name.
    """
    bone, _, dofs = text.partition(":")
    if not bone.strip():
        raise IKViewerError(f"expected BONE:rx,ry..., got {text!r}")
    return bone.strip(), tuple(d.strip().lower() for d in dofs.split(",") if d.strip())


def resolve_locks(skel: Skeleton, locks: Mapping[str, Iterable[str]] | Iterable[tuple[str, Iterable[str]]]) -> Locks:
    """Check lock requests against a skeleton and list every locked DOF.

    Args:
        skel: The skeleton.
        locks: ``{bone: dofs}`` or ``[(bone, dofs), ...]`` (a bone may repeat:
            its DOFs add up); empty ``dofs`` locks every DOF of the bone. Bone
            names and DOF tokens are case-insensitive.

    Returns:
        ``{bone name as written: frozenset of DOF tokens}``, bones in skeleton
        order; a valid ``locked`` argument of :func:`~ik_viewer.solve_ik`.

    Raises:
        BoneNameError: An unknown bone or DOF (the message lists the valid ones).
        ChainError: A whole bone locked that has no DOFs.
    """
    pairs = locks.items() if isinstance(locks, Mapping) else locks
    chosen: dict[int, set[str]] = {}
    for bone, dofs in pairs:
        b = skel.bone(bone)
        tokens = (dofs,) if isinstance(dofs, str) else tuple(dofs)
        if not tokens and not b.dofs:
            raise ChainError(f"cannot lock bone {b.name!r}: it has no DOFs")
        if tokens:  # as the bone writes them; dof_index raises with the valid tokens
            named = {b.dofs[skel.dof_index(b.name, t) - b.dof_start] for t in tokens}
        else:
            named = set(b.dofs)
        chosen.setdefault(b.index, set()).update(named)
    return {skel.bones[i].name: frozenset(d) for i, d in sorted(chosen.items())}
