"""The Motion section (when a motion is loaded): play, loop, follow, the frame, fps; the timeline and the edits."""

from __future__ import annotations

from imgui_bundle import imgui

from ik_viewer.viewer import intents as it
from ik_viewer.viewer.state import ViewerState

from .base import DIM_COLOR
from .edits import EditsSection
from .timeline import TimelineSection


class MotionSection(TimelineSection, EditsSection):
    """The Motion section (a part of :class:`~ik_viewer.viewer.panel.Panel`), with its timeline and edits."""

    def _motion(self, state: ViewerState, out: list[it.Intent]) -> None:
        if not self._section("Motion", "motion", True):
            return
        assert state.motion is not None
        label = "Pause" if state.playing else "Play"
        if imgui.button(label):
            out.append(it.SetPlaying(not state.playing))
        self.probe.item("motion.play", text=label)
        imgui.same_line()
        changed, loop = imgui.checkbox("Loop", state.loop)
        if changed:
            out.append(it.SetLoop(loop))
        imgui.same_line()
        self._checkbox(
            "Follow",
            "motion.follow",
            state.follow,
            "The camera follows the root as the frame changes, so a walk stays in view",
            it.SetFollow,
            out,
        )
        n = len(state.motion)
        number = int(state.motion.frame_numbers[state.frame_index])
        changed, i = imgui.slider_int("Frame", state.frame_index, 0, n - 1, f"%d / {n - 1}")
        self._held_edit(out)
        self.probe.item("motion.frame")
        imgui.same_line()
        imgui.text_colored(DIM_COLOR, f"#{number}")
        if changed:
            out.append(it.SetFrame(i))
        changed, fps = imgui.input_float("fps", float(state.fps), 1.0, 10.0, "%.1f")
        if changed and fps > 0:
            out.append(it.SetFps(fps))
        if state.edit is not None:
            self._timeline(state, out)
            self._edits(state, out)
