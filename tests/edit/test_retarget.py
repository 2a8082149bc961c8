"""Retargeting (ik_viewer.edit.retarget) on the shared files, judged by the issue's measures."""

from __future__ import annotations

import json

import numpy as np
import pytest
from samples import BIOVISION_NAMES, bvh_sample, humanoid_bvh, sample

from ik_viewer import Motion, Skeleton, load_amc, load_asf, load_bvh
from ik_viewer.edit.retarget import BoneMap, auto_map, retarget
from ik_viewer.errors import BoneNameError, IKViewerError, ParseError
from ik_viewer.model.fk import bone_frames
from ik_viewer.model.humanoid import find_humanoid, metres_per_unit

SOURCES = {
    "walk": ("cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc"),
    "run": ("nctu_hw3/skeleton.asf", "nctu_hw2/running.amc"),
}
TARGETS = ["cmu_12_01_walk.bvh", "bvh_example.bvh", "bvh_test3.bvh"]
ARMS = ("clavicle", "upper_arm", "forearm")
LEGS = ("thigh", "shin")


def source(kind: str) -> tuple[Skeleton, Motion]:
    asf, amc = SOURCES[kind]
    skel = load_asf(sample(asf))
    return skel, load_amc(sample(amc), skel)


def directions(skel: Skeleton, motion: Motion) -> np.ndarray:
    """``(F, n_bones, 3)`` unit segment directions (zero-length segments give NaN)."""
    fr = bone_frames(skel, motion.values)
    d = fr.end_world - fr.start_world
    with np.errstate(invalid="ignore", divide="ignore"):
        return d / np.linalg.norm(d, axis=2, keepdims=True)


def p95_angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.percentile(np.arccos(np.clip((a * b).sum(axis=1), -1, 1)), 95)))


def role_angles(src: Skeleton, sm: Motion, tgt: Skeleton, tm: Motion, parts: tuple[str, ...]) -> dict[str, float]:
    hs, ht = find_humanoid(src), find_humanoid(tgt)
    ds, dt = directions(src, sm), directions(tgt, tm)
    out = {}
    for side in ("left", "right"):
        for part in parts:
            s, t = hs.roles[f"{side}_{part}"], ht.roles[f"{side}_{part}"]
            out[f"{side}_{part}"] = p95_angle(ds[:, s], dt[:, t])
    return out


def planted_slide_mm(skel: Skeleton, motion: Motion, bones: list[str], planted: np.ndarray) -> float:
    """Horizontal travel per planted frame of the bones' end points (``planted``: ``(F, k)``), mm."""
    fr = bone_frames(skel, motion.values)
    pts = fr.end_world[:, [skel.index(b) for b in bones]][:, :, [0, 2]] * metres_per_unit(skel) * 1000
    step = np.linalg.norm(np.diff(pts, axis=0), axis=2)
    both = planted[1:] & planted[:-1]
    return float(step[both].sum() / max(planted.sum(), 1))


@pytest.mark.parametrize("kind", sorted(SOURCES))
@pytest.mark.parametrize("target_file", TARGETS)
def test_cmu_onto_bvh_rigs_keeps_directions_feet_root_and_frames(kind, target_file):
    src, sm = source(kind)
    tgt = load_bvh(bvh_sample(target_file))[0]
    out, report = retarget(src, sm, tgt)
    assert len(out) == len(sm) and np.array_equal(out.frame_numbers, sm.frame_numbers)
    assert max(role_angles(src, sm, tgt, out, ARMS).values()) <= 3.0
    assert max(role_angles(src, sm, tgt, out, LEGS).values()) <= 6.0
    # feet: over the source's planted frames (an independent rule: within 5 cm of the ground and
    # slower than 0.5 m/s), the target's balls and toes slide at most half as much as the source's
    hs, ht = find_humanoid(src), find_humanoid(tgt)
    parts = [p for p in ("foot", "toes") if f"left_{p}" in ht.roles]  # bvh_test3's feet have no toes
    s_feet = [src.bones[hs.roles[f"{s}_{p}"]].name for s in ("left", "right") for p in parts]
    t_feet = [tgt.bones[ht.roles[f"{s}_{p}"]].name for s in ("left", "right") for p in parts]
    fr = bone_frames(src, sm.values)
    pts = fr.end_world[:, [src.index(b) for b in s_feet]] * metres_per_unit(src)
    speed = np.linalg.norm(np.gradient(pts[:, :, [0, 2]], axis=0), axis=2) * 120.0
    planted = (pts[:, :, 1] - np.percentile(pts[:, :, 1], 5, axis=0) < 0.05) & (speed < 0.5)
    assert planted_slide_mm(tgt, out, t_feet, planted) <= 0.5 * planted_slide_mm(src, sm, s_feet, planted)
    # root: the source's path scaled by the legs' ratio, within 10 % of its length
    root_s = bone_frames(src, sm.values).start_world[:, 0] * metres_per_unit(src) * report.scale
    root_t = bone_frames(tgt, out.values).start_world[:, 0] * metres_per_unit(tgt)
    path = np.linalg.norm(np.diff(root_s[:, [0, 2]], axis=0), axis=1).sum()
    gap = np.linalg.norm((root_t - root_s)[:, [0, 2]] - (root_t - root_s)[0, [0, 2]], axis=1).max()
    assert gap <= 0.1 * max(path, 0.1)


def test_round_trip_keeps_directions_to_a_degree():
    # two BVH rigs: an ASF's limits would hold the way back where CMU's own clips break them
    a, am = load_bvh(bvh_sample("cmu_12_01_walk.bvh"))
    b = load_bvh(bvh_sample("bvh_test2.bvh"))[0]
    bm, _ = retarget(a, am, b, feet=False)
    back, _ = retarget(b, bm, a, feet=False)
    angles = role_angles(a, am, a, back, ARMS + LEGS + ("foot",))
    assert max(angles.values()) <= 1.0, angles


def test_an_asf_targets_limits_hold_with_limits_and_are_counted_either_way():
    a, am = load_bvh(bvh_sample("cmu_12_01_walk.bvh"))
    b = load_asf(sample("cmu_07/07-walk.asf"))
    out, held = retarget(a, am, b, limits=True)
    rot = b.rotation_mask()
    lo, hi = b.lower_limits()[rot], b.upper_limits()[rot]
    assert np.all(out.values[:, rot] >= lo - 1e-9)
    assert np.all(out.values[:, rot] <= hi + 1e-9)
    free, report = retarget(a, am, b, feet=False)  # by default the limits are not held, only counted
    v = free.values[:, rot]
    beyond = (v < lo - 1e-6) | (v > hi + 1e-6)
    assert beyond.any()
    assert report.limit_frames == int(beyond.any(axis=1).sum()) == held.limit_frames
    assert not report.limits_held and held.limits_held
    assert set(report.limit_breaks) == set(held.limit_breaks) and report.limit_breaks


def test_auto_map_follows_the_chains_of_a_biovision_rig(tmp_path):
    path = tmp_path / "bio.bvh"
    path.write_text(humanoid_bvh(BIOVISION_NAMES, "", 0.0254))
    bio = load_bvh(path)[0]
    src, _ = source("walk")
    m = auto_map(src, bio).as_dict()
    assert m["lhumerus"] == "LeftShoulder" and m["lclavicle"] == "LeftCollar"  # the Biovision shoulder is the arm
    assert m["lfemur"] == "LeftHip" and m["ltibia"] == "LeftKnee" and m["root"] == "Hips"


def test_map_file_round_trip_and_its_errors(tmp_path):
    src, sm = source("walk")
    tgt = load_bvh(bvh_sample("bvh_test2.bvh"))[0]
    m = auto_map(src, tgt)
    m.save(tmp_path / "map.json")
    assert json.loads((tmp_path / "map.json").read_text())["map"]["lhumerus"] == "LeftShoulder"
    loaded = BoneMap.load(tmp_path / "map.json")
    assert loaded == m
    a, _ = retarget(src, sm, tgt, loaded, feet=False)
    b, _ = retarget(src, sm, tgt, feet=False)
    np.testing.assert_array_equal(a.values, b.values)
    (tmp_path / "bad.json").write_text('{"map": {"nosuch": "LeftHip"}}')
    with pytest.raises(BoneNameError, match="nosuch"):
        retarget(src, sm, tgt, BoneMap.load(tmp_path / "bad.json"))
    (tmp_path / "broken.json").write_text('{"map": ')
    with pytest.raises(ParseError, match="broken.json"):
        BoneMap.load(tmp_path / "broken.json")
    partial = BoneMap.of({k: v for k, v in m.as_dict().items() if k != "lradius"})
    with pytest.raises(IKViewerError, match='"lradius": "LeftElbow"'):
        retarget(src, sm, tgt, partial)


def test_bad_inputs_are_one_clear_error():
    src, sm = source("walk")
    legless = load_bvh(bvh_sample("full_precision_frame_time.bvh"))[0]
    with pytest.raises(IKViewerError, match="no legs"):
        retarget(src, sm, legless, BoneMap.of({}))
    tgt = load_bvh(bvh_sample("bvh_example.bvh"))[0]
    with pytest.raises(IKViewerError, match="no frames"):
        retarget(src, Motion(np.zeros((0, src.n_dofs)), np.zeros(0, dtype=np.int64)), tgt)


def test_onto_a_mixamo_rig_and_the_hands_held(tmp_path):
    from samples import MIXAMO_NAMES

    path = tmp_path / "mixamo.bvh"
    path.write_text(humanoid_bvh(MIXAMO_NAMES, "mixamorig:", 0.01))
    rig = load_bvh(path)[0]
    src, sm = source("walk")
    assert auto_map(src, rig).as_dict()["lhumerus"] == "mixamorig:LeftArm"
    plain, _ = retarget(src, sm, rig)
    assert max(role_angles(src, sm, rig, plain, ARMS).values()) <= 3.0
    assert max(role_angles(src, sm, rig, plain, LEGS).values()) <= 6.0
    out, report = retarget(src, sm, rig, hands=True)  # the arms then bend to put the hands there
    # the hands: the source's hand paths about its root, scaled, in the rig's centimetres
    hs, ht = find_humanoid(src), find_humanoid(rig)
    fs, ft = bone_frames(src, sm.values), bone_frames(rig, out.values)
    for side in ("left", "right"):
        s, t = hs.roles[f"{side}_hand"], ht.roles[f"{side}_hand"]
        want = (fs.end_world[:, s] - fs.start_world[:, 0]) * metres_per_unit(src) * report.scale
        got = (ft.end_world[:, t] - ft.start_world[:, 0]) * metres_per_unit(rig)
        assert np.percentile(np.linalg.norm(got - want, axis=1), 95) < 0.01  # metres
