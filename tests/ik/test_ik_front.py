"""The keyword front (ik/front.py) and per-lane goals: the keywords of solve_ik, solve_ik_lanes and
solve_ik_batch are one adapter over the typed goals and IKSettings, and batched solves take the
same goals with a point per lane."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

import ik_viewer
from ik_viewer import (
    ChainError,
    IKSettings,
    IKViewerError,
    OrientationGoal,
    PoleGoal,
    PositionGoal,
    solve_ik,
)
from ik_viewer.ik import solve_ik_batch, solve_ik_lanes
from ik_viewer.ik.front import from_keywords
from ik_viewer.model.skeleton import Skeleton
from ik_viewer.resources import default_skeleton_path


@pytest.fixture(scope="module")
def skel() -> Skeleton:
    return ik_viewer.load_asf(default_skeleton_path())


def test_from_keywords_builds_the_goals_and_settings(skel):
    R = np.eye(3)
    goals, cfg = from_keywords(
        {"rhand": (1, 2, 3)}, {"rhand": R}, {"rradius": (0, 0, 9)}, IKSettings(method="pinv"), {"restarts": 2}
    )
    assert goals == (PositionGoal("rhand", (1, 2, 3)), OrientationGoal("rhand", R), PoleGoal("rradius", (0, 0, 9)))
    assert cfg == IKSettings(method="pinv", restarts=2)
    typed = [PositionGoal("lhand", (0.0, 1.0, 2.0))]
    assert from_keywords(typed).goals == tuple(typed) and from_keywords(typed).settings == IKSettings()


def test_a_position_goal_holds_one_point_or_one_per_lane():
    one = PositionGoal("rhand", np.array([1.0, 2.0, 3.0]))
    assert one.lanes is None and one.point == (1.0, 2.0, 3.0)
    per_lane = PositionGoal("rhand", np.arange(12.0).reshape(4, 3))
    assert per_lane.lanes == 4 and per_lane.target[3] == (9.0, 10.0, 11.0)
    assert all(type(x) is float for p in per_lane.target for x in p)
    assert hash(per_lane) == hash(PositionGoal("rhand", np.arange(12.0).reshape(4, 3).tolist()))
    with pytest.raises(IKViewerError, match="three numbers"):
        per_lane.point  # noqa: B018
    with pytest.raises(IKViewerError, match="must be finite"):
        PositionGoal("rhand", [[0.0, np.nan, 0.0], [0.0, 0.0, 0.0]])
    with pytest.raises(IKViewerError, match="three numbers"):
        PositionGoal("rhand", np.zeros((4, 2)))


def _clip(skel: Skeleton, n: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(11)
    poses = np.zeros((n, skel.n_dofs))
    poses[:, skel.bone("rhumerus").dof_slice] = rng.uniform(-0.5, 0.5, (n, 3))
    targets = np.array([8.0, 14.0, 3.0]) + rng.normal(0.0, 2.0, (n, 3))
    return poses, targets


def test_lanes_take_the_goals_the_keywords_make(skel):
    poses, targets = _clip(skel, 6)
    by_keywords = solve_ik_lanes(skel, poses, {"rhand": targets, "lhand": (-8.0, 14.0, 3.0)}, method="pinv")
    goals = [PositionGoal("rhand", targets), PositionGoal("lhand", (-8.0, 14.0, 3.0))]
    typed = solve_ik_lanes(skel, poses, goals, settings=IKSettings(method="pinv"))
    for a, b in ((by_keywords.values, typed.values), (by_keywords.iterations, typed.iterations)):
        np.testing.assert_array_equal(a, b)
    assert typed.chain.effectors == (skel.index("rhand"), skel.index("lhand"))
    batch = solve_ik_batch(skel, poses, goals, method="pinv")
    for i, r in enumerate(batch):
        np.testing.assert_array_equal(r.pose.values, typed.values[i])
        assert r.iterations == typed.iterations[i]


def test_batch_and_lanes_share_one_signature():
    lanes = inspect.signature(solve_ik_lanes)
    batch = inspect.signature(solve_ik_batch)
    assert batch.parameters == lanes.parameters
    assert batch.return_annotation == "list[IKResult]" and lanes.return_annotation == "LaneResults"
    assert [p.name for p in lanes.parameters.values()] == [
        "skel",
        "poses",
        "targets",
        "start",
        "locked",
        "weights",
        "stiffness",
        "settings",
        "overrides",
    ]


def test_lanes_refuse_goals_they_cannot_take(skel):
    poses, targets = _clip(skel, 3)
    with pytest.raises(IKViewerError, match="position goals only"):
        solve_ik_lanes(skel, poses, [PositionGoal("rhand", targets), OrientationGoal("rhand", np.eye(3))])
    with pytest.raises(IKViewerError, match=r"must have shape \(3, 3\) or \(3,\), got \(4, 3\)"):
        solve_ik_lanes(skel, poses, [PositionGoal("rhand", np.zeros((4, 3)))])
    with pytest.raises(ChainError, match="only one PositionGoal"):
        solve_ik_lanes(skel, poses, [PositionGoal("rhand", targets), PositionGoal("rhand", targets)])
    with pytest.raises(IKViewerError, match="three numbers"):
        solve_ik(skel, poses[0], [PositionGoal("rhand", targets)])  # per-lane targets are the lanes'
