"""solve_ik API: results, purity, settings validation, chain errors (bundled humanoid)."""

from __future__ import annotations

import numpy as np
import pytest

from ik_viewer import (
    ChainError,
    IKSettings,
    Pose,
    SettingsError,
    build_chain,
    chain_start_bones,
    forward_kinematics,
    load_asf,
    solve_ik,
)
from ik_viewer.resources import default_skeleton_path


@pytest.fixture(scope="module")
def skel():
    return load_asf(default_skeleton_path())


def _arm_bones(skel):
    # The effector: a leaf bone with at least three movable ancestors.
    for b in skel.bones:
        if not skel.children(b.index) and len(skel.ancestors(b.index)) >= 5:
            return b.name
    raise AssertionError("no long chain in the bundled skeleton")


def test_reaches_fk_target_and_is_pure(skel):
    eff = _arm_bones(skel)
    rng = np.random.default_rng(3)
    v = rng.uniform(-0.3, 0.3, skel.n_dofs)
    v[:3] = 0.0
    target = forward_kinematics(skel, Pose(v))[skel.index(eff)]
    pose = skel.rest_pose()
    before = pose.values.copy()
    r = solve_ik(skel, pose, {eff: target}, limits=False)
    assert r.converged and r.reason == "converged"
    assert r.error < 1e-3
    reached = forward_kinematics(skel, r.pose)[skel.index(eff)]
    assert np.linalg.norm(reached - target) == pytest.approx(r.error, abs=1e-12)
    assert len(r.history) == r.iterations and r.history[-1] == r.error
    np.testing.assert_array_equal(pose.values, before)
    assert r.pose is not pose


def test_single_iteration_step(skel):
    eff = _arm_bones(skel)
    p0 = forward_kinematics(skel, skel.rest_pose())[skel.index(eff)]
    target = p0 + np.array([0.0, 1.0, 1.0])
    r = solve_ik(skel, skel.rest_pose(), {eff: target}, max_iterations=1)
    assert r.iterations == 1 and r.reason in ("max_iterations", "converged")
    assert r.error < r.initial_error


def test_chain_start_bones_and_bad_start(skel):
    eff = _arm_bones(skel)
    starts = chain_start_bones(skel, eff)
    assert starts[0] == eff and starts[-1] == "root"
    other = next(b.name for b in skel.bones if b.name not in starts)
    with pytest.raises(ChainError) as info:
        solve_ik(skel, skel.rest_pose(), {eff: (0, 0, 0)}, start=other)
    for name in starts:
        assert name in str(info.value)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"step": 1.5}, "step must be in (0, 1], got 1.5"),
        ({"step": 0.0}, "step must be in (0, 1]"),
        ({"epsilon": -1.0}, "epsilon must be > 0"),
        ({"max_iterations": 0}, "max_iterations must be an integer >= 1"),
        ({"damping": -0.1}, "damping must be >= 0"),
        ({"method": "newton"}, "method must be one of pinv, dls, sdls"),
    ],
)
def test_settings_validation(kwargs, message):
    with pytest.raises(SettingsError) as info:
        IKSettings(**kwargs)
    assert message in str(info.value)


def test_chain_start_bones_for_several_effectors(skel):
    starts = chain_start_bones(skel, ["lhand", "rhand"])
    assert starts == ("thorax", "upperback", "lowerback", "root")
    assert chain_start_bones(skel, ["lhand", "rfoot"]) == ("root",)


def test_bad_start_for_several_effectors_lists_only_common_ancestors(skel):
    """The message lists the starts valid for all effectors together, not the
    ancestors of the one effector that failed."""
    with pytest.raises(ChainError) as info:
        solve_ik(skel, skel.rest_pose(), {"lhand": (1, 2, 3), "rhand": (1, 2, 3)}, start="rclavicle")
    message = str(info.value)
    assert message.endswith("valid start bones: thorax, upperback, lowerback, root")
    assert "lclavicle" not in message and "rclavicle'" in message


def test_root_translation_is_off_by_default_and_optional(skel):
    rest = skel.rest_pose()
    target = forward_kinematics(skel, rest)[skel.index("head")] + (30.0, 0.0, 0.0)  # beyond reach
    fixed = solve_ik(skel, rest, {"head": target})
    assert not fixed.converged
    tx = [skel.dof_index("root", t) for t in ("tx", "ty", "tz")]
    np.testing.assert_array_equal(fixed.pose.values[tx], 0.0)
    moved = solve_ik(skel, rest, {"head": target}, root_translation=True)
    assert moved.converged and np.abs(moved.pose.values[tx]).max() > 1.0


def test_chain_cache_does_not_keep_skeletons_alive():
    """A viewer reloading files must not accumulate skeletons in the IK caches."""
    import gc
    import weakref

    refs = []
    for _ in range(3):
        s = load_asf(default_skeleton_path())
        assert solve_ik(s, s.rest_pose(), {"lhand": (1.0, 2.0, 3.0)}, start="lclavicle").iterations > 0
        assert build_chain(s, ["lhand"], "lclavicle") is build_chain(s, ["lhand"], "lclavicle")  # cached
        refs.append(weakref.ref(s))
    del s
    gc.collect()
    assert all(r() is None for r in refs)
