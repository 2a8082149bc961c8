"""The glTF node tree of a skeleton and its animation, as arrays (core: numpy only).

The mapping, written once:

* Every bone of the file is a *joint node* at the bone's start, named as the file
  names it: an ASF bone at its start (the root at its position), a BVH joint at
  the joint. The BVH reader's zero-DOF helper bones (``helper="offset"``,
  ``"end"``) are folded away: a joint node's parent is the node of the nearest
  bone above it that is not a helper.
* *End nodes* mark where the tree ends: a leaf bone's end (``NAME_end``), and a
  BVH End Site (its helper's name, ``Owner_end``).
* Rest frames are world aligned (as BVH's are), so at rest every node's rotation
  is the identity and its translation is its offset from its parent node; a
  joint's world rotation at a frame is then the bone's ``G_b`` and its local
  rotation ``G_parent⁻¹·G_b`` (``C·M·C⁻¹`` for an ASF bone). Local transforms are
  read off :func:`~ik_viewer.model.fk.bone_frames`, so FK is the one source of
  every number.
* Rotation channels: every joint whose bone has rotation DOFs; quaternions
  ``(x, y, z, w)``, the first with ``w ≥ 0`` and each next one on the side of its
  predecessor (no sign flips). Translation channels: the root, and any node that
  moves from its rest offset (``tx ty tz`` DOFs that move, or an ``l`` stretch
  above it).
* Lengths are metres: file units times ``metres_per_unit`` (by default the
  skeleton's :func:`~ik_viewer.model.humanoid.metres_per_unit`). Axes are the file's
  (CMU and BVH files are Y up, as glTF is).
* The animation is computed a block of frames at a time (:data:`BLOCK_BONE_FRAMES`)
  straight into the float32 arrays the file holds, so the work is linear in the frames
  and the memory beyond the output's own size stays that of one block.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ik_viewer.model.fk import bone_frames
from ik_viewer.model.skeleton import ROTATION_DOFS, TRANSLATION_DOFS, Bone, Skeleton

_EYE = np.eye(3)
BLOCK_BONE_FRAMES = 1 << 13
"""Frames times bones FK'd at a time (the block's ``bone_frames`` arrays: about 1.5 MB)."""
MIN_BLOCK_FRAMES = 4  # a huge skeleton still gets a few frames per block: FK loops over its bones per block


@dataclass(frozen=True)
class Node:
    """One glTF node of the skeleton.

    Attributes:
        name: The bone's or joint's name as the file writes it (``NAME_end`` for an end node).
        parent: Index of the parent node, ``-1`` for the root.
        bone: The bone whose start (a joint node) or end (an end node) it sits at.
        is_end: True for an end node.
    """

    name: str
    parent: int
    bone: int
    is_end: bool


@dataclass(frozen=True, eq=False)
class Rig:
    """A skeleton's glTF nodes and their animation.

    Attributes:
        nodes: Parents before children, the root first.
        rest_local_m: ``(n_nodes, 3)`` rest translation of each node from its parent, metres.
        rest_world_m: ``(n_nodes, 3)`` rest position of each node, metres.
        frame_time_s: Seconds per frame.
        times_s: ``(n_frames,)`` key times, frame 0 at 0 s.
        rotated: Nodes with a rotation channel.
        rotations: ``(len(rotated), n_frames, 4)`` float32, as the file holds them: local rotations,
            unit quaternions ``(x, y, z, w)``.
        moved: Nodes with a translation channel (the root first).
        translations_m: ``(len(moved), n_frames, 3)`` float32, as the file holds them: local
            translations, metres (inf where a value is beyond float32's range).
        metres_per_unit: The scale from file units.
    """

    nodes: tuple[Node, ...]
    rest_local_m: NDArray[np.float64]
    rest_world_m: NDArray[np.float64]
    frame_time_s: float
    times_s: NDArray[np.float64]
    rotated: tuple[int, ...]
    rotations: NDArray[np.float32]
    moved: tuple[int, ...]
    translations_m: NDArray[np.float32]
    metres_per_unit: float


def is_helper(b: Bone) -> bool:
    """A BVH reader's helper bone (zero DOFs, world-aligned), which has no node of its own."""
    return bool(b.helper) and b.parent >= 0 and not b.dofs and np.array_equal(b.C_world_axis, _EYE)


def rig_nodes(skel: Skeleton) -> tuple[Node, ...]:
    """The joint and end nodes of a skeleton, parents first (see the module notes)."""
    taken = {b.name.lower() for b in skel.bones}
    nodes: list[Node] = []
    node_of: dict[int, int] = {}  # bone -> the node of the nearest non-helper bone at or above it
    for i in skel.fk_order:
        b = skel.bones[i]
        above = node_of[b.parent] if b.parent >= 0 else -1
        if is_helper(b):
            node_of[i] = above
            if b.helper == "end" or not skel.children(i):
                nodes.append(Node(b.name, above, i, True))
            continue
        node_of[i] = len(nodes)
        nodes.append(Node(b.name, above, i, False))
        if not skel.children(i):
            name, k = f"{b.name}_end", 2
            while name.lower() in taken:
                name, k = f"{b.name}_end{k}", k + 1
            taken.add(name.lower())
            nodes.append(Node(name, node_of[i], i, True))
    return tuple(nodes)


def quaternions(R: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit quaternions ``(..., 4)`` as ``(x, y, z, w)`` of rotation matrices ``(..., 3, 3)``.

    Each from the largest of ``|w|, |x|, |y|, |z|`` (no cancellation near any angle);
    ``q`` and ``-q`` are the same rotation, and which one comes out is not fixed here.
    """
    r = R
    t = r[..., 0, 0] + r[..., 1, 1] + r[..., 2, 2]
    squares = np.stack(
        [
            1.0 + 2.0 * r[..., 0, 0] - t,
            1.0 + 2.0 * r[..., 1, 1] - t,
            1.0 + 2.0 * r[..., 2, 2] - t,
            1.0 + t,
        ],
        axis=-1,
    )  # 4x², 4y², 4z², 4w²
    big = np.argmax(squares, axis=-1)
    s = np.sqrt(np.maximum(np.take_along_axis(squares, big[..., None], -1)[..., 0], 1e-300))  # 2|q_big|
    a, b, c = r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]  # 4w(x,y,z)
    d, e, f = r[..., 0, 1] + r[..., 1, 0], r[..., 0, 2] + r[..., 2, 0], r[..., 1, 2] + r[..., 2, 1]  # 4xy,4xz,4yz
    cases = np.stack(
        [
            np.stack([s * s, d, e, a], -1),  # x largest: times 4x -> (4x², 4xy, 4xz, 4xw)
            np.stack([d, s * s, f, b], -1),
            np.stack([e, f, s * s, c], -1),
            np.stack([a, b, c, s * s], -1),
        ],
        axis=-2,
    )
    q = np.take_along_axis(cases, big[..., None, None], -2)[..., 0, :] / (2.0 * s[..., None])
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def continuous(q: NDArray[np.float64], before: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """``(..., n_frames, 4)`` quaternions with the first ``w ≥ 0`` and each next on its predecessor's side.

    ``before``: ``(..., 4)`` the frame before the first (the previous block's last), whose
    side the first one takes instead.
    """
    out = np.array(q, dtype=np.float64)
    if out.shape[-2] == 0:
        return out
    if before is None:
        first = np.where(out[..., :1, 3:] < 0, -1.0, 1.0)
    else:
        first = np.where(np.sum(out[..., :1, :] * before[..., None, :], axis=-1, keepdims=True) < 0, -1.0, 1.0)
    out[..., :1, :] *= first
    if out.shape[-2] > 1:
        dots = np.sum(out[..., 1:, :] * out[..., :-1, :], axis=-1, keepdims=True)
        flips = np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=-2)
        out[..., 1:, :] *= flips
    return out


def _moves(skel: Skeleton, values: NDArray[np.float64], bone: int, tokens: tuple[str, ...]) -> bool:
    """Whether any of ``tokens`` of ``bone`` is non-zero in some frame."""
    b = skel.bones[bone]
    rows = [b.dof_start + k for k, d in enumerate(b.dofs) if d in tokens]
    return bool(rows) and bool(values[:, rows].any())


def _between(skel: Skeleton, first: int, last: int) -> list[int]:
    """The bones from ``first`` up its ancestors to ``last``, both included (``first`` < 0: none)."""
    out: list[int] = []
    i = first
    while i >= 0:
        out.append(i)
        if i == last:
            break
        i = skel.bones[i].parent
    return out


def build_rig(
    skel: Skeleton,
    values: NDArray[np.float64],
    frame_time: float,
    metres_per_unit: float,
    *,
    nodes: tuple[Node, ...] | None = None,
) -> Rig:
    """The nodes and the animation of a motion.

    Args:
        skel: The skeleton.
        values: ``(n_frames, n_dofs)`` poses in the skeleton layout, at least one frame.
        frame_time: Seconds per frame.
        metres_per_unit: Metres per file unit.
        nodes: :func:`rig_nodes` of ``skel``, when the caller has them already.
    """
    nodes = rig_nodes(skel) if nodes is None else nodes
    n_frames = values.shape[0]
    rest = bone_frames(skel, skel.rest_pose().values)
    where_rest = np.array([rest.end_world[n.bone] if n.is_end else rest.start_world[n.bone] for n in nodes])
    rest_world = where_rest * metres_per_unit
    rest_local = rest_world.copy()
    for k, n in enumerate(nodes):
        if n.parent >= 0:
            rest_local[k] = rest_world[k] - rest_world[n.parent]
    rotated = tuple(
        k for k, n in enumerate(nodes) if not n.is_end and any(d in ROTATION_DOFS for d in skel.bones[n.bone].dofs)
    )
    moved: list[int] = []
    for k, n in enumerate(nodes):
        if n.parent < 0:
            moved.append(k)
            continue
        top = nodes[n.parent].bone
        if n.is_end:
            stretch = _between(skel, n.bone, top)
        else:
            stretch = _between(skel, skel.bones[n.bone].parent, top)
        if (not n.is_end and _moves(skel, values, n.bone, TRANSLATION_DOFS)) or any(
            _moves(skel, values, i, ("l",)) for i in stretch
        ):
            moved.append(k)
    rotations = np.empty((len(rotated), n_frames, 4), dtype=np.float32)
    translations = np.empty((len(moved), n_frames, 3), dtype=np.float32)
    animation = _Animation(skel, nodes, rotated, tuple(moved), metres_per_unit)
    step = max(MIN_BLOCK_FRAMES, BLOCK_BONE_FRAMES // max(len(skel.bones), 1))
    last: NDArray[np.float64] | None = None
    for a in range(0, n_frames, step):
        last = animation.block(values[a : a + step], rotations[:, a : a + step], translations[:, a : a + step], last)
    return Rig(
        nodes=nodes,
        rest_local_m=rest_local,
        rest_world_m=rest_world,
        frame_time_s=float(frame_time),
        times_s=np.arange(n_frames, dtype=np.float64) * float(frame_time),
        rotated=rotated,
        rotations=rotations,
        moved=tuple(moved),
        translations_m=translations,
        metres_per_unit=metres_per_unit,
    )


@dataclass(frozen=True)
class _Animation:
    """What a block of frames needs to fill its part of the channels."""

    skel: Skeleton
    nodes: tuple[Node, ...]
    rotated: tuple[int, ...]
    moved: tuple[int, ...]
    metres_per_unit: float

    def block(
        self,
        values: NDArray[np.float64],
        rotations: NDArray[np.float32],
        translations: NDArray[np.float32],
        before: NDArray[np.float64] | None,
    ) -> NDArray[np.float64] | None:
        """Fill ``rotations`` ``(len(rotated), m, 4)`` and ``translations`` ``(len(moved), m, 3)`` for the
        ``m`` frames of ``values``; returns the block's last quaternions (the next block's ``before``)."""
        nodes = self.nodes
        frames = bone_frames(self.skel, values)
        G = frames.G_world_bone  # (m, n_bones, 3, 3)
        last = None
        if self.rotated:
            mine = np.array([nodes[k].bone for k in self.rotated])
            parents = np.array([nodes[nodes[k].parent].bone if nodes[k].parent >= 0 else -1 for k in self.rotated])
            R = G[:, mine]
            has_parent = parents >= 0
            if has_parent.any():
                Gp = G[:, parents[has_parent]]
                R[:, has_parent] = np.swapaxes(Gp, -1, -2) @ R[:, has_parent]
            q = continuous(np.moveaxis(quaternions(R), 0, 1), before)
            rotations[...] = q
            last = q[:, -1]
        for row, k in enumerate(self.moved):
            n = nodes[k]
            here = frames.end_world[:, n.bone] if n.is_end else frames.start_world[:, n.bone]
            if n.parent < 0:
                local = here
            else:
                top = nodes[n.parent].bone
                local = np.einsum("fji,fj->fi", G[:, top], here - frames.start_world[:, top])
            with np.errstate(over="ignore"):  # beyond float32: inf, which the writer refuses
                translations[row] = local * self.metres_per_unit
        return last
