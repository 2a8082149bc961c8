"""The real window (under the test Xvfb): layout, screenshot, partial redraws, resize and file drop.

The checks run in a fresh process (window_probe.py): a GLX window and the
EGL context of the offscreen tests must not share one process.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from ik_viewer.viewer.render.png import read_png
from ik_viewer.viewer.render.scene import BACKGROUND, TARGET

PROBE = Path(__file__).with_name("window_probe.py")


def test_window_layout_screenshot_resize_and_drop(xserver: str, tmp_path: Path) -> None:
    shot = tmp_path / "shot.png"
    env = {**os.environ, "DISPLAY": xserver}
    env.pop("WAYLAND_DISPLAY", None)
    r = subprocess.run(
        [sys.executable, str(PROBE), str(shot)], env=env, capture_output=True, text=True, timeout=60, cwd=tmp_path
    )
    assert r.returncode == 0, r.stderr
    facts = json.loads(r.stdout.strip().splitlines()[-1])

    # The panel is docked on the left, the status bar along the bottom; the scene has the rest
    # (no motion here: no playback strip).
    x, y, w, h = facts["viewport"]
    bar = facts["status_height"]
    assert 15 < bar < 60
    assert x == int(facts["panel_width"]) and (y, x + w, h) == (0, 1280, int(720 - bar))
    assert facts["controller_viewport_matches"] and facts["gl_error"] == "GL_NO_ERROR"

    # The PNG screenshot is the whole window: target colour where the camera puts the target.
    img = read_png(shot).astype(int)
    assert img.shape == (720, 1280, 3) and facts["shot_shape"] == [720, 1280, 3]
    tx, ty = facts["target_px"]
    assert np.abs(img[round(ty), round(tx)] - np.round(np.array(TARGET[:3]) * 255)).max() <= 8
    bg = np.round(np.array(BACKGROUND[:3]) * 255)
    assert np.abs(img[5, 1275] - bg).max() <= 2
    panel = img[:, : int(x)]
    assert (np.abs(panel - bg).max(axis=2) > 30).mean() > 0.02  # text and widgets are drawn

    # On llvmpipe only what changed is redrawn, and that gives the very pixels of a full redraw.
    assert facts["partial_active"] and facts["partial_frames"] >= 3  # of 8 (a new glyph, say, redraws all)
    assert facts["partial_diffs"] == [0] * len(facts["partial_diffs"])
    # A key added and removed: its timeline marker and its row in the list go without a trace
    # (imgui's scissor truncated the damaged rectangles: a grey line and an orange pixel stayed).
    assert facts["key_error"] is None and facts["key_partial_frames"] >= 3
    assert facts["key_partial_diffs"] == [0] * len(facts["key_partial_diffs"])

    # Resizing re-lays out the window, and the scene is drawn into the new one.
    x2, _, w2, h2 = facts["viewport_resized"]
    assert (x2 + w2, h2) == (1000, int(600 - bar))
    img = read_png(Path(f"{shot}.resized.png")).astype(int)
    assert img.shape == (600, 1000, 3)
    tx, ty = facts["target_px_resized"]
    assert np.abs(img[round(ty), round(tx)] - np.round(np.array(TARGET[:3]) * 255)).max() <= 8

    # A dropped AMC file is loaded for the current skeleton.
    assert facts["dropped_motion_frames"] == 360 and facts["error"] is None
    assert facts["median_ms"] > 0
