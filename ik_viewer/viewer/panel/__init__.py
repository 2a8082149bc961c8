"""The imgui parts of the window: read the state, return intents. They never change the state.

The side panel's sections: Files, Chain, DOF locks, Solver (with the implot
convergence plot), Pins, Motion (when a motion is loaded: the edits, the
foot-point picker, the contact plot) and Output; under the scene the playback
strip (with the timeline), and the status bar along the bottom
(:mod:`ik_viewer.viewer.layout` cuts the window for them).

For tests and scripts, setting ``IK_VIEWER_UI_PROBE=FILE`` makes the panel
write the screen rectangles of its main widgets (and the error text) to FILE
as JSON whenever they change; the end-to-end tests click real widgets there.

Modules:
    window: :class:`Panel`, the sections drawn in order, docked on the left.
    base: :class:`PanelBase`: the widget state, colours, size and section headers the sections share.
    probe: :class:`Probe`, the UI probe file.
    header, files, chain, locks, solver, pins, motion (with edits), output:
        one section each, a class :class:`Panel` is made of.
    strip (with timeline), status: the playback strip and the status bar (with the unsaved-edits prompt).
"""

from .base import DIM_COLOR, ERROR_COLOR, OK_COLOR, PANEL_WIDTH, PanelBase
from .probe import Probe
from .solver import SOLVER_TIPS, PlotAxes, convergence_axes
from .window import Panel

__all__ = [
    "DIM_COLOR",
    "ERROR_COLOR",
    "OK_COLOR",
    "PANEL_WIDTH",
    "SOLVER_TIPS",
    "Panel",
    "PanelBase",
    "PlotAxes",
    "Probe",
    "convergence_axes",
]
