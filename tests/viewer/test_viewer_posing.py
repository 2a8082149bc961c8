"""Orientation targets, pole targets and stiffness in the viewer, without a window: the intents,
the solve they ask for, the scene, the pole drag, the panel's toggles and sliders, and undo."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ik_viewer.model.rotations import rotation_log
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.controller import Controller, build_state, default_pole_bone
from ik_viewer.viewer.interaction import LEFT, Mode, Pointer
from ik_viewer.viewer.render.scene import POLE, build_scene

VP = Viewport(360, 0, 920, 720)


@pytest.fixture
def ctl(cmu_ctl: Controller) -> Controller:
    """CMU subject 7's walk, the right arm from the clavicle to the hand as the chain."""
    c = cmu_ctl
    c.apply(it.SetEffector("rhand"))
    c.apply(it.SetStart("rclavicle"))
    return c


def settle(c: Controller, n: int = 40) -> None:
    for _ in range(n):
        c.tick(1 / 60)
        if not c.state.needs_solve:
            return


def rodrigues(w: np.ndarray) -> np.ndarray:
    a = float(np.linalg.norm(w))
    k = w / a
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K


def hand_frame(c: Controller) -> np.ndarray:
    b = c.state.skeleton.bone("rhand")
    return c.state.frames.G_world_bone[b.index] @ b.C_world_axis


def test_an_orientation_target_is_met_with_the_position_and_undo_gives_it_back(ctl: Controller) -> None:
    ctl.apply(it.SetOrientationTarget("rhand", True))
    np.testing.assert_allclose(ctl.state.orientations["rhand"], hand_frame(ctl))
    goal = rodrigues(np.array([0.0, 0.0, 0.5])) @ hand_frame(ctl)  # turned 29 degrees
    ctl.apply(it.SetOrientation("rhand", tuple(goal.reshape(9))))
    settle(ctl)
    s = ctl.state
    assert s.error is None, s.error
    angle = math.degrees(float(np.linalg.norm(rotation_log(goal @ hand_frame(ctl).T))))
    assert angle < 0.5
    hand = s.frames.end_world[s.skeleton.index("rhand")]
    assert np.linalg.norm(hand - s.target) < s.solver.epsilon
    assert s.status.converged
    lines = build_scene(s).lines  # the goal's axes are drawn at the target
    assert len(lines) >= 6 and np.allclose(lines[0, 0:3], s.target * s.scale, atol=1e-5)
    ctl.apply(it.Undo())
    assert not np.allclose(ctl.state.orientations["rhand"], goal)  # the goal before the turn
    ctl.apply(it.SetOrientationTarget("rhand", False))
    assert "rhand" not in ctl.state.orientations
    ctl.apply(it.SetOrientation("rhand", (1.0,) * 9))
    assert "rotation matrix" in (ctl.state.error or "")


def elbow_plane_angle(c: Controller, pole: np.ndarray) -> float:
    """Degrees between the elbow and the plane through shoulder, target and pole (0 on the pole's side)."""
    s = c.state
    skel = s.skeleton
    shoulder = s.frames.start_world[skel.index("rhumerus")]
    elbow = s.frames.start_world[skel.index("rradius")]
    axis = (s.target - shoulder) / np.linalg.norm(s.target - shoulder)

    def side(p: np.ndarray) -> np.ndarray:
        v = p - shoulder
        v = v - axis * (v @ axis)
        return v / np.linalg.norm(v)

    return math.degrees(math.acos(float(np.clip(side(elbow) @ side(pole), -1, 1))))


def test_a_pole_bends_the_elbow_towards_it_and_is_dragged_like_the_target(ctl: Controller) -> None:
    s = ctl.state
    assert default_pole_bone(s.skeleton, "rhand", "rclavicle") == "rradius"
    ctl.apply(it.SetTarget(tuple(s.target + [0.0, 2.0, 1.5])))
    settle(ctl)
    elbow = s.frames.start_world[s.skeleton.index("rradius")]
    shoulder = s.frames.start_world[s.skeleton.index("rhumerus")]
    up = np.array([0.0, 1.0, 0.0])
    pole = elbow + np.cross(ctl.state.target - shoulder, up) * 0.5 + up * 3  # off to one side and up
    ctl.apply(it.SetPole("rradius", tuple(pole)))
    settle(ctl, 80)
    assert ctl.state.error is None, ctl.state.error
    assert elbow_plane_angle(ctl, pole) < 5.0
    hand = ctl.state.frames.end_world[s.skeleton.index("rhand")]
    assert np.linalg.norm(hand - ctl.state.target) < 1e-2  # the pole never costs the target
    scene = build_scene(ctl.state)
    ((bone, centre),) = scene.poles
    assert bone == "rradius" and np.allclose(centre, pole * ctl.state.scale)
    assert any(np.allclose(row[4:8], POLE) for row in scene.spheres)
    # A press on the purple sphere drags the pole, in one undo step.
    px = ctl.state.camera.project(centre, VP)
    pointer = Pointer()
    out = pointer.press(LEFT, float(px[0]), float(px[1]), False, ctl.state, scene, VP)
    assert out == [it.BeginDrag()] and pointer.mode is Mode.DRAG_POLE
    ctl.apply_all(out)
    depth = ctl.state.undo_depth
    ctl.apply_all(pointer.move(float(px[0]) + 30, float(px[1]), ctl.state, VP))
    ctl.apply_all(pointer.move(float(px[0]) + 60, float(px[1]), ctl.state, VP))
    ctl.apply_all(pointer.release(LEFT, float(px[0]) + 60, float(px[1])))
    assert not np.allclose(ctl.state.poles["rradius"], pole)
    assert ctl.state.undo_depth == depth + 1
    ctl.apply(it.Undo())
    np.testing.assert_array_equal(ctl.state.poles["rradius"], pole)
    ctl.apply(it.SetPole("rradius", None))
    assert ctl.state.poles == {}


def spine_turn(c: Controller) -> float:
    skel = c.state.skeleton
    idx = [i for b in ("lowerback", "upperback", "thorax") for i in range(*skel.bone(b).dof_slice.indices(skel.n_dofs))]
    return float(np.degrees(np.abs(c.state.pose.values[idx] - c.state.base.pose.values[idx]).max()))


def test_the_spine_is_stiff_by_default_and_a_stiffness_of_one_frees_it(cmu_walk) -> None:  # type: ignore[no-untyped-def]
    skel, motion = cmu_walk

    def raise_hand(stiffness: float | None) -> float:
        c = Controller(build_state(skel, "07-walk.asf", motion, "07_05-walk.amc", viewport=VP), VP)
        c.apply(it.SetEffector("rhand"))
        c.apply(it.SetStart("lowerback"))
        for bone in ("lowerback", "upperback", "thorax"):
            if stiffness is not None:
                c.apply(it.SetStiffness(bone, stiffness))
        c.apply(it.SetTarget(tuple(c.state.target + [0.0, 6.0, 0.0])))
        settle(c, 80)
        assert c.state.status.converged
        return spine_turn(c)

    assert raise_hand(None) <= 5.0  # the arm goes first
    assert raise_hand(1.0) > 5.0  # as free as the arm: the torso folds


def test_bad_stiffness_is_refused(ctl: Controller) -> None:
    ctl.apply(it.SetStiffness("lowerback", -3.0))
    assert "stiffness" in (ctl.state.error or "") and ctl.state.stiffness == {}


def test_the_panel_toggles_and_the_stiffness_slider(gui, cmu_ctl, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from test_viewer_panel import Harness

    c = cmu_ctl
    h = Harness(c, tmp_path / "probe.json")
    h.frame()
    h.frame()
    rects = h.rects()
    assert rects["locks.lowerback.stiffness"]["text"] == "100"  # the spine's default
    assert rects["locks.rhumerus.stiffness"]["text"] == "1"
    assert it.SetOrientationTarget(c.state.end_bone, True) in h.click("chain.orientation")
    assert c.state.end_bone in c.state.orientations
    out = h.click("chain.pole")
    assert any(isinstance(i, it.SetPole) and i.position is not None for i in out)
    assert list(c.state.poles) == ["rradius"]
    assert it.SetPole("rradius", None) in h.click("chain.pole")
