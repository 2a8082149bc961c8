"""What a solve is asked (:class:`SolveProblem`, from the state) and how far the pose is from it."""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ik_viewer.formats.start import Locks
from ik_viewer.model.rotations import rotation_log
from ik_viewer.model.skeleton import ROTATION_DOFS, TRANSLATION_DOFS, Skeleton
from ik_viewer.viewer.render.scene import chain_bones
from ik_viewer.viewer.state import ViewerState


@dataclass(frozen=True)
class SolveProblem:
    """What a solve is asked: targets, start bone and locked DOFs, for :func:`~ik_viewer.solve_ik`.

    Attributes:
        targets: ``{bone: position}``, world, file units: the effector's target
            first, then the pins the chain moves.
        start: The chain's start bone (the user's; pins never change it).
        locked: The user's locks, plus every DOF that a pin's path to ``start``
            would add outside the chain, so the solve moves only chain DOFs.
        held: Pins the chain cannot move (no free chain DOF is an ancestor of
            theirs): they stay where they are with nothing to solve.
        orientations: The effector's orientation target, ``{bone: (3, 3)}``, if it has one.
        poles: Pole targets on bones of the chain, ``{bone: (3,)}``.
        stiffness: The user's stiffness per bone (the solver adds the skeleton's defaults).
    """

    targets: dict[str, NDArray[np.float64]]
    start: str
    locked: Locks
    held: tuple[str, ...]
    orientations: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    poles: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    stiffness: dict[str, float] = field(default_factory=dict)


def _moving_dofs(skel: Skeleton, bone: int, locked: Locks, root_translation: bool) -> bool:
    """True when the solver may move some DOF of this bone (a free rotation, or the root translation)."""
    b = skel.bones[bone]
    kept = locked.get(b.name, frozenset())
    for d in b.dofs:
        if d in kept:
            continue
        if d in ROTATION_DOFS or (bone == 0 and root_translation and d in TRANSLATION_DOFS):
            return True
    return False


def solve_problem(state: ViewerState) -> SolveProblem:
    """The solve the state asks for: the highlighted chain, and only it, moves.

    The chain runs from the effector up to the start bone (what the scene draws
    in the chain colour). A pin on a bone below a free DOF of the chain is a
    second target of the same chain: the DOFs on its own path to the start bone
    that are not the chain's are locked for the solve, so it never adds DOFs
    (nor the root, which would topple the body). A pin that nothing free in the
    chain moves is held as it is and not solved for.
    """
    s = state
    skel = s.skeleton
    chain = chain_bones(skel, s.end_bone, s.start_bone)
    in_chain = set(chain)
    moving = {i for i in chain if _moving_dofs(skel, i, s.locked, s.solver.root_translation)}
    targets: dict[str, NDArray[np.float64]] = {s.end_bone: np.asarray(s.target, dtype=np.float64)}
    locked: dict[str, frozenset[str]] = dict(s.locked)
    held: list[str] = []
    start = skel.index(s.start_bone)
    for bone, pos in s.pins.items():
        if bone == s.end_bone:
            continue  # the effector follows its target, not its pin
        path = skel.ancestors(skel.index(bone))
        if not moving.intersection(path):
            held.append(bone)
            continue
        targets[bone] = np.asarray(pos, dtype=np.float64)
        for i in path[: path.index(start)]:  # below the start bone (an ancestor: a chain bone moves the pin)
            b = skel.bones[i]
            if i not in in_chain and b.dofs:
                locked[b.name] = frozenset(b.dofs)
    orientations = {s.end_bone: s.orientations[s.end_bone]} if s.end_bone in s.orientations else {}
    poles = {b: p for b, p in s.poles.items() if skel.index(b) in in_chain and skel.index(b) != chain[-1]}
    return SolveProblem(targets, s.start_bone, locked, tuple(held), orientations, poles, dict(s.stiffness))


def goal_error(state: ViewerState) -> float:
    """The solver's error on the state as it is, file units: the largest distance of a position target
    (the effector's, a pin the chain moves) from its bone, or of an orientation target's angle, as a
    length (``orientation_weight`` metres per radian)."""
    ends = state.frames.end_world
    skel = state.skeleton
    problem = solve_problem(state)
    errors = [float(np.linalg.norm(ends[skel.index(b)] - p)) for b, p in problem.targets.items()]
    units_per_radian = state.solver.orientation_weight / state.scale
    for bone, R in problem.orientations.items():
        b = skel.bone(bone)
        angle = float(np.linalg.norm(rotation_log(R @ (state.frames.G_world_bone[b.index] @ b.C_world_axis).T)))
        errors.append(angle * units_per_radian)
    return max(errors)


def problem_key(state: ViewerState) -> Hashable:
    """What a solve is about, hashable: the chain, target, pins, locks and settings (not the pose)."""
    s = state
    pins = tuple((b, np.asarray(p, dtype=np.float64).tobytes()) for b, p in s.pins.items())
    orient = tuple((b, np.asarray(R, dtype=np.float64).tobytes()) for b, R in s.orientations.items())
    poles = tuple((b, np.asarray(p, dtype=np.float64).tobytes()) for b, p in s.poles.items())
    return (
        s.end_bone,
        s.start_bone,
        s.target.tobytes(),
        pins,
        frozenset(s.locked.items()),
        s.solver,
        orient,
        poles,
        tuple(sorted(s.stiffness.items())),
    )
