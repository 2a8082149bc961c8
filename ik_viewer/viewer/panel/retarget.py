"""The Retarget section: Retarget... (a target skeleton from the file browser), the report, the bone
map table (a combo of source bones per target bone), Load map, Save map, Save retargeted motion,
Back to source."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from imgui_bundle import imgui

from ik_viewer.viewer import intents as it
from ik_viewer.viewer.controller.retarget import FOLDED_GROUPS, map_groups
from ik_viewer.viewer.layout import short_names
from ik_viewer.viewer.state import NO_BONE, RetargetSession, ViewerState

from .base import DIM_COLOR, PanelBase

MAP_ROWS_SHOWN = 9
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
        if self.probe.record("retarget.open", imgui.button("Retarget...")):
            self._open_browser(state, "retarget")
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip("Put the motion on another skeleton (.bvh or .asf); the source plays beside it")
        if session is None:
            imgui.same_line()
            imgui.text_colored(DIM_COLOR, "a .bvh or .asf target")
            return
        imgui.same_line()
        if self.probe.record("retarget.leave", imgui.button("Back to source")):
            out.append(it.LeaveRetarget())
        source = session.source
        imgui.push_text_wrap_pos(0.0)  # the report's lines wrap at the panel's edge, whatever their length
        imgui.text_colored(
            DIM_COLOR,
            f"{Path(source.motion_path or source.skeleton_path).name} -> {Path(session.target_path).name}",
        )
        self._report(session)
        imgui.pop_text_wrap_pos()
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
        if self.probe.record("retarget.save_map", imgui.button("Save map")):
            self._save_to(self.map_path, it.SaveBoneMap(self.map_path), out)
        imgui.same_line()
        if self.probe.record("retarget.save_map.as", imgui.button("Save map as...")):
            self._open_save_browser("map", self.map_path)
        imgui.set_next_item_width(-1)
        _, self.retarget_save_path = imgui.input_text("##retarget.save_motion", self.retarget_save_path)
        self.probe.item("retarget.save_motion.path", text=self.retarget_save_path)
        if self.probe.record("retarget.save_motion", imgui.button("Save retargeted motion")):
            self._save_to(self.retarget_save_path, it.SaveMotion(self.retarget_save_path), out)
        imgui.same_line()
        if self.probe.record("retarget.save_motion.as", imgui.button("Save as...##retargeted")):
            self._open_save_browser("retargeted", self.retarget_save_path)

    def _report(self, session: RetargetSession) -> None:
        r = session.report
        self.probe.text("retarget.report", f"scale {r.scale:.3f}, {r.frames} frames, {len(r.mapped)} segments mapped")
        imgui.text(f"feet slide {r.slide_source_mm:.2f} -> {r.slide_target_mm:.2f} mm per planted frame")
        self.probe.text("retarget.root_motion", r.root_motion_line(), text=r.root_motion_line())
        self.probe.text("retarget.limits", r.limits_line(), text=r.limits_line())
        if r.angle_p95_deg:
            worst = max(r.angle_p95_deg, key=lambda b: r.angle_p95_deg[b])
            line = f"segment angle p95: worst {r.angle_p95_deg[worst]:.1f} deg ({short_names([worst])[worst]})"
            self.probe.text("retarget.report.worst", line, text=line)

    def _map_table(self, state: ViewerState, session: RetargetSession, out: list[it.Intent]) -> None:
        """The map: a filter, then the rows by limb (the fingers folded), each a searchable combo of the
        source's bones and its p95 segment angle."""
        rows = dict(session.rows(state.skeleton))
        target_names = self._short_names(state.skeleton)
        src = session.source_skeleton
        source_names = short_names(b.name for b in src.bones)
        imgui.set_next_item_width(-1)
        self._map_filter.draw_with_hint("##map_filter", "filter bones (target or source)")
        self.probe.item("retarget.map.filter")
        filtering = self._map_filter.is_active()

        def shown(bone: str) -> bool:
            current = rows[bone]
            names = (bone, target_names.get(bone, bone), current or NO_BONE, source_names.get(current or "", ""))
            return not filtering or any(self._map_filter.pass_filter(n) for n in names if n)

        groups = [(g, [b for b in bones if shown(b)]) for g, bones in map_groups(state.skeleton, list(rows))]
        groups = [(g, bones) for g, bones in groups if bones]
        line = imgui.get_frame_height_with_spacing()
        flags = imgui.TableFlags_.row_bg | imgui.TableFlags_.borders_inner_v | imgui.TableFlags_.scroll_y
        size = imgui.ImVec2(0, line * (min(len(rows) + len(groups), MAP_ROWS_SHOWN) + 1.5))
        if not imgui.begin_table("##retarget_map", 4, flags, size):
            return
        imgui.table_setup_scroll_freeze(0, 1)
        imgui.table_setup_column("Target", imgui.TableColumnFlags_.width_stretch)
        imgui.table_setup_column("DOFs", imgui.TableColumnFlags_.width_fixed, 34 * self.scale)
        imgui.table_setup_column("Source", imgui.TableColumnFlags_.width_stretch)
        imgui.table_setup_column("p95", imgui.TableColumnFlags_.width_fixed, 34 * self.scale)
        imgui.table_headers_row()
        self.probe.item("retarget.map")
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip("p95: the 95th percentile over the frames of the angle between the segments, degrees")
        choices = [b.name for b in src.bones if not b.helper]
        for group, bones in groups:
            imgui.table_next_row()
            imgui.table_set_column_index(0)
            if filtering:
                imgui.set_next_item_open(True, imgui.Cond_.always)
            tflags = imgui.TreeNodeFlags_.span_all_columns | imgui.TreeNodeFlags_.label_span_all_columns
            if group not in FOLDED_GROUPS:
                tflags |= imgui.TreeNodeFlags_.default_open
            mapped = sum(1 for b in bones if rows[b])
            opened = imgui.tree_node_ex(f"{group}  ({mapped} of {len(bones)} mapped)##map_group_{group}", tflags)
            self.probe.item(f"retarget.map.group.{group}", text="open" if opened else "folded")
            if not opened:
                continue
            for bone in bones:
                self._map_row(state, session, bone, rows[bone], target_names, source_names, choices, out)
            imgui.tree_pop()
        imgui.end_table()

    def _map_row(
        self,
        state: ViewerState,
        session: RetargetSession,
        bone: str,
        current: str | None,
        target_names: dict[str, str],
        source_names: dict[str, str],
        choices: list[str],
        out: list[it.Intent],
    ) -> None:
        imgui.table_next_row()
        imgui.table_set_column_index(0)
        imgui.text(target_names.get(bone, bone))
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip(bone)
        imgui.table_set_column_index(1)
        imgui.text_colored(DIM_COLOR, str(len(state.skeleton.bone(bone).dofs)))
        imgui.table_set_column_index(2)
        imgui.set_next_item_width(-1)
        label = source_names.get(current, current) if current else NO_BONE
        if imgui.begin_combo(f"##map_{bone}", label, imgui.ComboFlags_.height_large):
            if imgui.is_window_appearing():
                self._combo_filter.clear()
                imgui.set_keyboard_focus_here()
            imgui.set_next_item_width(-1)
            self._combo_filter.draw_with_hint("##map_search", "type to search")
            self.probe.item("retarget.map.search")
            listed = 0
            for name in [None, *choices]:
                text = source_names.get(name, name) if name else NO_BONE
                if name is not None and not (
                    self._combo_filter.pass_filter(text) or self._combo_filter.pass_filter(name)
                ):
                    continue
                listed += 1
                key = f"retarget.map.choice.{name or NO_BONE}"
                clicked, _ = self.probe.record(key, imgui.selectable(f"{text}##{name}", name == current))
                if clicked and name != current:
                    out.append(it.SetRetargetBone(bone, name))
            self.probe.value("retarget.map.listed", {"n": listed})
            imgui.end_combo()
        self.probe.item(f"retarget.map.{bone}", text=current or NO_BONE)
        imgui.table_set_column_index(3)
        angle = session.angles_deg.get(bone)
        p95 = f"{angle:.0f}" if angle is not None else "-"
        self.probe.text(f"retarget.map.{bone}.p95", p95, DIM_COLOR, text=p95)
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip(
                f"{bone}: its segment is within {angle:.1f} deg of the source's in 95 % of the frames"
                if angle is not None
                else f"{bone} follows no source bone: it keeps its rest pose or a share of its chain's bend"
            )

    def _path_button(self, key: str, path: str, button: str) -> tuple[str, bool]:
        """A file name field and a button beside it: the name as typed, and whether it was pressed."""
        imgui.set_next_item_width(max(imgui.get_content_region_avail().x - imgui.calc_text_size(button).x - 24, 60))
        _, path = imgui.input_text(f"##{key}", path)
        imgui.same_line()
        pressed = bool(imgui.button(button))
        self.probe.item(key)
        return path, pressed
