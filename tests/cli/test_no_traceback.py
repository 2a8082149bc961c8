"""No traceback from any input: a BVH file without frames, argparse mistakes, an oversized
``--size``, and broken or stale edits files beside a motion (they never block it).

Every command line error is exactly one ``error: ...`` line and status 2.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from cli_run import fails_once as one_error
from cli_run import run, run_process
from samples import ROOT6, ZXY, bvh_chain, bvh_text

from ik_viewer import ParseError, load_amc, load_asf
from ik_viewer.cli import SUBCOMMANDS, fk_json
from ik_viewer.edit import MotionEdit, edits_path
from ik_viewer.errors import IKViewerError
from ik_viewer.formats.inputs import load_inputs
from ik_viewer.resources import default_skeleton_path, skate_motion_path

ARM = bvh_chain(("Hips", "0 0 0", ROOT6), ("Arm", "0 2 0", ZXY), ("Hand", "1 0 0", ZXY), end="0.5 0 0")


# ---- a BVH file with Frames: 0 ---------------------------------------------------------


@pytest.fixture
def zero_frames(tmp_path: Path) -> Path:
    path = tmp_path / "still.bvh"
    path.write_text(bvh_text(ARM, []))
    return path


def test_load_inputs_gives_a_zero_frame_bvh_as_its_skeleton_alone(zero_frames: Path) -> None:
    inputs = load_inputs(str(zero_frames), None)
    assert inputs.motion is None and inputs.motion_path == str(zero_frames) and inputs.is_bvh
    assert inputs.warning == f"{zero_frames}: the motion has no frames (Frames: 0); using the rest pose"
    assert [b.name for b in inputs.skeleton.bones if not b.helper] == ["Hips", "Arm", "Hand"]
    with pytest.raises(IKViewerError, match=r"still\.bvh: the motion has no frames \(Frames: 0\)"):
        inputs.require_motion()
    with_frames = tmp_path_bvh(zero_frames.parent, ["0 0 0 0 0 0 0 0 0 0 0 0"])
    assert load_inputs(str(with_frames), None).warning is None
    with pytest.raises(IKViewerError, match="a motion .AMC. file is needed"):
        load_inputs(None, None).require_motion()


def tmp_path_bvh(folder: Path, frames: list[str]) -> Path:
    path = folder / "moving.bvh"
    path.write_text(bvh_text(ARM, frames))
    return path


def test_fk_of_a_zero_frame_bvh_is_the_rest_pose_with_a_warning(capsys, zero_frames: Path) -> None:  # type: ignore[no-untyped-def]
    code, out, err = run(capsys, "fk", str(zero_frames), "--json")
    assert code == 0 and err.splitlines() == [
        f"warning: {zero_frames}: the motion has no frames (Frames: 0); using the rest pose"
    ]
    skel = load_inputs(str(zero_frames), None).skeleton
    assert json.loads(out) == json.loads(json.dumps(fk_json(skel, skel.rest_pose(), None)))
    assert json.loads(out)["bones"]["Hand"]["end"] == [1.5, 2.0, 0.0]
    assert one_error(capsys, "fk", str(zero_frames), "--frame", "1") == "error: --frame needs a motion (AMC) file"


def test_solve_from_a_zero_frame_bvh_starts_at_the_rest_pose(capsys, zero_frames: Path) -> None:  # type: ignore[no-untyped-def]
    code, out, err = run(capsys, "solve", str(zero_frames), "--target", "Hand", "0", "2.5", "0", "--json")
    lines = err.splitlines()
    assert code == 0 and len(lines) == 1 and lines[0].startswith("warning: ") and "Frames: 0" in lines[0]
    result = json.loads(out)
    assert result["converged"] and result["iterations"] > 0
    code, text, _ = run(capsys, "solve", str(zero_frames), "--target", "Hand", "0", "2.5", "0")
    assert code == 0 and f"(from {np.hypot(1.5, 0.5):.6g})" in text  # the rest pose's Hand ends at (1.5, 2, 0)


@pytest.mark.parametrize(
    "command",
    [
        ["edit", "--frame", "1", "--target", "Hand", "0", "0", "0", "--out", "OUT.bvh"],
        ["clean-feet", "--out", "OUT.bvh"],
        ["contacts"],
    ],
)
def test_the_edit_commands_refuse_a_zero_frame_bvh_in_one_line(capsys, zero_frames: Path, command) -> None:  # type: ignore[no-untyped-def]
    out = zero_frames.parent / "out.bvh"
    argv = [command[0], str(zero_frames), *(str(out) if a == "OUT.bvh" else a for a in command[1:])]
    line = one_error(capsys, *argv)
    assert line == f"error: {zero_frames}: the motion has no frames (Frames: 0)"
    assert not out.exists()


# ---- argparse ----------------------------------------------------------------------------


REQUIRED = {  # each subcommand's required arguments, so that only the unknown option is wrong
    "render": ["--out", "x.png"],
    "convert": ["a.bvh", "--out", "b.bvh"],
    "contacts": ["a.asf"],
    "clean-feet": ["a.asf", "b.amc"],
    "edit": ["a.asf", "--frame", "1", "--target", "x", "0", "0", "0", "--out", "c.amc"],
    "retarget": ["a.bvh", "--to", "b.bvh", "--out", "c.bvh"],
}


@pytest.mark.parametrize("command", SUBCOMMANDS)
def test_an_unknown_option_is_one_error_line_for_every_subcommand(capsys, command: str) -> None:  # type: ignore[no-untyped-def]
    line = one_error(capsys, command, *REQUIRED.get(command, []), "--no-such-option")
    assert line == f"error: unrecognized arguments: --no-such-option (see ik-viewer {command} --help)"
    line = one_error(capsys, command, "--help-me")
    assert line.startswith("error: ") and line.endswith(f"(see ik-viewer {command} --help)")


def test_argparse_mistakes_are_one_error_line(capsys) -> None:  # type: ignore[no-untyped-def]
    assert one_error(capsys, "fk", "--frame", "1.5") == (
        "error: argument --frame: invalid int value: '1.5' (see ik-viewer fk --help)"
    )
    assert "required: --out" in one_error(capsys, "render")
    assert "expected one argument" in one_error(capsys, "solve", "--frame")
    assert "invalid choice" in one_error(capsys, "convert", "a.bvh", "--out", "b.bvh", "--names", "nope")
    assert "unrecognized arguments: --bogus" in one_error(capsys, "--bogus")  # the default command, view


def test_argparse_mistakes_exit_2_without_usage_in_a_real_process() -> None:
    r = run_process("fk", "--frame", "1.5")
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.splitlines() == ["error: argument --frame: invalid int value: '1.5' (see ik-viewer fk --help)"]
    r = run_process("fk", "--help")
    assert r.returncode == 0 and r.stdout.startswith("usage: ik-viewer fk")  # help is still help


@pytest.mark.parametrize("size", ["20000x20000", "16385x10", "10x16385", "0x10", "axb"])
@pytest.mark.parametrize("command", ["render", "view"])
def test_a_size_out_of_range_is_one_error_line(capsys, command: str, size: str) -> None:  # type: ignore[no-untyped-def]
    line = one_error(capsys, command, "--size", size, *(["--out", "x.png"] if command == "render" else []))
    assert line.startswith("error: argument --size: expected ") and repr(size) in line


# ---- edits files beside a motion ---------------------------------------------------------

KEY = {"op": "key_pose", "frame": 100, "targets": {"lhand": [1.0, 2.0, 3.0]}, "window": [10, 10]}


def edits(*ops: object, **top: object) -> str:
    return json.dumps({"format": "ik-viewer-edits", "version": 1, "motion": "skate.amc", "ops": list(ops), **top})


def key(**fields: object) -> dict[str, object]:
    out = {**KEY, **fields}
    return {k: v for k, v in out.items() if v is not ...}


BROKEN = {
    "window of one": (edits(key(window=[30])), '"window" must be two frame counts'),
    "window of text": (edits(key(window="30")), '"window" must be two frame counts'),
    "window not whole": (edits(key(window=[1.5, 3])), '"window" must be a whole number'),
    "window negative": (edits(key(window=[-1, 3])), "window must be two whole numbers of frames >= 0"),
    "frame 1e999": (edits(key(frame=1e999)), '"frame" must be a whole number'),
    "frame 10**400": (edits(key(frame=10**400)), '"frame" is out of range'),
    "frame NaN": (edits(key(frame=float("nan"))), '"frame" must be a whole number'),
    "frame true": (edits(key(frame=True)), '"frame" must be a whole number'),
    "frame text": (edits(key(frame="100")), '"frame" must be a whole number'),
    "frame missing": (edits(key(frame=...)), '"frame" is missing'),
    "frame of another motion": (edits(key(frame=9999)), "no frame 9999 in the motion (frames 1..360)"),
    "targets a list": (edits(key(targets=[1, 2, 3])), '"targets" must be an object'),
    "targets empty": (edits(key(targets={})), '"targets" must be an object'),
    "target of two": (edits(key(targets={"lhand": [1, 2]})), "target of 'lhand' must be three numbers"),
    "target of text": (edits(key(targets={"lhand": ["1", 2, 3]})), "target of 'lhand' must be three numbers"),
    "target of lists": (edits(key(targets={"lhand": [[1], 2, 3]})), "target of 'lhand' must be three numbers"),
    "target huge": (edits(key(targets={"lhand": [10**400, 2, 3]})), "target of 'lhand' must be three numbers"),
    "target bone of another skeleton": (edits(key(targets={"Hand": [1, 2, 3]})), "bone 'Hand', which the skeleton"),
    "start a number": (edits(key(start=5)), '"start" must be a string or null'),
    "start of another skeleton": (edits(key(start="Spine")), "bone 'Spine', which the skeleton does not have"),
    "locked text": (edits(key(locked="rhumerus")), '"locked" must be an object'),
    "locked a list": (edits(key(locked=[])), '"locked" must be an object'),
    "locked dofs text": (edits(key(locked={"rhumerus": "rx"})), "the locked DOFs of 'rhumerus' must be a list"),
    "locked dof unknown": (edits(key(locked={"rhumerus": ["tx"]})), "bone 'rhumerus' has no dof 'tx'"),
    "falloff unknown": (edits(key(falloff="steep")), "falloff must be one of"),
    "falloff a number": (edits(key(falloff=3)), '"falloff" must be a string'),
    "points a number": (edits({"op": "clean_feet", "points": 5}), '"points" must be a list of bone names'),
    "points of another skeleton": (edits({"op": "clean_feet", "points": ["LeftFoot"]}), "bone 'LeftFoot'"),
    "root text": (edits({"op": "clean_feet", "root": "yes"}), '"root" must be true or false'),
    "blend negative": (edits({"op": "clean_feet", "blend": -1}), '"blend" must be >= 0'),
    "height a list": (edits({"op": "clean_feet", "height": [1]}), '"height" must be a number'),
    "up unknown": (edits({"op": "clean_feet", "up": "w"}), '"up" must be one of x, y, z'),
    "min_frames zero": (edits({"op": "clean_feet", "min_frames": 0}), '"min_frames" must be >= 1'),
    "an edit a string": (edits("key_pose"), "an edit must be an object"),
    "an unknown edit": (edits({"op": ["twist"]}), "unknown edit ['twist']"),
    "fps text": (edits(fps="fast"), '"fps" must be a number'),
    "fps zero": (edits(fps=0), "fps must be a number > 0"),
    "ops an object": (edits(ops={}), '"ops" must be a list'),
    "deep nesting": ("[" * 100_000 + "]" * 100_000, "JSON nested too deeply"),
    "deep nesting inside": (edits(key(targets={"lhand": json.loads("[" * 900 + "]" * 900)})), "three numbers"),
    "an integer of 5000 digits": (edits()[:-1] + ', "fps": 1' + "0" * 5000 + "}", "Exceeds the limit"),
    "not JSON": ('{"format": ', "not JSON"),
    "not UTF-8": ("\udcff", "not UTF-8"),
    "a list": ("[]", 'expected an object with "format"'),
}


@pytest.fixture(scope="module")
def skate() -> tuple:  # type: ignore[type-arg]
    skel = load_asf(default_skeleton_path())
    return skel, load_amc(skate_motion_path(), skel)


@pytest.mark.parametrize("case", BROKEN)
def test_a_broken_or_stale_edits_file_is_a_parse_error_naming_it(tmp_path: Path, skate, case: str) -> None:  # type: ignore[no-untyped-def]
    text, why = BROKEN[case]
    path = tmp_path / "skate.edits.json"
    path.write_bytes(text.encode("utf-8", "surrogateescape"))
    with pytest.raises(ParseError) as info:
        MotionEdit.load(path, *skate)
    assert str(info.value).startswith(f"{path}:") and why in str(info.value), str(info.value)
    assert len(str(info.value)) < 300  # deep or long values are cut in the message


def test_a_good_edits_file_still_loads(tmp_path: Path, skate) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "skate.edits.json"
    path.write_text(edits(key(start="lowerback", locked={"rhumerus": ["rx"]}), {"op": "clean_feet", "points": None}))
    edit = MotionEdit.load(path, *skate)
    assert [type(op).__name__ for op in edit.ops] == ["KeyPose", "CleanFeet"]
    assert (
        edit.ops[0].frame == 100 and edit.ops[0].window == (10, 10) and edit.ops[0].locked == (("rhumerus", ("rx",)),)
    )

    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())  # with a byte order mark, as every reader takes
    assert MotionEdit.load(path, *skate).ops == edit.ops


def test_edits_path_is_beside_the_motion(clip) -> None:  # type: ignore[no-untyped-def]
    assert edits_path(clip[1]) == clip[1].with_name("skate.edits.json")
