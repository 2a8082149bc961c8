"""The command line's messages name the right thing, once: ``render`` writes only what it says,
file names are quoted, a wrong number is blamed where it came from, and no raw warning
(numpy's included) ever reaches the terminal."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from cli_run import fails_once as one_error
from cli_run import run, run_process
from samples import MINI_ASF, ROOT6, ZXY, bvh_chain, bvh_text

from ik_viewer.cli import main
from ik_viewer.cli.common import error, warn

ARM = bvh_chain(("Hips", "0 0 0", ROOT6), ("Hand", "1 0 0", ZXY), end="0.5 0 0")


# ---- render writes PNG, and only into a .png --------------------------------------------


@pytest.mark.parametrize("name", ["x.jpg", "x.jpeg", "x", "x.png.tmp", "x.PNG.gif"])
def test_render_refuses_an_image_name_it_would_not_honour(capsys, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / name
    line = one_error(capsys, "render", "--out", str(out))
    assert ".png" in line and name in line
    assert list(tmp_path.iterdir()) == []  # nothing written, no temp left


# ---- file names are quoted: one line, whatever the name holds -----------------------------

ODD_NAMES = {
    "newline": "a\nb",
    "carriage-return": "a\rb",
    "tab": "a\tb",
    "escape": "a\x1b[31mb",
    "not-utf8": os.fsdecode(b"a\xffb"),
}


def _bad_bvh(folder: Path, stem: str) -> Path:
    path = folder / f"{stem}.bvh"
    path.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 zero 0\n}\n")
    return path


@pytest.mark.parametrize("stem", ODD_NAMES.values(), ids=ODD_NAMES.keys())
def test_a_name_that_would_split_the_line_is_quoted_in_every_kind_of_message(capsys, tmp_path: Path, stem: str) -> None:  # type: ignore[no-untyped-def]
    shown = repr(str(tmp_path / f"{stem}.bvh"))
    bad = _bad_bvh(tmp_path, stem)
    assert one_error(capsys, "fk", str(bad)) == f"error: {shown}:4: expected a number for OFFSET, got 'zero'"
    bad.unlink()
    line = one_error(capsys, "fk", str(bad))  # missing
    assert line.startswith(f"error: {shown}:0: cannot open file")
    good = tmp_path / f"{stem}.bvh"
    good.write_text(bvh_text(ARM, ["0 0 0 0 0 0 0 0 0"]))
    line = one_error(capsys, "convert", str(good), "--out", str(good))  # the output is the input
    assert line == f"error: {shown}: is the input {shown}; refusing to overwrite an input (choose another name)"
    missing = tmp_path / f"{stem}-dir" / "out.bvh"
    line = one_error(capsys, "convert", str(good), "--out", str(missing))
    assert line.startswith(f"error: cannot write {repr(str(missing))}: ")


def test_a_warning_quotes_the_name_too(capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    still = tmp_path / "a\nb.bvh"
    still.write_text(bvh_text(ARM, []))
    code, _, err = run(capsys, "fk", str(still))
    want = f"warning: {repr(str(still))}: the motion has no frames (Frames: 0); using the rest pose"
    assert code == 0 and err.splitlines() == [want]


def test_a_name_of_printable_characters_is_shown_as_it_is(capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    bad = _bad_bvh(tmp_path, "walk é 1")
    assert one_error(capsys, "fk", str(bad)) == f"error: {bad}:4: expected a number for OFFSET, got 'zero'"


def test_every_error_and_warning_line_is_one_line_even_from_a_message_that_does_not_quote(capsys) -> None:  # type: ignore[no-untyped-def]
    """The last guard, in cli.common: a message built elsewhere (a batch's) cannot split the line."""
    assert error("no .asf beside x\ny.amc\r") == 2
    warn("a\tb\x1b[0m")
    assert capsys.readouterr().err == "error: no .asf beside x\\ny.amc\\r\nwarning: a\\tb\\x1b[0m\n"


# ---- a wrong number is blamed, where it came from -----------------------------------------


def _arm_bvh(folder: Path, frames: list[str], frame_time: str = "0.04", name: str = "arm.bvh") -> Path:
    path = folder / name
    path.write_text(bvh_text(ARM, frames, frame_time))
    return path


STILL = "0 0 0 0 0 0 0 0 0"


def test_a_frame_time_too_long_for_gltf_is_blamed_with_its_file_and_line(capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    bvh = _arm_bvh(tmp_path, [STILL, STILL], "1e300")
    line = next(i for i, s in enumerate(bvh.read_text().splitlines(), 1) if s.startswith("Frame Time"))
    got = one_error(capsys, "convert", str(bvh), "--out", str(tmp_path / "o.glb"))
    assert got.startswith(f"error: {bvh}:{line}: Frame Time 1e+300 s") and "float32" in got
    assert "position" not in got and "metres" not in got
    got = one_error(capsys, "convert", str(bvh), "--out", str(tmp_path / "o.glb"), "--fps", "1e-300")
    assert got.startswith("error: fps 1e-300 ") and "float32" in got
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arm.bvh"]


def test_a_target_too_far_to_solve_is_blamed_not_the_files(capsys) -> None:  # type: ignore[no-untyped-def]
    got = one_error(capsys, "solve", "--target", "rhand", "1e308", "0", "0", "--json")
    assert "target of 'rhand'" in got and "1e+308" in got and "files" not in got


# ---- no raw numpy warning reaches the terminal ------------------------------------------------


def _hostile_inputs(folder: Path) -> dict[str, list[str]]:
    far_root = str(_arm_bvh(folder, ["1e308 0 0 0 0 0 0 0 0", STILL], name="far_root.bvh"))
    root_1e20 = str(_arm_bvh(folder, [STILL, "1e20 0 0 0 0 0 0 0 0"], name="root_1e20.bvh"))
    slow = str(_arm_bvh(folder, [STILL, STILL], "1e300", name="slow.bvh"))
    png = str(folder / "x.png")
    return {
        "render a root at 1e308": ["render", far_root, "--out", png],
        "render a root at 1e20 in the last frame": ["render", root_1e20, "--frame", "1", "--out", png],
        "render a target at 1e308": ["render", "--target", "1e308", "0", "0", "--out", png],
        "render a target at 1e100": ["render", "--target", "1e100", "0", "0", "--out", png],
        "solve a target at 1e308": ["solve", "--target", "rhand", "1e308", "0", "0"],
        "solve a target at 1e200 to JSON": ["solve", "--target", "rhand", "0", "1e200", "0", "--json"],
        "glTF of Frame Time 1e300": ["convert", slow, "--out", str(folder / "o.glb")],
        "glTF at fps 1e-300": ["convert", far_root.replace("far_root", "slow"), "--out", str(folder / "o.gltf")]
        + ["--fps", "1e-300"],
    }


def test_hostile_numbers_give_one_line_with_warnings_as_errors(tmp_path: Path) -> None:
    """The whole command line in a subprocess with PYTHONWARNINGS=error: a numpy warning anywhere
    would be a traceback; each input is one ``error:`` line and status 2, and nothing is written."""
    for case, argv in _hostile_inputs(tmp_path).items():
        r = run_process(*argv, warnings_as_errors=True)
        lines = r.stderr.splitlines()
        assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: "), (case, r.stderr)
        assert "Warning" not in r.stderr and "overflow" not in r.stderr, case
    assert not [p for p in tmp_path.iterdir() if p.suffix != ".bvh"]


def test_a_numpy_warning_no_check_foresaw_is_one_plain_line_once(capsys, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import warnings

    import numpy as np

    from ik_viewer.cli import common

    monkeypatch.setattr(common, "_numeric_warned", False)
    monkeypatch.setattr(warnings, "showwarning", common.show_warning)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = common.show_warning
        np.array([1e308]) * 10  # overflow encountered in multiply
        np.array([1e308], dtype=np.float64).astype(np.float32)  # overflow encountered in cast
        warnings.warn("a BVH file with 2 ROOTs", UserWarning, stacklevel=1)
    err = capsys.readouterr().err.splitlines()
    assert err == [f"warning: {common.NUMBERS_OVERFLOWED}", "warning: a BVH file with 2 ROOTs"]


# ---- huge numbers inside files: one ParseError at FILE:LINE, from every command ----------------

MINI_AMC = ":FULLY-SPECIFIED\n:DEGREES\n1\nroot 0 0 0 0 0 0\nupper 0 0 0\nlower {lower}\n"
MINI_AMC += "2\nroot 0 0 0 0 0 0\nupper 0 0 0\nlower 0\n"


def _line(path: Path, text: str) -> int:
    """The number of the first line of ``path`` holding ``text``."""
    return next(i for i, s in enumerate(path.read_text().splitlines(), 1) if text in s)


def _huge_files(folder: Path) -> dict[str, tuple[list[str], str]]:
    """Files holding one number beyond ±1e12: the command-line inputs, and the ``FILE:LINE`` (or
    ``FILE:/pointer``) and number the error must name."""
    offset = folder / "offset.bvh"
    offset.write_text(bvh_text(ARM.replace("OFFSET 1 0 0", "OFFSET 1e308 0 0"), [STILL, STILL]))
    value = _arm_bvh(folder, [STILL, "0 0 0 0 0 0 1e300 0 0"], name="value.bvh")
    asf = folder / "long.asf"
    asf.write_text(MINI_ASF.replace("length 2", "length 1e308"))
    good_asf = folder / "mini.asf"
    good_asf.write_text(MINI_ASF)
    amc = folder / "turn.amc"
    amc.write_text(MINI_AMC.format(lower="1e300"))
    good_amc = folder / "still.amc"
    good_amc.write_text(MINI_AMC.format(lower="0"))
    gltf = folder / "far.gltf"
    assert main(["convert", str(_arm_bvh(folder, [STILL, STILL], name="src.bvh")), "--out", str(gltf)]) == 0
    doc = json.loads(gltf.read_text())
    k = next(i for i, n in enumerate(doc["nodes"]) if n.get("name") == "Hand")
    doc["nodes"][k]["translation"] = [3e38, 0, 0]
    gltf.write_text(json.dumps(doc))
    return {
        "BVH OFFSET 1e308": ([str(offset)], f"{offset}:{_line(offset, '1e308')}: OFFSET 1e308 "),
        "BVH frame value 1e300": ([str(value)], f"{value}:{_line(value, '1e300')}: frame value 1e300 "),
        "ASF length 1e308": ([str(asf), str(good_amc)], f"{asf}:{_line(asf, '1e308')}: length 1e308 "),
        "AMC value 1e300": ([str(good_asf), str(amc)], f"{amc}:{_line(amc, '1e300')}: lower rx 1e300 "),
        "glTF translation 3e38": ([str(gltf)], f"{gltf}:/nodes/{k}/translation: value 0 3e+38 "),
    }


def test_huge_numbers_in_files_are_one_parse_error_in_every_command_with_warnings_as_errors(tmp_path: Path) -> None:
    """A length, offset, translation or angle beyond ±1e12 is refused by the reader, naming the
    number and its line: FK, render, glTF and the cleanup never see it, so no numpy warning
    (a traceback under ``-W error``) and nothing written."""
    files = _huge_files(tmp_path)
    before = sorted(tmp_path.iterdir())
    out = tmp_path / "out"
    out.mkdir()
    commands = {
        "fk": ["fk"],
        "render": ["render", "--out", str(out / "x.png")],
        "convert": ["convert", "--out", str(out / "o.glb")],
        "clean-feet": ["clean-feet", "--out", str(out / "o.bvh")],
    }
    for case, (inputs, want) in files.items():
        for name, argv in commands.items():
            r = run_process(argv[0], *inputs, *argv[1:], warnings_as_errors=True)
            lines = r.stderr.splitlines()
            assert r.returncode == 2 and len(lines) == 1, (case, name, r.stderr)
            assert lines[0].startswith(f"error: {want}") and "beyond ±1e+12" in lines[0], (case, name, lines)
    assert sorted(tmp_path.iterdir()) == sorted([*before, out]) and list(out.iterdir()) == []


# ---- view refuses what render refuses, before a window opens ----------------------------------


def test_view_refuses_a_scene_beyond_the_drawable_reach_before_the_window(capsys, monkeypatch, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """Each number is within the readers' ±1e12, their sum is not: ``render``'s check, in ``view``
    too, with the window never created (the Viewer class replaced by one that counts)."""
    from ik_viewer.viewer import app

    opened: list[object] = []
    monkeypatch.setattr(app, "Viewer", lambda *a, **k: opened.append(a))
    far = tmp_path / "far.bvh"
    far.write_text(bvh_text(ARM.replace("OFFSET 1 0 0", "OFFSET 9e11 0 0"), ["9e11 0 0 0 0 0 0 0 0"]))
    for argv in (["render", str(far), "--out", str(tmp_path / "x.png")], ["view", str(far)]):
        line = one_error(capsys, *argv)
        assert line.startswith(f"error: {far}: the skeleton reaches 1.8") and "±1e+12 file units" in line, argv
    line = one_error(capsys, "view", "--target", "2e12", "0", "0")
    assert line.startswith("error: target [2000000000000.0, 0.0, 0.0]: ") and "±1e+12" in line
    assert opened == [] and sorted(p.name for p in tmp_path.iterdir()) == ["far.bvh"]


# ---- the probe of round 3's leftovers: what it found, fixed ----------------------------------------


def test_a_gltf_buffer_longer_than_its_file_is_one_error_not_a_memory_error(capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    gltf = tmp_path / "g.gltf"
    assert main(["convert", str(_arm_bvh(tmp_path, [STILL, STILL])), "--out", str(gltf)]) == 0
    capsys.readouterr()
    size = (tmp_path / "g.bin").stat().st_size
    doc = json.loads(gltf.read_text())
    doc["buffers"][0]["byteLength"] = 10**18  # read whole, it was a MemoryError (exit 1, a traceback)
    gltf.write_text(json.dumps(doc))
    line = one_error(capsys, "fk", str(gltf))
    assert line == f"error: {gltf}:/buffers/0: byteLength is {10**18} but the buffer holds {size} bytes (truncated?)"


@pytest.mark.parametrize("fps", ["-1", "0", "nan"])
def test_a_batch_with_a_bad_fps_is_refused_once_before_the_run(capsys, tmp_path: Path, fps: str) -> None:  # type: ignore[no-untyped-def]
    """Every file would fail with the same error (exit 1, a manifest of failures): one error, exit 2, nothing made."""
    db = tmp_path / "db"
    db.mkdir()
    _arm_bvh(db, [STILL, STILL], name="a.bvh")
    _arm_bvh(db, [STILL, STILL], name="b.bvh")
    out = tmp_path / "out"
    for command in ("clean-feet", "convert"):
        line = one_error(capsys, command, str(db), "--out-dir", str(out), "--fps", fps)
        assert line.startswith("error: fps must be a number > 0"), (command, line)
    assert not out.exists()
