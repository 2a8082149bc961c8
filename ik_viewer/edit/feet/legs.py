"""The cleanup's leg solve: a two-bone solve in the leg's plane, the foot kept as it was turned.

Each frame of a leg is solved in closed form, all frames at once (:func:`place_legs`):

1. **The knee** turns about its hinge (a knee with one rotation DOF: that DOF's axis; else the leg's
   own hinge, the mean normal of its thigh-and-shin plane over the clip's bent frames, held in the
   thigh's frame: :func:`hinge_axis`) by the angle that puts the ankle at the target's distance from
   the hip. That distance is held inside the input's own range (never longer than the leg is
   anywhere in the clip) and the knee keeps most of its bend (:data:`KEEP_BEND`, :data:`MAX_BEND_LOSS_DEG`).
2. **The hip** swings the whole leg by the smallest rotation that takes the ankle onto the target.
3. **The foot** keeps its world rotation, turned only about the vertical where its heading is held (the
   toes keep their own values, so they turn with it): the planted foot is moved as a rigid body, not bent.

The rotations are turned into each bone's DOF values by a few Gauss-Newton steps from the input's
values (:func:`fit_rotation`), exact for a bone with three rotation DOFs and the nearest reachable for
fewer; each value is held inside the bone's limits (or the input's own value where the input breaks
them). Translation DOFs are never changed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ik_viewer.model.euler import euler_angles
from ik_viewer.model.fk import BoneFrames, bone_frames
from ik_viewer.model.rotations import axis_rotation
from ik_viewer.model.skeleton import ROTATION_DOFS, Skeleton

#: A knee keeps at least this fraction of its input bend ...
KEEP_BEND = 0.6
#: ... and loses at most this much of it, degrees (whichever keeps more).
MAX_BEND_LOSS_DEG = 8.0
#: Knee bends (degrees) of the frames that give a leg's hinge axis.
HINGE_BENT_DEG = 10.0
#: Gauss-Newton steps of :func:`fit_rotation` for a bone with fewer than three rotation axes.
FIT_STEPS = 3


@dataclass(frozen=True)
class Leg:
    """The bones of one leg that its solve turns (indices).

    Attributes:
        thigh: The thigh (turned at the hip).
        shin: The shin (turned at the knee); its start is the knee.
        foot: The first bone below the shin with rotation DOFs, whose start is the ankle (its world
            rotation is held), or None when the points end at the shin.
        toes: The first bone below the foot with rotation DOFs, towards the points (kept flat where the
            heel is lifted about the ball), or None.
    """

    thigh: int
    shin: int
    foot: int | None
    toes: int | None = None


def smallest_rotation(u: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(..., 3, 3)``: the smallest rotation taking the direction of ``u`` onto that of ``v`` (``(..., 3)``, any
    length); the identity where either is zero or they are opposite (a leg never folds back on itself)."""
    a = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-300)
    b = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)
    axis = np.cross(a, b)
    s = np.linalg.norm(axis, axis=-1)
    c = np.einsum("...i,...i->...", a, b)
    return rotation_about(axis / np.maximum(s, 1e-300)[..., None], np.arctan2(s, c))


def rotation_about(axis: NDArray[np.float64], angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(..., 3, 3)``: the rotation by ``angle`` (``(...)``, radians) about the unit ``axis`` (``(..., 3)``)."""
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    c, s = np.cos(angle), np.sin(angle)
    t = 1.0 - c
    out = np.empty(axis.shape[:-1] + (3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 0, 2] = c + x * x * t, x * y * t - z * s, x * z * t + y * s
    out[..., 1, 0], out[..., 1, 1], out[..., 1, 2] = y * x * t + z * s, c + y * y * t, y * z * t - x * s
    out[..., 2, 0], out[..., 2, 1], out[..., 2, 2] = z * x * t - y * s, z * y * t + x * s, c + z * z * t
    return out


def rotation_vectors(R: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(..., 3)``: the rotation vectors (axis times angle) of rotations ``(..., 3, 3)`` that are not half
    turns (the small corrections of :func:`fit_rotation`)."""
    w = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    s = 0.5 * np.linalg.norm(w, axis=-1)
    c = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    theta = np.arctan2(s, c)
    f = np.where(s > 1e-9, 0.5 * theta / np.maximum(s, 1e-300), 0.5)
    return w * f[..., None]


def _rotation_tokens(skel: Skeleton, bone: int) -> list[tuple[int, int]]:
    """``(column in the pose, axis 0..2)`` of each rotation DOF of ``bone``, in token order."""
    b = skel.bones[bone]
    return [(b.dof_start + k, "xyz".index(d[1])) for k, d in enumerate(b.dofs) if d in ROTATION_DOFS]


def dof_rotation(skel: Skeleton, bone: int, values: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(F, 3, 3)``: ``M`` of ``bone`` (its DOF rotation, first token applied first) in each row of
    ``values`` (``(F, n_dofs)``), as forward kinematics composes it."""
    M = np.broadcast_to(np.eye(3), (values.shape[0], 3, 3)).copy()
    for column, axis in _rotation_tokens(skel, bone):
        M = axis_rotation("xyz"[axis], values[:, column]) @ M
    return M


def fit_rotation(skel: Skeleton, bone: int, values: NDArray[np.float64], target: NDArray[np.float64]) -> None:
    """Set ``bone``'s rotation DOFs in ``values`` (``(F, n_dofs)``, in place, starting from the values there)
    so that its ``M`` is ``target`` (``(F, 3, 3)``), or as near as its DOFs reach: three rotation DOFs about
    three axes exactly (:func:`~ik_viewer.formats.bvh.euler_angles`, the one of its two angle triples, and of
    their 2π turns, nearest the values there); fewer by :data:`FIT_STEPS` Gauss-Newton steps on the rotation
    vector of ``target M^T``. Then each value is held inside the bone's limits, or where the starting value
    breaks them, no further out than it."""
    tokens = _rotation_tokens(skel, bone)
    if not tokens:
        return
    cols = [c for c, _ in tokens]
    start = values[:, cols].copy()
    if len({a for _, a in tokens}) == 3:
        order = "".join("XYZ"[a] for _, a in reversed(tokens))  # the last token outermost
        first = euler_angles(target[None], order)[0][:, ::-1]  # back to token order
        b = first[:, 1]
        second = first + np.stack([np.full_like(b, math.pi), math.pi - 2 * b, np.full_like(b, math.pi)], axis=1)
        near = [start + _wrap(t - start) for t in (first, second)]
        use_second = (np.abs(near[1] - start).sum(axis=1) < np.abs(near[0] - start).sum(axis=1))[:, None]
        values[:, cols] = np.where(use_second, near[1], near[0])
    else:
        eye = np.eye(3)
        for _ in range(FIT_STEPS):
            # the world-of-M axis of each token: R_n ... R_{i+1} e_i (the later tokens turn the earlier axes)
            J = np.empty((values.shape[0], 3, len(tokens)))
            after = np.broadcast_to(eye, (values.shape[0], 3, 3)).copy()
            for i in reversed(range(len(tokens))):
                column, axis = tokens[i]
                J[:, :, i] = after[:, :, axis]
                after = after @ axis_rotation("xyz"[axis], values[:, column])
            e = rotation_vectors(target @ np.swapaxes(after, -1, -2))  # ``after`` is now M
            JtJ = np.swapaxes(J, -1, -2) @ J + 1e-12 * np.eye(len(tokens))
            values[:, cols] += np.linalg.solve(JtJ, np.einsum("fki,fk->fi", J, e)[..., None])[..., 0]
    lo = np.array([skel.bones[bone].limits[k, 0] for k, d in enumerate(skel.bones[bone].dofs) if d in ROTATION_DOFS])
    hi = np.array([skel.bones[bone].limits[k, 1] for k, d in enumerate(skel.bones[bone].dofs) if d in ROTATION_DOFS])
    values[:, cols] = np.clip(values[:, cols], np.minimum(lo, start), np.maximum(hi, start))


def _wrap(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return (x + math.pi) % (2 * math.pi) - math.pi


def knee_bend(hip: NDArray[np.float64], knee: NDArray[np.float64], ankle: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(F,)`` the angle between the thigh (hip to knee) and the shin (knee to ankle), radians."""
    a, b = knee - hip, ankle - knee
    cos = np.einsum("fi,fi->f", a, b) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def hinge_axis(
    hip: NDArray[np.float64], knee: NDArray[np.float64], ankle: NDArray[np.float64], G_thigh: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``(3,)`` the leg's hinge in the thigh's frame: the mean unit normal of the thigh-and-shin plane over
    the frames bent :data:`HINGE_BENT_DEG` or more (else the most bent frame), each turned into the thigh's
    frame (``G_thigh``: ``(F, 3, 3)`` its world rotations)."""
    n = np.cross(knee - hip, ankle - knee)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    local = np.einsum("fji,fj->fi", G_thigh, n)
    bend = knee_bend(hip, knee, ankle)
    bent = bend >= math.radians(HINGE_BENT_DEG)
    axis = local[bent].sum(axis=0) if bent.any() else local[int(np.argmax(bend))]
    norm = float(np.linalg.norm(axis))
    return axis / norm if norm > 0 else np.array([1.0, 0.0, 0.0])


def _turns_to_distance(
    axis: NDArray[np.float64], base: NDArray[np.float64], arm: NDArray[np.float64], distance: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The two turns (``(F,)`` each, radians in [-π, π)) of ``arm`` about ``axis`` (unit) that make
    ``|base + R arm|`` equal ``distance`` (``base``: from the centre of the distance to the arm's pivot),
    or the nearest reachable (both the same then)."""
    along = np.einsum("fi,fi->f", arm, axis)[:, None] * axis
    perp = arm - along
    c0 = np.einsum("fi,fi->f", base, base) + np.einsum("fi,fi->f", arm, arm)
    c0 = c0 + 2 * np.einsum("fi,fi->f", base, along)
    c1 = np.einsum("fi,fi->f", base, perp)
    c2 = np.einsum("fi,fi->f", base, np.cross(axis, perp))
    rho = np.maximum(np.hypot(c1, c2), 1e-300)
    phi = np.arctan2(c2, c1)
    spread = np.arccos(np.clip((distance * distance - c0) / (2 * rho), -1.0, 1.0))
    return _wrap(phi + spread), _wrap(phi - spread)


def _knee_turn(
    axis: NDArray[np.float64], thigh: NDArray[np.float64], shin: NDArray[np.float64], distance: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``(F,)`` the turn of the shin about ``axis`` (unit, world, the way the knee bends forward) at the
    knee that puts the ankle at ``distance`` from the hip (``thigh``: hip to knee, ``shin``: knee to
    ankle), or the nearest reachable: of the two, the one that leaves the knee bent forward (or no further
    back than the input's), and of those the smaller (a straight knee asked to bend never folds backwards)."""
    a, b = _turns_to_distance(axis, thigh, shin, distance)
    least = np.minimum(_forward_bend(axis, thigh, shin), 0.0) - 1e-9
    ok_a = _forward_bend(axis, thigh, np.einsum("fij,fj->fi", rotation_about(axis, a), shin)) >= least
    ok_b = _forward_bend(axis, thigh, np.einsum("fij,fj->fi", rotation_about(axis, b), shin)) >= least
    smaller_a = np.abs(a) <= np.abs(b)
    return np.where(ok_a & (smaller_a | ~ok_b), a, np.where(ok_b, b, np.where(smaller_a, a, b)))


def _forward_bend(
    axis: NDArray[np.float64], thigh: NDArray[np.float64], shin: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``(F,)`` the knee's bend signed about ``axis``: positive bent forward, negative bent back, radians."""
    return np.arctan2(np.einsum("fi,fi->f", np.cross(thigh, shin), axis), np.einsum("fi,fi->f", thigh, shin))


def place_legs(
    skel: Skeleton,
    values: NDArray[np.float64],
    legs: list[tuple[Leg, NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]],
    reach: dict[int, float],
    hinges: dict[int, NDArray[np.float64]],
    frames_of_values: BoneFrames | None = None,
    pivots: dict[int, tuple[NDArray[np.float64], NDArray[np.float64]]] | None = None,
    up: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64], dict[int, Placed]]:
    """``values`` (``(F, n_dofs)``) with each leg's ankle moved onto its targets, the knee in the leg's plane,
    the foot's world rotation kept (the module docstring), and where each leg's foot went (by thigh index).

    Args:
        skel: The skeleton.
        values: The poses to start from (not changed).
        legs: ``(leg, frames, ankle targets (len(frames), 3), foot turns (len(frames), 3, 3))`` per leg: the
            frames (indices) to solve, where the ankle is to be and the world turn the foot is to take.
        reach: The longest hip-to-ankle distance of each leg (by thigh index) in the input, file units.
        hinges: Each leg's hinge in its thigh's frame (:func:`hinge_axis`), by thigh index: the knee's axis
            where it has more than one rotation DOF, and which way it bends forward.
        frames_of_values: ``bone_frames(skel, values)`` of (at least) the legs' bones, when known.
        pivots: By thigh index, ``(F, 3)`` where the point that holds the foot is to be and ``(F,)`` how much
            the ball (the foot's end) holds it, over every frame of ``values``: where the ankle is out of the
            leg's reach, the foot turns about that point (the heel lifts, at most :data:`MAX_HEEL_LIFT_DEG`),
            the toes kept flat as much as the ball holds. None: never.
        up: The up axis (unit), with ``pivots``.
    """
    out = values.copy()
    placed: dict[int, Placed] = {}
    for leg, frames, target, foot_turn in legs:
        if frames.size == 0:
            continue
        v = out[frames]
        fr = frames_of_values
        if fr is None:
            fr = bone_frames(skel, out, [leg.foot if leg.foot is not None else leg.shin])
        thigh_parent, shin_parent_bone = skel.bones[leg.thigh].parent, skel.bones[leg.shin].parent

        def G(bone: int, fr: BoneFrames = fr, frames: NDArray[np.int64] = frames) -> NDArray[np.float64]:
            return fr.G_world_bone[frames, bone]

        hip, knee = fr.start_world[frames, leg.thigh], fr.start_world[frames, leg.shin]
        ankle = fr.start_world[frames, leg.foot] if leg.foot is not None else fr.end_world[frames, leg.shin]
        G_thigh, G_shin = G(leg.thigh), G(leg.shin)
        thigh, shin = knee - hip, ankle - knee
        tokens = _rotation_tokens(skel, leg.shin)
        axis = G_thigh @ hinges[leg.thigh]
        if len(tokens) == 1:  # the knee's own axis, turned the way the leg bends forward
            own = fr.R_world_pre[frames, leg.shin][:, :, tokens[0][1]]
            axis = own * np.where(np.einsum("fi,fi->f", own, axis) < 0.0, -1.0, 1.0)[:, None]
        # the distance asked, held inside the leg's range and so that the knee keeps its bend
        l1, l2 = np.linalg.norm(thigh, axis=1), np.linalg.norm(shin, axis=1)
        bend = knee_bend(hip, knee, ankle)
        least = np.maximum(bend - math.radians(MAX_BEND_LOSS_DEG), KEEP_BEND * bend)
        longest = np.sqrt(l1 * l1 + l2 * l2 + 2 * l1 * l2 * np.cos(least))
        limit = np.maximum(np.minimum(longest, reach[leg.thigh]), np.linalg.norm(ankle - hip, axis=1))
        lifted: NDArray[np.bool_] | None = None
        if pivots is not None and up is not None and leg.thigh in pivots and leg.foot is not None:
            pivot, on_ball = pivots[leg.thigh][0][frames], pivots[leg.thigh][1][frames]
            lift = _heel_lift(pivot, target, hip, limit, up)
            if np.any(lift != 0.0):
                forward = pivot - target
                forward -= np.einsum("fi,i->f", forward, up)[:, None] * up
                axis_lift = np.cross(forward, up)
                axis_lift /= np.maximum(np.linalg.norm(axis_lift, axis=1, keepdims=True), 1e-300)
                R = rotation_about(axis_lift, lift)
                target = pivot + np.einsum("fij,fj->fi", R, target - pivot)
                foot_turn = R @ foot_turn
                lifted = (lift != 0.0) & (on_ball > 0.0)
                unlift = rotation_about(axis_lift, -lift * on_ball)  # the toes kept flat as much as the ball holds
        want = target - hip
        asked = np.linalg.norm(want, axis=1)
        distance = np.minimum(asked, limit)
        turn = rotation_about(axis, _knee_turn(axis, thigh, shin, distance))
        bent_ankle = knee + np.einsum("fij,fj->fi", turn, shin)
        swing = smallest_rotation(bent_ankle - hip, want)
        # the bones' new world rotations, then their DOF values (parents first)
        G_thigh_new = swing @ G_thigh
        G_shin_new = swing @ turn @ G_shin
        _set_world(skel, v, leg.thigh, G(thigh_parent), G_thigh_new)
        G_thigh_got = _world(skel, v, leg.thigh, G(thigh_parent))
        shin_parent = G_thigh_got @ np.swapaxes(G_thigh, -1, -2) @ G(shin_parent_bone)
        _set_world(skel, v, leg.shin, shin_parent, G_shin_new)
        G_shin_got = _world(skel, v, leg.shin, shin_parent)
        turn_thigh = G_thigh_got @ np.swapaxes(G_thigh, -1, -2)
        turn_shin = G_shin_got @ np.swapaxes(G_shin, -1, -2)
        ankle_got = hip + np.einsum("fij,fj->fi", turn_thigh, thigh) + np.einsum("fij,fj->fi", turn_shin, shin)
        turn_foot = turn_shin
        if leg.foot is not None:
            foot_parent = turn_shin @ G(skel.bones[leg.foot].parent)
            _set_world(skel, v, leg.foot, foot_parent, foot_turn @ G(leg.foot))
            G_foot_got = _world(skel, v, leg.foot, foot_parent)
            turn_foot = G_foot_got @ np.swapaxes(G(leg.foot), -1, -2)
            if lifted is not None and leg.toes is not None and lifted.any():  # the toes flat as the heel lifts
                k = np.flatnonzero(lifted)
                toes_parent = turn_foot[k] @ G(skel.bones[leg.toes].parent)[k]
                sub = v[k]
                _set_world(
                    skel,
                    sub,
                    leg.toes,
                    toes_parent,
                    unlift[k] @ toes_parent @ np.swapaxes(G(skel.bones[leg.toes].parent)[k], -1, -2) @ G(leg.toes)[k],
                )
                v[k] = sub
        out[frames] = v
        placed[leg.thigh] = Placed(ankle, ankle_got, turn_foot, asked > limit * (1.0 + 1e-6))
    return out, placed


@dataclass(frozen=True)
class Placed:
    """Where :func:`place_legs` put one leg's foot, over its frames.

    Attributes:
        ankle_before, ankle: ``(L, 3)`` the ankle where it was and where it went.
        turn: ``(L, 3, 3)`` the world turn the foot took (a point rigid with it went from ``p`` to
            ``ankle + turn (p - ankle_before)``).
        short: ``(L,)`` where the leg could not reach the ankle's target (it was held at its limit).
    """

    ankle_before: NDArray[np.float64]
    ankle: NDArray[np.float64]
    turn: NDArray[np.float64]
    short: NDArray[np.bool_]

    def moved(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """``(L, g, 3)``: points rigid with the foot (``(L, g, 3)``, where they were) where they went."""
        return self.ankle[:, None] + np.einsum("fij,fgj->fgi", self.turn, points - self.ankle_before[:, None])


#: The most a foot's heel is lifted (about the point that holds it) where the ankle is out of reach, degrees.
MAX_HEEL_LIFT_DEG = 20.0


def _heel_lift(
    pivot: NDArray[np.float64],
    ankle: NDArray[np.float64],
    hip: NDArray[np.float64],
    limit: NDArray[np.float64],
    up: NDArray[np.float64],
) -> NDArray[np.float64]:
    """``(F,)`` the turn (radians, about the horizontal axis through ``pivot`` across the foot) that brings the
    ankle from ``ankle`` to within ``limit`` of ``hip`` by lifting it, where it is further; at most
    :data:`MAX_HEEL_LIFT_DEG`; 0 elsewhere."""
    out = np.zeros(len(ankle))
    over = np.linalg.norm(ankle - hip, axis=1) > limit * (1.0 + 1e-9)
    if not over.any():
        return out
    p, a, h = pivot[over], ankle[over], hip[over]
    forward = p - a
    forward -= np.einsum("fi,i->f", forward, up)[:, None] * up
    axis = np.cross(forward, up)
    axis /= np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-300)
    first, second = _turns_to_distance(axis, p - h, a - p, limit[over])
    arm = a - p
    rises = [
        np.einsum("fi,i->f", np.einsum("fij,fj->fi", rotation_about(axis, t), arm), up) >= np.einsum("fi,i->f", arm, up)
        for t in (first, second)
    ]
    best = np.where(rises[0] & (~rises[1] | (np.abs(first) <= np.abs(second))), first, np.where(rises[1], second, 0.0))
    most = math.radians(MAX_HEEL_LIFT_DEG)
    out[over] = np.clip(best, -most, most)
    return out


def _world(
    skel: Skeleton, values: NDArray[np.float64], bone: int, G_parent: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``(F, 3, 3)`` the world rotation of ``bone`` under parents turned ``G_parent``: ``G_p C M C^T``."""
    C = skel.bones[bone].C_world_axis
    return G_parent @ C @ dof_rotation(skel, bone, values) @ C.T


def _set_world(
    skel: Skeleton, values: NDArray[np.float64], bone: int, G_parent: NDArray[np.float64], G: NDArray[np.float64]
) -> None:
    """Fit ``bone``'s DOFs in ``values`` (in place) so that its world rotation under ``G_parent`` is ``G``."""
    C = skel.bones[bone].C_world_axis
    fit_rotation(skel, bone, values, C.T @ np.swapaxes(G_parent, -1, -2) @ G @ C)
