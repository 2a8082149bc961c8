"""The cleanup's solve: each leg alone, every planted frame at once, then the change faded in time.

* **Each leg alone**, from its thigh to its points (:class:`~ik_viewer.edit.feet.targets.Foot`),
  by :func:`~ik_viewer.ik.solve_ik_lanes`: every frame in which the foot has a weight, each from
  its own original pose, solved to convergence (:func:`cleanup_settings`), limits clipped inside
  the solve. The root, the other leg and the upper body are not in the chain.
* **The root moves only when a pin is out of reach** (``root`` on): where the moved ankle is
  further from the hip than the leg reaches with its knee kept bent (:data:`KNEE_KEEP_DEG`),
  the root is shifted towards it by one constant offset per run of planted frames, the largest
  that run needs, faded in and out over :data:`ROOT_FADE_SECONDS` (:func:`root_offsets`).
* **The change fades in time**: outside a leg's solved frames its joint change goes to zero over
  ``blend`` (C², :func:`fade_change`); between two runs closer than twice that it passes from one
  run's change to the next. Frames further than ``blend`` from every run, without a root offset,
  keep every value bit for bit.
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

#: Convergence tolerance of the cleanup's solves, metres (converted to file units).
EPSILON_M = 2e-5
#: Solver weight of a foot's points that are not planted while others are: they follow the
#: foot's rigid move, and give way where it and the planted points disagree.
FREE_POINT_WEIGHT = 0.1
#: Most iterations of a frame's solve (a frame converges in a few; this bounds the odd one).
MAX_ITERATIONS = 40
#: A knee bent in the input stays bent at least this much (or as much as it was, if less): a
#: pin further than the leg reaches so is met by moving the root, not by straightening the knee.
KNEE_KEEP_DEG = 6.0
#: Seconds over which a root offset fades in before and out after its run of planted frames.
ROOT_FADE_SECONDS = 0.3
#: A run whose pins are out of reach by less than this (metres) moves no root.
ROOT_SLACK_M = 1e-4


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
    return np.array(sorted(d for b in bones for d in range(skel.bones[b].dof_start, skel.bones[b].dof_start + len(skel.bones[b].dofs))), dtype=np.int64)  # fmt: skip


def fade_change(
    n_frames: int, lanes: NDArray[np.int64], change: NDArray[np.float64], width: float
) -> NDArray[np.float64]:
    """``(n_frames, c)``: ``change`` (``(L, c)``) on the frames ``lanes``, faded outside them.

    A frame between two runs of ``lanes`` closer than ``2·width`` passes from the first run's
    last change to the next run's first (C², ``smoother``); otherwise each run's edge change
    falls to 0 over ``width`` frames. Elsewhere the change is exactly 0.
    """
    out = np.zeros((n_frames, change.shape[1]))
    out[lanes] = change
    if lanes.size == 0 or width <= 0.0:
        return out
    pos = {int(f): i for i, f in enumerate(lanes)}
    spans = runs(lanes)
    for j, (first, last) in enumerate(spans):
        start = spans[j - 1][1] + 1 if j else max(0, math.floor(first - width) + 1)
        if j:  # the gap before this run
            prev = spans[j - 1][1]
            gap = first - prev
            frames = np.arange(prev + 1, first)
            if frames.size == 0:
                continue
            if gap <= 2.0 * width:
                s = 1.0 - falloff_weights((frames - prev) / gap, 1.0, "smoother")
                out[frames] = (1.0 - s)[:, None] * change[pos[prev]] + s[:, None] * change[pos[first]]
                continue
            start = max(prev + 1, math.floor(first - width) + 1)
            tail = np.arange(prev + 1, min(first, math.ceil(prev + width)))
            out[tail] = falloff_weights(tail - prev, width, "smoother")[:, None] * change[pos[prev]]
        head = np.arange(start, first)
        out[head] = falloff_weights(first - head, width, "smoother")[:, None] * change[pos[first]]
    last = spans[-1][1]
    tail = np.arange(last + 1, min(n_frames, math.ceil(last + width)))
    out[tail] = falloff_weights(tail - last, width, "smoother")[:, None] * change[pos[last]]
    return out


def knee_angles(ends: NDArray[np.float64], hip: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(F,)`` radians between the thigh (hip → knee) and the shin (knee → ankle); ``ends`` is
    ``(F, 2, 3)``: the knees and the ankles."""
    a, b = ends[:, 0] - hip, ends[:, 1] - ends[:, 0]
    cos = np.einsum("fi,fi->f", a, b) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def root_offsets(
    skel: Skeleton,
    values0: NDArray[np.float64],
    feet: tuple[Foot, ...],
    goal: FootTargets,
    fade_frames: float,
    slack: float,
) -> NDArray[np.float64]:
    """``(n_frames, 3)`` world shifts of the root (file units): one per run of a foot's planted
    frames whose moved ankle is out of the leg's reach with its knee kept bent, faded in and out
    over ``fade_frames`` (see the module docstring); zero where none is needed."""
    F = values0.shape[0]
    total = np.zeros((F, 3))
    for n, foot in enumerate(feet):
        if foot.thigh is None or foot.shin is None:
            continue
        lanes = np.flatnonzero(goal.weights[:, list(foot.columns)].sum(axis=1) > 0.0)
        if lanes.size == 0:
            continue
        thigh, shin = skel.bones[foot.thigh], skel.bones[foot.shin]
        ends = bone_end_points(skel, values0[lanes], [thigh.parent, foot.thigh, foot.shin])
        hip = ends[:, 0]
        bend = np.minimum(knee_angles(ends[:, 1:], hip), math.radians(KNEE_KEEP_DEG))
        l1, l2 = thigh.length, shin.length
        reach = np.sqrt(l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * np.cos(bend))
        to_ankle = goal.ankles[lanes, n] - hip
        dist = np.linalg.norm(to_ankle, axis=1)
        excess = dist - reach
        pos = {int(f): i for i, f in enumerate(lanes)}
        for first, last in runs(lanes):
            i = slice(pos[first], pos[last] + 1)
            worst = pos[first] + int(np.argmax(excess[i]))
            if excess[worst] <= slack:
                continue
            shift = excess[worst] * to_ankle[worst] / dist[worst]
            frames = np.arange(max(0, math.floor(first - fade_frames) + 1), min(F, math.ceil(last + fade_frames)))
            distance = np.maximum(np.maximum(first - frames, frames - last), 0)
            total[frames] += falloff_weights(distance, fade_frames, "smoother")[:, None] * shift
    return total


def solve_feet(
    skel: Skeleton,
    values0: NDArray[np.float64],
    points: tuple[str, ...],
    feet: tuple[Foot, ...],
    goal: FootTargets,
    blend_frames: float,
    root: bool,
    fps: float,
    metres: float,
    settings: IKSettings,
) -> NDArray[np.float64]:
    """``(n_frames, n_dofs)``: the cleaned poses (the module docstring's steps; ``metres`` per file unit)."""
    values = values0.copy()
    if root:
        offsets = root_offsets(skel, values0, feet, goal, ROOT_FADE_SECONDS * fps, ROOT_SLACK_M / metres)
        moved = np.flatnonzero(np.any(offsets != 0.0, axis=1))
        if moved.size:
            for axis, token in enumerate(("tx", "ty", "tz")):
                if token in skel.bones[0].dofs and token in TRANSLATION_DOFS:
                    values[moved, skel.dof_index(skel.bones[0].name, token)] += offsets[moved, axis]
    start = values.copy()  # each frame's own pose (with its root offset): where every solve starts
    lo, hi = skel.lower_limits(), skel.upper_limits()
    for foot in feet:
        cols = list(foot.columns)
        lanes = np.flatnonzero(goal.weights[:, cols].sum(axis=1) > 0.0)
        if lanes.size == 0:
            continue
        dofs = chain_dofs(skel, foot.start, [points[c] for c in cols])
        solved = np.empty((lanes.size, skel.n_dofs))
        planted = goal.weights[lanes][:, cols] > 0.0
        # one solve for each set of planted points (a frame's targets are its planted points only)
        sets, which = np.unique(planted, axis=0, return_inverse=True)
        for j, chosen in enumerate(sets):
            rows = np.flatnonzero(which.ravel() == j)
            targets = {points[c]: goal.targets[lanes[rows], c] for c in cols}
            weights = {points[c]: 1.0 if on else FREE_POINT_WEIGHT for c, on in zip(cols, chosen)}
            solved[rows] = solve_ik_lanes(
                skel, start[lanes[rows]], targets, start=foot.start, weights=weights, settings=settings
            ).values
        change = fade_change(len(values), lanes, solved[:, dofs] - start[lanes][:, dofs], blend_frames)
        touched = np.flatnonzero(np.any(change != 0.0, axis=1))
        q0 = start[np.ix_(touched, dofs)]
        q = q0 + change[touched]
        q = np.minimum(np.maximum(q, np.minimum(lo[dofs], q0)), np.maximum(hi[dofs], q0))
        q[np.isin(touched, lanes)] = solved[np.searchsorted(lanes, touched[np.isin(touched, lanes)])][:, dofs]
        values[np.ix_(touched, dofs)] = q
    return values
