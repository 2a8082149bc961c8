"""What the command line and the viewer start from: the files, the start pose and the DOF locks.

Core (numpy and the standard library only). Each rule is written here once and
used by ``fk``, ``solve``, ``view`` and ``render`` alike:

* :func:`load_inputs`: the given ASF (and AMC), or the bundled humanoid.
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

from .amc import load_amc
from .asf import load_asf
from .errors import ChainError, IKViewerError
from .resources import default_motion_path, default_skeleton_path
from .skeleton import Motion, Pose, Skeleton

LockSpec = tuple[str, tuple[str, ...]]
"""One lock as a user gives it: ``(bone, (dof, ...))``; no DOFs locks every DOF of the bone."""

Locks = dict[str, frozenset[str]]
"""Resolved locks: ``{bone name as written: locked DOF tokens}``, never an empty set."""


@dataclass(frozen=True)
class Inputs:
    """The loaded files.

    Attributes:
        skeleton: The skeleton.
        motion: The motion, or ``None`` without an AMC.
        skeleton_path: The ASF's path (the bundled one when none was given).
        motion_path: The AMC's path, or ``None``.
    """

    skeleton: Skeleton
    motion: Motion | None
    skeleton_path: str
    motion_path: str | None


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


def load_inputs(skeleton_path: str | None, motion_path: str | None, *, default_motion: bool = False) -> Inputs:
    """Load the given files, or the bundled skeleton when no skeleton is given.

    Args:
        skeleton_path: An ASF file, or ``None`` for the bundled humanoid.
        motion_path: An AMC file for that skeleton, or ``None``.
        default_motion: With no skeleton and no motion given, also load the
            bundled walk (what the viewer opens on).

    Raises:
        ParseError: A malformed file (``FILE:LINE: message``).
        IKViewerError: A file that cannot be read.
    """
    if skeleton_path is None:
        skeleton_path = str(default_skeleton_path())
        if default_motion and motion_path is None:
            motion_path = str(default_motion_path())
    skel = load_asf(skeleton_path)
    motion = load_amc(motion_path, skel) if motion_path else None
    return Inputs(skel, motion, skeleton_path, motion_path)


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
