"""The view: camera framing and moves, the gizmo, joint axes, help, the error line, quitting, frame times."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import SettingsError
from ik_viewer.model.fk import bone_frames
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.character import pose_character, posed_vertices
from ik_viewer.viewer.state import GIZMOS, ViewerState

from .host import Host


def skeleton_in_view(state: ViewerState, viewport: Viewport) -> bool:
    """True when every joint of the pose shown is inside the view."""
    fr = state.frames
    return state.camera.sees(np.concatenate([fr.start_world, fr.end_world]) * state.scale, viewport)


def framed_points(state: ViewerState) -> NDArray[np.float64]:
    """What F frames, display units: the skeleton and its target, a character's mesh shown (the corners
    of its posed vertices' box), and in retarget mode the source drawn beside them."""
    fr = state.frames
    pts = [np.concatenate([fr.start_world, fr.end_world, state.target[None, :]]) * state.scale]
    if state.character is not None and state.show_mesh:
        pose = pose_character(state.character, fr, state.scale)
        verts = np.concatenate([posed_vertices(pose, k) for k in range(len(state.character.parts))])
        lo, hi = verts.min(axis=0), verts.max(axis=0)
        pts.append(np.array([[(lo, hi)[i >> a & 1][a] for a in range(3)] for i in range(8)]))
    session = state.retarget
    if session is not None:
        n = len(session.source_motion)
        src = bone_frames(session.source_skeleton, session.source_motion.values[min(state.frame_index, n - 1)])
        pts.append(np.concatenate([src.start_world, src.end_world]) * session.source_scale + session.offset_m)
    return np.concatenate(pts)


def frame_camera(state: ViewerState, viewport: Viewport, home: bool = False) -> None:
    """Aim the camera at the skeleton and the target (both figures in retarget mode), keeping the
    direction of view (``home``: Home returns to this view)."""
    state.camera.frame(framed_points(state), viewport, home=home)


def go_home(state: ViewerState, viewport: Viewport) -> None:
    """Home: the start-up direction and distance, centred on what F frames where it is now (the
    start-up view exactly while nothing moved); closer or farther only when it does not fit."""
    cam = state.camera
    cam.reset()
    pts = framed_points(state)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if pts.size:
        cam.center = (pts.min(axis=0) + pts.max(axis=0)) / 2.0
    if not cam.sees(pts, viewport):
        cam.frame(pts, viewport, home=False)


def well_framed(state: ViewerState, viewport: Viewport) -> bool:
    """True when the skeleton is all in view, not small (a quarter of the view's height or width at
    least) and not off to a side (its middle in the view's middle half)."""
    fr = state.frames
    pts = np.concatenate([fr.start_world, fr.end_world]) * state.scale
    if not state.camera.sees(pts, viewport):
        return False
    px = state.camera.project(pts, viewport)[:, :2]
    lo, hi = px.min(axis=0), px.max(axis=0)
    big = (hi[0] - lo[0]) >= 0.25 * viewport.width or (hi[1] - lo[1]) >= 0.25 * viewport.height
    mid = (lo + hi) / 2.0
    centred = (
        abs(mid[0] - (viewport.x + viewport.width / 2)) <= viewport.width / 4
        and abs(mid[1] - (viewport.y + viewport.height / 2)) <= viewport.height / 4
    )
    return bool(big and centred)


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
            s.camera.orbit(dx, dy, ground=s.ground_y * s.scale)
        case it.Pan(dx, dy):
            s.camera.pan(dx, dy, c.viewport)
        case it.Zoom(steps, at):
            toward = None
            if at is not None and c.viewport.contains(*at):
                toward = s.camera.point_under(at[0], at[1], c.viewport)
            s.camera.zoom(steps, toward=toward)
        case it.FrameAll(home):
            frame_camera(s, c.viewport, home)
        case it.ResetCamera():
            go_home(s, c.viewport)
        case it.ShowAxes(on):
            s.show_axes = on
        case it.ShowBones(on):
            s.show_bones = on
        case it.ShowMesh(on):
            s.show_mesh = on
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
