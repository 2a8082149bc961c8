"""The imgui panel: reads the state, returns intents. It never changes the state.

Sections: Files, Chain, DOF locks, Solver (with the implot convergence plot),
Pins, Motion (when a motion is loaded) and Output.

For tests and scripts, setting ``IK_VIEWER_UI_PROBE=FILE`` makes the panel
write the screen rectangles of its main widgets (and the error text) to FILE
as JSON whenever they change; the end-to-end tests click real widgets there.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from imgui_bundle import imgui, implot
from numpy.typing import NDArray

from ik_viewer import IKSettings, chain_start_bones
from ik_viewer.edit import CleanupReport, KeyPose
from ik_viewer.errors import SettingsError
from ik_viewer.formats._files import write_text_atomic
from ik_viewer.ik import METHODS
from ik_viewer.ik.stiffness import default_stiffness

from . import intents as it
from .browse import Listing, list_directory
from .controller import default_pole_bone, default_pole_position, solve_problem
from .editing import describe, timeline
from .interaction import CONTROLS, plain
from .render.scene import chain_bones
from .state import ViewerState

PANEL_WIDTH = 360.0
ERROR_COLOR = imgui.ImVec4(1.0, 0.42, 0.38, 1.0)
OK_COLOR = imgui.ImVec4(0.45, 0.9, 0.45, 1.0)
DIM_COLOR = imgui.ImVec4(0.65, 0.66, 0.7, 1.0)
# The DOF-lock checkboxes: light boxes with a border on the dark panel, ticked in the
# blue of locked bones (imgui's default boxes are dark blue on dark grey).
LOCK_BOX = imgui.ImVec4(0.33, 0.35, 0.41, 1.0)
LOCK_BOX_HOVERED = imgui.ImVec4(0.43, 0.46, 0.54, 1.0)
LOCK_BOX_BORDER = imgui.ImVec4(0.62, 0.64, 0.70, 1.0)
LOCK_CHECK = imgui.ImVec4(0.45, 0.65, 1.0, 1.0)
# The timeline: planted spans in green, keys in orange, the frame shown in white.
TIMELINE_BG = 0xFF2B2421  # ImU32 colours are 0xAABBGGRR
SPAN_COLOR = 0xFF5FC26B
KEY_COLOR = 0xFF3AA0FF
FRAME_COLOR = 0xFFFFFFFF

SOLVER_TIPS = {
    "method": "pinv: the original pseudo-inverse J^T (J J^T)^-1.\n"
    "dls: damped least squares, steady near straight limbs (the default).\n"
    "sdls: selectively damped least squares (Buss and Kim 2005).",
    "step": "Fraction of each computed update that is applied, in (0, 1].\n1 takes full steps; the original used 0.1.",
    "epsilon": "Converged when every effector (and pin) is closer than this to its target, in file length units.",
    "max_iterations": "Iteration budget of one solve, restarts included.\n"
    "With Solve continuously, a solve that used it all goes on in the next frame.",
    "damping": "dls only: damping = this x the error. More is steadier but slower; it fades near the target.",
    "limits": "Keep every DOF within the ASF joint limits.",
    "continuous": "Solve in every frame in which the target, a lock, a pin or a setting changed.\n"
    "Off: only Step and Solve move the chain.",
    "step_button": "One solver iteration from the pose shown; each Step adds a point to the plot.",
    "solve": "Solve from the pose shown until converged, stalled or out of iterations.",
    "reset": "Back to the motion frame (or the rest pose); the target returns to the effector.",
}
"""Tooltips of the solver section, one per control."""


class PlotAxes(NamedTuple):
    """What the convergence plot draws (see :func:`convergence_axes`)."""

    errors: NDArray[np.float64]
    x_ticks: list[float]
    x_max: float
    y_min: float
    y_max: float


def convergence_axes(history: Sequence[float], epsilon: float) -> PlotAxes:
    """The convergence plot's errors and axes for a status history (file units).

    The x axis has whole iterations (at most about eight ticks); the log y axis
    is clamped to ``epsilon / 100``, so a solve that ends far below epsilon (or
    at 0) does not squash the rest of the curve, and it always spans epsilon.
    """
    floor = epsilon / 100.0
    ys = np.maximum(np.asarray(history, dtype=np.float64), floor)
    n = max(len(ys) - 1, 1)
    every = max(1, math.ceil(n / 8))
    ticks = [float(k) for k in range(0, n + 1, every)]
    top = max(float(ys.max()) if ys.size else epsilon, epsilon) * 2.0
    return PlotAxes(ys, ticks, float(n), floor, top)


class Probe:
    """Records widget rectangles for the UI probe file (a test hook)."""

    def __init__(self, path: str | None) -> None:
        self.path = path
        self.items: dict[str, dict[str, Any]] = {}
        self._written = ""

    def item(self, name: str, text: str | None = None) -> None:
        """Record the last imgui item under ``name``."""
        if self.path is None:
            return
        lo, hi = imgui.get_item_rect_min(), imgui.get_item_rect_max()
        entry: dict[str, Any] = {
            "rect": [round(lo.x, 1), round(lo.y, 1), round(hi.x, 1), round(hi.y, 1)],
            "visible": bool(imgui.is_item_visible()),
        }
        if text is not None:
            entry["text"] = text
        self.items[name] = entry

    def value(self, name: str, data: dict[str, Any]) -> None:
        """Record something that is not a widget (for example the target's pixel)."""
        if self.path is not None:
            self.items[name] = data

    def flush(self) -> None:
        """Write the file when something changed since the last write."""
        if self.path is None:
            return
        text = json.dumps(self.items, sort_keys=True)
        self.items = {}
        if text == self._written:
            return
        write_text_atomic(self.path, text)
        self._written = text


class Panel:
    """The panel's own widget state (text fields, open dialogs) and its drawing.

    Args:
        scale: The monitor's content scale (sizes the panel).
        probe_path: Where to write the UI probe (see the module docstring).
    """

    def __init__(self, scale: float = 1.0, probe_path: str | None = None) -> None:
        self.scale = scale
        self.path_text = ""
        self.save_path = "pose.amc"
        self.motion_save_path = "motion.amc"
        self.shot_path = "screenshot.png"
        self.probe = Probe(probe_path)
        self._browse: Listing | None = None  # the open file browser's directory, or None when closed
        self._picked: str | None = None  # the file selected in it
        self._open_chain_for: str | None = None
        self._target_edit: dict[int, float] = {}  # target fields being typed in: axis -> value
        self.settings_error: str | None = None
        self.cleanup = it.CleanFootSkate()  # the cleanup settings being set up
        self._stiffness_edit: dict[str, float] = {}  # stiffness sliders being dragged: bone -> value
        self._default_stiffness: tuple[object, dict[str, float]] = (None, {})

    @property
    def width(self) -> float:
        """Panel width in window pixels."""
        return PANEL_WIDTH * self.scale

    # -- the panel -----------------------------------------------------------------
    def draw(self, state: ViewerState, width: float, height: float) -> list[it.Intent]:
        """Draw the panel docked on the left, ``width`` x ``height`` window pixels.

        Returns:
            What the user asked for, in order.
        """
        out: list[it.Intent] = []
        imgui.set_next_window_pos(imgui.ImVec2(0, 0))
        imgui.set_next_window_size(imgui.ImVec2(width, height))
        flags = (
            imgui.WindowFlags_.no_move
            | imgui.WindowFlags_.no_resize
            | imgui.WindowFlags_.no_collapse
            | imgui.WindowFlags_.no_title_bar
        )
        imgui.begin("ik-viewer", None, flags)
        self._header(state, out)
        self._files(state, out)
        self._chain(state, out)
        self._locks(state, out)
        self._solver(state, out)
        self._pins(state, out)
        if state.motion is not None:
            self._motion(state, out)
        self._output(state, out)
        imgui.end()
        if state.show_help:
            self._help(width, height, out)
        if self._browse is not None:
            self._browser(width, height, out)
        self.probe.flush()
        return out

    def _help(self, left: float, height: float, out: list[it.Intent]) -> None:
        """The list of mouse actions and keys (:data:`~ik_viewer.viewer.interaction.CONTROLS`) over the scene."""
        _, still_open = self._begin_over_scene("Mouse and keys##help", left, height, 640, None)
        if imgui.begin_table("##controls", 2, imgui.TableFlags_.row_bg | imgui.TableFlags_.borders_inner_h):
            imgui.table_setup_column("Input", imgui.TableColumnFlags_.width_stretch, 0.4)
            imgui.table_setup_column("Action", imgui.TableColumnFlags_.width_stretch, 0.6)
            imgui.table_headers_row()
            for what, does in CONTROLS:
                imgui.table_next_row()
                imgui.table_set_column_index(0)
                imgui.text_wrapped(plain(what))
                imgui.table_set_column_index(1)
                imgui.text_wrapped(plain(does))
            imgui.end_table()
        imgui.text_colored(DIM_COLOR, "The mouse goes to the panel first whenever it is over it or typing.")
        pos, size = imgui.get_window_pos(), imgui.get_window_size()
        rect = [round(pos.x, 1), round(pos.y, 1), round(pos.x + size.x, 1), round(pos.y + size.y, 1)]
        self.probe.value("help", {"rect": rect, "rows": [[plain(a), plain(b)] for a, b in CONTROLS]})
        imgui.end()
        if not still_open:
            out.append(it.ShowHelp(False))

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

    def _tip(self, key: str) -> None:
        """The tooltip of the last item (shown after imgui's hover delay), from :data:`SOLVER_TIPS`."""
        text = SOLVER_TIPS[key]
        self.probe.item(f"tip.{key}", text=text)
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip(text)

    def _section(self, label: str, key: str, default_open: bool) -> bool:
        flags = imgui.TreeNodeFlags_.default_open if default_open else 0
        opened = imgui.collapsing_header(label, flags)
        self.probe.item(f"{key}.header")
        return opened

    def _header(self, state: ViewerState, out: list[it.Intent]) -> None:
        name = state.skeleton.name or Path(state.skeleton_path).name
        imgui.text(f"{name}  ({len(state.skeleton.bones)} bones)")
        imgui.text_colored(DIM_COLOR, f"{state.fps_measured:5.1f} fps")
        imgui.same_line()
        if imgui.small_button("Hide help (F1)" if state.show_help else "Help (F1)"):
            out.append(it.ToggleHelp())
        self.probe.item("help.button")
        for label, key, depth, intent in (
            ("Undo", "undo", state.undo_depth, it.Undo()),
            ("Redo", "redo", state.redo_depth, it.Redo()),
        ):
            imgui.same_line()
            imgui.begin_disabled(depth == 0)
            if imgui.small_button(f"{label}##{key}"):
                out.append(intent)
            imgui.end_disabled()
            self.probe.item(f"history.{key}", text=str(depth))
            if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip | imgui.HoveredFlags_.allow_when_disabled):
                keys = "Ctrl+Z" if key == "undo" else "Ctrl+Shift+Z or Ctrl+Y"
                imgui.set_tooltip(f"{label} ({keys}): {depth} step(s)")
        self._status_line(state, out)
        imgui.separator()

    def _status_line(self, state: ViewerState, out: list[it.Intent]) -> None:
        """The error or the last message, in a box of fixed height: a message never moves the widgets below.

        A text too long for two lines is cut; its tooltip shows it whole.
        """
        line = imgui.get_text_line_height_with_spacing()
        imgui.begin_child("##status", imgui.ImVec2(0, 2 * line))
        text = state.error or state.message or ""
        if state.error:
            if imgui.small_button("Dismiss"):
                out.append(it.DismissError())
            imgui.same_line()
        imgui.push_text_wrap_pos(0.0)
        imgui.text_colored(ERROR_COLOR if state.error else DIM_COLOR, f"Error: {text}" if state.error else text)
        imgui.pop_text_wrap_pos()
        if state.error:
            self.probe.item("error", text=state.error)
        if text and imgui.is_window_hovered():
            imgui.set_tooltip(text)
        imgui.end_child()
        self.probe.item("status")

    # -- Files ---------------------------------------------------------------------
    def _files(self, state: ViewerState, out: list[it.Intent]) -> None:
        if not self._section("Files", "files", False):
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
            for i, (kind, path) in enumerate(state.recent):
                if imgui.selectable(f"{kind.upper()}  {Path(path).name}##recent{i}", False)[0]:
                    out.append(it.LoadFiles((path,)))
                self.probe.item(f"files.recent.{i}")
                if imgui.is_item_hovered():
                    imgui.set_tooltip(path)

    @staticmethod
    def _held_edit(out: list[it.Intent]) -> None:
        """For a widget that sends intents while held (a slider): the press to the release is one undo step."""
        if imgui.is_item_activated():
            out.append(it.BeginEdit())
        if imgui.is_item_deactivated():
            out.append(it.EndEdit())

    def _input_text(self, label: str, text: str, hint: str = "") -> tuple[bool, str]:
        flags = imgui.InputTextFlags_.enter_returns_true
        enter, value = imgui.input_text_with_hint(label, hint, text, flags)
        return bool(enter), value

    # -- the file browser ---------------------------------------------------------------
    def _open_browser(self, state: ViewerState) -> None:
        """Open the browser in the folder of the newest recent file, else the working directory."""
        start = Path(state.recent[0][1]).parent if state.recent else Path.cwd()
        self._browse = list_directory(start if start.is_dir() else Path.cwd())
        self._picked = None

    def _browser(self, left: float, height: float, out: list[it.Intent]) -> None:
        """The in-window Open dialog over the scene (see :mod:`ik_viewer.viewer.browse`)."""
        listing = self._browse
        assert listing is not None
        imgui.set_next_window_focus()
        _, still_open = self._begin_over_scene("Open a skeleton or motion##browser", left, height, 560, 460)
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
        for name in listing.folders:
            if imgui.selectable(f"[folder]  {name}##d", False)[0]:
                go = listing.directory / name
            self.probe.item(f"browser.folder.{name}")
        opened: str | None = None
        for name in listing.files:
            clicked, _ = imgui.selectable(f"{name}##f", self._picked == name, imgui.SelectableFlags_.allow_double_click)
            if clicked:
                self._picked = name
                if imgui.is_mouse_double_clicked(imgui.MouseButton_.left):
                    opened = name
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
            out.append(it.LoadFiles((str(listing.directory / opened),)))
            still_open = False
        if not still_open:
            self._browse = None
        elif go is not None:
            self._browse = list_directory(go)
            self._picked = None

    # -- Chain ---------------------------------------------------------------------
    def _chain(self, state: ViewerState, out: list[it.Intent]) -> None:
        if not self._section("Chain", "chain", True):
            return
        skel = state.skeleton
        names = [b.name for b in skel.bones if not b.helper]  # a BVH file's joints, an ASF's bones
        self._name_combo("Effector", "chain.effector", state.end_bone, names, it.SetEffector, out)
        starts = [n for n in chain_start_bones(skel, state.end_bone) if not skel.bone(n).helper]
        self._name_combo("Start bone", "chain.start", state.start_bone, starts, it.SetStart, out)
        self._target_fields(state, out)
        imgui.text("Gizmo")
        for mode, label, tip in (
            ("none", "none", "No gizmo: drag the green sphere freely"),
            ("move", "move target", "Arrows and squares on the target: move it along one axis or in one plane"),
            ("rotate", "rotate bone", "Rings on the effector bone: turn it directly (FK), within its DOFs and limits"),
        ):
            imgui.same_line()
            if imgui.radio_button(f"{label}##gizmo", state.gizmo == mode) and state.gizmo != mode:
                out.append(it.SetGizmo(mode))
            self.probe.item(f"chain.gizmo.{mode}", text="on" if state.gizmo == mode else "off")
            if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
                imgui.set_tooltip(tip)
        self._pose_targets(state, out)
        e = state.effector_position
        imgui.text_colored(DIM_COLOR, f"effector at {e[0]:.2f} {e[1]:.2f} {e[2]:.2f}")
        imgui.text_colored(DIM_COLOR, "drag the green sphere; click a bone to pick it")

    def _pose_targets(self, state: ViewerState, out: list[it.Intent]) -> None:
        """The effector's orientation target and the chain's pole target, on or off."""
        skel = state.skeleton
        has = state.end_bone in state.orientations
        changed, on = imgui.checkbox("Orientation", has)
        self.probe.item("chain.orientation", text="on" if has else "off")
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip(
                "Hold the effector's rotation too (as it is now); with the move gizmo, its rings turn the goal"
            )
        if changed:
            out.append(it.SetOrientationTarget(state.end_bone, on))
        chain = {skel.bones[i].name for i in chain_bones(skel, state.end_bone, state.start_bone)}
        poles = [b for b in state.poles if b in chain]
        bone = poles[0] if poles else default_pole_bone(skel, state.end_bone, state.start_bone)
        imgui.same_line()
        imgui.begin_disabled(bone is None)
        changed, on = imgui.checkbox(f"Pole ({bone})" if bone else "Pole", bool(poles))
        imgui.end_disabled()
        self.probe.item("chain.pole", text="on" if poles else "off")
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip | imgui.HoveredFlags_.allow_when_disabled):
            imgui.set_tooltip(
                "A pole the elbow or knee bends towards (drag the purple sphere); it never costs the target"
                if bone
                else "This chain has no elbow or knee to bend"
            )
        if changed and bone is not None:
            if on:
                p = default_pole_position(state, bone)
                out.append(it.SetPole(bone, (float(p[0]), float(p[1]), float(p[2]))))
            else:
                out += [it.SetPole(b, None) for b in poles]

    def _target_fields(self, state: ViewerState, out: list[it.Intent]) -> None:
        """Target x, y, z as text fields: a click selects the number, typing replaces it.

        A field's value is sent when it is left after an edit (Enter, Tab or a
        click elsewhere), so a half-typed number never moves the target.
        """
        spacing = imgui.get_style().item_inner_spacing.x
        width = (imgui.calc_item_width() - 2 * spacing) / 3
        flags = imgui.InputTextFlags_.auto_select_all | imgui.InputTextFlags_.chars_scientific
        for k, axis in enumerate("xyz"):
            if k:
                imgui.same_line(0, spacing)
            imgui.set_next_item_width(width)
            shown = self._target_edit.get(k, float(state.target[k]))
            changed, v = imgui.input_double(f"##target_{axis}", shown, 0.0, 0.0, "%.3f", flags)
            self.probe.item(f"chain.target.{axis}")
            if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
                imgui.set_tooltip(f"Target {axis}, file units: click and type a number, then Enter")
            if changed:
                self._target_edit[k] = v
            if imgui.is_item_deactivated_after_edit() and k in self._target_edit:
                xyz = [float(c) for c in state.target]
                xyz[k] = self._target_edit.pop(k)
                out.append(it.SetTarget((xyz[0], xyz[1], xyz[2])))
            elif not imgui.is_item_active():
                self._target_edit.pop(k, None)
        imgui.same_line(0, spacing)
        imgui.text("Target")

    def _name_combo(
        self,
        label: str,
        key: str,
        current: str,
        names: list[str],
        make: Callable[[str], it.Intent],
        out: list[it.Intent],
    ) -> None:
        if imgui.begin_combo(label, current):
            for n in names:
                if imgui.selectable(n, n == current)[0] and n != current:
                    out.append(make(n))
                if n == current:
                    imgui.set_item_default_focus()
            imgui.end_combo()
        self.probe.item(key, text=current)
        self.probe.value(f"{key}.names", {"names": names})

    # -- DOF locks -----------------------------------------------------------------
    def _locks(self, state: ViewerState, out: list[it.Intent]) -> None:
        if not self._section("DOF locks", "locks", True):
            return
        if imgui.small_button("Lock all"):
            out.append(it.LockAll())
        imgui.same_line()
        if imgui.small_button("Unlock all"):
            out.append(it.UnlockAll())
        skel = state.skeleton
        path = set(skel.ancestors(skel.index(state.end_bone)))
        open_path = self._open_chain_for != state.end_bone
        self._open_chain_for = state.end_bone
        children = [skel.children(i) for i in range(len(skel.bones))]
        flags = imgui.TableFlags_.row_bg | imgui.TableFlags_.borders_inner_v
        if not imgui.begin_table("##locks", 3, flags):
            return
        stiffness = self._stiffness_of(state)
        imgui.push_style_var(imgui.StyleVar_.indent_spacing, 9 * self.scale)
        imgui.push_style_var(imgui.StyleVar_.frame_border_size, 1.0)
        for col, value in (
            (imgui.Col_.frame_bg, LOCK_BOX),
            (imgui.Col_.frame_bg_hovered, LOCK_BOX_HOVERED),
            (imgui.Col_.frame_bg_active, LOCK_BOX_HOVERED),
            (imgui.Col_.border, LOCK_BOX_BORDER),
            (imgui.Col_.check_mark, LOCK_CHECK),
        ):
            imgui.push_style_color(col, value)
        imgui.table_setup_column("bone", imgui.TableColumnFlags_.width_stretch)
        imgui.table_setup_column("dofs", imgui.TableColumnFlags_.width_fixed, 150 * self.scale)
        imgui.table_setup_column("stiff", imgui.TableColumnFlags_.width_fixed, 46 * self.scale)

        def node(i: int) -> None:
            b = skel.bones[i]
            if b.helper:  # a BVH reader's helper (no DOFs): its joints hang from the joint above
                for c in children[i]:
                    node(c)
                return
            imgui.table_next_row()
            imgui.table_set_column_index(0)
            tflags = imgui.TreeNodeFlags_.span_avail_width
            if not any(not skel.bones[c].helper or children[c] for c in children[i]):
                tflags |= imgui.TreeNodeFlags_.leaf
            if open_path and i in path and children[i]:
                imgui.set_next_item_open(True, imgui.Cond_.always)
            opened = imgui.tree_node_ex(f"{b.name}##node{i}", tflags)
            self.probe.item(f"locks.{b.name}")
            imgui.table_set_column_index(1)
            for k, d in enumerate(b.dofs):
                if k % 3:  # three per line: the root's six take two lines
                    imgui.same_line()
                locked = state.is_locked(b.name, d)
                changed, value = imgui.checkbox(f"{d}##{b.name}", locked)
                self.probe.item(f"locks.{b.name}.{d}", text="on" if locked else "off")
                if changed:
                    out.append(it.SetLock(b.name, d, value))
            if b.dofs:
                imgui.table_set_column_index(2)
                self._stiffness_field(b.name, stiffness.get(b.name, 1.0), out)
            if opened:
                for c in children[i]:
                    node(c)
                imgui.tree_pop()

        node(0)
        imgui.pop_style_color(5)
        imgui.pop_style_var(2)
        imgui.end_table()

    def _stiffness_of(self, state: ViewerState) -> dict[str, float]:
        """Every bone's stiffness as the solver uses it: the user's, else the skeleton's default."""
        key = (id(state.skeleton), state.solver.spine_stiffness)
        if self._default_stiffness[0] != key:
            self._default_stiffness = (key, default_stiffness(state.skeleton, state.solver.spine_stiffness))
        return {**self._default_stiffness[1], **state.stiffness}

    def _stiffness_field(self, bone: str, value: float, out: list[it.Intent]) -> None:
        """A bone's stiffness: 1 moves as freely as any bone, more moves less (a drag sets it, log scale)."""
        imgui.set_next_item_width(-1)
        shown = self._stiffness_edit.get(bone, value)
        flags = imgui.SliderFlags_.logarithmic | imgui.SliderFlags_.always_clamp
        changed, v = imgui.slider_float(f"##stiff_{bone}", shown, 1.0, 1000.0, "%.0f", flags)
        self.probe.item(f"locks.{bone}.stiffness", text=f"{value:g}")
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip(f"Stiffness of {bone}: 1 moves freely, higher moves less (the spine is stiff by default)")
        if changed:
            self._stiffness_edit[bone] = round(v, 1)
        if imgui.is_item_deactivated_after_edit() and bone in self._stiffness_edit:
            out.append(it.SetStiffness(bone, self._stiffness_edit.pop(bone)))
        elif not imgui.is_item_active():
            self._stiffness_edit.pop(bone, None)

    # -- Solver --------------------------------------------------------------------
    def edit_solver(self, settings: IKSettings, **changes: Any) -> list[it.Intent]:
        """``[SetSolver(copy of settings with the changes)]``, or ``[]`` when the copy is invalid.

        The copy validates itself; its :class:`SettingsError` is kept in
        ``settings_error`` and shown under the solver controls (cleared by the next
        valid edit), so a half-typed value never reaches the controller.
        """
        try:
            new = replace(settings, **changes)
        except SettingsError as e:
            self.settings_error = str(e)
            return []
        self.settings_error = None
        return [it.SetSolver(new)]

    def _solver(self, state: ViewerState, out: list[it.Intent]) -> None:
        if not self._section("Solver", "solver", True):
            return
        cfg = state.solver
        changed, m = imgui.combo("Method", METHODS.index(cfg.method), list(METHODS))
        self._tip("method")
        if changed:
            out += self.edit_solver(cfg, method=METHODS[m])
        changed, v = imgui.slider_float("Step", float(cfg.step), 0.01, 1.0)
        self._tip("step")
        if changed:
            out += self.edit_solver(cfg, step=v)
        changed, v = imgui.input_double("Epsilon", float(cfg.epsilon), 0.0, 0.0, "%.2e")
        self._tip("epsilon")
        if changed:
            out += self.edit_solver(cfg, epsilon=v)
        changed, n = imgui.input_int("Max iterations", int(cfg.max_iterations))
        self._tip("max_iterations")
        if changed:
            out += self.edit_solver(cfg, max_iterations=n)
        changed, v = imgui.slider_float("Damping", float(cfg.damping), 0.0, 2.0)
        self._tip("damping")
        if changed:
            out += self.edit_solver(cfg, damping=v)
        changed, b = imgui.checkbox("Joint limits", cfg.limits)
        self._tip("limits")
        if changed:
            out += self.edit_solver(cfg, limits=b)
        imgui.same_line()
        changed, b = imgui.checkbox("Solve continuously", state.solve_continuously)
        self.probe.item("solver.continuous")
        self._tip("continuous")
        if changed:
            out.append(it.SetSolveContinuously(b))
        if self.settings_error:
            imgui.push_text_wrap_pos(self.width - 12 * self.scale)
            imgui.text_colored(ERROR_COLOR, self.settings_error)
            self.probe.item("solver.error", text=self.settings_error)
            imgui.pop_text_wrap_pos()
        if imgui.button("Step##one_iteration"):
            out.append(it.StepSolver())
        self.probe.item("solver.step")
        self._tip("step_button")
        imgui.same_line()
        if imgui.button("Solve"):
            out.append(it.Solve())
        self.probe.item("solver.solve")
        self._tip("solve")
        imgui.same_line()
        if imgui.button("Reset pose"):
            out.append(it.ResetPose())
        self.probe.item("solver.reset")
        self._tip("reset")
        st = state.status
        label, color = ("Stable", OK_COLOR) if st.converged else ("Unstable", ERROR_COLOR)
        imgui.text_colored(color, label)
        self.probe.item("solver.status", text=label)
        imgui.same_line()
        imgui.text(f"{st.iterations} it   error {st.error:.4g}   ({st.reason})")
        # The error from the start of the current problem (x = 0) after each iteration, log scale, with epsilon.
        axes = convergence_axes(st.history, cfg.epsilon)
        if implot.begin_plot("##convergence", imgui.ImVec2(-1, 150 * self.scale), implot.Flags_.no_legend):
            implot.setup_axes("iteration", "error")
            implot.setup_axis_scale(implot.ImAxis_.y1, implot.Scale_.log10)
            always = implot.Cond_.always
            implot.setup_axis_limits(implot.ImAxis_.x1, 0.0, axes.x_max, always)
            implot.setup_axis_ticks(implot.ImAxis_.x1, axes.x_ticks, [str(int(t)) for t in axes.x_ticks])
            implot.setup_axis_limits(implot.ImAxis_.y1, axes.y_min, axes.y_max, always)
            dots = implot.Spec()
            dots.marker = implot.Marker_.circle  # one dot per iteration: a single Step shows too
            dots.marker_size = 2.5 * self.scale
            implot.plot_line("error", np.arange(axes.errors.size, dtype=np.float64), axes.errors, dots)
            eps_line = implot.Spec()
            eps_line.flags = implot.InfLinesFlags_.horizontal
            implot.plot_inf_lines("epsilon", np.array([cfg.epsilon]), eps_line)
            implot.end_plot()
        self.probe.value("solver.plot", {"ticks": axes.x_ticks, "y": [axes.y_min, axes.y_max]})

    # -- Pins ----------------------------------------------------------------------
    def _pins(self, state: ViewerState, out: list[it.Intent]) -> None:
        if not self._section("Pins", "pins", False):
            return
        if imgui.button(f"Pin {state.end_bone} here"):
            out.append(it.AddPin())
        self.probe.item("pins.add")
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

    # -- Motion --------------------------------------------------------------------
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
        changed, follow = imgui.checkbox("Follow", state.follow)
        self.probe.item("motion.follow", text="on" if state.follow else "off")
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip("The camera follows the root as the frame changes, so a walk stays in view")
        if changed:
            out.append(it.SetFollow(follow))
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

    def _timeline(self, state: ViewerState, out: list[it.Intent]) -> None:
        """The clip at a glance: a row of planted spans per foot point, the keys as markers, the frame shown.

        A click or a drag on it goes to that frame (one undo step); a click on a key's marker goes to the key.
        """
        assert state.edit is not None
        tl = timeline(state.edit, state.contacts)
        row_h = 7.0 * self.scale
        width = imgui.get_content_region_avail().x
        height = row_h * max(len(tl.rows), 1) + 14.0 * self.scale
        origin = imgui.get_cursor_screen_pos()
        imgui.invisible_button("##timeline", imgui.ImVec2(width, height))
        self.probe.item("motion.timeline")
        self.probe.value("motion.timeline.keys", {"frames": [f for f, _ in tl.keys]})
        self._held_edit(out)
        n = max(tl.n_frames - 1, 1)

        def x_of(index: float) -> float:
            return origin.x + width * index / n

        dl = imgui.get_window_draw_list()
        dl.add_rect_filled(origin, imgui.ImVec2(origin.x + width, origin.y + height), TIMELINE_BG)
        for r, (_, spans) in enumerate(tl.rows):
            y0 = origin.y + 2.0 + r * row_h
            for first, last in spans:
                dl.add_rect_filled(
                    imgui.ImVec2(x_of(first), y0), imgui.ImVec2(x_of(last) + 1, y0 + row_h - 2), SPAN_COLOR
                )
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
            points = ", ".join(p for p, _ in tl.rows) or "no foot points"
            imgui.set_tooltip(f"planted spans ({points}), keys (triangles); click or drag to go to a frame")
        if imgui.is_item_active():
            mx = imgui.get_io().mouse_pos.x
            index = round(float(np.clip((mx - origin.x) / max(width, 1.0), 0.0, 1.0)) * n)
            near = [f for f, _ in tl.keys if abs(x_of(f) - mx) <= 5.0 * self.scale]
            if imgui.is_item_activated() and near:
                index = near[0]  # a click on a key's marker: exactly its frame
            if index != state.frame_index:
                out.append(it.SetFrame(index))

    def _edits(self, state: ViewerState, out: list[it.Intent]) -> None:
        """Clean foot skate and Key pose, the list of edits, Save edits, show original."""
        assert state.edit is not None
        changed, on = imgui.checkbox("Show original", state.show_original)
        self.probe.item("motion.show_original", text="on" if state.show_original else "off")
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip("Draw the unedited pose of this frame as a translucent ghost")
        if changed:
            out.append(it.ShowOriginal(on))
        opened = imgui.tree_node("Clean foot skate##clean")
        self.probe.item("motion.clean_settings")
        if opened:
            c = self.cleanup
            # The values as shown (the sliders hold float32): what the user reads is what is used.
            _, blend = imgui.slider_float("blend (s)", c.blend, 0.0, 0.5, "%.2f")
            _, height = imgui.slider_float("height (m)", c.height, 0.005, 0.2, "%.3f")
            _, speed = imgui.slider_float("speed (m/s)", c.speed, 0.05, 2.0, "%.2f")
            _, root = imgui.checkbox("move the root too", c.root)
            self.cleanup = replace(c, blend=round(blend, 2), height=round(height, 3), speed=round(speed, 2), root=root)
            if imgui.button("Clean foot skate"):
                out.append(self.cleanup)
            self.probe.item("motion.clean")
            if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
                imgui.set_tooltip(
                    "Pin each planted foot point where it lands (legs and root translation move, nothing else);\n"
                    "the change fades in and out over the blend time"
                )
            imgui.tree_pop()
        for r in state.edit_reports:
            if isinstance(r, CleanupReport):
                imgui.text_colored(
                    DIM_COLOR,
                    f"slide {r.slide_before_mm:.3g} -> {r.slide_after_mm:.3g} mm/frame, "
                    f"{r.contacts.n_spans} spans, {r.changed_frames} frames",
                )
        if imgui.button("Key pose"):
            out.append(it.KeyCurrentPose())
        self.probe.item("motion.key")
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip("Keep the pose posed on this frame (its targets), faded in and out over the window")
        imgui.same_line()
        imgui.set_next_item_width(-1)
        changed, w = imgui.slider_int("##key_window", state.key_window, 0, 240, "window +-%d frames")
        self.probe.item("motion.key_window")
        if changed:
            out.append(it.SetKeyWindow(w))
        for i, op in enumerate(state.edit.ops):
            if imgui.small_button(f"x##edit{i}"):
                out.append(it.RemoveEdit(i))
            self.probe.item(f"motion.edit.{i}.remove")
            imgui.same_line()
            if imgui.selectable(f"{i + 1}. {describe(op)}##edit{i}", False)[0] and isinstance(op, KeyPose):
                out.append(it.SetFrame(state.edit.original.index_of_frame(op.frame)))
            self.probe.item(f"motion.edit.{i}")
        if imgui.button("Save edits (Ctrl+S)"):
            out.append(it.SaveEdits())
        self.probe.item("motion.save_edits")
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip(
                "Write the list of edits beside the motion (walk.amc -> walk.edits.json);\n"
                "loading the motion again reopens them"
            )

    # -- Output --------------------------------------------------------------------
    def _output(self, state: ViewerState, out: list[it.Intent]) -> None:
        if not self._section("Output", "output", False):
            return
        imgui.set_next_item_width(200 * self.scale)
        _, self.save_path = imgui.input_text("##save", self.save_path)
        imgui.same_line()
        if imgui.button("Save pose"):
            out.append(it.SavePose(self.save_path))
        self.probe.item("output.save")
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip("The pose shown as a one-frame file: .amc, or .bvh (by the name's extension)")
        if state.motion is not None:
            imgui.set_next_item_width(200 * self.scale)
            _, self.motion_save_path = imgui.input_text("##save_motion", self.motion_save_path)
            imgui.same_line()
            if imgui.button("Save motion"):
                out.append(it.SaveMotion(self.motion_save_path))
            self.probe.item("output.save_motion")
            if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
                imgui.set_tooltip("The whole motion: .amc (frame numbers kept) or .bvh (by the name's extension)")
        imgui.set_next_item_width(200 * self.scale)
        _, self.shot_path = imgui.input_text("##shot", self.shot_path)
        imgui.same_line()
        if imgui.button("Screenshot PNG"):
            out.append(it.Screenshot(self.shot_path))
        self.probe.item("output.screenshot")
        changed, b = imgui.checkbox("Joint axes", state.show_axes)
        if changed:
            out.append(it.ShowAxes(b))
        imgui.same_line()
        if imgui.button("Frame (F)"):
            out.append(it.FrameAll())
        imgui.same_line()
        if imgui.button("Reset view"):
            out.append(it.ResetCamera())
        frame_ms = 1000.0 / state.fps_measured if state.fps_measured else 0.0
        imgui.text(f"{state.fps_measured:.1f} fps  ({frame_ms:.2f} ms/frame)")
