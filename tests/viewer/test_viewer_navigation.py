"""Moving around, GL-free through the intent path: the keys animators expect (Left/Right,
Shift+Left/Right, Up/Down), the wheel zooming towards the cursor, the orbit stopping at the ground,
F and Home, framing a clip on load, what undo says it undid, the planted markers' colour."""

from __future__ import annotations

import numpy as np
import pytest

from ik_viewer import load_amc, load_asf
from ik_viewer.resources import default_motion_path, default_skeleton_path
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.controller import Controller, build_state, skeleton_in_view
from ik_viewer.viewer.controller.view import well_framed
from ik_viewer.viewer.interaction import CONTROLS, Pointer, key_intents

VP = Viewport(360, 0, 920, 540)


@pytest.fixture
def walk() -> Controller:
    skel = load_asf(default_skeleton_path())
    motion = load_amc(default_motion_path(), skel)
    state = build_state(skel, str(default_skeleton_path()), motion, str(default_motion_path()), viewport=VP)
    return Controller(state, VP)


def test_the_arrow_keys_step_jump_to_the_ends_and_go_from_key_to_key(walk: Controller) -> None:
    assert key_intents("right", ctrl=False, typing=False) == [it.StepFrame(1)]
    assert key_intents("left", ctrl=False, typing=False) == [it.StepFrame(-1)]
    assert key_intents("right", ctrl=False, typing=False, shift=True) == [it.JumpToEnd(True)]
    assert key_intents("left", ctrl=False, typing=False, shift=True) == [it.JumpToEnd(False)]
    assert key_intents("up", ctrl=False, typing=False) == [it.JumpToKey(True)]
    assert key_intents("down", ctrl=False, typing=False) == [it.JumpToKey(False)]
    assert key_intents("left", ctrl=False, typing=True) == []  # the cursor in a text field
    c, s = walk, walk.state
    n = len(s.motion)
    c.apply(it.SetPlaying(True))
    c.apply(it.StepFrame(1))
    assert s.frame_index == 1 and not s.playing  # a step pauses
    c.apply(it.StepFrame(-1))
    c.apply(it.StepFrame(-1))
    assert s.frame_index == 0  # the first frame holds
    c.apply(it.JumpToEnd(True))
    assert s.frame_index == n - 1
    c.apply(it.StepFrame(1))
    assert s.frame_index == n - 1  # the last frame holds
    c.apply(it.JumpToEnd(False))
    assert s.frame_index == 0
    c.apply(it.JumpToKey(True))
    assert s.frame_index == 0 and "no keys" in (s.message or "")
    for index in (40, 120):  # two keys
        c.apply(it.SetFrame(index))
        c.apply(it.SetTarget(tuple(float(v) for v in s.target + (0.0, 1.0, 0.5))))
        c.apply(it.KeyCurrentPose())
        assert s.error is None, s.error
    c.apply(it.JumpToEnd(False))
    c.apply(it.JumpToKey(True))
    assert s.frame_index == 40
    c.apply(it.JumpToKey(True))
    assert s.frame_index == 120
    c.apply(it.JumpToKey(True))
    assert s.frame_index == 120 and "no key after" in (s.message or "")
    c.apply(it.JumpToKey(False))
    assert s.frame_index == 40
    depth = s.undo_depth
    c.apply(it.Undo())  # a step through the motion is an undo step, as a frame change is
    assert s.frame_index == 120 and s.undo_depth == depth - 1


def test_the_wheel_zooms_towards_the_point_under_the_cursor(walk: Controller) -> None:
    s = walk.state
    px, py = VP.x + 0.8 * VP.width, VP.y + 0.25 * VP.height  # up and to the right of the middle
    p = s.camera.point_under(px, py, VP)
    np.testing.assert_allclose(s.camera.project(p, VP)[:2], (px, py), atol=1e-6)
    d0, view = s.camera.distance, (s.camera.yaw, s.camera.pitch)
    zooms = Pointer().scroll(2.0, s, VP, (px, py))
    assert zooms == [it.Zoom(2.0, (px, py))]
    walk.apply_all(zooms)
    assert s.camera.distance < 0.8 * d0 and (s.camera.yaw, s.camera.pitch) == view
    np.testing.assert_allclose(s.camera.project(p, VP)[:2], (px, py), atol=1e-6)  # it stayed under the cursor
    centre_before = s.camera.center.copy()
    walk.apply(it.Zoom(-1.0))  # no cursor (a script): about the centre
    np.testing.assert_array_equal(s.camera.center, centre_before)


def test_orbiting_stops_at_the_ground(walk: Controller) -> None:
    s = walk.state
    ground = s.ground_y * s.scale
    for _ in range(20):  # drag up, far: the eye would go under the floor
        walk.apply(it.Orbit(0.0, -200.0))
        assert s.camera.eye[1] > ground
    low = s.camera.pitch
    assert s.camera.eye[1] - ground < 0.05 * s.camera.distance  # it went down to the floor
    walk.apply(it.Orbit(0.0, 100.0))  # and up again
    assert s.camera.pitch > low
    walk.apply(it.SetViewAngles(0.0, -1.0))  # the view cube's bottom face still looks from below
    assert s.camera.eye[1] < ground


def test_home_at_a_late_frame_frames_the_skeleton_where_it_is(walk: Controller) -> None:
    s = walk.state
    walk.apply(it.SetFollow(False))
    walk.apply(it.JumpToEnd(True))  # the walk has left the start-up view
    assert not skeleton_in_view(s, VP)
    start_view = (s.camera.distance, s.camera.yaw, s.camera.pitch)
    walk.apply(it.Orbit(150, 40))
    walk.apply(it.ResetCamera())
    assert skeleton_in_view(s, VP)  # not an empty ground
    assert (s.camera.yaw, s.camera.pitch) == start_view[1:]  # the start-up direction


def test_a_clip_that_would_show_small_and_off_centre_is_framed_when_loaded(walk: Controller) -> None:
    s = walk.state
    walk.apply_all([it.Zoom(-7.0), it.Pan(-260.0, 0.0)])  # the view the next clip lands in
    assert skeleton_in_view(s, VP) and not well_framed(s, VP)
    walk.apply(it.LoadMotion(str(default_motion_path())))
    assert s.error is None and well_framed(s, VP)
    walk.apply(it.Zoom(-1.0))  # a view the user chose, with the body well in it, is kept
    before = (s.camera.center.copy(), s.camera.distance)
    walk.apply(it.LoadMotion(str(default_motion_path())))
    assert np.array_equal(s.camera.center, before[0]) and s.camera.distance == before[1]


def test_undo_and_redo_say_what_they_undid(walk: Controller) -> None:
    s = walk.state
    walk.apply(it.SetFrame(149))
    frame = int(s.motion.frame_numbers[149])
    walk.apply(it.SetTarget(tuple(float(v) for v in s.target + (0.0, 1.0, 0.5))))
    walk.apply(it.KeyCurrentPose())
    walk.apply(it.Undo())
    assert s.message == f"undid: key pose at frame {frame}"
    walk.apply(it.Redo())
    assert s.message == f"redid: key pose at frame {frame}"
    walk.apply(it.BeginDrag())
    for k in range(3):
        walk.apply(it.SetTarget(tuple(float(v) for v in s.target + (0.1 * k, 0.0, 0.0))))
    walk.apply(it.EndDrag())
    walk.apply(it.Undo())
    assert s.message == "undid: drag the target"
    walk.apply(it.SetLock("rhumerus", "rx", True))
    walk.apply(it.Undo())
    assert s.message == "undid: lock rhumerus rx"


def test_the_planted_markers_are_not_the_targets_green_and_are_in_the_help() -> None:
    from ik_viewer.viewer.render.scene import PLANTED, TARGET

    assert np.abs(np.array(PLANTED[:3]) - np.array(TARGET[:3])).max() > 0.4
    assert any("planted" in does and "Pink" in what for what, does in CONTROLS)
