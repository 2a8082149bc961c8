"""The camera, the gizmo, help, errors and what the window reports (:mod:`ik_viewer.viewer.controller.view`)."""

from __future__ import annotations

from dataclasses import dataclass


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
class FrameTimed:
    """The window drew a frame in ``ms`` milliseconds."""

    ms: float


@dataclass(frozen=True)
class ShowAxes:
    """Draw the local joint axes."""

    on: bool


@dataclass(frozen=True)
class ShowBones:
    """Draw the skeleton's bones and joints (over a character's mesh when it is shown)."""

    on: bool


@dataclass(frozen=True)
class ShowMesh:
    """Draw a glTF character's skinned meshes (the skeleton posed as always; nothing to draw without one)."""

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
    """Scroll-wheel steps: positive moves closer; towards the window pixel ``at`` (the cursor) when given."""

    steps: float
    at: tuple[float, float] | None = None


@dataclass(frozen=True)
class FrameAll:
    """Aim the camera at the whole skeleton (``home``: and make that the view Home returns to)."""

    home: bool = False


@dataclass(frozen=True)
class ResetCamera:
    """Home: the start-up view's direction and distance (the view framed when the files were loaded),
    on the skeleton where it is now (exactly the start-up view while it has not moved)."""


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
