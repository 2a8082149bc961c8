"""Every BVH quirk of BVH.md as a small inline file, checked against the reference FK."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from bvh_reference import check_against_reference, parse
from samples import ROOT6, ZXY, bvh_chain, bvh_text

import ik_viewer
from ik_viewer.formats.bvh import MultipleRootsWarning, PositionRuleWarning, format_bvh, load_bvh


def load_checked(write, text: str, name: str = "t.bvh"):
    """Load an inline file and check every joint and End Site against the reference FK."""
    path = write(name, text)
    with warnings.catch_warnings():  # ARM's root OFFSET: the position rule is said (test_bvh_position_rule)
        warnings.simplefilter("ignore", PositionRuleWarning)
        skel, motion = load_bvh(path)
    plain = text.replace("\r\n", "\n").replace("\r", "\n").replace("\t", " ")
    check_against_reference(plain, skel, motion, 1e-12)
    return skel, motion


ARM = bvh_chain(
    ("Hips", "1.5 2 -3", ROOT6),
    ("Arm", "0 2 0", ZXY),
    ("Hand", "1 0 0", "3 Yrotation Xrotation Zrotation"),
    end="0.5 0 0",
)
# The root's positions replace its OFFSET (BVH.md): the hips move about their rest position 1.5 2 -3.
ARM_FRAMES = ["1.6 2.2 -2.7 10 20 30 40 -50 60 -70 80 -90", "2.5 4 0 0 0 0 90 0 0 0 90 0"]


def test_rotation_channels_compose_first_listed_outermost(write):
    text = bvh_text(
        "ROOT a\n{\n OFFSET 0 0 0\n CHANNELS 2 Zrotation Xrotation\n End Site\n {\n  OFFSET 0 1 0\n }\n}", ["90 90"]
    )
    skel, motion = load_checked(write, text)
    # R = Rz(90)·Rx(90) takes (0,1,0) to (0,0,1); the reverse order would give (-1,0,0).
    np.testing.assert_allclose(ik_viewer.forward_kinematics(skel, motion[0])[0], [0, 0, 0], atol=1e-12)
    assert skel.bones[0].dofs == ("rx", "rz")  # the model applies the first token first: M = Rz·Rx
    assert skel.bones[0].length == 0.0
    end = ik_viewer.bone_frames(skel, motion.values).end_world[0, -1]
    np.testing.assert_allclose(end, [0, 0, 1], atol=1e-12)


def test_arm_matches_reference_and_keeps_the_root_offset(write):
    skel, motion = load_checked(write, bvh_text(ARM, ARM_FRAMES))
    np.testing.assert_array_equal(skel.root_position, [1.5, 2, -3])
    np.testing.assert_allclose(ik_viewer.forward_kinematics(skel, motion[0])[0], [1.6, 2.2, -2.7])
    # the root's end is its position, so its child at a non-zero offset hangs from a helper
    assert [(b.name, b.helper) for b in skel.bones] == [
        ("Hips", ""),
        ("Arm_offset", "offset"),
        ("Arm", ""),
        ("Hand", ""),
    ]
    assert skel.bones[0].dofs == ("ry", "rx", "rz", "tz", "ty", "tx")
    assert math.isclose(motion.values[0, skel.dof_index("Arm", "rz")], math.radians(40))


def test_any_channel_subset_and_order_on_any_joint(write):
    text = bvh_text(
        """
        ROOT r
        {
          OFFSET 0 0 0
          CHANNELS 3 Yrotation Zrotation Xrotation
          JOINT six
          {
            OFFSET 0 1 0
            CHANNELS 6 Zrotation Yposition Xrotation Xposition Zposition Yrotation
            JOINT one
            {
              OFFSET 0 1 0
              CHANNELS 1 Xrotation
              JOINT none
              {
                OFFSET 1 0 0
                CHANNELS 0
                JOINT unlisted
                {
                  OFFSET 0 0 1
                  JOINT two
                  {
                    OFFSET 0 0 1
                    CHANNELS 2 Yposition Zrotation
                    End Site
                    {
                      OFFSET 1 1 1
                    }
                  }
                }
              }
            }
          }
        }""",
        ["10 20 30 40 0.5 50 0.25 0.75 60 70 0.5 80", "-10 -20 -30 -40 -0.5 -50 -0.25 -0.75 -60 -70 -0.5 -80"],
    )
    skel, motion = load_checked(write, text)
    assert [b.dofs for b in skel.bones if not b.helper] == [
        ("rx", "rz", "ry"),
        ("ry", "tz", "tx", "rx", "ty", "rz"),
        ("rx",),
        (),
        (),
        ("rz", "ty"),
    ]


def test_positions_listed_after_rotations_on_root_and_joint(write):
    chain = bvh_chain(
        ("r", "1 1 1", "6 Zrotation Xrotation Yrotation Xposition Yposition Zposition"),
        ("j", "0 3 0", "6 Xrotation Yrotation Zrotation Zposition Yposition Xposition"),
        end="0 0 2",
    )
    text = bvh_text(chain, ["30 40 50 5 6 7 10 20 30 1 2 3"])
    skel, motion = load_checked(write, text)
    np.testing.assert_allclose(ik_viewer.forward_kinematics(skel, motion[0])[0], [5, 6, 7])  # replacing OFFSET


def test_end_site_spacing_and_braces_sharing_lines(write):
    text = bvh_text(
        "ROOT r {\n\tOFFSET 0 0 0\n\tCHANNELS 3 Zrotation Yrotation Xrotation\n"
        "\tJOINT a { OFFSET 0 1 0 CHANNELS 3 Xrotation Yrotation Zrotation\n"
        "\t\tEnd   Site { OFFSET 0 1 0 } }\n"
        "\tJOINT b\n\t{ OFFSET 1 0 0\n\t CHANNELS 1 Zrotation\n\t\tEnd\tSite\n{\nOFFSET 1 0 0\n}}\n}",
        ["10 20 30 40 50 60 70"],
    )
    skel, motion = load_checked(write, text)
    assert [b.name for b in skel.bones if not b.helper] == ["r", "a", "b"]


def test_names_with_colons_digits_and_underscores(write):
    text = bvh_text(
        """
        ROOT mixamorig:Hips
        {
          OFFSET 0 0 0
          CHANNELS 3 Zrotation Xrotation Yrotation
          JOINT mixamorig:Spine_01
          {
            OFFSET 0 1 0
            CHANNELS 3 Zrotation Xrotation Yrotation
            End Site
            {
              OFFSET 0 1 0
            }
          }
        }""",
        ["1 2 3 4 5 6"],
    )
    skel, _ = load_checked(write, text)
    assert skel.bone_names == ("mixamorig:Hips", "mixamorig:Spine_01_offset", "mixamorig:Spine_01")
    assert skel.index("MIXAMORIG:spine_01") == 2


@pytest.mark.parametrize("ending", ["\n", "\r\n", "\r", "mixed"])
def test_line_endings_and_tabs(write, ending):
    text = bvh_text(ARM, ARM_FRAMES).replace("  ", "\t")
    if ending == "mixed":
        lines = text.split("\n")
        text = "".join(line + ("\r\n", "\n", "\r")[i % 3] for i, line in enumerate(lines))
    else:
        text = text.replace("\n", ending)
    skel, motion = load_checked(write, text)
    assert len(motion) == 2 and len(skel.bones) == 4


def test_scientific_notation_and_other_number_forms(write):
    text = bvh_text(
        ARM.replace("OFFSET 0 2 0", "OFFSET 0 2e0 -0.0")
        .replace("OFFSET 1 0 0", "OFFSET 1E+0 .0 0.")
        .replace("OFFSET 1.5 2 -3", "OFFSET 0 0 0"),  # the positions' values are then the pose's as written
        ["-1.2e-05 2.5E+1 +3 1e1 -.5 5. 6.0e-1 7 8 9 1e2 -1.5E-3", "0 0 0 0 0 0 0 0 0 0 0 -6.12195e-015"],
    )
    skel, motion = load_checked(write, text)
    assert motion.values[0, skel.dof_index("Hips", "tx")] == -1.2e-05
    assert motion.values[1, skel.dof_index("Hand", "rz")] == math.radians(-6.12195e-015)


@pytest.mark.parametrize("written", ["0.0417083750417", ".0083333", "0.008333333333333333", "1e-2"])
def test_frame_time_is_kept_as_written(write, written):
    skel, motion = load_checked(write, bvh_text(ARM, ARM_FRAMES, frame_time=written))
    assert motion.frame_time == float(written)
    again = format_bvh(skel, motion, order=None)
    assert f"Frame Time: {float(written)!r}\n" in again


def test_frames_numbered_from_one_in_file_order(write):
    _, motion = load_checked(write, bvh_text(ARM, ARM_FRAMES * 3))
    np.testing.assert_array_equal(motion.frame_numbers, [1, 2, 3, 4, 5, 6])


def test_trailing_and_inner_blank_lines(write):
    text = bvh_text(ARM, ARM_FRAMES).replace("\n" + ARM_FRAMES[1], "\n   \n\t\n" + ARM_FRAMES[1]) + "\n\n  \n"
    _, motion = load_checked(write, text)
    assert len(motion) == 2


def test_zero_frames(write):
    skel, motion = load_bvh(write("t.bvh", bvh_text(ARM, [])))
    assert motion.values.shape == (0, skel.n_dofs)


def test_byte_order_mark_and_keywords_in_any_case(write):
    text = "\ufeff" + bvh_text(ARM, ARM_FRAMES).replace("HIERARCHY", "Hierarchy").replace("CHANNELS", "channels")
    text = text.replace("Zrotation", "ZROTATION").replace("End Site", "END SITE").replace("Frames:", "FRAMES:")
    path = write("t.bvh", text)
    skel, motion = load_bvh(path)
    other, _ = load_bvh(write("u.bvh", bvh_text(ARM, ARM_FRAMES)))
    np.testing.assert_allclose(ik_viewer.forward_kinematics(skel, motion), ik_viewer.forward_kinematics(other, motion))


def test_several_roots_load_the_first_with_a_warning(write):
    second = ARM.replace("Hips", "Hips2").replace("Arm", "Arm2").replace("Hand", "Hand2")
    text = bvh_text(ARM + "\n" + second, [f + " " + f for f in ARM_FRAMES])
    path = write("t.bvh", text)
    with pytest.warns(MultipleRootsWarning, match="2 ROOTs"):
        skel, motion = load_bvh(path)
    assert skel.bone_names == ("Hips", "Arm_offset", "Arm", "Hand")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MultipleRootsWarning)
        check_against_reference(text, skel, motion, 1e-12)


BRANCHES = """
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT Neck
    {
      OFFSET 0 2 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 0 1 0
      }
    }
    JOINT LeftArm
    {
      OFFSET 1 2 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 2 0 0
      }
    }
    End Site
    {
      OFFSET 0 0 1
    }
  }
  JOINT LeftLeg
  {
    OFFSET 1 -1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -3 0
    }
  }
  JOINT Tail
  {
    OFFSET 0 0 0
    CHANNELS 1 Xrotation
    JOINT Tip
    {
      OFFSET 0 0 -1
      CHANNELS 1 Xrotation
    }
  }
}"""
BRANCH_FRAMES = ["1 2 3 10 20 30 40 50 60 70 80 90 11 12 13 14 15 16 17 18", "0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0"]


def test_branches_become_helper_bones(write):
    skel, motion = load_checked(write, bvh_text(BRANCHES, BRANCH_FRAMES))
    kinds = {b.name: (b.helper, skel.bones[b.parent].name if b.parent >= 0 else None, b.length) for b in skel.bones}
    assert kinds["Spine_offset"] == ("offset", "Hips", 1.0)  # the root's children sit at different offsets
    assert kinds["Spine"] == ("", "Spine_offset", 0.0)  # Spine branches: a zero-length bone
    assert kinds["Neck_offset"][0] == "offset" and kinds["LeftArm_offset"][0] == "offset"
    assert kinds["Spine_end"] == ("end", "Spine", 1.0)  # an End Site beside joints
    assert kinds["Neck"] == ("", "Neck_offset", 1.0)  # one End Site: the bone's own vector
    assert kinds["Tail"] == ("", "Hips", 1.0)  # offset zero: hangs from the root directly; one child
    assert kinds["Tip"] == ("", "Tail", 0.0)  # a leaf without an End Site
    assert sum(1 for b in skel.bones if b.helper) == 5
    assert all(not b.dofs for b in skel.bones if b.helper)


def test_rewriting_keeps_the_hierarchy(write):
    text = bvh_text(BRANCHES, BRANCH_FRAMES)
    skel, motion = load_bvh(write("t.bvh", text))
    again = format_bvh(skel, motion, order=None)
    joints, values, _ = parse(text)
    joints2, values2, _ = parse(again)
    # the leaf without an End Site gets one at its joint; everything else is as it was
    assert joints2[-1].end_sites == [pytest.approx(np.zeros(3))]
    joints2[-1].end_sites = []
    assert [(j.name, j.parent, j.channels) for j in joints] == [(j.name, j.parent, j.channels) for j in joints2]
    for a, b in zip(joints, joints2):
        np.testing.assert_array_equal(a.offset, b.offset)
        np.testing.assert_array_equal(np.array(a.end_sites), np.array(b.end_sites))
    np.testing.assert_allclose(values2, values, rtol=1e-15, atol=1e-13)
