"""Posing: the chain (effector and start bone), the target, turning a bone (FK), pins, back to the motion's pose."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ik_viewer import chain_start_bones
from ik_viewer.errors import ChainError, IKViewerError
from ik_viewer.ik.goals import MAX_COORDINATE, far_coordinate
from ik_viewer.model.fk import dof_axes_world
from ik_viewer.model.skeleton import ROTATION_DOFS, Pose, Skeleton
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.state import PoseFrames, ViewerState

from .build import default_start
from .host import Host


def apply(c: Host, intent: it.Intent) -> bool:
    """Apply the intent if it is this area's; False if it is not."""
    s = c.state
    match intent:
        case it.SetEffector(bone):  # the start bone stays if it is still an ancestor
            name = canonical(s.skeleton, bone)
            s.end_bone = name
            if s.start_bone not in chain_start_bones(s.skeleton, name):
                s.start_bone = default_start(s.skeleton, name)
            s.target = s.effector_position
            s.needs_solve = False
        case it.SetStart(bone):
            name = canonical(s.skeleton, bone)
            valid = chain_start_bones(s.skeleton, s.end_bone)
            if name not in valid:
                raise ChainError(
                    f"start bone {name!r} is not an ancestor of {s.end_bone!r}; valid start bones: {', '.join(valid)}"
                )
            s.start_bone = name
            s.needs_solve = True
        case it.SetTarget(position):
            p = np.array(position, dtype=np.float64).reshape(3)
            if not np.all(np.isfinite(p)):
                raise IKViewerError(f"target must be finite, got {p.tolist()}")
            if far_coordinate(p) is not None:
                raise IKViewerError(f"target must be within ±{MAX_COORDINATE:g} file units, got {p.tolist()}")
            s.target = p
            s.needs_solve = True
        case it.RotateBone(bone, rotvec):
            rotate_bone(s, bone, np.array(rotvec, dtype=np.float64).reshape(3))
        case it.ResetPose():
            s.shown = s.base
            s.target = s.effector_position
            s.needs_solve = False
        case it.AddPin():
            s.pins[s.end_bone] = s.effector_position
            s.message = f"pinned {s.end_bone}"
        case it.RemovePin(bone):
            s.pins.pop(canonical(s.skeleton, bone), None)
            s.needs_solve = True
        case it.ClearPins():
            s.pins.clear()
            s.needs_solve = True
        case _:
            return False
    return True


def canonical(skel: Skeleton, name: str) -> str:
    """The bone's name as the skeleton spells it (names are found in any case)."""
    return skel.bones[skel.index(name)].name


def rotate_bone(s: ViewerState, bone: str, rotvec_world: NDArray[np.float64]) -> None:
    """FK posing: turn the bone's free rotation DOFs (least squares over their world axes), within limits.

    The target follows the effector (nothing pulls the pose back), pins stay where they are.
    """
    if not np.all(np.isfinite(rotvec_world)):
        raise IKViewerError(f"rotation must be finite, got {rotvec_world.tolist()}")
    b = s.skeleton.bone(bone)
    values = np.array(s.pose.values)
    axes = dof_axes_world(s.skeleton, s.frames, values, b.index)
    rows = [b.dof_start + k for k, d in enumerate(b.dofs) if d in ROTATION_DOFS]
    free = [j for j, r in enumerate(rows) if not s.is_locked(b.name, b.dofs[r - b.dof_start])]
    if not free:
        raise ChainError(f"bone {b.name!r} has no free rotation DOF to turn")
    A = axes[free].T  # (3, k): world angular velocity per unit of each free DOF
    dtheta = np.linalg.lstsq(A, rotvec_world, rcond=None)[0]
    idx = np.array(rows)[free]
    values[idx] += dtheta
    if s.solver.limits:
        lo, hi = s.skeleton.lower_limits()[idx], s.skeleton.upper_limits()[idx]
        values[idx] = np.clip(values[idx], lo, hi)
    s.shown = PoseFrames.of(s.skeleton, Pose(values))
    s.target = s.effector_position
    s.needs_solve = False
