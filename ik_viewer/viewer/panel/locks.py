"""The DOF locks section: the bone tree with a checkbox per DOF and a stiffness slider per bone."""

from __future__ import annotations

from imgui_bundle import imgui

from ik_viewer.ik.stiffness import default_stiffness
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.state import ViewerState

from .base import PanelBase

# The DOF-lock checkboxes: light boxes with a border on the dark panel, ticked in the
# blue of locked bones (imgui's default boxes are dark blue on dark grey).
LOCK_BOX = imgui.ImVec4(0.33, 0.35, 0.41, 1.0)
LOCK_BOX_HOVERED = imgui.ImVec4(0.43, 0.46, 0.54, 1.0)
LOCK_BOX_BORDER = imgui.ImVec4(0.62, 0.64, 0.70, 1.0)
LOCK_CHECK = imgui.ImVec4(0.45, 0.65, 1.0, 1.0)
STIFFNESS_RANGE = (1.0, 1000.0)
STIFFNESS_DRAG_PX = 300.0
"""Unscaled pixels of a drag from one end of the stiffness range to the other (logarithmic: 1 to 10 is a third)."""


class LocksSection(PanelBase):
    """The DOF locks section (a part of :class:`~ik_viewer.viewer.panel.Panel`)."""

    def _locks(self, state: ViewerState, out: list[it.Intent]) -> None:
        if not self._section("DOF locks", "locks", True):
            return
        if imgui.small_button("Lock all"):
            out.append(it.LockAll())
        imgui.same_line()
        if imgui.small_button("Unlock all"):
            out.append(it.UnlockAll())
        skel = state.skeleton
        path = set(skel.ancestors(skel.index(state.end_bone)))
        open_path = self._open_chain_for != state.end_bone
        children = [skel.children(i) for i in range(len(skel.bones))]
        style = imgui.get_style()
        indent = 7 * self.scale
        gap = 4 * self.scale  # between the DOF checkboxes of a bone
        box = imgui.get_frame_height() + style.item_inner_spacing.x + imgui.calc_text_size("rz").x
        dof_w = 3 * box + 2 * gap + 2
        stiff_w = max(58 * self.scale, imgui.calc_text_size("Stiffness").x + 2 * style.cell_padding.x + 2)
        bone_w = self._bone_column_width(state, indent)
        avail = imgui.get_content_region_avail().x
        flags = imgui.TableFlags_.row_bg | imgui.TableFlags_.borders_inner_v
        # Every bone's whole name: when the panel is too narrow for the deepest one, the table
        # scrolls sideways (as tall as its rows were last drawn) rather than cut the names.
        scroll = bone_w + dof_w + stiff_w + 6 * style.cell_padding.x + 4 > avail
        size = imgui.ImVec2(0, 0)
        if scroll:
            flags |= imgui.TableFlags_.scroll_x
            size = imgui.ImVec2(0, self._locks_height or 20 * imgui.get_frame_height_with_spacing())
        top = imgui.get_cursor_screen_pos().y
        if not imgui.begin_table("##locks", 3, flags, size):
            return
        self._open_chain_for = state.end_bone  # the path was opened (when it changed) in a table drawn
        stiffness = self._stiffness_of(state)
        bottom = [top]
        imgui.push_style_var(imgui.StyleVar_.indent_spacing, indent)
        imgui.push_style_var(imgui.StyleVar_.frame_border_size, 1.0)
        for col, value in (
            (imgui.Col_.frame_bg, LOCK_BOX),
            (imgui.Col_.frame_bg_hovered, LOCK_BOX_HOVERED),
            (imgui.Col_.frame_bg_active, LOCK_BOX_HOVERED),
            (imgui.Col_.border, LOCK_BOX_BORDER),
            (imgui.Col_.check_mark, LOCK_CHECK),
        ):
            imgui.push_style_color(col, value)
        if scroll:
            imgui.table_setup_column("Bone", imgui.TableColumnFlags_.width_fixed, bone_w)
        else:
            imgui.table_setup_column("Bone", imgui.TableColumnFlags_.width_stretch)
        imgui.table_setup_column("Locked DOFs", imgui.TableColumnFlags_.width_fixed, dof_w)
        imgui.table_setup_column("Stiffness", imgui.TableColumnFlags_.width_fixed, stiff_w)
        imgui.table_headers_row()
        self.probe.item("locks.headers")
        shown = self._short_names(skel)

        def node(i: int) -> None:
            b = skel.bones[i]
            if b.helper:  # a BVH reader's helper (no DOFs): its joints hang from the joint above
                for c in children[i]:
                    node(c)
                return
            imgui.table_next_row()
            imgui.table_set_column_index(0)
            tflags = imgui.TreeNodeFlags_.span_avail_width
            if not any(not skel.bones[c].helper or children[c] for c in children[i]):
                tflags |= imgui.TreeNodeFlags_.leaf
            if open_path and i in path and children[i]:
                imgui.set_next_item_open(True, imgui.Cond_.always)
            opened = self.probe.record(
                f"locks.{b.name}", imgui.tree_node_ex(f"{shown[b.name]}##node{i}", tflags), text=shown[b.name]
            )
            if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
                imgui.set_tooltip(b.name)
            imgui.table_set_column_index(1)
            for k, d in enumerate(b.dofs):
                if k % 3:  # three per line: the root's six take two lines
                    imgui.same_line(0.0, gap)
                locked = state.is_locked(b.name, d)
                changed, value = self.probe.record(
                    f"locks.{b.name}.{d}", imgui.checkbox(f"{d}##{b.name}", locked), text="on" if locked else "off"
                )
                if changed:
                    out.append(it.SetLock(b.name, d, value))
            if b.dofs:
                imgui.table_set_column_index(2)
                self._stiffness_field(b.name, stiffness.get(b.name, 1.0), out)
            bottom[0] = max(bottom[0], imgui.get_item_rect_max().y)
            if opened:
                for c in children[i]:
                    node(c)
                imgui.tree_pop()

        node(0)
        imgui.pop_style_color(5)
        imgui.pop_style_var(2)
        imgui.end_table()
        if scroll:  # next frame's height: the rows as drawn, the header, the sideways scrollbar
            self._locks_height = bottom[0] - top + 2 * style.cell_padding.y + style.scrollbar_size + 2
        self.probe.value("locks.table", {"scroll_x": scroll, "bone_column": bone_w})

    def _bone_column_width(self, state: ViewerState, indent: float) -> float:
        """The Bone column's width for the widest row when every node is open: its indent, the arrow
        and the short name (once per skeleton)."""
        skel = state.skeleton
        if self._bone_w_for[0] is skel and self._bone_w_for[1] == indent:
            return self._bone_w_for[2]
        shown = self._short_names(skel)
        depth = [0] * len(skel.bones)  # the tree's depth as drawn: a helper adds no level
        widest = 0.0
        for i in skel.fk_order:
            b = skel.bones[i]
            if b.parent >= 0:
                depth[i] = depth[b.parent] + (0 if skel.bones[b.parent].helper else 1)
            if not b.helper:
                widest = max(widest, depth[i] * indent + imgui.calc_text_size(shown[b.name]).x)
        width = widest + imgui.get_tree_node_to_label_spacing() + 2 * imgui.get_style().cell_padding.x
        self._bone_w_for = (skel, indent, width)
        return width

    def _stiffness_of(self, state: ViewerState) -> dict[str, float]:
        """Every bone's stiffness as the solver uses it: the user's, else the skeleton's default."""
        key = (id(state.skeleton), state.solver.spine_stiffness)
        if self._default_stiffness[0] != key:
            self._default_stiffness = (key, default_stiffness(state.skeleton, state.solver.spine_stiffness))
        return {**self._default_stiffness[1], **state.stiffness}

    def _stiffness_field(self, bone: str, value: float, out: list[it.Intent]) -> None:
        """A bone's stiffness: 1 moves as freely as any bone, more moves less.

        A logarithmic drag (:data:`STIFFNESS_DRAG_PX` pixels from 1 to 1000), Ctrl+click or a
        double-click to type a value.
        """
        imgui.set_next_item_width(-1)
        shown = self._stiffness_edit.get(bone, value)
        flags = imgui.SliderFlags_.logarithmic | imgui.SliderFlags_.always_clamp
        lo, hi = STIFFNESS_RANGE
        speed = (hi - lo) / (STIFFNESS_DRAG_PX * self.scale)
        changed, v = self.probe.record(
            f"locks.{bone}.stiffness",
            imgui.drag_float(f"##stiff_{bone}", shown, speed, lo, hi, "%.0f", flags),
            text=f"{value:g}",
        )
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip(
                f"Stiffness of {bone}: 1 moves freely, higher moves less (the spine is stiff by default).\n"
                "Drag sideways (log scale), or Ctrl+click to type a value"
            )
        if changed:
            self._stiffness_edit[bone] = round(v, 1)
        if imgui.is_item_deactivated_after_edit() and bone in self._stiffness_edit:
            out.append(it.SetStiffness(bone, self._stiffness_edit.pop(bone)))
        elif not imgui.is_item_active():
            self._stiffness_edit.pop(bone, None)
