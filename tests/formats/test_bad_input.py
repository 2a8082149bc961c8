"""Malformed files raise ParseError naming file, line and what was expected."""

from __future__ import annotations

import os
import time
import tracemalloc

import pytest
from cli_run import run_process
from samples import MINI_ASF

import ik_viewer
from ik_viewer import ParseError

FRAME = "1\nroot 1 2 3 10 20 30\nupper 5 6 7\nlower 40\n"


def _line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


def _asf_error(write, text: str | bytes) -> ParseError:
    path = write("bad.asf", text)
    with pytest.raises(ParseError) as info:
        ik_viewer.load_asf(path)
    assert info.value.path == str(path)
    assert str(info.value).startswith(f"{path}:{info.value.line}: ")
    return info.value


def _amc_error(write, text: str | bytes) -> ParseError:
    skel = ik_viewer.load_asf(write("mini.asf", MINI_ASF))
    path = write("bad.amc", text)
    with pytest.raises(ParseError) as info:
        ik_viewer.load_amc(path, skel)
    assert info.value.path == str(path)
    return info.value


def test_missing_hierarchy(write):
    text = MINI_ASF.split(":hierarchy")[0]
    e = _asf_error(write, text)
    assert "missing :hierarchy" in e.message and e.line == len(text.splitlines())


def test_unknown_bone_in_hierarchy(write):
    text = MINI_ASF.replace("upper lower", "upper lower ghost")
    e = _asf_error(write, text)
    assert e.line == _line_of(text, "ghost") and "'ghost'" in e.message


def test_cycle_in_hierarchy(write):
    text = MINI_ASF.replace("    root upper\n    upper lower\n", "    upper lower\n    lower upper\n")
    e = _asf_error(write, text)
    assert "cycle" in e.message and "upper" in e.message and "lower" in e.message


def test_bone_missing_from_hierarchy(write):
    text = MINI_ASF.replace("    upper lower\n", "")
    e = _asf_error(write, text)
    assert "'lower' has no parent" in e.message and e.line == _line_of(text, "name lower") - 2


def test_two_parents(write):
    text = MINI_ASF.replace("    upper lower\n", "    upper lower\n    root lower\n")
    e = _asf_error(write, text)
    assert "already has parent" in e.message and e.line == _line_of(text, "root lower")


def test_zero_direction(write):
    text = MINI_ASF.replace("direction 1 0 0", "direction 0 0 0")
    e = _asf_error(write, text)
    assert e.line == _line_of(text, "direction 0 0 0") and "zero direction" in e.message


def test_duplicate_bone_name_in_any_case(write):
    text = MINI_ASF.replace("name lower", "name UPPER")
    e = _asf_error(write, text)
    assert "duplicate bone name 'UPPER'" in e.message
    assert e.line == _line_of(text, "name UPPER") == 26  # the second 'name' line, not its block's 'begin'


def test_duplicate_bone_name_reported_at_its_name_line(write):
    """Lines between 'begin' and 'name' (id, comments, blank lines) do not move the reported line."""
    text = MINI_ASF.replace("    id 2\n    name lower\n", "    id 2\n    # the second upper\n\n    name upper\n")
    e = _asf_error(write, text)
    assert "duplicate bone name 'upper'" in e.message
    assert e.line == 28 and text.splitlines()[e.line - 1].strip() == "name upper"


def test_bone_named_root_is_a_duplicate_at_its_name_line(write):
    text = MINI_ASF.replace("name lower", "name Root").replace("upper lower", "upper Root")
    e = _asf_error(write, text)
    assert "duplicate bone name 'Root'" in e.message and e.line == 26


def test_wrong_limit_count(write):
    text = MINI_ASF.replace("    limits (0 150)\n", "    limits (0 150) (1 2)\n")
    e = _asf_error(write, text)
    assert e.line == _line_of(text, "(0 150) (1 2)") and "1 dofs but 4 limit values" in e.message


def test_non_numeric_value_in_asf(write):
    text = MINI_ASF.replace("length 2", "length two")
    e = _asf_error(write, text)
    assert e.line == _line_of(text, "length two") and "expected a number for length, got 'two'" in e.message


def test_unknown_dof_token(write):
    text = MINI_ASF.replace("dof rx ry rz", "dof rx ry rw")
    assert "unknown dof 'rw'" in _asf_error(write, text).message


def test_truncated_begin_block(write):
    text = MINI_ASF.split("    name lower")[0]
    e = _asf_error(write, text)
    assert "has no 'end'" in e.message and e.line == len(text.splitlines())


def test_section_inside_bone_block(write):
    text = MINI_ASF.replace("    limits (0 150)\n  end\n", "    limits (0 150)\n")
    e = _asf_error(write, text)
    assert e.line == _line_of(text, ":hierarchy") and "expected 'end'" in e.message


def test_empty_asf(write):
    assert "empty file" in _asf_error(write, "").message


def test_only_comments_and_blanks(write):
    assert "missing :hierarchy" in _asf_error(write, "# nothing\n\n   \n").message


def test_binary_garbage(write):
    e = _asf_error(write, bytes(range(256)) * 4)
    assert e.line == 1 and "binary data (NUL byte)" in e.message


def test_text_that_is_not_asf(write):
    e = _asf_error(write, "hello world\n:version 1.10\n")
    assert e.line == 1 and "expected an ASF section keyword" in e.message


def test_missing_file_is_a_parse_error(tmp_path):
    with pytest.raises(ParseError, match="cannot open file"):
        ik_viewer.load_asf(tmp_path / "nope.asf")


@pytest.mark.parametrize("newlines", [True, False], ids=["lines", "one-line"])
def test_100_mb_non_asf_fails_fast_without_reading_it(tmp_path, newlines):
    path = tmp_path / "big.asf"
    block = (b"0.1 0.2 0.3 not an asf file\n" if newlines else b"x" * 64) * (1 << 14)
    with open(path, "wb") as f:
        while f.tell() < 100 * (1 << 20):
            f.write(block)
    assert os.path.getsize(path) >= 100 * (1 << 20)
    for load in (ik_viewer.load_asf, lambda p: ik_viewer.load_amc(p, ik_viewer.load_asf(_mini(tmp_path)))):
        tracemalloc.start()
        t0 = time.perf_counter()
        with pytest.raises(ParseError) as info:
            load(path)
        elapsed = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert info.value.line == 1
        assert peak < 4 * (1 << 20), f"read {peak} bytes into memory"
        assert elapsed < 2.0  # generous; reading 100 MB would also blow the memory bound


def _fill(path, first: bytes, block: bytes, size: int = 100 * (1 << 20)) -> None:
    with open(path, "wb") as f:
        f.write(first)
        while f.tell() < size:
            f.write(block)


@pytest.mark.parametrize(
    "first,block,line",
    [
        (b"1\n", b"garbage line 1 2 3\n" * 4096, 2),
        (b"", b"\n" * (1 << 16), 10_001),
        (b":DEGREES\n", b"\n" * (1 << 16), 10_001),
    ],
    ids=["frame-then-garbage", "blank-lines", "header-then-blank-lines"],
)
def test_100_mb_non_amc_fails_fast_without_reading_it(tmp_path, first, block, line):
    path = tmp_path / "big.amc"
    _fill(path, first, block)
    skel = ik_viewer.load_asf(_mini(tmp_path))
    tracemalloc.start()
    with pytest.raises(ParseError) as info:
        ik_viewer.load_amc(path, skel)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert info.value.line == line
    assert peak < 4 * (1 << 20), f"read {peak} bytes into memory"


def test_100_mb_of_blank_lines_is_not_an_asf(tmp_path):
    path = tmp_path / "blank.asf"
    _fill(path, b"", b"\n" * (1 << 16))
    with pytest.raises(ParseError) as info:
        ik_viewer.load_asf(path)
    assert info.value.line == 10_001 and "no section keyword" in info.value.message


@pytest.mark.parametrize("frame", ["\u00b2", "99999999999999999999"], ids=["superscript-two", "huge"])
def test_odd_frame_numbers(write, frame):
    e = _amc_error(write, f":DEGREES\n{frame}\nroot 0 0 0 0 0 0\nupper 0 0 0\nlower 0\n")
    assert e.line == 2


def _mini(tmp_path):
    p = tmp_path / "mini.asf"
    p.write_text(MINI_ASF)
    return p


def test_unknown_bone_in_amc(write):
    text = FRAME + "ghost 1 2 3\n"
    e = _amc_error(write, text)
    assert e.line == 5 and "unknown bone 'ghost'" in e.message and "upper" in e.message


def test_wrong_value_count_in_amc(write):
    e = _amc_error(write, FRAME.replace("upper 5 6 7", "upper 5 6"))
    assert e.line == 3 and "3 dofs (rx ry rz) but the line gives 2 values" in e.message


def test_non_numeric_value_in_amc(write):
    e = _amc_error(write, FRAME.replace("lower 40", "lower forty"))
    assert e.line == 4 and "got 'forty'" in e.message


def test_nan_value_in_amc(write):
    e = _amc_error(write, FRAME.replace("lower 40", "lower nan"))
    assert e.line == 4


def test_truncated_last_frame(write):
    e = _amc_error(write, FRAME + "2\nroot 1 2 3 10 20 30\nupper 5 6 7\n")
    assert "frame 2 has no line for bone(s) lower" in e.message and e.line == 7


def test_duplicate_bone_in_frame(write):
    e = _amc_error(write, FRAME + "lower 3\n")
    assert e.line == 5 and "twice" in e.message


def test_empty_amc_and_header_only(write):
    assert "empty file" in _amc_error(write, "").message
    assert "no frames" in _amc_error(write, ":FULLY-SPECIFIED\n:DEGREES\n").message


def test_amc_binary_garbage(write):
    assert _amc_error(write, bytes(range(256)) * 4).line == 1


def test_amc_bone_line_before_first_frame(write):
    e = _amc_error(write, ":DEGREES\nroot 1 2 3 4 5 6\n1\n")
    assert e.line == 2 and "frame number" in e.message


@pytest.mark.parametrize(
    "asf_text",
    [
        MINI_ASF.split(":hierarchy")[0],
        MINI_ASF.replace("direction 1 0 0", "direction 0 0 0"),
        "",
        "\x00\x01\x02garbage",
    ],
    ids=["no-hierarchy", "zero-direction", "empty", "binary"],
)
def test_cli_prints_one_error_line_and_exits_2(write, asf_text):
    path = write("bad.asf", asf_text)
    out = run_process("fk", str(path), "--json")
    assert out.returncode == 2
    assert out.stdout == ""
    lines = out.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {path}:")
    assert lines[0].split(":", 3)[2].isdigit()


def test_cli_huge_numbers_give_an_error_not_invalid_json(write):
    asf = write(
        "huge.asf",
        MINI_ASF.replace("length 2", "length 1e308").replace(
            "direction 1 0 0\n    length 1\n", "direction 0 1 0\n    length 1e308\n"
        ),
    )
    out = run_process("fk", str(asf), "--json")
    # The reader refuses the first length beyond ±1e12 (model.skeleton.MAX_MAGNITUDE), at its line.
    line = next(i for i, s in enumerate(asf.read_text().splitlines(), 1) if "1e308" in s)
    assert out.returncode == 2 and out.stdout == "" and len(out.stderr.splitlines()) == 1
    assert out.stderr.startswith(f"error: {asf}:{line}: length 1e308 is beyond ±1e+12")


def test_write_amc_failure_is_an_error_and_leaves_nothing(tmp_path, write):
    skel = ik_viewer.load_asf(write("mini.asf", MINI_ASF))
    target = tmp_path / "a_directory"
    target.mkdir()
    with pytest.raises(ik_viewer.IKViewerError, match="cannot write"):
        ik_viewer.write_amc(target, skel, skel.rest_pose())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_directory", "mini.asf"]


@pytest.mark.slow
def test_cli_bad_amc_and_bad_frame(write):
    asf = write("mini.asf", MINI_ASF)
    amc = write("bad.amc", FRAME.replace("upper 5 6 7", "upper 5 6"))
    out = run_process("fk", str(asf), str(amc), "--json")
    assert out.returncode == 2 and out.stderr.strip().startswith(f"error: {amc}:3: ")
    good = write("good.amc", FRAME)
    out = run_process("fk", str(asf), str(good), "--frame", "7")
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and "no frame 7" in out.stderr


def test_value_counts_that_cancel_out_across_lines_are_still_caught(write):
    """One line with a value too many and a later one with a value too few (same bone)."""
    frames = [f"{n}\nroot 1 2 3 10 20 30\nupper 5 6 7\nlower 40\n" for n in range(1, 200)]
    frames[4] = frames[4].replace("upper 5 6 7", "upper 5 6 7 8")
    frames[8] = frames[8].replace("upper 5 6 7", "upper 5 6")
    text = "".join(frames)
    e = _amc_error(write, text)
    assert e.line == _line_of(text, "upper 5 6 7 8") and "gives 4 values" in e.message
