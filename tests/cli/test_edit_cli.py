"""``ik-viewer contacts``, ``clean-feet`` and ``edit``: their JSON and their bad-input errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli_run import run
from samples import humanoid

from ik_viewer import forward_kinematics, load_amc
from ik_viewer.resources import default_motion_path, default_skeleton_path, skate_motion_path

ASF, SKATE, WALK = str(default_skeleton_path()), str(skate_motion_path()), str(default_motion_path())


def test_contacts_json_uses_frame_numbers_as_written(capsys):
    code, out, _ = run(capsys, "contacts", ASF, SKATE, "--json")
    obj = json.loads(out)
    assert code == 0 and obj["fps"] == 120.0
    assert set(obj["points"]) == {"lfoot", "rfoot", "ltoes", "rtoes"}
    first, last = obj["points"]["ltoes"][0]
    assert 1 <= first <= last <= 360  # the bundled clip numbers its frames from 1


def test_clean_feet_json_and_output(capsys, tmp_path):
    out_amc = tmp_path / "clean.amc"
    code, out, _ = run(capsys, "clean-feet", ASF, SKATE, "--out", str(out_amc), "--json")
    obj = json.loads(out)
    assert code == 0
    for key in ("frames", "fps", "contacts", "slide_before_mm", "slide_after_mm", "max_drift_mm", "changed_frames"):
        assert key in obj
    assert obj["frames"] == 360 and obj["slide_after_mm"] < 0.1 * obj["slide_before_mm"]
    assert len(load_amc(out_amc, humanoid())) == 360


def test_clean_feet_many_files_one_line_each_with_a_pool(capsys, tmp_path):
    code, out, _ = run(capsys, "clean-feet", ASF, SKATE, WALK, "--out-dir", str(tmp_path), "--jobs", "2", "--json")
    lines = [json.loads(line) for line in out.splitlines()]  # the manifest's lines, in the order files finish
    assert code == 0 and sorted(line["input"] for line in lines) == [SKATE, WALK]
    assert {line["status"] for line in lines} == {"done"} and lines[0]["report"]["motion"] == lines[0]["input"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["humanoid_skate.amc", "humanoid_walk.amc", "manifest.jsonl"]


def test_edit_meets_the_target_and_changes_nothing_outside_the_window(capsys, tmp_path):
    skel = humanoid()
    motion = load_amc(SKATE, skel)
    i = motion.index_of_frame(200)
    target = forward_kinematics(skel, motion[i])[skel.index("lfingers")] + np.array([1.0, 1.0, 0.5])
    out_amc = tmp_path / "key.amc"
    code, out, _ = run(
        capsys, "edit", ASF, SKATE, "--frame", "200", "--target", "lfingers", *map(str, target),
        "--start", "lowerback", "--window", "20", "10", "--out", str(out_amc), "--json",
    )  # fmt: skip
    obj = json.loads(out)
    assert code == 0 and obj["converged"] and obj["changed"] == [181, 209]
    edited = load_amc(out_amc, skel)
    p = forward_kinematics(skel, edited[i])[skel.index("lfingers")]
    assert np.linalg.norm(p - target) < 1e-3 + 1e-6
    outside = (edited.frame_numbers < 181) | (edited.frame_numbers > 209)
    np.testing.assert_allclose(edited.values[outside], motion.values[outside], rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["edit", ASF, SKATE, "--frame", "9999", "--target", "rfingers", "0", "0", "0", "--out", "x.amc"], "no frame"),
        (
            ["edit", ASF, SKATE, "--frame", "5", "--target", "rfingers", "0", "0", "0", "--window", "-1", "3"]
            + ["--out", "x.amc"],
            "window",
        ),
        (["edit", ASF, SKATE, "--frame", "5", "--target", "nosuch", "0", "0", "0", "--out", "x.amc"], "unknown bone"),
        (["contacts", ASF, SKATE, "--points", "ltoes,nosuch"], "unknown bone"),
        (["clean-feet", ASF, SKATE], "--out"),
        (["clean-feet", ASF, SKATE, WALK, "--out", "x.amc"], "--out-dir"),
        (["contacts", ASF, SKATE, "--speed", "0"], "speed"),
    ],
)
def test_bad_input_is_one_error_line_and_status_2(capsys, tmp_path, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert err.startswith("error: ") and message in err and err.count("\n") == 1


def test_a_motion_with_no_frames_is_an_error(capsys, tmp_path):
    empty = tmp_path / "empty.amc"
    empty.write_text(":FULLY-SPECIFIED\n:DEGREES\n")
    code, _, err = run(capsys, "contacts", ASF, str(empty), "--json")
    assert code == 2 and err.startswith(f"error: {empty}:") and "no frames" in err


def test_no_planted_span_is_not_an_error(capsys, tmp_path):
    out_amc = tmp_path / "same.amc"
    # The skating feet slide at 0.13 m/s: slower than 1e-9 m/s, nothing is planted.
    code, out, _ = run(capsys, "clean-feet", ASF, SKATE, "--speed", "1e-9", "--out", str(out_amc), "--json")
    obj = json.loads(out)
    assert code == 0 and obj["spans"] == 0 and obj["changed_frames"] == 0
    np.testing.assert_allclose(load_amc(out_amc, humanoid()).values, load_amc(SKATE, humanoid()).values, atol=1e-9)
