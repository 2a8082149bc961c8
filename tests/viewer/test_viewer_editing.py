"""Motion editing in the viewer without a window: cleanup, keys, removal, undo, saving and
reopening edits, and the timeline in the panel."""

from __future__ import annotations

import json

import numpy as np

from ik_viewer import load_amc, load_asf
from ik_viewer.edit import edits_path
from ik_viewer.model.fk import bone_frames
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.controller import Controller, build_state
from ik_viewer.viewer.interaction import key_intents

VP = Viewport(360, 0, 920, 720)


def test_clean_foot_skate_cuts_the_slide_and_undo_gives_the_original_back(clip, open_clip) -> None:  # type: ignore[no-untyped-def]
    c = open_clip(*clip)
    s = c.state
    original = s.motion.values.copy()
    assert s.contacts is not None and s.contacts.n_spans > 0  # the timeline shows the planted spans
    c.apply(it.CleanFootSkate(blend=0.1))
    s = c.state
    assert s.error is None, s.error
    report = s.edit_reports[-1]
    assert report.slide_after_mm < 0.2 * report.slide_before_mm
    assert "cleaned" in (s.message or "") and not np.array_equal(s.motion.values, original)
    np.testing.assert_array_equal(s.edit.original.values, original)  # non-destructive
    c.apply(it.Undo())
    np.testing.assert_array_equal(c.state.motion.values, original)
    c.apply(it.Redo())
    assert len(c.state.edit.ops) == 1
    c.apply(it.RemoveEdit(0))
    np.testing.assert_array_equal(c.state.motion.values, original)


def key_at(c: Controller, index: int, offset: tuple[float, float, float]) -> np.ndarray:
    c.apply(it.SetFrame(index))
    c.apply(it.BeginDrag())
    target = c.state.target + np.array(offset)
    c.apply(it.SetTarget(tuple(target)))
    for _ in range(30):
        c.tick(1 / 60)
    c.apply(it.EndDrag())
    c.apply(it.KeyCurrentPose())
    return target


def test_a_key_meets_its_target_and_leaves_frames_outside_its_window_alone(clip, open_clip) -> None:  # type: ignore[no-untyped-def]
    c = open_clip(*clip)
    before = c.state.motion.values.copy()
    c.apply(it.SetKeyWindow(20))
    target = key_at(c, 150, (0.0, 2.0, 1.0))
    s = c.state
    assert s.error is None, s.error
    after = s.motion.values
    changed = np.flatnonzero(np.any(after != before, axis=1))
    assert changed.min() >= 130 and changed.max() <= 170 and 150 in changed
    ends = bone_frames(s.skeleton, after[150]).end_world
    assert np.linalg.norm(ends[s.skeleton.index(s.end_bone)] - target) < s.solver.epsilon
    assert s.frame_index == 150 and np.array_equal(s.pose.values, after[150])  # the keyed frame is shown
    assert "keyed frame #151" in (s.message or "")  # AMC frames are numbered from 1


def test_edits_are_saved_beside_the_motion_and_reopened_with_it(clip, tmp_path, open_clip) -> None:  # type: ignore[no-untyped-def]
    asf, amc = clip
    c = open_clip(asf, amc)
    c.apply(it.CleanFootSkate())
    key_at(c, 100, (0.5, 1.0, 0.0))
    edited = c.state.motion.values.copy()
    c.apply(it.SaveEdits())
    saved = edits_path(amc)
    assert c.state.message == f"saved 2 edit(s) to {saved.absolute()}"
    assert [o["op"] for o in json.loads(saved.read_text())["ops"]] == ["clean_feet", "key_pose"]
    out = tmp_path / "edited.amc"
    c.apply(it.SaveMotion(str(out)))
    back = load_amc(out, c.state.skeleton)
    np.testing.assert_array_equal(back.frame_numbers, c.state.motion.frame_numbers)
    np.testing.assert_allclose(back.values, edited, rtol=0, atol=1e-9)
    again = open_clip(asf, amc)  # a new session on the same motion
    assert len(again.state.edit.ops) == 2 and "reopened 2 edit(s)" in (again.state.message or "")
    np.testing.assert_array_equal(again.state.motion.values, edited)
    c.apply(it.LoadMotion(str(amc)))  # the panel's load reopens them too
    assert "reopened 2 edit(s)" in (c.state.message or "") and c.state.undo_depth == 0


def test_editing_needs_a_motion_and_bad_edits_change_nothing(clip, open_clip) -> None:  # type: ignore[no-untyped-def]
    c = Controller(build_state(load_asf(clip[0]), str(clip[0])), VP)
    for intent in (it.CleanFootSkate(), it.KeyCurrentPose(), it.SaveEdits()):
        c.apply(intent)
        assert "no motion" in (c.state.error or ""), intent
    c = open_clip(*clip)
    before = c.state
    c.apply(it.RemoveEdit(3))
    assert "no edit 3" in (c.state.error or "") and c.state.edit is before.edit
    c.apply(it.CleanFootSkate(blend=-1.0))
    assert c.state.edit.ops == () and c.state.error
    c.apply(it.SetKeyWindow(-2))
    assert c.state.key_window == 30


def test_ctrl_s_saves_the_edits() -> None:
    assert key_intents("s", ctrl=True, typing=False) == [it.SaveEdits()]


def test_the_timeline_shows_keys_and_a_click_on_a_marker_goes_to_its_frame(gui, clip, tmp_path, open_clip) -> None:  # type: ignore[no-untyped-def]
    from imgui_bundle import imgui
    from test_viewer_panel import Harness

    c = open_clip(*clip)
    key_at(c, 200, (0.0, 1.0, 0.5))
    c.apply(it.SetFrame(10))
    h = Harness(c, tmp_path / "probe.json")
    h.frame()
    h.frame()
    for section in ("chain.header", "locks.header", "solver.header"):  # folded: the Motion section is in view
        h.click(section)
    h.frame()
    rects = h.rects()
    assert rects["motion.timeline.keys"]["frames"] == [200]
    x0, y0, x1, y1 = rects["motion.timeline"]["rect"]
    assert rects["motion.timeline"]["visible"]
    x = x0 + (x1 - x0) * 200 / (len(c.state.motion) - 1) + 2  # beside the marker, within its reach
    io = imgui.get_io()
    io.add_mouse_pos_event(x, y1 - 3)
    h.frame()
    io.add_mouse_button_event(0, True)
    h.frame()
    io.add_mouse_button_event(0, False)
    h.frame()
    h.frame()
    assert c.state.frame_index == 200
    h.click("motion.clean_settings")
    assert it.CleanFootSkate() in h.click("motion.clean")
    assert len(c.state.edit.ops) == 2
    h.click("motion.clean_settings")  # folded again (with the contact plot it is tall): the list in view
    h.frame()
    assert h.rects()["motion.edit.1"]["visible"]
    assert it.RemoveEdit(0) in h.click("motion.edit.0.remove")
    assert len(c.state.edit.ops) == 1


def test_the_scene_draws_the_ghost_and_the_planted_points(clip, open_clip) -> None:  # type: ignore[no-untyped-def]
    from ik_viewer.viewer.render.scene import GHOST, GHOST_MIN_MOVE, PLANTED, build_scene, planted_points

    c = open_clip(*clip)
    c.apply(it.CleanFootSkate(root=False))  # the legs only: the ghost shows them, not the rest
    s = c.state
    frame = next(a for a, _ in s.contacts.spans[s.contacts.points[0]])  # a frame where a point is planted
    c.apply(it.SetFrame(frame + 2))
    plain = build_scene(s)
    n_bones = len(plain.capsule_bones)
    assert len(plain.capsules) == n_bones  # no ghost unless asked
    c.apply(it.ShowOriginal(True))
    scene = build_scene(c.state)
    ghost = scene.capsules[n_bones:]
    # In its own hue, and only the bones the cleanup moved (the legs), not over the whole skeleton.
    assert 0 < len(ghost) < n_bones and np.allclose(ghost[:, 7:11], GHOST)
    want = bone_frames(s.skeleton, s.edit.original.values[s.frame_index])
    a, b = want.start_world[scene.capsule_bones] * s.scale, want.end_world[scene.capsule_bones] * s.scale
    moved = np.maximum(
        np.linalg.norm(a - plain.capsules[:, 0:3], axis=1), np.linalg.norm(b - plain.capsules[:, 3:6], axis=1)
    )
    differs = moved > GHOST_MIN_MOVE * s.height_m / 1.75
    assert differs.sum() == len(ghost)
    np.testing.assert_allclose(ghost[:, 0:3], a[differs], atol=1e-5)
    names = {s.skeleton.bones[i].name for i in scene.capsule_bones[differs]}
    assert "head" not in names and {"ltibia", "rtibia"} & names
    planted = planted_points(c.state)
    assert s.skeleton.index(s.contacts.points[0]) in planted
    markers = scene.spheres[np.all(np.isclose(scene.spheres[:, 4:8], PLANTED), axis=1)]
    assert len(markers) == len(planted)
    np.testing.assert_allclose(markers[:, 1], s.ground_y * s.scale, atol=1e-6)  # on the ground
    np.testing.assert_allclose(scene.spheres[-1, 0:3], s.target * s.scale, atol=1e-5)  # the target stays last


def test_the_timeline_shows_the_spans_the_cleanup_uses_and_says_they_are_pinned(clip, open_clip) -> None:  # type: ignore[no-untyped-def]
    # The rows showed the spans of the default thresholds, then the cleanup's (shorter) ones.
    from ik_viewer.edit import detect_contacts
    from ik_viewer.viewer.editing import timeline

    c = open_clip(*clip)
    s = c.state
    settings = it.CleanFootSkate(height=0.03, speed=0.3)
    c.apply(it.SetCleanupSettings(settings))
    expected = detect_contacts(s.skeleton, s.edit.original, height=0.03, speed=0.3, fps=s.edit.fps)
    default = detect_contacts(s.skeleton, s.edit.original, fps=s.edit.fps)
    assert expected.spans != default.spans  # the thresholds matter here
    before = timeline(s.edit, s.contacts, s.edit_reports)
    assert dict(before.rows) == {p: tuple(expected.spans[p]) for p in expected.points}
    assert before.pinned_by is None  # not pinned yet
    c.apply(settings)  # Clean foot skate with them
    s = c.state
    assert s.error is None, s.error
    after = timeline(s.edit, s.contacts, s.edit_reports)
    assert after.rows == before.rows  # the same spans: the cleanup pinned what the rows showed
    assert after.pinned_by == 0  # and they say so
