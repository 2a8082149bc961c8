"""The imgui panel: reads the state, returns intents. It never changes the state.

Sections: Files, Chain, DOF locks, Solver (with the implot convergence plot),
Pins, Motion (when a motion is loaded) and Output.

For tests and scripts, setting ``IK_VIEWER_UI_PROBE=FILE`` makes the panel
write the screen rectangles of its main widgets (and the error text) to FILE
as JSON whenever they change; the end-to-end tests click real widgets there.

Modules:
    window: :class:`Panel`, the sections drawn in order, docked on the left.
    base: :class:`PanelBase`: the widget state, colours, size and section headers the sections share.
    probe: :class:`Probe`, the UI probe file.
    header, files, chain, locks, solver, pins, motion (with timeline and edits), output:
        one section each, a class :class:`Panel` is made of.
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
