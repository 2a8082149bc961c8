"""Every real sample file loads, and FK matches golden and independent numbers."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from independent_fk import end_points
from samples import REAL_PAIRS, REAL_SKELETONS, sample

import ik_viewer

# (asf, amc or None, bone, "start"|"end", expected) from ACCLAIM.md, 4 decimals.
GOLDEN = [
    ("nctu_hw3/skeleton.asf", "nctu_hw3/IK.amc", "lowerback", "start", (0.591, 17.2875, -16.0743)),
    ("nctu_hw3/skeleton.asf", "nctu_hw3/IK.amc", "lowerback", "end", (0.6726, 19.3923, -15.701)),
    ("nctu_hw3/skeleton.asf", "nctu_hw3/IK.amc", "rfingers", "end", (-5.465, 14.052, -12.9987)),
    ("nctu_hw3/skeleton.asf", "nctu_hw3/IK.amc", "head", "end", (1.0694, 28.0718, -12.908)),
    ("nctu_hw3/skeleton.asf", None, "rfingers", "end", (-15.2501, 7.503, -0.6445)),
    ("nctu_hw3/skeleton.asf", None, "ltoes", "end", (6.85, -16.2631, 3.9643)),
    ("cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc", "root", "end", (7.4659, 15.9937, -36.7321)),
    ("cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc", "lhand", "end", (12.0996, 13.444, -35.3999)),
    ("cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc", "rtoes", "end", (7.5889, -1.0854, -35.7076)),
    ("crlf_walk/walk.asf", "crlf_walk/walk_01.amc", "lhand", "end", (14.3434, 13.9262, -31.6554)),
    ("endorphin/skeleton.asf", "endorphin/walking.amc", "LeftFingersJoint", "end", (0.2265, 0.7263, -4.2248)),
    ("tabs/test.asf", "tabs/test.amc", "Head", "end", (-60.7874, 602.5531, 2510.3872)),
]


@pytest.mark.parametrize("asf,amc,bone,which,expected", GOLDEN)
def test_golden_values(asf, amc, bone, which, expected):
    skel = ik_viewer.load_asf(sample(asf))
    pose = ik_viewer.load_amc(sample(amc), skel)[0] if amc else skel.rest_pose()
    frames = ik_viewer.bone_frames(skel, pose.values)
    got = (frames.start_world if which == "start" else frames.end_world)[skel.index(bone)]
    np.testing.assert_allclose(got, expected, atol=6e-5)


def _size(positions: np.ndarray) -> float:
    return float(np.ptp(positions, axis=0).max())


@pytest.mark.parametrize("asf,amc", REAL_PAIRS)
def test_fk_matches_independent_fk_every_frame(asf, amc):
    skel = ik_viewer.load_asf(sample(asf))
    motion = ik_viewer.load_amc(sample(amc), skel)
    ours = ik_viewer.forward_kinematics(skel, motion)
    assert ours.shape == (len(motion), len(skel.bones), 3)
    size = _size(ik_viewer.forward_kinematics(skel, skel.rest_pose()))
    for f in range(0, len(motion), max(1, len(motion) // 10)):
        ref = end_points(skel, motion.values[f])
        theirs = np.array([ref[name] for name in skel.bone_names])
        np.testing.assert_allclose(ours[f], theirs, atol=1e-9 * size, rtol=0)


@pytest.mark.parametrize("asf", REAL_SKELETONS)
def test_real_skeleton_structure(asf):
    skel = ik_viewer.load_asf(sample(asf))
    assert skel.bone_names[0] == "root"
    assert len(set(n.lower() for n in skel.bone_names)) == len(skel.bone_names)
    for b in skel.bones[1:]:
        assert np.isclose(np.linalg.norm(b.direction_world), 1.0)
        assert b.limits.shape == (len(b.dofs), 2)
        assert np.all(b.limits[:, 0] <= b.limits[:, 1])


def test_cmu_bone_dofs_and_limits_are_read_by_token():
    skel = ik_viewer.load_asf(sample("cmu_07/07-walk.asf"))
    assert skel.bone("lhipjoint").dofs == ()
    assert skel.bone("lfoot").dofs == ("rx", "rz")
    np.testing.assert_allclose(np.degrees(skel.bone("lfoot").limits), [[-45, 90], [-70, 20]])
    assert skel.bone("lradius").dofs == ("rx",)
    assert skel.length_unit == pytest.approx(0.45)


def test_endorphin_lowercase_order_inf_limits_and_dummy_bones():
    skel = ik_viewer.load_asf(sample("endorphin/skeleton.asf"))
    assert skel.bones[0].dofs == ("tx", "ty", "tz", "rx", "ry", "rz")
    dum = skel.bone("LowerSpineJoint_dum")
    assert dum.dofs == () and dum.limits.shape == (0, 2)
    assert np.all(np.isinf(skel.bone("LowerSpineJoint").limits))


def test_tabs_file_out_of_order_hierarchy_and_non_unit_direction():
    skel = ik_viewer.load_asf(sample("tabs/test.asf"))
    head = skel.bone("Head")
    assert head.index == 1  # first in the file, though deep in the hierarchy
    assert skel.fk_order.index(head.index) > skel.fk_order.index(head.parent)
    np.testing.assert_allclose(head.direction_world * 123.9, head.offset_world)
    assert np.linalg.norm(head.direction_world) == pytest.approx(1.0)


@pytest.mark.parametrize("asf,amc", REAL_PAIRS)
def test_cli_fk_json_matches_independent_fk(asf, amc):
    skel_path, amc_path = sample(asf), sample(amc)
    skel = ik_viewer.load_asf(skel_path)
    motion = ik_viewer.load_amc(amc_path, skel)
    frame = int(motion.frame_numbers[len(motion) // 2])
    out = subprocess.run(
        [sys.executable, "-m", "ik_viewer", "fk", str(skel_path), str(amc_path), "--frame", str(frame), "--json"],
        capture_output=True,
        text=True,
        check=True,
    )
    data = json.loads(out.stdout)
    assert data["frame"] == frame
    assert list(data["bones"]) == list(skel.bone_names)
    ref = end_points(skel, motion.values[motion.index_of_frame(frame)])
    size = _size(np.array(list(ref.values())))
    for name, se in data["bones"].items():
        np.testing.assert_allclose(se["end"], ref[name], atol=1e-6 * size, rtol=0)
    root = data["bones"]["root"]
    assert root["start"] == root["end"]
    # start of each bone is its parent's end
    for b in skel.bones[1:]:
        assert data["bones"][b.name]["start"] == data["bones"][skel.bones[b.parent].name]["end"]
