"""The cleanup's solve: each leg alone, every frame near a contact at once, from its own pose.

* **Each leg alone**, from its thigh to its points (:class:`~ik_viewer.edit.feet.targets.Foot`),
  by :func:`~ik_viewer.ik.solve_ik_lanes` (:func:`solve_legs`): every frame in which the foot has
  a weight, each from its own original pose, solved to convergence (:func:`cleanup_settings`),
  limits clipped inside the solve. The root, the other leg and the upper body are not in the
  chain. The knee is stiffer than the hip and the ankle (:data:`KNEE_STIFFNESS`): a knee keeps
  its bend, and of the many ways a leg with three-axis joints can meet two foot points the solve
  takes the one that turns the hip and the ankle, not the one that swings the knee.
* **The root moves only where a pin is out of reach** (``root`` on, :func:`root_offsets`): where
  the legs' solve leaves a planted point further than :data:`ROOT_SLACK_M` from its target, the
  root drops by one amount per contact, the largest miss of that contact, faded in and out over
  :data:`ROOT_FADE_SECONDS`; the legs are then solved again from there.
* The fade in time is in the targets (:mod:`~ik_viewer.edit.feet.targets`): a frame whose foot
  has no weight is not solved, and keeps every value bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ik_viewer.edit.falloff import falloff_weights
from ik_viewer.ik import IKSettings, solve_ik_lanes
from ik_viewer.model.fk import bone_end_points
from ik_viewer.model.humanoid import metres_per_unit_of
from ik_viewer.model.skeleton import TRANSLATION_DOFS, Skeleton

from .targets import Foot, FootTargets

#: Stiffness of the knee (the shin's DOFs) against the hip and the ankle in a leg's solve.
KNEE_STIFFNESS = 10.0
#: Convergence tolerance of the cleanup's solves, metres (converted to file units).
EPSILON_M = 2e-5
#: Most iterations of a frame's solve (a frame converges in a few; this bounds the odd one).
MAX_ITERATIONS = 20
#: Seconds over which a root offset fades in before and out after its run of planted frames.
ROOT_FADE_SECONDS = 0.3
#: A contact whose planted points the legs' solve leaves at most this far from their targets
#: (metres) moves no root.
ROOT_SLACK_M = 1e-3


def cleanup_settings(skel: Skeleton, metres: float | None = None) -> IKSettings:
    """The solver settings of a cleanup: ``dls`` without the mid-range pull (a pull per frame
    makes neighbouring frames differ), limits on, no re-seeds, no root translation,
    :data:`EPSILON_M` (``metres``: the skeleton's metres per unit, when known)."""
    return IKSettings(
        method="dls",
        epsilon=EPSILON_M / (metres_per_unit_of(skel) if metres is None else metres),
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
        planted = goal.weights[:, cols] >= 1.0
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


def solve_legs(
    skel: Skeleton,
    start: NDArray[np.float64],
    points: tuple[str, ...],
    feet: tuple[Foot, ...],
    goal: FootTargets,
    settings: IKSettings,
    frames: NDArray[np.bool_] | None = None,
) -> NDArray[np.float64]:
    """``(n_frames, n_dofs)``: ``start`` with each leg solved onto its targets in every frame
    where its foot has a weight (and ``frames`` is True, when given), each frame from its own pose
    in ``start``; no other value changes."""
    values = start.copy()
    for foot in feet:
        cols = list(foot.columns)
        active = goal.weights[:, cols].max(axis=1) > 0.0
        lanes = np.flatnonzero(active if frames is None else active & frames)
        if lanes.size == 0:
            continue
        dofs = chain_dofs(skel, foot.start, [points[c] for c in cols])
        targets = {points[c]: goal.targets[lanes, c] for c in cols}
        knee = {skel.bones[foot.shin].name: KNEE_STIFFNESS} if foot.shin is not None else None
        solved = solve_ik_lanes(skel, start[lanes], targets, start=foot.start, stiffness=knee, settings=settings).values
        values[np.ix_(lanes, dofs)] = solved[:, dofs]
    return values
