"""Retargeting in the viewer, through the intents and the GL-free controller: the target and its
retargeted motion shown, the source kept and drawn beside at the same frame, the map table edited,
saved and loaded, keys and cleanups on the result, bad targets; the panel's section; a render."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from samples import BVH_SAMPLES, SAMPLES, bvh_sample, sample

from ik_viewer import load_amc, load_asf, load_bvh
from ik_viewer.edit.retarget import BoneMap, auto_map, retarget
from ik_viewer.model.fk import bone_frames
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.browse import list_directory
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.controller import Controller, build_state
from ik_viewer.viewer.render.scene import SOURCE, build_scene

imgui = pytest.importorskip("imgui_bundle").imgui

VP = Viewport(360, 0, 920, 540)
ASF, AMC = SAMPLES / "cmu_07/07-walk.asf", SAMPLES / "cmu_07/07_05-walk.amc"
TARGET = BVH_SAMPLES / "bvh_example.bvh"


@pytest.fixture(autouse=True, scope="module")
def _needs_the_samples() -> None:
    """Skip (with the reason) where the shared samples are absent: never at import, which would fail collection."""
    sample("cmu_07/07-walk.asf"), sample("cmu_07/07_05-walk.amc"), bvh_sample("bvh_example.bvh")


def walk() -> Controller:
    skel = load_asf(ASF)
    return Controller(build_state(skel, str(ASF), load_amc(AMC, skel), str(AMC), viewport=VP), VP)


@pytest.fixture(scope="module")
def expected() -> tuple[np.ndarray, BoneMap]:
    """The core's retarget of the walk onto the example BVH's skeleton, with the automatic map."""
    src = load_asf(ASF)
    target = load_bvh(TARGET)[0]
    bone_map = auto_map(src, target)
    motion, _ = retarget(src, load_amc(AMC, src), target, bone_map, fps=120.0)
    return motion.values, bone_map


def source_rows(c: Controller) -> np.ndarray:
    caps = build_scene(c.state).capsules
    return caps[np.all(np.isclose(caps[:, 7:11], SOURCE), axis=1)]


def test_retarget_shows_the_target_keeps_the_source_and_plays_both_at_one_frame(expected) -> None:  # type: ignore[no-untyped-def]
    c = walk()
    c.apply(it.SetFrame(40))
    source_skel, source_motion = c.state.skeleton, c.state.motion
    assert source_motion is not None
    c.apply(it.RetargetTo(str(TARGET)))
    s = c.state
    assert s.error is None, s.error
    assert [b.name for b in s.skeleton.bones] == [b.name for b in load_bvh(TARGET)[0].bones]
    assert s.motion is not None and np.array_equal(s.motion.values, expected[0])  # the core's result
    assert s.retarget is not None and s.retarget.bone_map == expected[1]
    assert s.retarget.source_skeleton is source_skel and s.retarget.source_motion is source_motion
    assert s.frame_index == 40 and s.unsaved  # the frame kept; the result is not saved yet
    assert "retargeted onto bvh_example.bvh" in (s.message or "")
    # the source is drawn at the frame shown, its own metres moved sideways by the offset
    for frame in (40, 7):
        c.apply(it.SetFrame(frame))
        fr = bone_frames(source_skel, source_motion.values[frame])
        ends = fr.end_world * s.retarget.source_scale + s.retarget.offset_m
        lengths = np.linalg.norm(fr.end_world - fr.start_world, axis=1)
        assert np.allclose(source_rows(c)[:, 3:6], ends[lengths > 1e-9], atol=1e-5)
    # beside the target, about a body width away, not on it
    gap = np.linalg.norm(
        (s.retarget.offset_m + fr.start_world[0] * s.retarget.source_scale - s.frames.start_world[0] * s.scale)[[0, 2]]
    )
    assert 0.4 < gap < 2.5
    # the pickable rows are still the target's bones
    assert build_scene(s).capsule_bones.max() < len(s.skeleton.bones)


def test_editing_a_map_row_runs_the_retarget_again_as_one_undo_step(expected) -> None:  # type: ignore[no-untyped-def]
    c = walk()
    c.apply(it.RetargetTo(str(TARGET)))
    first, first_map = c.state.motion, c.state.retarget.bone_map  # type: ignore[union-attr]
    assert dict(c.state.retarget.rows(c.state.skeleton))["Head"] == "head"  # type: ignore[union-attr]
    c.apply(it.SetRetargetBone("Head", None))
    s = c.state
    assert s.error is None, s.error
    assert dict(s.retarget.rows(s.skeleton))["Head"] is None  # type: ignore[union-attr]
    cols = np.arange(s.skeleton.n_dofs)[s.skeleton.bone("Head").dof_slice]
    assert s.motion is not None and first is not None
    changed = np.flatnonzero(np.any(s.motion.values != first.values, axis=0))
    assert changed.size > 0 and set(changed) <= set(cols)  # the head alone: it follows no source bone now
    assert np.allclose(s.motion.values[:, cols], 0.0)  # so it keeps its rest pose
    # the head follows the neck's source bone instead: another result again
    c.apply(it.SetRetargetBone("Head", "upperneck"))
    assert ("upperneck", "Head") in c.state.retarget.bone_map.pairs  # type: ignore[union-attr]
    c.apply(it.Undo())
    c.apply(it.Undo())
    assert c.state.motion is first and c.state.retarget.bone_map is first_map  # type: ignore[union-attr]
    c.apply(it.Redo())
    assert dict(c.state.retarget.rows(c.state.skeleton))["Head"] is None  # type: ignore[union-attr]
    # a map the retarget refuses (a leg left out) is the error, and nothing changes
    before = c.state.motion
    c.apply(it.SetRetargetBone("LeftUpLeg", None))
    assert "target bones not mapped: LeftUpLeg" in (c.state.error or "")
    assert c.state.motion is before and dict(c.state.retarget.rows(c.state.skeleton))["LeftUpLeg"] == "lfemur"  # type: ignore[union-attr]
    c.apply(it.SetRetargetBone("Nope", "head"))
    assert "'Nope' is not a bone of the target" in (c.state.error or "")


def test_the_map_saves_and_loads_back(expected, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    c = walk()
    c.apply(it.RetargetTo(str(TARGET)))
    path = tmp_path / "map.json"
    c.apply(it.SaveBoneMap(str(path)))
    assert c.state.error is None and json.loads(path.read_text()) == {"map": expected[1].as_dict()}
    c.apply(it.SetRetargetBone("Head", None))
    assert not np.array_equal(c.state.motion.values, expected[0])  # type: ignore[union-attr]
    c.apply(it.LoadBoneMap(str(path)))
    assert c.state.error is None, c.state.error
    assert c.state.retarget.bone_map == expected[1]  # type: ignore[union-attr]
    assert np.array_equal(c.state.motion.values, expected[0])  # type: ignore[union-attr]
    (tmp_path / "bad.json").write_text('{"map": [1, 2]}')
    c.apply(it.LoadBoneMap(str(tmp_path / "bad.json")))
    assert "bad.json" in (c.state.error or "") and c.state.retarget.bone_map == expected[1]  # type: ignore[union-attr]
    c.apply(it.SaveBoneMap("  "))
    assert c.state.error == "give a file name (.json) to save the bone map to"
    c.apply(it.LoadBoneMap(""))
    assert c.state.error == "give the path of a bone map (.json) to load"
    assert c.state.retarget.bone_map == expected[1]  # type: ignore[union-attr]


def test_a_cleanup_and_a_key_work_on_the_result_and_survive_a_map_edit(tmp_path: Path) -> None:
    c = walk()
    c.apply(it.RetargetTo(str(TARGET)))
    retargeted = c.state.motion
    c.apply(it.CleanFootSkate())
    assert c.state.error is None, c.state.error
    assert c.state.edit is not None and len(c.state.edit.ops) == 1 and c.state.edit.original is retargeted
    c.apply(it.SetFrame(30))
    goal = c.state.effector_position + np.array([0.0, 5.0, 3.0])  # file units (cm): a hand raised
    c.apply(it.SetTarget(tuple(goal)))
    c.apply(it.KeyCurrentPose())
    assert c.state.error is None, c.state.error
    assert len(c.state.edit.ops) == 2
    reached = bone_frames(c.state.skeleton, c.state.motion.values[30]).end_world[
        c.state.skeleton.index(c.state.end_bone)
    ]  # type: ignore[union-attr]
    assert np.linalg.norm(reached - goal) < 0.5
    c.apply(it.SetRetargetBone("Head", None))  # the edits are applied to the new result
    assert c.state.error is None and len(c.state.edit.ops) == 2 and c.state.edit.original is not retargeted
    c.apply(it.Undo())
    assert c.state.edit.original is retargeted and len(c.state.edit.ops) == 2
    # Save motion writes the result; it is saved then (Save edits has no motion file to write beside)
    out = tmp_path / "out.bvh"
    c.apply(it.SaveEdits())
    assert "Save motion writes it" in (c.state.error or "") and c.state.unsaved
    c.apply(it.SaveMotion(str(out)))
    assert c.state.error is None and not c.state.unsaved
    skel, motion = load_bvh(out)
    assert (
        motion is not None
        and len(motion) == len(retargeted)
        and [b.name for b in skel.bones]
        == [  # type: ignore[arg-type]
            b.name for b in c.state.skeleton.bones
        ]
    )


def test_a_bad_target_shows_the_error_and_keeps_the_work(tmp_path: Path) -> None:
    c = walk()
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT hips\n{\n  OFFSET 0 0\n")
    state = c.state
    for path, said in ((bad, "bad.bvh"), (tmp_path / "missing.asf", "missing.asf"), (AMC, "a .bvh or .asf")):
        c.apply(it.RetargetTo(str(path)))
        assert said in (c.state.error or ""), c.state.error
        assert c.state is state and c.state.retarget is None
    c.apply(it.RetargetTo(str(TARGET)))
    c.apply(it.CleanFootSkate())
    work = c.state
    c.apply(it.RetargetTo(str(bad)))  # in retarget mode, with unsaved work: asked first
    assert c.state.unsaved_prompt == it.RetargetTo(str(bad))
    c.apply(it.AnswerUnsaved("discard"))
    assert "bad.bvh" in (c.state.error or "") and c.state is work and len(work.edit.ops) == 1  # type: ignore[union-attr]
    c.apply(it.LeaveRetarget())
    assert c.state.unsaved_prompt == it.LeaveRetarget()
    c.apply(it.AnswerUnsaved("cancel"))
    assert c.state is work


def test_back_to_source_and_another_target_and_a_load_leave_the_retarget(tmp_path: Path) -> None:
    c = walk()
    source = c.state
    c.apply(it.SetFrame(12))
    c.apply(it.RetargetTo(str(TARGET)))
    c.apply(it.SetFrame(20))
    c.apply(it.RetargetTo(str(bvh_sample("cmu_12_01_walk.bvh"))))  # another target, the same source
    c.apply(it.AnswerUnsaved("discard"))
    assert c.state.error is None, c.state.error
    assert c.state.retarget is not None and c.state.retarget.source is source and c.state.frame_index == 20
    c.apply(it.LeaveRetarget())
    c.apply(it.AnswerUnsaved("discard"))
    assert c.state is source and c.state.retarget is None and c.state.frame_index == 20
    c.apply(it.LeaveRetarget())
    assert "not retargeting" in (c.state.error or "")
    c.apply(it.RetargetTo(str(TARGET)))
    c.apply(it.LoadFiles((str(ASF),)))
    c.apply(it.AnswerUnsaved("discard"))
    assert c.state.retarget is None and c.state.motion is None


def test_the_panel_opens_a_target_from_the_browser_and_shows_the_map(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from test_viewer_panel import Harness

    c = walk()
    h = Harness(c, tmp_path / "probe.json")
    h.frame()
    h.frame()
    for header in ("locks.header", "solver.header", "chain.header", "files.header", "motion.header"):
        if h.rects()[header]["visible"]:
            h.click(header)
    h.click("retarget.header")
    h.click("retarget.open")
    assert h.panel._browse is not None and h.panel._browse_for == "retarget"
    h.panel._browse = list_directory(TARGET.parent)  # the browser in the samples' folder
    h.frame()
    h.click(f"browser.file.{TARGET.name}")
    assert it.RetargetTo(str(TARGET)) in h.click("browser.open")
    assert c.state.retarget is not None and c.state.error is None
    h.frame()
    rects = h.rects()
    assert rects["retarget.map.LeftUpLeg"]["text"] == "lfemur" and rects["retarget.map.Spine1"]["text"] == "(none)"
    # the report's root-motion choice and limit breaks (a BVH target: no limits, its root its pelvis)
    assert rects["retarget.root_motion"]["text"] == "root motion on the root (the pelvis)"
    assert rects["retarget.limits"]["text"] == "no joint limit broken"
    assert it.LeaveRetarget() in h.click("retarget.leave")


def test_the_source_is_drawn_beside_the_target(egl_ctx) -> None:  # type: ignore[no-untyped-def]
    from dataclasses import replace

    from ik_viewer.viewer.render.offscreen import render_state

    c = walk()
    c.apply(it.RetargetTo(str(TARGET)))
    both = render_state(egl_ctx, c.state, (640, 360))
    alone = render_state(egl_ctx, replace(c.state, retarget=None), (640, 360))

    def columns(img: np.ndarray, bright: float = 130.0) -> np.ndarray:
        """Columns with a few pixels brighter than the grid (the figures' lit bones)."""
        return np.flatnonzero((img.astype(float).mean(axis=2) > bright).sum(axis=0) > 2)

    target_cols = columns(alone)
    extra = np.flatnonzero((np.abs(both.astype(float) - alone.astype(float)).sum(axis=2) > 60).sum(axis=0) > 2)
    assert target_cols.size > 10 and extra.size > 10, (target_cols.size, extra.size)  # two figures
    assert columns(both).size > target_cols.size + 10
    # the source's columns lie beside the target's, not on them
    overlap = np.intersect1d(extra, target_cols).size
    assert overlap < 0.2 * extra.size, (target_cols.min(), target_cols.max(), extra.min(), extra.max())


def test_f_frames_both_figures_while_retargeting() -> None:
    from ik_viewer.viewer.controller.view import framed_points

    c = walk()
    c.apply(it.RetargetTo(str(TARGET)))
    s = c.state
    source = source_rows(c)[:, 0:3].astype(np.float64)  # where the source is drawn, display units
    fr = s.frames
    target = np.concatenate([fr.start_world, fr.end_world]) * s.scale
    c.apply_all([it.Zoom(6.0), it.Orbit(120.0, 30.0)])  # close in on one of them
    assert not s.camera.sees(np.concatenate([source, target]), VP)
    c.apply(it.FrameAll())
    assert s.camera.sees(source, VP) and s.camera.sees(target, VP)  # both, not only the target
    pts = framed_points(s)
    extent = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    assert s.camera.distance < 4.0 * extent  # and from a distance that shows them, not a speck


def joe() -> Controller:
    """The CMU walk retargeted onto the Mixamo rig with fingers (74 rows, 30 of them fingers)."""
    from samples import rig_sample

    c = walk()
    c.apply(it.RetargetTo(str(rig_sample("gan_Joe_Walk-In-Circle.bvh"))))
    assert c.state.error is None, c.state.error
    return c


def test_the_map_rows_go_by_limb_and_every_mapped_row_has_its_p95() -> None:
    from ik_viewer.viewer.controller.retarget import map_groups

    c = joe()
    s = c.state
    session = s.retarget
    rows = session.rows(s.skeleton)
    groups = dict(map_groups(s.skeleton, [b for b, _ in rows]))
    assert sum(len(b) for b in groups.values()) == len(rows)  # every row in one group
    p = "mixamorig7:"
    assert f"{p}LeftHandIndex1" in groups["Left fingers"] and f"{p}RightHandThumb2" in groups["Right fingers"]
    assert {f"{p}LeftShoulder", f"{p}LeftArm", f"{p}LeftForeArm", f"{p}LeftHand"} <= set(groups["Left arm"])
    assert {f"{p}RightUpLeg", f"{p}RightLeg", f"{p}RightFoot"} <= set(groups["Right leg"])
    assert {f"{p}Spine", f"{p}Spine2", f"{p}Head"} <= set(groups["Spine and head"])
    assert not any("Hand" in b and b[len(p) :] not in ("LeftHand", "RightHand") for b in groups["Left arm"])
    mapped = [b for b, src in rows if src]
    missing = [b for b in mapped if b not in session.report.angle_p95_deg]
    assert missing  # the report leaves the zero-length segments out (Spine2, the hands) ...
    assert all(b in session.angles_deg for b in mapped)  # ... the table measures them along their child
    for b in missing:
        assert 0.0 <= session.angles_deg[b] < 90.0


def test_the_map_table_folds_the_fingers_filters_and_searches_its_combos(gui, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from test_viewer_layout import frames
    from test_viewer_panel import Harness

    c = joe()
    h = Harness(c, tmp_path / "probe.json")
    rects = h.fold_then_open("motion.header", "retarget.header")
    p = "mixamorig7:"
    assert rects["retarget.map.group.Left fingers"]["text"] == "folded"
    assert rects["retarget.map.group.Left leg"]["text"] == "open"
    assert f"retarget.map.{p}LeftHandIndex1" not in rects and f"retarget.map.{p}Hips" not in rects
    # Every mapped row shows a number.
    for bone, src in c.state.retarget.rows(c.state.skeleton):
        key = f"retarget.map.{bone}.p95"
        if src and key in rects:
            assert rects[key]["text"] != "-", bone
    io = imgui.get_io()
    h.click("retarget.map.filter")
    for ch in "Index1":
        io.add_input_character(ord(ch))
        h.frame()
    frames(h)
    rects = h.rects()
    shown = {k for k in rects if k.startswith("retarget.map.mixamorig7:") and not k.endswith(".p95")}
    assert shown == {f"retarget.map.{p}LeftHandIndex1", f"retarget.map.{p}RightHandIndex1"}  # folded ones too
    h.click(f"retarget.map.{p}LeftHandIndex1")  # the combo opens with its search field focused
    frames(h)
    everything = len([b for b in c.state.retarget.source_skeleton.bones if not b.helper]) + 1
    assert h.rects()["retarget.map.listed"]["n"] == everything
    for ch in "lhand":
        io.add_input_character(ord(ch))
        h.frame()
    frames(h)
    assert h.rects()["retarget.map.listed"]["n"] < 5  # what was typed, and "(none)"
    out = h.click("retarget.map.choice.lhand")
    assert it.SetRetargetBone(f"{p}LeftHandIndex1", "lhand") in out


def test_the_report_wraps_at_the_panels_edge_and_names_bones_without_their_prefix(gui, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from test_viewer_layout import narrow_panel
    from test_viewer_panel import Harness

    c = joe()
    h = Harness(c, tmp_path / "probe.json")
    h.fold_then_open("motion.header", "retarget.header")
    width = narrow_panel(h)
    rects = h.rects()
    for key in ("retarget.report", "retarget.report.worst"):
        assert rects[key]["rect"][2] <= width, key  # wrapped, not cut
    worst = rects["retarget.report.worst"]["text"]
    assert "mixamorig" not in worst and "(" in worst
