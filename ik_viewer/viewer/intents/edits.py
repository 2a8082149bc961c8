"""The motion's edits: foot-skate cleanup, key poses (:mod:`ik_viewer.viewer.controller.edits`)."""

from __future__ import annotations

from dataclasses import dataclass

from ik_viewer.edit.ops import CleanFeet


@dataclass(frozen=True)
class CleanFootSkate:
    """Add a foot-skate cleanup to the motion's edits (:class:`ik_viewer.edit.CleanFeet`)."""

    blend: float = CleanFeet.blend
    root: bool = CleanFeet.root
    height: float = CleanFeet.height
    speed: float = CleanFeet.speed


CLEANUP_RANGES = {"blend": (0.0, 0.5), "height": (0.005, 0.2), "speed": (0.05, 2.0)}
"""The cleanup settings the panel offers: blend seconds, height metres, speed metres per second."""


@dataclass(frozen=True)
class SetCleanupSettings:
    """The settings the next Clean foot skate uses (the file's own: kept in its edits file)."""

    settings: CleanFootSkate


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
class SetFootPoints:
    """The bones whose end points are the foot points of the cleanup and the timeline
    (None: the skeleton's defaults)."""

    bones: tuple[str, ...] | None
