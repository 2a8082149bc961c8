"""The Solver section: the settings, Step, Solve, Reset pose, the status and the convergence plot."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any, NamedTuple

import numpy as np
from imgui_bundle import imgui, implot
from numpy.typing import NDArray

from ik_viewer import IKSettings
from ik_viewer.errors import SettingsError
from ik_viewer.ik import METHODS
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.state import ViewerState

from .base import ERROR_COLOR, OK_COLOR, PanelBase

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


class SolverSection(PanelBase):
    """The Solver section (a part of :class:`~ik_viewer.viewer.panel.Panel`)."""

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
        changed, b = self.probe.record(
            "solver.continuous", imgui.checkbox("Solve continuously", state.solve_continuously)
        )
        self._tip("continuous")
        if changed:
            out.append(it.SetSolveContinuously(b))
        if self.settings_error:
            imgui.push_text_wrap_pos(self.width - 12 * self.scale)
            self.probe.text("solver.error", self.settings_error, ERROR_COLOR, text=self.settings_error)
            imgui.pop_text_wrap_pos()
        if self.probe.record("solver.step", imgui.button("Step##one_iteration")):
            out.append(it.StepSolver())
        self._tip("step_button")
        imgui.same_line()
        if self.probe.record("solver.solve", imgui.button("Solve")):
            out.append(it.Solve())
        self._tip("solve")
        imgui.same_line()
        if self.probe.record("solver.reset", imgui.button("Reset pose")):
            out.append(it.ResetPose())
        self._tip("reset")
        st = state.status
        label, color = ("Stable", OK_COLOR) if st.converged else ("Unstable", ERROR_COLOR)
        self.probe.text("solver.status", label, color, text=label)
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

    def _tip(self, key: str) -> None:
        """The tooltip of the last item (shown after imgui's hover delay), from :data:`SOLVER_TIPS`."""
        text = SOLVER_TIPS[key]
        self.probe.item(f"tip.{key}", text=text)
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip(text)
