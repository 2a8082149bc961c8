"""What every section of the panel shares: its widget state, colours and size, section headers."""

from __future__ import annotations

from collections.abc import Callable

from imgui_bundle import imgui

from ik_viewer.model.skeleton import Skeleton
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.browse import Listing
from ik_viewer.viewer.layout import PANEL_WIDTH, Layout, clamp_panel_width, short_names

from .probe import Probe

ERROR_COLOR = imgui.ImVec4(1.0, 0.42, 0.38, 1.0)
OK_COLOR = imgui.ImVec4(0.45, 0.9, 0.45, 1.0)
DIM_COLOR = imgui.ImVec4(0.65, 0.66, 0.7, 1.0)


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
        self.save_path = "pose.amc"
        self.motion_save_path = "motion.amc"
        self.shot_path = "screenshot.png"
        self.probe = Probe(probe_path)
        self._browse: Listing | None = None  # the open file browser's directory, or None when closed
        self._browse_for = "open"  # what the browser's Open does: "open" (load) or "retarget" (a target)
        self.map_path = "bonemap.json"  # the retarget's Load map / Save map file
        self.retarget_save_path = "retargeted.bvh"
        self._picked: str | None = None  # the file selected in it
        self._open_chain_for: str | None = None
        self._target_edit: dict[int, float] = {}  # target fields being typed in: axis -> value
        self.settings_error: str | None = None
        self.cleanup = it.CleanFootSkate()  # the cleanup settings being set up
        self._stiffness_edit: dict[str, float] = {}  # stiffness sliders being dragged: bone -> value
        self._default_stiffness: tuple[object, dict[str, float]] = (None, {})
        self._width: float | None = None  # as drawn last (the user drags its edge); None: the default
        self.strip_height = 0.0  # the playback strip's and the status bar's heights as last drawn
        self.status_height = 0.0
        self._swallow_double = False  # the browser changed folder on this click: its double is not an open
        self._names_for: tuple[object, dict[str, str]] = (None, {})  # the skeleton and its short names
        self.plot_point = 0  # the foot point the contact plot shows (its row in the timeline)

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
        changed, ticked = imgui.checkbox(label, on)
        self.probe.item(key, text="on" if on else "off")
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
