"""The view: camera framing and moves, the gizmo, joint axes, help, the error line, quitting, frame times."""

from __future__ import annotations

import numpy as np

from ik_viewer.errors import SettingsError
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.state import GIZMOS, ViewerState

from .host import Host


def skeleton_in_view(state: ViewerState, viewport: Viewport) -> bool:
    """True when every joint of the pose shown is inside the view."""
    fr = state.frames
    return state.camera.sees(np.concatenate([fr.start_world, fr.end_world]) * state.scale, viewport)


def frame_camera(state: ViewerState, viewport: Viewport, home: bool = False) -> None:
    """Aim the camera at the skeleton and the target (``home``: Home returns to this view)."""
    fr = state.frames
    pts = np.concatenate([fr.start_world, fr.end_world, state.target[None, :]]) * state.scale
    state.camera.frame(pts, viewport, home=home)


def apply(c: Host, intent: it.Intent) -> bool:
    """Apply the intent if it is this area's; False if it is not."""
    s = c.state
    match intent:
        case it.SetGizmo(mode):
            if mode not in GIZMOS:
                raise SettingsError(f"gizmo must be one of {', '.join(GIZMOS)}, got {mode!r}")
            s.gizmo = mode
        case it.SetViewAngles(yaw, pitch):
            s.camera.look_from(yaw, pitch)
        case it.Orbit(dx, dy):
            s.camera.orbit(dx, dy)
        case it.Pan(dx, dy):
            s.camera.pan(dx, dy, c.viewport)
        case it.Zoom(steps):
            s.camera.zoom(steps)
        case it.FrameAll(home):
            frame_camera(s, c.viewport, home)
        case it.ResetCamera():
            s.camera.reset()
        case it.ShowAxes(on):
            s.show_axes = on
        case it.ToggleHelp():
            s.show_help = not s.show_help
        case it.ShowHelp(on):
            s.show_help = on
        case it.DismissError():
            s.error = None
        case it.Quit():
            if s.unsaved:
                s.unsaved_prompt = intent  # save, discard or cancel first
            else:
                s.quit_requested = True
        case it.FrameTimed(ms):
            s.frame_ms.append(float(ms))
        case _:
            return False
    return True
