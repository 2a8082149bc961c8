"""AMC round trips, and FK properties on random skeletons and poses (hypothesis)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from samples import ANGLE, REAL_PAIRS, random_skeletons, sample

import ik_viewer


@pytest.mark.parametrize("asf,amc", REAL_PAIRS)
def test_real_amc_round_trip(tmp_path, asf, amc):
    skel = ik_viewer.load_asf(sample(asf))
    motion = ik_viewer.load_amc(sample(amc), skel)
    out = tmp_path / "out.amc"
    ik_viewer.write_amc(out, skel, motion)
    again = ik_viewer.load_amc(out, skel)
    np.testing.assert_array_equal(again.frame_numbers, motion.frame_numbers)
    np.testing.assert_allclose(again.values, motion.values, rtol=1e-15, atol=1e-15)


@pytest.mark.parametrize("asf,amc", REAL_PAIRS)
def test_fast_and_line_readers_agree(asf, amc):
    from ik_viewer.formats.amc import _read_lines

    skel = ik_viewer.load_asf(sample(asf))
    fast = ik_viewer.load_amc(sample(amc), skel)
    with open(sample(amc), "rb") as f:
        slow = _read_lines(f, str(amc), skel)
    assert slow is not None
    np.testing.assert_array_equal(fast.values, slow.values)
    np.testing.assert_array_equal(fast.frame_numbers, slow.frame_numbers)


AMC_VARIANTS = {
    "header-comments": lambda t: t.replace(":DEGREES", ":DEGREES # exported by hand").replace(
        ":FULLY-SPECIFIED", ":fully-specified\n# note"
    ),
    "double-spaces": lambda t: t.replace(" ", "  "),
    "tabs": lambda t: t.replace(" ", "\t"),
    "crlf": lambda t: t.replace("\n", "\r\n"),
    "trailing-comments": lambda t: t.replace("\nlower 40", "\nlower 40 # elbow"),
    "no-header": lambda t: t.split(":DEGREES\n", 1)[1],
}


@pytest.mark.parametrize("variant", sorted(AMC_VARIANTS))
@pytest.mark.parametrize("angle", ["deg", "rad"])
def test_fast_and_line_readers_agree_on_variants(write, variant, angle):
    from samples import MINI_ASF

    from ik_viewer.formats.amc import _read_lines

    skel = ik_viewer.load_asf(write("m.asf", MINI_ASF.replace("angle deg", f"angle {angle}")))
    frames = "".join(f"{n}\nroot 1 2 3 10 20 {n}\nupper 5 6 7\nlower 40\n" for n in range(1, 200))
    text = AMC_VARIANTS[variant]("# header\n:FULLY-SPECIFIED\n:DEGREES\n" + frames)
    path = write("v.amc", text)
    fast = ik_viewer.load_amc(path, skel)
    with open(path, "rb") as f:
        slow = _read_lines(f, str(path), skel)
    assert slow is not None
    np.testing.assert_array_equal(fast.values, slow.values)
    np.testing.assert_array_equal(fast.frame_numbers, slow.frame_numbers)
    degrees = variant != "no-header" or angle == "deg"
    assert fast.values[0, -1] == pytest.approx(math.radians(40) if degrees else 40)


def test_single_pose_round_trip_keeps_frame_number(tmp_path, write):
    from samples import MINI_ASF

    skel = ik_viewer.load_asf(write("m.asf", MINI_ASF))
    pose = ik_viewer.Pose(np.array([1.5, -2, 3, 0.1, -0.2, 3.0, 1e-17, 2.5, -1.25, 0.7]))
    ik_viewer.write_amc(tmp_path / "p.amc", skel, pose, first_frame=42)
    back = ik_viewer.load_amc(tmp_path / "p.amc", skel)
    assert back.frame_numbers.tolist() == [42]
    np.testing.assert_allclose(back[0].values, pose.values, rtol=1e-15, atol=1e-30)


# ---- random skeletons --------------------------------------------------------

ROOT_DOFS = ("tx", "ty", "tz", "rx", "ry", "rz")
rot_tokens = st.lists(st.sampled_from(["rx", "ry", "rz"]), unique=True, max_size=3)


@st.composite
def skeletons(draw):
    skel = draw(random_skeletons(12, st.just(ROOT_DOFS), rot_tokens))
    values = np.array(draw(st.lists(ANGLE, min_size=skel.n_dofs, max_size=skel.n_dofs)))
    return skel, ik_viewer.Pose(values)


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(skeletons())
def test_fk_preserves_bone_lengths(case):
    skel, pose = case
    frames = ik_viewer.bone_frames(skel, pose.values)
    for b in skel.bones[1:]:
        assert np.linalg.norm(frames.end_world[b.index] - frames.start_world[b.index]) == pytest.approx(b.length)
        np.testing.assert_allclose(frames.start_world[b.index], frames.end_world[b.parent], atol=1e-12)
        G = frames.G_world_bone[b.index]
        np.testing.assert_allclose(G @ G.T, np.eye(3), atol=1e-12)


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(skeletons())
def test_rest_pose_is_sum_of_offsets(case):
    skel, _ = case
    ends = ik_viewer.forward_kinematics(skel, skel.rest_pose())
    for b in skel.bones[1:]:
        expected = skel.root_position + sum(skel.bones[j].offset_world for j in skel.ancestors(b.index)[:-1])
        np.testing.assert_allclose(ends[b.index], expected, atol=1e-12)


@pytest.mark.slow
@settings(max_examples=60, deadline=None)
@given(skeletons())
def test_motion_fk_equals_per_pose_fk(case):
    skel, pose = case
    motion = ik_viewer.Motion(np.stack([pose.values, -pose.values, pose.values * 0.5]), [1, 2, 3])
    batch = ik_viewer.forward_kinematics(skel, motion)
    for i in range(3):
        np.testing.assert_allclose(batch[i], ik_viewer.forward_kinematics(skel, motion[i]), atol=1e-12)


@pytest.mark.slow
@settings(max_examples=60, deadline=None)
@given(skeletons())
def test_random_skeleton_amc_round_trip_through_text(tmp_path_factory, case):
    """FK of a pose written to AMC and read back is unchanged (writer and reader agree)."""
    skel, pose = case
    path = tmp_path_factory.mktemp("rt") / "p.amc"
    ik_viewer.write_amc(path, skel, pose)
    back = ik_viewer.load_amc(path, skel)[0]
    np.testing.assert_allclose(back.values, pose.values, rtol=1e-14, atol=1e-14)


def test_pose_is_frozen():
    pose = ik_viewer.Pose(np.zeros(3))
    with pytest.raises(ValueError):
        pose.values[0] = 1.0
