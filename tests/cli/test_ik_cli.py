"""``ik-viewer solve``: the JSON format, --out-amc read back by an independent FK,
exit statuses and error messages."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from cli_run import run
from independent_fk import end_points
from samples import sample

from ik_viewer import forward_kinematics, load_amc, load_asf
from ik_viewer.cli import main
from ik_viewer.resources import default_skeleton_path

DEMO_TARGET = [v / 0.2 for v in (-0.0692501, 3.85358, -1.63441)]


def test_json_format_and_out_amc(capsys, tmp_path):
    asf = sample("cmu_07/07-walk.asf")
    amc = sample("cmu_07/07_05-walk.amc")
    skel = load_asf(asf)
    start = load_amc(amc, skel)
    frame = int(start.frame_numbers[3])
    p = forward_kinematics(skel, start[3])
    hand = p[skel.index("lhand")] + (2.0, 3.0, -1.0)
    foot = p[skel.index("rfoot")]
    out_amc = tmp_path / "solved.amc"
    code, out, err = run(
        capsys,
        "solve", asf, "--amc", amc, "--frame", frame,
        "--target", "LHAND", *hand,
        "--target", "rfoot", *foot,
        "--lock", "lhumerus:rx", "--lock", "rfemur",
        "--epsilon", "1e-4", "--json", "--out-amc", out_amc,
    )  # fmt: skip
    assert code == 0 and err == ""
    data = json.loads(out)
    assert list(data) == ["converged", "iterations", "error", "reason", "effectors", "pose"]
    assert data["converged"] is True and data["reason"] == "converged"
    assert isinstance(data["iterations"], int) and data["iterations"] > 0
    assert isinstance(data["error"], float) and data["error"] < 1e-4
    assert list(data["effectors"]) == ["lhand", "rfoot"]  # names as the skeleton writes them
    for name, target in (("lhand", hand), ("rfoot", foot)):
        eff = data["effectors"][name]
        assert eff["target"] == pytest.approx(list(target))
        assert math.dist(eff["position"], target) < 1e-4
    pose = data["pose"]
    assert set(pose) == {b.name for b in skel.bones if b.dofs}
    assert set(pose["root"]) == {"tx", "ty", "tz", "rx", "ry", "rz"}
    assert set(pose["lradius"]) == {"rx"}
    # degrees; locked DOFs unchanged from the frame
    frame_deg = skel.pose_to_dict(start[3])
    assert pose["lhumerus"]["rx"] == pytest.approx(frame_deg["lhumerus"]["rx"], abs=1e-9)
    assert pose["rfemur"] == pytest.approx(frame_deg["rfemur"], abs=1e-9)
    assert pose["root"]["tx"] == pytest.approx(frame_deg["root"]["tx"], abs=1e-9)  # no root translation
    # the written AMC, read back, through an independent FK
    motion = load_amc(out_amc, skel)
    assert len(motion) == 1
    ends = end_points(skel, motion[0].values)
    assert math.dist(ends["lhand"], hand) < 1e-4
    assert math.dist(ends["rfoot"], foot) < 1e-4
    back = skel.pose_to_dict(motion[0])  # same values as the JSON
    assert set(back) == set(pose)
    for bone, dofs in pose.items():
        assert back[bone] == pytest.approx(dofs, abs=1e-9)


def test_original_demo_from_the_command_line(capsys):
    code, out, _ = run(
        capsys,
        "solve", sample("nctu_hw3/skeleton.asf"), "--amc", sample("nctu_hw3/IK.amc"),
        "--target", "rfingers", *DEMO_TARGET, "--start", "lowerback",
        "--method", "pinv", "--step", "0.1", "--epsilon", "0.005", "--max-iterations", "1000",
        "--no-limits", "--json",
    )  # fmt: skip
    data = json.loads(out)
    assert code == 0 and data["converged"] and abs(data["iterations"] - 71) <= 2


def test_unconverged_still_exits_zero_and_human_summary(capsys):
    skel = load_asf(default_skeleton_path())
    far = forward_kinematics(skel, skel.rest_pose())[skel.index("lhand")] + (500.0, 0, 0)
    code, out, _ = run(capsys, "solve", "--target", "lhand", *far, "--start", "lclavicle")
    assert code == 0
    assert out.startswith("did not converge (stalled) after ")
    assert "lhand: target (" in out and "distance" in out
    code, out, _ = run(capsys, "solve", "--target", "lhand", *far, "--start", "lclavicle", "--json")
    data = json.loads(out)
    assert data["converged"] is False and data["reason"] == "stalled"
    assert data["error"] > 400


def test_human_summary_when_converged(capsys):
    skel = load_asf(default_skeleton_path())
    t = forward_kinematics(skel, skel.rest_pose())[skel.index("rhand")] + (1.0, -1.0, 1.0)
    code, out, _ = run(capsys, "solve", "--target", "rhand", *t)
    assert code == 0 and out.startswith("converged (converged) after ")
    assert "method dls" in out


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--target", "nose", "1", "2", "3"], "unknown bone 'nose'; valid bones: root"),
        (["--target", "lhand", "1", "two", "3"], "--target lhand: Y must be a number, got 'two'"),
        (["--target", "lhand", "1", "inf", "3"], "target of 'lhand' must be finite"),
        (["--target", "lhand", "1", "nan", "3"], "target of 'lhand' must be finite"),
        (["--target", "lhand", "1", "2", "3", "--target", "lhand", "1", "2", "3"], "has two targets"),
        (["--target", "lhand", "1", "2", "3", "--target", "LHAND", "1", "2", "3"], "only one target"),
        (["--target", "lhand", "1", "2", "3", "--lock", "lhumerus:rq"], "has no dof 'rq'"),
        (["--target", "lhand", "1", "2", "3", "--lock", "lhipjoint"], "has no DOFs"),
        (["--target", "lhand", "1", "2", "3", "--lock", "nose:rx"], "unknown bone 'nose'"),
        (["--target", "lhand", "1", "2", "3", "--start", "rfemur"], "valid start bones: lhand, lwrist"),
        (["--target", "lhand", "1", "2", "3", "--step", "1.5"], "step must be in (0, 1], got 1.5"),
        (["--target", "lhand", "1", "2", "3", "--epsilon", "0"], "epsilon must be > 0"),
        (["--target", "lhand", "1", "2", "3", "--max-iterations", "0"], "max_iterations must be"),
        (["--target", "lhand", "1", "2", "3", "--damping", "-1"], "damping must be >= 0"),
        (["--target", "lhand", "1", "2", "3", "--frame", "2"], "--frame needs a motion"),
    ],
)
def test_bad_input_exits_2_with_a_message(capsys, extra, message):
    code, out, err = run(capsys, "solve", *extra)
    assert code == 2 and out == ""
    assert err.startswith("error: ") and message in err


def test_missing_frame_and_bad_output_path(capsys, tmp_path):
    asf, amc = sample("nctu_hw3/skeleton.asf"), sample("nctu_hw3/IK.amc")
    code, _, err = run(capsys, "solve", asf, "--amc", amc, "--frame", "99", "--target", "head", 1, 2, 3)
    assert code == 2 and "no frame 99" in err
    bad = tmp_path / "missing" / "out.amc"
    code, _, err = run(capsys, "solve", asf, "--target", "head", 1, 2, 3, "--out-amc", bad)
    assert code == 2 and err.startswith("error: cannot write")


def test_out_amc_round_trips_exactly(capsys, tmp_path):
    out_amc = tmp_path / "o.amc"
    skel = load_asf(default_skeleton_path())
    t = forward_kinematics(skel, skel.rest_pose())[skel.index("lfoot")] + (1.0, 2.0, 1.0)
    code, out, _ = run(capsys, "solve", "--target", "lfoot", *t, "--json", "--out-amc", out_amc)
    assert code == 0
    data = json.loads(out)
    back = load_amc(out_amc, skel)[0]
    np.testing.assert_allclose(
        forward_kinematics(skel, back)[skel.index("lfoot")], data["effectors"]["lfoot"]["position"], atol=1e-12
    )


def test_repeated_locks_merge_and_a_whole_bone_lock_wins():
    from ik_viewer.formats.start import parse_lock, resolve_locks

    skel = load_asf(default_skeleton_path())
    every = {name: set(skel.bone(name).dofs) for name in ("rfemur", "lwrist")}
    raw = [("lhumerus", ("rx",)), ("LHUMERUS", ("rz",)), ("rfemur", ()), ("rfemur", ("rx",)), ("lwrist", ())]
    assert resolve_locks(skel, raw) == {"lhumerus": {"rx", "rz"}, **every}
    assert resolve_locks(skel, [("rfemur", ("rx",)), ("rfemur", ())]) == {"rfemur": every["rfemur"]}
    assert len(every["rfemur"]) > 1  # so a whole-bone lock is more than the partial one
    # solve_ik's own convention (an empty set locks the whole bone) means the same.
    assert resolve_locks(skel, {"rfemur": set(), "lhumerus": {"rx"}}) == {"lhumerus": {"rx"}, "rfemur": every["rfemur"]}
    assert parse_lock("rfemur") == ("rfemur", ())
    assert parse_lock("lhumerus:RX, rz") == ("lhumerus", ("rx", "rz"))


def test_locks_given_twice_hold_in_the_solve(capsys):
    skel = load_asf(default_skeleton_path())
    rest = skel.rest_pose()
    t = forward_kinematics(skel, rest)[skel.index("lhand")] + (3.0, -2.0, 1.0)
    locks = ["--lock", "lhumerus", "--lock", "LHUMERUS:rx", "--lock", "lradius:rx"]
    code, out, _ = run(capsys, "solve", "--target", "lhand", *t, *locks, "--json")
    assert code == 0
    pose = json.loads(out)["pose"]
    rest_deg = skel.pose_to_dict(rest)
    assert pose["lhumerus"] == pytest.approx(rest_deg["lhumerus"], abs=1e-12)
    assert pose["lradius"] == pytest.approx(rest_deg["lradius"], abs=1e-12)


def test_unset_solver_options_keep_the_iksettings_defaults():
    from dataclasses import replace

    from ik_viewer import IKSettings
    from ik_viewer.cli import UsageError, build_parser
    from ik_viewer.cli.solve import settings_from_args
    from ik_viewer.ik import METHODS

    def settings(*extra: str) -> IKSettings:
        return settings_from_args(build_parser().parse_args(["solve", "--target", "lhand", "1", "2", "3", *extra]))

    assert settings() == IKSettings()
    assert settings("--method", "pinv", "--no-limits", "--step", "0.5") == replace(
        IKSettings(), method="pinv", limits=False, step=0.5
    )
    assert [settings("--method", m).method for m in METHODS] == list(METHODS)
    with pytest.raises(UsageError):
        settings("--method", "newton")  # argparse's choices are METHODS


def test_a_method_outside_the_list_is_a_usage_error(capsys):
    code = main(["solve", "--target", "lhand", "1", "2", "3", "--method", "newton"])
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and err.startswith("error: argument --method: ")
    assert code == 2 and "invalid choice: 'newton' (choose from" in err and "'pinv', 'dls', 'sdls'" in err
