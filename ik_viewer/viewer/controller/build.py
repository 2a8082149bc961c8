"""A fresh state for loaded files: the default chain and pose, the edits reopened, the camera framed;
and the start-up options as the intents the panel sends."""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Sequence
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from ik_viewer import chain_start_bones
from ik_viewer.edit import MotionEdit
from ik_viewer.formats.inputs import Inputs, load_inputs
from ik_viewer.formats.start import LockSpec, start_pose
from ik_viewer.model.humanoid import SIDES, find_humanoid
from ik_viewer.model.skeleton import DEFAULT_FPS, Motion, Skeleton
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import OrbitCamera, Viewport
from ik_viewer.viewer.character import Character, character_of
from ik_viewer.viewer.editing import contacts_to_show, file_cleanup, key_window_frames, open_edit, saved_points
from ik_viewer.viewer.render.scene import chain_bones
from ik_viewer.viewer.state import PoseFrames, ViewerState, display_scale

from .view import frame_camera

PREFERRED_EFFECTORS = ("rfingers", "rhand", "rwrist", "rradius", "rhumerus", "righthand", "rightforearm")
"""Effector names tried in order (CMU ASF, then MotionBuilder/Mixamo BVH), case-insensitively."""
PREFERRED_STARTS = ("lowerback", "spine")


def _named(names: Iterable[str], preferred: str) -> str | None:
    """The first of ``names`` that is ``preferred`` (any case), also after a namespace (``mixamorig:Spine``)."""
    for name in names:
        low = name.lower()
        if low == preferred or low.rpartition(":")[2] == preferred:
            return name
    return None


def default_effector(skel: Skeleton) -> str:
    """A right hand: by the CMU, MotionBuilder or Mixamo names of :data:`PREFERRED_EFFECTORS`, else the
    right hand :func:`~ik_viewer.model.humanoid.find_humanoid` finds (Biovision's ``RightWrist``, or by
    the tree's shape), else the deepest leaf joint. Never a BVH helper bone."""
    joints = [b for b in skel.bones if not b.helper]
    for preferred in PREFERRED_EFFECTORS:
        found = _named((b.name for b in joints), preferred)
        if found:
            return found
    hand = find_humanoid(skel).bone("right_hand")
    if hand is not None:
        return skel.bones[hand].name
    deepest = max(joints, key=lambda b: (skel.depths[b.index], -b.index))
    return deepest.name


def default_start(skel: Skeleton, effector: str) -> str:
    """The chain's last movable bone: ``lowerback`` (or a BVH ``Spine``) when it is an ancestor of the
    effector, else the lowest spine bone :func:`~ik_viewer.model.humanoid.find_humanoid` finds above it
    (Biovision's ``Chest``), else the root's child on the path; never a BVH helper bone."""
    valid = [n for n in chain_start_bones(skel, effector) if not skel.bone(n).helper]
    for preferred in PREFERRED_STARTS:
        found = _named(valid, preferred)
        if found:
            return found
    for i in find_humanoid(skel).spine:
        if skel.bones[i].name in valid:
            return skel.bones[i].name
    return valid[-2] if len(valid) >= 2 else valid[-1]


POLE_ROLES = ("forearm", "shin")
"""The body parts whose start joint is an elbow or a knee (:func:`~ik_viewer.model.humanoid.find_humanoid`)."""


def default_pole_bone(skel: Skeleton, effector: str, start: str) -> str | None:
    """The chain bone whose start joint a pole bends (the forearm for a hand, the shin for a foot), or None.

    The forearm or shin that :func:`~ik_viewer.model.humanoid.find_humanoid` finds on the chain (CMU's
    ``rradius``, MotionBuilder's ``RightForeArm`` and ``RightLeg``, Biovision's ``RightElbow``: never
    the old Biovision ``RightShoulder``, the upper arm there); otherwise the second bone with a length
    above the effector, when the chain has a joint to bend.
    """
    chain = [skel.bones[i] for i in chain_bones(skel, effector, start)][1:-1]  # neither the effector nor the start
    bends = _bending_bones(skel)
    for b in chain:
        if b.index in bends:
            return b.name
    long = [b for b in chain if b.length > 0 and not b.helper]
    return long[1].name if len(long) > 2 else None


@lru_cache(maxsize=4)
def _bending_bones(skel: Skeleton) -> frozenset[int]:
    """The forearms and shins of a skeleton (frozen, compared by identity): found once, not at
    every frame the panel draws the Pole checkbox."""
    roles = find_humanoid(skel)
    return frozenset(i for side in SIDES for part in POLE_ROLES if (i := roles.bone(f"{side}_{part}")) is not None)


def default_pole_position(state: ViewerState, bone: str) -> NDArray[np.float64]:
    """Where a new pole goes: in front of the joint at ``bone``'s start, on the side it bends to now,
    as far from it as the bone above is long (world, file units)."""
    skel = state.skeleton
    b = skel.bone(bone)
    fr = state.frames
    joint, root = fr.start_world[b.index], fr.start_world[b.parent]
    axis = state.target - root
    n = float(np.linalg.norm(axis))
    side = joint - root
    if n > 1e-12:
        side = side - axis * float(side @ axis) / (n * n)
    if float(np.linalg.norm(side)) < 1e-9:  # a straight limb: towards the camera
        side = state.camera.eye / state.scale - joint
        if n > 1e-12:
            side = side - axis * float(side @ axis) / (n * n)
    length = max(float(np.linalg.norm(joint - root)), 1e-6)
    return joint + side / max(float(np.linalg.norm(side)), 1e-12) * length


def build_state(
    skel: Skeleton,
    skeleton_path: str,
    motion: Motion | None = None,
    motion_path: str | None = None,
    *,
    viewport: Viewport | None = None,
    warnings: Sequence[str] = (),
    loaded: str | None = None,
    character: Character | None = None,
) -> ViewerState:
    """A fresh state for a skeleton (and motion), framed for ``viewport``.

    The pose is the motion's first frame (or the rest pose), the chain the
    default effector and start bone, and the target on the effector. Start-up
    options are intents applied afterwards (see :func:`option_intents`).
    The edits saved beside the motion are reopened (:func:`~ik_viewer.viewer.editing.open_edit`).
    ``warnings`` (loading's: :attr:`~ik_viewer.formats.inputs.Inputs.warning`, the BVH
    reader's) and the edits' go into ``state.warnings`` and the message, before
    ``loaded`` (what was loaded) and what was reopened. ``character``: a glTF file's meshes
    (:func:`~ik_viewer.viewer.character.character_of`), drawn posed as the skeleton; what could not
    be shown of it (a texture) is warned about too.
    """
    edit, reopened = (None, None)
    warned = list(warnings) + list(character.warnings if character is not None else ())
    fps = motion.fps if motion is not None else DEFAULT_FPS
    if motion is not None:
        edit, reopened, warning = open_edit(skel, motion, motion_path, fps)
        warned += [warning] if warning else []
        motion = edit.apply()
    shown = PoseFrames.of(skel, start_pose(skel, motion, None).pose)
    end_bone = default_effector(skel)
    scale, ground, height_m = display_scale(skel, shown.frames)
    state = ViewerState(
        skeleton=skel,
        skeleton_path=skeleton_path,
        motion=motion,
        motion_path=motion_path,
        shown=shown,
        base=shown,
        end_bone=end_bone,
        start_bone=default_start(skel, end_bone),
        target=np.array(shown.frames.end_world[skel.index(end_bone)]),
        scale=scale,
        ground_y=ground,
        height_m=height_m,
        camera=OrbitCamera(center=np.zeros(3)),
        fps=fps,
        character=character,
        message=status_message(warned, "; ".join(m for m in (loaded, reopened) if m)),
        warnings=tuple(warned),
    )
    if edit is not None:
        state.foot_points = saved_points(edit)
        state.cleanup = file_cleanup(motion_path, edit)
        show_edit(state, edit)
        state.saved_edit = state.edit
    frame_camera(state, viewport or Viewport(0, 0, 1280, 720), home=True)
    return state


def load_said(
    skeleton_path: str | None, motion_path: str | None, *, default_motion: bool = False, animation: str | None = None
) -> tuple[Inputs, list[str]]:
    """:func:`~ik_viewer.formats.inputs.load_inputs`, and what the user is told of it: the readers'
    warnings (a BVH file's position rule, its other ROOTs) and the inputs' own (a BVH without frames)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UserWarning)
        inputs = load_inputs(
            skeleton_path, motion_path, default_motion=default_motion, animation=animation, meshes=True
        )
    return inputs, [str(w.message) for w in caught] + ([inputs.warning] if inputs.warning else [])


def state_from_inputs(inputs: Inputs, viewport: Viewport, said: Sequence[str] = ()) -> ViewerState:
    """:func:`build_state` for what :func:`load_said` loaded (a glTF file's character too), with what it said."""
    return build_state(
        inputs.skeleton,
        inputs.skeleton_path,
        inputs.motion,
        inputs.motion_path,
        viewport=viewport,
        warnings=said,
        character=character_of(inputs.skeleton, inputs.gltf),
    )


def status_message(warnings: Sequence[str], message: str | None) -> str | None:
    """The status line: each warning as ``warning: ...`` first, then the message."""
    return "; ".join([f"warning: {w}" for w in warnings] + ([message] if message else [])) or None


def show_edit(state: ViewerState, edit: MotionEdit) -> None:
    """Make ``edit`` the motion's edits: the motion shown, the reports and the timeline's spans follow."""
    result = edit.run()
    state.edit, state.motion, state.edit_reports = edit, result.motion, result.reports
    state.contacts = contacts_to_show(state.skeleton, edit, result.reports, state.foot_points, state.cleanup)
    state.key_window = key_window_frames(edit.rate)


def option_intents(
    *,
    frame_index: int | None = None,
    end: str | None = None,
    start: str | None = None,
    locks: Sequence[LockSpec] = (),
    target: tuple[float, float, float] | None = None,
    mesh: bool = True,
) -> list[it.Intent]:
    """The intents for start-up options (``view`` and ``render``), the same ones the panel sends.

    In an order that keeps each option: a frame or an effector moves the
    target onto the effector, so the target comes last. Options left out
    (``None``, no locks) keep :func:`build_state`'s defaults.

    Args:
        frame_index: Show this motion frame (0-based).
        end: Effector bone.
        start: Start bone (an ancestor of the effector).
        locks: DOFs to lock; no DOFs locks the whole bone.
        target: The effector's target, world, file units.
        mesh: Draw a glTF character's mesh (False: the bones only, ``--bones-only``).
    """
    out: list[it.Intent] = [] if mesh else [it.ShowMesh(False)]
    if frame_index is not None:
        out.append(it.SetFrame(frame_index))
    if end is not None:
        out.append(it.SetEffector(end))
    if start is not None:
        out.append(it.SetStart(start))
    if locks:
        out.append(it.AddLocks(tuple(locks)))
    if target is not None:
        out.append(it.SetTarget(target))
    return out
