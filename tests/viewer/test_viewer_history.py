"""Undo and redo over intents, without a window: one step per user action, exact, bounded."""

from __future__ import annotations

import numpy as np
import pytest

from ik_viewer.resources import default_motion_path, default_skeleton_path
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.controller import Controller
from ik_viewer.viewer.history import UNDO_LIMIT
from ik_viewer.viewer.interaction import key_intents

VP = Viewport(360, 0, 920, 720)


def look(c: Controller) -> tuple:  # type: ignore[type-arg]
    """Everything undo promises to give back, exactly (bytes, not approximations)."""
    s = c.state
    return (
        s.pose.values.tobytes(),
        s.base.pose.values.tobytes(),
        s.target.tobytes(),
        s.frame_index,
        s.end_bone,
        s.start_bone,
        tuple(sorted((b, tuple(sorted(d))) for b, d in s.locked.items())),
        tuple(sorted((b, p.tobytes()) for b, p in s.pins.items())),
    )


def settle(c: Controller, n: int = 6) -> None:
    for _ in range(n):
        c.tick(1 / 60)


def drag(c: Controller, offset: tuple[float, float, float], steps: int = 4) -> None:
    c.apply(it.BeginDrag())
    start = c.state.target.copy()
    for k in range(1, steps + 1):
        c.apply(it.SetTarget(tuple(start + np.array(offset) * k / steps)))
        settle(c, 2)
    c.apply(it.EndDrag())
    settle(c)


ACTIONS = [
    lambda c, r: drag(c, tuple(r.uniform(-1.5, 1.5, 3))),
    lambda c, r: c.apply(it.SetLock(r.choice(["rhumerus", "rradius", "lowerback"]), "rx", bool(r.integers(2)))),
    lambda c, r: c.apply(it.LockAll()),
    lambda c, r: c.apply(it.UnlockAll()),
    lambda c, r: c.apply(it.AddPin()),
    lambda c, r: c.apply(it.ClearPins()),
    lambda c, r: c.apply(it.Solve()),
    lambda c, r: c.apply(it.StepSolver()),
    lambda c, r: c.apply(it.ResetPose()),
    lambda c, r: c.apply(it.SetFrame(int(r.integers(0, 300)))),
    lambda c, r: c.apply(it.SetEffector(r.choice(["lhand", "rfingers", "lfoot"]))),
    lambda c, r: c.apply(it.SetTarget(tuple(c.state.target + r.uniform(-1, 1, 3)))),
]


@pytest.mark.parametrize("seed", range(8))
def test_random_actions_then_undo_all_give_back_the_start_exactly_and_redo_all_the_end(ctl, seed) -> None:  # type: ignore[no-untyped-def]
    r = np.random.default_rng(seed)
    start = look(ctl)
    for _ in range(12):
        ACTIONS[int(r.integers(len(ACTIONS)))](ctl, r)
        settle(ctl)
    end = look(ctl)
    depth = ctl.state.undo_depth
    assert depth >= 1
    for _ in range(depth):
        ctl.apply(it.Undo())
        settle(ctl)  # nothing re-solves after an undo: the pose is the one that went with its target
    assert look(ctl) == start
    assert ctl.state.undo_depth == 0 and ctl.state.redo_depth == depth
    ctl.apply(it.Undo())
    assert ctl.state.message == "nothing to undo" and look(ctl) == start
    for _ in range(depth):
        ctl.apply(it.Redo())
        settle(ctl)
    assert look(ctl) == end and ctl.state.redo_depth == 0


def test_one_step_per_user_action(ctl: Controller) -> None:
    drag(ctl, (0.5, 1.0, 0.0), steps=8)  # a whole drag, many SetTargets and solves
    assert ctl.state.undo_depth == 1
    ctl.apply(it.BeginEdit())  # the frame slider, held and moved through many frames
    for f in range(10, 60, 5):
        ctl.apply(it.SetFrame(f))
    ctl.apply(it.EndEdit())
    assert ctl.state.undo_depth == 2
    ctl.apply(it.SetLock("rhumerus", "rx", True))
    ctl.apply(it.SetLock("rhumerus", "rx", True))  # changes nothing: no step
    ctl.apply(it.AddPin())
    ctl.apply(it.ShowAxes(True))  # not posing: no step
    ctl.apply(it.Orbit(10, 5))
    assert ctl.state.undo_depth == 4
    frame_before_slider = 0
    ctl.apply(it.Undo())
    ctl.apply(it.Undo())
    assert ctl.state.locked == {} and ctl.state.pins == {}
    ctl.apply(it.Undo())
    assert ctl.state.frame_index == frame_before_slider
    ctl.apply(it.Redo())
    assert ctl.state.frame_index == 55
    ctl.apply(it.SetLock("lfemur", "rx", True))  # a new action drops what could be redone
    assert ctl.state.redo_depth == 0


def test_undo_stops_playback_and_does_not_resolve(ctl: Controller) -> None:
    drag(ctl, (0.0, 1.5, 0.5))
    before_undo = look(ctl)
    ctl.apply(it.SetPlaying(True))
    ctl.apply(it.Undo())
    assert not ctl.state.playing and not ctl.state.needs_solve
    settle(ctl)
    assert look(ctl) != before_undo
    np.testing.assert_array_equal(ctl.state.pose.values, ctl.state.base.pose.values)


def test_the_history_is_bounded_and_a_load_starts_a_new_one(ctl: Controller) -> None:
    for k in range(UNDO_LIMIT + 25):
        ctl.apply(it.SetTarget(tuple(ctl.state.target + [0.001 * ((-1) ** k), 0.0, 0.0])))
    assert ctl.state.undo_depth == UNDO_LIMIT
    ctl.apply(it.LoadMotion(str(default_motion_path())))
    assert ctl.state.undo_depth == 0 and ctl.state.redo_depth == 0
    ctl.apply(it.SetFrame(3))
    ctl.apply(it.LoadSkeleton(str(default_skeleton_path())))
    assert ctl.state.undo_depth == 0


def test_keys() -> None:
    assert key_intents("z", ctrl=True, typing=False) == [it.Undo()]
    assert key_intents("z", ctrl=True, typing=False, shift=True) == [it.Redo()]
    assert key_intents("y", ctrl=True, typing=False) == [it.Redo()]
    assert key_intents("z", ctrl=True, typing=True) == []  # a text field's own undo
    assert key_intents("z", ctrl=False, typing=False) == []


def test_a_frame_drag_through_the_panel_slider_is_one_step(gui, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from imgui_bundle import imgui
    from test_viewer_panel import Harness, make

    h = Harness(make(), tmp_path / "probe.json")
    h.frame()
    h.frame()
    assert h.rects()["history.undo"]["text"] == "0"
    for section in ("chain.header", "locks.header", "solver.header"):  # folded: the Motion section is in view
        h.click(section)
    h.frame()
    assert h.rects()["motion.frame"]["visible"]
    x0, y0, x1, y1 = h.rects()["motion.frame"]["rect"]
    io = imgui.get_io()
    io.add_mouse_pos_event(x0 + 5, (y0 + y1) / 2)
    h.frame()
    io.add_mouse_button_event(0, True)
    h.frame()
    for k in range(1, 6):
        io.add_mouse_pos_event(x0 + 5 + k * (x1 - x0) / 8, (y0 + y1) / 2)
        h.frame()
    io.add_mouse_button_event(0, False)
    h.frame()
    h.frame()
    assert h.c.state.frame_index > 0
    assert h.c.state.undo_depth == 1
    assert it.Undo() in h.click("history.undo")
    assert h.c.state.frame_index == 0 and h.c.state.redo_depth == 1
