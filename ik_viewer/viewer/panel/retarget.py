"""The Retarget section: Retarget... (a target skeleton from the file browser), the report, the bone
map table (a combo of source bones per target bone), Load map, Save map, Save retargeted motion,
Back to source."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from imgui_bundle import imgui

from ik_viewer.viewer import intents as it
from ik_viewer.viewer.layout import short_names
from ik_viewer.viewer.state import NO_BONE, RetargetSession, ViewerState

from .base import DIM_COLOR, PanelBase

MAP_ROWS_SHOWN = 12
"""Rows of the map table in view at once (the rest scroll)."""


class RetargetSection(PanelBase):
    """The Retarget section (a part of :class:`~ik_viewer.viewer.panel.Panel`)."""

    _open_browser: Callable[[ViewerState, str], None]  # the Files section's browser, for a target

    def _retarget(self, state: ViewerState, out: list[it.Intent]) -> None:
        if not self._section("Retarget", "retarget", False):
            return
        session = state.retarget
        if state.motion is None and session is None:
            imgui.text_colored(DIM_COLOR, "load a motion to put it on another skeleton")
            return
        if imgui.button("Retarget..."):
            self._open_browser(state, "retarget")
        self.probe.item("retarget.open")
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip("Put the motion on another skeleton (.bvh or .asf); the source plays beside it")
        if session is None:
            imgui.same_line()
            imgui.text_colored(DIM_COLOR, "a .bvh or .asf target")
            return
        imgui.same_line()
        if imgui.button("Back to source"):
            out.append(it.LeaveRetarget())
        self.probe.item("retarget.leave")
        source = session.source
        imgui.text_colored(
            DIM_COLOR,
            f"{Path(source.motion_path or source.skeleton_path).name} -> {Path(session.target_path).name}",
        )
        self._report(session)
        feet, hands = session.feet, session.hands
        tip = "Pin the target's feet on the source's planted spans"
        self._checkbox("Feet planted", "retarget.feet", feet, tip, lambda on: it.SetRetargetOptions(on, hands), out)
        imgui.same_line()
        tip = "Solve the target's hands onto the source's hand paths, scaled"
        self._checkbox("Hands", "retarget.hands", hands, tip, lambda on: it.SetRetargetOptions(feet, on), out)
        self._map_table(state, session, out)
        self.map_path, load = self._path_button("retarget.map_path", self.map_path, "Load map")
        if load:
            out.append(it.LoadBoneMap(self.map_path))
        imgui.same_line()
        if imgui.button("Save map"):
            out.append(it.SaveBoneMap(self.map_path))
        self.probe.item("retarget.save_map")
        self.retarget_save_path, save = self._path_button(
            "retarget.save_motion", self.retarget_save_path, "Save retargeted motion"
        )
        if save:
            out.append(it.SaveMotion(self.retarget_save_path))

    def _report(self, session: RetargetSession) -> None:
        r = session.report
        imgui.text(f"scale {r.scale:.3f}, {r.frames} frames, {len(r.mapped)} segments mapped")
        self.probe.item("retarget.report")
        imgui.text(f"feet slide {r.slide_source_mm:.2f} -> {r.slide_target_mm:.2f} mm per planted frame")
        if r.angle_p95_deg:
            worst = max(r.angle_p95_deg, key=lambda b: r.angle_p95_deg[b])
            imgui.text(f"segment angle p95: worst {r.angle_p95_deg[worst]:.1f} deg ({worst})")

    def _map_table(self, state: ViewerState, session: RetargetSession, out: list[it.Intent]) -> None:
        rows = session.rows(state.skeleton)
        line = imgui.get_frame_height_with_spacing()
        flags = imgui.TableFlags_.row_bg | imgui.TableFlags_.borders_inner_v | imgui.TableFlags_.scroll_y
        size = imgui.ImVec2(0, line * (min(len(rows), MAP_ROWS_SHOWN) + 1.5))
        if not imgui.begin_table("##retarget_map", 4, flags, size):
            return
        imgui.table_setup_scroll_freeze(0, 1)
        imgui.table_setup_column("Target", imgui.TableColumnFlags_.width_stretch)
        imgui.table_setup_column("DOFs", imgui.TableColumnFlags_.width_fixed, 46 * self.scale)
        imgui.table_setup_column("Source", imgui.TableColumnFlags_.width_stretch)
        imgui.table_setup_column("p95", imgui.TableColumnFlags_.width_fixed, 36 * self.scale)
        imgui.table_headers_row()
        self.probe.item("retarget.map")
        target_names = self._short_names(state.skeleton)
        src = session.source_skeleton
        source_names = short_names(b.name for b in src.bones)
        choices = [b.name for b in src.bones if not b.helper]
        for bone, current in rows:
            imgui.table_next_row()
            imgui.table_set_column_index(0)
            imgui.text(target_names.get(bone, bone))
            imgui.table_set_column_index(1)
            imgui.text_colored(DIM_COLOR, str(len(state.skeleton.bone(bone).dofs)))
            imgui.table_set_column_index(2)
            imgui.set_next_item_width(-1)
            shown = source_names.get(current, current) if current else NO_BONE
            if imgui.begin_combo(f"##map_{bone}", shown):
                for name in [None, *choices]:
                    label = source_names.get(name, name) if name else NO_BONE
                    if imgui.selectable(f"{label}##{name}", name == current)[0] and name != current:
                        out.append(it.SetRetargetBone(bone, name))
                imgui.end_combo()
            self.probe.item(f"retarget.map.{bone}", text=current or NO_BONE)
            imgui.table_set_column_index(3)
            angle = session.report.angle_p95_deg.get(bone)
            imgui.text_colored(DIM_COLOR, f"{angle:.0f}" if angle is not None else "")
        imgui.end_table()

    def _path_button(self, key: str, path: str, button: str) -> tuple[str, bool]:
        """A file name field and a button beside it: the name as typed, and whether it was pressed."""
        imgui.set_next_item_width(150 * self.scale)
        _, path = imgui.input_text(f"##{key}", path)
        imgui.same_line()
        pressed = bool(imgui.button(button))
        self.probe.item(key)
        return path, pressed
