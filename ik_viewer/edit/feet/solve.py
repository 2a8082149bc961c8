"""The cleanup's solve: each leg alone, every frame near a step at once, from its own pose.

* **Each leg alone** (:func:`solve_legs`): a leg the rig names (thigh and shin) in closed form
  (:func:`~ik_viewer.edit.feet.legs.place_legs`: the ankle onto its foot's move, the foot's turn kept;
  where the foot's DOFs or limits cannot keep its turn, the ankle is moved again by what the held point
  missed, :data:`CORRECTIONS`); any other leg by :func:`~ik_viewer.ik.solve_ik_lanes` from its first bone to
  its points (:func:`cleanup_settings`). The root, the other leg and the upper body are not touched.
* **The root moves only where asked and a held foot is out of reach** (``root`` on, :func:`root_offsets`):
  where the legs' solve leaves a held point further than :data:`ROOT_SLACK_M` from its target, the
  root drops by one amount per run of held frames, the largest miss of that run, faded in and out over
  :data:`ROOT_FADE_SECONDS`; the legs are then solved again from there, every foot kept at its height.
* The fade in time is in the targets (:mod:`~ik_viewer.edit.feet.targets`): a frame whose foot
  has no weight is not solved, and keeps every value bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ik_viewer.edit.falloff import falloff_weights
from ik_viewer.ik import IKSettings, solve_ik_lanes
from ik_viewer.model.fk import BoneFrames, bone_end_points, bone_frames
from ik_viewer.model.humanoid import metres_per_unit
from ik_viewer.model.skeleton import TRANSLATION_DOFS, Skeleton

from .legs import Leg, hinge_axis, place_legs, rotation_about
from .targets import Foot, FootTargets, fill_between

#: Times the ankle's target is moved by what the foot's points missed (a foot whose DOFs or limits
#: cannot keep its turn) and the leg solved again.
CORRECTIONS = 1
UP = {axis: np.eye(3)[i] for i, axis in enumerate("xyz")}
"""The unit vector of each up axis."""
#: Convergence tolerance of the cleanup's solves, metres (converted to file units).
EPSILON_M = 2e-5
#: Most iterations of a frame's solve (a frame converges in a few; this bounds the odd one).
MAX_ITERATIONS = 20
#: Seconds over which a root offset fades in before and out after its run of planted frames.
ROOT_FADE_SECONDS = 0.3
#: A contact whose planted points the legs' solve leaves at most this far from their targets
#: (metres) moves no root.
ROOT_SLACK_M = 5e-3


def cleanup_settings(skel: Skeleton, metres: float | None = None) -> IKSettings:
    """The solver settings of a cleanup: ``dls`` without the mid-range pull (a pull per frame
    makes neighbouring frames differ), limits on, no re-seeds, no root translation,
    :data:`EPSILON_M` (``metres``: the skeleton's metres per unit, when known)."""
    return IKSettings(
        method="dls",
        epsilon=EPSILON_M / (metres_per_unit(skel) if metres is None else metres),
        max_iterations=MAX_ITERATIONS,
        limit_bias=0.0,
        restarts=0,
        root_translation=False,
    )


def runs(frames: NDArray[np.int64]) -> list[tuple[int, int]]:
    """The runs of consecutive frame indices (increasing) as inclusive ``(first, last)``."""
    if frames.size == 0:
        return []
    cuts = np.flatnonzero(np.diff(frames) != 1)
    firsts = np.r_[frames[0], frames[cuts + 1]]
    lasts = np.r_[frames[cuts], frames[-1]]
    return [(int(a), int(b)) for a, b in zip(firsts, lasts)]


def chain_dofs(skel: Skeleton, start: str, points: list[str]) -> NDArray[np.int64]:
    """The DOF columns of the bones from ``start`` down to each of ``points`` (a leg chain)."""
    s = skel.index(start)
    bones: set[int] = set()
    for p in points:
        path = skel.ancestors(skel.index(p))
        bones.update(path[: path.index(s) + 1])
    return np.array(
        sorted(skel.bones[b].dof_start + i for b in bones for i in range(len(skel.bones[b].dofs))), dtype=np.int64
    )


def root_offsets(
    skel: Skeleton,
    solved: NDArray[np.float64],
    points: tuple[str, ...],
    feet: tuple[Foot, ...],
    goal: FootTargets,
    fade_frames: float,
    slack: float,
    up: str = "y",
) -> NDArray[np.float64]:
    """``(n_frames, 3)`` world shifts of the root (file units), straight down (along ``-up``): for each contact
    of a foot (a run of frames in which one of its points is planted) whose planted points the
    legs' solve ``solved`` left further than ``slack`` from their targets (out of reach), one drop
    by the largest such miss, faded in and out over ``fade_frames``; where both feet ask, the
    larger drop. Zero where none is needed."""
    F = solved.shape[0]
    drop = np.zeros(F)
    for foot in feet:
        cols = list(foot.columns)
        planted = goal.holds[:, cols] >= 0.5
        contact = np.flatnonzero(planted.any(axis=1))
        if contact.size == 0:
            continue
        reached = bone_end_points(skel, solved[contact], [skel.index(points[c]) for c in cols])
        miss = np.linalg.norm(reached - goal.targets[contact][:, cols], axis=2)
        miss = np.where(planted[contact], miss, 0.0).max(axis=1)
        pos = {int(f): i for i, f in enumerate(contact)}
        for first, last in runs(contact):
            d = float(miss[pos[first] : pos[last] + 1].max())
            if d <= slack:
                continue
            frames = np.arange(max(0, math.floor(first - fade_frames) + 1), min(F, math.ceil(last + fade_frames)))
            distance = np.maximum(np.maximum(first - frames, frames - last), 0)
            drop[frames] = np.maximum(drop[frames], d * falloff_weights(distance, fade_frames, "smoother"))
    out = np.zeros((F, 3))
    out[:, "xyz".index(up)] = -drop
    return out


def carried_goal(goal: FootTargets, shift: NDArray[np.float64]) -> FootTargets:
    """``goal`` for a solve that starts from poses whose root moved by ``shift`` (``(n_frames, 3)`` world, file
    units): the same targets and pins, each foot's offset less the move; where the move has a part along the up
    axis (a root dropped, :func:`root_offsets`) every foot is solved, so that it keeps its height."""
    down = shift[:, "xyz".index(goal.up)] != 0.0
    weights = np.where(down[:, None], 1.0, goal.weights)
    return replace(goal, offsets=goal.offsets - shift[:, None, :], weights=weights)


def root_translation_columns(skel: Skeleton) -> list[tuple[int, int]]:
    """``(world axis, pose column)`` of each translation DOF the root has (its ``tx ty tz`` are world moves)."""
    root = skel.bones[0]
    return [(axis, root.dof_start + root.dofs.index(t)) for axis, t in enumerate(TRANSLATION_DOFS) if t in root.dofs]


def shift_root(skel: Skeleton, values: NDArray[np.float64], offsets: NDArray[np.float64]) -> NDArray[np.float64]:
    """``values`` with the root's translation moved by ``offsets`` (``(n_frames, 3)``, world,
    file units), only in the frames where it is not zero."""
    out = values.copy()
    moved = np.flatnonzero(np.any(offsets != 0.0, axis=1))
    for axis, column in root_translation_columns(skel):
        out[moved, column] += offsets[moved, axis]
    return out


def leg_measures(
    skel: Skeleton, values: NDArray[np.float64], feet: tuple[Foot, ...], points: tuple[str, ...]
) -> tuple[dict[int, float], dict[int, NDArray[np.float64]], BoneFrames | None]:
    """Each leg's (by thigh index) longest hip-to-ankle distance over ``values`` (the input's range, file
    units), its hinge in the thigh's frame (:func:`~ik_viewer.edit.feet.legs.hinge_axis`), and the frames of
    the legs' bones and the points' (None without a leg the rig names)."""
    legs = [f.leg for f in feet if f.leg is not None]
    if not legs:
        return {}, {}, None
    bones = [leg.foot if leg.foot is not None else leg.shin for leg in legs] + [skel.index(p) for p in points]
    fr = bone_frames(skel, values, bones)
    reach, hinges = {}, {}
    for leg in legs:
        hip, knee = fr.start_world[:, leg.thigh], fr.start_world[:, leg.shin]
        ankle = fr.start_world[:, leg.foot] if leg.foot is not None else fr.end_world[:, leg.shin]
        reach[leg.thigh] = float(np.linalg.norm(ankle - hip, axis=1).max())
        hinges[leg.thigh] = hinge_axis(hip, knee, ankle, fr.G_world_bone[:, leg.thigh])
    return reach, hinges, fr


def solve_legs(
    skel: Skeleton,
    start: NDArray[np.float64],
    points: tuple[str, ...],
    feet: tuple[Foot, ...],
    goal: FootTargets,
    settings: IKSettings,
    frames: NDArray[np.bool_] | None = None,
) -> NDArray[np.float64]:
    """``(n_frames, n_dofs)``: ``start`` with each leg moved onto its targets in every frame where its foot
    has a weight (and ``frames`` is True, when given), each frame from its own pose in ``start``; no other
    value changes. A leg the rig names (thigh, shin) is solved in closed form
    (:func:`~ik_viewer.edit.feet.legs.place_legs`: the ankle onto its foot's offset, the foot's turn kept);
    any other by :func:`~ik_viewer.ik.solve_ik_lanes` onto the points' targets (``settings``)."""
    values = start.copy()
    reach, hinges, fr = leg_measures(skel, start, feet, points)
    closed: list[tuple[Leg, NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]] = []
    closed_feet: list[int] = []
    pivots: dict[int, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
    for n, foot in enumerate(feet):
        cols = list(foot.columns)
        active = goal.weights[:, cols].max(axis=1) > 0.0
        lanes = np.flatnonzero(active if frames is None else active & frames)
        if lanes.size == 0:
            continue
        if foot.leg is not None:
            leg = foot.leg
            assert fr is not None
            ankle_bone = skel.bones[leg.foot].parent if leg.foot is not None else leg.shin
            ends = fr.end_world[lanes][:, [ankle_bone, skel.index(points[cols[0]])]]
            turn = rotation_about(np.broadcast_to(UP[goal.up], (lanes.size, 3)), goal.turns[lanes, n])
            ankle = ends[:, 1] + np.einsum("fij,fj->fi", turn, ends[:, 0] - ends[:, 1]) + goal.offsets[lanes, n]
            closed.append((leg, lanes, ankle, turn))
            closed_feet.append(n)
            hold = goal.holds[:, cols]
            total = hold.sum(axis=1)
            pivot = np.where(
                (total > 0.0)[:, None],
                np.einsum("fg,fgi->fi", hold, goal.targets[:, cols]) / np.maximum(total, 1e-300)[:, None],
                goal.targets[:, cols[0]],
            )
            ball_share = np.where(total > 0.0, hold[:, 0] / np.maximum(total, 1e-300), 1.0)  # the ball by default
            pivots[leg.thigh] = (pivot, ball_share * goal.weights[:, cols[0]])
            continue
        dofs = chain_dofs(skel, foot.start, [points[c] for c in cols])
        targets = {points[c]: goal.targets[lanes, c] for c in cols}
        solved = solve_ik_lanes(skel, start[lanes], targets, start=foot.start, settings=settings).values
        values[np.ix_(lanes, dofs)] = solved[:, dofs]
    if closed:
        placed, where = place_legs(skel, start, closed, reach, hinges, fr, pivots, UP[goal.up])
        dofs_of = {
            leg.thigh: chain_dofs(skel, skel.bones[leg.thigh].name, [skel.bones[leg.toes or leg.foot or leg.shin].name])
            for leg, _, _, _ in closed
        }
        for _ in range(CORRECTIONS):  # where a foot could not keep its turn, the ankle moved by what its points missed
            again = []
            for (leg, lanes, ankle, turn), n in zip(closed, closed_feet):
                cols = list(feet[n].columns)
                assert fr is not None
                got = where[leg.thigh].moved(fr.end_world[lanes][:, [skel.index(points[c]) for c in cols]])
                w = goal.holds[lanes][:, cols]
                w = np.where(w.sum(axis=1, keepdims=True) > 0.0, w, np.eye(len(cols))[0])
                miss = np.einsum("fg,fgi->fi", w, goal.targets[lanes][:, cols] - got) / w.sum(axis=1, keepdims=True)
                off = (np.linalg.norm(miss, axis=1) > settings.epsilon) & ~where[
                    leg.thigh
                ].short  # out of reach: no use
                if off.any():
                    ankle[off] += miss[off]
                    again.append((leg, lanes[off], ankle[off], turn[off]))
            if not again:
                break
            fixed, fixed_where = place_legs(skel, start, again, reach, hinges, fr, pivots, UP[goal.up])
            for leg, lanes, _, _ in again:
                placed[np.ix_(lanes, dofs_of[leg.thigh])] = fixed[np.ix_(lanes, dofs_of[leg.thigh])]
                w_all = where[leg.thigh]
                pos = {int(f): i for i, f in enumerate(next(ln for lg, ln, _, _ in closed if lg is leg))}
                rows = np.array([pos[int(f)] for f in lanes])
                w_new = fixed_where[leg.thigh]
                w_all.ankle[rows], w_all.turn[rows], w_all.short[rows] = w_new.ankle, w_new.turn, w_new.short
        for leg, lanes, _, _ in closed:
            values[np.ix_(lanes, dofs_of[leg.thigh])] = placed[np.ix_(lanes, dofs_of[leg.thigh])]
    return values


#: A joint value's acceleration (radians per second², from the second difference) beyond which the input pops
#: there (a knee that drops 7 degrees in a frame at 120 fps as its foot lifts out of reach, a capture glitch).
POP_RAD_S2 = math.radians(4.0) * 120.0**2
#: A second difference beyond which a jump is an Euler angle's wrap or flip (the pose does not jump), not a pop.
POP_MAX_RAD = math.radians(30.0)
#: Seconds each side of a pop over which the cleanup's change is passed through it smoothly (at least 2 frames).
POP_EASE_SECONDS = 0.03


def free_frames(
    skel: Skeleton, points: tuple[str, ...], feet: tuple[Foot, ...], goal: FootTargets
) -> NDArray[np.bool_]:
    """``(n_frames, n_dofs)``: True where the value's leg (a foot's chain, :func:`chain_dofs`) holds no point
    of its foot (every value of no foot's leg: True)."""
    free = np.ones((goal.holds.shape[0], skel.n_dofs), dtype=bool)
    for foot in feet:
        cols = list(foot.columns)
        dofs = chain_dofs(skel, foot.start, [points[c] for c in cols])
        free[:, dofs] &= (goal.holds[:, cols].sum(axis=1) <= 0.0)[:, None]
    return free


def ease_pops(
    skel: Skeleton,
    values0: NDArray[np.float64],
    values: NDArray[np.float64],
    free: NDArray[np.bool_],
    width: int,
    fps: float,
) -> NDArray[np.float64]:
    """``values`` with the cleanup's change (``values - values0``) passed smoothly through the input's pops.

    A pop: a frame where the input ``values0`` jumps and the change jumps with it while the output does not (second
    differences above :data:`POP_RAD_S2` at ``fps``, the input's under :data:`POP_MAX_RAD`, the output's under the
    first: the solved leg did not copy the input's jump, so the change has one), where the value's foot holds
    nothing (``free``: a foot lifting out of reach). Over ``width`` frames each side (the held frames left), the
    change goes from its value and slope on one side to those on the other (cubic Hermite,
    :func:`~ik_viewer.edit.feet.targets.fill_between`), so the output keeps the input's own jump there. Rotation
    values only; a pop within ``width`` + 2 frames of either end of the clip is left; no new limit break.

    Args:
        skel: The skeleton.
        values0: ``(F, n_dofs)`` the input.
        values: ``(F, n_dofs)`` the cleaned values.
        free: ``(F, n_dofs)`` where each value's foot holds nothing (:func:`free_frames`).
        width: Frames each side of a pop.
        fps: Frames per second.
    """
    F = values.shape[0]
    out = values.copy()
    if F < 2 * width + 5:
        return out
    cols = np.flatnonzero(skel.rotation_mask() & np.any(values != values0, axis=0))
    pop_rad = POP_RAD_S2 / (fps * fps)
    if cols.size == 0 or pop_rad >= POP_MAX_RAD:
        return out
    change = values[:, cols] - values0[:, cols]
    d2_in = np.abs(np.diff(values0[:, cols], 2, axis=0))
    d2_out = np.abs(np.diff(values[:, cols], 2, axis=0))
    d2_change = np.abs(np.diff(change, 2, axis=0))
    pop = (d2_in > pop_rad) & (d2_in < POP_MAX_RAD) & (d2_change > pop_rad) & (d2_out < pop_rad)
    pop &= free[1:-1][:, cols]
    lo, hi = skel.lower_limits()[cols], skel.upper_limits()[cols]
    for k in np.flatnonzero(pop.any(axis=0)):
        centres = np.flatnonzero(pop[:, k]) + 1
        centres = centres[(centres >= width + 2) & (centres < F - width - 2)]
        if centres.size == 0:
            continue
        window = np.zeros(F, dtype=bool)
        for c in centres:
            window[c - width : c + width + 1] = True
        window &= free[:, cols[k]]  # the held frames keep their hold
        delta = change[:, k : k + 1].copy()
        fill_between(delta, ~window, float(F))
        v0 = values0[:, cols[k]]
        out[:, cols[k]] = np.clip(v0 + delta[:, 0], np.minimum(lo[k], v0), np.maximum(hi[k], v0))
    return out
