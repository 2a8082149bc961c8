"""The top of the panel: the file name (``*``: unsaved edits), fps, Help, Undo and Redo; the help window."""

from __future__ import annotations

from pathlib import Path

from imgui_bundle import imgui

from ik_viewer.viewer import intents as it
from ik_viewer.viewer.interaction import CONTROLS, plain
from ik_viewer.viewer.state import ViewerState

from .base import DIM_COLOR, PanelBase


class HeaderSection(PanelBase):
    """The header, and the list of mouse actions and keys over the scene."""

    def _header(self, state: ViewerState, out: list[it.Intent]) -> None:
        name = Path(state.motion_path or state.skeleton_path).name
        self.probe.text(
            "header.title", f"{'* ' if state.unsaved else ''}{name}  ({len(state.skeleton.bones)} bones)", text=name
        )
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            files = [state.skeleton_path] + ([state.motion_path] if state.motion_path else [])
            note = "\n* the edits are not saved (Ctrl+S)" if state.unsaved else ""
            imgui.set_tooltip("\n".join(str(Path(f).absolute()) for f in files) + note)
        imgui.text_colored(DIM_COLOR, f"{state.fps_measured:5.1f} fps")
        imgui.same_line()
        if self.probe.record("help.button", imgui.small_button("Hide help (F1)" if state.show_help else "Help (F1)")):
            out.append(it.ToggleHelp())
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
        imgui.separator()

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
