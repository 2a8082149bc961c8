"""The Files section: the files shown, a path to load, the recent files; the Open... browser."""

from __future__ import annotations

from pathlib import Path

from imgui_bundle import imgui

from ik_viewer.viewer import intents as it
from ik_viewer.viewer.browse import TARGET_EXTENSIONS, list_directory
from ik_viewer.viewer.outputs import save_path
from ik_viewer.viewer.state import ViewerState

from .base import DIM_COLOR, ERROR_COLOR, SAVE_AS, PanelBase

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
        if self.probe.record("files.open", imgui.button("Open...")):
            self._open_browser(state)
        imgui.same_line()
        imgui.text_colored(DIM_COLOR, ".asf, .amc or .bvh; or drop files")
        imgui.set_next_item_width(-1)
        enter, self.path_text = self._input_text("##path", self.path_text, hint="path to .asf, .amc or .bvh")
        self.probe.item("files.path")
        if self.probe.record("files.load", imgui.button("Load")):
            out.append(it.LoadFiles((self.path_text,)))
        if enter and self.path_text.strip():
            out.append(it.LoadFiles((self.path_text,)))
        if state.recent:
            imgui.text("Recent:")
            line = imgui.get_text_line_height_with_spacing()
            shown = min(len(state.recent), RECENT_ROWS)  # a bounded box; the rest scroll
            imgui.begin_child("##recent", imgui.ImVec2(0, shown * line + 2 * imgui.get_style().window_padding.y))
            for i, (kind, path) in enumerate(state.recent):
                label = f"{kind.upper()}  {Path(path).name}##recent{i}"
                if self.probe.record(f"files.recent.{i}", imgui.selectable(label, False))[0]:
                    out.append(it.LoadFiles((path,)))
                if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
                    imgui.set_tooltip(f"in {Path(path).parent}")
            imgui.end_child()
            self.probe.item("files.recent")

    def _input_text(self, label: str, text: str, hint: str = "") -> tuple[bool, str]:
        flags = imgui.InputTextFlags_.enter_returns_true
        enter, value = imgui.input_text_with_hint(label, hint, text, flags)
        return bool(enter), value

    def _open_browser(self, state: ViewerState, purpose: str = "open") -> None:
        """Open the browser; its Open loads the file (``purpose`` "open": in the folder of the newest
        recent file) or retargets onto it ("retarget": only skeletons, .bvh and .asf, in the folder
        the last target came from, else the motion's)."""
        self._browse_for = purpose
        if purpose == "retarget":
            shown = state.motion_path or state.skeleton_path
            start = self._last_target_dir or Path(shown).absolute().parent
            self._browse = list_directory(start if start.is_dir() else Path.cwd(), TARGET_EXTENSIONS)
        else:
            start = Path(state.recent[0][1]).parent if state.recent else Path.cwd()
            self._browse = list_directory(start if start.is_dir() else Path.cwd())
        self._picked = None

    def _browse_extensions(self) -> tuple[str, ...] | None:
        """What the open browser lists (None: the default, skeletons and motions)."""
        if self._browse_for == "retarget":
            return TARGET_EXTENSIONS
        return SAVE_AS[self._browse_for][1] if self._browse_for in SAVE_AS else None

    def _browser(self, left: float, height: float, out: list[it.Intent]) -> None:
        """The in-window Open dialog over the scene (see :mod:`ik_viewer.viewer.browse`)."""
        listing = self._browse
        assert listing is not None
        imgui.set_next_window_focus()
        retargeting = self._browse_for == "retarget"
        saving = self._browse_for in SAVE_AS
        extensions = self._browse_extensions()
        if saving:
            title = f"{SAVE_AS[self._browse_for][0]} ({', '.join(SAVE_AS[self._browse_for][1])})"
        else:
            title = "Retarget onto a skeleton (.bvh, .asf)" if retargeting else "Open a skeleton or motion"
        _, still_open = self._begin_over_scene(f"{title}##browser", left, height, 560, 460)
        if imgui.is_window_focused() and imgui.is_key_pressed(imgui.Key.escape) and self._confirm is None:
            still_open = False
        go: Path | None = None
        if self.probe.record("browser.up", imgui.button("Up")):
            go = listing.parent
        imgui.same_line()
        imgui.set_next_item_width(-1)
        enter, typed = self._input_text("##browser_dir", str(listing.directory))
        self.probe.item("browser.path", text=typed)
        if enter:
            go = Path(typed)
        footer = imgui.get_frame_height_with_spacing() * ((2 if listing.error else 1) + (1 if saving else 0))
        imgui.begin_child("##browser_list", imgui.ImVec2(0, -footer), imgui.ChildFlags_.borders)
        left = imgui.MouseButton_.left
        if imgui.is_mouse_clicked(left) and imgui.get_mouse_clicked_count(left) < 2:
            self._swallow_double = False  # a new click: its own double-click counts
        # The second click of a double-click that entered a folder lands on a row of the new
        # listing: it neither enters another folder nor picks or opens a file there.
        swallowed = self._swallow_double and imgui.get_mouse_clicked_count(left) >= 2
        for name in listing.folders:
            clicked, _ = self.probe.record(f"browser.folder.{name}", imgui.selectable(f"[folder]  {name}##d", False))
            if clicked and not swallowed:
                go = listing.directory / name
        opened: str | None = None
        for name in listing.files:
            clicked, _ = imgui.selectable(f"{name}##f", self._picked == name, imgui.SelectableFlags_.allow_double_click)
            if clicked and not swallowed:
                if imgui.is_mouse_double_clicked(left) and self._picked == name:
                    opened = name  # both clicks on this file
                self._picked = name
                if saving:
                    self._save_name = name
            self.probe.item(f"browser.file.{name}")
        if not listing.folders and not listing.files and not listing.error:
            kinds = ", ".join(extensions or (".asf", ".amc", ".bvh"))
            imgui.text_colored(DIM_COLOR, f"no folders and no {kinds} files here")
        imgui.end_child()
        if listing.error:
            imgui.text_colored(ERROR_COLOR, listing.error)
        if saving:
            imgui.text("File name")
            imgui.same_line()
            imgui.set_next_item_width(-1)
            enter_name, self._save_name = self._input_text("##browser_name", self._save_name)
            self.probe.item("browser.name", text=self._save_name)
            imgui.begin_disabled(not self._save_name.strip())
            if (imgui.button("Save") or enter_name) and self._save_name.strip():
                opened = self._save_name
            imgui.end_disabled()
            self.probe.item("browser.save")
        else:
            imgui.begin_disabled(self._picked is None)
            if imgui.button("Open"):
                opened = self._picked
            imgui.end_disabled()
            self.probe.item("browser.open")
        imgui.same_line()
        if self.probe.record("browser.cancel", imgui.button("Cancel")):
            still_open = False
        if self._picked:
            imgui.same_line()
            imgui.text_colored(DIM_COLOR, self._picked)
        imgui.end()
        if opened is not None and saving:
            self._chose_save_path(save_path(listing.directory, opened), out)
            still_open = False
        elif opened is not None:
            picked = str(listing.directory / opened)
            if retargeting:
                self._last_target_dir = listing.directory
                out.append(it.RetargetTo(picked))
            else:
                out.append(it.LoadFiles((picked,)))
            still_open = False
        if not still_open:
            self._browse = None
        elif go is not None:
            self._browse = list_directory(go) if extensions is None else list_directory(go, extensions)
            self._picked = None
            self._swallow_double = True

    def _chose_save_path(self, path: str, out: list[it.Intent]) -> None:
        """Save as... chose ``path``: the output field takes it, and the save goes (asking first over a file)."""
        purpose = self._browse_for
        intent: it.Intent
        if purpose == "pose":
            self.save_path, intent = path, it.SavePose(path)
        elif purpose == "motion":
            self.motion_save_path, intent = path, it.SaveMotion(path)
        elif purpose == "retargeted":
            self.retarget_save_path, intent = path, it.SaveMotion(path)
        elif purpose == "shot":
            self.shot_path, intent = path, it.Screenshot(path)
        elif purpose == "map":
            self.map_path, intent = path, it.SaveBoneMap(path)
        else:  # "unsaved": the unsaved-edits prompt's Save, for a motion with no file to save edits beside
            self.motion_save_path, intent = path, it.AnswerUnsaved("save", path)
        self._save_to(path, intent, out)
