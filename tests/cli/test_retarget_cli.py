"""``ik-viewer retarget``: the files it writes, its map file, and one clear error for each bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli_run import run
from samples import bvh_sample, sample

from ik_viewer import load_amc, load_asf, load_bvh
from ik_viewer.edit.retarget import BoneMap, retarget


def walk() -> list[str]:
    return [str(sample("cmu_07/07-walk.asf")), str(sample("cmu_07/07_05-walk.amc"))]


def test_retarget_writes_the_targets_file_and_its_map(capsys, tmp_path):
    target = bvh_sample("bvh_example.bvh")
    out, saved = tmp_path / "out.bvh", tmp_path / "map.json"
    code, text, err = run(
        capsys, "retarget", *walk(), "--to", str(target), "--out", str(out), "--save-map", str(saved), "--json"
    )
    assert code == 0, err
    report = json.loads(text)
    assert report["frames"] == 60 and report["mapped"]["lhumerus"] == "LeftArm"
    assert report["slide_target_mm"] <= 0.5 * report["slide_source_mm"]
    skel, motion = load_bvh(out)
    source_skel, source_motion = load_bvh(target)
    # the target file's hierarchy, names, OFFSETs and channel orders, every frame
    assert [b.name for b in skel.bones] == [b.name for b in source_skel.bones]
    assert [b.dofs for b in skel.bones] == [b.dofs for b in source_skel.bones]
    np.testing.assert_allclose([b.length for b in skel.bones], [b.length for b in source_skel.bones], atol=1e-5)
    assert len(motion) == 60
    # the saved map gives the same motion again
    asf = load_asf(walk()[0])
    again, _ = retarget(asf, load_amc(walk()[1], asf), source_skel, BoneMap.load(saved))
    np.testing.assert_allclose(again.values, motion.values, atol=1e-4)


def test_an_asf_target_gets_an_amc(capsys, tmp_path):
    out = tmp_path / "out.amc"
    target = sample("cmu_11/11.asf")
    code, _, err = run(
        capsys, "retarget", str(bvh_sample("cmu_12_01_walk.bvh")), "--to", str(target), "--out", str(out)
    )
    assert code == 0, err
    skel = load_asf(target)
    assert len(load_amc(out, skel)) == 524


@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("unknown bone", "do not exist"),
        ("no legs", "no legs"),
        ("no frames", "no frames"),
        ("output is input", "refusing to overwrite an input"),
        ("amc for a bvh target", "saved as .bvh"),
        ("broken map", "bone map"),
    ],
)
def test_bad_input_is_one_line_status_2_and_nothing_written(capsys, tmp_path, case, message):
    out = tmp_path / "out.bvh"
    target = str(bvh_sample("bvh_example.bvh"))
    src = walk()
    extra: list[str] = []
    if case == "unknown bone":
        (tmp_path / "m.json").write_text('{"map": {"nosuch": "Hips"}}')
        extra = ["--map", str(tmp_path / "m.json")]
    elif case == "broken map":
        (tmp_path / "m.json").write_text('{"map": [')
        extra = ["--map", str(tmp_path / "m.json")]
    elif case == "no legs":
        target = str(bvh_sample("full_precision_frame_time.bvh"))
    elif case == "no frames":
        empty = tmp_path / "empty.bvh"
        text = bvh_sample("bvh_example.bvh").read_text()
        head = text[: text.index("MOTION")]
        empty.write_text(head + "MOTION\nFrames: 0\nFrame Time: 0.0333333\n")
        src = [str(empty)]
    elif case == "output is input":
        out = bvh_sample("bvh_example.bvh")
    elif case == "amc for a bvh target":
        out = tmp_path / "out.amc"
    before = sorted(p.name for p in tmp_path.iterdir())
    code, _, err = run(capsys, "retarget", *src, "--to", target, "--out", str(out), *extra)
    assert code == 2 and err.count("\n") == 1 and err.startswith("error: ") and message in err, err
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written


def test_many_sources_into_an_out_dir_then_a_rerun_skips_them(capsys, tmp_path):
    db = tmp_path / "db"
    (db / "a").mkdir(parents=True)
    for f in ("07-walk.asf", "07_05-walk.amc"):
        (db / "a" / f).write_bytes(sample(f"cmu_07/{f}").read_bytes())
    (db / "walk.bvh").write_bytes(bvh_sample("cmu_12_01_walk.bvh").read_bytes())
    out = tmp_path / "out"
    argv = ["retarget", str(db), "--to", str(bvh_sample("bvh_test2.bvh")), "--out-dir", str(out), "--json"]
    code, text, err = run(capsys, *argv)
    assert code == 0, err
    lines = [json.loads(line) for line in text.splitlines()]
    assert sorted(line["status"] for line in lines) == ["done", "done"]
    assert (out / "a" / "07_05-walk.bvh").exists() and (out / "walk.bvh").exists()
    assert len(load_bvh(out / "walk.bvh")[1]) == 524
    code, text, _ = run(capsys, *argv)
    assert code == 0 and sorted(json.loads(line)["status"] for line in text.splitlines()) == ["skipped", "skipped"]


@pytest.mark.filterwarnings("ignore::ik_viewer.formats.bvh.PositionRuleWarning")
def test_root_motion_onto_a_ground_root_rig_and_the_summary_says_it(capsys, tmp_path):
    from samples import rig_sample

    target = rig_sample("bn1_walk_normal_001.bvh")
    source = str(rig_sample("gan_Joe_Walk-In-Circle.bvh"))
    out = tmp_path / "out.bvh"
    code, text, err = run(capsys, "retarget", source, "--to", str(target), "--out", str(out), "--json")
    assert code == 0, err
    report = json.loads(text)
    assert report["root_motion"] == "ground" and report["ground_root"] == "joint_Root"
    ground = load_bvh(out)[1].values[:, :3]  # joint_Root's rotation DOFs: it turns with the walk in a circle
    assert np.ptp(ground, axis=0).max() > 0.5
    code, text, err = run(capsys, "retarget", source, "--to", str(target), "--out", str(out), "--root-motion", "hips")
    assert code == 0, err
    assert "root motion on the pelvis (joint_Root at rest)" in text and "no joint limit broken" in text
    assert np.abs(load_bvh(out)[1].values[:, :6]).max() < 1e-9  # the ground root at rest
    code, _, err = run(capsys, "retarget", source, "--to", str(target), "--out", str(out), "--root-motion", "up")
    assert code == 2 and "--root-motion" in err


def test_limits_are_counted_and_held_only_with_limits(capsys, tmp_path):
    out = tmp_path / "out.amc"
    target = sample("cmu_11/11.asf")
    argv = ["retarget", *walk(), "--to", str(target), "--out", str(out), "--no-feet"]
    code, text, err = run(capsys, *argv, "--json")
    assert code == 0, err
    free = json.loads(text)
    assert free["limit_frames"] > 0 and free["limit_breaks"] and not free["limits_held"]
    skel = load_asf(target)
    rot = skel.rotation_mask()
    values = load_amc(out, skel).values[:, rot]
    assert (values > skel.upper_limits()[rot] + 1e-6).any() or (values < skel.lower_limits()[rot] - 1e-6).any()
    code, text, err = run(capsys, *argv, "--limits")
    assert code == 0, err
    assert f"joint limits broken in {free['limit_frames']} frames by {len(free['limit_breaks'])} bones, held" in text
    values = load_amc(out, skel).values[:, rot]
    assert (values <= skel.upper_limits()[rot] + 1e-4).all() and (values >= skel.lower_limits()[rot] - 1e-4).all()
