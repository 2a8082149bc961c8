"""The motion's playback: the frame shown, playing, speed, looping, the camera following the root."""

from __future__ import annotations

import numpy as np

from ik_viewer.edit import KeyPose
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
        case it.StepFrame(frames):
            if _paused_with_motion(s):
                show_frame(s, s.frame_index + int(frames), follow=True)
        case it.JumpToEnd(end):
            if _paused_with_motion(s):
                assert s.motion is not None
                show_frame(s, len(s.motion) - 1 if end else 0, follow=True)
        case it.JumpToKey(forward):
            if _paused_with_motion(s):
                jump_to_key(s, forward)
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


def _paused_with_motion(s: ViewerState) -> bool:
    """The keys that step through a motion pause it; without a motion they say so."""
    if s.motion is None:
        s.message = "no motion is loaded: the arrow keys step through a motion's frames and keys"
        return False
    s.playing = False
    return True


def key_frames(s: ViewerState) -> list[int]:
    """The frame indices (0-based) of the motion's keys, in order."""
    if s.edit is None:
        return []
    original = s.edit.original
    return sorted({original.index_of_frame(op.frame) for op in s.edit.ops if isinstance(op, KeyPose)})


def jump_to_key(s: ViewerState, forward: bool) -> None:
    """To the next key after the frame shown, or the one before it; the message says when there is none."""
    keys = key_frames(s)
    ahead = [k for k in keys if k > s.frame_index] if forward else [k for k in keys if k < s.frame_index]
    if not ahead:
        where = "after" if forward else "before"
        s.message = f"no key {where} this frame" if keys else "no keys: Key pose (Motion) adds one"
        return
    show_frame(s, ahead[0] if forward else ahead[-1], follow=True)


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
