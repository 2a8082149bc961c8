"""The panel docked on the left: :class:`Panel` draws its sections in order and returns the intents."""

from __future__ import annotations

from imgui_bundle import imgui

from ik_viewer.viewer import intents as it
from ik_viewer.viewer.state import ViewerState

from .chain import ChainSection
from .files import FilesSection
from .header import HeaderSection
from .locks import LocksSection
from .motion import MotionSection
from .output import OutputSection
from .pins import PinsSection
from .solver import SolverSection


class Panel(
    HeaderSection, FilesSection, ChainSection, LocksSection, SolverSection, PinsSection, MotionSection, OutputSection
):
    """The panel: its widget state (see :class:`~ik_viewer.viewer.panel.PanelBase`) and its sections, in order.

    Args:
        scale: The monitor's content scale (sizes the panel).
        probe_path: Where to write the UI probe (see :mod:`ik_viewer.viewer.panel`).
    """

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
