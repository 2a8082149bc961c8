"""The imgui panel, headless: it draws for real skeletons and turns clicks into intents."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from samples import sample

from ik_viewer import load_amc, load_asf
from ik_viewer.resources import default_motion_path, default_skeleton_path
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.controller import Controller, build_state

imgui = pytest.importorskip("imgui_bundle").imgui

from ik_viewer.viewer.panel import SOLVER_TIPS, Panel, convergence_axes  # noqa: E402

W, H = 1280, 720
VP = Viewport(360, 0, W - 360, H - 180)  # the scene: above the playback strip and the status bar


OPEN_AT_START = ("files.header", "chain.header", "locks.header", "solver.header", "motion.header")
"""The panel's sections open in a fresh layout, top to bottom (their headers' probe keys)."""


class Harness:
    """Runs panel frames with scripted mouse input."""

    def __init__(self, controller: Controller, probe: Path) -> None:
        self.c = controller
        self.panel = Panel(1.0, str(probe))
        self.probe = probe
        self.t = 0.0

    def frame(self) -> list[it.Intent]:
        io = imgui.get_io()
        self.t += 1 / 60
        io.delta_time = 1 / 60
        imgui.new_frame()
        out = self.panel.draw(self.c.state, W, H)
        imgui.render()
        self.c.apply_all(out)
        return out

    def rects(self) -> dict:  # type: ignore[type-arg]
        return json.loads(self.probe.read_text())

    def fold(self, last: str) -> None:
        """Fold the sections open at start (:data:`OPEN_AT_START`), from the first to ``last``, a header's key."""
        for key in OPEN_AT_START[: OPEN_AT_START.index(last) + 1]:
            self.click(key)

    def fold_then_open(self, last: str, *keys: str) -> dict:  # type: ignore[type-arg]
        """Draw a few frames, fold the sections open at start down to ``last`` (:meth:`fold`), click each of
        ``keys`` in turn (a header, or a button that opens more), and draw a few frames more: the probe's
        rectangles then."""
        for _ in range(3):
            self.frame()
        self.fold(last)
        for key in keys:
            self.click(key)
        for _ in range(3):
            self.frame()
        return self.rects()

    def click(self, name: str) -> list[it.Intent]:
        item = self.rects()[name]
        assert item["visible"], f"{name} is scrolled out of view"
        x0, y0, x1, y1 = item["rect"]
        x, y = (x0 + x1) / 2, (y0 + y1) / 2
        io = imgui.get_io()
        io.add_mouse_pos_event(x, y)
        self.frame()
        io.add_mouse_button_event(0, True)
        out = self.frame()
        io.add_mouse_button_event(0, False)
        out += self.frame()
        out += self.frame()
        return out


def make(path: Path | None = None, motion: Path | None = None) -> Controller:
    skel = load_asf(path or default_skeleton_path())
    mot = load_amc(motion, skel) if motion else load_amc(default_motion_path(), skel) if path is None else None
    return Controller(build_state(skel, str(path or default_skeleton_path()), mot, None, viewport=VP), VP)


def test_panel_draws_for_the_bundled_and_real_skeletons(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    for asf, amc in [(None, None), ("cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc"), ("tabs/test.asf", None)]:
        c = make(sample(asf) if asf else None, sample(amc) if amc else None)
        h = Harness(c, tmp_path / "probe.json")
        for _ in range(3):
            assert h.frame() == []  # drawing alone asks for nothing
        rects = h.rects()
        for key in ("files.header", "chain.header", "locks.header", "solver.header", "solver.status"):
            assert key in rects
        # One checkbox per DOF of every bone on the open effector path.
        skel = c.state.skeleton
        for i in skel.ancestors(skel.index(c.state.end_bone)):
            for d in skel.bones[i].dofs:
                assert f"locks.{skel.bones[i].name}.{d}" in rects
        assert ("motion.header" in rects) == (c.state.motion is not None)


def test_clicking_a_dof_checkbox_locks_that_dof(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    h = Harness(make(), tmp_path / "probe.json")
    h.frame()
    h.frame()
    out = h.click("locks.rhumerus.rx")
    assert it.SetLock("rhumerus", "rx", True) in out
    assert h.c.state.locked == {"rhumerus": {"rx"}}
    out = h.click("locks.rhumerus.rx")
    assert it.SetLock("rhumerus", "rx", False) in out
    assert h.c.state.locked == {}


def test_solve_and_step_buttons(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    c = make()
    c.apply(it.SetSolveContinuously(False))
    c.apply(it.SetTarget(tuple(c.state.target + [0.0, 1.0, 1.0])))
    h = Harness(c, tmp_path / "probe.json")
    h.frame()
    h.frame()
    h.click("locks.header")  # fold the DOF tree so the solver buttons are in view
    # Nothing was solved yet and the hand is away from the target: the status says so
    # (it said "Stable", describing a solve from before the target moved).
    assert h.rects()["solver.status"]["text"] == "Unstable"
    assert it.StepSolver() in h.click("solver.step")
    assert c.state.status.iterations == 1 and not c.state.status.converged
    h.frame()
    assert h.rects()["solver.status"]["text"] == "Unstable"
    assert it.Solve() in h.click("solver.solve")
    h.frame()
    assert c.state.status.converged and h.rects()["solver.status"]["text"] == "Stable"


def test_path_field_loads_and_shows_errors(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    bad = tmp_path / "bad.asf"
    bad.write_text(":version 1.10\n:root\n  order TX\n  nonsense here\n")
    h = Harness(make(), tmp_path / "probe.json")
    h.frame()
    h.frame()
    assert "files.open" in h.rects()  # the Files section starts open
    assert h.rects()["files.path"]["visible"]
    h.panel.path_text = str(bad)  # typing is imgui's business; the field holds the text
    skel = h.c.state.skeleton
    out = h.click("files.load")
    assert it.LoadFiles((str(bad),)) in out
    assert h.c.state.skeleton is skel
    h.frame()
    err = h.rects()["error"]
    assert err["visible"] and "bad.asf:" in err["text"]


def test_an_invalid_setting_is_shown_in_the_panel_and_never_sent(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    h = Harness(make(), tmp_path / "probe.json")
    h.frame()
    h.frame()
    cfg = h.c.state.solver
    assert h.panel.edit_solver(cfg, epsilon=0.0) == []  # e.g. half-typed in the Epsilon field
    h.click("locks.header")  # fold the DOF tree so the solver section is in view
    h.frame()
    err = h.rects()["solver.error"]
    assert err["visible"] and err["text"].startswith("epsilon must be > 0")
    assert h.c.state.solver is cfg and h.c.state.error is None
    out = h.panel.edit_solver(cfg, epsilon=0.01, method="pinv")
    assert out == [it.SetSolver(replace(cfg, epsilon=0.01, method="pinv"))]
    h.c.apply_all(out)
    h.frame()
    assert "solver.error" not in h.rects() and h.c.state.solver.method == "pinv"


def test_the_method_list_is_the_solvers() -> None:
    from ik_viewer.ik import METHODS

    assert METHODS == ("pinv", "dls", "sdls")  # one list; the panel's combo and --method use it


def test_the_follow_checkbox_sends_its_intent(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    h = Harness(make(), tmp_path / "probe.json")
    h.frame()
    h.frame()
    h.click("locks.header")  # fold the DOF tree so the motion section is in view
    h.click("solver.header")
    h.frame()
    assert h.rects()["motion.follow"]["text"] == "on"
    assert it.SetFollow(False) in h.click("motion.follow")
    h.frame()
    assert not h.c.state.follow and h.rects()["motion.follow"]["text"] == "off"


@pytest.mark.parametrize("n", [0, 1, 3, 8, 9, 17, 100, 1000])
def test_the_plot_has_whole_iteration_ticks(n: int) -> None:
    axes = convergence_axes([2.0**-k for k in range(n + 1)], 1e-3)
    assert all(t == int(t) for t in axes.x_ticks) and axes.x_ticks[0] == 0.0
    assert 2 <= len(axes.x_ticks) <= 9 and axes.x_ticks[-1] <= axes.x_max == max(n, 1)
    steps = np.diff(axes.x_ticks)
    assert np.all(steps == steps[0]) and steps[0] >= 1


def test_the_plot_log_axis_is_clamped_to_a_hundredth_of_epsilon() -> None:
    axes = convergence_axes([3.0, 0.1, 1e-5, 0.0], 1e-3)
    assert axes.y_min == pytest.approx(1e-5)
    assert list(axes.errors) == pytest.approx([3.0, 0.1, 1e-5, 1e-5])  # nothing below the floor (no log of 0)
    assert axes.y_max >= 3.0
    small = convergence_axes([1e-4], 1e-3)  # converged from the start: epsilon is still on the axis
    assert small.y_min < 1e-3 < small.y_max
    assert convergence_axes([], 1e-3).errors.size == 0


def test_every_solver_control_has_a_tooltip_shown_on_hover(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    h = Harness(make(), tmp_path / "probe.json")
    h.frame()
    h.frame()
    h.click("locks.header")  # fold the DOF tree so the solver section is in view
    h.frame()
    rects = h.rects()
    assert {k[4:] for k in rects if k.startswith("tip.")} == set(SOLVER_TIPS)
    for key, text in SOLVER_TIPS.items():
        assert rects[f"tip.{key}"]["text"] == text and text.isascii()  # the default font has ASCII only
    tip = imgui.internal.find_window_by_name("##Tooltip_00")
    assert tip is None or not tip.active
    # Resting on Step shows its tooltip after imgui's delay.
    x0, y0, x1, y1 = rects["tip.step_button"]["rect"]
    io = imgui.get_io()
    io.add_mouse_pos_event((x0 + x1) / 2, (y0 + y1) / 2)
    for _ in range(60):  # one second
        h.frame()
    tip = imgui.internal.find_window_by_name("##Tooltip_00")
    assert tip is not None and tip.active


def test_a_target_field_takes_a_typed_number_on_a_single_click(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    h = Harness(make(), tmp_path / "probe.json")
    h.frame()
    h.frame()
    before = h.c.state.target.copy()
    assert h.click("chain.target.y") == []  # one click: the field has the keyboard, its text selected
    io = imgui.get_io()
    for ch in "-12.5":  # replaces the selected text
        io.add_input_character(ord(ch))
        assert h.frame() == []  # nothing is sent while typing
    assert h.c.state.target == pytest.approx(before)
    io.add_key_event(imgui.Key.enter, True)
    out = h.frame()
    io.add_key_event(imgui.Key.enter, False)
    out += h.frame()
    assert out == [it.SetTarget((before[0], -12.5, before[2]))]
    assert h.c.state.target == pytest.approx([before[0], -12.5, before[2]])
    h.frame()
    assert h.frame() == []  # sent once


def test_the_help_overlay_lists_the_controls_and_closes(gui, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from ik_viewer.viewer.interaction import CONTROLS, plain

    h = Harness(make(), tmp_path / "probe.json")
    h.frame()
    h.frame()
    assert "help" not in h.rects()
    assert it.ToggleHelp() in h.click("help.button")
    h.frame()
    help_ = h.rects()["help"]
    assert help_["rows"] == [[plain(a), plain(b)] for a, b in CONTROLS]
    x0, y0, x1, y1 = help_["rect"]
    assert x0 >= VP.x and x1 <= W and 0 <= y0 < y1 <= H  # over the scene, not the panel
    # The title bar's close button.
    io = imgui.get_io()
    io.add_mouse_pos_event(x1 - 12, y0 + 9)
    h.frame()
    io.add_mouse_button_event(0, True)
    out = h.frame()
    io.add_mouse_button_event(0, False)
    out += h.frame() + h.frame()
    assert it.ShowHelp(False) in out and not h.c.state.show_help
    h.frame()
    assert "help" not in h.rects()


def test_the_panel_sections_share_no_method_name() -> None:
    """Panel is its sections (one class a module, over PanelBase): none hides another's method."""
    from collections import Counter

    from ik_viewer.viewer.panel import PanelBase

    sections = [k for k in Panel.__mro__ if issubclass(k, PanelBase) and k not in (Panel, PanelBase)]
    assert len({k.__module__ for k in sections}) == len(sections) >= 8
    names = Counter(n for k in (*sections, PanelBase) for n in vars(k) if not n.startswith("__"))
    assert [n for n, count in names.items() if count > 1] == []
