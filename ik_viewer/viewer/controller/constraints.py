"""What holds the solve: DOF locks, the effector's orientation target, poles and stiffness per bone."""

from __future__ import annotations

import math

import numpy as np

from ik_viewer.errors import IKViewerError, SettingsError
from ik_viewer.formats.start import resolve_locks
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.state import ViewerState

from .host import Host


def apply(c: Host, intent: it.Intent) -> bool:
    """Apply the intent if it is this area's (each of them asks for a solve); False if it is not."""
    s = c.state
    match intent:
        case it.SetLock(bone, dof, locked):
            set_lock(s, bone, dof, locked)
        case it.AddLocks(locks):
            s.locked = resolve_locks(s.skeleton, [*s.locked.items(), *locks])
        case it.LockAll():
            s.locked = resolve_locks(s.skeleton, [(b.name, ()) for b in s.skeleton.bones if b.dofs])
        case it.UnlockAll():
            s.locked = {}  # what was held may now follow the target
        case it.SetOrientationTarget(bone, on):
            b = s.skeleton.bone(bone)
            if on:
                s.orientations[b.name] = np.array(s.frames.G_world_bone[b.index] @ b.C_world_axis)
            else:
                s.orientations.pop(b.name, None)
        case it.SetOrientation(bone, rotation):
            R = np.array(rotation, dtype=np.float64).reshape(3, 3)
            if not (np.all(np.isfinite(R)) and np.allclose(R @ R.T, np.eye(3), atol=1e-5)):
                raise IKViewerError("an orientation target must be a rotation matrix")
            s.orientations[s.skeleton.bone(bone).name] = R
        case it.SetPole(bone, position):
            name = s.skeleton.bone(bone).name
            if position is None:
                s.poles.pop(name, None)
            else:
                p = np.array(position, dtype=np.float64).reshape(3)
                if not np.all(np.isfinite(p)):
                    raise IKViewerError(f"a pole must be finite, got {p.tolist()}")
                s.poles[name] = p
        case it.SetStiffness(bone, value):
            name = s.skeleton.bone(bone).name
            if value is None:
                s.stiffness.pop(name, None)
            elif not (math.isfinite(value) and value > 0.0):
                raise SettingsError(f"stiffness must be a number > 0, got {value}")
            else:
                s.stiffness[name] = float(value)
        case _:
            return False
    s.needs_solve = True
    return True


def set_lock(s: ViewerState, bone: str, dof: str, locked: bool) -> None:
    """Lock or free one DOF of a bone (a bone with no DOF left locked leaves the locks)."""
    ((name, dofs),) = resolve_locks(s.skeleton, [(bone, (dof,))]).items()  # checks and spells the names
    kept = s.locked.get(name, frozenset())
    now = kept | dofs if locked else kept - dofs
    others = {b: d for b, d in s.locked.items() if b != name}
    s.locked = resolve_locks(s.skeleton, {**others, name: now} if now else others)  # no empty sets
