"""What a user's session goes through, without a window: unsaved edits marked and asked about,
messages that clear on the next action, the foot-point picker, the contact plot's signals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from samples import BIOVISION_NAMES, humanoid_bvh

from ik_viewer import load_amc, load_asf
from ik_viewer.edit import detect_contacts, edits_path
from ik_viewer.formats.bvh import load_bvh
from ik_viewer.resources import default_motion_path, default_skeleton_path, skate_motion_path
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.controller import Controller, build_state
from ik_viewer.viewer.editing import contact_signals
from ik_viewer.viewer.interaction import key_intents
from ik_viewer.viewer.layout import window_title

VP = Viewport(360, 0, 920, 660)


# -- unsaved edits ----------------------------------------------------------------------
def test_a_key_marks_the_edits_unsaved_and_saving_or_undoing_clears_the_mark(clip, open_clip) -> None:  # type: ignore[no-untyped-def]
    c = open_clip(*clip, viewport=VP)
    assert not c.state.unsaved
    assert (
        window_title(c.state.skeleton_path, c.state.motion_path, c.state.unsaved)
        == "skate.amc (humanoid.asf) - ik-viewer"
    )
    c.apply(it.KeyCurrentPose())
    assert c.state.unsaved
    assert window_title(c.state.skeleton_path, c.state.motion_path, True).startswith("* skate.amc")
    c.apply(it.Undo())  # back to the edits as opened: nothing to save
    assert not c.state.unsaved
    c.apply(it.Redo())
    assert c.state.unsaved
    c.apply(it.SaveEdits())
    assert not c.state.unsaved and edits_path(clip[1]).exists()


def test_a_load_or_a_quit_with_unsaved_edits_asks_first(clip, tmp_path: Path, open_clip) -> None:  # type: ignore[no-untyped-def]
    c = open_clip(*clip, viewport=VP)
    c.apply(it.KeyCurrentPose())
    edit = c.state.edit
    # A load asks: nothing is loaded yet.
    other = str(default_skeleton_path())
    c.apply(it.LoadFiles((other,)))
    assert c.state.unsaved_prompt == it.LoadFiles((other,)) and c.state.edit is edit
    c.apply(it.AnswerUnsaved("cancel"))
    assert c.state.unsaved_prompt is None and c.state.edit is edit and c.state.motion_path == str(clip[1])
    # Quit asks too (Ctrl+Q, the window's close button): Cancel keeps the window.
    c.apply_all(key_intents("q", ctrl=True, typing=False))
    assert isinstance(c.state.unsaved_prompt, it.Quit) and not c.state.quit_requested
    c.apply(it.AnswerUnsaved("cancel"))
    assert not c.state.quit_requested
    # Save, then go on: the edits are on disk and the load happens.
    c.apply(it.LoadFiles((other,)))
    c.apply(it.AnswerUnsaved("save"))
    assert c.state.skeleton_path == other and c.state.unsaved_prompt is None
    assert [o["op"] for o in json.loads(edits_path(clip[1]).read_text())["ops"]] == ["key_pose"]
    # Discard, then quit.
    c.apply(it.LoadFiles((str(clip[0]), str(clip[1]))))
    c.apply(it.KeyCurrentPose())
    c.apply(it.Quit())
    c.apply(it.AnswerUnsaved("discard"))
    assert c.state.quit_requested
    assert len(json.loads(edits_path(clip[1]).read_text())["ops"]) == 1  # the second key was discarded


def test_a_save_that_fails_keeps_the_prompt_and_loads_nothing() -> None:
    skel = load_asf(default_skeleton_path())
    motion = load_amc(default_motion_path(), skel)
    c = Controller(build_state(skel, str(default_skeleton_path()), motion, None, viewport=VP), VP)  # the bundled walk
    c.apply(it.KeyCurrentPose())
    c.apply(it.LoadMotion(str(skate_motion_path())))
    c.apply(it.AnswerUnsaved("save"))  # no motion file to save beside
    assert c.state.unsaved_prompt == it.LoadMotion(str(skate_motion_path()))
    assert "no motion file" in (c.state.error or "") and c.state.motion_path is None
    c.apply(it.AnswerUnsaved("discard"))
    assert c.state.motion_path == str(skate_motion_path()) and not c.state.unsaved
    with pytest.raises(Exception, match="must be one of"):
        c.apply(it.AnswerUnsaved("maybe"), strict=True)


# -- messages -----------------------------------------------------------------------------
def test_a_message_or_an_error_clears_on_the_next_action_but_not_on_looking_around(clip, open_clip) -> None:  # type: ignore[no-untyped-def]
    c = open_clip(*clip, viewport=VP)
    c.apply(it.Undo())
    assert c.state.message == "nothing to undo"
    c.apply(it.Orbit(5.0, 0.0))  # looking around keeps it
    c.apply(it.FrameTimed(3.0))
    assert c.state.message == "nothing to undo"
    c.apply(it.SetTarget((1.0, 2.0, 3.0)))  # the next action clears it
    assert c.state.message is None
    c.apply(it.SetFootPoints(("nope",)))
    assert "nope" in (c.state.error or "")
    c.apply(it.KeyCurrentPose())  # a good key: the foot-point error is gone, its own message shows
    assert c.state.error is None and (c.state.message or "").startswith("keyed frame")


# -- the foot-point picker --------------------------------------------------------------------
def test_the_picked_foot_points_drive_the_timeline_and_the_cleanup_and_are_undone_and_saved(clip, open_clip) -> None:  # type: ignore[no-untyped-def]
    c = open_clip(*clip, viewport=VP)
    defaults = c.state.contacts.points
    c.apply(it.SetFootPoints(("rtoes", "ltoes")))
    s = c.state
    assert s.foot_points == ("rtoes", "ltoes") and s.contacts.points == ("rtoes", "ltoes")
    c.apply(it.Undo())  # one undo step
    assert c.state.foot_points is None and c.state.contacts.points == defaults
    c.apply(it.Redo())
    c.apply(it.CleanFootSkate())
    s = c.state
    assert s.edit.ops[-1].points == ("rtoes", "ltoes") and s.contacts.points == ("rtoes", "ltoes")
    c.apply(it.SaveEdits())
    saved = json.loads(edits_path(clip[1]).read_text())
    assert saved["ops"][0]["points"] == ["rtoes", "ltoes"]
    # Reopened with the motion: the picker shows the points the cleanup used.
    again = open_clip(*clip, viewport=VP)
    assert again.state.foot_points == ("rtoes", "ltoes") and again.state.contacts.points == ("rtoes", "ltoes")
    # A bad bone changes nothing.
    again.apply(it.SetFootPoints(("rtoes", "nope")))
    assert "nope" in (again.state.error or "") and again.state.foot_points == ("rtoes", "ltoes")


def test_on_a_rig_named_by_nobody_the_picker_names_the_foot_points(tmp_path: Path) -> None:
    # Legs whose names say nothing: found by their shape, and the picker chooses among their bones.
    names = {**BIOVISION_NAMES, "thigh": "{S}Thing1", "shin": "{S}Thing2", "foot": "{S}Thing3", "toes": "{S}Thing4"}
    path = tmp_path / "odd.bvh"
    path.write_text(humanoid_bvh(names, "", frames=20))
    skel, motion = load_bvh(path)
    c = Controller(build_state(skel, str(path), motion, str(path), viewport=VP), VP)
    assert c.state.contacts is not None and "LeftThing3" in c.state.contacts.points  # the balls, by shape
    c.apply(it.SetFootPoints(("LeftThing2", "RightThing2")))  # the ankles instead
    assert c.state.contacts.points == ("LeftThing2", "RightThing2")
    c.apply(it.CleanFootSkate())
    assert c.state.error is None and c.state.edit.ops[-1].points == ("LeftThing2", "RightThing2")


# -- the contact plot ------------------------------------------------------------------------
def test_the_contact_plot_shows_what_the_detector_reads(clip, open_clip) -> None:  # type: ignore[no-untyped-def]
    c = open_clip(*clip, viewport=VP)
    s = c.state
    fps = s.edit.fps
    contacts = detect_contacts(s.skeleton, s.motion, fps=fps, height=0.05, speed=0.5)
    for point in contacts.points:
        sig = contact_signals(s.skeleton, s.motion, point, fps)
        planted = np.zeros(len(s.motion), dtype=bool)
        for a, b in contacts.spans[point]:
            planted[a : b + 1] = True
        assert planted.any()
        # Every planted frame is under both thresholds; most frames under both are planted.
        assert np.all(sig.height_m[planted] < 0.05) and np.all(sig.speed_mps[planted] < 0.5)
        under = (sig.height_m < 0.05 * 0.7) & (sig.speed_mps < 0.5 * 0.7)
        assert planted[under].mean() > 0.8


def test_the_bundled_motion_never_gets_edits_written_beside_it() -> None:
    # Ctrl+S on the bundled walk wrote humanoid_walk.edits.json into the package's data folder.
    from ik_viewer.resources import data_dir

    skel = load_asf(default_skeleton_path())
    path = str(default_motion_path())
    c = Controller(build_state(skel, str(default_skeleton_path()), load_amc(path, skel), path, viewport=VP), VP)
    c.apply(it.KeyCurrentPose())
    c.apply(it.SaveEdits())
    assert "bundled motion" in (c.state.error or "") and c.state.unsaved
    assert not list(data_dir().glob("*.edits.json"))


def test_loading_a_motion_places_the_pole_again_by_the_new_pose(clip, open_clip) -> None:  # type: ignore[no-untyped-def]
    # The pole stayed where it was, its line running off screen.
    from ik_viewer.viewer.controller import default_pole_position

    c = open_clip(*clip, viewport=VP)
    c.apply(it.SetPole("rradius", (100.0, 100.0, 100.0)))  # somewhere the old clip put it
    c.apply(it.LoadMotion(str(default_motion_path())))
    s = c.state
    assert s.error is None and s.motion_path == str(default_motion_path())
    np.testing.assert_allclose(s.poles["rradius"], default_pole_position(s, "rradius"))
    elbow = s.frames.start_world[s.skeleton.index("rradius")]
    assert np.linalg.norm(s.poles["rradius"] - elbow) < 20.0  # by the elbow, not 100 units off
