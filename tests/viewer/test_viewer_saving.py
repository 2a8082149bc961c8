"""Each file's settings and output names, Save as..., the overwrite question and the unsaved-work
prompt, through the intent path and the headless panel (real imgui, scripted mouse and keys)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from test_viewer_layout import frames
from test_viewer_panel import Harness

from ik_viewer import load_amc, load_asf
from ik_viewer.edit import edits_path
from ik_viewer.resources import default_motion_path, default_skeleton_path, skate_motion_path
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.controller import Controller, build_state

imgui = pytest.importorskip("imgui_bundle").imgui

VP = Viewport(360, 0, 920, 540)


def two_clips(tmp_path: Path) -> tuple[Controller, Path, Path]:
    """The humanoid with its walk and its skate as files of the user's, in two folders."""
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    asf = a / "humanoid.asf"
    shutil.copy(default_skeleton_path(), asf)
    walk, skate = a / "walk.amc", b / "skate.amc"
    shutil.copy(default_motion_path(), walk)
    shutil.copy(skate_motion_path(), skate)
    skel = load_asf(asf)
    return Controller(build_state(skel, str(asf), load_amc(walk, skel), str(walk), viewport=VP), VP), walk, skate


def test_a_files_cleanup_settings_stay_with_it_and_a_new_file_starts_with_the_defaults(tmp_path: Path) -> None:
    c, walk, skate = two_clips(tmp_path)
    default = it.CleanFootSkate()
    assert c.state.cleanup == default
    mine = it.CleanFootSkate(blend=0.2, root=False, height=0.08, speed=0.9)
    c.apply(it.SetCleanupSettings(mine))
    assert c.state.cleanup == mine and c.state.error is None
    c.apply(it.SaveEdits())  # kept in the walk's edits file, beside the operations
    saved = json.loads(edits_path(walk).read_text())
    assert saved["viewer"]["cleanup"] == {"blend": 0.2, "root": False, "height": 0.08, "speed": 0.9}
    assert saved["ops"] == []
    c.apply(it.LoadMotion(str(skate)))  # the threshold set on the walk is not the skate's
    assert c.state.error is None and c.state.cleanup == default
    c.apply(it.CleanFootSkate(**vars(c.state.cleanup)))
    assert c.state.edit.ops[-1].height == default.height
    c.apply(it.AnswerUnsaved("discard"))  # no prompt is open: nothing happens
    c.apply(it.RemoveEdit(0))
    c.apply(it.LoadMotion(str(walk)))  # back to the walk: its own settings again
    assert c.state.cleanup == mine
    c.apply(it.LoadSkeleton(str(walk.with_name("humanoid.asf"))))  # a new file: the defaults
    assert c.state.cleanup == default


def test_bad_cleanup_settings_are_refused(tmp_path: Path) -> None:
    c, walk, _ = two_clips(tmp_path)
    c.apply(it.SetCleanupSettings(it.CleanFootSkate(height=5.0)))
    assert "height" in (c.state.error or "") and c.state.cleanup == it.CleanFootSkate()
    edits_path(walk).write_text('{"format": "ik-viewer-edits", "version": 1, "ops": [], "viewer": {"cleanup": 3}}')
    c.apply(it.LoadMotion(str(walk)))  # a broken viewer field: the defaults, the edits still open
    assert c.state.error is None and c.state.cleanup == it.CleanFootSkate()


def test_the_output_fields_are_each_files_own_names_in_its_folder(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    c, walk, skate = two_clips(tmp_path)
    h = Harness(c, tmp_path / "probe.json")
    frames(h)
    assert h.panel.motion_save_path == str(walk.with_name("walk_edited.amc"))
    assert h.panel.save_path == str(walk.with_name("walk_pose.amc"))
    assert h.panel.shot_path == str(walk.with_name("walk.png"))
    h.panel.motion_save_path = str(tmp_path / "mine.amc")  # typed for the walk
    c.apply(it.LoadMotion(str(skate)))
    frames(h)
    # Another clip: its own names, never the walk's (a save could have written over the other motion's file).
    assert h.panel.motion_save_path == str(skate.with_name("skate_edited.amc"))
    assert h.panel.shot_path == str(skate.with_name("skate.png"))


def test_save_as_opens_the_browser_in_the_motions_folder_and_asks_before_replacing(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    c, walk, _ = two_clips(tmp_path)
    h = Harness(c, tmp_path / "probe.json")
    h.fold_then_open("motion.header", "output.header")
    h.click("output.save_motion.as")
    frames(h)
    rects = h.rects()
    assert rects["browser.path"] and h.panel._browse is not None
    assert h.panel._browse.directory == walk.parent  # the motion's folder
    assert rects["browser.name"]["text"] == "walk_edited.amc"  # the name suggested from the motion
    assert "browser.file.walk.amc" in rects and "browser.file.humanoid.asf" not in rects  # what it writes
    out = h.click("browser.save")
    assert it.SaveMotion(str(walk.with_name("walk_edited.amc"))) in out
    assert walk.with_name("walk_edited.amc").exists() and c.state.error is None
    # Save again over it: asked first; Esc cancels, Replace writes.
    h.click("output.save_motion.as")
    frames(h)
    h.click("browser.file.walk_edited.amc")
    assert not any(isinstance(i, it.SaveMotion) for i in h.click("browser.save"))
    frames(h)
    assert "confirm.replace" in h.rects()
    imgui.get_io().add_key_event(imgui.Key.escape, True)
    out = h.frame()
    imgui.get_io().add_key_event(imgui.Key.escape, False)
    frames(h)
    assert not any(isinstance(i, it.SaveMotion) for i in out) and "confirm.replace" not in h.rects()
    h.click("output.save_motion")  # the plain button over the existing file asks too
    frames(h)
    assert it.SaveMotion(str(walk.with_name("walk_edited.amc"))) in h.click("confirm.replace")


def asked_before_loading_another(tmp_path: Path) -> tuple[Controller, Harness, Path]:
    """The panel on the bundled walk, cleaned (an unsaved edit) and then asked to load another skeleton
    (``other.asf``): the unsaved-edits prompt is up. The controller, its harness and the other file."""
    skel = load_asf(default_skeleton_path())
    motion = load_amc(default_motion_path(), skel)
    c = Controller(build_state(skel, str(default_skeleton_path()), motion, str(default_motion_path()), viewport=VP))
    h = Harness(c, tmp_path / "probe.json")
    frames(h)
    c.apply(it.CleanFootSkate())
    other = tmp_path / "other.asf"
    shutil.copy(default_skeleton_path(), other)
    c.apply(it.LoadSkeleton(str(other)))
    assert c.state.unsaved_prompt is not None
    return c, h, other


def test_the_unsaved_prompt_says_what_it_drops_saves_without_a_file_and_esc_cancels(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from ik_viewer.viewer.panel.status import unsaved_question

    # The bundled walk has no file to keep edits beside: Save was greyed with no reason.
    c, h, other = asked_before_loading_another(tmp_path)
    assert "loading other.asf" in unsaved_question(c.state)
    frames(h)
    imgui.get_io().add_key_event(imgui.Key.escape, True)  # Esc cancels
    out = h.frame()
    imgui.get_io().add_key_event(imgui.Key.escape, False)
    frames(h)
    assert it.AnswerUnsaved("cancel") in out and c.state.unsaved_prompt is None
    assert c.state.skeleton_path == str(default_skeleton_path()) and c.state.unsaved
    c.apply(it.LoadSkeleton(str(other)))
    frames(h)
    h.click("unsaved.save")  # Save as...: the browser in write mode, a name for the whole motion
    frames(h)
    assert h.panel._browse_for == "unsaved" and "unsaved.save" not in h.rects()
    h.panel._save_name = str(tmp_path / "walk_cleaned.bvh")  # as typed into its name field
    out = h.click("browser.save")
    saved = tmp_path / "walk_cleaned.bvh"
    assert it.AnswerUnsaved("save", str(saved)) in out
    assert saved.exists() and c.state.skeleton_path == str(other) and c.state.error is None
    assert "saved motion" in (c.state.message or "")


def test_back_to_source_says_what_it_drops() -> None:
    from samples import bvh_sample

    from ik_viewer.viewer.panel.status import unsaved_question

    skel = load_asf(default_skeleton_path())
    c = Controller(build_state(skel, str(default_skeleton_path()), load_amc(default_motion_path(), skel), None))
    c.apply(it.RetargetTo(str(bvh_sample("bvh_example.bvh"))))
    assert c.state.error is None, c.state.error
    c.apply(it.LeaveRetarget())
    q = unsaved_question(c.state)
    assert "going back to the source" in q and "bvh_example.bvh" in q and "bone map" in q
    assert "another file" not in q


def test_the_prompts_save_as_over_a_file_asks_first_then_goes_on(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    c, h, other = asked_before_loading_another(tmp_path)
    there = tmp_path / "mine.amc"
    there.write_text("an older file\n")
    frames(h)
    h.click("unsaved.save")
    frames(h)
    h.panel._save_name = str(there)
    assert not any(isinstance(i, it.AnswerUnsaved) for i in h.click("browser.save"))  # asked first
    frames(h)
    rects = h.rects()
    assert "confirm.replace" in rects and "unsaved.save" not in rects  # one question at a time
    out = h.click("confirm.replace")
    assert it.AnswerUnsaved("save", str(there)) in out
    frames(h)
    assert c.state.skeleton_path == str(other) and c.state.error is None
    assert there.read_text() != "an older file\n"  # the edited motion, written over it as asked
