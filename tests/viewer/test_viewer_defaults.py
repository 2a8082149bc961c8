"""The viewer's defaults on rigs not named as CMU's: the effector, the start bone, the pole's bone,
the stiff spine and the foot points, on Mixamo-style (with and without ``mixamorig:``) and
Biovision-style names (skeletons written here) and on the shared BVH samples."""

from __future__ import annotations

from pathlib import Path

import pytest
from samples import BIOVISION_NAMES, MIXAMO_NAMES, bvh_sample, humanoid_bvh

from ik_viewer.formats.bvh import load_bvh
from ik_viewer.ik.stiffness import default_stiffness, spine_bones
from ik_viewer.viewer.controller import Controller, build_state, default_pole_bone
from ik_viewer.viewer.layout import short_names

RIGS = {
    "mixamo": (MIXAMO_NAMES, "mixamorig:"),
    "mixamo-bare": (MIXAMO_NAMES, ""),
    "biovision": (BIOVISION_NAMES, ""),
}
# role -> (chain start, pole bone, spine) as each rig names them (without its prefix)
WANT = {
    "mixamo": ("RightHand", "Spine", "RightForeArm", ("Spine", "Spine1", "Spine2", "Neck")),
    "mixamo-bare": ("RightHand", "Spine", "RightForeArm", ("Spine", "Spine1", "Spine2", "Neck")),
    "biovision": ("RightWrist", "Chest", "RightElbow", ("Chest", "Chest2", "Chest3", "Neck")),
}


def open_rig(tmp_path: Path, rig: str) -> Controller:
    names, prefix = RIGS[rig]
    path = tmp_path / f"{rig}.bvh"
    path.write_text(humanoid_bvh(names, prefix, frames=30))
    skel, motion = load_bvh(path)
    return Controller(build_state(skel, str(path), motion, str(path)))


@pytest.mark.parametrize("rig", sorted(RIGS))
def test_a_rig_with_other_names_gets_a_hand_the_lowest_spine_bone_its_elbow_and_a_stiff_spine_only(
    tmp_path: Path, rig: str
) -> None:
    c = open_rig(tmp_path, rig)
    s = c.state
    prefix = RIGS[rig][1]
    effector, start, pole, spine = WANT[rig]
    assert s.end_bone == prefix + effector
    # Never a BVH helper bone (it was Chest_offset on the Biovision rig, not even in its own dropdown).
    assert s.start_bone == prefix + start and not s.skeleton.bone(s.start_bone).helper
    # The pole bends the elbow (it was the Biovision LeftShoulder, the upper arm there).
    assert default_pole_bone(s.skeleton, s.end_bone, s.start_bone) == prefix + pole
    # Stiff: the spine and the neck, never the head, the shoulders, the arms or the hands.
    assert spine_bones(s.skeleton) == tuple(prefix + n for n in spine)
    stiff = default_stiffness(s.skeleton, s.solver.spine_stiffness)
    assert set(stiff) == {prefix + n for n in spine}
    # The cleanup has foot points (the balls and the toe tips) without being told the names.
    assert s.contacts is not None and len(s.contacts.points) == 4
    assert not any(s.skeleton.bone(p).helper for p in s.contacts.points)


def test_the_shared_bvh_with_finger_leaves_keeps_the_arms_out_of_the_stiff_spine() -> None:
    # The fingers' leaves made "a subtree of 3 leaves or more" count the shoulders, arms,
    # forearms and hands as spine: a hand drag then bent the whole spine.
    skel, motion = load_bvh(bvh_sample("bvh_test3.bvh"))
    assert spine_bones(skel) == ("Spine", "Spine1", "Spine2", "Spine3", "Neck")
    s = build_state(skel, "bvh_test3.bvh", motion, None)
    assert (s.end_bone, s.start_bone) == ("RightHand", "Spine")
    assert default_pole_bone(skel, "RightHand", "Spine") == "RightForeArm"
    assert default_pole_bone(skel, "RightFoot", "Hips") == "RightLeg"


def test_names_are_shown_without_their_shared_prefix(tmp_path: Path) -> None:
    skel = open_rig(tmp_path, "mixamo").state.skeleton
    shown = short_names(b.name for b in skel.bones)
    assert shown["mixamorig:RightHand"] == "RightHand" and shown["mixamorig:Hips"] == "Hips"
    assert shown["mixamorig:Spine_offset"] == "Spine_offset"
    # No shared prefix: the names as they are (a CMU skeleton, or a mix).
    assert short_names(["lhumerus", "rhumerus"]) == {"lhumerus": "lhumerus", "rhumerus": "rhumerus"}
    assert short_names(["a:Hips", "Spine"]) == {"a:Hips": "a:Hips", "Spine": "Spine"}
    assert short_names(["a:", "a:b"]) == {"a:": "a:", "a:b": "b"}  # never shortened to nothing
