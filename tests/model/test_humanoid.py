"""Which bone is which body part (model/humanoid.py), and a skeleton's metres per unit from its legs."""

from __future__ import annotations

import re

import numpy as np
import pytest
from samples import BIOVISION_NAMES, MIXAMO_NAMES, bvh_sample, humanoid_bvh, sample

from ik_viewer import load_asf, load_bvh
from ik_viewer.edit import default_points
from ik_viewer.model.humanoid import CMU_METRES_PER_UNIT, find_humanoid, metres_per_unit, read_name


def _roles(skel):
    h = find_humanoid(skel)
    return {r: skel.bones[i].name for r, i in h.roles.items()}, [skel.bones[i].name for i in h.spine]


def _load_text(tmp_path, text, name="rig.bvh"):
    path = tmp_path / name
    path.write_text(text)
    return load_bvh(path)[0]


@pytest.mark.parametrize(
    "name, expected",
    [
        ("mixamorig:LeftUpLeg", ("left", "upleg")),
        ("lfemur", ("left", "femur")),
        ("rtibia", ("right", "tibia")),
        ("thigh_R", ("right", "thigh")),
        ("upperarm.l", ("left", "upperarm")),
        ("LeftKneeJoint", ("left", "knee")),
        ("Head", (None, "head")),
        ("root", (None, "root")),
        ("lowerback", (None, "lowerback")),
        ("J_Bip_L_UpperLeg", ("left", "upperleg")),  # VRoid: a side word between separators
        ("J_Bip_C_Head", (None, "head")),
        ("Bip01_R_Thigh", ("right", "thigh")),  # 3ds Max biped
        ("J_Sec_L_Bust1", (None, "jseclbust1")),  # a side word before no known part: not a limb
    ],
)
def test_names_are_read_as_side_and_part(name, expected):
    assert read_name(name) == expected


def _check_roles(skel, roles: dict[str, str], spine: list[str]) -> None:  # type: ignore[no-untyped-def]
    """The skeleton's bones of these ``roles`` are the ones named, and its spine is ``spine`` (root end first)."""
    got, got_spine = _roles(skel)
    assert {r: got.get(r) for r in roles} == roles
    assert got_spine == spine


def test_cmu_asf_roles_and_spine():
    skel = load_asf(sample("cmu_07/07-walk.asf"))
    _check_roles(
        skel,
        dict(left_thigh="lfemur", left_shin="ltibia", left_foot="lfoot", left_toes="ltoes", right_clavicle="rclavicle",
             right_upper_arm="rhumerus", right_forearm="rradius", right_hand="rwrist", neck="lowerneck", head="head"),
        ["lowerback", "upperback", "thorax"],
    )  # fmt: skip
    assert metres_per_unit(skel) == CMU_METRES_PER_UNIT


def test_motionbuilder_cmu_bvh_gets_cmu_units():
    skel = load_bvh(bvh_sample("cmu_12_01_walk.bvh"))[0]
    _check_roles(
        skel,
        dict(left_thigh="LeftUpLeg", left_clavicle="LeftShoulder", left_upper_arm="LeftArm", left_toes="LeftToeBase"),
        ["LowerBack", "Spine", "Spine1"],
    )
    # The CMU conversion keeps CMU's unit: a rest-height guess alone said 0.1 m (1.77x off).
    assert metres_per_unit(skel) == CMU_METRES_PER_UNIT


def test_biovision_shoulder_is_the_upper_arm_by_the_chain():
    skel = load_bvh(bvh_sample("bvh_test2.bvh"))[0]
    _check_roles(
        skel,
        dict(left_clavicle="LeftCollar", left_upper_arm="LeftShoulder", left_forearm="LeftElbow", left_hand="LeftWrist",
             left_thigh="LeftHip", left_shin="LeftKnee", left_foot="LeftAnkle", left_toes="LeftToe"),
        ["Chest", "Chest2", "Chest3", "Chest4"],  # no `_offset` helper bone
    )  # fmt: skip
    assert all(not skel.bones[i].helper for i in find_humanoid(skel).roles.values())
    assert metres_per_unit(skel) == 0.01


@pytest.mark.parametrize("prefix", ["", "mixamorig:", "Character1:"])
@pytest.mark.parametrize("metres", [1.0, 0.01, 0.0254])
def test_mixamo_rig_in_any_unit(tmp_path, prefix, metres):
    skel = _load_text(tmp_path, humanoid_bvh(MIXAMO_NAMES, prefix, metres))
    roles, spine = _roles(skel)
    assert roles["left_clavicle"] == f"{prefix}LeftShoulder" and roles["left_upper_arm"] == f"{prefix}LeftArm"
    assert roles["right_shin"] == f"{prefix}RightLeg" and roles["right_toes"] == f"{prefix}RightToeBase"
    assert spine == [f"{prefix}Spine", f"{prefix}Spine1", f"{prefix}Spine2"]
    assert metres_per_unit(skel) == metres
    assert default_points(skel) == tuple(f"{prefix}{s}{p}" for p in ("Foot", "ToeBase") for s in ("Left", "Right"))


def test_biovision_rig_default_points(tmp_path):
    skel = _load_text(tmp_path, humanoid_bvh(BIOVISION_NAMES, "", 0.0254))
    assert default_points(skel) == ("LeftAnkle", "RightAnkle", "LeftToe", "RightToe")
    assert _roles(skel)[0]["left_upper_arm"] == "LeftShoulder"


def test_nameless_legs_are_found_by_shape(tmp_path):
    text = humanoid_bvh(MIXAMO_NAMES, "", 0.01)
    taken: dict[str, str] = {}
    renamed = re.sub(
        r"(JOINT|ROOT) (\S+)", lambda m: f"{m.group(1)} j{taken.setdefault(m.group(2), str(len(taken)))}", text
    )
    skel = _load_text(tmp_path, renamed)
    h = find_humanoid(skel)
    by_name = {f"j{v}": k for k, v in taken.items()}
    assert by_name[skel.bones[h.roles["left_shin"]].name] == "LeftLeg"
    assert by_name[skel.bones[h.roles["right_thigh"]].name] == "RightUpLeg"
    assert by_name[skel.bones[h.roles["left_toes"]].name] == "LeftToeBase"
    assert metres_per_unit(skel) == 0.01
    # and the arms and the head by shape: the chains reaching farthest out, the upper arm and forearm
    # their two longest bones in a row, the head the highest leaf above them
    named = {r: by_name[skel.bones[i].name] for r, i in h.roles.items()}
    assert named["left_upper_arm"] == "LeftArm" and named["left_forearm"] == "LeftForeArm"
    assert named["right_clavicle"] == "RightShoulder" and named["right_hand"] == "RightHand"
    assert named["head"] == "Head" and named["neck"] == "Neck"
    assert [by_name[skel.bones[i].name] for i in h.spine] == ["Spine", "Spine1", "Spine2"]


VROID_NAMES = {
    "hips": "J_Bip_C_Hips", "spine": "J_Bip_C_Spine", "spine1": "J_Bip_C_Chest", "spine2": "J_Bip_C_UpperChest",
    "neck": "J_Bip_C_Neck", "head": "J_Bip_C_Head", "clavicle": "J_Bip_{S}_Shoulder", "upper_arm": "J_Bip_{S}_UpperArm",
    "forearm": "J_Bip_{S}_LowerArm", "hand": "J_Bip_{S}_Hand", "finger": "J_Bip_{S}_Index1",
    "thigh": "J_Bip_{S}_UpperLeg", "shin": "J_Bip_{S}_LowerLeg", "foot": "J_Bip_{S}_Foot", "toes": "J_Bip_{S}_ToeBase",
}  # fmt: skip


def test_exporter_node_indices_after_the_names_are_dropped(tmp_path):
    # Sketchfab's exporter ends every name in its node's index (J_Bip_L_UpperLeg_105): read without it.
    text = humanoid_bvh(VROID_NAMES)
    taken: dict[str, int] = {}
    numbered = re.sub(
        r"(JOINT|ROOT) (\S+)", lambda m: f"{m.group(1)} {m.group(2)}_{taken.setdefault(m.group(2), len(taken))}", text
    )
    roles, spine = _roles(_load_text(tmp_path, numbered))
    assert roles["left_shin"] == f"J_Bip_Left_LowerLeg_{taken['J_Bip_Left_LowerLeg']}"
    assert roles["right_forearm"] == f"J_Bip_Right_LowerArm_{taken['J_Bip_Right_LowerArm']}"
    assert roles["head"] == f"J_Bip_C_Head_{taken['J_Bip_C_Head']}"
    assert len(spine) == 3


def test_a_mannequin_whose_feet_are_as_long_as_its_shins(tmp_path):
    # A foot as long as the shin is not an end-named leg's shin: it points forward, not down the shin.
    text = humanoid_bvh(MIXAMO_NAMES).replace("OFFSET 0 -6 13", "OFFSET 0 -6 40")
    roles, _ = _roles(_load_text(tmp_path, text))
    assert roles["left_shin"] == "LeftLeg" and roles["left_foot"] == "LeftFoot"


def test_end_named_asf_bones_are_shifted_by_their_lengths():
    # tabs/test.asf names each bone by the joint it ends at: its LeftKnee runs from the hip to the knee.
    skel = load_asf(sample("tabs/test.asf"))
    roles, _ = _roles(skel)
    assert roles["left_thigh"] == "LeftKnee" and roles["left_shin"] == "LeftAnkle"
    assert roles["left_upper_arm"] == "LeftElbow" and roles["left_forearm"] == "LeftWrist"
    assert metres_per_unit(skel) == 0.001
    assert default_points(skel) == ("LeftAnkle", "RightAnkle")  # legs that end at the ankle: the shins' ends


def test_a_skeleton_without_legs_is_sized_by_its_height(tmp_path):
    skel = load_bvh(bvh_sample("full_precision_frame_time.bvh"))[0]
    assert "left_shin" not in find_humanoid(skel).roles
    assert metres_per_unit(skel) > 0


def test_a_leg_thousands_of_bones_deep_is_read_without_recursion(tmp_path):
    import re

    from samples import chain_bvh

    text = chain_bvh(3000)
    first, second = re.findall(r"JOINT (\S+)", text)[:2]
    text = text.replace(f"JOINT {first}\n", "JOINT LeftUpLeg\n", 1).replace(f"JOINT {second}\n", "JOINT LeftLeg\n", 1)
    roles, _ = _roles(_load_text(tmp_path, text))
    # the chain's bones are all one length, so the file reads as naming each bone by its end joint
    assert roles["left_thigh"] == "LeftLeg" and roles["left_shin"] == "J3" and "left_toes" in roles


def test_the_pelvis_is_where_the_legs_and_spine_meet_and_a_root_above_it_is_a_ground_root():
    from samples import rig_sample

    cases = {
        "bn1_walk_normal_001.bvh": ("Hips", "joint_Root", ["Spine", "Chest"]),
        "xia_neutral_01_000.bvh": ("Hips", None, ["LowerBack", "Spine", "Spine1"]),
        "ci_05_20-daz.bvh": ("hip", None, ["abdomen", "chest"]),
        "gan_Joe_Walk-In-Circle.bvh": ("mixamorig7:Hips", None, ["mixamorig7:Spine", "mixamorig7:Spine1",
                                                                 "mixamorig7:Spine2"]),
    }  # fmt: skip
    for name, (pelvis, ground, spine) in cases.items():
        skel = load_bvh(rig_sample(name))[0]
        h = find_humanoid(skel)
        assert skel.bones[h.pelvis].name == pelvis and h.roles["hips"] == h.pelvis, name
        assert (skel.bones[h.ground].name if h.ground is not None else None) == ground, name
        assert [skel.bones[i].name for i in h.spine] == spine, name
        assert all(h.limbs().values()), name


def test_a_ground_root_is_known_by_name_where_there_are_no_legs(tmp_path):
    text = """HIERARCHY
ROOT Reference
{
OFFSET 0 0 0
CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
JOINT Hips
{
OFFSET 0 90 0
CHANNELS 3 Zrotation Xrotation Yrotation
JOINT Spine
{
OFFSET 0 10 0
CHANNELS 3 Zrotation Xrotation Yrotation
End Site
{
OFFSET 0 10 0
}
}
}
}
MOTION
Frames: 1
Frame Time: 0.0333333
0 0 0 0 0 0 0 0 0 0 0 0
"""
    skel = _load_text(tmp_path, text)
    h = find_humanoid(skel)
    assert skel.bones[h.pelvis].name == "Hips" and h.ground == 0
    assert h.limbs() == {"left arm": False, "left leg": False, "right arm": False, "right leg": False,
                         "spine": False, "head": False}  # fmt: skip


def test_one_metres_per_unit_for_the_whole_package():
    import ik_viewer
    import ik_viewer.model.skeleton as skeleton_module

    assert ik_viewer.metres_per_unit is metres_per_unit
    assert not hasattr(skeleton_module, "metres_per_unit")  # the rest-height rule is gone
    skel = load_asf(sample("cmu_07/07-walk.asf"))
    assert ik_viewer.metres_per_unit(skel) == CMU_METRES_PER_UNIT
    legless = load_bvh(bvh_sample("full_precision_frame_time.bvh"))[0]
    rest = ik_viewer.forward_kinematics(legless, legless.rest_pose())
    height_m = float(np.ptp(rest[:, 1])) * ik_viewer.metres_per_unit(legless)
    assert 1.7 / 3.2 < height_m < 1.7 * 3.2  # the unit that brings its rest height nearest a body's
