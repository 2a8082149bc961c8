"""What to draw, computed from the state: instance arrays in display metres, no GL.

The renderer uploads these arrays as they are; the picking code and the pixel
tests use the same arrays, so what is clicked and tested is what is drawn.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ik_viewer.model.fk import bone_frames
from ik_viewer.model.skeleton import Skeleton
from ik_viewer.viewer.character import CharacterPose, pose_character
from ik_viewer.viewer.state import ViewerState

RGBA = tuple[float, float, float, float]

# The palette: one named constant a colour.
BACKGROUND: RGBA = (0.13, 0.14, 0.16, 1.0)
BONE: RGBA = (0.80, 0.80, 0.82, 1.0)
CHAIN: RGBA = (0.96, 0.62, 0.18, 1.0)
EFFECTOR: RGBA = (0.92, 0.22, 0.28, 1.0)
LOCKED: RGBA = (0.28, 0.45, 0.98, 1.0)
PARTLY_LOCKED: RGBA = (0.56, 0.72, 0.98, 1.0)
JOINT: RGBA = (0.45, 0.46, 0.52, 1.0)
TARGET: RGBA = (0.10, 0.92, 0.25, 1.0)
PIN: RGBA = (0.98, 0.85, 0.12, 1.0)
GHOST: RGBA = (0.2, 0.88, 0.92, 0.4)
SOURCE: RGBA = (0.42, 0.62, 0.95, 1.0)
PLANTED: RGBA = (0.93, 0.45, 0.80, 1.0)  # pink: never the target's green (the timeline's spans are pink too)
POLE: RGBA = (0.78, 0.35, 0.95, 1.0)
GRID: RGBA = (0.36, 0.37, 0.42, 1.0)
AXIS_COLORS = ((0.95, 0.25, 0.25), (0.25, 0.9, 0.3), (0.3, 0.45, 1.0))

# Sizes relative to the body height (metres), tuned for a 1.75 m figure.
BONE_RADIUS = 0.016
JOINT_RADIUS = 0.021
TARGET_RADIUS = 0.034
PIN_RADIUS = 0.028
PLANTED_RADIUS = 0.03
POLE_RADIUS = 0.03
GOAL_AXIS_LENGTH = 0.09
GHOST_MIN_MOVE = 0.004
"""A bone's ghost is drawn only where the edit moved one of its ends more than this (metres at 1.75 m)."""
AXIS_LENGTH = 0.05

GRID_SPACING_M = 0.5
GRID_HALF_EXTENT_M = 6.0


@dataclass(frozen=True)
class SceneData:
    """One frame's instances, display metres.

    Attributes:
        capsules: ``(n, 11)`` float32 rows ``start xyz, end xyz, radius, rgba``:
            one per bone with a length, in bone order (see ``capsule_bones``),
            then the translucent ghost of the unedited pose, then the retarget's source
            beside the target (neither pickable).
        capsule_bones: ``(b,)`` bone index of each of the first ``b`` capsule rows (the pickable ones).
        spheres: ``(m, 8)`` float32 rows ``centre xyz, radius, rgba``: joints,
            then pins, then the planted foot points of the frame (markers on the
            ground), then the pole targets, then the target (always the last row).
        lines: ``(k, 6)`` float32 line-list vertices ``xyz, rgb``: joint axes, the
            orientation target's axes at the target, a line from each pole to its joint.
        ground_y: Height of the grid, metres.
        target: The target centre, metres, shape (3,).
        target_radius: Its radius, metres.
        poles: ``((bone, centre (3,)), ...)`` the pole spheres, metres (the mouse drags them).
        mesh: The character at this pose (:class:`~ik_viewer.viewer.character.CharacterPose`: joint
            matrices, display metres) when it is shown, else None; the bones' rows are then drawn
            over it. With the bones hidden (``ViewerState.show_bones``) there are no bone capsules
            and no joint spheres (``capsule_bones`` is empty).
    """

    capsules: NDArray[np.float32]
    capsule_bones: NDArray[np.int64]
    spheres: NDArray[np.float32]
    lines: NDArray[np.float32]
    ground_y: float
    target: NDArray[np.float64]
    target_radius: float
    poles: tuple[tuple[str, NDArray[np.float64]], ...] = ()
    mesh: CharacterPose | None = None


def chain_bones(skel: Skeleton, end_bone: str, start_bone: str) -> tuple[int, ...]:
    """Indices from the effector up to and including the start bone."""
    anc = skel.ancestors(skel.index(end_bone))
    s = skel.index(start_bone)
    return anc[: anc.index(s) + 1] if s in anc else anc[:1]


def bone_colors(state: ViewerState) -> NDArray[np.float32]:
    """Colour of each bone, ``(n_bones, 4)``: effector, locked (every DOF), partly locked, chain, or plain."""
    skel = state.skeleton
    colors = np.tile(np.array(BONE, dtype=np.float32), (len(skel.bones), 1))
    for i in chain_bones(skel, state.end_bone, state.start_bone):
        colors[i] = CHAIN
    for name, dofs in state.locked.items():
        if dofs:
            b = skel.bone(name)
            colors[b.index] = LOCKED if set(b.dofs) <= set(dofs) else PARTLY_LOCKED
    colors[skel.index(state.end_bone)] = EFFECTOR
    return colors


def planted_points(state: ViewerState) -> list[int]:
    """Bone indices of the foot points planted at the frame shown (the timeline's spans), while paused
    or playing a motion; none without a motion or foot points."""
    if state.contacts is None or state.motion is None or state.contacts.n_frames != len(state.motion):
        return []
    f = state.frame_index
    skel = state.skeleton
    return [skel.index(p) for p in state.contacts.points if any(a <= f <= b for a, b in state.contacts.spans[p])]


def build_scene(state: ViewerState) -> SceneData:
    """The instances for the state's current pose (markers sized by ``state.height_m``)."""
    skel = state.skeleton
    k = state.scale
    h = state.height_m / 1.75
    fr = state.frames
    start = fr.start_world * k
    end = fr.end_world * k
    colors = bone_colors(state)

    lengths = np.linalg.norm(end - start, axis=1)
    bones = np.flatnonzero(lengths > 1e-9) if state.show_bones else np.zeros(0, dtype=np.int64)
    caps = np.empty((bones.size, 11), dtype=np.float32)
    caps[:, 0:3] = start[bones]
    caps[:, 3:6] = end[bones]
    caps[:, 6] = BONE_RADIUS * h
    caps[:, 7:11] = colors[bones]

    if state.show_original and state.edit is not None:
        ghost = bone_frames(skel, state.edit.original.values[state.frame_index])
        g_start, g_end = ghost.start_world[bones] * k, ghost.end_world[bones] * k
        moved = np.maximum(np.linalg.norm(g_start - start[bones], axis=1), np.linalg.norm(g_end - end[bones], axis=1))
        differs = moved > GHOST_MIN_MOVE * h  # only where the edit changed the pose: the rest would hide it
        ghost_caps = np.empty((int(differs.sum()), 11), dtype=np.float32)
        ghost_caps[:, 0:3], ghost_caps[:, 3:6] = g_start[differs], g_end[differs]
        ghost_caps[:, 6] = BONE_RADIUS * h * 1.15
        ghost_caps[:, 7:11] = GHOST
        caps = np.concatenate([caps, ghost_caps])

    if state.retarget is not None:
        caps = np.concatenate([caps, source_capsules(state, BONE_RADIUS * h)])

    pins = list(state.pins.items())
    planted = planted_points(state)
    poles = [(b, np.asarray(p, dtype=np.float64) * k) for b, p in state.poles.items()]
    n = len(skel.bones) if state.show_bones else 0
    n_sph = n + len(pins) + len(planted) + len(poles) + 1
    sph = np.empty((n_sph, 8), dtype=np.float32)
    sph[:n, 0:3] = end[:n]
    sph[:n, 3] = JOINT_RADIUS * h
    sph[:n, 4:8] = JOINT
    for j, (_, pos) in enumerate(pins):
        sph[n + j, 0:3] = np.asarray(pos) * k
        sph[n + j, 3] = PIN_RADIUS * h
        sph[n + j, 4:8] = PIN
    for j, index in enumerate(planted):
        row = n + len(pins) + j
        sph[row, 0:3] = (fr.end_world[index][0], state.ground_y, fr.end_world[index][2])
        sph[row, 0:3] *= k
        sph[row, 3] = PLANTED_RADIUS * h
        sph[row, 4:8] = PLANTED
    for j, (_, centre) in enumerate(poles):
        row = n + len(pins) + len(planted) + j
        sph[row, 0:3] = centre
        sph[row, 3] = POLE_RADIUS * h
        sph[row, 4:8] = POLE
    target = state.target * k
    sph[-1, 0:3] = target
    sph[-1, 3] = TARGET_RADIUS * h
    sph[-1, 4:8] = TARGET

    mesh = None
    if state.character is not None and state.show_mesh:
        mesh = pose_character(state.character, fr, k)
    if state.show_axes and state.show_bones:
        R = fr.G_world_bone @ np.stack([b.C_world_axis for b in skel.bones])  # (n, 3, 3)
        L = AXIS_LENGTH * h
        lines = np.empty((len(skel.bones) * 6, 6), dtype=np.float32)
        for a in range(3):
            lines[2 * a :: 6, 0:3] = start
            lines[2 * a + 1 :: 6, 0:3] = start + L * R[:, :, a]
            lines[2 * a :: 6, 3:6] = AXIS_COLORS[a]
            lines[2 * a + 1 :: 6, 3:6] = AXIS_COLORS[a]
    else:
        lines = np.empty((0, 6), dtype=np.float32)
    extra: list[tuple[NDArray[np.float64], NDArray[np.float64], tuple[float, ...]]] = []
    goal = state.orientations.get(state.end_bone)
    if goal is not None:  # the orientation target's axes, at the target
        extra += [(target, target + GOAL_AXIS_LENGTH * h * goal[:, a], AXIS_COLORS[a]) for a in range(3)]
    for bone, centre in poles:
        extra.append((centre, start[skel.index(bone)], POLE[:3]))
    if extra:
        more = np.array([[*p, *c] for a, b, c in extra for p in (a, b)], dtype=np.float32)
        lines = np.concatenate([lines, more])

    return SceneData(
        capsules=caps,
        capsule_bones=bones.astype(np.int64),
        spheres=sph,
        lines=lines,
        ground_y=float(state.ground_y * k),
        target=target,
        target_radius=float(TARGET_RADIUS * h),
        poles=tuple(poles),
        mesh=mesh,
    )


def source_capsules(state: ViewerState, radius: float) -> NDArray[np.float32]:
    """The retarget's source at the frame shown, beside the target: capsule rows, display metres
    (its own metres moved by :attr:`~ik_viewer.viewer.state.RetargetSession.offset_m`)."""
    session = state.retarget
    assert session is not None
    skel, motion = session.source_skeleton, session.source_motion
    fr = bone_frames(skel, motion.values[min(state.frame_index, len(motion) - 1)])
    start = fr.start_world * session.source_scale + session.offset_m
    end = fr.end_world * session.source_scale + session.offset_m
    bones = np.flatnonzero(np.linalg.norm(end - start, axis=1) > 1e-9)
    caps = np.empty((bones.size, 11), dtype=np.float32)
    caps[:, 0:3], caps[:, 3:6] = start[bones], end[bones]
    caps[:, 6] = radius
    caps[:, 7:11] = SOURCE
    return caps
