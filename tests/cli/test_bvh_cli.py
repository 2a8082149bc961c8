"""BVH on the command line: ``fk FILE.bvh``, ``convert`` both ways, ``solve FILE.bvh --out``,
checked against the independent BVH reader of ``test_bvh_reference`` and an independent ASF FK."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from bvh_reference import parse, positions, size_of
from cli_run import run
from independent_fk import end_points
from samples import BVH_FILES, bvh_sample, rig_sample, sample

from ik_viewer import forward_kinematics, load_amc, load_asf
from ik_viewer.formats.asf import load_asf as read_asf
from ik_viewer.formats.bvh import load_bvh


def reference_joints(text: str, frame: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``{joint: (start, end)}`` of the first ROOT at 1-based ``frame``, by the issue's rule:
    end = the joint's End Site, else its first child's position, else its own position."""
    joints, values, _ = parse(text.replace("\r", "\n"))
    n_first = next((i for i, j in enumerate(joints) if i and j.parent < 0), len(joints))
    p, ends = positions(joints, values[frame - 1])
    out = {}
    for i, j in enumerate(joints[:n_first]):
        kids = [k for k, c in enumerate(joints) if c.parent == i]
        end = ends[i][0] if ends[i] else p[kids[0]] if kids else p[i]
        out[j.name] = (p[i], end)
    return out


@pytest.mark.parametrize("name", BVH_FILES)
def test_fk_json_of_every_bvh_sample_matches_the_reference(capsys, name):
    path = bvh_sample(name)
    n_frames = len(load_bvh(path)[1])
    for frame in sorted({1, n_frames}):
        code, out, err = run(capsys, "fk", path, "--frame", frame, "--json")
        assert code == 0, err
        got = json.loads(out)
        assert got["frame"] == frame
        want = reference_joints(path.read_text(), frame)
        assert list(got["bones"]) == list(want)  # every joint as written, in file order, no helpers
        for joint, (start, end) in want.items():
            np.testing.assert_allclose(got["bones"][joint]["start"], start, rtol=0, atol=1e-6, err_msg=joint)
            np.testing.assert_allclose(got["bones"][joint]["end"], end, rtol=0, atol=1e-6, err_msg=joint)


def test_bvh_extension_is_case_insensitive_and_frames_count_from_one(capsys, tmp_path):
    upper = tmp_path / "WALK.BVH"
    shutil.copy(bvh_sample("bvh_example.bvh"), upper)
    code, out, err = run(capsys, "fk", upper, "--json")
    assert code == 0, err
    assert json.loads(out)["frame"] == 1
    code, _, err = run(capsys, "fk", upper, "--frame", 0)
    assert code == 2 and "no frame 0" in err and "1..75" in err


def test_convert_asf_amc_to_bvh_reads_back_with_an_independent_reader(capsys, tmp_path):
    asf, amc = sample("cmu_07/07-walk.asf"), sample("cmu_07/07_05-walk.amc")
    out = tmp_path / "walk.bvh"
    code, _, err = run(capsys, "convert", asf, amc, "--out", out, "--fps", 60)
    assert code == 0, err
    assert str(out.resolve()) in err
    skel = load_asf(asf)
    motion = load_amc(amc, skel)
    joints, values, frame_time = parse(out.read_text())
    assert float(frame_time) == pytest.approx(1 / 60)
    assert joints[0].channels == ["Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation"]
    assert [j.name for j in joints] == [b.name for b in skel.bones]  # one joint per bone (CMU order is depth first)
    assert values.shape[0] == len(motion)
    size = size_of(forward_kinematics(skel, motion))
    for f in (0, len(motion) // 2, len(motion) - 1):
        ends = end_points(skel, motion.values[f])  # independent ASF FK: each bone's end
        got, _ = positions(joints, values[f])
        for b, p in zip(skel.bones, got):  # a joint at each bone's start: its parent's end
            want = ends[skel.bones[b.parent].name] if b.parent >= 0 else ends[b.name]
            np.testing.assert_allclose(p, want, rtol=0, atol=1e-6 * size, err_msg=b.name)
    rot = [k for k, c in enumerate(c for j in joints for c in j.channels) if c.endswith("rotation")]
    assert np.abs(np.diff(values[:, rot], axis=0)).max() < 90.0  # continuous: no wraps or branch flips

    mb = tmp_path / "mb.bvh"
    code, _, err = run(capsys, "convert", asf, amc, "--out", mb, "--names", "motionbuilder", "--order", "ZXY")
    assert code == 0, err
    mb_joints, _, _ = parse(mb.read_text())
    assert mb_joints[0].name == "Hips" and {"LeftUpLeg", "RightForeArm", "Head"} <= {j.name for j in mb_joints}
    assert mb_joints[0].channels[3:] == ["Zrotation", "Xrotation", "Yrotation"]


def test_convert_bvh_to_asf_amc_keeps_fk(capsys, tmp_path):
    src = bvh_sample("cmu_12_01_walk.bvh")
    asf, amc = tmp_path / "w.asf", tmp_path / "w.amc"
    code, _, err = run(capsys, "convert", src, "--out", asf, "--amc", amc)
    assert code == 0, err
    skel, motion = load_bvh(src)
    askel = read_asf(asf)
    amotion = load_amc(amc, askel)
    a = forward_kinematics(skel, motion)
    np.testing.assert_allclose(forward_kinematics(askel, amotion), a, rtol=0, atol=1e-9 * size_of(a))


def test_convert_bvh_to_bvh_in_another_order(capsys, tmp_path):
    src = bvh_sample("bvh_example.bvh")
    out = tmp_path / "xyz.bvh"
    code, _, err = run(capsys, "convert", src, "--out", out, "--order", "xyz")
    assert code == 0, err
    joints, values, frame_time = parse(out.read_text())
    src_joints, src_values, src_time = parse(src.read_text())
    assert frame_time == src_time  # the rate is kept as written
    for j in joints:
        rot = [c for c in j.channels if c.endswith("rotation")]
        assert rot in ([], ["Xrotation", "Yrotation", "Zrotation"]), j.name
    size = size_of(np.array(positions(src_joints, src_values[0])[0]))
    for f in (0, len(values) - 1):
        np.testing.assert_allclose(
            positions(joints, values[f])[0], positions(src_joints, src_values[f])[0], rtol=0, atol=1e-9 * size
        )


def test_solve_on_bvh_writes_bvh_and_keeps_out_amc_alias(capsys, tmp_path):
    src = bvh_sample("standard_skeleton.bvh")
    skel, motion = load_bvh(src)
    fk = forward_kinematics(skel, motion[0])
    hand = next(b.name for b in skel.bones if "hand" in b.name.lower() and not b.helper)
    target = fk[skel.index(hand)] + np.array([0.05, 0.05, 0.0]) * size_of(fk)
    out = tmp_path / "solved.bvh"
    code, stdout, err = run(capsys, "solve", src, "--target", hand, *target, "--out", out, "--json")
    assert code == 0, err
    assert json.loads(stdout)["converged"]
    back_skel, back = load_bvh(out)
    np.testing.assert_allclose(forward_kinematics(back_skel, back[0])[back_skel.index(hand)], target, atol=1e-2)

    asf = sample("cmu_07/07-walk.asf")
    out_amc = tmp_path / "o.amc"
    code, _, err = run(capsys, "solve", asf, "--target", "lhand", 1, 15, 2, "--out-amc", out_amc)
    assert code == 0 and out_amc.exists(), err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["solve", "{bvh}", "--target", "Hips", "0", "0", "0", "--out", "{tmp}/x.amc"], "saved as .bvh"),
        (
            ["solve", "{bvh}", "--target", "Hips", "0", "0", "0", "--out", "{tmp}/x.txt"],
            "expected a .amc, .bvh, .glb or .gltf",
        ),
        (["fk", "{bvh}", "{bvh}"], "holds its own motion"),
        (["convert", "{bvh}", "--out", "{tmp}/x.obj"], "ending in .bvh, .asf"),
        (["convert", "{bvh}", "--out", "{tmp}/x.asf", "--amc", "{tmp}/x.bvh"], "expects an .amc"),
        (["convert", "{bvh}", "--out", "{tmp}/x.asf", "--order", "XYZ"], "BVH output only"),
        (["convert", "{bvh}", "--out", "{tmp}/x.bvh", "--fps", "0"], "fps"),
    ],
)
def test_bad_bvh_command_lines_give_one_line_and_status_2(capsys, tmp_path, argv, message):
    bvh = bvh_sample("standard_skeleton.bvh")
    argv = [a.format(bvh=bvh, tmp=tmp_path) for a in argv]
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert err.startswith("error: ") and err.count("\n") == 1 and message in err, err
    assert not list(tmp_path.iterdir())  # nothing half-written


def test_malformed_bvh_names_file_and_line(capsys, tmp_path):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT a\n{\n OFFSET 0 0 x\n}\nMOTION\nFrames: 0\nFrame Time: 0.1\n")
    code, _, err = run(capsys, "fk", bad)
    assert code == 2 and err.startswith(f"error: {bad}:4:"), err


def test_several_roots_load_the_first_with_a_one_line_warning(capsys, tmp_path):
    two = tmp_path / "two.bvh"
    site = "End Site\n{\nOFFSET 0 1 0\n}\n"
    two.write_text(
        "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n" + site + "}\n"
        "ROOT b\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n" + site + "}\nMOTION\nFrames: 1\nFrame Time: 0.1\n1 2 3 4\n"
    )
    code, out, err = run(capsys, "fk", two, "--json")
    assert code == 0
    assert json.loads(out)["bones"] == {"a": {"start": [1.0, 2.0, 3.0], "end": [1.0, 3.0, 3.0]}}
    assert err == f"warning: {two}: 2 ROOTs (a, b); loaded only the first, a\n"


def test_motion_edits_take_a_bvh_file_and_its_frame_rate(capsys, tmp_path):
    src = bvh_sample("cmu_12_01_walk.bvh")
    code, out, err = run(capsys, "contacts", src, "--json")
    assert code == 0, err
    assert json.loads(out)["fps"] == pytest.approx(120.0, rel=1e-3)  # from the file's Frame Time
    cleaned = tmp_path / "clean.bvh"
    code, out, err = run(capsys, "clean-feet", src, "--out", cleaned, "--json")
    assert code == 0, err
    skel, motion = load_bvh(src)
    back_skel, back = load_bvh(cleaned)
    assert len(back) == len(motion) and [b.name for b in back_skel.bones] == [b.name for b in skel.bones]
    code, _, err = run(capsys, "clean-feet", src, "--out", tmp_path / "clean.amc")
    assert code == 2 and "saved as .bvh" in err and not (tmp_path / "clean.amc").exists()


def test_an_acclaim_copy_of_a_bvh_skeleton_saves_as_amc(tmp_path):
    from ik_viewer.formats.bvh import to_acclaim, write_asf
    from ik_viewer.formats.inputs import write_motion

    skel, motion = load_bvh(bvh_sample("bvh_example.bvh"))
    asf_skel = to_acclaim(skel)  # no longer the BVH file's skeleton: an AMC is right for it
    write_asf(tmp_path / "a.asf", asf_skel)
    write_motion(tmp_path / "a.amc", asf_skel, motion)
    back = load_amc(tmp_path / "a.amc", read_asf(tmp_path / "a.asf"))
    np.testing.assert_allclose(back.values, motion.values, rtol=0, atol=1e-9)


def test_fk_json_ends_at_the_child_where_it_is_on_a_rig_with_position_channels_on_every_joint(capsys):
    """Bandai's rig: 6 channels on every joint, so a child joint sits off its OFFSET; a joint
    without an End Site ends where its first child is at that frame (the independent reader's FK)."""
    path = rig_sample("bn1_walk_normal_001.bvh")
    text = path.read_text()
    joints, values, _ = parse(text)
    frames = sorted({1, len(values) // 2, len(values)})
    moved = 0.0
    for frame in frames:
        code, out, err = run(capsys, "fk", path, "--frame", frame, "--json")
        assert code == 0, err
        got = json.loads(out)["bones"]
        want = reference_joints(text, frame)
        size = size_of(np.array([s for s, _ in want.values()]))
        for joint, (start, end) in want.items():
            np.testing.assert_allclose(got[joint]["start"], start, rtol=0, atol=1e-6 * size, err_msg=joint)
            np.testing.assert_allclose(got[joint]["end"], end, rtol=0, atol=1e-6 * size, err_msg=joint)
        # The case that matters is there: children off their OFFSET (the old answer) by a visible amount.
        p, _ = positions(joints, values[frame - 1])
        column = np.cumsum([0] + [len(j.channels) for j in joints])
        for i, j in enumerate(joints):
            kids = [k for k, c in enumerate(joints) if c.parent == i]
            if kids and not j.end_sites:
                at_offset = values[frame - 1].copy()  # the first child's position channels set to its OFFSET
                for n, ch in enumerate(joints[kids[0]].channels):
                    if ch.endswith("position"):
                        at_offset[column[kids[0]] + n] = joints[kids[0]].offset["XYZ".index(ch[0])]
                q, _ = positions(joints, at_offset)
                moved = max(moved, float(np.linalg.norm(p[kids[0]] - q[kids[0]])) / size)
    assert moved > 1e-3  # of the skeleton's size
