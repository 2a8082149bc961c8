"""What the panel, the keyboard, the mouse and the window ask for or report: small frozen values.

The panel and the input handler *return* intents, the window reports what it
did (a frame was timed, a screenshot was saved) as intents, and the command
line's start-up options are intents too; only the
:class:`~ik_viewer.viewer.controller.Controller` changes the state. That keeps
every user action testable without a window.

Each intent is a small frozen dataclass of its own, so that the controller's
areas match them by type.

One module per area of the controller (:mod:`ik_viewer.viewer.controller`): files, posing,
constraints, solving, playback, edits, view, retarget, undo; every
intent is imported from here (``from ik_viewer.viewer import intents as it``, ``it.SetTarget``).
"""

from __future__ import annotations

from .constraints import (
    AddLocks,
    LockAll,
    SetLock,
    SetOrientation,
    SetOrientationTarget,
    SetPole,
    SetStiffness,
    UnlockAll,
)
from .edits import (
    CLEANUP_RANGES,
    CleanFootSkate,
    KeyCurrentPose,
    RemoveEdit,
    SaveEdits,
    SetCleanupSettings,
    SetFootPoints,
    SetKeyWindow,
    ShowOriginal,
)
from .files import (
    UNSAVED_ANSWERS,
    AnswerUnsaved,
    LoadFiles,
    LoadMotion,
    LoadSkeleton,
    Quit,
    SaveMotion,
    SavePose,
    Screenshot,
    ScreenshotFailed,
    ScreenshotSaved,
)
from .playback import JumpToEnd, JumpToKey, SetFollow, SetFps, SetFrame, SetLoop, SetPlaying, StepFrame, TogglePlay
from .posing import AddPin, ClearPins, RemovePin, ResetPose, RotateBone, SetEffector, SetStart, SetTarget
from .retarget import LeaveRetarget, LoadBoneMap, RetargetTo, SaveBoneMap, SetRetargetBone, SetRetargetOptions
from .solving import SetSolveContinuously, SetSolver, Solve, StepSolver
from .undo import BeginDrag, BeginEdit, EndDrag, EndEdit, Redo, Undo
from .view import (
    DismissError,
    FrameAll,
    FrameTimed,
    Orbit,
    Pan,
    ResetCamera,
    SetGizmo,
    SetViewAngles,
    ShowAxes,
    ShowBones,
    ShowHelp,
    ShowMesh,
    ToggleHelp,
    Zoom,
)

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
    | SetCleanupSettings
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
    | StepFrame
    | JumpToEnd
    | JumpToKey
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
    | ShowBones
    | ShowMesh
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

__all__ = [
    "AddLocks",
    "AddPin",
    "AnswerUnsaved",
    "BeginDrag",
    "BeginEdit",
    "CLEANUP_RANGES",
    "CleanFootSkate",
    "ClearPins",
    "DismissError",
    "EndDrag",
    "EndEdit",
    "FrameAll",
    "FrameTimed",
    "Intent",
    "JumpToEnd",
    "JumpToKey",
    "KeyCurrentPose",
    "LeaveRetarget",
    "LoadBoneMap",
    "LoadFiles",
    "LoadMotion",
    "LoadSkeleton",
    "LockAll",
    "Orbit",
    "Pan",
    "Quit",
    "Redo",
    "RemoveEdit",
    "RemovePin",
    "ResetCamera",
    "ResetPose",
    "RetargetTo",
    "RotateBone",
    "SaveBoneMap",
    "SaveEdits",
    "SaveMotion",
    "SavePose",
    "Screenshot",
    "ScreenshotFailed",
    "ScreenshotSaved",
    "SetCleanupSettings",
    "SetEffector",
    "SetFollow",
    "SetFootPoints",
    "SetFps",
    "SetFrame",
    "SetGizmo",
    "SetKeyWindow",
    "SetLock",
    "SetLoop",
    "SetOrientation",
    "SetOrientationTarget",
    "SetPlaying",
    "SetPole",
    "SetRetargetBone",
    "SetRetargetOptions",
    "SetSolveContinuously",
    "SetSolver",
    "SetStart",
    "SetStiffness",
    "SetTarget",
    "SetViewAngles",
    "ShowAxes",
    "ShowBones",
    "ShowMesh",
    "ShowHelp",
    "ShowOriginal",
    "Solve",
    "StepFrame",
    "StepSolver",
    "ToggleHelp",
    "TogglePlay",
    "UNSAVED_ANSWERS",
    "Undo",
    "UnlockAll",
    "Zoom",
]
