"""Forward kinematics for Acclaim skeletons, vectorised over frames.

Convention (column vectors, radians), from the Acclaim spec:
    * ``C_b`` is the bone's axis frame, ``M_b`` the rotation from its DOF values
      applied in token order, first token first.
    * Root: ``G_root = C_root M_root C_root^T``, position ``position + (tx, ty, tz)``.
    * Bone: ``G_b = G_parent C_b M_b C_b^T``; ``start_b = end_parent``;
      ``end_b = start_b + G_b (direction_b * (length_b + l))``.
    * Translation DOFs of a non-root bone move its start along the bone's axis
      frame: ``start_b = end_parent + G_parent C_b (tx, ty, tz)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import overload

import numpy as np
from numpy.typing import NDArray

from .rotations import euler_matrix
from .skeleton import ROTATION_DOFS, TRANSLATION_DOFS, Motion, Pose, Skeleton


@dataclass(frozen=True)
class BoneFrames:
    """World frames of every bone.

    Attributes:
        G_world_bone: ``(..., n_bones, 3, 3)`` world rotation ``G_b`` of each bone.
        R_world_pre: ``(..., n_bones, 3, 3)`` ``G_parent C_b`` (the root: ``C_root``),
            the frame in which the bone's own DOF rotations act.
        start_world: ``(..., n_bones, 3)`` start point of each bone.
        end_world: ``(..., n_bones, 3)`` end point of each bone (the root: its position).
    """

    G_world_bone: NDArray[np.float64]
    R_world_pre: NDArray[np.float64]
    start_world: NDArray[np.float64]
    end_world: NDArray[np.float64]


def bone_frames(skeleton: Skeleton, values: NDArray[np.float64]) -> BoneFrames:
    """World rotations and positions of every bone.

    Args:
        skeleton: The skeleton.
        values: DOF values in the skeleton layout, shape ``(..., n_dofs)``.

    Returns:
        :class:`BoneFrames` with leading shape ``values.shape[:-1]``.
    """
    values = np.asarray(values, dtype=np.float64)
    if values.shape[-1:] != (skeleton.n_dofs,):
        raise ValueError(f"expected values of shape (..., {skeleton.n_dofs}), got {values.shape}")
    lead = values.shape[:-1]
    n = len(skeleton.bones)
    G = np.empty(lead + (n, 3, 3))
    pre = np.empty(lead + (n, 3, 3))
    start = np.empty(lead + (n, 3))
    end = np.empty(lead + (n, 3))
    for i in skeleton.fk_order:
        b = skeleton.bones[i]
        v = values[..., b.dof_slice]
        rot = [k for k, d in enumerate(b.dofs) if d in ROTATION_DOFS]
        M = euler_matrix([b.dofs[k][1] for k in rot], v[..., rot])
        C = b.C_world_axis
        if b.parent < 0:
            R_pre = np.broadcast_to(C, lead + (3, 3))
            s = np.broadcast_to(skeleton.root_position, lead + (3,)).copy()
        else:
            R_pre = G[..., b.parent, :, :] @ C
            s = end[..., b.parent, :].copy()
        t_local = np.zeros(lead + (3,))
        for k, d in enumerate(b.dofs):
            if d in TRANSLATION_DOFS:
                t_local[..., TRANSLATION_DOFS.index(d)] = v[..., k]
        if b.parent < 0:
            s += t_local  # root translation is in world coordinates
        elif b.dofs and any(d in TRANSLATION_DOFS for d in b.dofs):
            s += np.einsum("...ij,...j->...i", R_pre, t_local)
        length = b.length + (v[..., b.dofs.index("l")] if "l" in b.dofs else 0.0)
        d_axis = C.T @ b.direction_world  # rest direction in the bone's axis frame
        pre[..., i, :, :] = R_pre
        G[..., i, :, :] = R_pre @ M @ C.T
        start[..., i, :] = s
        end[..., i, :] = s + np.einsum("...ij,j->...i", R_pre @ M, d_axis) * np.asarray(length)[..., None]
    return BoneFrames(G, pre, start, end)


@overload
def forward_kinematics(skeleton: Skeleton, pose: Pose) -> NDArray[np.float64]: ...
@overload
def forward_kinematics(skeleton: Skeleton, pose: Motion) -> NDArray[np.float64]: ...
def forward_kinematics(skeleton: Skeleton, pose: Pose | Motion) -> NDArray[np.float64]:
    """World end point of every bone.

    Args:
        skeleton: The skeleton.
        pose: One :class:`Pose` or a whole :class:`Motion`.

    Returns:
        ``(n_bones, 3)`` for a pose, ``(n_frames, n_bones, 3)`` for a motion, in
        the file's length units. The root's end point is its position.
    """
    return bone_frames(skeleton, pose.values).end_world
