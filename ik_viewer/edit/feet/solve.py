"""The cleanup's solve: the frames of the spans and their fades, all at once.

Every frame whose weights are not all zero is solved by
:func:`~ik_viewer.ik.solve_ik_lanes` from its original pose (key frames first, the
change interpolated between them), the change low-passed in time and solved a few
iterations more from there (:func:`solve_cleanup`): a displacement map that is smooth
in time rather than a slightly different compromise in each frame.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ik_viewer.ik import IKSettings, solve_ik_lanes
from ik_viewer.model.humanoid import metres_per_unit_of
from ik_viewer.model.skeleton import ROTATION_DOFS, TRANSLATION_DOFS, Skeleton

#: Convergence tolerance of the cleanup's solves, metres (converted to file units).
EPSILON_M = 1e-4
#: Damping of the cleanup's ``dls`` (``λ = damping·|e|``): ten times the solver's
#: default. Mocap feet often sit at their joint limits; with little damping, the
#: last millimetres of a pin were met by large swings of the root and both legs
#: that differ from frame to frame.
DAMPING = 3.0
#: Solver weight of a point that is a bone's end with a foot point below it (the
#: ankle above the ball): where a rolling foot cannot meet every pin at once, the
#: ball and the toe win.
UPPER_POINT_WEIGHT = 0.1


def cleanup_settings(skel: Skeleton, root: bool, metres: float | None = None) -> IKSettings:
    """The solver settings of a cleanup: ``dls`` without the mid-range pull (a pull
    per frame makes neighbouring frames differ), limits on, :data:`EPSILON_M`,
    :data:`DAMPING` (``metres``: the skeleton's metres per unit, when known)."""
    return IKSettings(
        method="dls",
        epsilon=EPSILON_M / (metres_per_unit_of(skel) if metres is None else metres),
        damping=DAMPING,
        max_iterations=12,
        limit_bias=0.0,
        restarts=0,
        root_translation=root,
    )


def point_weights(skel: Skeleton, points: tuple[str, ...]) -> dict[str, float] | None:
    """:data:`UPPER_POINT_WEIGHT` for each point that is an ancestor of another point, else 1."""
    idx = [skel.index(p) for p in points]
    upper = {p for p, i in zip(points, idx) if any(i != j and i in skel.ancestors(j) for j in idx)}
    return {p: UPPER_POINT_WEIGHT for p in upper} if upper and len(points) > 1 else None


#: Standard deviation of the low-pass filter over the solved change, seconds.
SMOOTH_SECONDS = 1.0 / 30.0
#: Iterations of the solve from the smoothed change.
RESOLVE_ITERATIONS = 3
#: The first solve takes every so many frames of each run (and its last); the change
#: is interpolated in between before it is smoothed.
KEY_STRIDE = 4


def smooth_change(
    values0: NDArray[np.float64],
    solved: NDArray[np.float64],
    lanes: NDArray[np.int64],
    sigma: float,
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
) -> NDArray[np.float64]:
    """The solved change ``solved − values0`` low-passed in time, added back to ``values0``.

    Each run of consecutive solved frames is filtered on its own by a Gaussian of
    ``sigma`` frames, the change taken as 0 outside the run (it fades to 0 there),
    and clipped to the limits (widened to the input's values, as the solver's are).
    Only the ``lanes`` change: the filtered change of the neighbouring frames of one
    frame is the change of a displacement map that is smooth in time, where a solve
    per frame settles on a slightly different compromise in each frame.

    Args:
        values0: ``(L, n_dofs)`` the start poses of the solved frames.
        solved: ``(L, n_dofs)`` their solved poses.
        lanes: ``(L,)`` their frame indices, increasing.
        sigma: The filter's standard deviation, frames (``<= 0``: ``solved`` as it is).
        lower, upper: ``(n_dofs,)`` the limits.
    """
    if sigma <= 0.0 or lanes.size == 0:
        return solved
    radius = max(1, math.ceil(3.0 * sigma))
    kernel = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma) ** 2)
    kernel /= kernel.sum()
    change = solved - values0
    moved = np.flatnonzero(np.any(change != 0.0, axis=0))  # the others keep their values bit for bit
    # All runs in one array, each followed by `radius` zero rows (and the first preceded
    # by them), so that one filter pass never mixes two runs.
    run = np.r_[0, np.cumsum(np.diff(lanes) != 1)]  # each lane's run
    rows = np.arange(lanes.size) + radius * (run + 1)
    padded = np.zeros((rows[-1] + radius + 1, moved.size))
    padded[rows] = change[:, moved]
    filtered = np.zeros((padded.shape[0] - 2 * radius, moved.size))
    for i in range(2 * radius + 1):
        filtered += kernel[i] * padded[i : i + filtered.shape[0]]
    out = solved.copy()
    out[:, moved] = values0[:, moved] + filtered[rows - radius]
    lo, hi = np.minimum(lower, values0), np.maximum(upper, values0)
    return np.minimum(np.maximum(out, lo), hi)


def key_lanes(lanes: NDArray[np.int64], stride: int) -> NDArray[np.int64]:
    """Positions in ``lanes`` (frame indices, increasing) of every ``stride``-th frame of
    each run of consecutive frames, and of each run's last frame."""
    cuts = np.flatnonzero(np.diff(lanes) != 1) + 1
    keys = [np.r_[np.arange(a, b, stride), b - 1] for a, b in zip(np.r_[0, cuts], np.r_[cuts, lanes.size], strict=True)]
    return np.unique(np.concatenate(keys)) if keys else np.zeros(0, dtype=np.int64)


def interpolate_change(n: int, keys: NDArray[np.int64], change: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(n, n_dofs)``: the ``change`` of the positions ``keys`` (from :func:`key_lanes`, so
    that a run's ends are keys), linear in between."""
    if keys.size == n:
        return change
    j = np.arange(n)
    k = np.clip(np.searchsorted(keys, j, side="right") - 1, 0, max(keys.size - 2, 0))
    if keys.size < 2:
        return np.broadcast_to(change[k], (n, change.shape[1])).copy()
    t = ((j - keys[k]) / (keys[k + 1] - keys[k]))[:, None]
    return (1.0 - t) * change[k] + t * change[k + 1]


Solver = Callable[
    [Skeleton, NDArray[np.float64], Mapping[str, NDArray[np.float64]], Mapping[str, list[str]] | None,
     Mapping[str, float] | None, IKSettings],
    NDArray[np.float64],
]  # fmt: skip
"""``solve(skel, poses (L, n_dofs), {point: (L, 3) targets}, locked, weights, settings) -> (L, n_dofs)``."""


def solve_lanes(
    skel: Skeleton,
    poses: NDArray[np.float64],
    targets: Mapping[str, NDArray[np.float64]],
    locked: Mapping[str, list[str]] | None,
    weights: Mapping[str, float] | None,
    cfg: IKSettings,
) -> NDArray[np.float64]:
    """The cleanup's :data:`Solver`: :func:`~ik_viewer.ik.solve_ik_lanes`, all frames at once."""
    return solve_ik_lanes(skel, poses, targets, locked=locked, weights=weights, settings=cfg).values


def solve_cleanup(
    skel: Skeleton,
    values0: NDArray[np.float64],
    lanes: NDArray[np.int64],
    points: tuple[str, ...],
    targets: NDArray[np.float64],
    root: bool,
    fps: float,
    settings: IKSettings | None = None,
    solve: Solver = solve_lanes,
) -> NDArray[np.float64]:
    """The cleanup's solve of the frames ``lanes``: each from its original pose, then the
    change low-passed in time (:func:`smooth_change`, :data:`SMOOTH_SECONDS`), then
    :data:`RESOLVE_ITERATIONS` more iterations from there.

    Args:
        values0: ``(n_frames, n_dofs)`` the original poses.
        lanes: ``(L,)`` the frames to solve, increasing.
        points: The foot points.
        targets: ``(L, k, 3)`` their targets.
        root: The root translation may move.
        fps: Frames per second.
        settings: Solver settings; default :func:`cleanup_settings`.
        solve: How a pass is solved (default :func:`solve_lanes`; the benchmark's
            baseline solves frame by frame).

    Returns:
        ``(L, n_dofs)`` the solved poses of the frames ``lanes``.
    """
    root_bone = skel.bones[0]
    fixed = [d for d in root_bone.dofs if d in ROTATION_DOFS or (not root and d in TRANSLATION_DOFS)]
    cfg = settings if settings is not None else cleanup_settings(skel, root)
    locked = {root_bone.name: fixed} if fixed else None
    weights = point_weights(skel, points)
    goal = {p: targets[:, r] for r, p in enumerate(points)}
    start = values0[lanes]
    keys = key_lanes(lanes, KEY_STRIDE)
    solved = solve(skel, start[keys], {p: t[keys] for p, t in goal.items()}, locked, weights, cfg)
    change = interpolate_change(lanes.size, keys, solved - start[keys])
    smoothed = smooth_change(
        start, start + change, lanes, SMOOTH_SECONDS * fps, skel.lower_limits(), skel.upper_limits()
    )
    if RESOLVE_ITERATIONS <= 0:
        return smoothed
    return solve(skel, smoothed, goal, locked, weights, replace(cfg, max_iterations=RESOLVE_ITERATIONS))
