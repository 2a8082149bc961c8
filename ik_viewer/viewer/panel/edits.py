"""The motion's edits in the Motion section: show original, foot-skate cleanup, keys, the list, Save edits."""

from __future__ import annotations

from dataclasses import replace

from imgui_bundle import imgui

from ik_viewer.edit import CleanupReport, KeyPose
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.editing import describe
from ik_viewer.viewer.state import ViewerState

from .base import DIM_COLOR, PanelBase


class EditsSection(PanelBase):
    """The edits in the Motion section."""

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
        opened = imgui.tree_node("Clean foot skate##clean")
        self.probe.item("motion.clean_settings")
        if opened:
            c = self.cleanup
            # The values as shown (the sliders hold float32): what the user reads is what is used.
            _, blend = imgui.slider_float("blend (s)", c.blend, 0.0, 0.5, "%.2f")
            _, height = imgui.slider_float("height (m)", c.height, 0.005, 0.2, "%.3f")
            _, speed = imgui.slider_float("speed (m/s)", c.speed, 0.05, 2.0, "%.2f")
            _, root = imgui.checkbox("move the root too", c.root)
            self.cleanup = replace(c, blend=round(blend, 2), height=round(height, 3), speed=round(speed, 2), root=root)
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
        changed, w = imgui.slider_int("##key_window", state.key_window, 0, 240, "window +-%d frames")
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
