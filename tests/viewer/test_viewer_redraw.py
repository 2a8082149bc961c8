"""When the window draws (viewer/redraw.py), without a window: frames only when something changed."""

from __future__ import annotations

import numpy as np
import pytest

from ik_viewer import load_amc, load_asf
from ik_viewer.resources import default_motion_path, default_skeleton_path
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.controller import Controller, build_state
from ik_viewer.viewer.redraw import FRAMES_AFTER_INPUT, IDLE_WAKE_S, LATER_FRAMES_S, Redraw, animating


def frames_drawn(r: Redraw, t0: float, t1: float, step: float = 0.01, busy: bool = False) -> list[float]:
    """Run a loop from t0 to t1 that draws whenever a frame is due; the times it drew."""
    out = []
    for t in np.arange(t0, t1, step):
        if r.due(float(t), busy):
            r.drawn(float(t))
            out.append(float(t))
    return out


def test_start_up_draws_a_few_frames_then_nothing() -> None:
    r = Redraw()
    assert len(frames_drawn(r, 0.0, 5.0)) == FRAMES_AFTER_INPUT
    assert not r.due(5.0, busy=False) and r.timeout(5.0) == IDLE_WAKE_S


def test_input_owes_a_few_frames_and_the_tooltip_frames_later() -> None:
    r = Redraw()
    frames_drawn(r, 0.0, 1.0)
    r.input(10.0)
    drawn = frames_drawn(r, 10.0, 20.0)
    assert drawn[:FRAMES_AFTER_INPUT] == pytest.approx([10.0, 10.01, 10.02])
    later = drawn[FRAMES_AFTER_INPUT:]
    assert len(later) == len(LATER_FRAMES_S)
    assert later == pytest.approx([10.0 + d for d in LATER_FRAMES_S], abs=0.011)
    # The wait in between ends when the next later frame is due, never in the past.
    r.input(30.0)
    frames_drawn(r, 30.0, 30.05)
    assert r.timeout(30.05) == pytest.approx(LATER_FRAMES_S[0] - 0.05, abs=0.011)
    assert r.timeout(99.0) >= 0.0


def test_a_busy_state_draws_every_frame_and_a_change_owes_one() -> None:
    r = Redraw()
    frames_drawn(r, 0.0, 1.0)
    assert len(frames_drawn(r, 1.0, 2.0, busy=True)) == 100
    r.changed()
    assert len(frames_drawn(r, 2.0, 3.0)) == 1


def test_the_state_animates_while_playing_solving_or_taking_a_screenshot() -> None:
    skel = load_asf(default_skeleton_path())
    c = Controller(build_state(skel, "x.asf", load_amc(default_motion_path(), skel)))
    s = c.state
    assert not animating(s)
    c.apply(it.SetPlaying(True))
    assert animating(s)
    c.apply(it.SetPlaying(False))
    c.apply(it.SetTarget(tuple(s.target + [1.0, 1.0, 0.0])))
    assert animating(s)  # a solve to run
    c.tick(1 / 60)
    assert not animating(s)  # converged: nothing more to do
    c.apply(it.SetSolveContinuously(False))
    c.apply(it.SetTarget(tuple(s.target + [1.0, 0.0, 0.0])))
    assert not animating(s)  # waits for Step or Solve
    c.apply(it.Screenshot("shot.png"))
    assert animating(s)
