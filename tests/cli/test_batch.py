"""The batch runner (``cli/batch/``) on this machine: ``--out-dir`` of ``clean-feet``, ``convert`` and
``edit`` over files and folders, the manifest, resuming, failures, progress and Ctrl-C."""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_run import run
from samples import REPO, bvh_sample, character_sample, sample

from ik_viewer import load_amc, load_asf, load_bvh
from ik_viewer.cli import clean_feet as clean_feet_cli
from ik_viewer.cli.batch import executors, progress
from ik_viewer.formats.gltf import load_gltf


def database(root: Path) -> Path:
    """A small motion database: CMU-style folders (an .asf beside its .amc), a folder of BVH files."""
    db = root / "db"
    for folder, files in {
        "cmu_07": ["07-walk.asf", "07_05-walk.amc"],
        "crlf_walk": ["walk.asf", "walk_01.amc"],
        "nctu_hw3": ["skeleton.asf", "IK.amc", "../nctu_hw2/running.amc"],  # one .asf beside two
    }.items():
        (db / "acclaim" / folder).mkdir(parents=True)
        for name in files:
            shutil.copy(sample(f"{folder}/{name}"), db / "acclaim" / folder / Path(name).name)
    (db / "bvh").mkdir()
    shutil.copy(bvh_sample("bvh_example.bvh"), db / "bvh" / "example.bvh")
    return db


MOTIONS = [
    "acclaim/cmu_07/07_05-walk.amc",
    "acclaim/crlf_walk/walk_01.amc",
    "acclaim/nctu_hw3/IK.amc",
    "acclaim/nctu_hw3/running.amc",
    "bvh/example.bvh",
]


def manifest(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]


def file_lines(lines: list[dict]) -> list[dict]:
    return [line for line in lines if "input" in line]


def motions_under(out: Path) -> list[str]:
    return sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.suffix in (".amc", ".bvh", ".asf"))


def stamps(out: Path) -> dict[str, tuple[int, int]]:
    return {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in out.rglob("*.*") if p.name != "manifest.jsonl"}


# ---- one run: inputs, outputs, the manifest --------------------------------------------------------------


def test_a_folder_is_walked_mirrored_and_each_file_cleaned_as_alone(capsys, tmp_path):
    db, out = database(tmp_path), tmp_path / "out"
    code, stdout, err = run(capsys, "clean-feet", db, "--out-dir", out, "--jobs", "2", "--json")
    assert code == 0, err
    assert motions_under(out) == MOTIONS  # the folders mirrored, the .asf files not walked as motions
    lines = [json.loads(line) for line in stdout.splitlines()]
    assert lines == file_lines(manifest(out))  # --json prints the manifest's file lines
    assert sorted(line["input"] for line in lines) == [str(db / m) for m in MOTIONS]
    by_input = {Path(line["input"]).name: line for line in lines}
    assert by_input["07_05-walk.amc"]["skeleton"] == str(db / "acclaim/cmu_07/07-walk.asf")  # the .asf beside it
    assert by_input["example.bvh"]["skeleton"] is None
    for line in lines:
        assert line["status"] == "done" and line["seconds"] > 0 and line["report"]["frames"] > 0
        assert line["output"] == str(out / Path(line["input"]).relative_to(db))
    # each output is what the one-file command writes
    one = tmp_path / "one.amc"
    nctu = db / "acclaim/nctu_hw3"
    code, _, _ = run(capsys, "clean-feet", nctu / "skeleton.asf", nctu / "running.amc", "--out", one)
    assert code == 0 and one.read_bytes() == (out / "acclaim/nctu_hw3/running.amc").read_bytes()
    assert "clean-feet: 5 files: 5 done, 0 skipped, 0 failed" in err


def test_glob_chooses_the_files_and_a_named_skeleton_is_every_amcs(capsys, tmp_path):
    db, out = database(tmp_path), tmp_path / "out"
    named = tmp_path / "07.asf"
    (db / "acclaim/cmu_07/07-walk.asf").rename(named)
    code, _, err = run(capsys, "clean-feet", named, db / "acclaim/cmu_07", "--glob", "*WALK.amc", "--out-dir", out)
    assert code == 0, err
    assert motions_under(out) == ["07_05-walk.amc"]
    assert file_lines(manifest(out))[0]["skeleton"] == str(named)


def test_an_amc_without_a_skeleton_beside_it_fails_alone(capsys, tmp_path):
    db, out = database(tmp_path), tmp_path / "out"
    (db / "acclaim/crlf_walk/walk.asf").unlink()
    code, _, err = run(capsys, "clean-feet", db, "--out-dir", out)
    errors = [line for line in err.splitlines() if line.startswith("error: ")]
    assert code == 1 and len(errors) == 1 and "walk_01.amc: no .asf beside it; name the skeleton" in errors[0]
    assert "clean-feet: 5 files: 4 done, 0 skipped, 1 failed" in err
    assert "acclaim/crlf_walk/walk_01.amc" not in motions_under(out)


def test_a_failing_file_is_reported_and_the_others_finish(capsys, tmp_path):
    db, out = database(tmp_path), tmp_path / "out"
    bad = db / "acclaim/crlf_walk/walk_02.amc"
    bad.write_text(":FULLY-SPECIFIED\n:DEGREES\n1\nroot 0 0 0 0 0 0\nlfemur nonsense\n")
    code, _, err = run(capsys, "clean-feet", db, "--out-dir", out, "--jobs", "2")
    assert code == 1 and "Traceback" not in err
    lines = file_lines(manifest(out))
    assert len(lines) == 6  # every file has its line
    (failed,) = [line for line in lines if line["status"] == "error"]
    assert failed["input"] == str(bad) and failed["error"].startswith(f"{bad}:5: ") and "report" not in failed
    assert [line for line in err.splitlines() if line.startswith("error: ")] == [f"error: {failed['error']}"]
    assert motions_under(out) == MOTIONS and "1 failed" in err
    assert not [p for p in out.rglob(".*")]  # no temporary file left


def test_nothing_is_written_when_an_output_would_be_an_input(capsys, tmp_path):
    db = database(tmp_path)
    before = sorted(p.name for p in db.rglob("*"))
    code, _, err = run(capsys, "clean-feet", db / "acclaim/cmu_07", "--out-dir", db / "acclaim/cmu_07")
    assert code == 2 and "is the input" in err and err.count("\n") == 1
    assert sorted(p.name for p in db.rglob("*")) == before


def test_no_motion_found_and_bad_options_are_one_error_line(capsys, tmp_path):
    (tmp_path / "empty").mkdir()
    for argv, message in [
        (["clean-feet", tmp_path / "empty", "--out-dir", tmp_path / "o"], "no motion files in"),
        (["clean-feet", tmp_path / "empty", "--out-dir", tmp_path / "o", "--jobs", "0"], "--jobs must be >= 1"),
        (["clean-feet", tmp_path / "a.asf", tmp_path / "b.asf", "--out-dir", tmp_path / "o"], "two skeletons"),
        (["convert", tmp_path / "x.bvh", "--out-dir", tmp_path / "o", "--amc", "y.amc"], "--amc is for one file"),
        (["convert", tmp_path / "x.bvh", "--out", tmp_path / "y.bvh", "--to", "asf"], "--to goes with --out-dir"),
        (["clean-feet", tmp_path / "x.bvh", "--out", tmp_path / "y.bvh", "--force"], "--force go with --out-dir"),
        (["edit", tmp_path / "x.bvh", "--frame", "1", "--target", "Hips", "0", "0", "0", "--glob", "*.bvh"], "--glob"),
    ]:
        code, out, err = run(capsys, *argv)
        assert code == 2 and out == "" and err.startswith("error: ") and message in err and err.count("\n") == 1


def test_the_out_dir_inside_an_input_folder_is_not_walked(capsys, tmp_path):
    db = database(tmp_path)
    out = db / "cleaned"
    assert run(capsys, "clean-feet", db, "--out-dir", out)[0] == 0
    code, _, err = run(capsys, "clean-feet", db, "--out-dir", out)  # again: its own outputs are not inputs
    assert code == 0 and "5 files: 0 done, 5 skipped" in err


# ---- resuming ------------------------------------------------------------------------------------------


def test_a_second_run_skips_every_finished_file_without_rewriting_it(capsys, tmp_path, monkeypatch):
    db, out = database(tmp_path), tmp_path / "out"
    assert run(capsys, "clean-feet", db, "--out-dir", out)[0] == 0
    before = stamps(out)
    handed: list[int] = []  # tasks handed to any executor in the second run: none
    for executor in ("run_here", "run_pool", "run_dask"):
        monkeypatch.setattr(executors, executor, lambda job, tasks, *a, **k: handed.append(len(tasks)))
    code, stdout, err = run(capsys, "clean-feet", db, "--out-dir", out, "--json")
    assert code == 0 and stamps(out) == before and handed == []
    lines = [json.loads(line) for line in stdout.splitlines()]
    assert len(lines) == 5 and {line["status"] for line in lines} == {"skipped"}
    assert all(line["report"]["frames"] > 0 for line in lines)  # the report of the run that made it
    runs = [line for line in manifest(out) if "run" in line]
    assert len(runs) == 2 and runs[1]["to_do"] == 0 and runs[0]["settings"] == runs[1]["settings"]
    assert "5 files: 0 done, 5 skipped, 0 failed" in err


def test_force_a_newer_input_or_other_settings_redo_files(capsys, tmp_path):
    db, out = database(tmp_path), tmp_path / "out"
    assert run(capsys, "clean-feet", db, "--out-dir", out)[0] == 0

    def older_than(source: Path, *outputs: str) -> None:
        old = source.stat().st_mtime_ns - 10**10
        for rel in outputs:
            os.utime(out / rel, ns=(old, old))

    older_than(db / "acclaim/cmu_07/07_05-walk.amc", "acclaim/cmu_07/07_05-walk.amc")  # an input newer than its output
    code, _, err = run(capsys, "clean-feet", db, "--out-dir", out, "--json")
    assert code == 0 and "1 done, 4 skipped" in err
    older_than(db / "acclaim/nctu_hw3/skeleton.asf", "acclaim/nctu_hw3/IK.amc", "acclaim/nctu_hw3/running.amc")
    assert "2 done, 3 skipped" in run(capsys, "clean-feet", db, "--out-dir", out)[2]  # a skeleton newer than both
    assert "5 done, 0 skipped" in run(capsys, "clean-feet", db, "--out-dir", out, "--blend", "0.2")[2]
    assert "0 done, 5 skipped" in run(capsys, "clean-feet", db, "--out-dir", out, "--blend", "0.2")[2]
    assert "5 done, 0 skipped" in run(capsys, "clean-feet", db, "--out-dir", out, "--blend", "0.2", "--force")[2]
    (out / "bvh/example.bvh").unlink()  # an output gone
    assert "1 done, 4 skipped" in run(capsys, "clean-feet", db, "--out-dir", out, "--blend", "0.2")[2]


def test_a_failed_file_is_tried_again_and_a_torn_manifest_line_is_ignored(capsys, tmp_path):
    db, out = database(tmp_path), tmp_path / "out"
    (db / "acclaim/crlf_walk/walk.asf").rename(tmp_path / "walk.asf")
    assert run(capsys, "clean-feet", db, "--out-dir", out)[0] == 1
    with open(out / "manifest.jsonl", "a") as f:
        f.write('{"input": "cut short by a kill')
    (tmp_path / "walk.asf").rename(db / "acclaim/crlf_walk/walk.asf")
    code, _, err = run(capsys, "clean-feet", db, "--out-dir", out)
    assert code == 0 and "1 done, 4 skipped" in err
    text = (out / "manifest.jsonl").read_text()
    assert '{"input": "cut short by a kill\n{"run": "clean-feet"' in text  # the next run starts a line of its own


# ---- the other commands ----------------------------------------------------------------------------------


def test_convert_a_folder_to_bvh_and_to_asf_amc_as_one_file_would(capsys, tmp_path):
    db, out = database(tmp_path), tmp_path / "bvh_out"
    code, _, err = run(capsys, "convert", db, "--out-dir", out, "--order", "ZXY", "--jobs", "2")
    assert code == 0, err
    assert motions_under(out) == [m.rsplit(".", 1)[0] + ".bvh" for m in MOTIONS]
    one = tmp_path / "one.bvh"
    cmu = db / "acclaim/cmu_07"
    assert run(capsys, "convert", cmu / "07-walk.asf", cmu / "07_05-walk.amc", "--out", one, "--order", "ZXY")[0] == 0
    assert one.read_bytes() == (out / "acclaim/cmu_07/07_05-walk.bvh").read_bytes()
    assert len(load_bvh(out / "bvh/example.bvh")[1]) == 75
    lines = file_lines(manifest(out))
    assert {line["status"] for line in lines} == {"done"} and lines[0]["report"]["written"] == [lines[0]["output"]]
    # BVH to ASF/AMC: both files each; an AMC input cannot go to ASF/AMC and fails alone
    acclaim = tmp_path / "asf_out"
    code, _, err = run(capsys, "convert", db, "--out-dir", acclaim, "--to", "asf")
    assert code == 1 and "4 failed" in err and "already ASF/AMC" in err
    assert motions_under(acclaim) == ["bvh/example.amc", "bvh/example.asf"]
    skel = load_asf(acclaim / "bvh/example.asf")
    assert len(load_amc(acclaim / "bvh/example.amc", skel)) == 75
    (line,) = [line for line in file_lines(manifest(acclaim)) if line["status"] == "done"]
    assert line["outputs"] == [str(acclaim / "bvh/example.asf"), str(acclaim / "bvh/example.amc")]


def test_edit_keys_every_motion_of_a_folder(capsys, tmp_path):
    db, out = database(tmp_path), tmp_path / "out"
    folder = db / "acclaim/cmu_07"
    shutil.copy(folder / "07_05-walk.amc", folder / "07_06-walk.amc")
    argv = ["edit", folder, "--frame", "10", "--target", "lfingers", "0", "20", "0", "--window", "5", "5"]
    code, stdout, err = run(capsys, *argv, "--out-dir", out, "--json")
    assert code == 0, err
    lines = [json.loads(line) for line in stdout.splitlines()]
    assert sorted(Path(line["output"]).name for line in lines) == ["07_05-walk.amc", "07_06-walk.amc"]
    assert [line["report"]["changed"] for line in lines] == [[6, 14]] * 2  # frame 10, faded over 5 and 5
    one = tmp_path / "one.amc"
    assert run(capsys, "edit", folder / "07-walk.asf", folder / "07_05-walk.amc", *argv[2:], "--out", one)[0] == 0
    assert one.read_bytes() == (out / "07_05-walk.amc").read_bytes()
    assert "0 done, 2 skipped" in run(capsys, *argv, "--out-dir", out)[2]
    assert "2 done, 0 skipped" in run(capsys, *argv[:-2], "4", "5", "--out-dir", out)[2]  # another window


# ---- progress and Ctrl-C -------------------------------------------------------------------------------


def test_progress_off_a_terminal_is_a_line_per_tenth_and_on_one_a_bar(monkeypatch):
    stream = io.StringIO()
    p = progress.Progress("clean-feet", total=20, total_bytes=2000, stream=stream, tty=False)
    for k in range(20):
        p.add("done" if k % 5 else ("skipped" if k == 0 else "error"), frames=100, nbytes=100)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 10 and lines[0].startswith("clean-feet:  10% 2/20 files (1 done, 0 failed, 1 skipped)")
    assert "frames/s" in lines[0] and "left" in lines[0] and lines[-1].startswith("clean-feet: 100% 20/20 files")
    assert "(16 done, 3 failed, 1 skipped)" in lines[-1]
    tty = io.StringIO()
    monkeypatch.setenv("COLUMNS", "200")  # a terminal 200 wide, as tqdm reads its width off a stream that is none
    monkeypatch.setenv("LINES", "50")
    p = progress.Progress("convert", total=4, total_bytes=400, stream=tty, tty=True)
    p.add("done", frames=50, nbytes=100)
    p.say("error: a.amc:3: bad")
    p.close()
    text = tty.getvalue()
    assert text.startswith("\r") and "[#####---------------]" in text and "1 done, 0 failed, 0 skipped" in text
    # the bar's line blanked (tqdm writes spaces over it), the error on a line of its own, the bar drawn again
    assert re.search(r"\r +\rerror: a\.amc:3: bad\n\rconvert: \[", text) and "left" in text and text.endswith("\n")


def test_a_line_on_stdout_leaves_the_bar_on_stderr_whole(capsys, monkeypatch):
    """A file's summary (stdout) shares the terminal with the bar (stderr): the bar is blanked for it and drawn
    again after it, never left with the line glued on."""
    monkeypatch.setenv("COLUMNS", "200")
    monkeypatch.setenv("LINES", "50")
    p = progress.Progress("clean-feet", total=2, total_bytes=200, stream=sys.stderr, tty=True)
    p.add("done", frames=10, nbytes=100)
    p.say("a.bvh: 10 frames; wrote b.bvh", sys.stdout)
    p.add("done", frames=10, nbytes=100)
    p.close()
    out, err = capsys.readouterr()
    assert out == "a.bvh: 10 frames; wrote b.bvh\n"
    half = r"\rclean-feet: \[#{10}-{10}\]  50% 1/2 files \(1 done, 0 failed, 0 skipped\)[^\r]*"
    assert re.fullmatch(half + r"\r +\r" + half + r"\rclean-feet: \[#{20}\] 100% 2/2 files[^\r]*\n", err), err


def test_ctrl_c_keeps_the_finished_files_and_the_manifest_says_where_it_stopped(capsys, tmp_path, monkeypatch):
    db, out = database(tmp_path), tmp_path / "out"
    real, calls = clean_feet_cli.clean_task, []

    def interrupted_on_the_third(task):
        calls.append(task.motion)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(task)

    monkeypatch.setattr(clean_feet_cli, "clean_task", interrupted_on_the_third)
    code, _, err = run(capsys, "clean-feet", db, "--out-dir", out)
    assert code == 130 and "stopped; 2 done, 3 not finished" in err
    stop = manifest(out)[-1]
    assert stop["why"] == "interrupted (Ctrl-C)"
    assert stop["not_finished"] == calls[2:] + [str(db / m) for m in MOTIONS[3:]]
    assert len(motions_under(out)) == 2 and not list(out.rglob(".*"))
    monkeypatch.setattr(clean_feet_cli, "clean_task", real)
    code, _, err = run(capsys, "clean-feet", db, "--out-dir", out)
    assert code == 0 and "3 done, 2 skipped" in err and motions_under(out) == MOTIONS


def test_sigint_to_a_pool_run_stops_it_cleanly(tmp_path):
    db, out = database(tmp_path), tmp_path / "out"
    for k in range(40):  # enough files that the run is still going when it is interrupted
        shutil.copy(db / "bvh/example.bvh", db / f"bvh/copy_{k:02d}.bvh")
    proc = subprocess.Popen(
        [sys.executable, "-m", "ik_viewer", "clean-feet", str(db), "--out-dir", str(out), "--jobs", "2"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # wait for the first finished file
            if (out / "manifest.jsonl").exists() and len(file_lines(manifest(out))) >= 1:
                break
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130 and "Traceback" not in err, err
    lines = manifest(out)
    assert "stopped" in lines[-1] and lines[-1]["not_finished"]
    done = [line for line in file_lines(lines) if line["status"] == "done"]
    assert 1 <= len(done) < 45 and len(done) + len(lines[-1]["not_finished"]) == 45
    for line in done:  # every finished file whole, and only those written
        if line["skeleton"] is None:
            assert len(load_bvh(line["output"])[1]) == line["report"]["frames"]
        else:
            assert len(load_amc(line["output"], load_asf(line["skeleton"]))) == line["report"]["frames"]
    assert len(motions_under(out)) == len(done) and not list(out.rglob(".*"))


def test_no_scheduler_at_the_address_is_one_error_line(capsys, tmp_path, monkeypatch):
    pytest.importorskip("distributed", reason="pip install -e '.[cluster]'")
    monkeypatch.setattr(executors, "CONNECT_SECONDS", 1.0)
    db = database(tmp_path)
    code, _, err = run(capsys, "clean-feet", db, "--out-dir", tmp_path / "o", "--scheduler", "tcp://127.0.0.1:9")
    errors = [line for line in err.splitlines() if line.startswith("error: ")]
    assert code == 2 and errors == [errors[0]] and "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in errors[0]


def test_the_command_line_imports_dask_only_for_a_scheduler(tmp_path):
    db = database(tmp_path)
    code = (
        "import sys; from ik_viewer.cli import main; "
        f"status = main(['clean-feet', {str(db / 'bvh')!r}, '--out-dir', {str(tmp_path / 'o')!r}]); "
        "assert status == 0 and 'distributed' not in sys.modules and 'dask' not in sys.modules, sorted(sys.modules)"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(REPO)}
    )
    assert r.returncode == 0, r.stderr


def test_convert_a_folder_to_gltf_as_one_file_would(capsys, tmp_path):
    db = database(tmp_path)
    out = tmp_path / "gltf"
    code, _, err = run(capsys, "convert", db / "bvh", db / "acclaim/cmu_07", "--out-dir", out, "--to", "gltf")
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == [
        "07_05-walk.bin", "07_05-walk.gltf", "example.bin", "example.gltf", "manifest.jsonl"
    ]  # fmt: skip
    one = tmp_path / "single" / "example.glb"  # the animation is named after the file
    one.parent.mkdir()
    assert run(capsys, "convert", db / "bvh/example.bvh", "--out", one, "--no-mesh")[0] == 0
    assert run(capsys, "convert", db / "bvh", "--out-dir", tmp_path / "glb", "--to", "glb", "--no-mesh")[0] == 0
    assert (tmp_path / "glb/example.glb").read_bytes() == one.read_bytes()
    code, _, err = run(capsys, "convert", db / "bvh", "--out-dir", tmp_path / "x", "--to", "glb", "--order", "XYZ")
    assert code == 2 and "apply to BVH output only" in err and not (tmp_path / "x").exists()


def test_a_folder_of_gltf_characters_converts_each_with_its_own_skeleton(capsys, tmp_path):
    db, out = tmp_path / "chars", tmp_path / "out"
    db.mkdir()
    shutil.copy(character_sample("CesiumMan.glb"), db / "CesiumMan.glb")
    code, _, err = run(capsys, "convert", db, "--out-dir", out)
    assert code == 0, err
    skel, motion = load_bvh(out / "CesiumMan.bvh")
    source = load_gltf(db / "CesiumMan.glb")
    assert source[1] is not None and len(motion) == len(source[1])
    assert [b.name for b in skel.bones[1:]] == [b.name for b in source[0].bones[1:]]
