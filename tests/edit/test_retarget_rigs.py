"""Retargeting between the real rig families of ../shared/rigs (and the CMU BVH and ASF samples), judged by
tests/retarget_measures.py: joint positions read back from the written files by an independent reader and
FK, and which joint is which from a table written by hand, never from ik_viewer's humanoid reader."""

from __future__ import annotations

import numpy as np
import pytest
from retarget_measures import FAMILY, MIXAMO, RIGS, Rig, measure, points_from_asf, points_from_bvh
from samples import bvh_sample, rig_sample, sample

from ik_viewer import Motion, Skeleton, load_amc, load_asf, load_bvh
from ik_viewer.edit.retarget import BoneMap, auto_map, retarget
from ik_viewer.errors import IKViewerError
from ik_viewer.formats.inputs import write_motion
from ik_viewer.model.fk import bone_frames

#: Bandai's and Mixamo's files say which position rule they read by (a warning); that is their own test's.
pytestmark = pytest.mark.filterwarnings("ignore::ik_viewer.formats.bvh.PositionRuleWarning")

#: One file per rig family: (where, file); "rigs" is ../shared/rigs, "bvh" ../shared/bvh.
FILES = {
    "bandai": ("rigs", "bn1_walk_normal_001.bvh"),
    "xia": ("rigs", "xia_neutral_01_000.bvh"),
    "mixamo": ("rigs", "gan_Joe_Walk-In-Circle.bvh"),
    "ci94": ("rigs", "ci_94_01.bvh"),
    "daz": ("rigs", "ci_05_20-daz.bvh"),
    "cmu12": ("bvh", "cmu_12_01_walk.bvh"),
    "bandance": ("rigs", "bn1_dance-short_normal_001.bvh"),
}
#: Frames of each source used (the long clips are cut to keep the suite quick; every one of them is kept).
FRAMES = 240


def path_of(family: str):
    where, name = FILES[family]
    return rig_sample(name) if where == "rigs" else bvh_sample(name)


def load(family: str, frames: int = FRAMES) -> tuple[Skeleton, Motion]:
    skel, motion = load_bvh(path_of(family))
    n = min(len(motion), frames)
    return skel, Motion(motion.values[:n], motion.frame_numbers[:n], motion.frame_time)


def measured(tmp_path, src: Skeleton, sm: Motion, tgt: Skeleton, out: Motion, s_family: str, t_family: str):
    """The independent scores: both motions written as BVH and read back with the reference reader."""
    write_motion(tmp_path / "s.bvh", src, sm)
    write_motion(tmp_path / "t.bvh", tgt, out)
    ps = points_from_bvh(RIGS[FAMILY[path_of(s_family).name]], (tmp_path / "s.bvh").read_text())
    pt = points_from_bvh(RIGS[FAMILY[path_of(t_family).name]], (tmp_path / "t.bvh").read_text())
    assert sm.frame_time
    return measure(ps, pt, 1.0 / sm.frame_time), ps, pt


#: Every family as a source and as a target, the CMU-type rigs (Xia, CMU 94_01 and 12_01: the hips branch
#: through LHipJoint) both ways against the others, Bandai's ground root both ways.
PAIRS = [
    ("xia", "mixamo"),
    ("mixamo", "xia"),
    ("ci94", "bandai"),
    ("bandai", "ci94"),
    ("xia", "daz"),
    ("daz", "xia"),
    ("bandai", "mixamo"),
    ("mixamo", "bandai"),
    ("cmu12", "ci94"),
    ("xia", "bandai"),
    ("mixamo", "daz"),
    ("ci94", "xia"),
]


@pytest.mark.parametrize(("s_family", "t_family"), PAIRS)
def test_segments_pelvis_and_shoulder_lines_follow_the_source(tmp_path, s_family, t_family):
    src, sm = load(s_family)
    tgt = load_bvh(path_of(t_family))[0]
    out, report = retarget(src, sm, tgt, feet=False)
    sc, _, _ = measured(tmp_path, src, sm, tgt, out, s_family, t_family)
    assert sc.frames_target == sc.frames_source == len(sm)
    assert sc.arms <= 3.0 and sc.legs <= 6.0 and sc.spine <= 8.0, sc
    assert sc.pelvis_line <= 8.0 and sc.shoulder_line <= 8.0, sc  # the 60-140 degree twist of issue 25
    assert sc.path_gap_m <= max(0.1 * sc.path_m, 0.05), sc  # the pelvis's path, scaled by the legs' ratio


@pytest.mark.parametrize(("s_family", "t_family"), PAIRS)
def test_planted_feet_stand_on_the_sources_floor_and_slide_less(tmp_path, s_family, t_family):
    src, sm = load(s_family)
    tgt = load_bvh(path_of(t_family))[0]
    out, _ = retarget(src, sm, tgt)
    sc, _, _ = measured(tmp_path, src, sm, tgt, out, s_family, t_family)
    assert abs(sc.sole_target_m - sc.sole_source_m) <= 0.02, sc  # each rig's sole from its own rest feet
    assert sc.slide_target_mm <= 0.5 * sc.slide_source_mm, sc
    assert sc.arms <= 3.0 and sc.spine <= 8.0 and sc.pelvis_line <= 8.0 and sc.shoulder_line <= 8.0, sc
    # issue 25: pinning the feet bent the legs 6-19 degrees p95 off the source's (a planted foot that slides in
    # the source, held still with the hips where the source's are, bends the knee); the body is carried instead
    assert sc.legs <= 6.0, sc
    assert sc.path_gap_m <= max(0.1 * sc.path_m, 0.05), sc
    assert sc.frames_target == sc.frames_source


@pytest.mark.slow
@pytest.mark.parametrize("t_family", ["ci94", "cmu12"])
def test_a_dance_onto_cmu_rigs_keeps_its_shoulder_line_and_its_planted_soles_over_the_floor(tmp_path, t_family):
    # issue 25: Bandai's 5 cm clavicles shrugging turned CMU's 17 cm ones alike, the shoulder line 10 degrees off
    # p95; and CMU's shin, long for its thigh, sank its planted soles 3.8 cm in the dance's squats (600 frames:
    # the first 240 have neither)
    src, sm = load("bandance", 600)
    tgt = load_bvh(path_of(t_family))[0]
    out, _ = retarget(src, sm, tgt)
    sc, _, _ = measured(tmp_path, src, sm, tgt, out, "bandance", t_family)
    assert sc.shoulder_line <= 8.0 and sc.arms <= 3.0, sc
    assert sc.sink_m >= min(sc.source_sink_m, 0.0) - 0.02, sc  # no planted sole below the source's lowest
    assert sc.below_source_m >= -0.02, sc
    assert abs(sc.sole_target_m - sc.sole_source_m) <= 0.02 and sc.legs <= 6.0, sc


def test_no_segment_starts_away_from_its_parents_end_and_the_thighs_start_at_the_hips(tmp_path):
    # issue 25: onto a CMU-type rig one thigh started 13-20 units above the hips
    src, sm = load("mixamo")
    tgt = load_bvh(path_of("xia"))[0]
    out, _ = retarget(src, sm, tgt, feet=False)
    _, ps, pt = measured(tmp_path, src, sm, tgt, out, "mixamo", "xia")
    for points in (ps, pt):
        legs = np.mean([np.linalg.norm(points[f"{p}_knee"] - points[f"{p}_hip"], axis=1).mean() for p in "lr"])
        for p in "lr":  # the hips hang below the pelvis by their own rest offset, never above it
            drop = points["pelvis"][:, 1] - points[f"{p}_hip"][:, 1]
            assert drop.min() > -0.05 * legs


@pytest.mark.parametrize("family", sorted(FILES))
def test_a_rig_onto_itself_is_its_own_motion(family):
    skel, motion = load(family)
    out, _ = retarget(skel, motion, skel, feet=False)
    want, got = bone_frames(skel, motion.values).end_world, bone_frames(skel, out.values).end_world
    size = float(np.ptp(want.reshape(-1, 3), axis=0).max())
    assert np.abs(got - want).max() <= 1e-9 * size


def test_onto_itself_with_the_feet_only_the_planted_frames_change():
    from ik_viewer.edit import detect_contacts
    from ik_viewer.edit.contacts import default_points

    skel, motion = load("mixamo")
    out, _ = retarget(skel, motion, skel)
    want, got = bone_frames(skel, motion.values).end_world, bone_frames(skel, out.values).end_world
    size = float(np.ptp(want.reshape(-1, 3), axis=0).max())
    assert motion.frame_time
    fps = 1.0 / motion.frame_time
    contacts = detect_contacts(skel, motion, default_points(skel), fps=fps)
    near = np.zeros(len(motion), dtype=bool)
    margin = int(round(0.4 * fps))  # the cleanup's fades before and after each span (0.1 s, the root's 0.3 s)
    for spans in contacts.spans.values():
        for a, b in spans:
            near[max(a - margin, 0) : b + margin + 1] = True
    moved = np.abs(got - want).max(axis=(1, 2)) > 1e-9 * size
    assert not (moved & ~near).any()


def test_a_ground_root_carries_the_path_and_the_heading(tmp_path):
    src, sm = load("mixamo")
    tgt = load_bvh(path_of("bandai"))[0]
    out, report = retarget(src, sm, tgt, feet=False)
    assert report.root_motion == "ground" and report.ground_root == "joint_Root"
    write_motion(tmp_path / "t.bvh", tgt, out)
    from retarget_measures import bvh_positions

    joints, _ = bvh_positions((tmp_path / "t.bvh").read_text())
    ground, hips = joints["joint_Root"], joints["Hips"]
    np.testing.assert_allclose(ground[:, [0, 2]], hips[:, [0, 2]], atol=1e-4)  # under the pelvis
    assert np.ptp(ground[:, 1]) < 1e-6  # on the floor
    # its heading is the pelvis's: its forward (+Z turned) square to the hip line, horizontal
    fr = bone_frames(tgt, out.values)
    forward = fr.G_world_bone[:, 0][:, :, 2]
    across = joints["UpperLeg_R"] - joints["UpperLeg_L"]
    across[:, 1] = 0.0
    cos = np.abs(np.einsum("fi,fi->f", forward, across)) / np.linalg.norm(across, axis=1)
    assert np.degrees(np.arcsin(np.clip(cos, 0, 1))).max() < 5.0
    assert np.abs(forward[:, 1]).max() < 1e-9
    hips_only, report = retarget(src, sm, tgt, feet=False, root_motion="hips")
    assert report.root_motion == "hips"
    assert np.abs(hips_only.values[:, : len(tgt.bones[0].dofs)]).max() < 1e-12  # the ground root stays at rest
    pelvis = tgt.index("Hips")
    np.testing.assert_allclose(
        bone_frames(tgt, hips_only.values).start_world[:, pelvis], fr.start_world[:, pelvis], atol=1e-6
    )  # the same pelvis path either way


def test_a_map_naming_the_pelvis_and_leaving_a_ground_root_out(tmp_path):
    # issue 25: {"Hips": "mixamorig:Hips"} was refused as "mapped twice (from the root and 'Hips')"
    src, sm = load("bandai")
    tgt = load_bvh(path_of("mixamo"))[0]
    m = auto_map(src, tgt)
    assert m.as_dict()["Hips"] == "mixamorig7:Hips" and "joint_Root" not in m.as_dict()
    m.save(tmp_path / "map.json")
    out, report = retarget(src, sm, tgt, BoneMap.load(tmp_path / "map.json"), feet=False)
    sc, _, _ = measured(tmp_path, src, sm, tgt, out, "bandai", "mixamo")
    assert sc.path_gap_m <= max(0.1 * sc.path_m, 0.05) and sc.path_m > 1.0  # it walks, not on the spot
    assert sc.legs <= 6.0
    back = auto_map(tgt, src).as_dict()  # the other way the target's ground root is left out of the map
    assert back["mixamorig7:Hips"] == "Hips" and "joint_Root" not in back.values()


def test_two_ground_roots_follow_each_other():
    src, sm = load("bandai")
    dance = load_bvh(rig_sample("bn1_dance-short_normal_001.bvh"))[0]
    _, report = retarget(src, sm, dance, feet=False)
    assert report.root_motion == "mapped"
    _, report = retarget(src, sm, dance, feet=False, root_motion="ground")
    assert report.root_motion == "ground"


def test_cmu_onto_another_cmu_subjects_asf_keeps_the_arms_without_limits():
    src = load_asf(sample("cmu_07/07-walk.asf"))
    sm = load_amc(sample("cmu_07/07_05-walk.amc"), src)
    tgt = load_asf(sample("cmu_11/11.asf"))
    cmu = RIGS["cmu_asf"]
    free, report = retarget(src, sm, tgt)
    held, held_report = retarget(src, sm, tgt, limits=True)
    ps = points_from_asf(cmu, src, sm.values)
    sc = measure(ps, points_from_asf(cmu, tgt, free.values), 120.0)
    assert sc.arms <= 3.0 and sc.legs <= 6.0 and sc.spine <= 8.0, sc
    assert report.limit_frames > 0 and not report.limits_held  # the clip breaks the subject's limits
    assert held_report.limits_held and held_report.limit_frames == report.limit_frames
    rot = tgt.rotation_mask()
    assert np.all(held.values[:, rot] >= tgt.lower_limits()[rot] - 1e-9)


def test_a_crab_is_one_error_naming_the_limbs_of_each_file():
    crab, cm = load_bvh(rig_sample("gan_Crabnew_Crab-dance-long.bvh"))
    human, hm = load("mixamo")
    for a, am, b in ((crab, cm, human), (human, hm, crab)):
        with pytest.raises(IKViewerError) as e:
            retarget(a, am, b)
        text = str(e.value)
        assert text.count("gan_Crabnew_Crab-dance-long.bvh is not a humanoid") == 1
        assert "not found: left arm, right arm, spine, head" in text
        assert "gan_Joe_Walk-In-Circle.bvh is one (found: left arm, left leg, right arm, right leg" in text


def _without(text: str, joints: tuple[str, ...]) -> str:
    """A BVH text without the named JOINT blocks (and their channels: every frame is zeros)."""
    head = text[: text.index("MOTION")]
    for name in joints:
        start = head.index(f"JOINT {name}\n")
        depth, i = 0, head.index("{", start)
        while True:
            depth += {"{": 1, "}": -1}.get(head[i], 0)
            i += 1
            if depth == 0:
                break
        head = head[:start] + head[i:]
    width = sum(int(t) for t in __import__("re").findall(r"CHANNELS (\d+)", head))
    return head + "MOTION\nFrames: 2\nFrame Time: 0.0333333\n" + (" ".join(["0"] * width) + "\n") * 2


def test_a_target_without_legs_says_so(tmp_path):
    from samples import MIXAMO_NAMES, humanoid_bvh

    legless = tmp_path / "legless.bvh"
    legless.write_text(_without(humanoid_bvh(MIXAMO_NAMES), ("LeftUpLeg", "RightUpLeg")))
    tgt = load_bvh(legless)[0]
    src, sm = load("mixamo")
    with pytest.raises(IKViewerError, match="legless.bvh has no legs") as e:
        retarget(src, sm, tgt)
    assert "mapped twice" not in str(e.value)


@pytest.mark.parametrize("family", ["mixamo", "bandai", "xia", "daz"])
def test_onto_a_cmu_asf_whose_elbows_and_knees_turn_about_one_axis(family, tmp_path):
    src, sm = load(family, 120)
    tgt = load_asf(sample("cmu_07/07-walk.asf"))
    out, _ = retarget(src, sm, tgt, feet=False)
    write_motion(tmp_path / "s.bvh", src, sm)
    ps = points_from_bvh(RIGS[FAMILY[path_of(family).name]], (tmp_path / "s.bvh").read_text())
    assert sm.frame_time
    sc = measure(ps, points_from_asf(RIGS["cmu_asf"], tgt, out.values), 1.0 / sm.frame_time)
    assert sc.arms <= 3.0 and sc.legs <= 6.0 and sc.spine <= 8.0, sc  # Mixamo's and Bandai's were 17 degrees
    assert sc.pelvis_line <= 8.0 and sc.shoulder_line <= 8.0, sc


@pytest.mark.parametrize(
    "files", [("cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc"), ("cmu_11/11.asf", "cmu_11/11_01.amc")]
)
def test_an_asf_onto_itself_is_its_own_motion(files):
    skel = load_asf(sample(files[0]))
    motion = load_amc(sample(files[1]), skel)
    out, _ = retarget(skel, motion, skel, feet=False)
    want, got = bone_frames(skel, motion.values).end_world, bone_frames(skel, out.values).end_world
    assert np.abs(got - want).max() <= 1e-9 * float(np.ptp(want.reshape(-1, 3), axis=0).max())


def test_a_ground_root_over_a_pelvis_without_translations_carries_the_whole_path(tmp_path):
    import re

    from samples import MIXAMO_NAMES, humanoid_bvh

    text = humanoid_bvh(MIXAMO_NAMES)
    head = text[: text.index("MOTION")]
    old = "ROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    assert old in head
    head = head.replace(
        old,
        "ROOT Reference\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
        "JOINT Hips\n{\nOFFSET 0 97 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n",
    )
    head = head.rstrip("\n") + "\n}\n"
    width = sum(int(n) for n in re.findall(r"CHANNELS (\d+)", head))
    rig_path = tmp_path / "reference.bvh"
    rig_path.write_text(head + "MOTION\nFrames: 1\nFrame Time: 0.0333333\n" + " ".join(["0"] * width) + "\n")
    tgt = load_bvh(rig_path)[0]
    src, sm = load("mixamo")
    plain = Rig(
        {k: ("j", v.replace("{P}", "")) for k, v in MIXAMO.items()} | {"tip": ("e", "{S}ToeBase")},
        ("Left", "Right"),
        0.01,
    )  # the rig's own names, in centimetres
    for asked in (None, "hips"):  # the pelvis cannot carry the path: the ground root does either way
        out, report = retarget(src, sm, tgt, feet=False, root_motion=asked)
        assert report.root_motion == "ground" and report.ground_root == "Reference"
        write_motion(tmp_path / "s.bvh", src, sm)
        write_motion(tmp_path / "t.bvh", tgt, out)
        ps = points_from_bvh(RIGS["mixamo7"], (tmp_path / "s.bvh").read_text())
        pt = points_from_bvh(plain, (tmp_path / "t.bvh").read_text())
        sc = measure(ps, pt, 1.0 / (sm.frame_time or 0.0166667))
        assert sc.path_gap_m <= max(0.1 * sc.path_m, 0.05) and sc.path_m > 1.0, sc
        assert sc.arms <= 3.0 and sc.legs <= 6.0 and sc.pelvis_line <= 8.0, sc


def test_the_cleanups_carry_keeps_a_leg_held_alone_in_its_shape():
    from ik_viewer.edit import clean_foot_skate, detect_contacts
    from ik_viewer.edit.contacts import default_points

    skel, motion = load("cmu12")
    assert motion.frame_time
    contacts = detect_contacts(skel, motion, default_points(skel), fps=1.0 / motion.frame_time)
    out, _ = clean_foot_skate(skel, motion, contacts, carry=True)
    fr0, fr1 = bone_frames(skel, motion.values), bone_frames(skel, out.values)
    planted = contacts.planted()  # (points, F): LeftFoot, RightFoot, LeftToeBase, RightToeBase
    from ik_viewer.edit.feet.targets import CARRY_MAX_M
    from ik_viewer.model.humanoid import metres_per_unit

    carry = np.linalg.norm((fr1.start_world[:, 0] - fr0.start_world[:, 0])[:, [0, 2]], axis=1)
    free = carry * metres_per_unit(skel) < 0.99 * CARRY_MAX_M  # where the body is carried all the way
    for side, (ball, toe) in (("Left", (0, 2)), ("Right", (1, 3))):
        other = (1, 3) if side == "Left" else (0, 2)
        alone = (planted[ball] & planted[toe]) & ~(planted[other[0]] | planted[other[1]])
        alone[1:-1] &= alone[:-2] & alone[2:]  # inside such a run
        alone &= free
        hip, ankle = skel.index(f"{side}UpLeg"), skel.index(f"{side}Foot")
        leg0 = fr0.start_world[:, ankle] - fr0.start_world[:, hip]
        leg1 = fr1.start_world[:, ankle] - fr1.start_world[:, hip]
        assert alone.sum() > 20
        np.testing.assert_allclose(leg1[alone], leg0[alone], atol=1e-6 * float(np.linalg.norm(leg0, axis=1).max()))
        both = alone[1:] & alone[:-1]
        for fr, most in ((fr1, 1e-6), (fr0, None)):  # the ball stands still where the input's slid
            ball = fr.end_world[:, skel.index(f"{side}Foot")][:, [0, 2]]
            step = np.linalg.norm(np.diff(ball, axis=0), axis=1)[both].max()
            if most is not None:
                assert step <= most * float(np.linalg.norm(leg0, axis=1).max())
            else:
                assert step > 1e-3 * float(np.linalg.norm(leg0, axis=1).max())
