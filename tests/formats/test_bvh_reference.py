"""The reference BVH reader (``tests/bvh_reference.py``) tested on its own, and every sample checked against it."""

from __future__ import annotations

import numpy as np
import pytest
from bvh_reference import check_against_reference, parse, positions, size_of
from samples import BVH_FILES, BVH_SAMPLES, bvh_sample

import ik_viewer
from ik_viewer.formats.bvh import load_bvh

# --------------------------------------------------------------------------- tests of the reference itself


def test_reference_rotation_order_is_first_listed_outermost():
    text = """HIERARCHY
ROOT a
{
  OFFSET 0 0 0
  CHANNELS 2 Zrotation Xrotation
  End Site
  {
    OFFSET 0 1 0
  }
}
MOTION
Frames: 1
Frame Time: 1
90 90
"""
    joints, values, _ = parse(text)
    _, ends = positions(joints, values[0])
    # R = Rz(90)·Rx(90): Rx takes (0,1,0) to (0,0,1), which Rz leaves; Rx·Rz would give (-1,0,0).
    np.testing.assert_allclose(ends[0][0], [0, 0, 1], atol=1e-12)


def test_reference_positions_are_translations_in_the_parent_frame():
    text = """HIERARCHY
ROOT a
{
  OFFSET 1 0 0
  CHANNELS 4 Zrotation Xposition Yposition Zposition
  JOINT b
  {
    OFFSET 0 2 0
    CHANNELS 3 Xposition Yposition Zposition
    End Site
    {
      OFFSET 0 0 1
    }
  }
}
MOTION
Frames: 1
Frame Time: 1
90 10 0 0 0 1 0
"""
    joints, values, _ = parse(text)
    p, ends = positions(joints, values[0])
    np.testing.assert_allclose(p[0], [10, 0, 0], atol=1e-12)  # the root's channels replace its OFFSET
    np.testing.assert_allclose(p[1], [10 - 1, 0, 0], atol=1e-12)  # Rz(90)·(0, 1, 0): b's channels replace (0, 2, 0)
    np.testing.assert_allclose(ends[1][0], [9, 0, 1], atol=1e-12)
    p, ends = positions(joints, values[0], rule="add")
    np.testing.assert_allclose(p[0], [11, 0, 0], atol=1e-12)  # added to OFFSET instead
    np.testing.assert_allclose(p[1], [11 - 3, 0, 0], atol=1e-12)  # Rz(90)·(0, 2+1, 0)
    np.testing.assert_allclose(ends[1][0], [8, 0, 1], atol=1e-12)


# --------------------------------------------------------------------------- every sample


def test_sample_list_is_complete():
    bvh_sample(BVH_FILES[0])
    assert sorted(p.name for p in BVH_SAMPLES.glob("*.bvh")) == sorted(BVH_FILES)


@pytest.mark.parametrize("name", BVH_FILES)
def test_every_sample_loads_and_matches_the_reference_fk(name):
    path = bvh_sample(name)
    text = path.read_text()
    skel, motion = load_bvh(path)
    joints, values, frame_time = parse(text.replace("\r", "\n"))
    assert [b.name for b in skel.bones if not b.helper] == [j.name for j in joints]
    assert motion.frame_time == float(frame_time)
    np.testing.assert_array_equal(motion.frame_numbers, np.arange(1, values.shape[0] + 1))
    size = size_of(ik_viewer.forward_kinematics(skel, motion))
    every = max(1, len(motion) // 40)  # the reference is slow: a spread of frames
    sub = ik_viewer.Motion(motion.values[::every], motion.frame_numbers[::every])
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("MOTION\n", 1)
    frame_lines = [s for s in lines[1].split("\n")[2:] if s.strip()][::every]
    head = lines[0] + f"MOTION\nFrames: {len(frame_lines)}\nFrame Time: {frame_time}\n"
    check_against_reference(head + "\n".join(frame_lines) + "\n", skel, sub, 1e-9 * size)
