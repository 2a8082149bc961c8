"""The motion's playback: the frame shown, playing, speed, looping, the camera following the root."""

from __future__ import annotations

import numpy as np

from ik_viewer.errors import IKViewerError, SettingsError
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.state import PoseFrames, ViewerState

from .host import Host


def apply(c: Host, intent: it.Intent) -> bool:
    """Apply the intent if it is this area's; False if it is not."""
    s = c.state
    match intent:
        case it.SetPlaying(playing):
            s.playing = playing and s.motion is not None
        case it.TogglePlay():
            s.playing = (not s.playing) and s.motion is not None
        case it.SetFrame(index):
            show_frame(s, index, follow=True)
        case it.SetFps(fps):
            if not (0.0 < fps <= 10000.0):
                raise SettingsError(f"fps must be in (0, 10000], got {fps}")
            s.fps = float(fps)
        case it.SetLoop(loop):
            s.loop = loop
        case it.SetFollow(on):
            s.follow = on
        case _:
            return False
    return True


def show_frame(s: ViewerState, index: int, follow: bool = False) -> None:
    """Show a motion frame; with ``follow`` (and ``state.follow``) the camera moves with the root."""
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


def advance(s: ViewerState, dt: float) -> None:
    """Playing: ``dt`` seconds on at ``state.fps``, looping or stopping at the end."""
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
    show_frame(s, index, follow=True)
