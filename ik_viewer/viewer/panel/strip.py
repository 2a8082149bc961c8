"""The playback strip under the scene (with a motion): play, loop, follow, the frame, the speed,
and the timeline with its contact rows and keys, as animation tools have it."""

from __future__ import annotations

from imgui_bundle import imgui

from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.state import ViewerState

from .status import BAR_FLAGS
from .timeline import TimelineSection


def frame_label(number: int, index: int, n_frames: int) -> str:
    """The frame slider's text: the frame number as the file writes it, and where it is in the clip
    (a printf format for imgui: ``%`` doubled)."""
    return f"frame {number}   ({index + 1} of {n_frames})".replace("%", "%%")


class StripSection(TimelineSection):
    """The strip (a part of :class:`~ik_viewer.viewer.panel.Panel`)."""

    def _strip(self, state: ViewerState, rect: Viewport, out: list[it.Intent]) -> None:
        """The strip at ``rect``; it measures itself, and the next frame's layout gives it that height."""
        assert state.motion is not None
        imgui.set_next_window_pos(imgui.ImVec2(rect.x, rect.y))
        imgui.set_next_window_size(imgui.ImVec2(rect.width, rect.height))
        imgui.begin("##strip", None, BAR_FLAGS)
        label = "Pause" if state.playing else "Play"
        if imgui.button(f"{label}##play", imgui.ImVec2(60 * self.scale, 0)):
            out.append(it.SetPlaying(not state.playing))
        self.probe.item("motion.play", text=label)
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip("Play or pause the motion (Space)")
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
        imgui.same_line()
        n = len(state.motion)
        number = int(state.motion.frame_numbers[state.frame_index])
        fps_w = 110 * self.scale
        imgui.set_next_item_width(max(imgui.get_content_region_avail().x - fps_w, 80 * self.scale))
        changed, i = imgui.slider_int("##frame", state.frame_index, 0, n - 1, frame_label(number, state.frame_index, n))
        self._held_edit(out)
        self.probe.item("motion.frame", text=str(number))
        if changed:
            out.append(it.SetFrame(i))
        imgui.same_line()
        imgui.set_next_item_width(-imgui.calc_text_size("fps").x - imgui.get_style().item_inner_spacing.x)
        changed, fps = imgui.input_float("fps", float(state.fps), 0.0, 0.0, "%.1f")
        self.probe.item("motion.fps")
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip("Playback speed, frames per second (the clip's own rate when it has one)")
        if changed and fps > 0:
            out.append(it.SetFps(fps))
        if state.edit is not None:
            self._timeline(state, out)
        needed = imgui.get_cursor_pos_y() + imgui.get_style().window_padding.y - imgui.get_style().item_spacing.y
        self.strip_height = float(needed)
        pos = imgui.get_window_pos()
        self.probe.value("strip", {"rect": [pos.x, pos.y, pos.x + rect.width, pos.y + rect.height]})
        imgui.end()
