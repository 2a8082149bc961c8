"""The BVH hierarchy as a small tree, shared by the reader and the writer.

A :class:`Joint` is one ``ROOT`` or ``JOINT`` block as the file writes it: its
OFFSET, its channels in file order, and its children (joints and End Sites)
in file order. :func:`skeleton_from_joint` turns one tree into the project's
:class:`~ik_viewer.model.skeleton.Skeleton`; ``_write.py`` builds the tree back from
any skeleton.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ik_viewer.model.skeleton import TRANSLATION_DOFS, Bone, Skeleton

#: BVH channel names, lower case, and the DOF token each becomes.
CHANNEL_TOKENS = {
    "xposition": "tx",
    "yposition": "ty",
    "zposition": "tz",
    "xrotation": "rx",
    "yrotation": "ry",
    "zrotation": "rz",
}
#: The channel name for each DOF token, as BVH files write it.
TOKEN_CHANNELS = {
    "tx": "Xposition",
    "ty": "Yposition",
    "tz": "Zposition",
    "rx": "Xrotation",
    "ry": "Yrotation",
    "rz": "Zrotation",
}

Vec3 = tuple[float, float, float]


class PositionRuleWarning(UserWarning):
    """Position channels that place joints differently by the two rules files are written by (BVH.md):
    the reader names the rule it chose; the writer, the OFFSETs it wrote as 0 to keep them apart."""


#: How position channels combine with OFFSET: ``"replace"`` (Blender's, BVH.md) or ``"add"``.
PositionRule = str
#: A file is read by the additive rule when its position channels sit this much nearer zero than OFFSET.
ADDED_BELOW = 0.4
#: OFFSET components smaller than this fraction of the tree's largest do not count as OFFSET.
NEGLIGIBLE = 1e-9


@dataclass
class EndSite:
    """An ``End Site { OFFSET x y z }`` block."""

    offset: Vec3
    line: int = 0


@dataclass
class Joint:
    """A ``ROOT`` or ``JOINT`` block.

    Attributes:
        name: As written.
        offset: OFFSET, in the parent joint's frame (file units).
        channels: DOF tokens in the file's channel order (``Xposition`` is ``tx``).
        children: Joints and End Sites, in file order.
        line: The line of the ``ROOT``/``JOINT`` keyword.
    """

    name: str
    offset: Vec3 = (0.0, 0.0, 0.0)
    channels: tuple[str, ...] = ()
    children: list[Joint | EndSite] = field(default_factory=list)
    line: int = 0

    def walk(self) -> list[Joint]:
        """This joint and every joint below it, depth first in file order (the order of the values)."""
        out: list[Joint] = []
        stack: list[Joint] = [self]
        while stack:
            j = stack.pop()
            out.append(j)
            stack.extend(c for c in reversed(j.children) if isinstance(c, Joint))
        return out


def channel_offsets(root: Joint) -> NDArray[np.float64]:
    """``(n_channels,)``: for each channel of the tree in file order, the OFFSET component it replaces.

    BVH.md's rule (Blender's): a position channel is that component of the joint's
    whole local position, so the model's value (a move from the rest position, as an
    ASF ``tx`` is) is the channel minus this. Rotation channels get 0.
    """
    return np.array(
        [j.offset["xyz".index(c[1])] if c in TRANSLATION_DOFS else 0.0 for j in root.walk() for c in j.channels],
        dtype=np.float64,
    )


def position_rule(root: Joint, values: NDArray[np.float64]) -> tuple[PositionRule, str | None]:
    """The rule a file's position channels were written by, and, if the two rules place
    any joint differently, the ``warning`` text that names the rule chosen.

    By BVH.md (and Blender) a position channel replaces that component of OFFSET.
    A file written by the additive rule (``T(OFFSET + channels)``, three.js's) has
    position channels that stay near zero while the OFFSET components they would
    replace do not: over every channelled component with a non-zero OFFSET, the
    summed median of ``|channel|`` is under ``ADDED_BELOW`` (2/5) of that of
    ``|channel - OFFSET|``. Below √2 - 1, a file that :func:`~ik_viewer.formats.bvh.write_bvh`
    writes (BVH.md's rule) of a motion read either way is never taken for an additive one.

    Args:
        root: The tree whose channels ``values`` holds.
        values: ``(n_frames, n_channels)`` the frame values of that tree, file order.
    """
    offsets = channel_offsets(root)
    # A component under 1e-9 of the tree's largest OFFSET component is no OFFSET (a direction's rounding
    # residue): a writer keeps 15 digits of the largest, so a file read back sees what its writer saw.
    scale = max((abs(c) for j in root.walk() for k in j.children + [j] for c in k.offset), default=0.0)
    moved = np.abs(offsets) > NEGLIGIBLE * scale
    if values.shape[0] == 0 or not moved.any():
        return "replace", None  # the rules agree
    v, o = values[:, moved], offsets[moved]
    added = float(np.median(np.abs(v), axis=0).sum()) < ADDED_BELOW * float(np.median(np.abs(v - o), axis=0).sum())
    # How far the other rule would move each joint (and all below it): its channelled part of OFFSET.
    shift = {
        j.name: math.hypot(*(j.offset["xyz".index(c[1])] for c in j.channels if c in TRANSLATION_DOFS))
        for j in root.walk()
    }
    name = max(shift, key=shift.__getitem__)
    if added:
        return "add", (
            "position channels read as added to OFFSET (they stay near zero while OFFSET does not, so the file "
            f"was written that way); read as replacing OFFSET, as Blender does, {name} would move by {shift[name]:.6g}"
        )
    return "replace", (
        "position channels read as replacing OFFSET, as Blender does (BVH.md); "
        f"added to OFFSET instead, {name} would move by {shift[name]:.6g}"
    )


def unique_name(name: str, taken: dict[str, int]) -> str:
    """``name``, else ``name_2``, ``name_3``, ...: the first not taken (in any case), which it takes.

    ``taken`` maps each name taken (lower case) to the first suffix not yet
    tried after it, so a search never tries a suffix twice: n End Sites of one
    joint (``Hand_end``, ``Hand_end_2``, ...) cost O(n), not O(n²).
    """
    stem = name.lower()
    if stem not in taken:
        taken[stem] = 2
        return name
    k = taken[stem]
    while f"{stem}_{k}" in taken:
        k += 1
    taken[stem] = k + 1
    taken[f"{stem}_{k}"] = 2
    return f"{name}_{k}"


def skeleton_from_joint(root: Joint, *, name: str = "", path: str = "") -> tuple[Skeleton, NDArray[np.intp]]:
    """The skeleton of one BVH tree, and where each channel's values go.

    The mapping, written once:

    * Every joint is a bone that starts at the joint, with ``C = I`` (rest frames
      are world aligned, as BVH's are). Its DOF tokens are its channels in
      *reverse* order: BVH composes ``Zrotation Xrotation Yrotation`` as
      ``Rz·Rx·Ry`` (the first listed is outermost), the model applies the first
      token first (``M = R_last ... R_first``). Position channels are
      translations in the parent's frame, which a bone's ``tx ty tz`` are too.
    * A bone's vector is the OFFSET its children share: the one child's offset,
      or the End Site's. The root's is always zero (its end is its position), and
      the root OFFSET is the skeleton's ``root_position``.
    * Where children sit at different offsets (or an End Site sits beside child
      joints), the bone has length zero; each child with a non-zero offset hangs
      from a zero-DOF helper bone (``helper="offset"``) whose vector is that
      offset, and each End Site becomes a helper (``helper="end"``). Helpers are
      named after what they lead to (``LeftUpLeg_offset``, ``Head_end``).

    Returns:
        The skeleton and ``(n_channels,)``: for each channel value of a frame
        line (file order), its index in the pose vector.
    """
    joints = root.walk()
    taken = dict.fromkeys((j.name.lower() for j in joints), 2)
    bones: list[Bone] = []
    column: list[int] = []  # for each pose index, the channel it comes from
    channel_start: dict[int, int] = {}
    k = 0
    for j in joints:
        channel_start[id(j)] = k
        k += len(j.channels)
    inf = np.array([-np.inf, np.inf])
    eye = np.eye(3)

    def add(name: str, parent: int, vector: Vec3, dofs: tuple[str, ...], first: int, line: int, helper: str) -> int:
        v = np.array(vector, dtype=np.float64)
        length = float(np.linalg.norm(v))
        index = len(bones)
        bones.append(
            Bone(
                name=name,
                index=index,
                parent=parent,
                direction_world=v / length if length > 0 else np.zeros(3),
                length=length,
                C_world_axis=eye,
                dofs=dofs,
                limits=np.tile(inf, (len(dofs), 1)),
                dof_start=len(column),
                line=line,
                helper=helper,
            )
        )
        column.extend(first + len(dofs) - 1 - i for i in range(len(dofs)))  # dofs are the channels reversed
        return index

    # Depth first in file order, so each bone's children (helpers included) keep the file's order.
    stack: list[tuple[Joint | EndSite, int, str]] = [(root, -1, "")]
    while stack:
        item, parent, owner = stack.pop()
        if isinstance(item, EndSite):
            add(unique_name(f"{owner}_end", taken), parent, item.offset, (), 0, item.line, "end")
            continue
        j = item
        if parent >= 0 and owner == "offset":
            parent = add(unique_name(f"{j.name}_offset", taken), parent, j.offset, (), 0, j.line, "offset")
        offsets = [c.offset for c in j.children]
        sites = [c for c in j.children if isinstance(c, EndSite)]
        kids = [c for c in j.children if isinstance(c, Joint)]
        shared = parent >= 0 and len(set(offsets)) == 1 and (not sites or not kids) and len(sites) <= 1
        me = add(
            j.name,
            parent,
            offsets[0] if shared else (0.0, 0.0, 0.0),
            tuple(reversed(j.channels)),
            channel_start[id(j)],
            j.line,
            "",
        )
        later: list[tuple[Joint | EndSite, int, str]] = []
        for c in j.children:
            if isinstance(c, EndSite):
                if not shared:
                    later.append((c, me, j.name))
            else:
                later.append((c, me, "" if shared or not any(c.offset) else "offset"))
        stack.extend(reversed(later))
    for b in bones:
        for arr in (b.direction_world, b.limits):
            arr.flags.writeable = False
    skel = Skeleton(bones=tuple(bones), root_position=np.array(root.offset), name=name, path=path)
    pose_of_channel = np.empty(k, dtype=np.intp)
    pose_of_channel[np.array(column, dtype=np.intp)] = np.arange(len(column))
    return skel, pose_of_channel


def tree_pose(
    root: Joint, values: NDArray[np.float64], *, name: str = "", path: str = "", rule: PositionRule | None = None
) -> tuple[Skeleton, NDArray[np.float64], str | None]:
    """The skeleton of one BVH tree (:func:`skeleton_from_joint`) and its frames as the model's pose values.

    The reader's and the writer's :func:`~ik_viewer.formats.bvh.to_bvh` one way from
    channel values to poses: rotations from degrees to radians, and position
    channels, by the rule they were written by, to moves from the rest position
    (under BVH.md's rule, the channel minus the OFFSET component it replaces).

    Args:
        root: The tree.
        values: ``(n_frames, n)`` frame values as the file writes them, the tree's
            channels first (a file's other ROOTs may follow).
        name, path: As for :func:`skeleton_from_joint`.
        rule: The position rule of ``values``; None: found by :func:`position_rule`.

    Returns:
        ``(skeleton, (n_frames, n_dofs) pose values, the warning text of`` :func:`position_rule` ``or None)``.
    """
    skel, pose_of_channel = skeleton_from_joint(root, name=name, path=path)
    channel_of_pose = np.argsort(pose_of_channel)  # every pose value is one channel of the tree
    pose = values.take(channel_of_pose, axis=1)
    why = None
    if rule is None:
        rule, why = position_rule(root, values[:, : pose.shape[1]])
    if rule == "replace":
        pose -= channel_offsets(root)[channel_of_pose]
    pose *= np.where(skel.rotation_mask(), math.pi / 180.0, 1.0)
    return skel, pose, why
