"""Nothing lost, bounded cost: every writer is atomic (hidden temporary file, modes kept), no output
overwrites an input, inputs that are not regular files are refused, big files are read and written
in blocks, and the options that enter a file (``--fps``, ``--jobs``) are checked."""

from __future__ import annotations

import errno
import os
import stat
import subprocess
import sys
import time
import tracemalloc
from concurrent.futures import Future
from pathlib import Path

import numpy as np
import pytest
from samples import bvh_sample, bvh_text, humanoid

from ik_viewer import load_amc, load_asf
from ik_viewer.cli import batch as batch_cli
from ik_viewer.cli import main
from ik_viewer.errors import IKViewerError, ParseError
from ik_viewer.formats import _files, amc
from ik_viewer.formats.bvh import _read as bvh_read
from ik_viewer.formats.bvh import _write as bvh_write
from ik_viewer.formats.bvh import format_bvh, load_bvh, write_bvh
from ik_viewer.formats.bvh._format import format_block, iter_blocks
from ik_viewer.formats.inputs import check_outputs, write_acclaim
from ik_viewer.model.skeleton import Motion
from ik_viewer.resources import default_motion_path, default_skeleton_path
from ik_viewer.viewer.dump import write_state
from ik_viewer.viewer.render.png import read_png, write_png

ASF, WALK = str(default_skeleton_path()), str(default_motion_path())
ROOT = Path(__file__).resolve().parents[2]


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def one_error(err: str) -> str:
    """The one ``error: ...`` line a failed command prints (no traceback)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def leftovers(folder: Path) -> list[str]:
    return [p.name for p in folder.iterdir() if ".tmp" in p.name or ".old-" in p.name]


@pytest.fixture
def walk_copy(tmp_path: Path) -> Path:
    p = tmp_path / "walk.amc"
    p.write_bytes(Path(WALK).read_bytes())
    return p


def small_bvh() -> str:
    return bvh_sample("bvh_example.bvh").read_text(encoding="utf-8")


# --- the same output name, and outputs that are inputs --------------------------------------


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


def test_check_outputs_refuses_two_outputs_that_are_one_file(tmp_path):
    with pytest.raises(IKViewerError, match="written twice"):
        check_outputs([tmp_path / "a.amc", tmp_path / "x" / ".." / "a.amc"], [])
    check_outputs([tmp_path / "a.amc", tmp_path / "b.amc"], [tmp_path / "c.amc", None])


# --- modes ---------------------------------------------------------------------------------


MODE_SCRIPT = """
import os, sys, numpy as np
os.umask(int(sys.argv[1], 8))
from ik_viewer.formats import amc
from ik_viewer.formats.inputs import load_inputs, write_motion
from ik_viewer.viewer.render.png import write_png
from ik_viewer.viewer.dump import write_state
i = load_inputs(None, None, default_motion=True)
d = sys.argv[2]
write_motion(os.path.join(d, "m.amc"), i.skeleton, i.motion[0])
write_motion(os.path.join(d, "m.bvh"), i.skeleton, i.motion[0])
write_png(os.path.join(d, "p.png"), np.zeros((2, 2, 3), dtype=np.uint8))
write_state(os.path.join(d, "s.json"), {"a": 1})
"""


def _write_all(umask: str, folder: Path) -> dict[str, int]:
    subprocess.run(
        [sys.executable, "-c", MODE_SCRIPT, umask, str(folder)],
        check=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        timeout=120,
    )
    return {p.name: stat.S_IMODE(p.stat().st_mode) for p in folder.iterdir()}


def test_new_files_honour_the_umask(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    assert _write_all("022", a) == dict.fromkeys(["m.amc", "m.bvh", "p.png", "s.json"], 0o644)
    assert _write_all("077", b) == dict.fromkeys(["m.amc", "m.bvh", "p.png", "s.json"], 0o600)


def test_a_replaced_file_keeps_its_mode(tmp_path):
    modes = {"m.amc": 0o644, "m.bvh": 0o640, "p.png": 0o664, "s.json": 0o604}
    for name, mode in modes.items():
        (tmp_path / name).write_text("old")
        os.chmod(tmp_path / name, mode)
    assert _write_all("077", tmp_path) == modes
    assert (tmp_path / "m.amc").read_text() != "old"


# --- atomic: PNGs, the ASF/AMC pair, temporary files ---------------------------------------


def _fail_fsync(monkeypatch, seen: list[list[str]], folder: Path) -> None:
    def full_disk(fd: int) -> None:
        seen.append(sorted(p.name for p in folder.iterdir()))
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(_files.os, "fsync", full_disk)


def test_png_on_a_full_disk_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    png = tmp_path / "shot.png"
    write_png(png, np.full((4, 5, 3), 7, dtype=np.uint8))
    before = png.read_bytes()
    seen: list[list[str]] = []
    _fail_fsync(monkeypatch, seen, tmp_path)
    with pytest.raises(IKViewerError, match="cannot write .*shot.png: No space left"):
        write_png(png, np.zeros((40, 50, 3), dtype=np.uint8))
    assert png.read_bytes() == before and (read_png(png) == 7).all()
    assert len(seen[0]) == 2 and seen[0][0].startswith(".shot.png.tmp-")  # hidden, named after the target
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize(
    "writer",
    [
        lambda p: amc.write_amc(p, humanoid(), load_amc(WALK, humanoid())),
        lambda p: write_bvh(p.with_suffix(".bvh"), humanoid(), load_amc(WALK, humanoid())),
        lambda p: write_state(p.with_suffix(".json"), {"x": 1}),
    ],
    ids=["amc", "bvh", "json"],
)
def test_every_writer_removes_its_temporary_on_a_failed_write(tmp_path, monkeypatch, writer):
    seen: list[list[str]] = []
    _fail_fsync(monkeypatch, seen, tmp_path)
    with pytest.raises(IKViewerError, match="No space left"):
        writer(tmp_path / "out.amc")
    assert seen and any(n.startswith(".out.") and ".tmp-" in n for n in seen[0])
    assert list(tmp_path.iterdir()) == []


def test_an_interrupted_write_removes_its_temporary(tmp_path):
    def chunks():
        yield "some text\n"
        assert any(p.name.startswith(".t.amc.tmp-") for p in tmp_path.iterdir())
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _files.write_chunks_atomic(tmp_path / "t.amc", chunks())
    assert list(tmp_path.iterdir()) == []


def test_a_directory_or_a_fifo_in_place_of_the_target_is_refused(tmp_path):
    (tmp_path / "d.amc").mkdir()
    with pytest.raises(IKViewerError, match="is a folder, not a regular file"):
        _files.write_text_atomic(tmp_path / "d.amc", "x")
    os.mkfifo(tmp_path / "f.amc")
    with pytest.raises(IKViewerError, match="is a FIFO"):
        _files.write_text_atomic(tmp_path / "f.amc", "x")
    assert stat.S_ISFIFO((tmp_path / "f.amc").stat().st_mode) and leftovers(tmp_path) == []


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


def test_pair_keeps_both_old_files_when_the_second_rename_fails(tmp_path, monkeypatch):
    skel, motion = load_bvh(bvh_sample("bvh_example.bvh"))
    from ik_viewer.formats.bvh import to_acclaim

    acclaim = to_acclaim(skel)
    asf, amc_path = tmp_path / "x.asf", tmp_path / "y.amc"
    asf.write_text("old asf")
    amc_path.write_text("old amc")
    real = os.replace
    calls: list[str] = []

    def replace(src: str, dst: str) -> None:
        calls.append(dst)
        if str(dst) == str(amc_path) and ".tmp-" in str(src):
            raise OSError(errno.EIO, "Input/output error")
        real(src, dst)

    monkeypatch.setattr(_files.os, "replace", replace)
    with pytest.raises(IKViewerError, match="cannot write .*y.amc"):
        write_acclaim(asf, amc_path, acclaim, motion)
    assert asf.read_text() == "old asf" and amc_path.read_text() == "old amc"
    assert leftovers(tmp_path) == [] and str(asf) in calls
    monkeypatch.setattr(_files.os, "replace", real)
    write_acclaim(asf, amc_path, acclaim, motion)
    assert len(load_amc(amc_path, load_asf(asf))) == len(motion)


# --- inputs that are not regular files -----------------------------------------------------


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


def test_a_device_or_a_folder_as_input_is_refused(tmp_path):
    for path in ("/dev/zero", str(tmp_path)):
        with pytest.raises(ParseError, match="not a regular file"):
            load_asf(path)
        with pytest.raises(ParseError, match="not a regular file"):
            load_bvh(path)


def test_a_fifo_among_several_motions_fails_alone_in_the_pool(capsys, tmp_path):
    fifo = tmp_path / "f.amc"
    os.mkfifo(fifo)
    out = tmp_path / "out"
    r = _cli("clean-feet", ASF, str(fifo), WALK, "--out-dir", str(out), "--jobs", "2", timeout=300)
    errors = [line for line in r.stderr.splitlines() if line.startswith("error: ")]
    assert r.returncode == 1 and len(errors) == 1 and "a FIFO" in errors[0] and "Traceback" not in r.stderr
    assert sorted(p.name for p in out.iterdir()) == [Path(WALK).name, "manifest.jsonl"]


# --- workers -------------------------------------------------------------------------------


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


# --- byte order marks ----------------------------------------------------------------------


def test_asf_and_amc_with_a_byte_order_mark_are_read(tmp_path):
    asf = tmp_path / "h.asf"
    asf.write_bytes(b"\xef\xbb\xbf" + Path(ASF).read_bytes())
    walk = tmp_path / "w.amc"
    walk.write_bytes(b"\xef\xbb\xbf" + Path(WALK).read_bytes())
    skel = load_asf(asf)
    assert [b.name for b in skel.bones] == [b.name for b in humanoid().bones]
    np.testing.assert_array_equal(load_amc(walk, skel).values, load_amc(WALK, humanoid()).values)
    # the line reader too (a file the fast path does not take: one frame with a bone missing)
    text = Path(WALK).read_text()
    second = text.index("\nlhand ", text.index("\nlhand ") + 1)
    text = text[:second] + "\n# lhand " + text[second + len("\nlhand ") :]
    walk.write_bytes(b"\xef\xbb\xbf" + text.encode())
    with pytest.raises(ParseError, match="has no line for bone"):
        load_amc(walk, skel)
    bvh = tmp_path / "b.bvh"
    bvh.write_bytes(b"\xef\xbb\xbf" + small_bvh().encode())
    assert len(load_bvh(bvh)[1]) == len(load_bvh(bvh_sample("bvh_example.bvh"))[1])


# --- reading and writing in blocks ---------------------------------------------------------


def _junk_tail_amc(tmp_path: Path, junk_mb: int) -> tuple[Path, int]:
    """200 frames of the walk, then ``junk_mb`` MB of lines that are no AMC; the first junk line's number."""
    text = Path(WALK).read_text()
    lines = text.splitlines()
    starts = [i for i, s in enumerate(lines) if s.strip().isdigit()]
    head = "\n".join(lines[: starts[200]]) + "\n"
    p = tmp_path / "junk.amc"
    with open(p, "w") as f:
        f.write(head)
        junk = "junk 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20\n" * 20_000
        for _ in range(junk_mb * (1 << 20) // len(junk) + 1):
            f.write(junk)
    return p, starts[200] + 1


def test_amc_junk_tail_fails_early_in_little_memory(tmp_path):
    path, first_junk = _junk_tail_amc(tmp_path, 40)
    skel = humanoid()
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        with pytest.raises(ParseError) as e:
            load_amc(path, skel)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert e.value.line == first_junk and "unknown bone 'junk'" in e.value.message
    assert peak < 16 << 20, f"peak {peak / 2**20:.1f} MB reading a 40 MB file"
    assert time.perf_counter() - t0 < 10


def test_bvh_junk_tail_fails_early_in_little_memory(tmp_path):
    text = small_bvh()
    head, _, frames = text.partition("Frame Time:")
    frame_lines = frames.splitlines()[1:]
    path = tmp_path / "junk.bvh"
    good = head + "Frame Time:" + frames.splitlines()[0] + "\n" + "\n".join(frame_lines[:-1]) + "\n"
    with open(path, "w") as f:
        f.write(good)
        junk = "1 2 x\n" * 200_000
        for _ in range(40):
            f.write(junk)
    first_junk = good.count("\n") + 1
    tracemalloc.start()
    try:
        with pytest.raises(ParseError) as e:
            load_bvh(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert e.value.line == first_junk, e.value
    assert peak < 24 << 20, f"peak {peak / 2**20:.1f} MB reading a {path.stat().st_size >> 20} MB file"


def test_bvh_frames_header_larger_than_the_file_costs_nothing(tmp_path):
    text = small_bvh()
    n = len(load_bvh(bvh_sample("bvh_example.bvh"))[1])
    (tmp_path / "big.bvh").write_text(text.replace(f"Frames: {n}", "Frames: 999999999999"))
    with pytest.raises(ParseError, match="'Frames: 999999999999' but the file has"):
        load_bvh(tmp_path / "big.bvh")


def _big_motion(n_frames: int) -> Motion:
    walk = load_amc(WALK, humanoid())
    reps = -(-n_frames // len(walk))
    values = np.tile(walk.values, (reps, 1))[:n_frames]
    return Motion(values, np.arange(1, n_frames + 1))


def test_amc_and_bvh_writers_and_the_amc_reader_hold_no_whole_text(tmp_path):
    skel = humanoid()
    motion = _big_motion(12_000)
    array_bytes = motion.values.nbytes  # ~6 MB
    tracemalloc.start()
    try:
        amc.write_amc(tmp_path / "m.amc", skel, motion)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    size = (tmp_path / "m.amc").stat().st_size
    assert peak < size // 2, (peak, size)  # no whole text in memory
    # The BVH text: the frame lines formatted a block at a time (the values are the caller's).
    peaks = []
    for n in (2_000, 32_000):
        channels = np.tile(np.linspace(-180, 180, 90), (n, 1)) + np.arange(n)[:, None] * 1e-3
        tracemalloc.start()
        try:
            size = sum(len(piece) for piece in iter_blocks(channels))
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        peaks.append(peak)
    assert peaks[1] < 1.2 * peaks[0] + (1 << 20) < size // 2, (peaks, size)  # the same for 16x the frames
    tracemalloc.start()
    try:
        back = load_amc(tmp_path / "m.amc", skel)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    np.testing.assert_allclose(back.values, motion.values, rtol=0, atol=1e-12)
    assert peak < 3 * array_bytes + (8 << 20), peak


def test_chunked_text_is_the_whole_text(monkeypatch):
    skel = humanoid()
    motion = _big_motion(1000)
    whole = amc.format_amc(skel, motion)
    assert "".join(amc.iter_amc(skel, motion, frames=7)) == whole
    rng = np.random.default_rng(5)
    values = rng.normal(size=(101, 9)) * np.array([1, 10, 1e-3, 1e5, 1e16, 0, 1, 1, 360])
    for decimals in (None, 3):
        block = format_block(values, decimals)
        assert "".join(iter_blocks(values, decimals, rows=6)) == block + "\n"
    text = format_bvh(skel, motion)
    monkeypatch.setattr(bvh_write, "iter_blocks", lambda v, d: iter_blocks(v, d, rows=13))
    assert format_bvh(skel, motion) == text


@pytest.mark.parametrize("newline", ["\n", "\r\n", "\r"])
def test_small_blocks_read_the_same_values_and_errors(tmp_path, monkeypatch, newline):
    """The block readers (AMC and BVH) cut at every few bytes give what one block gives."""
    skel = humanoid()
    walk_text = Path(WALK).read_text()
    bvh_text_ = small_bvh()
    cases = {
        "ok.amc": walk_text,
        "ok.bvh": bvh_text_,
        "bad.amc": walk_text[:-2000] + "\nrfemur x\n",
        "bad.bvh": bvh_text_.rstrip() + " 7\n",
        "short.bvh": "\n".join(bvh_text_.splitlines()[:-3]) + "\n",
        "nan.bvh": bvh_text_.rstrip() + "\n" + " ".join(["nan"] * 3) + "\n",
    }
    results: dict[str, list[object]] = {}
    for block in (None, 61, 4096):
        if block is not None:
            monkeypatch.setattr(amc, "BLOCK_BYTES", block)
            monkeypatch.setattr(bvh_read, "FRAME_BLOCK_BYTES", block)
            monkeypatch.setattr(bvh_read, "READ_BYTES", 256)  # the hierarchy's reads leave little buffered
        for name, text in cases.items():
            p = tmp_path / name
            p.write_bytes(text.replace("\n", newline).encode())
            try:
                got: object = load_amc(p, skel).values if name.endswith(".amc") else load_bvh(p)[1].values
            except ParseError as e:
                got = str(e)
            results.setdefault(name, []).append(got)
    for name, (first, *others) in results.items():
        for other in others:
            if isinstance(first, str):
                assert other == first, name
            else:
                np.testing.assert_array_equal(other, first)
    assert isinstance(results["ok.amc"][0], np.ndarray) and isinstance(results["bad.bvh"][0], str)
    assert isinstance(results["short.bvh"][0], str) and isinstance(results["bad.amc"][0], str)


# --- --fps and motions without frames ------------------------------------------------------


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


def test_write_acclaim_refuses_a_motion_without_frames(tmp_path):
    skel = humanoid()
    with pytest.raises(IKViewerError, match="no frames"):
        write_acclaim(tmp_path / "a.asf", tmp_path / "a.amc", skel, Motion(np.zeros((0, skel.n_dofs)), []))
    assert list(tmp_path.iterdir()) == []


def test_files_module_is_the_only_writer():
    """Every file is written through ik_viewer.formats._files: no other module renames or opens for writing."""
    offenders = []
    for p in (ROOT / "ik_viewer").rglob("*.py"):
        if p.name == "_files.py":
            continue
        src = p.read_text()
        for needle in ("os.replace(", ".write_text(", ".write_bytes(", "mkstemp(", '"w")', '"wb")'):
            if needle in src:
                offenders.append(f"{p.relative_to(ROOT)}: {needle}")
    assert offenders == []
