"""Files in the viewer without a window: BVH loading and saving, the recent-files list kept in the
XDG config directory, the in-window file browser, full paths in messages and a status line that
never moves the widgets below it."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from samples import bvh_sample
from test_viewer_panel import VP, Harness, make

from ik_viewer import forward_kinematics, load_amc, load_asf
from ik_viewer.formats.bvh import load_bvh
from ik_viewer.resources import default_motion_path, default_skeleton_path
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.browse import list_directory
from ik_viewer.viewer.controller import Controller, build_state, default_effector, default_start
from ik_viewer.viewer.recent import RECENT_MAX, config_dir, load_recent, recent_path, remembered, save_recent


def bundled() -> Controller:
    skel = load_asf(default_skeleton_path())
    motion = load_amc(default_motion_path(), skel)
    state = build_state(skel, str(default_skeleton_path()), motion, str(default_motion_path()), viewport=VP)
    return Controller(state, VP)


# -- the recent-files list ---------------------------------------------------------------
def test_recent_files_live_in_the_xdg_config_dir(monkeypatch, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "cfg"))
    assert recent_path() == tmp_path / "cfg" / "ik-viewer" / "recent.json"
    monkeypatch.delenv("XDG_CONFIG_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert config_dir() == tmp_path / "home" / ".config" / "ik-viewer"
    monkeypatch.setenv("XDG_CONFIG_HOME", "relative/dir")  # the spec: a relative value is ignored
    assert config_dir() == tmp_path / "home" / ".config" / "ik-viewer"


def test_the_config_folder_is_where_each_os_expects_it(monkeypatch, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    # It was ~/.config on macOS and Windows too: now the OS's own folder, as platformdirs knows it.
    import platformdirs.macos

    monkeypatch.delenv("XDG_CONFIG_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    mac = platformdirs.macos.MacOS("ik-viewer", appauthor=False, roaming=True)
    monkeypatch.setattr(platformdirs, "user_config_path", lambda *a, **k: mac.user_config_path)
    assert config_dir() == tmp_path / "home" / "Library" / "Application Support" / "ik-viewer"
    assert recent_path().parent == config_dir()


def test_recent_list_round_trips_dedupes_and_is_bounded(tmp_path: Path) -> None:
    store = tmp_path / "sub" / "recent.json"
    assert load_recent(store) == []
    recent: list[tuple[str, str]] = []
    for k in range(RECENT_MAX + 3):
        recent = remembered(recent, "asf", f"/data/s{k}.asf")
    recent = remembered(recent, "asf", "/data/s5.asf")  # again: moves to the front, once
    assert recent[0] == ("asf", "/data/s5.asf") and len(recent) == RECENT_MAX
    assert [r for r in recent if r[1] == "/data/s5.asf"] == [("asf", "/data/s5.asf")]
    assert save_recent(store, recent) is None
    assert load_recent(store) == recent
    store.write_text("{not json")
    assert load_recent(store) == []
    store.write_text(json.dumps({"recent": [["exe", "/bin/sh"], ["bvh", "/a.bvh"]]}))
    assert load_recent(store) == [("bvh", "/a.bvh")]  # unknown kinds are dropped
    assert "could not save" in (save_recent(store / "x" / "y", recent) or "")


def test_remembered_paths_are_absolute(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.chdir(tmp_path)
    assert remembered([], "amc", "walk.amc") == [("amc", str(tmp_path / "walk.amc"))]


def test_loads_are_remembered_across_sessions(tmp_path: Path) -> None:
    store = tmp_path / "recent.json"
    c = bundled()
    c.recent_file = store
    c.apply(it.LoadFiles((str(bvh_sample("bvh_example.bvh")),)))
    c.apply(it.LoadSkeleton(str(default_skeleton_path())))
    c.apply(it.LoadMotion(str(default_motion_path())))
    assert c.state.error is None
    again = Controller(build_state(load_asf(default_skeleton_path()), "x.asf"), VP, recent_file=store)
    assert [k for k, _ in again.state.recent] == ["amc", "asf", "bvh"]
    assert again.state.recent[2][1] == str(bvh_sample("bvh_example.bvh").absolute())


# -- BVH in the viewer --------------------------------------------------------------------
def test_a_bvh_file_loads_with_its_motion_and_joint_names(tmp_path: Path) -> None:
    c = bundled()
    path = bvh_sample("cmu_12_01_walk.bvh")
    c.apply(it.LoadFiles((str(path),)))
    s = c.state
    assert s.error is None, s.error
    skel, motion = load_bvh(path)
    assert s.motion is not None and len(s.motion) == len(motion)
    assert s.skeleton_path == str(path) and s.motion_path == str(path)
    assert s.message == f"loaded {path.absolute()}: {len(skel.bones)} bones, {len(motion)} frames"
    assert s.end_bone == "RightHand" and s.start_bone == "LowerBack"  # MotionBuilder names
    np.testing.assert_allclose(s.pose.values, motion.values[0])
    # An AMC cannot go on a BVH skeleton; the state stays.
    c.apply(it.LoadMotion(str(default_motion_path())))
    assert c.state is s and "needs its ASF" in (s.error or "")


def test_mixamo_style_names_get_a_hand_and_a_spine(tmp_path: Path) -> None:
    names = ["mixamorig:Hips", "mixamorig:Spine", "mixamorig:RightArm", "mixamorig:RightHand"]
    text = "HIERARCHY\n"
    for depth, n in enumerate(names):
        text += "  " * depth + ("ROOT " if depth == 0 else "JOINT ") + n + "\n" + "  " * depth + "{\n"
        text += "  " * depth + f"  OFFSET 0 {1 if depth else 0} 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n"
    text += "End Site\n{\n OFFSET 0 1 0\n}\n" + "}\n" * len(names) + "MOTION\nFrames: 1\nFrame Time: 0.033\n"
    text += " ".join(["0"] * 12) + "\n"
    p = tmp_path / "mixamo.bvh"
    p.write_text(text)
    skel, _ = load_bvh(p)
    assert default_effector(skel) == "mixamorig:RightHand"
    assert default_start(skel, "mixamorig:RightHand") == "mixamorig:Spine"


def test_dropping_a_bvh_with_an_asf_is_refused_and_nothing_changes() -> None:
    c = bundled()
    before = c.state
    c.apply(it.LoadFiles((str(bvh_sample("bvh_example.bvh")), str(default_skeleton_path()))))
    assert c.state is before and "alone" in (before.error or "")


@pytest.mark.parametrize("ext", [".amc", ".bvh", ".BVH"])
def test_save_motion_and_pose_write_the_format_of_the_extension(tmp_path: Path, ext: str) -> None:
    c = bundled()
    c.apply(it.SetFrame(7))
    out, pose_out = tmp_path / f"clip{ext}", tmp_path / f"pose{ext}"
    c.apply(it.SaveMotion(str(out)))
    c.apply(it.SavePose(str(pose_out)))
    s = c.state
    assert s.error is None, s.error
    assert s.message == f"saved pose to {pose_out.absolute()}"
    skel, motion = s.skeleton, s.motion
    assert motion is not None
    if ext == ".amc":
        back = load_amc(out, skel)
        np.testing.assert_array_equal(back.frame_numbers, motion.frame_numbers)
        np.testing.assert_allclose(back.values, motion.values, rtol=0, atol=1e-12)
        np.testing.assert_allclose(load_amc(pose_out, skel)[0].values, s.pose.values, rtol=0, atol=1e-12)
    else:
        bskel, back = load_bvh(out)
        want = forward_kinematics(skel, motion)
        size = float(np.ptp(want.reshape(-1, 3), axis=0).max())
        got = forward_kinematics(bskel, back)[:, [not b.helper for b in bskel.bones]]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * size)  # a joint per ASF bone, in order
        _, one = load_bvh(pose_out)
        assert len(one) == 1


def test_saving_without_a_motion_or_to_another_extension_is_an_error(tmp_path: Path) -> None:
    c = Controller(build_state(load_asf(default_skeleton_path()), "x.asf"), VP)
    c.apply(it.SaveMotion(str(tmp_path / "m.amc")))
    assert "no motion" in (c.state.error or "")
    c.apply(it.SavePose(str(tmp_path / "p.txt")))
    assert "expected a .amc, .bvh, .glb or .gltf" in (c.state.error or "")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(
    ("intent", "says"),
    [
        (it.LoadSkeleton(""), "give the path of an ASF or BVH file"),
        (it.LoadMotion("  "), "give the path of an AMC file"),
        (it.SavePose(" \t"), "give a file name (.amc or .bvh) to save the pose to"),
        (it.SaveMotion("\n"), "give a file name (.amc or .bvh) to save the motion to"),
        (it.RetargetTo(" "), "give the path of the target skeleton (.bvh or .asf)"),
    ],
    ids=["load-skeleton", "load-motion", "save-pose", "save-motion", "retarget-to"],
)
def test_a_blank_path_says_what_to_give_and_changes_nothing(ctl: Controller, intent: it.Intent, says: str) -> None:
    before = ctl.state
    ctl.apply(intent)
    assert ctl.state is before and ctl.state.error == says
    assert ctl.state.skeleton_path == str(default_skeleton_path()) and ctl.state.retarget is None


# -- the file browser ----------------------------------------------------------------------
def test_listing_filters_by_extension_in_any_case_and_skips_hidden(tmp_path: Path) -> None:
    for name in ("b.ASF", "a.amc", "c.Bvh", "notes.txt", ".hidden.asf"):
        (tmp_path / name).write_text("")
    (tmp_path / "Zdir").mkdir()
    (tmp_path / "adir").mkdir()
    (tmp_path / ".git").mkdir()
    got = list_directory(tmp_path)
    assert got.folders == ("adir", "Zdir") and got.files == ("a.amc", "b.ASF", "c.Bvh") and got.error is None
    assert got.parent == tmp_path.parent
    missing = list_directory(tmp_path / "nope")
    assert missing.files == () and "cannot read" in (missing.error or "")


def test_the_open_browser_walks_folders_and_loads_the_picked_file(gui, tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    data = tmp_path / "data"
    data.mkdir()
    target = data / "walk.bvh"
    target.write_bytes(bvh_sample("bvh_example.bvh").read_bytes())
    (tmp_path / "ignore.txt").write_text("")
    monkeypatch.chdir(tmp_path)
    h = Harness(make(), tmp_path / "probe.json")
    h.frame()
    h.frame()
    assert "files.open" in h.rects()  # the Files section starts open
    h.click("files.open")
    h.frame()
    rects = h.rects()
    assert "browser.folder.data" in rects and not any(k.startswith("browser.file.") for k in rects)
    h.click("browser.folder.data")
    h.frame()
    assert "browser.file.walk.bvh" in h.rects()
    assert it.LoadFiles((str(target),)) not in h.click("browser.open")  # nothing picked yet: disabled
    h.click("browser.file.walk.bvh")
    out = h.click("browser.open")
    assert it.LoadFiles((str(target),)) in out
    h.frame()
    assert h.c.state.skeleton_path == str(target) and h.c.state.error is None
    assert not any(k.startswith("browser.") for k in h.rects())  # closed
    # A BVH skeleton's combos list its joints, never the reader's helper bones.
    names = h.rects()["chain.effector.names"]["names"]
    assert names == [b.name for b in h.c.state.skeleton.bones if not b.helper]
    assert len(names) < len(h.c.state.skeleton.bones)


def test_the_status_line_never_moves_the_widgets_below(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    h = Harness(make(), tmp_path / "probe.json")
    h.frame()
    h.frame()
    assert "files.open" in h.rects()  # the Files section starts open
    h.frame()
    where = h.rects()["files.open"]["rect"]
    for intent in (
        it.LoadSkeleton(str(tmp_path / ("very long name " * 20) / "missing.asf")),  # a long error
        it.DismissError(),
        it.SavePose(str(tmp_path / "p.amc")),  # a message
    ):
        h.c.apply(intent)
        h.frame()
        h.frame()
        assert h.rects()["files.open"]["rect"] == where, intent
    assert h.c.state.message == f"saved pose to {tmp_path / 'p.amc'}"
    assert os.path.isabs(h.c.state.message.split(" to ", 1)[1])


def test_the_retarget_browser_lists_skeletons_only_and_opens_in_the_last_target_folder(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    import shutil

    from test_viewer_layout import frames, skate

    c = skate(tmp_path)
    targets = tmp_path / "targets"
    targets.mkdir()
    (targets / "a.bvh").write_bytes(bvh_sample("bvh_example.bvh").read_bytes())
    shutil.copy(tmp_path / "skate.amc", targets / "b.amc")
    shutil.copy(tmp_path / "humanoid.asf", targets / "c.asf")
    h = Harness(c, tmp_path / "probe.json")
    h.fold_then_open("motion.header", "retarget.header")
    h.click("retarget.open")
    frames(h)
    assert h.panel._browse is not None and h.panel._browse.directory == tmp_path  # the motion's folder at first
    h.click("browser.folder.targets")
    frames(h, 30)  # past the double-click time: the next click is a click of its own
    rects = h.rects()
    assert "browser.file.a.bvh" in rects and "browser.file.c.asf" in rects
    assert "browser.file.b.amc" not in rects  # its title says .bvh, .asf: so does its list
    h.click("browser.file.a.bvh")
    assert it.RetargetTo(str(targets / "a.bvh")) in h.click("browser.open")
    frames(h)
    assert c.state.retarget is not None and c.state.error is None
    h.click("retarget.open")  # another target: where the last one came from
    frames(h)
    assert h.panel._browse is not None and h.panel._browse.directory == targets
