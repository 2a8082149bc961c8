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

import math
import weakref
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, overload

import numpy as np
from numpy.typing import NDArray

from .rotations import axis_rotation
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


def bone_frames(skeleton: Skeleton, values: NDArray[np.float64], bones: Iterable[int] | None = None) -> BoneFrames:
    """World rotations and positions of every bone.

    Args:
        skeleton: The skeleton.
        values: DOF values in the skeleton layout, shape ``(..., n_dofs)``.
        bones: Only these bones (indices) and their ancestors are computed, over many frames (the
            others' entries are then not set); None: every bone.

    Returns:
        :class:`BoneFrames` with leading shape ``values.shape[:-1]``.
    """
    values = np.asarray(values, dtype=np.float64)
    if values.ndim == 1:  # one pose (the viewer, every frame): 3x3 products, not frame-long vectors
        return _bone_frames_one(skeleton, values)
    only = None if bones is None else frozenset(j for i in bones for j in skeleton.ancestors(i))
    G, pre, start, end = _fk(skeleton, values, rotations=True, only=only)
    lead = values.shape[:-1]
    n_bones = len(skeleton.bones)

    def out(a: NDArray[np.float64], tail: tuple[int, ...]) -> NDArray[np.float64]:
        return np.moveaxis(a, -1, 0).reshape(lead + (n_bones,) + tail)

    assert G is not None and pre is not None
    return BoneFrames(out(G, (3, 3)), out(pre, (3, 3)), out(start, (3,)), out(end, (3,)))


def rest_height(skeleton: Skeleton) -> float:
    """Height of the rest pose, file units: the vertical (y) extent of every bone's start and end.

    What :func:`~ik_viewer.model.humanoid.metres_per_unit` sizes a skeleton without legs by
    (the viewer's display scale, the solver's and the motion edits' metres).
    """
    rest = bone_frames(skeleton, skeleton.rest_pose().values)
    y = np.concatenate([rest.start_world[:, 1], rest.end_world[:, 1]])
    return float(y.max() - y.min())


def dof_axes_world(
    skeleton: Skeleton, frames: BoneFrames, values: NDArray[np.float64], bone: int
) -> NDArray[np.float64]:
    """World axis of each rotation DOF of one bone: its columns of the angular Jacobian.

    With ``M = R_n ⋯ R_1`` (the first token applied first), turning token ``i``
    turns the bone about ``G_parent C_b R_n ⋯ R_{i+1} e_i``.

    Args:
        skeleton: The skeleton.
        frames: ``bone_frames(skeleton, values)`` of one pose.
        values: ``(n_dofs,)`` that pose.
        bone: The bone's index.

    Returns:
        ``(k, 3)`` unit axes, world, one per rotation token of the bone in token order.
    """
    b = skeleton.bones[bone]
    rot = [(k, d) for k, d in enumerate(b.dofs) if d in ROTATION_DOFS]
    R = np.array(frames.R_world_pre[bone], dtype=np.float64)
    axes = np.empty((len(rot), 3))
    for j in reversed(range(len(rot))):
        k, d = rot[j]
        axes[j] = R[:, "xyz".index(d[1])]
        R = R @ axis_rotation(d[1], float(values[b.dof_start + k]))
    return axes


def _rotate_columns(X: NDArray[np.float64], axis: int, c: NDArray[np.float64], s: NDArray[np.float64]) -> None:
    """In place ``X <- X @ R_axis`` for rotations stored as ``(3, 3, n)``."""
    j, k = (axis + 1) % 3, (axis + 2) % 3
    xj, xk = X[:, j, :].copy(), X[:, k, :]
    X[:, j, :] = xj * c + xk * s
    X[:, k, :] = xk * c - xj * s


def _bone_frames_one(skeleton: Skeleton, values: NDArray[np.float64]) -> BoneFrames:
    """:func:`bone_frames` of one pose ``(n_dofs,)``: the products of :func:`_fk` in Python floats.

    For frame-long vectors numpy's per-call cost is nothing; for one pose (the viewer
    draws one every frame) it is all there is, and plain floats take a fraction of it.
    Matrices are row-major 9-lists.
    """
    if values.shape != (skeleton.n_dofs,):
        raise ValueError(f"expected values of shape (..., {skeleton.n_dofs}), got {values.shape}")
    n_bones = len(skeleton.bones)
    v = values.tolist()
    cos, sin = [math.cos(x) for x in v], [math.sin(x) for x in v]
    G: list[list[float]] = [[]] * n_bones
    pre: list[list[float]] = [[]] * n_bones
    start: list[list[float]] = [[]] * n_bones
    end: list[list[float]] = [[]] * n_bones
    frames = _axis_frames(skeleton)
    for i in skeleton.fk_order:
        b = skeleton.bones[i]
        C, u = frames[i]  # C_b row-major, and C_bᵀ·direction
        if b.parent < 0:
            R_pre = list(C)
            s = skeleton.root_position.tolist()
        else:
            R_pre = _mul9(G[b.parent], C)
            s = list(end[b.parent])
        pre[i] = R_pre
        length = b.length
        K = list(R_pre)  # becomes R_pre M, M = R_k ... R_1
        for k in reversed(range(len(b.dofs))):
            d, row = b.dofs[k], b.dof_start + k
            if d in ROTATION_DOFS:
                j = ("xyz".index(d[1]) + 1) % 3
                m = (j + 1) % 3
                c, sn = cos[row], sin[row]
                for r in (0, 3, 6):
                    kj, km = K[r + j], K[r + m]
                    K[r + j] = kj * c + km * sn
                    K[r + m] = km * c - kj * sn
            elif d in TRANSLATION_DOFS:
                axis = TRANSLATION_DOFS.index(d)
                t = v[row]
                if b.parent >= 0:
                    s = [s[r] + t * R_pre[3 * r + axis] for r in range(3)]
                else:
                    s[axis] += t
            else:  # "l": stretch along the bone
                length = b.length + v[row]
        G[i] = _mul9T(K, C)
        start[i] = s
        end[i] = [s[r] + (K[3 * r] * u[0] + K[3 * r + 1] * u[1] + K[3 * r + 2] * u[2]) * length for r in range(3)]
    return BoneFrames(
        np.array(G).reshape(n_bones, 3, 3),
        np.array(pre).reshape(n_bones, 3, 3),
        np.array(start),
        np.array(end),
    )


_AxisFrames = tuple[tuple[list[float], list[float]], ...]
_AXIS_FRAMES: weakref.WeakKeyDictionary[Skeleton, _AxisFrames] = weakref.WeakKeyDictionary()


def _axis_frames(skeleton: Skeleton) -> _AxisFrames:
    """Per bone, ``C_b`` as a row-major 9-list and ``C_bᵀ·direction_b`` (a skeleton is frozen: kept
    per skeleton in a weak mapping, which goes with it)."""
    found = _AXIS_FRAMES.get(skeleton)
    if found is None:
        found = _AXIS_FRAMES[skeleton] = tuple(
            (b.C_world_axis.reshape(9).tolist(), (b.C_world_axis.T @ b.direction_world).tolist())
            for b in skeleton.bones
        )
    return found


def _mul9(A: list[float], B: list[float]) -> list[float]:
    """``A @ B`` of row-major 3x3 9-lists."""
    return [A[r] * B[c] + A[r + 1] * B[c + 3] + A[r + 2] * B[c + 6] for r in (0, 3, 6) for c in (0, 1, 2)]


def _mul9T(A: list[float], B: list[float]) -> list[float]:
    """``A @ Bᵀ`` of row-major 3x3 9-lists."""
    return [A[r] * B[c] + A[r + 1] * B[c + 1] + A[r + 2] * B[c + 2] for r in (0, 3, 6) for c in (0, 3, 6)]


def _fk(
    skeleton: Skeleton, values: NDArray[np.float64], rotations: bool, only: frozenset[int] | None = None
) -> tuple[NDArray[np.float64] | None, NDArray[np.float64] | None, NDArray[np.float64], NDArray[np.float64]]:
    """FK over frames with rotations stored as ``(n_bones, 3, 3, n)``, points as ``(n_bones, 3, n)``.

    Keeping the frame axis last makes every operation a long contiguous vector
    operation; right-multiplying by one axis rotation touches two columns only.
    With ``only`` (bone indices with all their ancestors), only those bones are
    computed; the others' entries are left unset.
    """
    n_dofs = skeleton.n_dofs
    if values.shape[-1:] != (n_dofs,):
        raise ValueError(f"expected values of shape (..., {n_dofs}), got {values.shape}")
    V = np.ascontiguousarray(values.reshape(math.prod(values.shape[:-1]), n_dofs).T)  # (n_dofs, n)
    n = V.shape[1]
    if only is None:
        cos, sin = np.cos(V), np.sin(V)
    else:  # the sines and cosines of the bones computed only
        rows = [skeleton.bones[i].dof_start + k for i in only for k in range(len(skeleton.bones[i].dofs))]
        cos, sin = np.empty_like(V), np.empty_like(V)  # the other rows are never read
        cos[rows], sin[rows] = np.cos(V[rows]), np.sin(V[rows])
    n_bones = len(skeleton.bones)
    G = np.empty((n_bones, 3, 3, n))
    pre = np.empty((n_bones, 3, 3, n)) if rotations else None
    start = np.empty((n_bones, 3, n))
    end = np.empty((n_bones, 3, n))
    for i in skeleton.fk_order:
        if only is not None and i not in only:
            continue
        b = skeleton.bones[i]
        C = b.C_world_axis
        if b.parent < 0:
            R_pre = np.repeat(C[:, :, None], n, axis=2)
            s = np.repeat(skeleton.root_position[:, None], n, axis=1)
        else:
            R_pre = np.matmul(C.T, G[b.parent])  # row a: C^T G_p[a] = (G_p C)[a]
            s = end[b.parent].copy()
        if pre is not None:
            pre[i] = R_pre
        length: float | NDArray[np.float64] = b.length
        K = R_pre.copy()  # becomes R_pre M, M = R_k ... R_1
        for k in reversed(range(len(b.dofs))):
            d, row = b.dofs[k], b.dof_start + k
            if d in ROTATION_DOFS:
                _rotate_columns(K, "xyz".index(d[1]), cos[row], sin[row])
            elif d in TRANSLATION_DOFS:
                axis = TRANSLATION_DOFS.index(d)
                s += V[row] * (R_pre[:, axis, :] if b.parent >= 0 else np.eye(3)[:, axis, None])
            else:  # "l": stretch along the bone
                length = b.length + V[row]
        G[i] = np.matmul(C, K)  # row a: C K[a]^T ... = (K C^T)[a]
        start[i] = s
        end[i] = s + np.tensordot(K, C.T @ b.direction_world, axes=([1], [0])) * length
    return G, pre, start, end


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
    values = np.asarray(pose.values, dtype=np.float64)
    if values.shape == (skeleton.n_dofs,):  # one pose: straight-line Python floats, not 1-long vectors
        return _end_points_one(skeleton, values)
    end = _fk(skeleton, values, rotations=False)[3]
    return np.moveaxis(end, -1, 0).reshape(values.shape[:-1] + end.shape[:2])


_OnePose = tuple[Callable[..., tuple[float, ...]], list[int], tuple[float, ...], NDArray[np.int64]]
_ONE_POSE: weakref.WeakKeyDictionary[Skeleton, _OnePose] = weakref.WeakKeyDictionary()
"""Per skeleton, the generated FK of one pose (a weak mapping: it goes with its skeleton)."""


def _end_points_one(skeleton: Skeleton, values: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`forward_kinematics` of one pose ``(n_dofs,)``: ``(n_bones, 3)``.

    The FK is the straight-line code the IK generates for a chain (constants folded, zero
    terms dropped; :mod:`ik_viewer.ik.kernels.codegen`): the chain from the root to every leaf,
    each bone's end point an output. A numpy call costs about a microsecond, so for one pose
    this takes a small fraction of the vectorised FK over one frame.
    """
    plan = _ONE_POSE.get(skeleton)
    if plan is None:
        plan = _ONE_POSE[skeleton] = _one_pose_plan(skeleton)
    kernel, var_list, base, rows = plan
    v = values.tolist()
    p = kernel([v[j] for j in var_list], base, v)
    return np.array(p).reshape(-1, 3)[rows]


def _one_pose_plan(skeleton: Skeleton) -> _OnePose:
    """The chain of every bone (root translation free) and its FK of every bone's end point:
    ``(points(q, base, v), chain variables' pose indices, base frame, row of each bone in p)``."""
    from ik_viewer.ik.chain import build_chain  # the IK's kernels (which import this module) generate it
    from ik_viewer.ik.layout import KernelOutputs

    leaves = [b.name for b in skeleton.bones if not skeleton.children(b.index)]
    chain = build_chain(skeleton, leaves, None, root_translation=True)
    slot_of = {b: k for k, b in enumerate(chain.bones)}
    others = [b.index for b in skeleton.bones if b.index not in chain.effectors]
    kernel = chain.points_kernel(KernelOutputs(points=tuple(slot_of[b] for b in others)))
    rows = np.argsort(np.array([*chain.effectors, *others]))  # bone i's end point is row rows[i] of p
    base: Any = chain.base_frame(skeleton.rest_pose().values.tolist())  # from the root: no pose value read
    return kernel, chain.var_list(), base, rows


def bone_end_points(skeleton: Skeleton, values: NDArray[np.float64], bones: list[int]) -> NDArray[np.float64]:
    """``(n_frames, len(bones), 3)``: the world end points of the ``bones`` (indices) in each
    frame of ``values`` (``(n_frames, n_dofs)``), as :func:`forward_kinematics` gives them,
    computing only those bones and their ancestors."""
    only = frozenset(j for i in bones for j in skeleton.ancestors(i))
    end = _fk(skeleton, np.asarray(values, dtype=np.float64), rotations=False, only=only)[3]
    return np.moveaxis(end[bones], -1, 0)
