"""Bad BVH input: one test per malformed file, each a ParseError with the file, the line and what was wrong."""

from __future__ import annotations

import io

import pytest
from samples import ROOT6, ZXY, bvh_chain, bvh_text

from ik_viewer import ParseError
from ik_viewer.formats.bvh import _read, load_bvh

GOOD = bvh_chain(("Hips", "0 0 0", ROOT6), ("Arm", "0 2 0", ZXY), end="1 0 0")
FRAMES = ["1 2 3 4 5 6 7 8 9", "1 2 3 4 5 6 7 8 9", "1 2 3 4 5 6 7 8 9"]
# Lines of bvh_text(GOOD, FRAMES): 1 HIERARCHY, 2 ROOT Hips, 6 JOINT Arm, 8 its OFFSET, 9 its CHANNELS,
# 12 the End Site OFFSET, 15 the last brace, 16 MOTION, 17 Frames, 18 Frame Time, 19-21 the frames.


def fails(write, text: str | bytes, line: int, *fragments: str) -> ParseError:
    path = write("bad.bvh", text)
    with pytest.raises(ParseError) as info:
        load_bvh(path)
    e = info.value
    assert (e.path, e.line) == (str(path), line), str(e)
    assert str(e).startswith(f"{path}:{line}: ")
    for f in fragments:
        assert f in e.message, e.message
    return e


def test_the_good_file_loads(write):
    skel, motion = load_bvh(write("good.bvh", bvh_text(GOOD, FRAMES)))
    assert len(motion) == 3 and skel.n_dofs == 9


def test_empty_file(write):
    fails(write, "", 1, "empty file")
    fails(write, "\n\n  \n", 1, "empty file")


def test_missing_hierarchy(write):
    fails(write, bvh_text(GOOD, FRAMES).replace("HIERARCHY\n", ""), 1, "expected HIERARCHY", "'ROOT'")


def test_no_root(write):
    fails(write, "HIERARCHY\nMOTION\nFrames: 0\nFrame Time: 1\n", 2, "MOTION before any ROOT")


def test_missing_motion(write):
    fails(write, "HIERARCHY\n" + GOOD + "\n", 15, "no MOTION section")
    text = bvh_text(GOOD, FRAMES).replace("MOTION\n", "")
    fails(write, text, 16, "expected ROOT or MOTION", "'Frames:'")


def test_unbalanced_braces(write):
    fails(write, bvh_text(GOOD + "\n}", FRAMES), 16, "unbalanced braces", "closes no joint")
    text = bvh_text(GOOD, FRAMES).replace("      OFFSET 1 0 0\n    }\n", "      OFFSET 1 0 0\n")
    fails(write, text, 15, "unbalanced braces", "MOTION inside ROOT Hips", "line 3")
    fails(write, "HIERARCHY\n" + GOOD[: GOOD.rindex("}")], 14, "'{' of ROOT Hips (line 3) is never closed")


def test_channels_count_does_not_match_its_names(write):
    text = bvh_text(GOOD, FRAMES).replace("CHANNELS 3 Zrotation", "CHANNELS 4 Zrotation")
    fails(write, text, 9, "CHANNELS says 4 but 3 channel names follow")
    text = bvh_text(GOOD, FRAMES).replace("CHANNELS 3 Zrotation", "CHANNELS 2 Zrotation")
    fails(write, text, 9, "CHANNELS says 2 but 3")
    text = bvh_text(GOOD, FRAMES).replace("CHANNELS 3 Zrotation", "CHANNELS three Zrotation")
    fails(write, text, 9, "expected a channel count", "'three'")


def test_unknown_channel_name(write):
    text = bvh_text(GOOD, FRAMES).replace("CHANNELS 3 Zrotation Xrotation", "CHANNELS 3 Zrotation Wrotation")
    fails(write, text, 9, "unknown channel name 'Wrotation'", "Xposition")


def test_repeated_channel(write):
    text = bvh_text(GOOD, FRAMES).replace(
        "Zrotation Xrotation Yrotation\n    End", "Zrotation Xrotation Zrotation\n    End"
    )
    fails(write, text, 9, "listed twice")


def test_frame_line_with_too_few_or_too_many_values(write):
    frames = FRAMES[:1] + ["1 2 3 4 5 6 7 8"] + FRAMES[1:]
    fails(write, bvh_text(GOOD, frames), 20, "frame 2 has 8 values; expected 9")
    frames = FRAMES[:2] + ["1 2 3 4 5 6 7 8 9 10"]
    fails(write, bvh_text(GOOD, frames), 21, "frame 3 has 10 values; expected 9")


def test_non_numeric_value(write):
    for bad in ("abc", "1.2.3", "nan", "--1", "1,5", "0x10"):
        frames = FRAMES[:1] + [f"1 2 3 4 {bad} 6 7 8 9"] + FRAMES[1:]
        fails(write, bvh_text(GOOD, frames), 20, "expected a number", repr(bad))
    frames = FRAMES[:2] + ["1 2 3 4 1e999 6 7 8 9"]
    fails(write, bvh_text(GOOD, frames), 21, "expected a finite number", "'1e999'")
    fails(write, bvh_text(GOOD, FRAMES).replace("OFFSET 0 2 0", "OFFSET 0 x 0"), 8, "expected a number for OFFSET")
    fails(
        write,
        bvh_text(GOOD, FRAMES).replace("OFFSET 0 2 0", "OFFSET 0 2"),
        9,
        "expected 3 numbers after OFFSET",
        "'CHANNELS'",
    )


def test_fewer_frame_lines_than_frames_says(write):
    text = bvh_text(GOOD, FRAMES).replace("Frames: 3", "Frames: 5")
    fails(write, text, 21, "'Frames: 5' but the file has 3 frame lines")
    text = bvh_text(GOOD, []).replace("Frames: 0", "Frames: 2")
    fails(write, text, 18, "'Frames: 2' but the file has 0 frame lines")


def test_more_frame_lines_than_frames_says(write):
    fails(write, bvh_text(GOOD, FRAMES).replace("Frames: 3", "Frames: 2"), 21, "'Frames: 2' but here is frame line 3")


@pytest.mark.parametrize("value", ["0", "-0.0083333", "0.0", "-1", "inf", "nan", "abc", ""])
def test_bad_frame_time(write, value):
    text = bvh_text(GOOD, FRAMES, frame_time=value)
    fails(write, text, 18, "Frame Time")


@pytest.mark.parametrize("value", ["-1", "2.5", "x", ""])
def test_bad_frame_count(write, value):
    fails(write, bvh_text(GOOD, FRAMES).replace("Frames: 3", f"Frames: {value}"), 17, "Frames")


def test_missing_offset_and_bad_end_site(write):
    fails(write, bvh_text(GOOD, FRAMES).replace("    OFFSET 0 2 0\n", ""), 6, "JOINT Arm has no OFFSET")
    text = bvh_text(GOOD, FRAMES).replace("      OFFSET 1 0 0\n", "      CHANNELS 1 Xrotation\n")
    fails(write, text, 12, "expected OFFSET in End Site")
    fails(write, bvh_text(GOOD, FRAMES).replace("JOINT Arm", "JOINT"), 6, "expected a joint name after JOINT")
    fails(write, bvh_text(GOOD, FRAMES).replace("JOINT Arm\n  {", "JOINT Arm\n  OFFSET"), 7, "expected '{'")
    fails(write, bvh_text(GOOD, FRAMES).replace("OFFSET 0 2 0", "OFFSET 0 2 0 JUNK"), 8, "unexpected 'JUNK'")


def test_duplicate_joint_names(write):
    text = bvh_text(GOOD.replace("JOINT Arm", "JOINT hips"), FRAMES)
    fails(write, text, 6, "duplicate joint name 'hips'", "line 2")


def test_binary_garbage(write):
    fails(write, b"\x00\x01\x02garbage\xff\xfe" * 100, 1, "NUL byte")
    fails(write, bytes(range(256)) * 20, 1)
    fails(write, "\u00e9\u00e8 not a bvh".encode("latin-1"), 1, "expected HIERARCHY")
    good = bvh_text(GOOD, FRAMES).encode()
    fails(write, good.replace(b"4 5 6", b"4 \x00 6", 1), 19, "NUL byte")


class CountingReader(io.BufferedReader):
    """A file that counts the bytes read from it."""

    total = 0

    def read(self, n=-1):
        data = super().read(n)
        CountingReader.total += len(data)
        return data


@pytest.mark.parametrize(
    "head",
    [
        b"this is not a bvh file\n",  # fails on line 1
        b"HIERARCHY\nROOT a\n{\n  OFFSET 0 0 0\n  rubbish rubbish\n",  # fails on line 5
        b"",  # one 100 MB line of NUL bytes
        b"HIERARCHY\nROOT " + b"a" * 70000,  # a line too long
    ],
)
def test_a_100_mb_file_that_is_not_bvh_fails_fast(tmp_path, monkeypatch, head):
    path = tmp_path / "big.bvh"
    with open(path, "wb") as f:
        f.write(head)
        f.truncate(100 * 1024 * 1024)  # sparse: the rest reads as NUL bytes
    CountingReader.total = 0

    def counting_open(p):
        return CountingReader(io.FileIO(p, "rb"))

    monkeypatch.setattr(_read, "open_text_source", counting_open)
    with pytest.raises(ParseError):
        load_bvh(path)
    assert CountingReader.total < 1 << 20  # at most a few blocks of 64 KB


def test_deep_nesting_is_a_tree_not_a_recursion_error(write):
    depth = 5000
    body = "".join(f"JOINT j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 1 Xrotation\n" for i in range(depth))
    text = bvh_text(
        "ROOT r\n{\nOFFSET 0 0 0\nCHANNELS 0\n" + body + "End Site\n{\nOFFSET 0 1 0\n}\n" + "}\n" * depth + "}",
        [" ".join(["1"] * depth)],
    )
    skel, motion = load_bvh(write("deep.bvh", text))
    assert skel.n_dofs == depth and len(motion) == 1
    fails(write, text.replace("}\n" * depth, "}\n" * (depth - 1), 1), 5 * depth + 10, "unbalanced braces")


def test_cannot_open(tmp_path):
    with pytest.raises(ParseError) as info:
        load_bvh(tmp_path / "missing.bvh")
    assert info.value.line == 0 and "cannot open" in info.value.message
