"""IK on BVH skeletons: the exact Jacobian, solve_ik, and the solved pose written as BVH and read back."""

from __future__ import annotations

import numpy as np
import pytest
from samples import bvh_sample

import ik_viewer
from ik_viewer import Pose, forward_kinematics, ik_jacobian, solve_ik
from ik_viewer.formats.bvh import load_bvh, write_bvh

CASES = [  # (sample, effector, start)
    ("bvh_example.bvh", "LeftHand", "Spine"),  # through a helper bone (LeftShoulder_offset)
    ("cmu_12_01_walk.bvh", "RightHand", "LowerBack"),  # ZYX joints, zero offsets
    ("bvh_test3.bvh", "RightUpLeg", "Hips"),
]


@pytest.mark.parametrize("name,effector,start", CASES)
def test_jacobian_matches_finite_differences(name, effector, start):
    skel, motion = load_bvh(bvh_sample(name))
    pose = motion[len(motion) // 2]
    J = ik_jacobian(skel, pose, [effector], start=start)
    i = skel.index(effector)
    starts = ik_viewer.chain_start_bones(skel, effector)
    chain = set(starts[: starts.index(start) + 1])
    h = 1e-6
    for b in skel.bones:
        for k, d in enumerate(b.dofs):
            col = b.dof_start + k
            if b.name not in chain or d[0] != "r":
                assert not J[:, col].any()
                continue
            plus, minus = pose.values.copy(), pose.values.copy()
            plus[col] += h
            minus[col] -= h
            fd = (forward_kinematics(skel, Pose(plus))[i] - forward_kinematics(skel, Pose(minus))[i]) / (2 * h)
            np.testing.assert_allclose(J[:, col], fd, atol=1e-6 * max(1.0, np.abs(fd).max()))


@pytest.mark.parametrize("name,effector,start", CASES)
def test_solve_ik_on_bvh_and_write_the_result_as_bvh(tmp_path, name, effector, start):
    skel, motion = load_bvh(bvh_sample(name))
    pose = motion[0]
    i = skel.index(effector)
    # a reachable target: where the effector is after bending the chain a little
    rng = np.random.default_rng(1)
    bent = pose.values.copy()
    chain = ik_viewer.chain_start_bones(skel, effector)
    for n in chain[: chain.index(start) + 1]:
        b = skel.bone(n)
        bent[b.dof_slice] += rng.uniform(-0.3, 0.3, len(b.dofs)) * [d[0] == "r" for d in b.dofs]
    target = forward_kinematics(skel, Pose(bent))[i]
    result = solve_ik(skel, pose, {effector: target}, start=start, epsilon=1e-4)
    assert result.converged and result.error < 1e-4
    out = tmp_path / "solved.bvh"
    write_bvh(out, skel, result.pose, order=None)
    again, back = load_bvh(out)
    assert len(back) == 1
    reached = forward_kinematics(again, back[0])[again.index(effector)]
    np.testing.assert_allclose(reached, target, atol=1e-4)
    np.testing.assert_allclose(reached, forward_kinematics(skel, result.pose)[i], atol=1e-9)
    # and in another rotation order, the same point
    write_bvh(out, skel, result.pose, order="XYZ")
    again, back = load_bvh(out)
    np.testing.assert_allclose(forward_kinematics(again, back[0])[again.index(effector)], reached, atol=1e-9)
