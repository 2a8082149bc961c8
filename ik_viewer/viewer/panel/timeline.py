"""The motion's timeline in the playback strip: planted spans per foot point (named at the left),
the keys, the frame shown; a click goes to a frame."""

from __future__ import annotations

import numpy as np
from imgui_bundle import imgui

from ik_viewer.viewer import intents as it
from ik_viewer.viewer.editing import timeline
from ik_viewer.viewer.layout import short_names
from ik_viewer.viewer.state import ViewerState

from .base import PanelBase

# The timeline: planted spans in pink (as the scene's planted markers), keys in orange, the frame shown in white.
TIMELINE_BG = 0xFF2B2421  # ImU32 colours are 0xAABBGGRR
SPAN_COLOR = 0xFFCC73ED  # scene.PLANTED, the planted markers' pink: spans a cleanup pinned
DETECTED_COLOR = 0xA0CC73ED  # the same, lighter: spans the cleanup would pin (not run yet)
PINNED_EDGE = 0xFFFFFFFF
KEY_COLOR = 0xFF3AA0FF
FRAME_COLOR = 0xFFFFFFFF
LABEL_COLOR = 0xFFB3A8A6


class TimelineSection(PanelBase):
    """The timeline in the playback strip."""

    def _timeline(self, state: ViewerState, out: list[it.Intent]) -> None:
        """The clip at a glance: a row of planted spans per foot point, the keys as markers, the frame shown.

        A click or a drag on it goes to that frame (one undo step); a click on a key's marker goes to the key.
        """
        assert state.edit is not None
        tl = timeline(state.edit, state.contacts, state.edit_reports)
        row_h = 11.0 * self.scale
        label_size = 10.0 * self.scale
        names = short_names(p for p, _ in tl.rows)
        label_w = max([imgui.calc_text_size(n).x for n in names.values()] + [0.0]) * label_size / imgui.get_font_size()
        label_w += 6.0 * self.scale if names else 0.0
        start = imgui.get_cursor_screen_pos()
        dl = imgui.get_window_draw_list()
        for r, (p, _) in enumerate(tl.rows):
            dl.add_text(
                imgui.get_font(), label_size, imgui.ImVec2(start.x, start.y + 1.0 + r * row_h), LABEL_COLOR, names[p]
            )
        if label_w:
            imgui.dummy(imgui.ImVec2(label_w, 1.0))
            imgui.same_line(0.0, 0.0)
        width = imgui.get_content_region_avail().x
        height = row_h * max(len(tl.rows), 1) + 14.0 * self.scale
        origin = imgui.get_cursor_screen_pos()
        imgui.invisible_button("##timeline", imgui.ImVec2(width, height))
        self.probe.item("motion.timeline")
        self.probe.value("motion.timeline.keys", {"frames": [f for f, _ in tl.keys]})
        self.probe.value(
            "motion.timeline.rows",
            {"pinned_by": tl.pinned_by, "spans": {p: [list(s) for s in sp] for p, sp in tl.rows}},
        )
        self._held_edit(out)
        n = max(tl.n_frames - 1, 1)

        def x_of(index: float) -> float:
            return origin.x + width * index / n

        dl.add_rect_filled(origin, imgui.ImVec2(origin.x + width, origin.y + height), TIMELINE_BG)
        for r, (_, spans) in enumerate(tl.rows):
            y0 = origin.y + 2.0 + r * row_h
            for first, last in spans:
                a, b = imgui.ImVec2(x_of(first), y0), imgui.ImVec2(x_of(last) + 1, y0 + row_h - 2)
                dl.add_rect_filled(a, b, SPAN_COLOR if tl.pinned_by is not None else DETECTED_COLOR)
                if tl.pinned_by is not None:  # pinned by the cleanup: outlined
                    dl.add_rect(a, b, PINNED_EDGE)
        base = origin.y + height - 6.0 * self.scale
        half = 4.0 * self.scale
        for f, _ in tl.keys:
            x = x_of(f)
            dl.add_triangle_filled(
                imgui.ImVec2(x, base - half),
                imgui.ImVec2(x - half, base + half),
                imgui.ImVec2(x + half, base + half),
                KEY_COLOR,
            )
        xf = x_of(state.frame_index)
        dl.add_line(imgui.ImVec2(xf, origin.y), imgui.ImVec2(xf, origin.y + height), FRAME_COLOR, 2.0)
        if imgui.is_item_hovered():
            points = ", ".join(p for p, _ in tl.rows) or "no foot points: pick them under Clean foot skate"
            what = (
                f"pinned by edit {tl.pinned_by + 1} (Clean foot skate), outlined"
                if tl.pinned_by is not None
                else "planted: what Clean foot skate pins with its settings now"
            )
            imgui.set_tooltip(f"{points}: {what}; keys (triangles); click or drag to go to a frame")
        if imgui.is_item_active():
            mx = imgui.get_io().mouse_pos.x
            index = round(float(np.clip((mx - origin.x) / max(width, 1.0), 0.0, 1.0)) * n)
            near = [f for f, _ in tl.keys if abs(x_of(f) - mx) <= 5.0 * self.scale]
            if imgui.is_item_activated() and near:
                index = near[0]  # a click on a key's marker: exactly its frame
            if index != state.frame_index:
                out.append(it.SetFrame(index))
