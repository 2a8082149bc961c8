"""Every output of a command is checked before any is written, and written all or none (issue 28): ``view
--dump-state`` never names an input nor a missing folder, ``retarget --out --save-map`` writes both or
neither, and ``convert --out O.gltf`` never replaces a ``.bin`` that the user did not name."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest
from cli_run import one_error, run
from samples import bvh_sample, sample

from ik_viewer import files as _files
from ik_viewer import load_bvh
from ik_viewer.cli import retarget as retarget_cli
from ik_viewer.errors import IKViewerError


def files_in(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


# ---- view --dump-state ----------------------------------------------------------------------------------


@pytest.fixture
def no_window(monkeypatch):
    """The viewer's window: a test fails if one is opened (every refusal here comes before it)."""
    app = pytest.importorskip("ik_viewer.viewer.app", reason="the viewer's GL packages")

    def opened(*_: object, **__: object) -> None:
        raise AssertionError("the window was opened")

    monkeypatch.setattr(app, "Viewer", opened)


@pytest.mark.parametrize("how", ["same path", "hard link"])
def test_dump_state_naming_the_input_is_refused_before_the_window_opens(capsys, tmp_path, no_window, how):
    clip = tmp_path / "a.bvh"
    shutil.copy(bvh_sample("bvh_example.bvh"), clip)
    before = clip.read_bytes()
    dump = clip
    if how == "hard link":
        dump = tmp_path / "state.json"
        os.link(clip, dump)
    code, _, err = run(capsys, "view", clip, "--dump-state", dump)
    assert code == 2 and "refusing to overwrite an input" in one_error(err) and str(clip) in err
    assert clip.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == sorted({"a.bvh", dump.name})


def test_dump_state_into_a_missing_folder_is_refused_before_the_window_opens(capsys, tmp_path, no_window):
    dump = tmp_path / "nodir" / "state.json"
    code, _, err = run(capsys, "view", bvh_sample("bvh_example.bvh"), "--dump-state", dump)
    line = one_error(err)
    assert code == 2 and f"cannot write {dump}" in line and "No such file or directory" in line
    assert list(tmp_path.iterdir()) == []


# ---- retarget --out --save-map ----------------------------------------------------------------------


def retarget_args(out: Path, saved: Path) -> list[str | Path]:
    walk = [sample("cmu_07/07-walk.asf"), sample("cmu_07/07_05-walk.amc")]
    return ["retarget", *walk, "--to", bvh_sample("bvh_example.bvh"), "--out", out, "--save-map", saved]


def test_retarget_with_a_save_map_into_a_missing_folder_writes_nothing(capsys, tmp_path):
    out, saved = tmp_path / "o.bvh", tmp_path / "nodir" / "m.json"
    code, _, err = run(capsys, *retarget_args(out, saved))
    assert code == 2 and f"cannot write {saved}" in one_error(err)
    assert list(tmp_path.iterdir()) == []  # o.bvh too: every output is checked before any is written


def test_retarget_writes_the_motion_and_the_map_both_or_neither(capsys, tmp_path, monkeypatch):
    out, saved = tmp_path / "o.bvh", tmp_path / "m.json"
    (tmp_path / "o.bvh").write_text("the old motion\n")
    monkeypatch.setattr(retarget_cli, "check_writable", lambda *_: None)  # the failure comes at the write itself
    real_save = retarget_cli.BoneMap.save

    def save_fails(self, path):  # the map's write fails after the motion was written (a full disk)
        with _files.atomic_files(path) as (f,):
            f.write(b"{")
            raise OSError(28, "No space left on device")

    monkeypatch.setattr(retarget_cli.BoneMap, "save", save_fails)
    code, _, err = run(capsys, *retarget_args(out, saved))
    assert code == 2 and "No space left on device" in one_error(err)
    assert files_in(tmp_path) == {"o.bvh": b"the old motion\n"}  # the old motion kept, no map, no temporary
    monkeypatch.setattr(retarget_cli.BoneMap, "save", real_save)
    code, _, err = run(capsys, *retarget_args(out, saved))
    assert code == 0, err
    assert len(load_bvh(out)[1]) == 60 and "map" in json.loads(saved.read_text())


def test_files_written_together_are_renamed_only_when_all_are_written(tmp_path):
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("old a")
    with pytest.raises(IKViewerError, match="cannot write"):
        with _files.written_together():
            _files.write_text_atomic(a, "new a")
            assert a.read_text() == "old a"  # not yet in place
            _files.write_text_atomic(tmp_path / "nodir" / "b.txt", "new b")
    assert files_in(tmp_path) == {"a.txt": b"old a"}
    with _files.written_together():
        _files.write_text_atomic(a, "new a")
        _files.write_text_atomic(b, "new b")
        assert not b.exists()
    assert files_in(tmp_path) == {"a.txt": b"new a", "b.txt": b"new b"}


# ---- convert --out O.gltf and its .bin --------------------------------------------------------------


def test_convert_to_gltf_refuses_to_replace_a_bin_it_was_not_given(capsys, tmp_path):
    clip, out = bvh_sample("bvh_example.bvh"), tmp_path / "o.gltf"
    unrelated = tmp_path / "o.bin"
    unrelated.write_bytes(b"someone else's data")
    code, _, err = run(capsys, "convert", clip, "--out", out)
    line = one_error(err)
    assert code == 2 and str(unrelated) in line and "--force" in line
    assert files_in(tmp_path) == {"o.bin": b"someone else's data"}
    code, _, err = run(capsys, "convert", clip, "--out", out, "--force")
    assert code == 0, err
    document = json.loads(out.read_text())
    assert document["buffers"][0]["uri"] == "o.bin" and unrelated.stat().st_size == document["buffers"][0]["byteLength"]
    code, _, err = run(capsys, "convert", clip, "--out", out, "--no-mesh")  # its own .bin: replaced as before
    assert code == 0, err
    assert unrelated.stat().st_size == json.loads(out.read_text())["buffers"][0]["byteLength"]


def test_a_gltf_batch_refuses_to_replace_a_bin_it_did_not_write(capsys, tmp_path):
    db, out = tmp_path / "db", tmp_path / "out"
    db.mkdir()
    shutil.copy(bvh_sample("bvh_example.bvh"), db / "example.bvh")
    out.mkdir()
    (out / "example.bin").write_bytes(b"not ours")
    code, _, err = run(capsys, "convert", db, "--out-dir", out, "--to", "gltf")
    line = one_error(err)
    assert code == 2 and str(out / "example.bin") in line and "--force" in line
    assert files_in(out) == {"example.bin": b"not ours"}  # nothing written, no manifest
    code, _, err = run(capsys, "convert", db, "--out-dir", out, "--to", "gltf", "--force")
    assert code == 0, err
    assert (out / "example.bin").read_bytes() != b"not ours"
    code, _, err = run(capsys, "convert", db, "--out-dir", out, "--to", "gltf", "--fps", "60")  # its own: redone
    assert code == 0 and "1 done" in err, err
