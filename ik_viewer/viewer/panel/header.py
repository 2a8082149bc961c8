"""The top of the panel: the skeleton's name, fps, Help, Undo and Redo, the status line; the help window."""

from __future__ import annotations

from pathlib import Path

from imgui_bundle import imgui

from ik_viewer.viewer import intents as it
from ik_viewer.viewer.interaction import CONTROLS, plain
from ik_viewer.viewer.state import ViewerState

from .base import DIM_COLOR, ERROR_COLOR, PanelBase


class HeaderSection(PanelBase):
    """The header and the status line, and the list of mouse actions and keys over the scene."""

    def _header(self, state: ViewerState, out: list[it.Intent]) -> None:
        name = state.skeleton.name or Path(state.skeleton_path).name
        imgui.text(f"{name}  ({len(state.skeleton.bones)} bones)")
        imgui.text_colored(DIM_COLOR, f"{state.fps_measured:5.1f} fps")
        imgui.same_line()
        if imgui.small_button("Hide help (F1)" if state.show_help else "Help (F1)"):
            out.append(it.ToggleHelp())
        self.probe.item("help.button")
        for label, key, depth, intent in (
            ("Undo", "undo", state.undo_depth, it.Undo()),
            ("Redo", "redo", state.redo_depth, it.Redo()),
        ):
            imgui.same_line()
            imgui.begin_disabled(depth == 0)
            if imgui.small_button(f"{label}##{key}"):
                out.append(intent)
            imgui.end_disabled()
            self.probe.item(f"history.{key}", text=str(depth))
            if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip | imgui.HoveredFlags_.allow_when_disabled):
                keys = "Ctrl+Z" if key == "undo" else "Ctrl+Shift+Z or Ctrl+Y"
                imgui.set_tooltip(f"{label} ({keys}): {depth} step(s)")
        self._status_line(state, out)
        imgui.separator()

    def _status_line(self, state: ViewerState, out: list[it.Intent]) -> None:
        """The error or the last message, in a box of fixed height: a message never moves the widgets below.

        A text too long for two lines is cut; its tooltip shows it whole.
        """
        line = imgui.get_text_line_height_with_spacing()
        imgui.begin_child("##status", imgui.ImVec2(0, 2 * line))
        text = state.error or state.message or ""
        if state.error:
            if imgui.small_button("Dismiss"):
                out.append(it.DismissError())
            imgui.same_line()
        imgui.push_text_wrap_pos(0.0)
        imgui.text_colored(ERROR_COLOR if state.error else DIM_COLOR, f"Error: {text}" if state.error else text)
        imgui.pop_text_wrap_pos()
        if state.error:
            self.probe.item("error", text=state.error)
        if text and imgui.is_window_hovered():
            imgui.set_tooltip(text)
        imgui.end_child()
        self.probe.item("status")

    def _help(self, left: float, height: float, out: list[it.Intent]) -> None:
        """The list of mouse actions and keys (:data:`~ik_viewer.viewer.interaction.CONTROLS`) over the scene."""
        _, still_open = self._begin_over_scene("Mouse and keys##help", left, height, 640, None)
        if imgui.begin_table("##controls", 2, imgui.TableFlags_.row_bg | imgui.TableFlags_.borders_inner_h):
            imgui.table_setup_column("Input", imgui.TableColumnFlags_.width_stretch, 0.4)
            imgui.table_setup_column("Action", imgui.TableColumnFlags_.width_stretch, 0.6)
            imgui.table_headers_row()
            for what, does in CONTROLS:
                imgui.table_next_row()
                imgui.table_set_column_index(0)
                imgui.text_wrapped(plain(what))
                imgui.table_set_column_index(1)
                imgui.text_wrapped(plain(does))
            imgui.end_table()
        imgui.text_colored(DIM_COLOR, "The mouse goes to the panel first whenever it is over it or typing.")
        pos, size = imgui.get_window_pos(), imgui.get_window_size()
        rect = [round(pos.x, 1), round(pos.y, 1), round(pos.x + size.x, 1), round(pos.y + size.y, 1)]
        self.probe.value("help", {"rect": rect, "rows": [[plain(a), plain(b)] for a, b in CONTROLS]})
        imgui.end()
        if not still_open:
            out.append(it.ShowHelp(False))
