"""Run by test_viewer_window.py in a fresh process (a GLX window must not share a process with
the EGL test context): opens the real window, exercises it, prints one JSON line of facts."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

from ik_viewer.viewer.app import Viewer  # isort: skip  (imgui before glfw)
import glfw  # isort: skip

from ik_viewer import load_amc, load_asf
from ik_viewer.resources import default_motion_path, default_skeleton_path
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.controller import Controller, build_state
from ik_viewer.viewer.render.partial import render_within
from ik_viewer.viewer.render.png import read_png
from ik_viewer.viewer.render.renderer import gl_viewport_for


def partial_frames_match_full_redraws(
    v: Viewer, frames: Callable[[int], None], steps: list[list[it.Intent]] | None = None
) -> dict[str, object]:
    """Apply each step's intents (default: move the target) and draw a frame; in each, compare the
    partly redrawn back buffer with the same frame drawn in full (same scene, same imgui draw data)."""
    if steps is None:
        steps = [[it.SetTarget((-25.0 + 0.7 * k, 20.0 - 0.4 * k, 8.0))] for k in range(8)]
    seen: dict[str, Any] = {"diffs": [], "partial": 0}
    boxes, before_swap = v.partial.boxes, v.partial.before_swap

    def grab() -> np.ndarray:
        w, h = v._fb_size
        raw = v.ctx.screen.read(viewport=(0, 0, w, h), components=3, alignment=1)
        _ = v.ctx.error
        return np.frombuffer(raw, np.uint8).reshape(h, w, 3).astype(int)

    def spy_boxes(*args: Any) -> Any:
        seen["boxes"], seen["args"] = boxes(*args), args
        return seen["boxes"]

    def check(screen: Any) -> None:
        if seen["boxes"] is not None:
            seen["partial"] += 1
            part = grab()
            scene, camera, viewport, draw_data, _ = seen["args"]
            fb_w, fb_h = v._fb_size
            gl_vp = gl_viewport_for(viewport, fb_h, fb_w / max(v._window_size[0], 1))  # as the window draws it
            v.renderer.draw(scene, camera, viewport, screen, gl_viewport=gl_vp)
            screen.use()
            screen.viewport = (0, 0, *v._fb_size)
            render_within(draw_data, None)
            seen["diffs"].append(int(np.abs(part - grab()).max()))
        before_swap(screen)

    v.partial.boxes, v.partial.before_swap = spy_boxes, check  # type: ignore[method-assign]
    try:
        for step in steps:
            v.controller.apply_all(step)
            frames(1)
    finally:
        v.partial.boxes, v.partial.before_swap = boxes, before_swap  # type: ignore[method-assign]
    return {"partial_active": v.partial.active, "partial_frames": seen["partial"], "partial_diffs": seen["diffs"]}


def main(shot: str) -> None:
    skel = load_asf(default_skeleton_path())
    v = Viewer(Controller(build_state(skel, str(default_skeleton_path()))), (1280, 720), vsync=False)
    out: dict[str, object] = {}

    def frames(n: int) -> None:
        """Draw n frames now: the state was changed here, not by input, so none would be due."""
        for _ in range(n):
            v.request_frame()
            v.run(max_frames=1)

    try:
        # A target in the open, away from the hand's joints, so nothing hides it.
        v.controller.apply(it.SetSolveContinuously(False))
        v.controller.apply(it.SetTarget((-25.0, 20.0, 8.0)))
        v.controller.apply(it.FrameAll())
        frames(5)
        vp = v.scene_viewport()
        out["viewport"] = [vp.x, vp.y, vp.width, vp.height]
        out["panel_width"] = v.panel.width
        out["status_height"] = v.panel.status_height
        out["controller_viewport_matches"] = v.controller.viewport == vp
        v.controller.apply(it.Screenshot(shot))
        frames(1)
        s = v.controller.state
        x, y, _ = s.camera.project(s.target * s.scale, vp)
        out["target_px"] = [float(x), float(y)]
        out["shot_shape"] = list(read_png(shot).shape)
        out["gl_error"] = v.ctx.error
        out.update(partial_frames_match_full_redraws(v, frames))
        glfw.set_window_size(v.window, 1000, 600)
        for _ in range(30):
            frames(1)
            if v.scene_viewport().height == 600:
                break
        vp2 = v.scene_viewport()
        out["viewport_resized"] = [vp2.x, vp2.y, vp2.width, vp2.height]
        v.controller.apply(it.Screenshot(shot + ".resized.png"))
        frames(1)
        x, y, _ = s.camera.project(s.target * s.scale, vp2)
        out["target_px_resized"] = [float(x), float(y)]
        v._on_drop(v.window, [str(default_motion_path())])
        frames(1)
        st = v.controller.state
        out["dropped_motion_frames"] = len(st.motion) if st.motion is not None else 0
        out["error"] = st.error
        # A key, then its removal: the timeline's marker and the list's row go, and the partial
        # redraw leaves nothing of them behind (a grey line and an orange pixel stayed).
        v.controller.apply(it.SetFrame(120))
        frames(3)
        target = tuple(float(x) for x in st.target + (0.0, 2.0, 1.0))
        keyed = partial_frames_match_full_redraws(
            v, frames, [[it.SetTarget(target), it.Solve()], [it.KeyCurrentPose()], [], [it.RemoveEdit(0)], [], []]
        )
        out["key_partial_frames"], out["key_partial_diffs"] = keyed["partial_frames"], keyed["partial_diffs"]
        out["key_error"] = v.controller.state.error
        out["median_ms"] = v.median_frame_ms()
        assert np.isfinite(out["median_ms"])  # type: ignore[arg-type]
        _ = load_amc  # the dropped file goes through the same reader
    finally:
        v.close()
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
