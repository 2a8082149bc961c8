"""bone_frames of one pose (Python floats, the viewer's every frame) equals the vectorised FK over
frames and an independent FK, on every sample skeleton, with translation and stretch DOFs too."""

from __future__ import annotations

import numpy as np
import pytest
from independent_fk import end_points
from samples import ALL_PAIRS, BVH_FILES, asf_text, bvh_sample, sample

from ik_viewer import Motion, Pose, forward_kinematics, load_amc, load_asf
from ik_viewer.formats.bvh import load_bvh
from ik_viewer.model.fk import bone_frames

FIELDS = ("G_world_bone", "R_world_pre", "start_world", "end_world")


def check_bone_frames_of_one_pose(skel, values: np.ndarray) -> None:  # type: ignore[no-untyped-def]
    """bone_frames of one pose equals that of a one-frame stack of poses (the vectorised FK)."""
    one = bone_frames(skel, values)
    many = bone_frames(skel, values[None])
    size = max(1.0, float(np.abs(many.end_world).max()))
    for f in FIELDS:
        got, want = getattr(one, f), getattr(many, f)[0]
        assert got.shape == want.shape, f
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * size, err_msg=f)


def check_forward_kinematics_of_one_pose(skel, values: np.ndarray) -> None:  # type: ignore[no-untyped-def]
    """forward_kinematics of a Pose (the generated straight-line FK) equals that of a one-frame
    Motion (the vectorised FK) and bone_frames' end points."""
    one = forward_kinematics(skel, Pose(values))
    frames = forward_kinematics(skel, Motion(values[None], np.arange(1, 2)))[0]
    size = max(1.0, float(np.abs(frames).max()))
    assert one.shape == frames.shape == (len(skel.bones), 3)
    np.testing.assert_allclose(one, frames, rtol=0, atol=1e-12 * size)
    np.testing.assert_allclose(one, bone_frames(skel, values).end_world, rtol=0, atol=1e-12 * size)


#: The one-pose FKs, each checked against the FK over frames on every skeleton below.
ONE_POSE_CHECKS = [check_bone_frames_of_one_pose, check_forward_kinematics_of_one_pose]
CHECK_IDS = ["bone_frames", "forward_kinematics"]


def jitter(skel, values: np.ndarray, rng: np.random.Generator) -> np.ndarray:  # type: ignore[no-untyped-def]
    return values + rng.normal(0.0, 0.4, skel.n_dofs) * np.where(skel.rotation_mask(), 1.0, 2.0)


@pytest.mark.parametrize("check", ONE_POSE_CHECKS, ids=CHECK_IDS)
@pytest.mark.parametrize(("asf", "amc"), ALL_PAIRS)
def test_one_pose_of_each_asf_sample_equals_the_frames_fk(asf: str, amc: str, check) -> None:  # type: ignore[no-untyped-def]
    skel = load_asf(sample(asf))
    motion = load_amc(sample(amc), skel)
    rng = np.random.default_rng(4)
    for f in rng.integers(0, len(motion), 5):
        check(skel, jitter(skel, motion.values[f], rng))


@pytest.mark.parametrize("check", ONE_POSE_CHECKS, ids=CHECK_IDS)
@pytest.mark.parametrize("name", BVH_FILES)
def test_one_pose_of_bvh_skeletons_with_translation_channels(name: str, check) -> None:  # type: ignore[no-untyped-def]
    skel, motion = load_bvh(bvh_sample(name))
    rng = np.random.default_rng(5)
    for f in rng.integers(0, len(motion), 3):
        check(skel, jitter(skel, motion.values[f], rng))


#: Bone translation and stretch DOFs (which no sample file has), and a bone without DOFs between two with.
STRETCH_ASF = asf_text(
    """
    begin
      name a
      direction 0 1 0
      length 2
      axis 10 20 30 XYZ
      dof tx ty rz l rx
    end
    begin
      name fixed
      direction 0 0 1
      length 0.5
      axis 5 0 0 XYZ
    end
    begin
      name b
      direction 1 0 0
      length 1
      axis 0 45 0 ZYX
      dof rx ry rz tz
    end
    """,
    ["root a", "a fixed", "fixed b"],
)


@pytest.mark.parametrize("check", ONE_POSE_CHECKS, ids=CHECK_IDS)
def test_one_pose_with_translation_stretch_and_a_bone_without_dofs(write, check) -> None:  # type: ignore[no-untyped-def]
    skel = load_asf(write("t.asf", STRETCH_ASF))
    rng = np.random.default_rng(6)
    for _ in range(20):
        check(skel, rng.normal(0.0, 0.8, skel.n_dofs))


@pytest.mark.parametrize(("asf", "amc"), ALL_PAIRS)
def test_one_pose_equals_an_independent_fk(asf: str, amc: str) -> None:
    skel = load_asf(sample(asf))
    motion = load_amc(sample(amc), skel)
    rng = np.random.default_rng(7)
    for f in rng.integers(0, len(motion), 6):
        values = jitter(skel, motion.values[f], rng)
        ends = end_points(skel, values)
        fr = bone_frames(skel, values)
        for b in skel.bones:
            np.testing.assert_allclose(
                fr.end_world[b.index], ends[b.name], atol=1e-9 * max(1.0, abs(fr.end_world).max())
            )


def test_bone_frames_refuses_values_of_another_length(write) -> None:  # type: ignore[no-untyped-def]
    skel = load_asf(write("t.asf", STRETCH_ASF))
    with pytest.raises(ValueError):
        bone_frames(skel, np.zeros(skel.n_dofs + 1))


def test_the_one_pose_fk_caches_do_not_keep_skeletons_alive() -> None:
    import gc
    import weakref

    from ik_viewer.resources import default_skeleton_path

    refs = []
    for _ in range(3):
        s = load_asf(default_skeleton_path())
        assert forward_kinematics(s, s.rest_pose()).shape == (len(s.bones), 3)
        assert bone_frames(s, s.rest_pose().values).end_world.shape == (len(s.bones), 3)
        refs.append(weakref.ref(s))
    del s
    gc.collect()
    assert all(r() is None for r in refs)
