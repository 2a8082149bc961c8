"""The command line keeps files safe: an output that is an input is refused, a FIFO or a folder as input is
one error, a pool of workers fails one file alone, ``--fps`` is checked, and a name of 255 bytes is written.

Moved from ``tests/formats/test_files_safety.py`` (its cases that run the command line or its worker pool);
the file API itself is tested there."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from concurrent.futures import Future
from pathlib import Path

import pytest
from cli_run import one_error, run
from folders import leftovers, snapshot
from samples import bvh_sample, bvh_text, humanoid

from ik_viewer import load_amc, load_asf
from ik_viewer.cli.batch import executors as batch_cli
from ik_viewer.formats.bvh import load_bvh
from ik_viewer.resources import default_motion_path, default_skeleton_path

ASF, WALK = str(default_skeleton_path()), str(default_motion_path())
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def walk_copy(tmp_path: Path) -> Path:
    p = tmp_path / "walk.amc"
    p.write_bytes(Path(WALK).read_bytes())
    return p


def small_bvh() -> str:
    return bvh_sample("bvh_example.bvh").read_text(encoding="utf-8")


def test_clean_feet_refuses_two_motions_with_one_output_name_before_writing(capsys, tmp_path):
    for sub in ("A", "B"):
        (tmp_path / sub).mkdir()
        (tmp_path / sub / "walk.amc").write_bytes(Path(WALK).read_bytes())
    out = tmp_path / "D"
    code, _, err = run(
        capsys, "clean-feet", ASF, str(tmp_path / "A/walk.amc"), str(tmp_path / "B/walk.amc"), "--out-dir", str(out)
    )
    assert code == 2 and "would both be written to" in one_error(err)
    assert not out.exists() or not list(out.iterdir())


@pytest.mark.parametrize("how", ["same", "hard link", "symlink", "dotted"])
def test_clean_feet_out_that_is_its_input_is_refused(capsys, walk_copy, how):
    before = walk_copy.read_bytes()
    out = {
        "same": walk_copy,
        "hard link": walk_copy.with_name("link.amc"),
        "symlink": walk_copy.with_name("sym.amc"),
        "dotted": walk_copy.parent / "x" / ".." / "walk.amc",
    }[how]
    if how == "hard link":
        os.link(walk_copy, out)
    elif how == "symlink":
        out.symlink_to(walk_copy)
    code, _, err = run(capsys, "clean-feet", ASF, str(walk_copy), "--out", str(out))
    assert code == 2 and "is the input" in one_error(err)
    assert walk_copy.read_bytes() == before


def test_clean_feet_out_dir_that_is_the_inputs_folder_is_refused(capsys, walk_copy):
    other = walk_copy.with_name("other.amc")
    other.write_bytes(walk_copy.read_bytes())
    before = snapshot(walk_copy.parent)
    code, _, err = run(capsys, "clean-feet", ASF, str(walk_copy), str(other), "--out-dir", str(walk_copy.parent))
    assert code == 2 and "is the input" in one_error(err)
    assert snapshot(walk_copy.parent) == before


def test_convert_out_or_amc_that_is_an_input_is_refused(capsys, tmp_path):
    src = tmp_path / "in.bvh"
    src.write_text(small_bvh(), encoding="utf-8")
    before = src.read_bytes()
    code, _, err = run(capsys, "convert", str(src), "--out", str(src))
    assert code == 2 and "is the input" in one_error(err)
    assert src.read_bytes() == before
    out = tmp_path / "out.bvh"
    code, _, err = run(capsys, "convert", str(src), "--out", str(out))
    assert code == 0 and out.exists()  # another name is fine
    code, _, err = run(capsys, "convert", str(out), "--out", str(src), "--order", "XYZ")
    assert code == 0 and load_bvh(src)[0].n_dofs == load_bvh(out)[0].n_dofs


def test_convert_refuses_an_amc_that_is_the_bvh_input_pair(capsys, tmp_path):
    src = tmp_path / "in.bvh"
    src.write_text(small_bvh(), encoding="utf-8")
    link = tmp_path / "in.amc"
    os.link(src, link)
    before = src.read_bytes()
    code, _, err = run(capsys, "convert", str(src), "--out", str(tmp_path / "o.asf"), "--amc", str(link))
    assert code == 2 and "is the input" in one_error(err)
    assert src.read_bytes() == before and not (tmp_path / "o.asf").exists()


def test_solve_and_edit_out_that_is_an_input_are_refused(capsys, walk_copy):
    before = walk_copy.read_bytes()
    code, _, err = run(
        capsys, "solve", ASF, "--amc", str(walk_copy), "--target", "lhand", "0", "10", "0", "--out", str(walk_copy)
    )
    assert code == 2 and "is the input" in one_error(err)
    code, _, err = run(
        capsys, "edit", ASF, str(walk_copy), "--frame", "1", "--target", "lhand", "0", "10", "0",
        "--out", str(walk_copy),
    )  # fmt: skip
    assert code == 2 and "is the input" in one_error(err)
    assert walk_copy.read_bytes() == before


def test_render_out_that_is_an_input_is_refused(tmp_path):
    asf_copy = tmp_path / "h.asf"
    asf_copy.write_bytes(Path(ASF).read_bytes())
    before = asf_copy.read_bytes()
    r = subprocess.run(
        [sys.executable, "-m", "ik_viewer", "render", str(asf_copy), WALK, "--out", str(asf_copy)],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        timeout=120,
    )
    assert r.returncode == 2 and "is the input" in one_error(r.stderr)
    assert asf_copy.read_bytes() == before


def test_convert_pair_with_an_unwritable_amc_leaves_no_asf(capsys, tmp_path):
    src = tmp_path / "in.bvh"
    src.write_text(small_bvh(), encoding="utf-8")
    (tmp_path / "file").write_text("a regular file, not a folder")
    code, _, err = run(
        capsys, "convert", str(src), "--out", str(tmp_path / "x.asf"), "--amc", str(tmp_path / "file" / "y.amc")
    )
    assert code == 2 and "cannot write" in one_error(err)
    assert not (tmp_path / "x.asf").exists() and leftovers(tmp_path) == []
    (tmp_path / "dir.amc").mkdir()  # a folder where the AMC should go
    code, _, err = run(
        capsys, "convert", str(src), "--out", str(tmp_path / "x.asf"), "--amc", str(tmp_path / "dir.amc")
    )
    assert code == 2 and "not a regular file" in one_error(err)
    assert not (tmp_path / "x.asf").exists() and leftovers(tmp_path) == []


def _cli(*argv: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "ik_viewer", *argv],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        timeout=timeout,
    )


@pytest.mark.parametrize("kind", ["asf", "amc", "bvh"])
def test_a_fifo_as_input_is_refused_without_waiting(tmp_path, kind):
    fifo = tmp_path / f"f.{kind}"
    os.mkfifo(fifo)
    argv = {"asf": ["fk", str(fifo)], "amc": ["fk", ASF, str(fifo)], "bvh": ["fk", str(fifo)]}[kind]
    r = _cli(*argv)
    assert r.returncode == 2 and "a FIFO, not a regular file" in one_error(r.stderr)


def test_a_fifo_among_several_motions_fails_alone_in_the_pool(capsys, tmp_path):
    fifo = tmp_path / "f.amc"
    os.mkfifo(fifo)
    out = tmp_path / "out"
    r = _cli("clean-feet", ASF, str(fifo), WALK, "--out-dir", str(out), "--jobs", "2", timeout=300)
    errors = [line for line in r.stderr.splitlines() if line.startswith("error: ")]
    assert r.returncode == 1 and len(errors) == 1 and "a FIFO" in errors[0] and "Traceback" not in r.stderr
    assert sorted(p.name for p in out.iterdir()) == [Path(WALK).name, "manifest.jsonl"]


def test_jobs_are_capped_at_files_and_cpus(capsys, tmp_path, monkeypatch):
    asked: list[int] = []

    class Pool:  # runs each file at once, here
        def __init__(self, max_workers: int, initializer: object = None) -> None:
            asked.append(max_workers)

        def submit(self, fn, *args):
            f: Future = Future()
            f.set_result(fn(*args))
            return f

        def shutdown(self, wait: bool = True, cancel_futures: bool = False) -> None:
            return None

    monkeypatch.setattr(batch_cli, "ProcessPoolExecutor", Pool)
    monkeypatch.setattr(batch_cli.os, "sched_getaffinity", lambda pid: {0, 1, 2}, raising=False)
    a, b = tmp_path / "a.amc", tmp_path / "b.amc"
    for p in (a, b):
        p.write_bytes(Path(WALK).read_bytes())
    code, _, _ = run(capsys, "clean-feet", ASF, str(a), str(b), "--out-dir", str(tmp_path / "o"), "--jobs", "10000")
    assert code == 0 and asked == [2]
    assert batch_cli.worker_count(256, 10) == 3 and batch_cli.worker_count(2, 10) == 2


def test_a_pool_that_cannot_start_is_one_error(capsys, tmp_path, monkeypatch):
    class Pool:
        def __init__(self, max_workers: int, initializer: object = None) -> None:
            raise OSError(errno.EAGAIN, "Resource temporarily unavailable")

    monkeypatch.setattr(batch_cli, "ProcessPoolExecutor", Pool)
    monkeypatch.setattr(batch_cli.os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    a, b = tmp_path / "a.amc", tmp_path / "b.amc"
    for p in (a, b):
        p.write_bytes(Path(WALK).read_bytes())
    code, _, err = run(capsys, "clean-feet", ASF, str(a), str(b), "--out-dir", str(tmp_path / "o"), "--jobs", "2")
    assert code == 2 and "cannot run 2 worker processes: Resource temporarily unavailable" in one_error(err)


@pytest.mark.parametrize("fps", ["1e-320", "0", "-5", "inf", "nan"])
def test_convert_refuses_an_fps_without_a_finite_frame_time(capsys, tmp_path, fps):
    out = tmp_path / "o.bvh"
    code, _, err = run(capsys, "convert", ASF, WALK, "--out", str(out), "--fps", fps)
    assert code == 2 and "fps must be a number > 0" in one_error(err)
    assert not out.exists()


def test_contacts_and_clean_feet_check_fps_as_convert_does(capsys, tmp_path):
    code, _, err = run(capsys, "contacts", ASF, WALK, "--fps", "1e-320")
    assert code == 2 and "fps must be a number > 0" in one_error(err)
    out = tmp_path / "c.amc"
    code, _, err = run(capsys, "clean-feet", ASF, WALK, "--out", str(out), "--fps", "1e-320")
    assert code == 2 and "fps must be a number > 0" in one_error(err) and not out.exists()


def _no_frames_bvh(tmp_path: Path) -> Path:
    text = bvh_text(
        "ROOT hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n End Site\n {\n OFFSET 0 1 0\n }\n}",
        [],
    )
    p = tmp_path / "none.bvh"
    p.write_text(text)
    return p


def test_convert_of_a_bvh_without_frames(capsys, tmp_path):
    src = _no_frames_bvh(tmp_path)
    asf, amc_path = tmp_path / "o.asf", tmp_path / "o.amc"
    code, _, err = run(capsys, "convert", str(src), "--out", str(asf), "--amc", str(amc_path))
    assert code == 2 and "has no frames" in one_error(err)
    assert not asf.exists() and not amc_path.exists()
    code, _, err = run(capsys, "convert", str(src), "--out", str(asf))
    assert code == 0 and load_asf(asf).n_dofs == 3
    out = tmp_path / "o.bvh"
    code, _, _ = run(capsys, "convert", str(src), "--out", str(out))
    motion = load_bvh(out)[1]
    assert code == 0 and len(motion) == 0
    assert motion.frame_time == 0.04  # the file's own Frame Time, as written


def test_convert_writes_a_bvh_whose_name_has_255_bytes(capsys, tmp_path):
    out = tmp_path / ("a" * 251 + ".bvh")  # 255 bytes, the longest name most folders allow
    code, _, err = run(capsys, "convert", ASF, WALK, "--out", str(out))
    assert code == 0, err
    assert len(load_bvh(out)[1]) == len(load_amc(WALK, humanoid())) and os.listdir(tmp_path) == [out.name]
