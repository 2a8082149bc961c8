"""Writing any skeleton and motion as BVH (from ASF/AMC, or a BVH re-written).

The mapping, written once (its inverse is :func:`~ik_viewer.formats.bvh._hierarchy.skeleton_from_joint`):

* Every bone but the BVH helpers is a joint at the bone's start. Its OFFSET is
  the parent bone's rest vector ``direction·length`` (plus the vectors of the
  helpers in between); the root's is ``root_position``. Rest frames are world
  aligned, so a joint's local rotation is ``C·M·C⁻¹`` (``G_parent⁻¹·G_bone``),
  the same for the root.
* A bone with no children ends in an End Site at its vector; a helper with
  ``helper="end"`` is an End Site of its joint.
* Rotation channels: with ``order`` (default ``"ZYX"``) every bone with rotation
  DOFs, and the root, gets the three channels of that order. A bone whose axis
  frame is the identity and whose rotation tokens, reversed, are a subsequence
  of the order (a BVH bone in that order, CMU's ``rx ry rz``, ``rx rz``, ``rx``)
  takes its values as they are; any other bone's rotation is decomposed by
  :func:`~ik_viewer.formats.bvh._euler.euler_angles`, continuous over the frames.
  With ``order=None`` a bone with an identity axis frame keeps its own tokens,
  reversed, as its channels (a BVH file re-written as it was); others get ZYX.
* Position channels: the root always has ``Xposition Yposition Zposition``; any
  other joint has them when its bone has ``tx ty tz`` that move in some frame
  (moved into the parent's frame: ``C·t``) or its parent has an ``l`` stretch
  (``direction·l``). They are written by BVH.md's rule, as Blender reads them:
  the joint's whole local position, OFFSET plus the move. The root's OFFSET is
  written as zero in its channelled components, so its channels are absolute and
  a reader that adds channels to OFFSET reads the file the same way.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import IKViewerError, SettingsError
from ik_viewer.files import PathLike, write_chunks_atomic
from ik_viewer.model.euler import check_order, euler_angles
from ik_viewer.model.rotations import euler_matrix
from ik_viewer.model.skeleton import (
    DEFAULT_FPS,
    ROTATION_DOFS,
    TRANSLATION_DOFS,
    Bone,
    Motion,
    Pose,
    Skeleton,
    frame_time_of,
)

from ._format import format_rows, iter_blocks
from ._hierarchy import (
    TOKEN_CHANNELS,
    EndSite,
    Joint,
    PositionRuleWarning,
    Vec3,
    channel_offsets,
    position_rule,
    tree_pose,
)
from .names import name_table

_EYE = np.eye(3)


def _is_helper(b: Bone) -> bool:
    return b.helper in ("offset", "end") and b.parent >= 0 and not b.dofs and np.array_equal(b.C_world_axis, _EYE)


def _vec(v: NDArray[np.float64]) -> Vec3:
    return (float(v[0]), float(v[1]), float(v[2]))


def _joint_names(skel: Skeleton, names: str | Mapping[str, str] | None) -> dict[int, str]:
    table = name_table(names)
    out = {b.index: table.get(b.name.lower(), b.name) for b in skel.bones if not _is_helper(b)}
    seen: dict[str, str] = {}
    for i, n in out.items():
        if not n or n != " ".join(n.split()) or "{" in n or "}" in n:  # names with single spaces read back
            raise IKViewerError(f"joint name {n!r} (bone {skel.bones[i].name!r}) cannot be written in BVH")
        other = seen.setdefault(n.lower(), skel.bones[i].name)
        if other != skel.bones[i].name:
            raise IKViewerError(f"bones {other!r} and {skel.bones[i].name!r} would both be BVH joint {n!r}")
    return out


@dataclass
class _Decompose:
    """A joint whose rotation channels need the Euler decomposition of ``C·M·C⁻¹``."""

    bone: Bone
    rows: list[int]  # the pose rows of its rotation dofs, in token order
    out: NDArray[np.float64]  # (n_frames, 3) degrees, filled by _decompose


def _rotation_values(
    b: Bone, values: NDArray[np.float64], order: str | None, jobs: list[_Decompose]
) -> tuple[tuple[str, ...], NDArray[np.float64]]:
    """The rotation channel tokens of a joint and their values in degrees, ``(n_frames, k)``.

    Values that need the Euler decomposition are filled later, all joints at once (see
    :func:`_decompose`).
    """
    rot = [k for k, d in enumerate(b.dofs) if d in ROTATION_DOFS]
    n = values.shape[0]
    identity_axis = np.array_equal(b.C_world_axis, _EYE)
    if order is None:
        if identity_axis:
            tokens = tuple(b.dofs[k] for k in reversed(rot))
            return tokens, np.degrees(values[:, [b.dof_start + k for k in reversed(rot)]])
        order = "ZYX"
    if not rot and b.parent >= 0:
        return (), np.zeros((n, 0))
    wanted = tuple("r" + a for a in order.lower())
    mine = tuple(b.dofs[k] for k in reversed(rot))  # outermost first
    it = iter(wanted)
    out = np.zeros((n, 3))
    if identity_axis and all(t in it for t in mine):  # a subsequence: the values as they are
        for t, k in zip(mine, reversed(rot)):
            out[:, wanted.index(t)] = values[:, b.dof_start + k]
        return wanted, np.degrees(out)
    jobs.append(_Decompose(b, [b.dof_start + k for k in rot], out))
    return wanted, out


def _decompose(jobs: list[_Decompose], values: NDArray[np.float64], order: str) -> None:
    """Fill every job's angles: ``C·M·C⁻¹`` of all joints with the same tokens in one batch."""
    groups: dict[tuple[str, ...], list[_Decompose]] = {}
    for job in jobs:
        groups.setdefault(tuple(job.bone.dofs[r - job.bone.dof_start] for r in job.rows), []).append(job)
    for tokens, group in groups.items():
        rows = np.array([job.rows for job in group], dtype=np.intp).reshape(len(group), len(tokens))
        M = euler_matrix([t[1] for t in tokens], values[:, rows])  # (n_frames, n_joints, 3, 3)
        C = np.stack([job.bone.C_world_axis for job in group])
        if not np.array_equal(C, np.broadcast_to(_EYE, C.shape)):
            M = C @ M @ C.transpose(0, 2, 1)
        angles = np.degrees(euler_angles(M, order))
        for q, job in enumerate(group):
            job.out[:] = angles[:, q]


def _stretch(skel: Skeleton, b: Bone, values: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """``(n_frames, 3)``: how far the ``l`` dof of the joint above moves this joint's start, or None."""
    owner = b.parent
    while owner >= 0 and _is_helper(skel.bones[owner]):
        owner = skel.bones[owner].parent
    if owner < 0 or "l" not in skel.bones[owner].dofs:
        return None
    p = skel.bones[owner]
    return values[:, p.dof_start + p.dofs.index("l")][:, None] * p.direction_world


def _still(b: Bone, values: NDArray[np.float64]) -> bool:
    """Whether a bone below the root never moves from its rest position (no translation, or all zero):
    its joint then needs no position channels."""
    rows = [b.dof_start + k for k, d in enumerate(b.dofs) if d in TRANSLATION_DOFS]
    return b.parent >= 0 and not values[:, rows].any()


def _translation(skel: Skeleton, b: Bone, values: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """``(n_frames, 3)`` moves of a joint from its OFFSET, in its parent joint's frame, or None if it needs
    no position channels."""
    rows = [(TRANSLATION_DOFS.index(d), b.dof_start + k) for k, d in enumerate(b.dofs) if d in TRANSLATION_DOFS]
    if _still(b, values):
        rows = []
    out: NDArray[np.float64] | None = None
    if rows or b.parent < 0:
        out = np.zeros((values.shape[0], 3))
        for axis, row in rows:
            out[:, axis] = values[:, row]
        if b.parent >= 0:
            out = out @ b.C_world_axis.T
    stretch = _stretch(skel, b, values) if b.parent >= 0 else None
    if stretch is not None:
        out = stretch if out is None else out + stretch
    return out


def bvh_tree(
    skel: Skeleton, values: NDArray[np.float64], order: str | None = "ZYX", names: str | Mapping[str, str] | None = None
) -> tuple[Joint, NDArray[np.float64]]:
    """The BVH hierarchy of a skeleton and its frame values.

    Args:
        skel: Any skeleton (ASF or BVH).
        values: ``(n_frames, n_dofs)`` poses in the skeleton layout (radians).
        order: Rotation channel order for every joint (see the module notes), or
            None to keep each identity-frame bone's own channels.
        names: Joint names: None (as written), ``"motionbuilder"`` or a mapping.

    Returns:
        The root joint and ``(n_frames, n_channels)`` channel values in file order
        (file units, degrees).
    """
    if order is not None:
        order = check_order(order)
    joint_names = _joint_names(skel, names)
    children: list[list[int]] = [[] for _ in skel.bones]
    for b in skel.bones[1:]:
        children[b.parent].append(b.index)
    channel_values: dict[int, tuple[NDArray[np.float64], ...]] = {}  # a joint's columns, in parts
    jobs: list[_Decompose] = []

    def make(b: Bone, offset: NDArray[np.float64]) -> Joint:
        identity = np.array_equal(b.C_world_axis, _EYE)
        if order is None and identity and "l" not in b.dofs and (b.parent < 0 or _stretch(skel, b, values) is None):
            # The bone's own channels, as a BVH file had them (less positions that never move).
            still = _still(b, values)
            kept = [k for k in reversed(range(len(b.dofs))) if not (still and b.dofs[k] in TRANSLATION_DOFS)]
            channels = tuple(b.dofs[k] for k in kept)
            v = values[:, [b.dof_start + k for k in kept]]
            parts: tuple[NDArray[np.float64], ...] = (
                v * np.array([180.0 / math.pi if c in ROTATION_DOFS else 1.0 for c in channels]),
            )
        else:
            t = _translation(skel, b, values)
            channels, rotations = _rotation_values(b, values, order, jobs)  # filled later if decomposed
            parts = (rotations,) if t is None else (t, rotations)
            if t is not None:
                channels = ("tx", "ty", "tz") + channels
        joint = Joint(name=joint_names[b.index], offset=_vec(offset), channels=channels, line=b.line)
        channel_values[id(joint)] = parts
        return joint

    root = make(skel.bones[0], skel.root_position)
    stack: list[tuple[Joint, Bone]] = [(root, skel.bones[0])]
    while stack:
        joint, b = stack.pop()
        vector = b.offset_world if b.parent >= 0 else np.zeros(3)
        if not children[b.index]:
            if "l" in b.dofs:
                raise IKViewerError(f"bone {b.name!r} stretches ('l' dof) and has no child: a BVH End Site cannot")
            joint.children.append(EndSite(_vec(vector)))
            continue
        # The bone's children with helpers opened up in place: (bone, its OFFSET here, an End Site?).
        todo: list[tuple[int, NDArray[np.float64]]] = [(c, vector) for c in children[b.index]]
        found: list[tuple[Bone, NDArray[np.float64], bool]] = []
        while todo:
            c, base = todo.pop(0)
            cb = skel.bones[c]
            if _is_helper(cb):
                here = base + cb.offset_world
                if cb.helper == "end" or not children[c]:
                    found.append((cb, here, True))
                else:
                    todo[:0] = [(g, here) for g in children[c]]
            else:
                found.append((cb, base, False))
        later: list[tuple[Joint, Bone]] = []
        for cb, offset, is_end in found:
            if is_end:
                joint.children.append(EndSite(_vec(offset)))
            else:
                child = make(cb, offset)
                joint.children.append(child)
                later.append((child, cb))
        stack.extend(reversed(later))
    if jobs:
        _decompose(jobs, values, order or "ZYX")
    columns = [part for j in root.walk() for part in channel_values[id(j)]]
    n = values.shape[0]
    # BVH.md's rule: a position channel is the joint's whole local position, OFFSET plus the move. The
    # root's channelled OFFSET components are then written as 0, so a reader that adds channels to
    # OFFSET places the root where Blender does.
    file_values = (np.hstack(columns) if columns else np.zeros((n, 0))) + channel_offsets(root)
    root.offset = _vec(np.where([c in root.channels for c in TRANSLATION_DOFS], 0.0, root.offset))
    if position_rule(root, file_values)[0] != "replace":
        # The joints' channels would pass for a file of the additive rule (they stay near zero while
        # OFFSET does not). Their channelled OFFSET components are written as 0 instead: every rule
        # then places the joints alike, and the rest lengths of their parents are lost.
        moved = [j for j in root.walk() if any(c in TRANSLATION_DOFS for c in j.channels) and any(j.offset)]
        for j in moved:
            j.offset = _vec(np.where([c in j.channels for c in TRANSLATION_DOFS], 0.0, j.offset))
        warnings.warn(
            f"position channels of {', '.join(j.name for j in moved)} stay near zero while their OFFSETs do not, "
            "so a reader could take them as added to OFFSET: those OFFSETs are written as 0 (joint positions are "
            "the same by every rule; the rest lengths of their parents are lost)",
            PositionRuleWarning,
            stacklevel=3,
        )
    return root, file_values


def _frames(skel: Skeleton, motion: Motion | Pose) -> NDArray[np.float64]:
    values = np.asarray(motion.values, dtype=np.float64)
    values = values[None, :] if isinstance(motion, Pose) else values
    if values.shape[-1] != skel.n_dofs:
        raise IKViewerError(f"the motion has {values.shape[-1]} values per frame; the skeleton has {skel.n_dofs} dofs")
    return values


def to_bvh(
    skel: Skeleton,
    motion: Motion | Pose,
    *,
    order: str | None = "ZYX",
    names: str | Mapping[str, str] | None = None,
) -> tuple[Skeleton, Motion]:
    """The skeleton and motion a BVH file written by :func:`write_bvh` reads back as.

    Exact (no number formatting): FK of the result equals FK of the input to rounding.
    Arguments as :func:`write_bvh`; the motion keeps its ``frame_time``.
    """
    root, channel_values = bvh_tree(skel, _frames(skel, motion), order, names)
    out, pose, _ = tree_pose(root, channel_values, name=skel.name, rule="replace")  # the rule write_bvh writes
    frame_time = motion.frame_time if isinstance(motion, Motion) else None
    return out, Motion(pose, np.arange(1, pose.shape[0] + 1), frame_time=frame_time)


def _check_decimals(decimals: int | None) -> None:
    if decimals is not None and not (isinstance(decimals, int) and 0 <= decimals <= 17):
        raise SettingsError(f"decimals must be an integer in 0..17 or None, got {decimals!r}")


def format_bvh(skel: Skeleton, motion: Motion | Pose, **options: Any) -> str:
    """BVH text for a skeleton and a motion (or one pose): what :func:`write_bvh` writes,
    with its keyword options (``fps``, ``order``, ``names``, ``decimals``)."""
    return "".join(_bvh_text(skel, motion, **options))


def _bvh_text(
    skel: Skeleton,
    motion: Motion | Pose,
    *,
    fps: float | None = None,
    order: str | None = "ZYX",
    names: str | Mapping[str, str] | None = None,
    decimals: int | None = None,
) -> Iterator[str]:
    """The text of :func:`write_bvh` and :func:`format_bvh` (the one signature of their
    options, documented in :func:`write_bvh`): the hierarchy, then the frame lines a block at a time.

    Everything is checked before the first piece is given, so a bad argument
    never leaves a writer with half a file.
    """
    if fps is None:
        frame_time = motion.frame_time if isinstance(motion, Motion) and motion.frame_time else 1.0 / DEFAULT_FPS
    else:
        frame_time = frame_time_of(fps)
    _check_decimals(decimals)
    root, channel_values = bvh_tree(skel, _frames(skel, motion), order, names)
    # every OFFSET at once, in the order they are written
    items: list[tuple[Joint | EndSite | str, int]] = []
    stack: list[tuple[Joint | EndSite | str, int]] = [(root, 0)]
    while stack:
        item, depth = stack.pop()
        items.append((item, depth))
        if isinstance(item, Joint):
            stack.append(("}", depth))
            stack.extend((c, depth + 1) for c in reversed(item.children))
    offsets = [it.offset for it, _ in items if not isinstance(it, str)]
    offset_text = iter(format_rows(np.array(offsets), decimals))
    lines = ["HIERARCHY"]
    for item, depth in items:
        indent = "\t" * depth
        if isinstance(item, str):
            lines.append(indent + item)
        elif isinstance(item, EndSite):
            lines += [indent + "End Site", indent + "{", f"{indent}\tOFFSET {next(offset_text)}", indent + "}"]
        else:
            lines += [indent + ("ROOT " if depth == 0 else "JOINT ") + item.name, indent + "{"]
            lines.append(f"{indent}\tOFFSET {next(offset_text)}")
            channels = " ".join([str(len(item.channels))] + [TOKEN_CHANNELS[c] for c in item.channels])
            lines.append(f"{indent}\tCHANNELS {channels}")
    n_frames = channel_values.shape[0]
    lines += ["MOTION", f"Frames: {n_frames}", f"Frame Time: {frame_time!r}"]
    blocks = iter_blocks(channel_values, decimals)
    first = next(blocks, "")  # the values' checks run before the hierarchy is given
    yield "\n".join(lines) + "\n"
    yield first
    yield from blocks


def write_bvh(path: PathLike, skel: Skeleton, motion: Motion | Pose, **options: Any) -> None:
    """Write a skeleton and a motion (or a single pose) as a BVH file.

    Any skeleton: one read by :func:`load_bvh` (re-written with the same joints,
    End Sites and helpers folded back), or an ASF skeleton with its AMC motion
    (a joint at each bone's start; see the notes of ``ik_viewer.formats.bvh._write``).

    Args:
        path: The ``.bvh`` file (written to a hidden temporary file a block of
            frames at a time, then renamed; see :mod:`ik_viewer.files`).
        skel: The skeleton.
        motion: A :class:`Motion` or one :class:`Pose` (a one-frame file).
        options: The keyword options below (keyword only; one signature for
            :func:`write_bvh` and :func:`format_bvh`).

    Keyword Args:
        fps (float | None): Frames per second for ``Frame Time``; None: the motion's
            ``frame_time`` when it has one (a BVH read), else 120.
        order (str | None): Rotation channel order of every joint, ``"ZYX"`` (the default:
            ``Zrotation Yrotation Xrotation``, root ``Xposition Yposition
            Zposition Zrotation Yrotation Xrotation``), any of ``XYZ XZY YXZ YZX
            ZXY ZYX``, or None to keep a BVH skeleton's own channels.
        names (str | Mapping[str, str] | None): Joint names: None (as written), ``"motionbuilder"`` (CMU names to
            the MotionBuilder ones, root to ``Hips``; see :mod:`ik_viewer.formats.bvh.names`)
            or a mapping ``{bone name: joint name}``.
        decimals (int | None): Digits after the point, for every number. None (the
            default): each channel gets the fewest decimals that keep all its
            values within one unit of the 15th significant digit of its largest
            (FK of the file read back equals FK of ``skel`` to rounding), so a
            BVH file re-written keeps the numbers it had, though the model holds
            its angles in radians.

    Raises:
        SettingsError: A bad ``order``, ``fps`` or ``decimals``.
        IKViewerError: Names that clash or cannot be written, a stretching leaf
            bone, a motion of the wrong width, a value that is not finite, or a
            file that cannot be written.
    """
    write_chunks_atomic(path, _bvh_text(skel, motion, **options))
