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


#: The line a case's error names: a line number, the first line holding a text, the file's last line (LAST),
#: or None (not checked).
LAST = -1


def _expected_line(text: str | bytes, line: int | str) -> int:
    if isinstance(line, str):
        assert isinstance(text, str)
        return _line_of(text, line)
    return len(text.splitlines()) if line == LAST else line


#: ``{case: (the file's text, what the message says, the line it names)}``, each a change to MINI_ASF.
BAD_ASF: dict[str, tuple[str | bytes, tuple[str, ...], int | str | None]] = {
    "missing-hierarchy": (MINI_ASF.split(":hierarchy")[0], ("missing :hierarchy",), LAST),
    "unknown-bone-in-hierarchy": (MINI_ASF.replace("upper lower", "upper lower ghost"), ("'ghost'",), "ghost"),
    "cycle-in-hierarchy": (
        MINI_ASF.replace("    root upper\n    upper lower\n", "    upper lower\n    lower upper\n"),
        ("cycle", "upper", "lower"),
        None,
    ),
    # At the 'begin' of the bone's block.
    "bone-missing-from-hierarchy": (MINI_ASF.replace("    upper lower\n", ""), ("'lower' has no parent",), 24),
    "two-parents": (
        MINI_ASF.replace("    upper lower\n", "    upper lower\n    root lower\n"),
        ("already has parent",),
        "root lower",
    ),
    "zero-direction": (MINI_ASF.replace("direction 1 0 0", "direction 0 0 0"), ("zero direction",), "direction 0 0 0"),
    # The second 'name' line (26), not its block's 'begin'.
    "duplicate-bone-name-in-any-case": (
        MINI_ASF.replace("name lower", "name UPPER"),
        ("duplicate bone name 'UPPER'",),
        "name UPPER",
    ),
    # Lines between 'begin' and 'name' (id, comments, blank lines) do not move the reported line: the
    # second "name upper" is line 28.
    "duplicate-bone-name-at-its-name-line": (
        MINI_ASF.replace("    id 2\n    name lower\n", "    id 2\n    # the second upper\n\n    name upper\n"),
        ("duplicate bone name 'upper'",),
        28,
    ),
    "bone-named-root": (
        MINI_ASF.replace("name lower", "name Root").replace("upper lower", "upper Root"),
        ("duplicate bone name 'Root'",),
        26,
    ),
    "wrong-limit-count": (
        MINI_ASF.replace("    limits (0 150)\n", "    limits (0 150) (1 2)\n"),
        ("1 dofs but 4 limit values",),
        "(0 150) (1 2)",
    ),
    "non-numeric-value": (
        MINI_ASF.replace("length 2", "length two"),
        ("expected a number for length, got 'two'",),
        "length two",
    ),
    "unknown-dof-token": (MINI_ASF.replace("dof rx ry rz", "dof rx ry rw"), ("unknown dof 'rw'",), None),
    "truncated-begin-block": (MINI_ASF.split("    name lower")[0], ("has no 'end'",), LAST),
    "section-inside-bone-block": (
        MINI_ASF.replace("    limits (0 150)\n  end\n", "    limits (0 150)\n"),
        ("expected 'end'",),
        ":hierarchy",
    ),
    "empty": ("", ("empty file",), None),
    "only-comments-and-blanks": ("# nothing\n\n   \n", ("missing :hierarchy",), None),
    "binary-garbage": (bytes(range(256)) * 4, ("binary data (NUL byte)",), 1),
    "text-that-is-not-asf": ("hello world\n:version 1.10\n", ("expected an ASF section keyword",), 1),
}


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


def _mini(tmp_path):
    p = tmp_path / "mini.asf"
    p.write_text(MINI_ASF)
    return p


#: A frame of MINI_ASF's skeleton under the frame number ``{}``.
NUMBERED = ":DEGREES\n{}\nroot 0 0 0 0 0 0\nupper 0 0 0\nlower 0\n"


def _cancelling_frames() -> str:
    """199 frames: one line with a value too many (frame 5) and a later one with a value too few (frame 9),
    of the same bone."""
    frames = [f"{n}\nroot 1 2 3 10 20 30\nupper 5 6 7\nlower 40\n" for n in range(1, 200)]
    frames[4] = frames[4].replace("upper 5 6 7", "upper 5 6 7 8")
    frames[8] = frames[8].replace("upper 5 6 7", "upper 5 6")
    return "".join(frames)


#: ``{case: (the AMC's text, what the message says, the line it names)}`` on MINI_ASF's skeleton.
BAD_AMC: dict[str, tuple[str | bytes, tuple[str, ...], int | str | None]] = {
    "superscript-two-frame-number": (NUMBERED.format("\u00b2"), (), 2),
    "huge-frame-number": (NUMBERED.format("99999999999999999999"), (), 2),
    "unknown-bone": (FRAME + "ghost 1 2 3\n", ("unknown bone 'ghost'", "upper"), 5),
    "wrong-value-count": (
        FRAME.replace("upper 5 6 7", "upper 5 6"),
        ("3 dofs (rx ry rz) but the line gives 2 values",),
        3,
    ),
    "non-numeric-value": (FRAME.replace("lower 40", "lower forty"), ("got 'forty'",), 4),
    "nan-value": (FRAME.replace("lower 40", "lower nan"), (), 4),
    "truncated-last-frame": (
        FRAME + "2\nroot 1 2 3 10 20 30\nupper 5 6 7\n",
        ("frame 2 has no line for bone(s) lower",),
        7,
    ),
    "duplicate-bone-in-frame": (FRAME + "lower 3\n", ("twice",), 5),
    "empty": ("", ("empty file",), None),
    "header-only": (":FULLY-SPECIFIED\n:DEGREES\n", ("no frames",), None),
    "binary-garbage": (bytes(range(256)) * 4, (), 1),
    "bone-line-before-the-first-frame": (":DEGREES\nroot 1 2 3 4 5 6\n1\n", ("frame number",), 2),
    "value-counts-that-cancel-out-across-lines": (
        _cancelling_frames(),
        ("gives 4 values",),
        "upper 5 6 7 8",
    ),
}


BAD_FILES = {"asf": (BAD_ASF, _asf_error), "amc": (BAD_AMC, _amc_error)}


@pytest.mark.parametrize(("kind", "case"), [(kind, case) for kind, (cases, _) in BAD_FILES.items() for case in cases])
def test_a_bad_file_is_a_parse_error_at_its_line(write, kind: str, case: str) -> None:  # type: ignore[no-untyped-def]
    cases, error = BAD_FILES[kind]
    text, says, line = cases[case]
    e = error(write, text)
    assert all(s in e.message for s in says), e.message
    if line is not None:
        assert e.line == _expected_line(text, line), e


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
