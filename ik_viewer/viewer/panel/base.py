"""What every section of the panel shares: its widget state, colours and size, section headers."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from imgui_bundle import imgui

from ik_viewer.model.skeleton import Skeleton
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.browse import Listing, list_directory
from ik_viewer.viewer.layout import PANEL_WIDTH, Layout, clamp_panel_width, short_names
from ik_viewer.viewer.outputs import (
    MAP_EXTENSIONS,
    MOTION_EXTENSIONS,
    POSE_EXTENSIONS,
    SHOT_EXTENSIONS,
    files_key,
    output_names,
)
from ik_viewer.viewer.state import ViewerState

from .probe import Probe

ERROR_COLOR = imgui.ImVec4(1.0, 0.42, 0.38, 1.0)
OK_COLOR = imgui.ImVec4(0.45, 0.9, 0.45, 1.0)
DIM_COLOR = imgui.ImVec4(0.65, 0.66, 0.7, 1.0)

SAVE_AS: dict[str, tuple[str, tuple[str, ...]]] = {
    "pose": ("Save the pose as", POSE_EXTENSIONS),
    "motion": ("Save the motion as", MOTION_EXTENSIONS),
    "retargeted": ("Save the retargeted motion as", MOTION_EXTENSIONS),
    "unsaved": ("Save the motion as", MOTION_EXTENSIONS),
    "shot": ("Save a screenshot as", SHOT_EXTENSIONS),
    "map": ("Save the bone map as", MAP_EXTENSIONS),
}
"""The Save-as browser's purposes: its title and the files it lists."""
CONFIRM_POPUP = "Replace the file?##confirm"


class PanelBase:
    """The panel's own widget state (text fields, open dialogs) and what the sections share.

    Args:
        scale: The monitor's content scale (sizes the panel).
        probe_path: Where to write the UI probe (see :mod:`ik_viewer.viewer.panel`).
        sections: Which sections are open, ``{key: open}`` (from the last run).
    """

    def __init__(
        self, scale: float = 1.0, probe_path: str | None = None, sections: dict[str, bool] | None = None
    ) -> None:
        self.scale = scale
        self.sections: dict[str, bool] = dict(sections or {})  # which sections are open: key -> open
        self._sections_set: set[str] = set()  # those opened or closed as saved, once
        self.sections_changed = False  # since the layout was last saved
        self.path_text = ""
        # The output fields: the loaded file's own names (outputs.output_names), set again for each file.
        self.save_path = self.motion_save_path = self.shot_path = self.map_path = self.retarget_save_path = ""
        self._outputs_for: object = None  # the files the output names are of (outputs.files_key)
        self.probe = Probe(probe_path)
        self._browse: Listing | None = None  # the open file browser's directory, or None when closed
        # What the browser's button does: "open" (load), "retarget" (a target) or a SAVE_AS purpose (write).
        self._browse_for = "open"
        self._save_name = ""  # the file name typed or picked in the Save-as browser
        self._last_target_dir: Path | None = None  # where the last retarget target was picked
        self._confirm: tuple[str, it.Intent] | None = None  # a save over an existing file, asked first
        self._locks_height = 0.0  # the DOF table's height as last drawn, when it scrolls sideways
        self._bone_w_for: tuple[object, float, float] = (None, 0.0, 0.0)  # skeleton, indent, Bone column width
        self._map_filter = imgui.TextFilter()  # the retarget map table's filter
        self._combo_filter = imgui.TextFilter()  # the search field of the map combo that is open
        self._picked: str | None = None  # the file selected in it
        self._open_chain_for: str | None = None
        self._target_edit: dict[int, float] = {}  # target fields being typed in: axis -> value
        self.settings_error: str | None = None
        self._plot_held = False  # a threshold line of the contact plot was held in the last frame
        self._plot_top: tuple[float, float] | None = None  # the contact plot's y axes' tops as last drawn
        self._stiffness_edit: dict[str, float] = {}  # stiffness sliders being dragged: bone -> value
        self._default_stiffness: tuple[object, dict[str, float]] = (None, {})
        self._width: float | None = None  # as drawn last (the user drags its edge); None: the default
        self.strip_height = 0.0  # the playback strip's and the status bar's heights as last drawn
        self.status_height = 0.0
        self._swallow_double = False  # the browser changed folder on this click: its double is not an open
        self._names_for: tuple[object, dict[str, str]] = (None, {})  # the skeleton and its short names
        self.plot_point = 0  # the foot point the contact plot shows (its row in the timeline)

    def _sync_outputs(self, state: ViewerState) -> None:
        """A new file (or retarget) brings its own output names: a save never lands on the last file's."""
        key = files_key(state)
        if key == self._outputs_for:
            return
        self._outputs_for = key
        names = output_names(state)
        self.save_path, self.motion_save_path, self.shot_path = names.pose, names.motion, names.shot
        self.map_path, self.retarget_save_path = names.bone_map, names.motion
        self._browse = None if self._browse_for in SAVE_AS else self._browse  # a Save as of the last file

    def _open_save_browser(self, purpose: str, path: str) -> None:
        """The file browser in write mode: in ``path``'s folder, with its name suggested."""
        p = Path(os.path.expanduser(path.strip() or "."))
        folder = p.parent if p.name else p
        self._browse_for = purpose
        self._browse = list_directory(folder if folder.is_dir() else Path.cwd(), SAVE_AS[purpose][1])
        self._save_name = p.name
        self._picked = None

    def _save_to(self, path: str, intent: it.Intent, out: list[it.Intent]) -> None:
        """Send a save, or ask first when ``path`` is a file that exists already."""
        full = os.path.expanduser(path.strip())
        if full and os.path.exists(full):
            self._confirm = (full, intent)
        else:
            out.append(intent)

    def _confirm_overwrite(self, out: list[it.Intent]) -> None:
        """The modal question before a save replaces a file: Replace or Cancel (Esc)."""
        if self._confirm is None:
            return
        path, intent = self._confirm
        if not imgui.is_popup_open(CONFIRM_POPUP):
            imgui.open_popup(CONFIRM_POPUP)
        size = imgui.get_io().display_size
        imgui.set_next_window_pos(imgui.ImVec2(size.x / 2, size.y / 2), imgui.Cond_.always, imgui.ImVec2(0.5, 0.5))
        imgui.set_next_window_size(imgui.ImVec2(min(440 * self.scale, size.x - 24), 0))
        if not imgui.begin_popup_modal(CONFIRM_POPUP, None, imgui.WindowFlags_.always_auto_resize)[0]:
            return
        imgui.text_wrapped(f"{Path(path).name} exists in {Path(path).parent}. Replace it?")
        answer = None
        if self.probe.record("confirm.replace", imgui.button("Replace")):
            answer = True
        imgui.same_line()
        if self.probe.record("confirm.cancel", imgui.button("Cancel")) or imgui.is_key_pressed(imgui.Key.escape):
            answer = False
        if answer is not None:
            if answer:
                out.append(intent)
            self._confirm = None
            imgui.close_current_popup()
        imgui.end_popup()

    @property
    def width(self) -> float:
        """Panel width in window pixels (as drawn last; the default before the first frame)."""
        return PANEL_WIDTH * self.scale if self._width is None else self._width

    def layout(self, has_motion: bool, window_width: float, window_height: float) -> Layout:
        """Where the panel, the scene, the strip and the status bar go in a window that size (pixels)."""
        line = 26.0 * self.scale
        strip = (self.strip_height or 4 * line) if has_motion else 0.0
        return Layout(
            window_width,
            window_height,
            clamp_panel_width(self.width, window_width, self.scale),
            min(strip, window_height * 0.4),
            min(self.status_height or line, window_height * 0.3),
        )

    def _short_names(self, skel: Skeleton) -> dict[str, str]:
        """The bones' names without their shared namespace (``mixamorig:``), once per skeleton."""
        if self._names_for[0] is not skel:
            self._names_for = (skel, short_names(b.name for b in skel.bones))
        return self._names_for[1]

    def _begin_over_scene(
        self, title: str, left: float, height: float, width: float, tall: float | None
    ) -> tuple[bool, bool]:
        """``imgui.begin`` a fixed window centred over the scene, ``width`` x ``tall`` unscaled pixels
        (``tall`` None: as tall as its content), shrunk to fit; returns imgui's ``(shown, still open)``."""
        right = imgui.get_io().display_size.x
        margin = 24 * self.scale
        w = max(min(width * self.scale, right - left - margin), 200 * self.scale)
        h = 0.0 if tall is None else max(min(tall * self.scale, height - margin), 200 * self.scale)
        imgui.set_next_window_pos(
            imgui.ImVec2((left + right) / 2, height / 2), imgui.Cond_.always, imgui.ImVec2(0.5, 0.5)
        )
        imgui.set_next_window_size(imgui.ImVec2(w, h))
        if tall is None:  # as tall as its content, but never taller than the scene (it scrolls then)
            imgui.set_next_window_size_constraints(imgui.ImVec2(w, 0), imgui.ImVec2(w, max(height - margin, 100)))
        flags = imgui.WindowFlags_.no_collapse | imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_resize
        shown, still_open = imgui.begin(title, True, flags)
        return bool(shown), bool(still_open)

    def _section(self, label: str, key: str, default_open: bool) -> bool:
        """A collapsing section header; whether it is open is kept in :attr:`sections` (and so
        between runs, :mod:`ik_viewer.viewer.ini`)."""
        flags = imgui.TreeNodeFlags_.default_open if default_open else 0
        if key in self.sections and key not in self._sections_set:
            imgui.set_next_item_open(self.sections[key], imgui.Cond_.always)  # as the last run left it
            self._sections_set.add(key)
        opened = bool(imgui.collapsing_header(label, flags))
        self.probe.item(f"{key}.header")
        if self.sections.get(key) != opened:
            self.sections[key] = opened
            self.sections_changed = True
        return opened

    def _tree(self, label: str, key: str) -> bool:
        """A tree node inside a section (closed at first), remembered like a section (:meth:`_section`)."""
        if key in self.sections and key not in self._sections_set:
            imgui.set_next_item_open(self.sections[key], imgui.Cond_.always)
            self._sections_set.add(key)
        opened = bool(imgui.tree_node(label))
        self.probe.item(key)
        if self.sections.get(key, False) != opened:
            self.sections[key] = opened
            self.sections_changed = True
        return opened

    def _checkbox(
        self, label: str, key: str, on: bool, tip: str, make: Callable[[bool], it.Intent], out: list[it.Intent]
    ) -> None:
        """A checkbox that sends ``make(ticked)`` when clicked, with its tooltip; probed as ``key`` (on or off)."""
        changed, ticked = self.probe.record(key, imgui.checkbox(label, on), text="on" if on else "off")
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip(tip)
        if changed:
            out.append(make(ticked))

    @staticmethod
    def _held_edit(out: list[it.Intent]) -> None:
        """For a widget that sends intents while held (a slider): the press to the release is one undo step."""
        if imgui.is_item_activated():
            out.append(it.BeginEdit())
        if imgui.is_item_deactivated():
            out.append(it.EndEdit())
