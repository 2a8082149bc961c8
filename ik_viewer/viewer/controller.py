"""Applies intents to the :class:`ViewerState`; no GL, no window.

Every error a user can cause (a bad file, a bad name, a bad setting, a file
that cannot be written) lands in ``state.error`` for the panel to show, and the
state stays as it was: nothing raises out of :meth:`Controller.apply`, unless
the caller asks for ``strict=True`` (the command line, which turns the error
into its one ``error: ...`` line).
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Callable, Hashable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ik_viewer import IKSettings, chain_start_bones, solve_ik
from ik_viewer.edit import CleanFeet, CleanupReport, KeyPose, KeyResult, MotionEdit
from ik_viewer.errors import ChainError, IKViewerError, SettingsError
from ik_viewer.formats.amc import load_amc
from ik_viewer.formats.inputs import (
    Inputs,
    Locks,
    LockSpec,
    is_bvh_path,
    load_inputs,
    resolve_locks,
    start_pose,
    write_motion,
)
from ik_viewer.model.fk import dof_axes_world
from ik_viewer.model.rotations import rotation_log
from ik_viewer.model.skeleton import ROTATION_DOFS, TRANSLATION_DOFS, Motion, Pose, Skeleton

from . import intents as it
from .camera import OrbitCamera, Viewport
from .editing import contacts_to_show, key_window_frames, open_edit, saved_edits_path
from .history import History, Snapshot
from .recent import load_recent, remembered, save_recent
from .render.scene import chain_bones
from .state import GIZMOS, PoseFrames, SolveStatus, ViewerState, display_scale

UNDOABLE = (
    it.SetEffector,
    it.SetStart,
    it.SetTarget,
    it.SetLock,
    it.AddLocks,
    it.LockAll,
    it.UnlockAll,
    it.StepSolver,
    it.Solve,
    it.ResetPose,
    it.AddPin,
    it.RemovePin,
    it.ClearPins,
    it.SetFrame,
    it.RotateBone,
    it.CleanFootSkate,
    it.KeyCurrentPose,
    it.RemoveEdit,
    it.SetOrientationTarget,
    it.SetOrientation,
    it.SetPole,
    it.SetStiffness,
)
"""User actions that are one undo step each (outside a drag or a held widget, which are one step as a whole)."""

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
    """A right hand when the skeleton has CMU, MotionBuilder or Mixamo names, else the deepest leaf joint."""
    joints = [b for b in skel.bones if not b.helper]
    for preferred in PREFERRED_EFFECTORS:
        found = _named((b.name for b in joints), preferred)
        if found:
            return found
    deepest = max(joints, key=lambda b: (skel.depths[b.index], -b.index))
    return deepest.name


def default_start(skel: Skeleton, effector: str) -> str:
    """``lowerback`` (or a BVH ``Spine``) when it is an ancestor of the effector, else the root's child on the path."""
    valid = chain_start_bones(skel, effector)
    for preferred in PREFERRED_STARTS:
        found = _named(valid, preferred)
        if found:
            return found
    return valid[-2] if len(valid) >= 2 else valid[-1]


POLE_BONE_NAMES = ("radius", "tibia", "forearm", "lowerleg", "shin")
"""Name parts of the bone whose start is an elbow or a knee (CMU, MotionBuilder, Mixamo)."""


def default_pole_bone(skel: Skeleton, effector: str, start: str) -> str | None:
    """The chain bone whose start joint a pole bends (the forearm for a hand, the shin for a foot), or None.

    By name first (``rradius``, ``LeftForeArm``, ``RightLeg``); otherwise the second
    bone with a length above the effector, when the chain has a joint to bend.
    """
    chain = [skel.bones[i] for i in chain_bones(skel, effector, start)][1:-1]  # neither the effector nor the start
    for b in chain:
        low = b.name.lower().rpartition(":")[2]
        if any(part in low for part in POLE_BONE_NAMES) or low in ("leftleg", "rightleg"):
            return b.name
    long = [b for b in chain if b.length > 0]
    return long[1].name if len(long) > 2 else None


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


def _canonical(skel: Skeleton, name: str) -> str:
    return skel.bones[skel.index(name)].name


def build_state(
    skel: Skeleton,
    skeleton_path: str,
    motion: Motion | None = None,
    motion_path: str | None = None,
    *,
    viewport: Viewport | None = None,
    warnings: Sequence[str] = (),
    loaded: str | None = None,
) -> ViewerState:
    """A fresh state for a skeleton (and motion), framed for ``viewport``.

    The pose is the motion's first frame (or the rest pose), the chain the
    default effector and start bone, and the target on the effector. Start-up
    options are intents applied afterwards (see :func:`option_intents`).
    The edits saved beside the motion are reopened (:func:`~.editing.open_edit`).
    ``warnings`` (loading's: :attr:`~ik_viewer.formats.inputs.Inputs.warning`, the BVH
    reader's) and the edits' go into ``state.warnings`` and the message, before
    ``loaded`` (what was loaded) and what was reopened.
    """
    edit, reopened = (None, None)
    warned = list(warnings)
    fps = 1.0 / motion.frame_time if motion is not None and motion.frame_time else 120.0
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
        message=status_message(warned, "; ".join(m for m in (loaded, reopened) if m)),
        warnings=tuple(warned),
    )
    if edit is not None:
        _show_edit(state, edit)
    frame_camera(state, viewport or Viewport(0, 0, 1280, 720), home=True)
    return state


def status_message(warnings: Sequence[str], message: str | None) -> str | None:
    """The status line: each warning as ``warning: ...`` first, then the message."""
    return "; ".join([f"warning: {w}" for w in warnings] + ([message] if message else [])) or None


def _show_edit(state: ViewerState, edit: MotionEdit) -> None:
    """Make ``edit`` the motion's edits: the motion shown, the reports and the timeline's spans follow."""
    result = edit.run()
    state.edit, state.motion, state.edit_reports = edit, result.motion, result.reports
    state.contacts = contacts_to_show(state.skeleton, edit, result.reports)
    state.key_window = key_window_frames(edit.fps)


def option_intents(
    *,
    frame_index: int | None = None,
    end: str | None = None,
    start: str | None = None,
    locks: Sequence[LockSpec] = (),
    target: tuple[float, float, float] | None = None,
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
    """
    out: list[it.Intent] = []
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


def skeleton_in_view(state: ViewerState, viewport: Viewport) -> bool:
    """True when every joint of the pose shown is inside the view."""
    fr = state.frames
    return state.camera.sees(np.concatenate([fr.start_world, fr.end_world]) * state.scale, viewport)


def frame_camera(state: ViewerState, viewport: Viewport, home: bool = False) -> None:
    """Aim the camera at the skeleton and the target (``home``: Home returns to this view)."""
    fr = state.frames
    pts = np.concatenate([fr.start_world, fr.end_world, state.target[None, :]]) * state.scale
    state.camera.frame(pts, viewport, home=home)


class Controller:
    """The only code that changes a :class:`ViewerState`.

    Attributes:
        state: The state being driven.
        viewport: Where the scene is drawn (for camera framing); the window
            updates it when it resizes.
        recent_file: Where the recent-files list is read from at the start and
            saved to after each load (:func:`~ik_viewer.viewer.recent.recent_path`
            in the viewer), or None.
    """

    def __init__(self, state: ViewerState, viewport: Viewport | None = None, recent_file: Path | None = None) -> None:
        self.state = state
        self.viewport = viewport or Viewport(0, 0, 1280, 720)
        self.recent_file = recent_file
        self.history = History()
        self._gesture: Snapshot | None = None  # the state at the press of a drag or a held widget
        if recent_file is not None:
            state.recent = load_recent(recent_file)
        self._refresh_status()

    # -- intents --------------------------------------------------------------
    def apply_all(self, intents: Iterable[it.Intent], *, strict: bool = False) -> None:
        """Apply intents in order (``strict``: as for :meth:`apply`; the first failure stops)."""
        for intent in intents:
            self.apply(intent, strict=strict)

    def apply(self, intent: it.Intent, *, strict: bool = False) -> None:
        """Apply one intent.

        Args:
            intent: What to do.
            strict: Raise the failure instead of showing it in ``state.error``
                (for the command line).

        Raises:
            IKViewerError: With ``strict``, a bad name, value or file (and
                ``OSError`` for a file that cannot be read).
        """
        try:
            if strict:
                self._apply_recorded(intent)
                return
            try:
                self._apply_recorded(intent)
            except IKViewerError as e:
                self.state.error = str(e)
            except OSError as e:
                self.state.error = str(e)
            except Exception as e:  # the window must never die on a user action
                self.state.error = f"{type(e).__name__}: {e}"
        finally:
            self._refresh_status()
            self.state.undo_depth, self.state.redo_depth = self.history.undo_depth, self.history.redo_depth

    # -- undo ----------------------------------------------------------------------
    def _apply_recorded(self, intent: it.Intent) -> None:
        """Apply an intent and keep an undo step when it is a user action that changed something."""
        if isinstance(intent, it.BeginDrag | it.BeginEdit):
            self._gesture = self._snapshot()
        before = self._snapshot() if isinstance(intent, UNDOABLE) and self._gesture is None else None
        self._apply(intent)
        if isinstance(intent, it.EndDrag | it.EndEdit) and self._gesture is not None:
            before, self._gesture = self._gesture, None
        if before is not None:
            self.history.record(before, self._snapshot())

    def _snapshot(self) -> Snapshot:
        s = self.state
        return Snapshot(
            pose_values=s.pose.values,  # frozen arrays: shared, not copied
            base_values=s.base.pose.values,
            frame_index=s.frame_index,
            target_world=np.array(s.target, dtype=np.float64),
            end_bone=s.end_bone,
            start_bone=s.start_bone,
            locked=dict(s.locked),
            pins=tuple((b, (float(p[0]), float(p[1]), float(p[2]))) for b, p in s.pins.items()),
            edit=s.edit,
            orientations=tuple(
                (b, tuple(np.asarray(R, dtype=np.float64).reshape(9).tolist())) for b, R in s.orientations.items()
            ),
            poles=tuple((b, (float(p[0]), float(p[1]), float(p[2]))) for b, p in s.poles.items()),
            stiffness=tuple(s.stiffness.items()),
        )

    def _restore(self, snap: Snapshot) -> None:
        s = self.state
        if not np.array_equal(snap.base_values, s.base.pose.values):
            s.base = PoseFrames.of(s.skeleton, Pose(snap.base_values))
        s.shown = (
            s.base
            if np.array_equal(snap.pose_values, snap.base_values)
            else PoseFrames.of(s.skeleton, Pose(snap.pose_values))
        )
        s.frame_index = snap.frame_index
        s.target = np.array(snap.target_world)
        s.end_bone, s.start_bone = snap.end_bone, snap.start_bone
        s.locked = dict(snap.locked)
        s.pins = {b: np.array(p, dtype=np.float64) for b, p in snap.pins}
        s.orientations = {b: np.array(R, dtype=np.float64).reshape(3, 3) for b, R in snap.orientations}
        s.poles = {b: np.array(p, dtype=np.float64) for b, p in snap.poles}
        s.stiffness = dict(snap.stiffness)
        if snap.edit is not s.edit and snap.edit is not None:
            _show_edit(s, snap.edit)  # its results are cached: no solve
        s.playing = False
        s.needs_solve = False  # the pose is the one that went with this target

    def _undo_or_redo(self, redo: bool) -> None:
        if self._gesture is not None:  # Ctrl+Z in the middle of a drag: the drag so far is a step
            self.history.record(self._gesture, self._snapshot())
            self._gesture = None
        now = self._snapshot()
        snap = self.history.redo(now) if redo else self.history.undo(now)
        if snap is None:
            self.state.message = "nothing to redo" if redo else "nothing to undo"
            return
        self._restore(snap)
        self.state.message = ("redid" if redo else "undid") + " the last action"

    def _forget_history(self) -> None:
        """A file was loaded: a new history."""
        self.history.clear()
        self._gesture = None

    def _apply(self, intent: it.Intent) -> None:
        s = self.state
        match intent:
            case it.LoadSkeleton(path):
                self._load_skeleton(path)
            case it.LoadMotion(path):
                self._load_motion(path)
            case it.LoadFiles(paths):
                self._load_files(paths)
            case it.SetEffector(bone):
                self._set_effector(bone)
            case it.SetStart(bone):
                name = _canonical(s.skeleton, bone)
                valid = chain_start_bones(s.skeleton, s.end_bone)
                if name not in valid:
                    raise ChainError(
                        f"start bone {name!r} is not an ancestor of {s.end_bone!r}; "
                        f"valid start bones: {', '.join(valid)}"
                    )
                s.start_bone = name
                s.needs_solve = True
            case it.SetTarget(position):
                p = np.array(position, dtype=np.float64).reshape(3)
                if not np.all(np.isfinite(p)):
                    raise IKViewerError(f"target must be finite, got {p.tolist()}")
                s.target = p
                s.needs_solve = True
            case it.BeginDrag():
                s.playing = False
            case it.EndDrag() | it.BeginEdit() | it.EndEdit():
                pass  # undo steps: see _apply_recorded
            case it.RotateBone(bone, rotvec):
                self._rotate_bone(bone, np.array(rotvec, dtype=np.float64).reshape(3))
            case it.SetGizmo(mode):
                if mode not in GIZMOS:
                    raise SettingsError(f"gizmo must be one of {', '.join(GIZMOS)}, got {mode!r}")
                s.gizmo = mode
            case it.SetViewAngles(yaw, pitch):
                s.camera.look_from(yaw, pitch)
            case it.SetOrientationTarget(bone, on):
                b = s.skeleton.bone(bone)
                if on:
                    s.orientations[b.name] = np.array(s.frames.G_world_bone[b.index] @ b.C_world_axis)
                else:
                    s.orientations.pop(b.name, None)
                s.needs_solve = True
            case it.SetOrientation(bone, rotation):
                R = np.array(rotation, dtype=np.float64).reshape(3, 3)
                if not (np.all(np.isfinite(R)) and np.allclose(R @ R.T, np.eye(3), atol=1e-5)):
                    raise IKViewerError("an orientation target must be a rotation matrix")
                s.orientations[s.skeleton.bone(bone).name] = R
                s.needs_solve = True
            case it.SetPole(bone, position):
                name = s.skeleton.bone(bone).name
                if position is None:
                    s.poles.pop(name, None)
                else:
                    p = np.array(position, dtype=np.float64).reshape(3)
                    if not np.all(np.isfinite(p)):
                        raise IKViewerError(f"a pole must be finite, got {p.tolist()}")
                    s.poles[name] = p
                s.needs_solve = True
            case it.SetStiffness(bone, value):
                name = s.skeleton.bone(bone).name
                if value is None:
                    s.stiffness.pop(name, None)
                elif not (math.isfinite(value) and value > 0.0):
                    raise SettingsError(f"stiffness must be a number > 0, got {value}")
                else:
                    s.stiffness[name] = float(value)
                s.needs_solve = True
            case it.CleanFootSkate(blend, root, height, speed):
                self._change_edit(lambda e: e.add(CleanFeet(blend=blend, root=root, height=height, speed=speed)))
                report = s.edit_reports[-1]
                assert isinstance(report, CleanupReport)
                s.message = (
                    f"cleaned {report.contacts.n_spans} planted span(s): slide {report.slide_before_mm:.3g} -> "
                    f"{report.slide_after_mm:.3g} mm per planted frame, {report.changed_frames} frames changed"
                )
            case it.KeyCurrentPose():
                self._key_current_pose()
            case it.SetKeyWindow(frames):
                if not (isinstance(frames, int) and frames >= 0):
                    raise SettingsError(f"the key window must be a whole number of frames >= 0, got {frames!r}")
                s.key_window = frames
            case it.RemoveEdit(index):
                self._change_edit(lambda e: e.remove(index))
                s.message = f"removed edit {index + 1}"
            case it.ShowOriginal(on):
                s.show_original = on
            case it.SaveEdits():
                if s.edit is None:
                    raise IKViewerError("no motion is loaded: there are no edits to save")
                edits_file = saved_edits_path(s.motion_path)
                s.edit.save(edits_file, Path(s.motion_path or "").name)
                s.message = f"saved {len(s.edit.ops)} edit(s) to {edits_file.absolute()}"
                s.error = None
            case it.Undo():
                self._undo_or_redo(redo=False)
            case it.Redo():
                self._undo_or_redo(redo=True)
            case it.SetLock(bone, dof, locked):
                self._set_lock(bone, dof, locked)
                s.needs_solve = True
            case it.AddLocks(locks):
                s.locked = resolve_locks(s.skeleton, [*s.locked.items(), *locks])
                s.needs_solve = True
            case it.LockAll():
                s.locked = resolve_locks(s.skeleton, [(b.name, ()) for b in s.skeleton.bones if b.dofs])
                s.needs_solve = True
            case it.UnlockAll():
                s.locked = {}
                s.needs_solve = True  # what was held may now follow the target
            case it.SetSolver(settings):
                s.solver = settings
                s.needs_solve = True
            case it.SetSolveContinuously(on):
                s.solve_continuously = on
                s.needs_solve = on
            case it.StepSolver():
                self._solve(replace(s.solver, max_iterations=1), step=True)
            case it.Solve():
                self._solve(s.solver, fresh=True)
            case it.ResetPose():
                s.shown = s.base
                s.target = s.effector_position
                s.needs_solve = False
            case it.AddPin():
                s.pins[s.end_bone] = s.effector_position
                s.message = f"pinned {s.end_bone}"
            case it.RemovePin(bone):
                s.pins.pop(_canonical(s.skeleton, bone), None)
                s.needs_solve = True
            case it.ClearPins():
                s.pins.clear()
                s.needs_solve = True
            case it.SetPlaying(playing):
                s.playing = playing and s.motion is not None
            case it.TogglePlay():
                s.playing = (not s.playing) and s.motion is not None
            case it.SetFrame(index):
                self._show_frame(index, follow=True)
            case it.SetFps(fps):
                if not (0.0 < fps <= 10000.0):
                    raise SettingsError(f"fps must be in (0, 10000], got {fps}")
                s.fps = float(fps)
            case it.SetLoop(loop):
                s.loop = loop
            case it.SetFollow(on):
                s.follow = on
            case it.SavePose(path):
                self._save(path, s.pose, "pose")
            case it.SaveMotion(path):
                if s.motion is None:
                    raise IKViewerError("no motion is loaded: load an AMC (or a BVH file) first")
                self._save(path, s.motion, "motion")
            case it.Screenshot(path):
                if not path:
                    raise IKViewerError("give a file name for the screenshot")
                s.pending_screenshot = path
            case it.ScreenshotSaved(path):
                s.pending_screenshot = None
                s.message = f"saved screenshot to {Path(path).absolute()}"
            case it.ScreenshotFailed(_, message):
                s.pending_screenshot = None
                s.error = message
            case it.FrameTimed(ms):
                s.frame_ms.append(float(ms))
            case it.ShowAxes(on):
                s.show_axes = on
            case it.Orbit(dx, dy):
                s.camera.orbit(dx, dy)
            case it.Pan(dx, dy):
                s.camera.pan(dx, dy, self.viewport)
            case it.Zoom(steps):
                s.camera.zoom(steps)
            case it.FrameAll(home):
                frame_camera(s, self.viewport, home)
            case it.ResetCamera():
                s.camera.reset()
            case it.ToggleHelp():
                s.show_help = not s.show_help
            case it.ShowHelp(on):
                s.show_help = on
            case it.DismissError():
                s.error = None
            case it.Quit():
                s.quit_requested = True
            case _:
                raise IKViewerError(f"unknown request {intent!r}")

    # -- files ------------------------------------------------------------------
    def _save(self, path: str, what: Motion | Pose, noun: str) -> None:
        """Write a pose or the motion as AMC or BVH by the extension (``write_motion``)."""
        path = os.path.expanduser(path.strip())
        if not path:
            raise IKViewerError(f"give a file name (.amc or .bvh) to save the {noun} to")
        write_motion(path, self.state.skeleton, what)
        self.state.message = f"saved {noun} to {Path(path).absolute()}"
        self.state.error = None

    def remember(self, inputs: Inputs) -> None:
        """Add files loaded outside the panel (the command line's) to the recent files."""
        if inputs.is_bvh:
            self._remember("bvh", inputs.skeleton_path)
            return
        self._remember("asf", inputs.skeleton_path)
        if inputs.motion_path:
            self._remember("amc", inputs.motion_path)

    def _remember(self, kind: str, path: str) -> None:
        self.state.recent = remembered(self.state.recent, kind, path)
        if self.recent_file is not None:
            problem = save_recent(self.recent_file, self.state.recent)
            if problem:
                self.state.message = problem

    def _load_skeleton(self, path: str) -> None:
        """An ASF (the motion goes) or a BVH file (its skeleton and motion)."""
        path = os.path.expanduser(path.strip())
        if not path:
            raise IKViewerError("give the path of an ASF or BVH file")
        with warnings.catch_warnings(record=True) as caught:  # a BVH file's position rule, its other ROOTs
            warnings.simplefilter("always")
            loaded = load_inputs(path, None)  # raises ParseError / OSError: the old state stays
        said = [str(w.message) for w in caught] + ([loaded.warning] if loaded.warning else [])
        what = f"{len(loaded.skeleton.bones)} bones"
        if loaded.motion is not None:
            what += f", {len(loaded.motion)} frames"
        old = self.state
        new = build_state(
            loaded.skeleton,
            path,
            loaded.motion,
            loaded.motion_path,
            viewport=self.viewport,
            warnings=said,
            loaded=f"loaded {Path(path).absolute()}: {what}",
        )
        new.solver, new.solve_continuously = old.solver, old.solve_continuously
        new.show_axes, new.recent, new.loop = old.show_axes, old.recent, old.loop
        new.follow, new.show_help = old.follow, old.show_help
        new.frame_ms = old.frame_ms
        self.state = new
        self._forget_history()
        self._remember("bvh" if loaded.is_bvh else "asf", path)

    def _load_motion(self, path: str) -> None:
        """An AMC for the skeleton shown (a BVH file brings its own skeleton)."""
        path = os.path.expanduser(path.strip())
        if not path:
            raise IKViewerError("give the path of an AMC file")
        if is_bvh_path(path):
            self._load_skeleton(path)
            return
        s = self.state
        if is_bvh_path(s.skeleton_path):
            raise IKViewerError(f"{path}: the skeleton shown is a BVH file's; an AMC needs its ASF")
        motion = load_amc(path, s.skeleton)
        if len(motion) == 0:
            raise IKViewerError(f"{path}: the motion has no frames")
        edit, reopened, warning = open_edit(s.skeleton, motion, path, s.fps)
        s.motion_path = path
        _show_edit(s, edit)
        self._forget_history()
        s.playing = False
        s.play_clock = 0.0
        self._show_frame(0)
        if not skeleton_in_view(s, self.viewport):  # a motion elsewhere in the world (nctu_hw3/IK.amc)
            frame_camera(s, self.viewport, home=True)  # the start-up view of these files
        s.error = None
        s.warnings = (warning,) if warning else ()
        loaded = f"loaded {Path(path).absolute()}: {len(motion)} frames" + (f"; {reopened}" if reopened else "")
        s.message = status_message(s.warnings, loaded)
        self._remember("amc", path)

    def _load_files(self, paths: Sequence[str]) -> None:
        """Dropped files: a BVH file, or an ASF and (or) an AMC (the last of each kind)."""
        by_kind: dict[str, list[str]] = {}
        for p in paths:
            by_kind.setdefault(Path(p).suffix.lower(), []).append(p)
        other = [p for k, ps in by_kind.items() if k not in (".asf", ".amc", ".bvh") for p in ps]
        if other:
            raise IKViewerError(f"not an .asf, .amc or .bvh file: {', '.join(other)}")
        bvh, asf, amc = (by_kind.get(k, []) for k in (".bvh", ".asf", ".amc"))
        if bvh and (asf or amc):
            raise IKViewerError("drop a .bvh file alone, or an .asf with its .amc")
        for p in (bvh or asf)[-1:]:
            self._load_skeleton(p)
        for p in amc[-1:]:
            self._load_motion(p)

    # -- locks ----------------------------------------------------------------------
    def _set_lock(self, bone: str, dof: str, locked: bool) -> None:
        s = self.state
        ((name, dofs),) = resolve_locks(s.skeleton, [(bone, (dof,))]).items()  # checks and spells the names
        kept = s.locked.get(name, frozenset())
        now = kept | dofs if locked else kept - dofs
        others = {b: d for b, d in s.locked.items() if b != name}
        s.locked = resolve_locks(s.skeleton, {**others, name: now} if now else others)  # no empty sets

    # -- chain ----------------------------------------------------------------------
    def _set_effector(self, bone: str) -> None:
        s = self.state
        name = _canonical(s.skeleton, bone)
        s.end_bone = name
        if s.start_bone not in chain_start_bones(s.skeleton, name):
            s.start_bone = default_start(s.skeleton, name)
        s.target = s.effector_position
        s.needs_solve = False

    # -- motion edits ---------------------------------------------------------------
    def _change_edit(self, change: Callable[[MotionEdit], MotionEdit]) -> None:
        """Apply a change to the motion's edits; the frame shown is the same frame of the new motion."""
        s = self.state
        if s.edit is None:
            raise IKViewerError("no motion is loaded: load an AMC (or a BVH file) first")
        s.playing = False
        _show_edit(s, change(s.edit))  # raises before anything changes: the state stays
        self._show_frame(s.frame_index)

    def _key_current_pose(self) -> None:
        """A key at the frame shown, from what the user posed: the effector's target and the moved pins."""
        s = self.state
        if s.motion is None:
            raise IKViewerError("no motion is loaded: a key goes on a frame of a motion")
        problem = solve_problem(s)
        frame = int(s.motion.frame_numbers[s.frame_index])
        key = KeyPose.make(
            frame,
            problem.targets,
            start=problem.start,
            locked=problem.locked,
            window=(s.key_window, s.key_window),
        )
        self._change_edit(lambda e: e.add(key))
        result = s.edit_reports[-1]
        assert isinstance(result, KeyResult)
        numbers = s.motion.frame_numbers
        first, last = int(numbers[result.first]), int(numbers[result.last])
        s.message = f"keyed frame #{frame} (error {result.ik.error:.3g}): frames #{first}..#{last} changed"

    def _rotate_bone(self, bone: str, rotvec_world: NDArray[np.float64]) -> None:
        """FK posing: turn the bone's free rotation DOFs (least squares over their world axes), within limits.

        The target follows the effector (nothing pulls the pose back), pins stay where they are.
        """
        s = self.state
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

    def _show_frame(self, index: int, follow: bool = False) -> None:
        """Show a motion frame; with ``follow`` (and ``state.follow``) the camera moves with the root."""
        s = self.state
        if s.motion is None:
            raise IKViewerError("no motion loaded")
        n = len(s.motion)
        root_before = s.frames.start_world[0].copy()
        s.frame_index = int(np.clip(index, 0, n - 1))
        s.shown = s.base = PoseFrames.of(s.skeleton, s.motion[s.frame_index])
        s.target = s.effector_position
        s.needs_solve = False
        if follow and s.follow:
            step = (s.frames.start_world[0] - root_before) * s.scale
            step[1] = 0.0  # horizontally: the ground stays put in the view
            s.camera.center = s.camera.center + step

    def solve_targets(self) -> tuple[dict[str, NDArray[np.float64]], str]:
        """The solver's targets (the effector's and the pins the chain moves) and its start bone."""
        problem = solve_problem(self.state)
        return problem.targets, problem.start

    def _refresh_status(self) -> None:
        """Replace the status with the error measured now if the problem or the pose changed since it was made."""
        s = self.state
        key = problem_key(s)
        if s.status.problem == key and s.status.pose is s.shown:
            return
        err = goal_error(s)
        ok = err < s.solver.epsilon
        s.status = SolveStatus(ok, 0, err, "converged" if ok else "not solved", (err,), key, s.shown)

    def _solve(self, settings: IKSettings, *, step: bool = False, fresh: bool = False) -> None:
        """Solver iterations from the current pose (warm start), added to the status of the current problem.

        Args:
            settings: The settings of this run (Step: one iteration).
            step: A Step: a run that did not finish reports ``"stepped"``.
            fresh: Start the status over from the pose shown (Solve).
        """
        s = self.state
        self._refresh_status()
        before = s.status
        if fresh:
            before = SolveStatus(history=before.history[-1:], problem=before.problem)
        problem = solve_problem(s)
        result = solve_ik(
            s.skeleton,
            s.pose,
            problem.targets,
            orientations=problem.orientations or None,
            poles=problem.poles or None,
            stiffness=problem.stiffness or None,
            start=problem.start,
            locked=problem.locked,
            settings=settings,
        )
        s.shown = PoseFrames.of(s.skeleton, result.pose)
        reason = "stepped" if step and result.reason == "max_iterations" else result.reason
        s.status = SolveStatus(
            converged=result.converged,
            iterations=before.iterations + result.iterations,
            error=float(result.error),
            reason=reason,
            history=before.history + tuple(map(float, result.history)),
            problem=before.problem,
            pose=s.shown,
        )
        # Only an exhausted budget is worth another run next frame.
        s.needs_solve = result.reason == "max_iterations"

    # -- per frame ------------------------------------------------------------------
    def tick(self, dt: float) -> None:
        """Advance playback and solve when something changed; ``dt`` in seconds."""
        s = self.state
        try:
            if s.playing and s.motion is not None:
                self._advance(dt)
            elif s.needs_solve and s.solve_continuously:
                self._solve(s.solver)
        except IKViewerError as e:
            s.error = str(e)
            s.needs_solve = False
        except Exception as e:
            s.error = f"{type(e).__name__}: {e}"
            s.needs_solve = False
        finally:
            self._refresh_status()

    def _advance(self, dt: float) -> None:
        s = self.state
        assert s.motion is not None
        n = len(s.motion)
        s.play_clock += dt * s.fps
        steps = int(s.play_clock)
        if steps <= 0:
            return
        s.play_clock -= steps
        index = s.frame_index + steps
        if index >= n:
            if s.loop:
                index %= n
            else:
                index, s.playing = n - 1, False
        self._show_frame(index, follow=True)
