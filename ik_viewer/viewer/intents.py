"""What the panel, the keyboard, the mouse and the window ask for or report: small frozen values.

The panel and the input handler *return* intents, the window reports what it
did (a frame was timed, a screenshot was saved) as intents, and the command
line's start-up options are intents too; only the
:class:`~ik_viewer.viewer.controller.Controller` changes the state. That keeps
every user action testable without a window.

Each intent is a small frozen dataclass of its own (so that the controller's
areas match them by type); the `duplicates` tool pairs runs of them by their
shape alone.
"""

from __future__ import annotations

from dataclasses import dataclass

from ik_viewer.formats.inputs import LockSpec
from ik_viewer.ik import IKSettings


@dataclass(frozen=True)
class LoadSkeleton:
    """Open an ASF file (the motion is dropped: it belongs to the old skeleton), or a BVH file
    (its skeleton and motion)."""

    path: str


@dataclass(frozen=True)
class LoadMotion:
    """Open an AMC file for the current skeleton (a BVH file: as :class:`LoadSkeleton`)."""

    path: str


@dataclass(frozen=True)
class LoadFiles:
    """Files dropped on the window: ASF files first, then AMC files."""

    paths: tuple[str, ...]


@dataclass(frozen=True)
class SetEffector:
    """Make a bone the effector (the target jumps to its end point)."""

    bone: str


@dataclass(frozen=True)
class SetStart:
    """Choose the last movable bone of the chain."""

    bone: str


@dataclass(frozen=True)
class SetTarget:
    """Move the target; world, file units."""

    position: tuple[float, float, float]


@dataclass(frozen=True)
class BeginDrag:
    """The user pressed on the target (playback pauses; each :class:`SetTarget` then solves).

    The whole drag, to :class:`EndDrag`, is one undo step."""


@dataclass(frozen=True)
class EndDrag:
    """The target was released: the drag becomes one undo step (if it changed anything)."""


@dataclass(frozen=True)
class RotateBone:
    """Turn a bone by ``rotvec_world`` (axis times angle, radians, world axes), as far as its free
    DOFs can (least squares over their axes) and within its limits: FK posing with the gizmo."""

    bone: str
    rotvec_world: tuple[float, float, float]


@dataclass(frozen=True)
class SetGizmo:
    """Which gizmo shows in the scene: ``"none"``, ``"move"`` (the target) or ``"rotate"`` (the effector bone)."""

    mode: str


@dataclass(frozen=True)
class SetViewAngles:
    """Point the camera from this direction (the view cube): yaw about +Y and pitch, radians."""

    yaw: float
    pitch: float


@dataclass(frozen=True)
class SetOrientationTarget:
    """Give the effector ``bone`` an orientation target (its frame ``G_b·C_b`` as it is now), or remove it."""

    bone: str
    on: bool


@dataclass(frozen=True)
class SetOrientation:
    """The orientation target of ``bone``: a world rotation, 9 floats row-major (the rotate gizmo)."""

    bone: str
    rotation_world: tuple[float, ...]


@dataclass(frozen=True)
class SetPole:
    """A pole target for the joint at ``bone``'s start (an elbow, a knee), world, file units; None removes it."""

    bone: str
    position: tuple[float, float, float] | None


@dataclass(frozen=True)
class SetStiffness:
    """The stiffness of ``bone``'s DOFs (1: as free as any, larger: moves less); None: the skeleton's default."""

    bone: str
    value: float | None


@dataclass(frozen=True)
class CleanFootSkate:
    """Add a foot-skate cleanup to the motion's edits (:class:`ik_viewer.edit.CleanFeet`)."""

    blend: float = 0.1
    root: bool = True
    height: float = 0.05
    speed: float = 0.5


@dataclass(frozen=True)
class KeyCurrentPose:
    """Key the pose shown at the frame shown: its IK targets (the effector's, moved pins), faded
    over ``state.key_window`` frames before and after."""


@dataclass(frozen=True)
class SetKeyWindow:
    """How many frames before and after a new key its change reaches."""

    frames: int


@dataclass(frozen=True)
class RemoveEdit:
    """Remove the motion edit at ``index`` (the others are applied again, in order)."""

    index: int


@dataclass(frozen=True)
class ShowOriginal:
    """Draw the unedited pose as a translucent ghost."""

    on: bool


@dataclass(frozen=True)
class SaveEdits:
    """Write the edits beside the motion (``walk.amc`` -> ``walk.edits.json``), to reopen them later."""


@dataclass(frozen=True)
class BeginEdit:
    """A panel widget that sends intents while held (the frame slider) was pressed: until
    :class:`EndEdit`, everything it sends is one undo step."""


@dataclass(frozen=True)
class EndEdit:
    """The widget of :class:`BeginEdit` was released."""


@dataclass(frozen=True)
class Undo:
    """Give back the pose, target, chain, locks, pins and frame before the last user action."""


@dataclass(frozen=True)
class Redo:
    """Give back what the last :class:`Undo` undid."""


@dataclass(frozen=True)
class SetLock:
    """Lock (``locked=True``) or free one DOF of one bone."""

    bone: str
    dof: str
    locked: bool


@dataclass(frozen=True)
class AddLocks:
    """Lock these DOFs as well (``--lock``): ``((bone, (dof, ...)), ...)``; no DOFs locks the whole bone."""

    locks: tuple[LockSpec, ...]


@dataclass(frozen=True)
class LockAll:
    """Lock every DOF of every bone."""


@dataclass(frozen=True)
class UnlockAll:
    """Free every DOF."""


@dataclass(frozen=True)
class SetSolver:
    """Use these solver settings (valid by construction: :class:`IKSettings` checks itself)."""

    settings: IKSettings


@dataclass(frozen=True)
class SetSolveContinuously:
    """Solve every frame in which something changed."""

    on: bool


@dataclass(frozen=True)
class StepSolver:
    """Run one solver iteration."""


@dataclass(frozen=True)
class Solve:
    """Run the solver to convergence (or its iteration budget)."""


@dataclass(frozen=True)
class ResetPose:
    """Back to the motion frame (or the rest pose); the target returns to the effector."""


@dataclass(frozen=True)
class AddPin:
    """Pin the current effector at its current position."""


@dataclass(frozen=True)
class RemovePin:
    """Remove the pin on a bone."""

    bone: str


@dataclass(frozen=True)
class ClearPins:
    """Remove every pin."""


@dataclass(frozen=True)
class SetPlaying:
    """Play or pause the motion."""

    playing: bool


@dataclass(frozen=True)
class TogglePlay:
    """Play when paused, pause when playing."""


@dataclass(frozen=True)
class SetFrame:
    """Show the motion frame with this 0-based index."""

    index: int


@dataclass(frozen=True)
class SetFps:
    """Playback speed in frames per second."""

    fps: float


@dataclass(frozen=True)
class SetLoop:
    """Loop the motion at its end."""

    loop: bool


@dataclass(frozen=True)
class SetFollow:
    """Let the camera follow the root (horizontally) when the motion frame changes."""

    on: bool


@dataclass(frozen=True)
class SavePose:
    """Write the current pose as a one-frame AMC or BVH (by the extension)."""

    path: str


@dataclass(frozen=True)
class SaveMotion:
    """Write the whole motion as AMC (frame numbers kept) or BVH (by the extension)."""

    path: str


@dataclass(frozen=True)
class Screenshot:
    """Write the next drawn frame as a PNG (done by the window, which owns GL)."""

    path: str


@dataclass(frozen=True)
class ScreenshotSaved:
    """The window wrote the requested screenshot."""

    path: str


@dataclass(frozen=True)
class ScreenshotFailed:
    """The window could not write the requested screenshot; ``message`` says why."""

    path: str
    message: str


@dataclass(frozen=True)
class FrameTimed:
    """The window drew a frame in ``ms`` milliseconds."""

    ms: float


@dataclass(frozen=True)
class ShowAxes:
    """Draw the local joint axes."""

    on: bool


@dataclass(frozen=True)
class Orbit:
    """Turn the camera by a mouse motion in pixels."""

    dx: float
    dy: float


@dataclass(frozen=True)
class Pan:
    """Slide the camera by a mouse motion in pixels."""

    dx: float
    dy: float


@dataclass(frozen=True)
class Zoom:
    """Scroll-wheel steps: positive moves closer."""

    steps: float


@dataclass(frozen=True)
class FrameAll:
    """Aim the camera at the whole skeleton (``home``: and make that the view Home returns to)."""

    home: bool = False


@dataclass(frozen=True)
class ResetCamera:
    """Back to the start-up view (the one framed when the files were loaded), exactly."""


@dataclass(frozen=True)
class ToggleHelp:
    """Show the list of mouse actions and keys, or hide it (F1, ?)."""


@dataclass(frozen=True)
class ShowHelp:
    """Show (``on``) or hide the list of mouse actions and keys."""

    on: bool


@dataclass(frozen=True)
class DismissError:
    """Hide the error shown in the panel."""


@dataclass(frozen=True)
class Quit:
    """Close the viewer (asking first when that would drop unsaved edits)."""


UNSAVED_ANSWERS = ("save", "discard", "cancel")
"""The answers to "the edits are unsaved" before a load or a quit."""


@dataclass(frozen=True)
class AnswerUnsaved:
    """The answer to the unsaved-edits prompt: ``"save"`` the edits, then go on; ``"discard"``
    them and go on; ``"cancel"`` the load or the quit."""

    choice: str


@dataclass(frozen=True)
class SetFootPoints:
    """The bones whose end points are the foot points of the cleanup and the timeline
    (None: the skeleton's defaults)."""

    bones: tuple[str, ...] | None


@dataclass(frozen=True)
class RetargetTo:
    """Put the motion shown on another character: ``path`` is the target's skeleton (an ASF, or a
    BVH file, whose own motion is not used). The target and the retargeted motion become the
    skeleton and motion shown; the source is kept beside them. In retarget mode the source stays
    the one first retargeted."""

    path: str


@dataclass(frozen=True)
class SetRetargetBone:
    """Which source bone the ``target`` bone's segment follows (None: none); the retarget runs again."""

    target: str
    source: str | None


@dataclass(frozen=True)
class SetRetargetOptions:
    """The retarget's options (as ``ik-viewer retarget``'s ``--no-feet`` and ``--hands``); it runs again."""

    feet: bool = True
    hands: bool = False


@dataclass(frozen=True)
class LoadBoneMap:
    """Read a bone map file (``{"map": {source: target}}``) and retarget with it."""

    path: str


@dataclass(frozen=True)
class SaveBoneMap:
    """Write the retarget's bone map to a JSON file."""

    path: str


@dataclass(frozen=True)
class LeaveRetarget:
    """Back to the source: the skeleton, motion and edits shown before the retarget."""


Intent = (
    LoadSkeleton
    | LoadMotion
    | LoadFiles
    | SetEffector
    | SetStart
    | SetTarget
    | BeginDrag
    | EndDrag
    | RotateBone
    | SetGizmo
    | SetViewAngles
    | SetOrientationTarget
    | SetOrientation
    | SetPole
    | SetStiffness
    | CleanFootSkate
    | KeyCurrentPose
    | SetKeyWindow
    | RemoveEdit
    | ShowOriginal
    | SaveEdits
    | BeginEdit
    | EndEdit
    | Undo
    | Redo
    | SetLock
    | AddLocks
    | LockAll
    | UnlockAll
    | SetSolver
    | SetSolveContinuously
    | StepSolver
    | Solve
    | ResetPose
    | AddPin
    | RemovePin
    | ClearPins
    | SetPlaying
    | TogglePlay
    | SetFrame
    | SetFps
    | SetLoop
    | SetFollow
    | SavePose
    | SaveMotion
    | Screenshot
    | ScreenshotSaved
    | ScreenshotFailed
    | FrameTimed
    | ShowAxes
    | Orbit
    | Pan
    | Zoom
    | FrameAll
    | ResetCamera
    | ToggleHelp
    | ShowHelp
    | DismissError
    | Quit
    | AnswerUnsaved
    | SetFootPoints
    | RetargetTo
    | SetRetargetBone
    | SetRetargetOptions
    | LoadBoneMap
    | SaveBoneMap
    | LeaveRetarget
)
