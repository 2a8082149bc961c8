"""The Chain section: effector and start bone, the target's fields, the gizmo, orientation and pole targets."""

from __future__ import annotations

from collections.abc import Callable

from imgui_bundle import imgui

from ik_viewer import chain_start_bones
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.controller import default_pole_bone, default_pole_position
from ik_viewer.viewer.render.scene import chain_bones
from ik_viewer.viewer.state import ViewerState

from .base import DIM_COLOR, PanelBase


class ChainSection(PanelBase):
    """The Chain section (a part of :class:`~ik_viewer.viewer.panel.Panel`)."""

    def _chain(self, state: ViewerState, out: list[it.Intent]) -> None:
        if not self._section("Chain", "chain", True):
            return
        skel = state.skeleton
        self._short_names(skel)  # the combos show them
        names = [b.name for b in skel.bones if not b.helper]  # a BVH file's joints, an ASF's bones
        self._name_combo("Effector", "chain.effector", state.end_bone, names, it.SetEffector, out)
        starts = [n for n in chain_start_bones(skel, state.end_bone) if not skel.bone(n).helper]
        self._name_combo("Start bone", "chain.start", state.start_bone, starts, it.SetStart, out)
        self._target_fields(state, out)
        imgui.text("Gizmo")
        for mode, label, tip in (
            ("none", "none", "No gizmo: drag the green sphere freely"),
            ("move", "move target", "Arrows and squares on the target: move it along one axis or in one plane"),
            ("rotate", "rotate bone", "Rings on the effector bone: turn it directly (FK), within its DOFs and limits"),
        ):
            imgui.same_line()
            if (
                self.probe.record(
                    f"chain.gizmo.{mode}",
                    imgui.radio_button(f"{label}##gizmo", state.gizmo == mode),
                    text="on" if state.gizmo == mode else "off",
                )
                and state.gizmo != mode
            ):
                out.append(it.SetGizmo(mode))
            if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
                imgui.set_tooltip(tip)
        self._pose_targets(state, out)
        e = state.effector_position
        imgui.text_colored(DIM_COLOR, f"effector at {e[0]:.2f} {e[1]:.2f} {e[2]:.2f}")
        imgui.text_colored(DIM_COLOR, "drag the green sphere; click a bone to pick it")

    def _pose_targets(self, state: ViewerState, out: list[it.Intent]) -> None:
        """The effector's orientation target and the chain's pole target, on or off."""
        skel = state.skeleton
        self._checkbox(
            "Orientation",
            "chain.orientation",
            state.end_bone in state.orientations,
            "Hold the effector's rotation too (as it is now); with the move gizmo, its rings turn the goal",
            lambda on: it.SetOrientationTarget(state.end_bone, on),
            out,
        )
        chain = {skel.bones[i].name for i in chain_bones(skel, state.end_bone, state.start_bone)}
        poles = [b for b in state.poles if b in chain]
        bone = poles[0] if poles else default_pole_bone(skel, state.end_bone, state.start_bone)
        imgui.same_line()
        imgui.begin_disabled(bone is None)
        short = self._short_names(skel)
        changed, on = imgui.checkbox(f"Pole ({short.get(bone, bone)})" if bone else "Pole", bool(poles))
        imgui.end_disabled()
        self.probe.item("chain.pole", text="on" if poles else "off")
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip | imgui.HoveredFlags_.allow_when_disabled):
            imgui.set_tooltip(
                "A pole the elbow or knee bends towards (drag the purple sphere); it never costs the target"
                if bone
                else "This chain has no elbow or knee to bend"
            )
        if changed and bone is not None:
            if on:
                p = default_pole_position(state, bone)
                out.append(it.SetPole(bone, (float(p[0]), float(p[1]), float(p[2]))))
            else:
                out += [it.SetPole(b, None) for b in poles]

    def _target_fields(self, state: ViewerState, out: list[it.Intent]) -> None:
        """Target x, y, z as text fields: a click selects the number, typing replaces it.

        A field's value is sent when it is left after an edit (Enter, Tab or a
        click elsewhere), so a half-typed number never moves the target.
        """
        spacing = imgui.get_style().item_inner_spacing.x
        width = (imgui.calc_item_width() - 2 * spacing) / 3
        flags = imgui.InputTextFlags_.auto_select_all | imgui.InputTextFlags_.chars_scientific
        for k, axis in enumerate("xyz"):
            if k:
                imgui.same_line(0, spacing)
            imgui.set_next_item_width(width)
            shown = self._target_edit.get(k, float(state.target[k]))
            changed, v = self.probe.record(
                f"chain.target.{axis}", imgui.input_double(f"##target_{axis}", shown, 0.0, 0.0, "%.3f", flags)
            )
            if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
                imgui.set_tooltip(f"Target {axis}, file units: click and type a number, then Enter")
            if changed:
                self._target_edit[k] = v
            if imgui.is_item_deactivated_after_edit() and k in self._target_edit:
                xyz = [float(c) for c in state.target]
                xyz[k] = self._target_edit.pop(k)
                out.append(it.SetTarget((xyz[0], xyz[1], xyz[2])))
            elif not imgui.is_item_active():
                self._target_edit.pop(k, None)
        imgui.same_line(0, spacing)
        imgui.text("Target")

    def _name_combo(
        self,
        label: str,
        key: str,
        current: str,
        names: list[str],
        make: Callable[[str], it.Intent],
        out: list[it.Intent],
    ) -> None:
        shown = self._names_for[1] if self._names_for[1] else {}
        if imgui.begin_combo(label, shown.get(current, current)):
            for n in names:
                if imgui.selectable(f"{shown.get(n, n)}##{n}", n == current)[0] and n != current:
                    out.append(make(n))
                if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip) and shown.get(n, n) != n:
                    imgui.set_tooltip(n)
                if n == current:
                    imgui.set_item_default_focus()
            imgui.end_combo()
        self.probe.item(key, text=current)
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip) and shown.get(current, current) != current:
            imgui.set_tooltip(current)
        self.probe.value(f"{key}.names", {"names": names})
