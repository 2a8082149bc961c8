"""Pole re-seeding: an elbow the limits trap off its pole's plane is turned onto it.

When a solve with pole goals converges with an elbow still off its plane (by
more than :data:`POLE_TRAPPED` ``epsilon`` of arc), :func:`elbows_on_planes` gives
each such elbow turned about the limb's root-target axis onto the plane (a
null-space motion: its distances to the root and the target are kept); the
solver pulls the elbows there as position targets, then solves again from
that seed (:func:`~ik_viewer.ik.solve.solve_ik`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ik_viewer.model.fk import bone_frames
from ik_viewer.model.skeleton import Skeleton

from .goals import ChainGoals
from .pose_tasks import swivel
from .settings import IKResult, IKSettings

#: Iterations of the seed solve that pulls the elbows onto their planes: it turns the arm, then
#: the pole's own solve finishes (the seed need not meet its elbow targets, which the limits may forbid).
POLE_SEED_ITERATIONS = 10
#: A pole whose elbow ends farther than this many ``epsilon`` (arc length) from its plane while
#: the effectors are met was trapped by the limits (the loop met the plane elsewhere to ``epsilon``).
POLE_TRAPPED = 1.0


def elbows_on_planes(
    skel: Skeleton, values: NDArray[np.float64], goals: ChainGoals, cfg: IKSettings
) -> dict[str, NDArray[np.float64]]:
    """``{elbow's bone (the pole bone's parent): the elbow rotated onto the pole's plane}``
    for each pole whose elbow is off its plane at ``values`` (by more than
    :data:`POLE_TRAPPED` ``epsilon`` of arc): the elbow ``e`` turned by ``−φ`` about the
    axis from the limb's root ``s`` to the effector's target ``t``, so that its distances
    to both are kept (with the effector at ``t``, a motion in the null space)."""
    out: dict[str, NDArray[np.float64]] = {}
    fr = bone_frames(skel, values)
    for pole in goals.poles:
        parent = skel.bones[pole.bone].parent
        s, e, t = fr.start_world[parent], fr.start_world[pole.bone], np.array(goals.position[pole.row])
        sw = swivel(tuple(s), tuple(t), pole.point, tuple(e))
        if sw is None or sw.arc <= POLE_TRAPPED * cfg.epsilon:
            continue
        u = (t - s) / np.linalg.norm(t - s)
        d = e - s
        a = -sw.phi
        turned = d * math.cos(a) + np.cross(u, d) * math.sin(a) + u * (u @ d) * (1.0 - math.cos(a))
        out[skel.bones[parent].name] = s + turned
    return out


def limb_size(skel: Skeleton, goals: ChainGoals) -> float:
    """The largest pole bone's parent length (the elbow's lever about the swivel axis, at most)."""
    return max(skel.bones[skel.bones[pole.bone].parent].length for pole in goals.poles)


def worst_pole(result: IKResult) -> float:
    """The largest swivel error of a result's poles (an undefined one counts as π)."""
    return max((math.pi if math.isnan(v) else v for v in result.pole_errors.values()), default=0.0)
