"""Nothing lost, bounded cost: every writer is atomic (hidden temporary file, modes kept), no output
overwrites an input, inputs that are not regular files are refused, big files are read and written
in blocks, and the options that enter a file (``--fps``, ``--jobs``) are checked."""

from __future__ import annotations

import errno
import os
import stat
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from folders import leftovers, snapshot
from samples import bvh_sample, humanoid

from ik_viewer import files as _files
from ik_viewer import load_amc, load_asf
from ik_viewer.errors import IKViewerError, ParseError
from ik_viewer.files import open_text_source
from ik_viewer.formats import amc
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


def small_bvh() -> str:
    return bvh_sample("bvh_example.bvh").read_text(encoding="utf-8")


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


def test_a_device_or_a_folder_as_input_is_refused(tmp_path):
    for path in ("/dev/zero", str(tmp_path)):
        with pytest.raises(ParseError, match="not a regular file"):
            load_asf(path)
        with pytest.raises(ParseError, match="not a regular file"):
            load_bvh(path)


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


def test_amc_junk_tail_fails_early_in_little_memory(tmp_path, monkeypatch):
    path, first_junk = _junk_tail_amc(tmp_path, 40)
    skel = humanoid()
    read = [0]  # bytes the reader took from the file: it stops near the first junk line, not at the end

    def counting_open(p):
        f = open_text_source(p)
        raw_read = f.read

        def counted(n=-1):
            data = raw_read(n)
            read[0] += len(data)
            return data

        f.read = counted
        return f

    monkeypatch.setattr(amc, "open_text_source", counting_open)
    tracemalloc.start()
    try:
        with pytest.raises(ParseError) as e:
            load_amc(path, skel)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert e.value.line == first_junk and "unknown bone 'junk'" in e.value.message
    assert peak < 16 << 20, f"peak {peak / 2**20:.1f} MB reading a 40 MB file"
    assert read[0] < 4 << 20, f"read {read[0] / 2**20:.1f} MB of a 40 MB file"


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


@pytest.mark.slow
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


def test_write_acclaim_refuses_a_motion_without_frames(tmp_path):
    skel = humanoid()
    with pytest.raises(IKViewerError, match="no frames"):
        write_acclaim(tmp_path / "a.asf", tmp_path / "a.amc", skel, Motion(np.zeros((0, skel.n_dofs)), []))
    assert list(tmp_path.iterdir()) == []


def test_files_module_is_the_only_writer():
    """Every file is written through ik_viewer.files: no other module renames or opens for writing."""
    offenders = []
    for p in (ROOT / "ik_viewer").rglob("*.py"):
        if p == ROOT / "ik_viewer" / "files.py":
            continue
        src = p.read_text()
        for needle in ("os.replace(", ".write_text(", ".write_bytes(", "mkstemp(", '"w")', '"wb")'):
            if needle in src:
                offenders.append(f"{p.relative_to(ROOT)}: {needle}")
    assert offenders == []


# --- names up to the longest the folder allows ---------------------------------------------


def _long_name(n_bytes: int, ext: str = ".amc", char: str = "a") -> str:
    """A file name of exactly ``n_bytes`` bytes (UTF-8), ending in ``ext``."""
    width = len(char.encode())
    stem = char * ((n_bytes - len(ext)) // width)
    stem += "b" * (n_bytes - len(ext) - len(stem.encode()))
    name = stem + ext
    assert len(name.encode()) == n_bytes
    return name


@pytest.mark.parametrize(
    "name",
    [_long_name(241), _long_name(242), _long_name(250), _long_name(255), _long_name(255, char="\u00e9")],
    ids=["241", "242", "250", "255", "255-two-byte-chars"],
)
def test_every_legal_name_can_be_written_with_its_temporary_beside_it(tmp_path, name):
    assert os.pathconf(tmp_path, "PC_NAME_MAX") == 255
    seen: list[list[str]] = []

    def chunks():
        yield "some text\n"
        seen.append([p.name for p in tmp_path.iterdir()])
        yield "more\n"

    old_mask = os.umask(0o027)
    try:
        _files.write_chunks_atomic(tmp_path / name, chunks())
    finally:
        os.umask(old_mask)
    assert (tmp_path / name).read_text() == "some text\nmore\n"
    assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o640  # the umask, for a long name too
    (hidden,) = seen[0]
    assert hidden.startswith(".") and len(hidden.encode()) <= 255
    assert os.listdir(tmp_path) == [name]


def test_a_long_name_keeps_its_mode_and_its_failed_write_leaves_nothing(tmp_path, monkeypatch):
    target = tmp_path / _long_name(255)
    target.write_text("old")
    target.chmod(0o600)
    _files.write_text_atomic(target, "new")
    assert target.read_text() == "new" and stat.S_IMODE(target.stat().st_mode) == 0o600
    seen: list[list[str]] = []
    _fail_fsync(monkeypatch, seen, tmp_path)
    with pytest.raises(IKViewerError, match="No space left"):
        _files.write_text_atomic(target, "newer")
    assert len(seen[0]) == 2 and target.read_text() == "new" and os.listdir(tmp_path) == [target.name]


def test_a_pair_of_long_names_is_written_both_or_neither(tmp_path, monkeypatch):
    """The old files are kept by hidden links until both are in place: those fit too."""
    skel, motion = load_bvh(bvh_sample("bvh_example.bvh"))
    from ik_viewer.formats.bvh import to_acclaim

    acclaim = to_acclaim(skel)
    asf, amc_path = tmp_path / _long_name(255, ".asf"), tmp_path / _long_name(254, ".amc")
    asf.write_text("old asf")
    amc_path.write_text("old amc")
    write_acclaim(asf, amc_path, acclaim, motion)
    assert len(load_amc(amc_path, load_asf(asf))) == len(motion)
    real = os.replace

    def replace(src: str, dst: str) -> None:
        if str(dst) == str(amc_path) and os.path.basename(src).startswith(_files.SHORT_PREFIX):
            raise OSError(errno.EIO, "Input/output error")
        real(src, dst)

    before = snapshot(tmp_path)
    monkeypatch.setattr(_files.os, "replace", replace)
    with pytest.raises(IKViewerError, match="Input/output error"):
        write_acclaim(asf, amc_path, acclaim, Motion(motion.values[:2], motion.frame_numbers[:2]))
    assert snapshot(tmp_path) == before  # neither, and no hidden file left
