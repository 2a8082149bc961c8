"""The motion's edits in the Motion section: show original, foot-skate cleanup, keys, the list, Save edits."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from imgui_bundle import imgui, implot

from ik_viewer.edit import CleanupReport, KeyPose, default_points
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.editing import contact_signals, describe, foot_point_choices
from ik_viewer.viewer.state import ViewerState

from .base import DIM_COLOR, PanelBase

PLOT_TIP = "Planted: below both lines. Drag a line to set it."
"""The contact plot's tooltip: short, so that it does not cover the scene."""
HEIGHT_LINE = imgui.ImVec4(0.37, 0.76, 0.42, 1.0)
POPUP_BG = imgui.ImVec4(0.13, 0.135, 0.155, 1.0)
"""The foot-point picker's background: opaque."""
SPEED_LINE = imgui.ImVec4(1.0, 0.63, 0.23, 1.0)


class EditsSection(PanelBase):
    """The edits in the Motion section."""

    def _foot_points(self, state: ViewerState, out: list[it.Intent]) -> None:
        """The foot points (bones whose end points are pinned) and the picker that chooses them."""
        skel = state.skeleton
        current = state.foot_points
        if current is None:
            current = state.contacts.points if state.contacts is not None else default_points(skel)
        shown = self._short_names(skel)
        listed = ", ".join(shown[p] for p in current) if current else "none: pick the foot bones"
        imgui.text_wrapped(f"Foot points: {listed}")
        self.probe.item("motion.foot_points", text=",".join(current))
        if imgui.small_button("Pick foot points..."):
            imgui.open_popup("##foot_points")
        self.probe.item("motion.foot_points.pick")
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip("The bones whose end points are the feet's contact points (ankles, balls, toe tips)")
        if state.foot_points is not None:
            imgui.same_line()
            if self.probe.record("motion.foot_points.defaults", imgui.small_button("Defaults")):
                out.append(it.SetFootPoints(None))
        imgui.push_style_color(imgui.Col_.popup_bg, POPUP_BG)  # opaque: the scene does not show through
        opened = imgui.begin_popup("##foot_points")
        imgui.pop_style_color()
        if opened:
            pos, size = imgui.get_window_pos(), imgui.get_window_size()
            self.probe.value("motion.foot_points.popup", {"rect": [pos.x, pos.y, pos.x + size.x, pos.y + size.y]})
            imgui.text_colored(DIM_COLOR, "a point is a bone's end: the shin's is the ankle")
            imgui.begin_child("##foot_point_list", imgui.ImVec2(280 * self.scale, 320 * self.scale))
            self._foot_point_tree(state, current, out)
            imgui.end_child()
            imgui.end_popup()

    def _foot_point_tree(self, state: ViewerState, current: tuple[str, ...], out: list[it.Intent]) -> None:
        """The skeleton as a tree in the picker, a checkbox on each bone that can be a foot point; the
        paths down to the points chosen are open when it opens."""
        skel = state.skeleton
        shown = self._short_names(skel)
        chosen = set(current)
        choices = foot_point_choices(skel)
        can = set(choices)
        on_path = {a for p in current for a in skel.ancestors(skel.index(p))}
        kids = [[c for c in skel.children(i)] for i in range(len(skel.bones))]

        def visible_children(i: int) -> list[int]:  # a helper's joints hang from the joint above
            out_: list[int] = []
            for c in kids[i]:
                out_ += visible_children(c) if skel.bones[c].helper else [c]
            return out_

        def node(i: int) -> None:
            b = skel.bones[i]
            below = visible_children(i)
            flags = imgui.TreeNodeFlags_.none  # only the arrow: a click on the label reaches the checkbox
            if not below:
                flags |= imgui.TreeNodeFlags_.leaf
            if i in on_path:
                imgui.set_next_item_open(True, imgui.Cond_.appearing)
            if b.name in can:
                opened = imgui.tree_node_ex(f"##fp_node{i}", flags)
                imgui.same_line()
                changed, on = imgui.checkbox(f"{shown[b.name]}##fp", b.name in chosen)
                self.probe.item(f"motion.foot_points.{b.name}", text="on" if b.name in chosen else "off")
                if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
                    imgui.set_tooltip(b.name)
                if changed:
                    picked = chosen | {b.name} if on else chosen - {b.name}
                    if picked:  # at least one point; the kept ones in their order, a new one after them
                        kept = tuple(n for n in current if n in picked)
                        out.append(it.SetFootPoints(kept + tuple(n for n in choices if n in picked and n not in kept)))
            else:
                opened = imgui.tree_node_ex(f"{shown[b.name]}##fp_node{i}", flags)
            if opened:
                for c in below:
                    node(c)
                imgui.tree_pop()

        node(0)

    def _contact_plot(self, state: ViewerState, out: list[it.Intent]) -> None:
        """A foot point's height and horizontal speed over the clip, with the detector's thresholds:
        why a contact was or was not found. Dragging a threshold line sets it."""
        if state.motion is None or state.contacts is None or not state.contacts.points:
            return
        points = state.contacts.points
        self.plot_point = min(self.plot_point, len(points) - 1)
        shown = self._short_names(state.skeleton)
        imgui.set_next_item_width(160 * self.scale)
        if imgui.begin_combo("plotted point", shown[points[self.plot_point]]):
            for k, p in enumerate(points):
                if imgui.selectable(shown[p], k == self.plot_point)[0]:
                    self.plot_point = k
            imgui.end_combo()
        fps = state.edit.rate if state.edit is not None else state.fps
        sig = contact_signals(state.skeleton, state.motion, points[self.plot_point], fps)
        c = state.cleanup
        frames = np.arange(sig.height_m.size, dtype=np.float64)
        top_h = max(float(np.percentile(sig.height_m, 95)), 2.0 * c.height)
        top_v = max(float(np.percentile(sig.speed_mps, 95)), 2.0 * c.speed)
        if self._plot_held and self._plot_top is not None:  # a line is dragged: the axes stay put under it
            top_h, top_v = self._plot_top
        self._plot_top = (top_h, top_v)
        flags = implot.Flags_.no_menus | implot.Flags_.no_box_select
        if implot.begin_plot("##contacts", imgui.ImVec2(-1, 170 * self.scale), flags):
            implot.setup_axis(implot.ImAxis_.x1, "frame")
            implot.setup_axis(implot.ImAxis_.y1, "height (m)")
            implot.setup_axis(implot.ImAxis_.y2, "speed (m/s)", implot.AxisFlags_.opposite)
            implot.setup_axis_limits(implot.ImAxis_.x1, 0.0, max(float(frames[-1]), 1.0), implot.Cond_.always)
            implot.setup_axis_limits(implot.ImAxis_.y1, 0.0, top_h, implot.Cond_.always)
            implot.setup_axis_limits(implot.ImAxis_.y2, 0.0, top_v, implot.Cond_.always)
            implot.set_axes(implot.ImAxis_.x1, implot.ImAxis_.y1)
            implot.plot_line("height", frames, np.asarray(sig.height_m, dtype=np.float64))
            moved, h, _, _, held_h = implot.drag_line_y(1, float(c.height), HEIGHT_LINE, 1.5, 0, False, False, False)
            implot.set_axes(implot.ImAxis_.x1, implot.ImAxis_.y2)
            implot.plot_line("speed", frames, np.asarray(sig.speed_mps, dtype=np.float64))
            moved_v, v, _, _, held_v = implot.drag_line_y(2, float(c.speed), SPEED_LINE, 1.5, 0, False, False, False)
            if self.probe.path is not None:
                mid = float(frames[-1]) / 2.0
                hp = implot.plot_to_pixels(mid, float(c.height), implot.ImAxis_.x1, implot.ImAxis_.y1)
                self.probe.value("motion.contact_plot.height_line", {"px": [hp.x, hp.y]})
            implot.end_plot()
            self._plot_held = bool(held_h or held_v)
            new = c
            if moved:
                new = replace(new, height=round(float(np.clip(h, *it.CLEANUP_RANGES["height"])), 3))
            if moved_v:
                new = replace(new, speed=round(float(np.clip(v, *it.CLEANUP_RANGES["speed"])), 2))
            if new != c:
                out.append(it.SetCleanupSettings(new))
        self.probe.item("motion.contact_plot")
        self.probe.value(
            "motion.contact_plot.data",
            {
                "point": sig.point,
                "frames": int(sig.height_m.size),
                "height": c.height,
                "speed": c.speed,
                "y_max": [self._plot_top[0], self._plot_top[1]],
            },
        )
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip) and not self._plot_held:
            imgui.set_tooltip(PLOT_TIP)

    def _edits(self, state: ViewerState, out: list[it.Intent]) -> None:
        """Clean foot skate and Key pose, the list of edits, Save edits, show original."""
        assert state.edit is not None
        self._checkbox(
            "Show original",
            "motion.show_original",
            state.show_original,
            "Draw the unedited pose of this frame as a translucent ghost",
            it.ShowOriginal,
            out,
        )
        opened = self._tree("Clean foot skate##clean", "motion.clean_settings")
        if opened:
            self._foot_points(state, out)
            c = state.cleanup
            ranges = it.CLEANUP_RANGES
            # The values as shown (the sliders hold float32): what the user reads is what is used.
            _, blend = imgui.slider_float("blend (s)", c.blend, *ranges["blend"], "%.2f")
            _, height = imgui.slider_float("height (m)", c.height, *ranges["height"], "%.3f")
            self.probe.item("motion.clean.height", text=f"{c.height:g}")
            _, speed = imgui.slider_float("speed (m/s)", c.speed, *ranges["speed"], "%.2f")
            self.probe.item("motion.clean.speed", text=f"{c.speed:g}")
            _, root = imgui.checkbox("move the root too", c.root)
            new = replace(c, blend=round(blend, 2), height=round(height, 3), speed=round(speed, 2), root=root)
            if new != c:
                out.append(it.SetCleanupSettings(new))
            self._contact_plot(state, out)
            if self.probe.record("motion.clean", imgui.button("Clean foot skate")):
                out.append(state.cleanup)
            if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
                imgui.set_tooltip(
                    "Hold each planted foot as one rigid body on the point it stands on (ball, else toe tip);\n"
                    "each leg moves alone, its knee keeping its bend; the root drops only when 'move the root\n"
                    "too' is on and a foot is out of reach; the feet are brought on and off over the blend time"
                )
            imgui.tree_pop()
        imgui.push_text_wrap_pos(0.0)  # wrapped at the panel's edge, never cut
        for k, r in enumerate(state.edit_reports):
            if isinstance(r, CleanupReport):
                imgui.text_colored(
                    DIM_COLOR,
                    f"slide {r.slide_before_mm:.3g} -> {r.slide_after_mm:.3g} mm/frame, "
                    f"{r.contacts.n_spans} spans, {r.changed_frames} frames",
                )
                self.probe.item(f"motion.cleanup_report.{k}")
        imgui.pop_text_wrap_pos()
        if self.probe.record("motion.key", imgui.button("Key pose")):
            out.append(it.KeyCurrentPose())
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip("Keep the pose posed on this frame (its targets), faded in and out over the window")
        imgui.same_line()
        imgui.set_next_item_width(-1)
        changed, w = self.probe.record(
            "motion.key_window", imgui.slider_int("##key_window", state.key_window, 0, 240, "window \u00b1%d frames")
        )
        if changed:
            out.append(it.SetKeyWindow(w))
        for i, op in enumerate(state.edit.ops):
            if self.probe.record(f"motion.edit.{i}.remove", imgui.small_button(f"x##edit{i}")):
                out.append(it.RemoveEdit(i))
            imgui.same_line()
            clicked, _ = self.probe.record(
                f"motion.edit.{i}", imgui.selectable(f"{i + 1}. {describe(op)}##edit{i}", False)
            )
            if clicked and isinstance(op, KeyPose):
                out.append(it.SetFrame(state.edit.original.index_of_frame(op.frame)))
            if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
                imgui.set_tooltip(f"{i + 1}. {describe(op)}")  # the whole line, however narrow the panel
        if self.probe.record("motion.save_edits", imgui.button("Save edits (Ctrl+S)")):
            out.append(it.SaveEdits())
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip(
                "Write the list of edits beside the motion (walk.amc -> walk.edits.json);\n"
                "loading the motion again reopens them"
            )
