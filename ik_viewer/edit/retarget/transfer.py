"""The pose transfer: each mapped target segment turned as its source segment turns, rest poses aligned.

For a mapped pair, with ``G`` a bone's world rotation and ``0`` its rest (all-zero) pose:

* the rest alignment ``Q`` is the smallest rotation that takes the target segment's rest
  direction onto the source segment's (arms out, T-pose, A-pose all fall away here); for a joint
  where the body branches (the pelvis: the spine up, the hip line across; the chest: the neck up,
  the shoulder line across) one direction leaves its turn about it undefined, so ``Q`` takes the
  target's rest *frame* of the two directions onto the source's (:func:`two_direction_frame`);
* in each frame the target bone's world rotation is ``ΔR·Q·G_t0``, ``ΔR = G_s·G_s0ᵀ`` the source
  bone's turn from its rest. So the target segment points where the source segment points, and
  its twist follows the source bone's frame.

A target bone left out of the map between two mapped ones of a chain (the target's spine bones
between its mapped ends) takes a turn spread between theirs by its place on the chain; any other
unmapped bone keeps its rest pose under its parent. A segment of no length on either side (a toe
bone that ends where it starts) has no direction to align: it takes its mapped parent's alignment.
The world rotations are then turned into each bone's own DOF values, parents first
(:func:`local_values`): exactly, as continuous Euler angles, for a bone with three rotation axes;
for fewer axes, the angles that bring its segment's direction nearest the wanted one.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ik_viewer.model.euler import euler_angles
from ik_viewer.model.fk import BoneFrames, bone_frames
from ik_viewer.model.rotations import euler_matrix
from ik_viewer.model.skeleton import ROTATION_DOFS, Skeleton

#: Gauss-Newton steps on a segment's direction for a bone with two rotation axes.
DIRECTION_STEPS = 6
#: A one-axis bone whose segment lies along its axis within this cosine turns about itself (a twist, CMU's
#: ``lwrist: dof ry``): its angle is its wanted turn's part about the axis, not a direction's.
HINGE_ALONG = 0.9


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


def two_direction_frame(across: NDArray[np.float64], up: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """``(3, 3)``: the orthonormal frame whose columns are ``across`` (a line across the body, first),
    ``up`` made square to it, and their cross product; None when either is zero or they are parallel."""
    a = across / max(float(np.linalg.norm(across)), 1e-300)
    u = up - np.dot(up, a) * a
    n = float(np.linalg.norm(u))
    if not (np.linalg.norm(across) > 1e-12 and n > 1e-6 * max(float(np.linalg.norm(up)), 1e-300)):
        return None
    u = u / n
    return np.stack([a, u, np.cross(a, u)], axis=1)


def target_rotations(
    source: Skeleton,
    source_values: NDArray[np.float64],
    target: Skeleton,
    pairs: list[tuple[int, int]],
    spread: list[tuple[int, int, int, float]],
    frames_at_rest: dict[int, tuple[NDArray[np.float64], NDArray[np.float64]]] | None = None,
) -> dict[int, NDArray[np.float64]]:
    """``{target bone: (F, 3, 3) world rotation}`` of the mapped target bones and the spread ones.

    Args:
        pairs: ``(source bone, target bone)`` indices (:meth:`BoneMap.resolve`).
        spread: ``(target bone, lower mapped target bone, upper mapped target bone, t)``: a turn
            ``t`` of the way from the lower one's to the upper one's.
        frames_at_rest: ``{target bone: (source rest frame, target rest frame)}`` of the branching joints
            (:func:`two_direction_frame`), aligned as frames instead of by their segment.
    """
    s0 = bone_frames(source, np.zeros(source.n_dofs))
    t0 = bone_frames(target, np.zeros(target.n_dofs))
    frames = bone_frames(source, source_values)
    d_s0 = unit(segment_vectors(source, s0.end_world, s0.start_world))
    d_t0 = unit(segment_vectors(target, t0.end_world, t0.start_world))
    turn: dict[int, NDArray[np.float64]] = {}
    align: dict[int, NDArray[np.float64]] = {}
    onto = {t: s for s, t in pairs}
    for ti in target.fk_order:  # parents first: a segment of no length takes its mapped parent's alignment
        if ti not in onto:
            continue
        si = onto[ti]
        turn[ti] = frames.G_world_bone[:, si] @ s0.G_world_bone[si].T
        if frames_at_rest and ti in frames_at_rest:
            F_s0, F_t0 = frames_at_rest[ti]
            align[ti] = F_s0 @ F_t0.T
        elif np.linalg.norm(d_t0[ti]) > 0.5 and np.linalg.norm(d_s0[si]) > 0.5:
            align[ti] = smallest_rotation(d_t0[ti], d_s0[si])
        else:  # no direction to align (Bandai's toes end where they start): the parent's, or none
            up = target.bones[ti].parent
            while up >= 0 and up not in align:
                up = target.bones[up].parent
            align[ti] = align[up] if up >= 0 else np.eye(3)
    for ti, lo, hi, t in spread:
        turn[ti] = slerp(turn[lo], turn[hi], t)
        align[ti] = slerp(align[lo][None], align[hi][None], t)[0]
    return {ti: turn[ti] @ align[ti] @ t0.G_world_bone[ti] for ti in turn}


def hinge_twists(target: Skeleton, rotations: dict[int, NDArray[np.float64]]) -> None:
    """A target bone that turns about one axis only (a CMU ASF's elbow, ``lradius: dof rx``, or knee) can
    point its segment only on one cone about that axis (one plane where the two are square), which its
    parent's twist sets: the parent (with three axes) is turned about its own segment until that cone holds
    the wanted direction, the nearer of the
    two such twists whose bend keeps within the hinge's limits (else the nearer one). A source whose upper
    arm twists otherwise (Mixamo's, Bandai's) then still bends the target's elbow where its own bends.
    ``rotations`` (world rotations, parents' and hinges') is updated in place."""
    rest = bone_frames(target, np.zeros(target.n_dofs))
    d_rest = segment_vectors(target, rest.end_world, rest.start_world)
    for i in target.fk_order:
        b = target.bones[i]
        axes = [d for d in b.dofs if d in ROTATION_DOFS]
        p = b.parent
        if len(axes) != 1 or i not in rotations or p < 0 or p not in rotations or np.linalg.norm(d_rest[i]) <= 0:
            continue
        if len([d for d in target.bones[p].dofs if d in ROTATION_DOFS]) != 3 or np.linalg.norm(d_rest[p]) <= 0:
            continue
        to_world = rotations[p] @ rest.G_world_bone[p].T  # (F, 3, 3): the parent's turn from its rest
        a = unit(to_world @ d_rest[p])
        hinge = to_world @ b.C_world_axis[:, "xyz".index(axes[0][1])]
        w = unit(rotations[i] @ (rest.G_world_bone[i].T @ d_rest[i]))
        along = np.einsum("fi,fi->f", hinge, a)[:, None] * a
        flat = hinge - along
        A = np.einsum("fi,fi->f", flat, w)
        B = np.einsum("fi,fi->f", np.cross(a, flat), w)
        C = np.einsum("fi,fi->f", along, w)
        # the hinge keeps its segment at one angle to its axis: cos of it, as at rest
        c0 = float(np.dot(unit(d_rest[i]), b.C_world_axis[:, "xyz".index(axes[0][1])]))
        r = np.maximum(np.hypot(A, B), 1e-300)
        base = np.arctan2(B, A)
        spread = np.arccos(np.clip((c0 - C) / r, -1.0, 1.0))
        first, second = _wrap(base + spread), _wrap(base - spread)
        psi = np.where(np.abs(first) <= np.abs(second), first, second)
        psi[(np.abs(A + C - c0) < 1e-9) | (r < 1e-9)] = 0.0  # already on the cone, or a straight limb
        rotations[p] = _about(a, psi) @ rotations[p]


def _wrap(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return (x + np.pi) % (2 * np.pi) - np.pi


def _about(axis: NDArray[np.float64], angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(F, 3, 3)``: turns by ``angle`` about unit ``axis`` (``(F, 3)``)."""
    K = _skew(axis)
    a = angle[:, None, None]
    return np.eye(3) + np.sin(a) * K + (1.0 - np.cos(a)) * (K @ K)


def hinge_angle(d0: NDArray[np.float64], w: NDArray[np.float64], axis: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(F,)``: the turn about unit ``axis`` that takes direction ``d0`` nearest ``w`` (their parts square
    to the axis lined up), right-handed, radians."""
    along = np.einsum("fi,fi->f", d0, axis)[:, None] * axis
    a, b = d0 - along, w - np.einsum("fi,fi->f", w, axis)[:, None] * axis
    return np.arctan2(np.einsum("fi,fi->f", np.cross(a, b), axis), np.einsum("fi,fi->f", a, b))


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
            values[:, [b.dof_start + k for k in rot]] = bone_angles(target, i, parent, rotations[i], rest, d_rest)
        own = euler_matrix([t[1] for t in b.dofs if t in ROTATION_DOFS], values[:, [b.dof_start + k for k in rot]])
        achieved[i] = parent @ C @ own @ C.T
    return values


def bone_angles(
    target: Skeleton,
    bone: int,
    parent: NDArray[np.float64],
    wanted: NDArray[np.float64],
    rest: BoneFrames | None = None,
    d_rest: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """``(F, k)``: one bone's rotation DOF values (its rotation tokens, in order) that give it the world
    rotation ``wanted`` (``(F, 3, 3)``) under its parent's achieved world rotation ``parent``; ``rest``
    and ``d_rest`` (its rest frames and segments) when the caller has them."""
    if rest is None or d_rest is None:
        rest = bone_frames(target, np.zeros(target.n_dofs))
        d_rest = segment_vectors(target, rest.end_world, rest.start_world)
    b = target.bones[bone]
    C = b.C_world_axis
    M = C.T @ np.swapaxes(parent, -1, -2) @ wanted @ C  # (F, 3, 3): the bone's own turn
    tokens = [d for d in b.dofs if d in ROTATION_DOFS]
    return _angles(M, tokens, parent, C, wanted, d_rest[bone], rest.G_world_bone[bone])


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
    if len(axes) == 1:  # one axis, in closed form
        k = "xyz".index(axes[0])
        local = G_rest.T @ d_rest
        along = abs(float(np.dot(unit(local), C[:, k]))) if np.linalg.norm(d_rest) > 0 else 1.0
        if along < HINGE_ALONG:  # a hinge: the turn that brings the segment nearest
            return hinge_angle(unit(parent @ local), unit(wanted @ local), parent @ C[:, k])[:, None]
        j, m = (k + 1) % 3, (k + 2) % 3  # a twist about the segment (CMU's wrists): the turn's part about it
        return np.arctan2(M[:, m, j] - M[:, j, m], M[:, j, j] + M[:, m, m])[:, None]
    # a start: the Euler angles with the missing axes applied last, then dropped (a repeated axis
    # starts at 0), then the angles whose segment direction is nearest the wanted one (Gauss-Newton)
    full = list(dict.fromkeys(axes)) + [a for a in "xyz" if a not in axes]
    start = euler_angles(M, "".join(reversed(full)).upper())[..., ::-1]  # first applied first
    if len(set(axes)) == 2:  # of the two triples, the one whose dropped (last) angle is nearer 0
        other = np.stack([start[:, 0] + np.pi, np.pi - start[:, 1], start[:, 2] + np.pi], axis=1)
        nearer = np.abs(_wrap(other[:, 2])) < np.abs(_wrap(start[:, 2]))
        start = np.where(nearer[:, None], _wrap(other), start)
    first = [axes.index(a) == k for k, a in enumerate(axes)]
    q = np.stack([start[:, full.index(a)] if f else np.zeros(len(M)) for a, f in zip(axes, first)], axis=1)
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
