"""The window's layout and the panel's widgets, headless (real imgui, scripted mouse): the status
bar and the playback strip, the Open dialog's double-click, the stiffness drag, the foot-point
picker and the contact plot; the layout file."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from test_viewer_panel import H, Harness, W, make

from ik_viewer import load_amc, load_asf
from ik_viewer.resources import default_skeleton_path, skate_motion_path
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.controller import Controller, build_state
from ik_viewer.viewer.ini import layout_text, parse_layout, read_layout, write_layout
from ik_viewer.viewer.layout import Layout, clamp_panel_width

imgui = pytest.importorskip("imgui_bundle").imgui


def skate(tmp_path: Path) -> Controller:
    asf, amc = tmp_path / "humanoid.asf", tmp_path / "skate.amc"
    shutil.copy(default_skeleton_path(), asf)
    shutil.copy(skate_motion_path(), amc)
    skel = load_asf(asf)
    return Controller(build_state(skel, str(asf), load_amc(amc, skel), str(amc)))


def frames(h: Harness, n: int = 3) -> None:
    for _ in range(n):
        h.frame()


def press(h: Harness, x: float, y: float) -> list[it.Intent]:
    io = imgui.get_io()
    io.add_mouse_pos_event(x, y)
    out = h.frame()
    io.add_mouse_button_event(0, True)
    out += h.frame()
    io.add_mouse_button_event(0, False)
    out += h.frame()
    return out


def centre(h: Harness, name: str) -> tuple[float, float]:
    x0, y0, x1, y1 = h.rects()[name]["rect"]
    return (x0 + x1) / 2, (y0 + y1) / 2


# -- the layout ---------------------------------------------------------------------------
def test_the_layout_cuts_the_window_into_panel_scene_strip_and_status_bar() -> None:
    lay = Layout(1280, 720, 360.0, 120.0, 26.0)
    assert lay.scene == type(lay.scene)(360.0, 0.0, 920.0, 574.0)
    assert (lay.strip.y, lay.strip.height) == (574.0, 120.0) and lay.strip.x == 360.0
    assert (lay.status.x, lay.status.y, lay.status.width) == (0.0, 694.0, 1280.0)
    assert lay.panel_height == 694.0
    assert clamp_panel_width(10.0, 1280, 1.0) == 240.0 and clamp_panel_width(5000.0, 1280, 1.0) == 768.0


def test_the_status_bar_stays_at_the_bottom_and_grows_to_show_a_whole_error(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    c = skate(tmp_path)
    h = Harness(c, tmp_path / "probe.json")
    frames(h)
    bar = h.rects()["status.bar"]["rect"]
    assert bar[3] == pytest.approx(H) and bar[0] == 0 and bar[2] == pytest.approx(W)
    one_line = bar[3] - bar[1]
    # Scrolled to the bottom of the panel (the Motion and Output sections), the bar is still in view.
    imgui.get_io().add_mouse_pos_event(100, 300)
    for _ in range(30):
        imgui.get_io().add_mouse_wheel_event(0.0, -5.0)
        h.frame()
    c.apply(it.SavePose(str(tmp_path / "pose.amc")))
    frames(h)
    rects = h.rects()
    assert rects["status"]["visible"] and rects["status"]["text"].startswith("saved pose to")
    assert rects["status.bar"]["rect"][3] == pytest.approx(H)
    assert not rects.get("files.header", {}).get("visible", False)  # the panel did scroll
    # A long error: the whole text, the bar taller (it was cut to two lines before, whole only on hover).
    c.apply(it.LoadSkeleton(str(tmp_path / ("a very long folder name " * 12) / "missing.asf")))
    frames(h)
    rects = h.rects()
    assert "missing.asf" in rects["error"]["text"] and rects["error"]["visible"]
    assert rects["status.bar"]["rect"][3] - rects["status.bar"]["rect"][1] > 1.5 * one_line
    assert rects["status.bar"]["rect"][3] == pytest.approx(H)
    assert it.DismissError() in press(h, *centre(h, "status.dismiss"))
    frames(h)
    assert h.rects()["status.bar"]["rect"][3] - h.rects()["status.bar"]["rect"][1] == pytest.approx(one_line)


def test_playback_and_the_timeline_are_in_a_strip_under_the_scene(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    c = skate(tmp_path)
    h = Harness(c, tmp_path / "probe.json")
    frames(h)
    rects = h.rects()
    strip = rects["strip"]["rect"]
    bar = rects["status.bar"]["rect"]
    panel_w = rects["panel"]["width"]
    assert strip[0] == pytest.approx(panel_w) and strip[2] == pytest.approx(W)
    assert strip[3] == pytest.approx(bar[1])  # right above the status bar
    for key in ("motion.play", "motion.frame", "motion.fps", "motion.timeline"):
        x0, y0, x1, y1 = rects[key]["rect"]
        assert rects[key]["visible"] and x0 >= strip[0] and y0 >= strip[1] and y1 <= strip[3], key
    # The frame slider shows the frame number as written (#1 for the first frame), not the index.
    assert rects["motion.frame"]["text"] == str(int(c.state.motion.frame_numbers[0]))
    assert it.SetPlaying(True) in press(h, *centre(h, "motion.play"))
    # The scene is what is left: right of the panel, above the strip.
    scene = h.panel.layout(True, W, H).scene
    assert scene.x == int(panel_w) and scene.y + scene.height == pytest.approx(int(strip[1]), abs=1)


def test_the_panel_edge_drags_to_resize_it(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    h = Harness(make(), tmp_path / "probe.json")
    frames(h)
    w0 = h.rects()["panel"]["width"]
    io = imgui.get_io()
    io.add_mouse_pos_event(w0 - 1, 300)  # on the right edge
    frames(h, 2)
    io.add_mouse_button_event(0, True)
    frames(h, 2)
    for k in range(1, 7):
        io.add_mouse_pos_event(w0 - 1 + 20 * k, 300)
        h.frame()
    io.add_mouse_button_event(0, False)
    frames(h)
    w1 = h.rects()["panel"]["width"]
    assert w1 == pytest.approx(w0 + 120, abs=3)
    assert h.panel.layout(False, W, H).scene.x == int(w1)


# -- the Open dialog ---------------------------------------------------------------------
def test_a_double_click_on_a_folder_only_enters_it(gui, tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    # Double-clicking cmu_07 on row 2 entered it, then loaded the file on row 2 inside it.
    (tmp_path / "a_first").mkdir()
    inner = tmp_path / "cmu_07"
    inner.mkdir()
    for name in ("07-walk.asf", "07_05-walk.amc", "07_06-walk.amc"):
        (inner / name).write_bytes(b"")
    (inner / "deeper").mkdir()
    monkeypatch.chdir(tmp_path)
    h = Harness(make(), tmp_path / "probe.json")
    frames(h, 2)
    press(h, *centre(h, "files.open"))
    frames(h)
    x, y = centre(h, "browser.folder.cmu_07")
    io = imgui.get_io()
    io.add_mouse_pos_event(x, y)
    out = h.frame()
    for _ in range(2):  # a double-click: two presses within imgui's double-click time
        io.add_mouse_button_event(0, True)
        out += h.frame()
        io.add_mouse_button_event(0, False)
        out += h.frame()
    frames(h)
    rects = h.rects()
    assert not any(isinstance(i, it.LoadFiles) for i in out)  # nothing loaded
    assert "browser.file.07-walk.asf" in rects and "browser.folder.deeper" in rects  # inside cmu_07, once
    assert h.c.state.skeleton_path == str(default_skeleton_path())
    # A double-click on a file there does open it.
    fx, fy = centre(h, "browser.file.07_05-walk.amc")
    io.add_mouse_pos_event(fx, fy)
    h.frame()
    opened: list[it.Intent] = []
    for _ in range(2):
        io.add_mouse_button_event(0, True)
        opened += h.frame()
        io.add_mouse_button_event(0, False)
        opened += h.frame()
    assert it.LoadFiles((str(inner / "07_05-walk.amc"),)) in opened


# -- widgets -------------------------------------------------------------------------------
def test_the_stiffness_drag_is_logarithmic_at_a_sensible_speed(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    c = make()
    h = Harness(c, tmp_path / "probe.json")
    frames(h)
    h.click("files.header")  # folded: the DOF tree in view
    frames(h)

    def drag(bone: str, dx: float) -> None:
        x, y = centre(h, f"locks.{bone}.stiffness")
        io = imgui.get_io()
        io.add_mouse_pos_event(x, y)
        frames(h, 2)
        io.add_mouse_button_event(0, True)
        h.frame()
        steps = 12
        for k in range(1, steps + 1):
            io.add_mouse_pos_event(x + dx * k / steps, y)
            h.frame()
        io.add_mouse_button_event(0, False)
        frames(h)

    drag("rhumerus", 36)  # 36 pixels took 1 to 100 before
    k36 = c.state.stiffness["rhumerus"]
    assert 1.5 < k36 < 3.5
    drag("rradius", 400)  # the whole range in 300 pixels
    assert c.state.stiffness["rradius"] == pytest.approx(1000.0)


def test_the_foot_point_picker_sends_the_points_and_the_contact_plot_is_drawn(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    c = skate(tmp_path)
    h = Harness(c, tmp_path / "probe.json")
    rects = h.fold_then_open("solver.header", "motion.clean_settings")
    assert rects["motion.foot_points"]["text"] == ",".join(c.state.contacts.points)
    assert rects["motion.contact_plot"]["visible"]
    assert rects["motion.contact_plot.data"]["frames"] == len(c.state.motion)
    defaults = c.state.contacts.points
    h.click("motion.foot_points.pick")
    frames(h)
    assert h.rects()["motion.foot_points.lfoot"]["text"] == "on"
    assert h.rects()["motion.foot_points.ltibia"]["text"] == "off"
    want = tuple(p for p in defaults if p != "lfoot")
    assert it.SetFootPoints(want) in h.click("motion.foot_points.lfoot")  # untick the left ball
    assert c.state.foot_points == want and c.state.contacts.points == want
    h.frame()
    more = (*want, "ltibia")
    assert it.SetFootPoints(more) in h.click("motion.foot_points.ltibia")  # tick the left ankle: after them
    assert c.state.contacts.points == more


# -- the layout file ---------------------------------------------------------------------
def test_the_layout_file_keeps_imgui_settings_and_the_window_size(tmp_path: Path) -> None:
    text = layout_text("[Window][ik-viewer]\nPos=0,0\nSize=420,694\n", (1500, 900))
    back = parse_layout(text)
    assert (
        back.size == (1500, 900) and "[Window][ik-viewer]" in back.imgui_text and "ik-viewer][" not in back.imgui_text
    )
    path = tmp_path / "cfg" / "ik-viewer" / "imgui.ini"
    assert write_layout(path, back.imgui_text, (800, 600)) is None
    assert read_layout(path).size == (800, 600)
    assert parse_layout("[ik-viewer][Window]\nSize=0,-3\n").size is None  # a bad size is left out
    sections = {"files": True, "chain": False, "locks": True}
    assert parse_layout(layout_text("", (10, 20), sections)).sections == sections
    assert read_layout(tmp_path / "missing.ini").size is None
    blocked = tmp_path / "file"
    blocked.write_text("")
    assert "could not save" in (write_layout(blocked / "imgui.ini", "", (1, 1)) or "")


def test_a_namespaced_rig_shows_short_names_with_column_headers(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    # Every Mixamo row read "mixamorig:Sp..." and the stiffness column had no header.
    from samples import MIXAMO_NAMES, humanoid_bvh

    from ik_viewer.formats.bvh import load_bvh

    path = tmp_path / "mixamo.bvh"
    path.write_text(humanoid_bvh(MIXAMO_NAMES, "mixamorig:", frames=10))
    skel, motion = load_bvh(path)
    c = Controller(build_state(skel, str(path), motion, str(path)))
    h = Harness(c, tmp_path / "probe.json")
    frames(h)
    rects = h.rects()
    assert "locks.headers" in rects
    assert rects["locks.mixamorig:Spine"]["text"] == "Spine"
    assert rects["locks.mixamorig:Hips"]["text"] == "Hips"
    assert rects["chain.effector"]["text"] == "mixamorig:RightHand"  # the name itself is what is sent


def test_the_recent_files_box_is_bounded(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    c = make()
    c.state.recent = [("asf", str(tmp_path / f"dir{i}" / f"f{i}.asf")) for i in range(10)]
    h = Harness(c, tmp_path / "probe.json")
    frames(h)
    rects = h.rects()
    x0, y0, x1, y1 = rects["files.recent"]["rect"]
    row = rects["files.recent.0"]["rect"][3] - rects["files.recent.0"]["rect"][1]
    assert y1 - y0 < 6.5 * row  # five rows (and padding), the rest scroll
    assert not rects["files.recent.9"]["visible"]


def test_dragging_a_threshold_line_keeps_the_plots_axis_still_with_a_short_tooltip(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    # The y axis rescaled while the height line was dragged (its top follows twice the threshold),
    # so the line jumped away from the mouse; the tooltip covered the scene.
    from ik_viewer.viewer.panel.edits import PLOT_TIP

    assert len(PLOT_TIP) <= 60 and "\n" not in PLOT_TIP
    c = skate(tmp_path)
    h = Harness(c, tmp_path / "probe.json")
    rects = h.fold_then_open("solver.header", "motion.clean_settings")
    x, y = rects["motion.contact_plot.height_line"]["px"]
    top = rects["motion.contact_plot.data"]["y_max"]
    io = imgui.get_io()
    io.add_mouse_pos_event(x, y)
    frames(h, 2)
    io.add_mouse_button_event(0, True)
    h.frame()
    heights = []
    for k in range(1, 12):  # up, far enough that twice the threshold passes the old top
        io.add_mouse_pos_event(x, y - 9 * k)
        h.frame()
        data = h.rects()["motion.contact_plot.data"]
        heights.append(data["height"])
        assert data["y_max"] == top  # the axes stay put under the mouse
    assert heights[-1] > 2 * heights[0] and c.state.cleanup.height >= heights[-1]  # the drag set it
    io.add_mouse_button_event(0, False)
    frames(h)
    assert h.rects()["motion.contact_plot.data"]["y_max"][0] > top[0]  # after the release it fits the line again


class SizedHarness(Harness):
    """The panel harness in a window of another size."""

    def __init__(self, controller: Controller, probe: Path, size: tuple[int, int]) -> None:
        super().__init__(controller, probe)
        self.size = size
        imgui.get_io().display_size = imgui.ImVec2(*size)

    def frame(self) -> list[it.Intent]:
        io = imgui.get_io()
        io.delta_time = 1 / 60
        imgui.new_frame()
        out = self.panel.draw(self.c.state, *self.size)
        imgui.render()
        self.c.apply_all(out)
        return out


@pytest.mark.parametrize("size", [(800, 500), (1600, 1000)])
def test_the_strip_fits_its_text_at_any_width_and_the_handle_covers_none(gui, tmp_path: Path, size) -> None:  # type: ignore[no-untyped-def]
    # At 800x500 it read "Follow frame 426 (426 120.0 fps"; the slider's handle covered its own text.
    c = skate(tmp_path)
    c.apply(it.SetFrame(325))
    h = SizedHarness(c, tmp_path / "probe.json", size)
    frames(h, 4)
    rects = h.rects()
    strip = rects["strip"]["rect"]
    keys = ["motion.play", "motion.loop", "motion.follow", "motion.frame.text", "motion.frame", "motion.fps"]
    boxes = {k: rects[k]["rect"] for k in keys if k in rects}
    assert {"motion.play", "motion.frame", "motion.fps", "motion.frame.text"} <= set(boxes)
    for k, (x0, y0, x1, y1) in boxes.items():
        assert strip[0] <= x0 and x1 <= strip[2] + 0.5 and strip[1] <= y0 and y1 <= strip[3], k  # inside the strip
    for a in boxes:
        for b in boxes:
            if a < b:
                ax0, ay0, ax1, ay1 = boxes[a]
                bx0, by0, bx1, by1 = boxes[b]
                overlap = min(ax1, bx1) - max(ax0, bx0) > 0.5 and min(ay1, by1) - max(ay0, by0) > 0.5
                assert not overlap, (a, b)
    follow, label = boxes["motion.follow"], boxes["motion.frame.text"]
    if min(follow[3], label[3]) > max(
        follow[1], label[1]
    ):  # on one line: the frame text stands apart (it read "Follow frame 426")
        assert label[0] - follow[2] >= 10
    text = rects["motion.frame.text"]["text"]
    number = str(int(c.state.motion.frame_numbers[325]))
    assert number in text  # the frame number is shown beside the slider, never under its handle
    if size[0] >= 1600:
        assert text == f"frame {number}  (326 of {len(c.state.motion)})"  # room for all of it


def narrow_panel(h: Harness, by: float = 160.0) -> float:
    """Drag the panel's right edge left by ``by`` pixels (to about its narrowest); its width after."""
    w0 = h.rects()["panel"]["width"]
    io = imgui.get_io()
    io.add_mouse_pos_event(w0 - 1, 300)
    frames(h, 2)
    io.add_mouse_button_event(0, True)
    frames(h, 2)
    for k in range(1, 7):
        io.add_mouse_pos_event(w0 - 1 - by * k / 6, 300)
        h.frame()
    io.add_mouse_button_event(0, False)
    frames(h)
    return float(h.rects()["panel"]["width"])


def test_the_cleanup_report_wraps_at_a_narrow_panels_edge(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    c = skate(tmp_path)
    c.apply(it.CleanFootSkate())
    h = Harness(c, tmp_path / "probe.json")
    frames(h)
    h.fold("solver.header")
    width = narrow_panel(h)
    assert width < 260
    x0, y0, x1, y1 = h.rects()["motion.cleanup_report.0"]["rect"]
    assert x1 <= width  # wrapped, not cut at the edge
    assert y1 - y0 > 1.5 * imgui.get_text_line_height()  # on two lines or more


@pytest.mark.parametrize("size", [(1280, 720), (800, 500)])
def test_every_bone_name_shows_whole_and_the_stiffness_header_fits(gui, tmp_path: Path, size) -> None:  # type: ignore[no-untyped-def]
    # Names were cut at the default panel width (Mixamo's fingers, deep in the tree) and the
    # "Stiffness" header at any width.
    from samples import rig_sample

    from ik_viewer.formats.bvh import load_bvh

    path = rig_sample("gan_Joe_Walk-In-Circle.bvh")
    skel, motion = load_bvh(path)
    c = Controller(build_state(skel, str(path), motion, str(path)))
    h = SizedHarness(c, tmp_path / "probe.json", size)
    frames(h)
    h.click("files.header")
    h.click("chain.header")
    c.apply(it.SetEffector("mixamorig7:RightHandMiddle4"))  # the deepest joint: its path opens
    frames(h)
    rects = h.rects()
    shown = h.panel._short_names(skel)
    arrow = imgui.get_tree_node_to_label_spacing()
    pad = imgui.get_style().cell_padding.x
    checked = 0
    for b in skel.bones:
        item = rects.get(f"locks.{b.name}")
        if item is None or not item["visible"]:
            continue
        x0, _, x1, _ = item["rect"]
        assert x0 + arrow + imgui.calc_text_size(shown[b.name]).x <= x1 + 0.5, b.name  # the whole name in its cell
        checked += 1
    assert checked > 10 and "locks.mixamorig7:RightHandMiddle4" in rects
    sx0, _, sx1, _ = rects["locks.mixamorig7:Hips.stiffness"]["rect"]
    assert sx1 - sx0 + 2 * pad >= imgui.calc_text_size("Stiffness").x  # the header's cell holds the word


def test_the_foot_point_picker_is_an_opaque_tree(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    # It was see-through and a flat list of every bone.
    from ik_viewer.viewer.render.partial import VERTEX, _array

    c = skate(tmp_path)
    h = Harness(c, tmp_path / "probe.json")
    rects = h.fold_then_open("solver.header", "motion.clean_settings", "motion.foot_points.pick")
    # A tree: the legs open down to the points chosen, deeper bones further in; the arms folded.
    assert rects["motion.foot_points.lfoot"]["visible"] and rects["motion.foot_points.lfemur"]["visible"]
    assert rects["motion.foot_points.lfoot"]["rect"][0] > rects["motion.foot_points.lfemur"]["rect"][0] + 10
    assert "motion.foot_points.lhumerus" not in rects
    # Opaque: the popup's background is drawn with alpha 255.
    x0, y0, x1, y1 = rects["motion.foot_points.popup"]["rect"]
    data = imgui.get_draw_data()
    alphas = []
    for dl in data.cmd_lists:
        vtx = _array(dl.vtx_buffer.data_address(), dl.vtx_buffer.size(), VERTEX)
        corner = (abs(vtx["pos"][:, 0] - x0) < 1.5) & (abs(vtx["pos"][:, 1] - y0) < 1.5)
        if corner.any():
            alphas.append(int(((vtx["col"][corner].astype(np.int64) >> 24) & 0xFF).max()))
    assert alphas and max(alphas) == 255
