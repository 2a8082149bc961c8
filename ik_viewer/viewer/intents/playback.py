"""Playing the motion, its frame, speed, loop and camera follow (:mod:`ik_viewer.viewer.controller.playback`)."""

from __future__ import annotations

from dataclasses import dataclass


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
class StepFrame:
    """Step through the motion by ``frames`` (Left and Right: one frame back or on; the ends hold), pausing it."""

    frames: int


@dataclass(frozen=True)
class JumpToEnd:
    """Go to the motion's last frame (``end``) or its first (Shift+Right, Shift+Left), pausing it."""

    end: bool


@dataclass(frozen=True)
class JumpToKey:
    """Go to the next key after the frame shown (``forward``: Up) or the one before it (Down), pausing."""

    forward: bool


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
