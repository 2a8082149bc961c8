"""The playback strip under the scene (with a motion): play, loop, follow, the frame, the speed,
and the timeline with its contact rows and keys, as animation tools have it."""

from __future__ import annotations

from imgui_bundle import imgui

from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.state import ViewerState

from .status import BAR_FLAGS
from .timeline import TimelineSection


def frame_texts(number: int, index: int, n_frames: int) -> tuple[str, ...]:
    """The frame's text beside the slider, longest first: the frame number as the file writes it and
    where it is in the clip; then without where; then the number alone (the strip shows the longest
    that fits)."""
    return f"frame {number}  ({index + 1} of {n_frames})", f"frame {number}", f"{number}"


class StripSection(TimelineSection):
    """The strip (a part of :class:`~ik_viewer.viewer.panel.Panel`)."""

    def _play_button(self, state: ViewerState, out: list[it.Intent]) -> None:
        label = "Pause" if state.playing else "Play"
        if self.probe.record(
            "motion.play", imgui.button(f"{label}##play", imgui.ImVec2(60 * self.scale, 0)), text=label
        ):
            out.append(it.SetPlaying(not state.playing))
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip("Play or pause the motion (Space)")

    def _strip_toggles(self, state: ViewerState, out: list[it.Intent]) -> None:
        changed, loop = self.probe.record("motion.loop", imgui.checkbox("Loop", state.loop))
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

    def _strip(self, state: ViewerState, rect: Viewport, out: list[it.Intent]) -> None:
        """The strip at ``rect``; it measures itself, and the next frame's layout gives it that height."""
        assert state.motion is not None
        imgui.set_next_window_pos(imgui.ImVec2(rect.x, rect.y))
        imgui.set_next_window_size(imgui.ImVec2(rect.width, rect.height))
        imgui.begin("##strip", None, BAR_FLAGS)
        n = len(state.motion)
        number = int(state.motion.frame_numbers[state.frame_index])
        style = imgui.get_style()
        sp, inner = style.item_spacing.x, style.item_inner_spacing.x
        avail = imgui.get_content_region_avail().x
        box = imgui.get_frame_height() + inner
        play_w, fps_w = 60 * self.scale, 64 * self.scale
        toggles = box + imgui.calc_text_size("Loop").x + sp + box + imgui.calc_text_size("Follow").x + sp
        fps = fps_w + inner + imgui.calc_text_size("fps").x + sp
        min_slider = 80 * self.scale
        texts = frame_texts(number, state.frame_index, n)
        # Sized for the widest frame of the clip, so the slider does not jitter as the number changes.
        widest = [imgui.calc_text_size(t).x for t in frame_texts(int(state.motion.frame_numbers.max()), n - 1, n)]
        # One line when everything fits with the shortest frame text; else the toggles and the speed
        # go to a second line. The frame text drops its parts from the least important.
        gap = 14 * self.scale  # the frame text stands apart from the toggles: never "Follow frame 426"
        one_line = play_w + sp + toggles + gap + fps + min_slider + widest[-1] + sp <= avail
        room = avail - play_w - sp - (toggles + gap + fps if one_line else 0.0) - min_slider - sp
        level = next((k for k, w in enumerate(widest) if w <= room), None)
        self._play_button(state, out)
        if one_line:
            imgui.same_line()
            self._strip_toggles(state, out)
        if level is not None:
            imgui.same_line(0.0, gap if one_line else sp)
            x0 = imgui.get_cursor_pos_x()
            self.probe.text("motion.frame.text", texts[level], text=texts[level])
            imgui.same_line(x0 + widest[level] + sp)
        else:
            imgui.same_line()
        imgui.set_next_item_width(max(imgui.get_content_region_avail().x - (fps if one_line else 0.0), 40 * self.scale))
        # The number is the text beside it, never under the slider's handle.
        changed, i = imgui.slider_int("##frame", state.frame_index, 0, n - 1, "", imgui.SliderFlags_.no_input)
        self._held_edit(out)
        self.probe.item("motion.frame", text=str(number))
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip(f"{texts[0]}: drag to go to a frame (Left, Right: one frame; Shift: the ends)")
        if changed:
            out.append(it.SetFrame(i))
        if one_line:
            imgui.same_line()
        else:
            self._strip_toggles(state, out)
            imgui.same_line()
        imgui.set_next_item_width(fps_w)
        changed, fps_value = imgui.input_float("fps", float(state.fps), 0.0, 0.0, "%.1f")
        self.probe.item("motion.fps")
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip("Playback speed, frames per second (the clip's own rate when it has one)")
        if changed and fps_value > 0:
            out.append(it.SetFps(fps_value))
        if state.edit is not None:
            self._timeline(state, out)
        needed = imgui.get_cursor_pos_y() + imgui.get_style().window_padding.y - imgui.get_style().item_spacing.y
        self.strip_height = float(needed)
        pos = imgui.get_window_pos()
        self.probe.value("strip", {"rect": [pos.x, pos.y, pos.x + rect.width, pos.y + rect.height]})
        imgui.end()
