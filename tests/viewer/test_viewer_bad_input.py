"""The viewer and ``render`` never stop at a broken or stale edits file (the motion opens
without it, with one warning), show a BVH file without frames as its rest pose, and
refuse an image larger than the driver draws in one error line."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from samples import ROOT6, ZXY, bvh_chain, bvh_text

from ik_viewer import load_amc, load_asf
from ik_viewer.errors import IKViewerError
from ik_viewer.resources import default_skeleton_path
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.controller import Controller, build_state
from ik_viewer.viewer.editing import open_edit
from ik_viewer.viewer.render.png import read_png

VP = Viewport(360, 0, 920, 720)
STILL = bvh_chain(("Hips", "0 0 0", ROOT6), ("Hand", "0 2 0", ZXY), end="1 0 0")
WITHOUT = "the motion opens without its saved edits"


def saved(amc: Path, *ops: object) -> Path:
    path = amc.with_name(amc.stem + ".edits.json")
    path.write_text(json.dumps({"format": "ik-viewer-edits", "version": 1, "motion": amc.name, "ops": list(ops)}))
    return path


KEY = {"op": "key_pose", "frame": 100, "targets": {"lhand": [1.0, 2.0, 3.0]}, "window": [10, 10]}


@pytest.mark.parametrize(
    ("op", "why"),
    [
        ({**KEY, "window": [30]}, '"window" must be two frame counts'),  # IndexError before
        ({**KEY, "frame": 1e999}, '"frame" must be a whole number'),  # OverflowError before
        ({**KEY, "start": 5}, '"start" must be a string or null'),  # AttributeError before
        ({**KEY, "frame": 5000}, "no frame 5000 in the motion"),  # stale: a frame the motion lacks
        ({**KEY, "targets": {"LeftHand": [1, 2, 3]}}, "bone 'LeftHand', which the skeleton does not have"),
        ({**KEY, "start": "rhumerus"}, "start bone 'rhumerus' is not an ancestor"),  # refused by the solve
    ],
)
def test_broken_saved_edits_never_block_the_motion(clip, op: dict[str, object], why: str) -> None:  # type: ignore[no-untyped-def]
    asf, amc = clip
    path = saved(amc, op)
    skel = load_asf(asf)
    motion = load_amc(amc, skel)
    edit, message, warning = open_edit(skel, motion, str(amc), 120.0)
    assert edit.ops == () and edit.original is motion and message is None
    assert warning is not None and str(path) in warning and why in warning and warning.endswith(WITHOUT)
    s = build_state(skel, str(asf), motion, str(amc), viewport=VP)
    assert s.warnings == (warning,) and s.message == f"warning: {warning}"
    np.testing.assert_array_equal(s.motion.values, motion.values)  # the motion, unedited
    assert s.error is None and len(s.motion) == 360
    c = Controller(build_state(skel, str(asf), viewport=VP), VP)
    c.apply(it.LoadMotion(str(amc)))  # the panel's load keeps the motion too
    assert c.state.error is None and c.state.edit is not None and c.state.edit.ops == ()
    assert c.state.warnings == (warning,) and (c.state.message or "").startswith(f"warning: {warning}; loaded ")
    np.testing.assert_array_equal(c.state.motion.values, motion.values)


def test_good_saved_edits_are_still_reopened(clip) -> None:  # type: ignore[no-untyped-def]
    asf, amc = clip
    saved(amc, {**KEY, "start": "lowerback"})
    skel = load_asf(asf)
    s = build_state(skel, str(asf), load_amc(amc, skel), str(amc), viewport=VP)
    assert s.warnings == () and len(s.edit.ops) == 1 and "reopened 1 edit(s)" in (s.message or "")


def test_a_zero_frame_bvh_opens_as_its_rest_pose_with_a_warning(tmp_path: Path) -> None:
    path = tmp_path / "still.bvh"
    path.write_text(bvh_text(STILL, []))
    c = Controller(build_state(load_asf(default_skeleton_path()), str(default_skeleton_path()), viewport=VP), VP)
    c.apply(it.LoadSkeleton(str(path)))
    s = c.state
    assert s.error is None and s.motion is None and s.edit is None and s.skeleton.find("Hand") is not None
    assert s.warnings == (f"{path}: the motion has no frames (Frames: 0); using the rest pose",)
    assert (s.message or "").startswith(f"warning: {s.warnings[0]}; loaded ")
    np.testing.assert_array_equal(s.pose.values, s.skeleton.rest_pose().values)


def _render(*args: str) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    cmd = [sys.executable, "-m", "ik_viewer", "render", *args, "--size", "160x100"]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)


@pytest.mark.gl
def test_render_with_a_broken_edits_file_draws_the_motion_and_warns_once(clip, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    asf, amc = clip
    plain, edited = tmp_path / "plain.png", tmp_path / "edited.png"
    r = _render(str(asf), str(amc), "--frame", "100", "--out", str(plain))
    assert r.returncode == 0 and r.stderr.splitlines() == [f"wrote {plain} (160x100)"], r.stderr
    path = saved(amc, {**KEY, "window": [30]})
    r = _render(str(asf), str(amc), "--frame", "100", "--out", str(edited))
    lines = r.stderr.splitlines()
    assert r.returncode == 0 and len(lines) == 2 and lines[1] == f"wrote {edited} (160x100)", r.stderr
    assert lines[0].startswith(f"warning: {path}:1: edit 1: ") and lines[0].endswith(WITHOUT)
    np.testing.assert_array_equal(read_png(edited), read_png(plain))  # the motion as it is


@pytest.mark.gl
def test_render_of_a_zero_frame_bvh_draws_the_rest_pose_and_warns(tmp_path: Path) -> None:
    path, out = tmp_path / "still.bvh", tmp_path / "still.png"
    path.write_text(bvh_text(STILL, []))
    r = _render(str(path), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert r.stderr.splitlines() == [
        f"warning: {path}: the motion has no frames (Frames: 0); using the rest pose",
        f"wrote {out} (160x100)",
    ]
    assert read_png(out).shape == (100, 160, 3)


def test_a_size_beyond_the_drivers_limits_is_refused_before_drawing(egl_ctx) -> None:  # type: ignore[no-untyped-def]
    from ik_viewer.viewer.render.offscreen import check_size

    limit = int(egl_ctx.info["GL_MAX_RENDERBUFFER_SIZE"])
    check_size((limit, 1), egl_ctx.info)
    for size in ((limit + 1, 1), (1, limit + 1)):
        with pytest.raises(IKViewerError, match=f"--size {size[0]}x{size[1]}: this OpenGL driver draws"):
            check_size(size, egl_ctx.info)
    small = {"GL_MAX_RENDERBUFFER_SIZE": 8192, "GL_MAX_VIEWPORT_DIMS": (4096, 2048)}
    check_size((4096, 2048), small)
    with pytest.raises(IKViewerError, match="at most 4096x2048"):
        check_size((4096, 2049), small)
