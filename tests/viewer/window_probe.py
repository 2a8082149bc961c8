"""Run by test_viewer_window.py in a fresh process (a GLX window must not share a process with
the EGL test context): opens the real window, exercises it, prints one JSON line of facts."""

from __future__ import annotations

import json
import sys

import numpy as np

from ik_viewer.viewer.app import Viewer  # isort: skip  (imgui before glfw)
import glfw  # isort: skip

from ik_viewer import load_amc, load_asf
from ik_viewer.resources import default_motion_path, default_skeleton_path
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.controller import Controller, build_state
from ik_viewer.viewer.png import read_png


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
        out["controller_viewport_matches"] = v.controller.viewport == vp
        v.controller.apply(it.Screenshot(shot))
        frames(1)
        s = v.controller.state
        x, y, _ = s.camera.project(s.target * s.scale, vp)
        out["target_px"] = [float(x), float(y)]
        out["shot_shape"] = list(read_png(shot).shape)
        out["gl_error"] = v.ctx.error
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
        out["median_ms"] = v.median_frame_ms()
        assert np.isfinite(out["median_ms"])  # type: ignore[arg-type]
        _ = load_amc  # the dropped file goes through the same reader
    finally:
        v.close()
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
