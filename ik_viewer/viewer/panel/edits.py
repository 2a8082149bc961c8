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

HEIGHT_LINE = imgui.ImVec4(0.37, 0.76, 0.42, 1.0)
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
            if imgui.small_button("Defaults"):
                out.append(it.SetFootPoints(None))
            self.probe.item("motion.foot_points.defaults")
        if imgui.begin_popup("##foot_points"):
            chosen = set(current)
            choices = foot_point_choices(skel)
            imgui.text_colored(DIM_COLOR, "a point is a bone's end: the shin's is the ankle")
            imgui.begin_child("##foot_point_list", imgui.ImVec2(260 * self.scale, 300 * self.scale))
            for name in choices:
                changed, on = imgui.checkbox(f"{shown[name]}##fp", name in chosen)
                self.probe.item(f"motion.foot_points.{name}", text="on" if name in chosen else "off")
                if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
                    imgui.set_tooltip(name)
                if changed:
                    picked = chosen | {name} if on else chosen - {name}
                    if picked:  # at least one point; the kept ones in their order, a new one after them
                        kept = tuple(n for n in current if n in picked)
                        out.append(it.SetFootPoints(kept + tuple(n for n in choices if n in picked and n not in kept)))
            imgui.end_child()
            imgui.end_popup()

    def _contact_plot(self, state: ViewerState) -> None:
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
        fps = state.edit.fps if state.edit is not None else state.fps
        sig = contact_signals(state.skeleton, state.motion, points[self.plot_point], fps)
        c = self.cleanup
        frames = np.arange(sig.height_m.size, dtype=np.float64)
        top_h = max(float(np.percentile(sig.height_m, 95)), 2.0 * c.height)
        top_v = max(float(np.percentile(sig.speed_mps, 95)), 2.0 * c.speed)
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
            moved, h, *_ = implot.drag_line_y(1, float(c.height), HEIGHT_LINE, 1.5)
            implot.set_axes(implot.ImAxis_.x1, implot.ImAxis_.y2)
            implot.plot_line("speed", frames, np.asarray(sig.speed_mps, dtype=np.float64))
            moved_v, v, *_ = implot.drag_line_y(2, float(c.speed), SPEED_LINE, 1.5)
            implot.end_plot()
            if moved:
                self.cleanup = replace(c, height=round(float(np.clip(h, 0.005, 0.2)), 3))
            if moved_v:
                self.cleanup = replace(self.cleanup, speed=round(float(np.clip(v, 0.05, 2.0)), 2))
        self.probe.item("motion.contact_plot")
        self.probe.value(
            "motion.contact_plot.data",
            {"point": sig.point, "frames": int(sig.height_m.size), "height": c.height, "speed": c.speed},
        )
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip(
                "A point is planted while it is below the height line and slower than the speed line\n"
                "(it enters a contact below 70 % of both); drag a line to set that threshold"
            )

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
            c = self.cleanup
            # The values as shown (the sliders hold float32): what the user reads is what is used.
            _, blend = imgui.slider_float("blend (s)", c.blend, 0.0, 0.5, "%.2f")
            _, height = imgui.slider_float("height (m)", c.height, 0.005, 0.2, "%.3f")
            self.probe.item("motion.clean.height", text=f"{c.height:g}")
            _, speed = imgui.slider_float("speed (m/s)", c.speed, 0.05, 2.0, "%.2f")
            self.probe.item("motion.clean.speed", text=f"{c.speed:g}")
            _, root = imgui.checkbox("move the root too", c.root)
            self.cleanup = replace(c, blend=round(blend, 2), height=round(height, 3), speed=round(speed, 2), root=root)
            self._contact_plot(state)
            if imgui.button("Clean foot skate"):
                out.append(self.cleanup)
            self.probe.item("motion.clean")
            if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
                imgui.set_tooltip(
                    "Hold each planted ball and toe at one place per contact: each leg moves alone, the root\n"
                    "drops only where a pin is out of reach; the feet are brought on and off over the blend time"
                )
            imgui.tree_pop()
        for r in state.edit_reports:
            if isinstance(r, CleanupReport):
                imgui.text_colored(
                    DIM_COLOR,
                    f"slide {r.slide_before_mm:.3g} -> {r.slide_after_mm:.3g} mm/frame, "
                    f"{r.contacts.n_spans} spans, {r.changed_frames} frames",
                )
        if imgui.button("Key pose"):
            out.append(it.KeyCurrentPose())
        self.probe.item("motion.key")
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip("Keep the pose posed on this frame (its targets), faded in and out over the window")
        imgui.same_line()
        imgui.set_next_item_width(-1)
        changed, w = imgui.slider_int("##key_window", state.key_window, 0, 240, "window \u00b1%d frames")
        self.probe.item("motion.key_window")
        if changed:
            out.append(it.SetKeyWindow(w))
        for i, op in enumerate(state.edit.ops):
            if imgui.small_button(f"x##edit{i}"):
                out.append(it.RemoveEdit(i))
            self.probe.item(f"motion.edit.{i}.remove")
            imgui.same_line()
            if imgui.selectable(f"{i + 1}. {describe(op)}##edit{i}", False)[0] and isinstance(op, KeyPose):
                out.append(it.SetFrame(state.edit.original.index_of_frame(op.frame)))
            self.probe.item(f"motion.edit.{i}")
        if imgui.button("Save edits (Ctrl+S)"):
            out.append(it.SaveEdits())
        self.probe.item("motion.save_edits")
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip(
                "Write the list of edits beside the motion (walk.amc -> walk.edits.json);\n"
                "loading the motion again reopens them"
            )
