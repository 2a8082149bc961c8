"""The status bar along the bottom of the window (always in view) and the unsaved-edits prompt."""

from __future__ import annotations

from pathlib import Path

from imgui_bundle import imgui

from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.editing import can_save_edits
from ik_viewer.viewer.outputs import output_names
from ik_viewer.viewer.state import ViewerState

from .base import DIM_COLOR, ERROR_COLOR, PanelBase

UNSAVED_COLOR = imgui.ImVec4(1.0, 0.78, 0.35, 1.0)
UNSAVED_POPUP = "Unsaved work##unsaved"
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
            self.probe.text("status.unsaved", "* unsaved edits", UNSAVED_COLOR)
            if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
                imgui.set_tooltip("The edits changed since they were opened or saved: Ctrl+S saves them")
            imgui.same_line()
        if state.error:
            if self.probe.record("status.dismiss", imgui.small_button("Dismiss")):
                out.append(it.DismissError())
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
        """Save, discard or cancel (Esc), before a load, a retarget, Back to source or a quit would drop
        the unsaved work; a modal popup over the scene. Save always works: the edits beside the motion,
        or, with no file to save them beside, the whole motion where Save as... says."""
        if (self._browse is not None and self._browse_for == "unsaved") or self._confirm is not None:
            return  # its Save as... browser is open, or the question before replacing a file (one modal at a time)
        if not imgui.is_popup_open(UNSAVED_POPUP):
            imgui.open_popup(UNSAVED_POPUP)
        right = imgui.get_io().display_size.x
        imgui.set_next_window_pos(
            imgui.ImVec2((left + right) / 2, height / 2), imgui.Cond_.always, imgui.ImVec2(0.5, 0.5)
        )
        imgui.set_next_window_size(imgui.ImVec2(min(480 * self.scale, max(right - left - 24, 200)), 0))
        if not imgui.begin_popup_modal(UNSAVED_POPUP, None, imgui.WindowFlags_.always_auto_resize)[0]:
            return
        imgui.text_wrapped(unsaved_question(state))
        beside = can_save_edits(state.motion_path) and state.retarget is None
        if self.probe.record("unsaved.save", imgui.button("Save" if beside else "Save as...")):
            if beside:
                out.append(it.AnswerUnsaved("save"))
            else:
                self._open_save_browser("unsaved", self.motion_save_path or output_names(state).motion)
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip(
                "Save the edits beside the motion (.edits.json), then go on"
                if beside
                else "This motion has no file of its own to keep edits beside: save the whole motion, then go on"
            )
        imgui.same_line()
        if self.probe.record("unsaved.discard", imgui.button("Discard")):
            out.append(it.AnswerUnsaved("discard"))
        imgui.same_line()
        if self.probe.record("unsaved.cancel", imgui.button("Cancel")) or imgui.is_key_pressed(imgui.Key.escape):
            out.append(it.AnswerUnsaved("cancel"))
        imgui.text_colored(DIM_COLOR, "Esc cancels")
        if state.unsaved_prompt is None:
            imgui.close_current_popup()
        imgui.end_popup()


def _doing(pending: it.Intent | None) -> str:
    """What the prompt's action is about to do, in words."""
    match pending:
        case it.Quit():
            return "quitting"
        case it.LeaveRetarget():
            return "going back to the source"
        case it.RetargetTo(path):
            return f"retargeting onto {Path(path).name}"
        case it.LoadSkeleton(path) | it.LoadMotion(path):
            return f"loading {Path(path).name}"
        case it.LoadFiles(paths):
            return f"loading {', '.join(Path(p).name for p in paths)}"
    return "going on"


def unsaved_question(state: ViewerState) -> str:
    """The unsaved-work prompt's question: what would be dropped, and by what."""
    doing = _doing(state.unsaved_prompt)
    n = len(state.edit.ops) if state.edit is not None else 0
    session = state.retarget
    if session is not None:
        frames = len(state.motion) if state.motion is not None else 0
        edits = f" and its {n} edit(s)" if n else ""
        return (
            f"The retargeted motion ({frames} frames on {Path(session.target_path).name}, with its bone map"
            f"{edits}) is not saved. Save it before {doing}, or drop it?"
        )
    name = Path(state.motion_path or state.skeleton_path).name
    return f"{name} has {n} edit(s) that are not saved. Save them before {doing}, or drop them?"
