"""Typed goals: PositionGoal, OrientationGoal and PoleGoal solve what the keywords solve."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import ik_viewer
import ik_viewer.ik
from ik_viewer import ChainError, IKViewerError, OrientationGoal, PoleGoal, PositionGoal, bone_frames, solve_ik
from ik_viewer.model.skeleton import Skeleton
from ik_viewer.resources import default_skeleton_path


@pytest.fixture(scope="module")
def skel() -> Skeleton:
    return ik_viewer.load_asf(default_skeleton_path())


def _problem(skel: Skeleton) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A reachable hand target, its world frame, and a pole beside the elbow."""
    values = np.zeros(skel.n_dofs)
    values[skel.bone("rhumerus").dof_slice] = 0.4
    values[skel.bone("rradius").dof_slice] = 0.6
    fr = bone_frames(skel, values)
    hand = skel.index("rhand")
    R = fr.G_world_bone[hand] @ skel.bones[hand].C_world_axis
    pole = fr.start_world[skel.index("rradius")] + np.array([0.0, -3.0, -8.0])
    return np.zeros(skel.n_dofs), fr.end_world[hand], R, pole


def test_the_goal_types_are_exported():
    for name in ("PositionGoal", "OrientationGoal", "PoleGoal"):
        assert getattr(ik_viewer, name) is getattr(ik_viewer.ik, name)
        assert name in ik_viewer.__all__ and name in ik_viewer.ik.__all__


def test_goals_are_frozen_checked_and_hold_floats():
    g = PositionGoal("rhand", np.array([1, 2, 3]))
    assert g.target == (1.0, 2.0, 3.0) and all(type(x) is float for x in g.target)
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.target = (0.0, 0.0, 0.0)  # type: ignore[misc]
    assert hash(g) == hash(PositionGoal("rhand", (1.0, 2.0, 3.0)))
    R = OrientationGoal("rhand", np.eye(3))
    assert R.rotation == (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    np.testing.assert_array_equal(R.matrix, np.eye(3))
    assert dataclasses.replace(R, bone="lhand").rotation == R.rotation  # a checked rotation is taken back
    with pytest.raises(IKViewerError, match="three numbers"):
        PositionGoal("rhand", (1.0, 2.0))
    with pytest.raises(IKViewerError, match="finite"):
        PoleGoal("rradius", (0.0, np.nan, 0.0))
    with pytest.raises(IKViewerError, match="not a rotation"):
        OrientationGoal("rhand", 2.0 * np.eye(3))


def test_typed_goals_solve_what_the_keywords_solve(skel):
    pose, target, R, pole = _problem(skel)
    for method in ("dls", "pinv", "sdls"):
        by_keywords = solve_ik(
            skel,
            pose,
            {"rhand": target},
            orientations={"rhand": R},
            poles={"rradius": pole},
            start="rclavicle",
            method=method,
        )
        typed = solve_ik(
            skel,
            pose,
            [PositionGoal("rhand", target), OrientationGoal("rhand", R), PoleGoal("rradius", pole)],
            start="rclavicle",
            method=method,
        )
        assert np.array_equal(typed.pose.values, by_keywords.pose.values)
        assert typed.history == by_keywords.history and typed.reason == by_keywords.reason
        assert typed.pole_errors == by_keywords.pole_errors
        assert typed.orientation_errors == by_keywords.orientation_errors
    # Position goals alone, a tuple of them, and goals mixed with keywords.
    a = solve_ik(skel, pose, (PositionGoal("rhand", target),), start="rclavicle")
    b = solve_ik(skel, pose, {"rhand": target}, start="rclavicle")
    assert np.array_equal(a.pose.values, b.pose.values) and a.history == b.history
    c = solve_ik(skel, pose, [PositionGoal("rhand", target)], orientations={"rhand": R}, start="rclavicle")
    d = solve_ik(skel, pose, [PositionGoal("rhand", target), OrientationGoal("rhand", R)], start="rclavicle")
    assert np.array_equal(c.pose.values, d.pose.values)
    # An orientation goal alone.
    e = solve_ik(skel, pose, [OrientationGoal("rhand", R)], start="rclavicle")
    assert e.converged and set(e.orientation_errors) == {"rhand"}


def test_bad_goal_lists(skel):
    pose, target, R, pole = _problem(skel)
    with pytest.raises(ChainError, match="only one"):
        solve_ik(skel, pose, [PositionGoal("rhand", target), PositionGoal("rhand", target)])
    with pytest.raises(ChainError, match="only one OrientationGoal"):
        solve_ik(skel, pose, [OrientationGoal("rhand", R), OrientationGoal("rhand", R)])
    with pytest.raises(ChainError, match="only one PoleGoal"):
        solve_ik(skel, pose, [PositionGoal("rhand", target), PoleGoal("rradius", pole), PoleGoal("rradius", pole)])
    with pytest.raises(ChainError, match="needs a position target"):
        solve_ik(skel, pose, [OrientationGoal("rhand", R), PoleGoal("rradius", pole)])
    with pytest.raises(IKViewerError, match="PositionGoal, OrientationGoal or PoleGoal"):
        solve_ik(skel, pose, [("rhand", target)])  # type: ignore[list-item]
