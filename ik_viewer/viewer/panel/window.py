"""The window's imgui parts: :class:`Panel` draws the side panel's sections in order, the playback
strip under the scene and the status bar along the bottom (:mod:`ik_viewer.viewer.layout`), and
returns the intents."""

from __future__ import annotations

from imgui_bundle import imgui

from ik_viewer.viewer import intents as it
from ik_viewer.viewer.layout import panel_width_limits
from ik_viewer.viewer.state import ViewerState

from .chain import ChainSection
from .files import FilesSection
from .header import HeaderSection
from .locks import LocksSection
from .motion import MotionSection
from .output import OutputSection
from .pins import PinsSection
from .retarget import RetargetSection
from .solver import SolverSection
from .status import StatusSection
from .strip import StripSection

PANEL_WINDOW = "ik-viewer"
"""The side panel's imgui window (its width is kept in imgui's ini file under this name)."""


class Panel(
    HeaderSection,
    FilesSection,
    ChainSection,
    LocksSection,
    SolverSection,
    PinsSection,
    MotionSection,
    RetargetSection,
    OutputSection,
    StripSection,
    StatusSection,
):
    """The panel: its widget state (see :class:`~ik_viewer.viewer.panel.PanelBase`) and its sections, in order.

    Args:
        scale: The monitor's content scale (sizes the panel).
        probe_path: Where to write the UI probe (see :mod:`ik_viewer.viewer.panel`).
        sections: Which sections are open, ``{key: open}`` (the last run's, :mod:`ik_viewer.viewer.ini`).
    """

    def draw(self, state: ViewerState, width: float, height: float) -> list[it.Intent]:
        """Draw the side panel, the playback strip and the status bar in a window ``width`` x ``height``
        pixels (cut by :meth:`layout`); the panel's width is the user's (its right edge drags).

        Returns:
            What the user asked for, in order.
        """
        out: list[it.Intent] = []
        self._sync_outputs(state)
        lay = self.layout(state.motion is not None, width, height)
        lo, hi = panel_width_limits(width, self.scale)
        imgui.set_next_window_pos(imgui.ImVec2(0, 0))
        imgui.set_next_window_size(imgui.ImVec2(lay.panel_width, lay.panel_height), imgui.Cond_.first_use_ever)
        imgui.set_next_window_size_constraints(imgui.ImVec2(lo, lay.panel_height), imgui.ImVec2(hi, lay.panel_height))
        flags = imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_collapse | imgui.WindowFlags_.no_title_bar
        imgui.begin(PANEL_WINDOW, None, flags)
        self._width = float(imgui.get_window_width())
        self.probe.value("panel", {"width": self._width})
        self._header(state, out)
        self._files(state, out)
        self._chain(state, out)
        self._locks(state, out)
        self._solver(state, out)
        self._pins(state, out)
        if state.motion is not None:
            self._motion(state, out)
        self._retarget(state, out)
        self._output(state, out)
        imgui.end()
        scene = lay.scene
        if state.motion is not None:
            self._strip(state, lay.strip, out)
        self._status_bar(state, lay.status, out)
        if state.show_help:
            self._help(scene.x, scene.height, out)
        if self._browse is not None:
            self._browser(scene.x, scene.height, out)
        if state.unsaved_prompt is not None:
            self._unsaved_prompt(state, scene.x, scene.height, out)
        self._confirm_overwrite(out)
        self.probe.flush()
        return out
