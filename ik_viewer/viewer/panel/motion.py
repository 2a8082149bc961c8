"""The Motion section (when a motion is loaded): the edits (playback and the timeline are in the strip)."""

from __future__ import annotations

from imgui_bundle import imgui

from ik_viewer.viewer import intents as it
from ik_viewer.viewer.state import ViewerState

from .base import DIM_COLOR
from .edits import EditsSection


class MotionSection(EditsSection):
    """The Motion section (a part of :class:`~ik_viewer.viewer.panel.Panel`): the motion's edits."""

    def _motion(self, state: ViewerState, out: list[it.Intent]) -> None:
        if not self._section("Motion", "motion", True):
            return
        if state.edit is None:
            imgui.text_colored(DIM_COLOR, "no edits for this motion")
            return
        self._edits(state, out)
