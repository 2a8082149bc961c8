"""The Files section: the files shown, a path to load, the recent files; the Open... browser."""

from __future__ import annotations

from pathlib import Path

from imgui_bundle import imgui

from ik_viewer.viewer import intents as it
from ik_viewer.viewer.browse import list_directory
from ik_viewer.viewer.state import ViewerState

from .base import DIM_COLOR, ERROR_COLOR, PanelBase

RECENT_ROWS = 5
"""Rows of the recent files shown at once (the list scrolls)."""


class FilesSection(PanelBase):
    """Files, and the in-window file browser it opens."""

    def _files(self, state: ViewerState, out: list[it.Intent]) -> None:
        if not self._section("Files", "files", True):
            return
        bvh = state.skeleton_path.lower().endswith(".bvh")
        for label, path in (("BVH" if bvh else "ASF", state.skeleton_path), ("Motion", state.motion_path)):
            imgui.text_colored(DIM_COLOR, f"{label}: {Path(path).name if path else '-'}")
            if path and imgui.is_item_hovered():
                imgui.set_tooltip(str(Path(path).absolute()))
        if imgui.button("Open..."):
            self._open_browser(state)
        self.probe.item("files.open")
        imgui.same_line()
        imgui.text_colored(DIM_COLOR, ".asf, .amc or .bvh; or drop files")
        imgui.set_next_item_width(-1)
        enter, self.path_text = self._input_text("##path", self.path_text, hint="path to .asf, .amc or .bvh")
        self.probe.item("files.path")
        if imgui.button("Load"):
            out.append(it.LoadFiles((self.path_text,)))
        self.probe.item("files.load")
        if enter and self.path_text.strip():
            out.append(it.LoadFiles((self.path_text,)))
        if state.recent:
            imgui.text("Recent:")
            line = imgui.get_text_line_height_with_spacing()
            shown = min(len(state.recent), RECENT_ROWS)  # a bounded box; the rest scroll
            imgui.begin_child("##recent", imgui.ImVec2(0, shown * line + 2 * imgui.get_style().window_padding.y))
            for i, (kind, path) in enumerate(state.recent):
                if imgui.selectable(f"{kind.upper()}  {Path(path).name}##recent{i}", False)[0]:
                    out.append(it.LoadFiles((path,)))
                self.probe.item(f"files.recent.{i}")
                if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
                    imgui.set_tooltip(f"in {Path(path).parent}")
            imgui.end_child()
            self.probe.item("files.recent")

    def _input_text(self, label: str, text: str, hint: str = "") -> tuple[bool, str]:
        flags = imgui.InputTextFlags_.enter_returns_true
        enter, value = imgui.input_text_with_hint(label, hint, text, flags)
        return bool(enter), value

    def _open_browser(self, state: ViewerState, purpose: str = "open") -> None:
        """Open the browser in the folder of the newest recent file, else the working directory;
        its Open loads the file (``purpose`` "open") or retargets onto it ("retarget")."""
        self._browse_for = purpose
        start = Path(state.recent[0][1]).parent if state.recent else Path.cwd()
        self._browse = list_directory(start if start.is_dir() else Path.cwd())
        self._picked = None

    def _browser(self, left: float, height: float, out: list[it.Intent]) -> None:
        """The in-window Open dialog over the scene (see :mod:`ik_viewer.viewer.browse`)."""
        listing = self._browse
        assert listing is not None
        imgui.set_next_window_focus()
        retargeting = self._browse_for == "retarget"
        title = "Retarget onto a skeleton (.bvh, .asf)" if retargeting else "Open a skeleton or motion"
        _, still_open = self._begin_over_scene(f"{title}##browser", left, height, 560, 460)
        go: Path | None = None
        if imgui.button("Up"):
            go = listing.parent
        self.probe.item("browser.up")
        imgui.same_line()
        imgui.set_next_item_width(-1)
        enter, typed = self._input_text("##browser_dir", str(listing.directory))
        self.probe.item("browser.path")
        if enter:
            go = Path(typed)
        footer = imgui.get_frame_height_with_spacing() * (2 if listing.error else 1)
        imgui.begin_child("##browser_list", imgui.ImVec2(0, -footer), imgui.ChildFlags_.borders)
        left = imgui.MouseButton_.left
        if imgui.is_mouse_clicked(left) and imgui.get_mouse_clicked_count(left) < 2:
            self._swallow_double = False  # a new click: its own double-click counts
        # The second click of a double-click that entered a folder lands on a row of the new
        # listing: it neither enters another folder nor picks or opens a file there.
        swallowed = self._swallow_double and imgui.get_mouse_clicked_count(left) >= 2
        for name in listing.folders:
            if imgui.selectable(f"[folder]  {name}##d", False)[0] and not swallowed:
                go = listing.directory / name
            self.probe.item(f"browser.folder.{name}")
        opened: str | None = None
        for name in listing.files:
            clicked, _ = imgui.selectable(f"{name}##f", self._picked == name, imgui.SelectableFlags_.allow_double_click)
            if clicked and not swallowed:
                if imgui.is_mouse_double_clicked(left) and self._picked == name:
                    opened = name  # both clicks on this file
                self._picked = name
            self.probe.item(f"browser.file.{name}")
        if not listing.folders and not listing.files and not listing.error:
            imgui.text_colored(DIM_COLOR, "no folders and no .asf, .amc or .bvh files here")
        imgui.end_child()
        if listing.error:
            imgui.text_colored(ERROR_COLOR, listing.error)
        imgui.begin_disabled(self._picked is None)
        if imgui.button("Open"):
            opened = self._picked
        imgui.end_disabled()
        self.probe.item("browser.open")
        imgui.same_line()
        if imgui.button("Cancel"):
            still_open = False
        self.probe.item("browser.cancel")
        if self._picked:
            imgui.same_line()
            imgui.text_colored(DIM_COLOR, self._picked)
        imgui.end()
        if opened is not None:
            picked = str(listing.directory / opened)
            out.append(it.RetargetTo(picked) if self._browse_for == "retarget" else it.LoadFiles((picked,)))
            still_open = False
        if not still_open:
            self._browse = None
        elif go is not None:
            self._browse = list_directory(go)
            self._picked = None
            self._swallow_double = True
