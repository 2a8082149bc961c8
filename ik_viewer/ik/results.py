"""A solve's :class:`~ik_viewer.ik.settings.IKResult`, from the kernel's final outputs."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ik_viewer.model.skeleton import Pose, Skeleton

from .chain import Chain
from .goals import ChainGoals
from .pose_tasks import orientation_error, swivel_angle
from .settings import IKResult


def task_errors(
    skel: Skeleton, chain: Chain, p: Sequence[float], goals: ChainGoals, base: Sequence[float]
) -> tuple[dict[str, float], dict[str, float]]:
    """``(orientation angle per bone, pole swivel |φ| per bone)``, radians, from the kernel's
    final outputs ``p`` (effector end points, extra points, frames) and the base frame."""
    bones = skel.bones
    k, pts = len(chain.effectors), goals.outputs.points
    top = 3 * (k + len(pts))
    orient = {}
    for f, frame in enumerate(goals.frames):
        w = orientation_error(frame.rotation, p[top + 9 * f : top + 9 * f + 9])
        orient[bones[chain.effectors[frame.row]].name] = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    poles = {}
    for pole in goals.poles:

        def point(i: int) -> Sequence[float]:
            return p[3 * (k + pts.index(i)) : 3 * (k + pts.index(i)) + 3]

        root = point(pole.root) if pole.root >= 0 else base[9:12]
        phi = swivel_angle(root, goals.position[pole.row], pole.point, point(pole.elbow))
        poles[bones[pole.bone].name] = math.nan if phi is None else abs(phi)
    return orient, poles


def make_result(
    skel: Skeleton,
    chain: Chain,
    values: NDArray[np.float64],
    p: Sequence[float],
    err: float,
    history: list[float],
    reason: str,
    initial_error: float,
    restarts: int,
    goals: ChainGoals | None = None,
    base: Sequence[float] = (),
) -> IKResult:
    """The result of a solve that ended at pose ``values`` with kernel outputs ``p``
    (``goals`` None: position targets only, no orientation or pole errors)."""
    bones = skel.bones  # (not skel.bone_names, a new tuple of every name: a drag makes a result a frame)
    positions = {bones[e].name: (p[3 * r], p[3 * r + 1], p[3 * r + 2]) for r, e in enumerate(chain.effectors)}
    orient, poles = ({}, {}) if goals is None or goals.outputs.plain else task_errors(skel, chain, p, goals, base)
    return IKResult(
        converged=reason == "converged",
        iterations=len(history),
        error=err,
        pose=Pose(values),
        history=tuple(history),
        reason=reason,
        initial_error=initial_error,
        positions=positions,
        restarts=restarts,
        orientation_errors=orient,
        pole_errors=poles,
    )
