"""The pose transfer: each mapped target segment turned as its source segment turns, rest poses aligned.

For a mapped pair, with ``G`` a bone's world rotation and ``0`` its rest (all-zero) pose:

* the rest alignment ``Q`` is the smallest rotation that takes the target segment's rest
  direction onto the source segment's (arms out, T-pose, A-pose all fall away here);
* in each frame the target bone's world rotation is ``ΔR·Q·G_t0``, ``ΔR = G_s·G_s0ᵀ`` the source
  bone's turn from its rest. So the target segment points where the source segment points, and
  its twist follows the source bone's frame.

A target bone left out of the map between two mapped ones of a chain (the target's spine bones
between its mapped ends) takes a turn spread between theirs by its place on the chain; any other
unmapped bone keeps its rest pose under its parent. The world rotations are then turned into each
bone's own DOF values, parents first (:func:`local_values`): exactly, as continuous Euler angles,
for a bone with three rotation axes; for fewer axes, the angles that bring its segment's direction
nearest the wanted one. An ASF target's limits are then held.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ik_viewer.formats.bvh import euler_angles
from ik_viewer.model.fk import bone_frames
from ik_viewer.model.rotations import euler_matrix
from ik_viewer.model.skeleton import ROTATION_DOFS, Skeleton

#: Gauss-Newton steps on a segment's direction for a bone with fewer than three rotation axes.
DIRECTION_STEPS = 6


def smallest_rotation(u: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(..., 3, 3)``: the smallest rotation taking unit ``u`` onto unit ``v`` (``(..., 3)``); for
    opposite vectors, a half turn about an axis perpendicular to ``u``."""
    axis = np.cross(u, v)
    c = np.einsum("...i,...i->...", u, v)
    K = _skew(axis)
    R = np.eye(3) + K + (K @ K) / np.maximum(1.0 + c, 1e-12)[..., None, None]
    opposite = c < -1.0 + 1e-9
    if np.any(opposite):
        uo = u[opposite]
        helper = np.where(np.abs(uo[:, :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
        w = np.cross(uo, helper)
        w /= np.linalg.norm(w, axis=1, keepdims=True)
        R[opposite] = 2.0 * np.einsum("ni,nj->nij", w, w) - np.eye(3)
    return R


def _skew(a: NDArray[np.float64]) -> NDArray[np.float64]:
    K = np.zeros(a.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -a[..., 2], a[..., 1], -a[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = a[..., 2], -a[..., 1], a[..., 0]
    return K


def slerp(A: NDArray[np.float64], B: NDArray[np.float64], t: float) -> NDArray[np.float64]:
    """``(..., 3, 3)``: the rotation ``t`` of the way from ``A`` to ``B`` (the short way)."""
    D = np.swapaxes(A, -1, -2) @ B
    w = np.stack([D[..., 2, 1] - D[..., 1, 2], D[..., 0, 2] - D[..., 2, 0], D[..., 1, 0] - D[..., 0, 1]], axis=-1)
    s = 0.5 * np.linalg.norm(w, axis=-1)
    angle = np.arctan2(s, 0.5 * (np.trace(D, axis1=-2, axis2=-1) - 1.0))
    axis = w / np.maximum(2.0 * s, 1e-300)[..., None]
    K = _skew(axis)
    a = (t * angle)[..., None, None]
    return A @ (np.eye(3) + np.sin(a) * K + (1.0 - np.cos(a)) * (K @ K))


def segment_vectors(skel: Skeleton, end: NDArray[np.float64], start: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(..., n_bones, 3)`` each bone's segment, ``end − start``; a bone of zero length takes its first
    child's (a BVH joint whose next joint sits on it), as far down as needed."""
    seg = end - start
    out = seg.copy()
    for i in reversed(skel.fk_order):  # children first
        if skel.bones[i].length <= 1e-12 and skel.children(i):
            out[..., i, :] = out[..., skel.children(i)[0], :]
    return out


def unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)


def target_rotations(
    source: Skeleton,
    source_values: NDArray[np.float64],
    target: Skeleton,
    pairs: list[tuple[int, int]],
    spread: list[tuple[int, int, int, float]],
) -> dict[int, NDArray[np.float64]]:
    """``{target bone: (F, 3, 3) world rotation}`` of the mapped target bones and the spread ones.

    Args:
        pairs: ``(source bone, target bone)`` indices (:meth:`BoneMap.resolve`).
        spread: ``(target bone, lower mapped target bone, upper mapped target bone, t)``: a turn
            ``t`` of the way from the lower one's to the upper one's.
    """
    s0 = bone_frames(source, np.zeros(source.n_dofs))
    t0 = bone_frames(target, np.zeros(target.n_dofs))
    frames = bone_frames(source, source_values)
    d_s0 = unit(segment_vectors(source, s0.end_world, s0.start_world))
    d_t0 = unit(segment_vectors(target, t0.end_world, t0.start_world))
    turn: dict[int, NDArray[np.float64]] = {}
    align: dict[int, NDArray[np.float64]] = {}
    for si, ti in pairs:
        turn[ti] = frames.G_world_bone[:, si] @ s0.G_world_bone[si].T
        align[ti] = smallest_rotation(d_t0[ti], d_s0[si])
    for ti, lo, hi, t in spread:
        turn[ti] = slerp(turn[lo], turn[hi], t)
        align[ti] = slerp(align[lo][None], align[hi][None], t)[0]
    return {ti: turn[ti] @ align[ti] @ t0.G_world_bone[ti] for ti in turn}


def spread_bones(target: Skeleton, chain: tuple[int, ...], mapped: set[int]) -> list[tuple[int, int, int, float]]:
    """The unmapped bones of ``chain`` (bone indices, lowest first) between two mapped ones, each with
    its two neighbours and its place between them (:func:`target_rotations`'s ``spread``)."""
    out = []
    marks = [k for k, b in enumerate(chain) if b in mapped]
    for a, b in zip(marks, marks[1:]):
        for k in range(a + 1, b):
            out.append((chain[k], chain[a], chain[b], (k - a) / (b - a)))
    return out


def local_values(target: Skeleton, rotations: dict[int, NDArray[np.float64]], n_frames: int) -> NDArray[np.float64]:
    """``(F, n_dofs)`` the target's rotation DOF values that give each bone of ``rotations`` its world
    rotation (the others keep their rest pose under their parent), parents first; translation DOFs 0."""
    values = np.zeros((n_frames, target.n_dofs))
    achieved: list[NDArray[np.float64] | None] = [None] * len(target.bones)
    rest = bone_frames(target, np.zeros(target.n_dofs))
    d_rest = segment_vectors(target, rest.end_world, rest.start_world)
    for i in target.fk_order:
        b = target.bones[i]
        C = b.C_world_axis
        parent = achieved[b.parent] if b.parent >= 0 else np.broadcast_to(np.eye(3), (n_frames, 3, 3))
        assert parent is not None
        rot = [k for k, d in enumerate(b.dofs) if d in ROTATION_DOFS]
        if i in rotations and rot:
            M = C.T @ np.swapaxes(parent, -1, -2) @ rotations[i] @ C  # (F, 3, 3): the bone's own turn
            tokens = [b.dofs[k] for k in rot]
            angles = _angles(M, tokens, parent, C, rotations[i], d_rest[i], rest.G_world_bone[i])
            values[:, [b.dof_start + k for k in rot]] = angles
        own = euler_matrix([t[1] for t in b.dofs if t in ROTATION_DOFS], values[:, [b.dof_start + k for k in rot]])
        achieved[i] = parent @ C @ own @ C.T
    return values


def _angles(
    M: NDArray[np.float64],
    tokens: list[str],
    parent: NDArray[np.float64],
    C: NDArray[np.float64],
    wanted: NDArray[np.float64],
    d_rest: NDArray[np.float64],
    G_rest: NDArray[np.float64],
) -> NDArray[np.float64]:
    """``(F, k)``: the angles of the bone's rotation tokens (first applied first) for its own turn ``M``."""
    axes = [t[1] for t in tokens]
    if len(axes) == 3 and len(set(axes)) == 3:  # exact: M = R(t3) R(t2) R(t1)
        return euler_angles(M, "".join(reversed(axes)).upper())[..., ::-1]
    full = axes + [a for a in "xyz" if a not in axes]  # the missing axes applied last, then dropped
    if len(set(axes)) != len(axes):
        full = list(dict.fromkeys(axes)) + [a for a in "xyz" if a not in axes]
    start = euler_angles(M, "".join(reversed(full)).upper())[..., ::-1]
    q = np.stack([start[:, full.index(a)] for a in axes], axis=1)
    # then the angles whose segment direction is nearest the wanted one (Gauss-Newton)
    if not np.linalg.norm(d_rest) > 0:
        return q
    local = G_rest.T @ d_rest  # the segment in the bone's own frame
    goal = unit(wanted @ local)

    def direction(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return unit(parent @ C @ euler_matrix(axes, x) @ C.T @ local)

    for _ in range(DIRECTION_STEPS):
        d = direction(q)
        r = d - goal
        J = np.empty(r.shape + (len(axes),))
        for k in range(len(axes)):
            dq = np.zeros(len(axes))
            dq[k] = 1e-6
            J[..., k] = (direction(q + dq) - d) / 1e-6
        JT = np.swapaxes(J, -1, -2)
        step = np.linalg.solve(JT @ J + 1e-9 * np.eye(len(axes)), -(JT @ r[..., None]))[..., 0]
        q = q + step
    return q
