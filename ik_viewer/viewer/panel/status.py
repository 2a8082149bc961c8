"""The status bar along the bottom of the window (always in view) and the unsaved-edits prompt."""

from __future__ import annotations

from imgui_bundle import imgui

from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.editing import can_save_edits
from ik_viewer.viewer.state import ViewerState

from .base import DIM_COLOR, ERROR_COLOR, PanelBase

UNSAVED_COLOR = imgui.ImVec4(1.0, 0.78, 0.35, 1.0)
BAR_FLAGS = (
    imgui.WindowFlags_.no_title_bar
    | imgui.WindowFlags_.no_resize
    | imgui.WindowFlags_.no_move
    | imgui.WindowFlags_.no_collapse
    | imgui.WindowFlags_.no_scrollbar
    | imgui.WindowFlags_.no_saved_settings
    | imgui.WindowFlags_.no_focus_on_appearing
)
"""The status bar's and the strip's windows: fixed, no title, never in the ini file."""


class StatusSection(PanelBase):
    """The status bar: the error (with Dismiss) or the last message, whole; the unsaved marker."""

    def _status_bar(self, state: ViewerState, rect: Viewport, out: list[it.Intent]) -> None:
        """The bar at ``rect``; it measures its text, and the next frame's layout gives it that height."""
        imgui.set_next_window_pos(imgui.ImVec2(rect.x, rect.y))
        imgui.set_next_window_size(imgui.ImVec2(rect.width, rect.height))
        imgui.push_style_var(imgui.StyleVar_.window_padding, imgui.ImVec2(8 * self.scale, 4 * self.scale))
        imgui.begin("##status_bar", None, BAR_FLAGS)
        if state.unsaved:
            imgui.text_colored(UNSAVED_COLOR, "* unsaved edits")
            self.probe.item("status.unsaved")
            if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
                imgui.set_tooltip("The edits changed since they were opened or saved: Ctrl+S saves them")
            imgui.same_line()
        if state.error:
            if imgui.small_button("Dismiss"):
                out.append(it.DismissError())
            self.probe.item("status.dismiss")
            imgui.same_line()
        text = state.error or state.message or ""
        imgui.push_text_wrap_pos(0.0)  # wrap at the bar's edge: the whole text, as tall as it needs
        imgui.text_colored(ERROR_COLOR if state.error else DIM_COLOR, f"Error: {text}" if state.error else text)
        imgui.pop_text_wrap_pos()
        if state.error:
            self.probe.item("error", text=state.error)
        self.probe.item("status", text=text)
        needed = imgui.get_cursor_pos_y() + imgui.get_style().window_padding.y - imgui.get_style().item_spacing.y
        self.status_height = float(max(needed, imgui.get_frame_height() + 8 * self.scale))
        pos = imgui.get_window_pos()
        self.probe.value("status.bar", {"rect": [pos.x, pos.y, pos.x + rect.width, pos.y + rect.height]})
        imgui.end()
        imgui.pop_style_var()

    def _unsaved_prompt(self, state: ViewerState, left: float, height: float, out: list[it.Intent]) -> None:
        """Save, discard or cancel, before a load or a quit would drop the unsaved edits."""
        doing = "quitting" if isinstance(state.unsaved_prompt, it.Quit) else "loading another file"
        imgui.set_next_window_focus()
        _, still_open = self._begin_over_scene("Unsaved edits##unsaved", left, height, 460, None)
        n = len(state.edit.ops) if state.edit is not None else 0
        if state.retarget is not None:  # no file yet: Output > Save motion writes it
            imgui.text_wrapped(f"The retargeted motion is not saved (Output > Save motion). Drop it before {doing}?")
        else:
            imgui.text_wrapped(f"The motion has {n} edit(s) that are not saved. Save them before {doing}?")
        can_save = can_save_edits(state.motion_path)
        imgui.begin_disabled(not can_save)
        if imgui.button("Save"):
            out.append(it.AnswerUnsaved("save"))
        imgui.end_disabled()
        self.probe.item("unsaved.save")
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip | imgui.HoveredFlags_.allow_when_disabled):
            imgui.set_tooltip(
                "Save the edits beside the motion (.edits.json), then go on"
                if can_save
                else "The bundled motion has no file to save edits beside: use Output > Save motion"
            )
        imgui.same_line()
        if imgui.button("Discard"):
            out.append(it.AnswerUnsaved("discard"))
        self.probe.item("unsaved.discard")
        imgui.same_line()
        if imgui.button("Cancel") or not still_open:
            out.append(it.AnswerUnsaved("cancel"))
        self.probe.item("unsaved.cancel")
        imgui.end()
