"""The Pins section: pin the effector, the pins and whether the chain moves them."""

from __future__ import annotations

from imgui_bundle import imgui

from ik_viewer.viewer import intents as it
from ik_viewer.viewer.controller import solve_problem
from ik_viewer.viewer.state import ViewerState

from .base import PanelBase


class PinsSection(PanelBase):
    """The Pins section (a part of :class:`~ik_viewer.viewer.panel.Panel`)."""

    def _pins(self, state: ViewerState, out: list[it.Intent]) -> None:
        if not self._section("Pins", "pins", False):
            return
        if self.probe.record("pins.add", imgui.button(f"Pin {state.end_bone} here")):
            out.append(it.AddPin())
        if state.pins:
            imgui.same_line()
            if imgui.button("Remove all"):
                out.append(it.ClearPins())
        held = set(solve_problem(state).held) if state.pins else set()
        for bone, p in state.pins.items():
            if imgui.small_button(f"x##pin{bone}"):
                out.append(it.RemovePin(bone))
            imgui.same_line()
            note = (
                " (active effector)"
                if bone == state.end_bone
                else " (held: the chain does not move it)"
                if bone in held
                else ""
            )
            imgui.text(f"{bone}: {p[0]:.2f} {p[1]:.2f} {p[2]:.2f}{note}")
