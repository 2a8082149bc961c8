"""Inverse kinematics for Acclaim skeletons (numpy and the standard library only).

* :func:`solve_ik`: solve one IK problem (pure: returns a new pose), its goals
  :class:`PositionGoal`, :class:`OrientationGoal` and :class:`PoleGoal` and its
  :class:`IKSettings` (or keywords, adapted in one place: :func:`~ik_viewer.ik.front.from_keywords`).
* :func:`solve_ik_batch` / :func:`solve_ik_lanes`: many problems on one chain at once
  (the frames of a clip), the same goals with a point per lane; one result each or arrays.
* :class:`IKSettings` / :class:`IKResult`: frozen settings and result.
* :func:`chain_start_bones`: the valid start bones of an effector.
* :func:`build_chain` / :func:`ik_jacobian`: the chain and its exact Jacobian.
"""

from .batch import LaneResults, solve_ik_batch, solve_ik_lanes
from .chain import Chain, build_chain, chain_start_bones
from .goals import Goal, OrientationGoal, PoleGoal, PositionGoal
from .jacobian import chain_jacobian, ik_jacobian
from .settings import METHODS, REASONS, IKResult, IKSettings
from .solve import solve_ik

__all__ = [
    "METHODS",
    "REASONS",
    "Chain",
    "Goal",
    "IKResult",
    "IKSettings",
    "LaneResults",
    "OrientationGoal",
    "PoleGoal",
    "PositionGoal",
    "build_chain",
    "chain_jacobian",
    "chain_start_bones",
    "ik_jacobian",
    "solve_ik",
    "solve_ik_batch",
    "solve_ik_lanes",
]
