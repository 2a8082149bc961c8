"""glTF from every front end: ``convert`` (``.glb``/``.gltf``, ``--no-mesh``, ``--fps``), ``solve --out``,
``edit --out``, ``clean-feet --out`` and the viewer's Save motion, each through ``write_motion``;
and each bad input one ``error:`` line, status 2, nothing written."""

from __future__ import annotations

import numpy as np
import pytest
from cli_run import run
from gltf_reference import animated, read, world_positions
from samples import bvh_sample, bvh_text, sample

from ik_viewer import load_amc, load_asf
from ik_viewer.formats.bvh import load_bvh
from ik_viewer.model.fk import bone_frames
from ik_viewer.model.humanoid import metres_per_unit
from ik_viewer.resources import default_motion_path, default_skeleton_path
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.controller import Controller, build_state

ASF, AMC = "cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc"


def assert_joints_follow(path, skel, values) -> None:
    """Every joint node of ``path`` at every key where FK puts the bone's start, in metres."""
    g = read(path)
    scale = metres_per_unit(skel)
    fr = bone_frames(skel, values)
    for key in range(values.shape[0]):
        got = world_positions(g, key)
        for b in skel.bones:
            if not b.helper:
                np.testing.assert_allclose(got[b.name], fr.start_world[key, b.index] * scale, atol=1e-5)


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_convert_writes_gltf_from_asf_amc_and_bvh(capsys, tmp_path, suffix):
    out = tmp_path / f"walk{suffix}"
    code, _, err = run(capsys, "convert", sample(ASF), sample(AMC), "--out", out, "--fps", 60)
    assert code == 0, err
    skel = load_asf(sample(ASF))
    motion = load_amc(sample(AMC), skel)
    assert_joints_follow(out, skel, motion.values[:2])
    times = next(iter(animated(read(out)).values()))[0]
    np.testing.assert_allclose(times[1], 1 / 60, rtol=1e-6)
    assert "meshes" in read(out).doc
    written = sorted(p.name for p in tmp_path.iterdir())
    assert written == (["walk.glb"] if suffix == ".glb" else ["walk.bin", "walk.gltf"])
    assert all(str(tmp_path / w) in err for w in written)  # "wrote ..." names each file
    bvh = bvh_sample("bvh_example.bvh")
    code, _, err = run(capsys, "convert", bvh, "--out", tmp_path / f"ex{suffix}", "--no-mesh")
    assert code == 0, err
    g = read(tmp_path / f"ex{suffix}")
    assert "meshes" not in g.doc
    skel, motion = load_bvh(bvh)
    times = next(iter(animated(g).values()))[0]
    np.testing.assert_allclose(times[1], motion.frame_time, rtol=1e-6)  # the BVH's own rate


def test_solve_edit_and_clean_feet_write_glb(capsys, tmp_path):
    bvh = bvh_sample("bvh_example.bvh")
    code, _, err = run(capsys, "solve", bvh, "--target", "Head", "10", "150", "0", "--out", tmp_path / "pose.glb")
    assert code == 0, err
    g = read(tmp_path / "pose.glb")
    assert next(iter(animated(g).values()))[0].tolist() == [0.0]  # one pose: one key
    asf, amc = sample(ASF), sample(AMC)
    code, _, err = run(
        capsys, "edit", asf, amc, "--frame", "10", "--target", "lhand", "0", "20", "0", "--out", tmp_path / "e.gltf"
    )
    assert code == 0, err
    assert len(next(iter(animated(read(tmp_path / "e.gltf")).values()))[0]) == 60
    code, _, err = run(capsys, "clean-feet", asf, amc, "--out", tmp_path / "c.glb")
    assert code == 0, err
    assert len(next(iter(animated(read(tmp_path / "c.glb")).values()))[0]) == 60


def test_the_viewers_save_motion_writes_glb(tmp_path):
    skel = load_asf(default_skeleton_path())
    motion = load_amc(default_motion_path(), skel)
    vp = Viewport(360, 0, 920, 720)
    c = Controller(build_state(skel, str(default_skeleton_path()), motion, str(default_motion_path()), viewport=vp), vp)
    c.apply(it.SaveMotion(str(tmp_path / "walk.glb")))
    assert c.state.error is None, c.state.error
    assert_joints_follow(tmp_path / "walk.glb", skel, motion.values[:3])
    assert len(next(iter(animated(read(tmp_path / "walk.glb")).values()))[0]) == len(motion)


EMPTY_BVH = bvh_text(
    "ROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\nEnd Site\n{\nOFFSET 0 1 0\n}\n}", []
)


@pytest.mark.parametrize(
    "argv, said",
    [
        (["convert", "{bvh}", "--out", "{tmp}/x.obj"], "ending in .bvh, .asf, .glb or .gltf"),
        (["convert", "{bvh}", "--out", "{tmp}/missing/x.glb"], "cannot write"),
        (["convert", "{bvh}", "--out", "{tmp}/missing/x.gltf"], "cannot write"),
        (["convert", "{empty}", "--out", "{tmp}/x.glb"], "has no frames"),
        (["convert", "{bvh}", "--out", "{tmp}/x.bvh", "--no-mesh"], "--no-mesh applies to glTF"),
        (["convert", "{bvh}", "--out", "{tmp}/x.glb", "--order", "XYZ"], "apply to BVH output only"),
        (["convert", "{bvh}", "--out", "{tmp}/x.glb", "--fps", "0"], "fps must be"),
        (["convert", "{bvh}", "--out", "{tmp}/x.gltf", "--amc", "{tmp}/x.amc"], "--amc"),
        (["convert", "{asf}", "{tmp}/walk.bin", "--out", "{tmp}/walk.gltf"], "refusing to overwrite an input"),
        (["solve", "{bvh}", "--target", "Head", "0", "1", "0", "--out", "{tmp}/x.gltf.txt"], "expected a .amc, .bvh"),
        (["clean-feet", "{empty}", "--out", "{tmp}/x.glb"], "no frames"),
    ],
)
def test_bad_glTF_output_is_one_error_line_and_nothing_written(capsys, tmp_path, argv, said):
    inputs = tmp_path / "in"
    inputs.mkdir()
    (inputs / "empty.bvh").write_text(EMPTY_BVH)
    amc_as_bin = tmp_path / "walk.bin"  # a motion whose name is what x.gltf's buffer would be called
    amc_as_bin.write_bytes(sample(AMC).read_bytes())
    names = {
        "bvh": bvh_sample("bvh_example.bvh"),
        "asf": sample(ASF),
        "empty": inputs / "empty.bvh",
        "tmp": tmp_path,
    }
    before = sorted(p.name for p in tmp_path.iterdir())
    code, out, err = run(capsys, *(a.format(**names) for a in argv))
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len([x for x in lines if x.startswith("error:")]) == 1 and said in lines[-1], err
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written, no temporary files
    assert amc_as_bin.read_bytes() == sample(AMC).read_bytes()
