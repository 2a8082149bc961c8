"""The viewer's state: one mutable object that the controller owns.

The renderer, the panel, the window and the offscreen renderer only read it;
every change goes through :class:`~ik_viewer.viewer.controller.Controller`,
which the others send intents. Positions are world, file
units; ``scale`` converts them to display metres for drawing.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Hashable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ik_viewer.edit import CleanupReport, Contacts, KeyResult, MotionEdit
from ik_viewer.edit.retarget import BoneMap, RetargetReport
from ik_viewer.formats.start import Locks
from ik_viewer.ik import IKSettings
from ik_viewer.model.fk import BoneFrames, bone_frames, rest_height
from ik_viewer.model.humanoid import metres_per_unit
from ik_viewer.model.skeleton import DEFAULT_FPS, Motion, Pose, Skeleton

from .camera import OrbitCamera
from .character import Character
from .intents import CleanFootSkate, Intent


@dataclass(frozen=True)
class SolveStatus:
    """The solver's record of the current problem, as the panel shows it.

    It always describes the pose shown and the current target: when either, the
    pins, the locks, the chain or the settings change, the controller replaces it
    with the error measured as it is (no iterations yet). Step adds one
    iteration to it; Solve starts a new run from the pose shown; continuous
    solving goes on adding to it while the problem stays the same.

    Attributes:
        converged: Every target of the solve within epsilon (shown as "Stable").
        iterations: Iterations run on this problem so far (since the last Solve).
        error: Largest distance of an effector (or a pin the chain moves) from its
            target, file units.
        reason: The solver's stop reason; ``"stepped"`` after a Step that did not
            finish; ``"not solved"`` (or ``"converged"``) before any iteration.
        history: The error at the start, then the lowest error reached after each
            iteration (``IKResult.history`` of each run, joined), so
            ``len(history) == iterations + 1``; file units.
        problem: What the record is about (chain, target, pins, locks, settings);
            the controller compares it to tell a new problem.
        pose: The pose the record ends at; another pose shown means a new problem.
    """

    converged: bool = True
    iterations: int = 0
    error: float = 0.0
    reason: str = "not run"
    history: tuple[float, ...] = ()
    problem: Hashable = field(default=None, compare=False, repr=False)
    pose: PoseFrames | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class PoseFrames:
    """A pose and its bone frames, computed once, when the controller sets the pose.

    Attributes:
        pose: The pose.
        frames: Its :func:`~ik_viewer.model.fk.bone_frames` (world, file units).
    """

    pose: Pose
    frames: BoneFrames

    @classmethod
    def of(cls, skeleton: Skeleton, pose: Pose) -> PoseFrames:
        """``pose`` with its frames on ``skeleton``."""
        return cls(pose, bone_frames(skeleton, pose.values))


NO_BONE = "(none)"
"""The retarget map table's entry of a target bone that follows no source bone."""


@dataclass(frozen=True, eq=False)
class RetargetSession:
    """Retarget mode: the source kept beside the target shown (the state's skeleton and motion).

    Attributes:
        source: The state before the first retarget (its skeleton, motion, edits, chain), given
            back by Back to source; only the controller reads it.
        source_skeleton, source_motion: The retarget's source (the motion as shown then, its edits applied).
        target_path: The target's skeleton file.
        bone_map: The map the retarget ran with (``(source bone, target bone)`` pairs).
        report: What that retarget did (scale, feet slide, angles).
        feet, hands: The retarget's options (``retarget(..., feet=, hands=)``).
        offset_m: ``(3,)`` where the source is drawn: display metres added to its own metres,
            sideways of its walk by about a body width, its ground on the target's.
        source_scale: Metres per source file unit.
        angles_deg: ``{target bone: p95 segment angle, degrees}`` for every mapped row (the report's,
            and those it leaves out: a zero-length segment measured along its first child's).
    """

    source: ViewerState
    source_skeleton: Skeleton
    source_motion: Motion
    target_path: str
    bone_map: BoneMap
    report: RetargetReport
    feet: bool
    hands: bool
    offset_m: NDArray[np.float64]
    source_scale: float
    angles_deg: dict[str, float] = field(default_factory=dict)

    def rows(self, target: Skeleton) -> list[tuple[str, str | None]]:
        """The map table: ``(target bone, source bone or None)`` for each target bone with DOFs but the
        root (which follows the source's root), in the skeleton's order."""
        by_target = {target.find(t): s for s, t in self.bone_map.pairs}
        return [(b.name, by_target.get(b.index)) for b in target.bones[1:] if b.dofs and not b.helper]


GIZMOS = ("none", "move", "rotate")
"""The scene gizmo's modes (see :attr:`ViewerState.gizmo`)."""


@dataclass
class ViewerState:
    """Everything the window shows; only the controller writes it.

    Attributes:
        skeleton, skeleton_path: The loaded skeleton and its file.
        motion, motion_path: The loaded motion (or ``None``) and its file.
        shown: The current pose and its frames (read them as ``pose`` and ``frames``).
        base: What Reset pose returns to: the motion frame or the rest pose.
        end_bone, start_bone: The chain (names as written in the file).
        target: The effector's target, world, file units, shape (3,).
        scale: Display metres per file unit.
        ground_y: Height of the ground grid, file units.
        camera: The orbit camera (display metres).
        height_m: Height of the rest pose in metres (sizes the markers).
        locked: ``{bone: frozenset of DOFs}`` (:func:`~ik_viewer.formats.inputs.resolve_locks`):
            every locked DOF listed, a bone has a key only while some DOF is
            locked; passed to the solver as it is.
        pins: ``{bone: position}``, extra targets held where they were pinned.
        solver: The solver settings the panel edits (validated on construction).
        solve_continuously: Solve in every frame in which something changed.
        status: The solver's record of the current problem (always about the pose shown and the target).
        needs_solve: Something changed since the last solve.
        playing, frame_index, fps, loop: Motion playback (``frame_index`` is 0-based).
        play_clock: Fraction of a motion frame played but not shown yet.
        follow: The camera follows the root horizontally when the motion frame
            changes (playback, the frame slider), so a walk stays in view.
        show_axes: Draw the local joint axes.
        character: A glTF character's meshes (:class:`~ik_viewer.viewer.character.Character`), or None.
        show_mesh: Draw the character's meshes (when there is one), posed as the skeleton is.
        show_bones: Draw the bones and joints (over the mesh: they stay visible through it).
        show_help: Show the list of mouse actions and keys over the scene.
        error, message: What the panel shows at the top (an error wins).
        warnings: What opening the files warned about (a BVH file without frames, saved
            edits that were not reopened); the message shows them, ``render`` prints them.
        recent: Recently loaded files, ``(kind, path)``, newest first.
        pending_screenshot: The window saves the next frame there, then reports.
        quit_requested: The window closes after this frame.
        frame_ms: Recent frame times in milliseconds, as the window reports them.
        undo_depth, redo_depth: Steps that Undo and Redo can take (the controller's history).
        gizmo: The scene gizmo: ``"none"``, ``"move"`` (the target) or ``"rotate"`` (the effector bone).
        edit: The motion's edits (:class:`~ik_viewer.edit.MotionEdit`: the original and its
            operations); ``motion`` is always ``edit.apply()``. None without a motion.
        edit_reports: One report per operation of ``edit`` (cleanup figures, key results).
        contacts: The planted spans the timeline shows (None when the skeleton has no foot points).
        show_original: Draw the unedited pose of the frame as a translucent ghost.
        key_window: Frames before and after a new key that its change reaches.
        orientations: Orientation targets, ``{bone: (3, 3)}`` world rotation of the bone's frame ``G_b·C_b``.
        poles: Pole targets, ``{bone: (3,)}`` world, file units: the joint at the bone's start bends towards it.
        stiffness: The user's stiffness per bone (the skeleton's defaults for the others).
        saved_edit: ``edit`` as it was last opened or saved (Save edits, Save motion): ``edit`` is
            unsaved while it is another object with operations (:attr:`unsaved`).
        unsaved_prompt: A load or a quit waiting for the answer to "save, discard or cancel"
            (asked when it would drop unsaved edits), or None.
        foot_points: The bones whose end points are the foot points of the cleanup and the
            timeline (None: the skeleton's defaults, :func:`~ik_viewer.edit.contacts.default_points`).
        retarget: Retarget mode (:class:`RetargetSession`: the source drawn beside, the map), or None.
            The retargeted motion is unsaved until Save motion writes it.
        cleanup: The settings the next Clean foot skate uses: this file's (saved in its edits
            file with Save edits, reopened with it), the defaults for a new file.
    """

    skeleton: Skeleton
    skeleton_path: str
    shown: PoseFrames
    base: PoseFrames
    end_bone: str
    start_bone: str
    target: NDArray[np.float64]
    scale: float
    ground_y: float
    camera: OrbitCamera
    height_m: float = 1.75
    motion: Motion | None = None
    motion_path: str | None = None
    locked: Locks = field(default_factory=dict)
    pins: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    solver: IKSettings = field(default_factory=IKSettings)
    solve_continuously: bool = True
    status: SolveStatus = field(default_factory=SolveStatus)
    needs_solve: bool = False
    playing: bool = False
    frame_index: int = 0
    fps: float = DEFAULT_FPS
    loop: bool = True
    play_clock: float = 0.0
    follow: bool = True
    show_axes: bool = False
    character: Character | None = None
    show_mesh: bool = True
    show_bones: bool = True
    show_help: bool = False
    error: str | None = None
    message: str | None = None
    warnings: tuple[str, ...] = ()
    recent: list[tuple[str, str]] = field(default_factory=list)
    pending_screenshot: str | None = None
    quit_requested: bool = False
    frame_ms: deque[float] = field(default_factory=lambda: deque(maxlen=240))
    undo_depth: int = 0
    redo_depth: int = 0
    gizmo: str = "none"
    edit: MotionEdit | None = None
    edit_reports: tuple[CleanupReport | KeyResult, ...] = ()
    contacts: Contacts | None = None
    show_original: bool = False
    key_window: int = 30
    orientations: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    poles: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    stiffness: dict[str, float] = field(default_factory=dict)
    saved_edit: MotionEdit | None = None
    unsaved_prompt: Intent | None = None
    foot_points: tuple[str, ...] | None = None
    retarget: RetargetSession | None = None
    cleanup: CleanFootSkate = field(default_factory=CleanFootSkate)

    @property
    def unsaved(self) -> bool:
        """The edits changed since they were opened or saved (undoing back to that is saved again);
        a retargeted motion is unsaved until it is saved."""
        if self.edit is None or self.edit is self.saved_edit:
            return False
        if self.retarget is not None:
            return True
        return bool(self.edit.ops) or bool(self.saved_edit is not None and self.saved_edit.ops)

    @property
    def pose(self) -> Pose:
        """The current pose."""
        return self.shown.pose

    @property
    def frames(self) -> BoneFrames:
        """Bone frames of the current pose."""
        return self.shown.frames

    @property
    def effector_position(self) -> NDArray[np.float64]:
        """End point of the effector bone, world, file units."""
        return np.array(self.frames.end_world[self.skeleton.index(self.end_bone)])

    def is_locked(self, bone: str, dof: str) -> bool:
        """True when that DOF of that bone is locked."""
        return dof in self.locked.get(bone, ())

    @property
    def fps_measured(self) -> float:
        """Frames per second over the recent frames (0 before any)."""
        if not self.frame_ms:
            return 0.0
        mean = sum(self.frame_ms) / len(self.frame_ms)
        return 1000.0 / mean if mean > 0 else 0.0


def display_scale(skeleton: Skeleton, frames: BoneFrames) -> tuple[float, float, float]:
    """``(metres per file unit, ground height in file units, rest height in metres)``.

    The scale is :func:`~ik_viewer.model.humanoid.metres_per_unit` (from the legs); the ground
    lies under the lowest joint of ``frames`` (the first pose shown).
    """
    height = rest_height(skeleton)
    ground = float(min(frames.start_world[:, 1].min(), frames.end_world[:, 1].min()))
    scale = metres_per_unit(skeleton)
    return scale, ground, max(height * scale, 0.01)
