"""A motion written into a character's own glTF file (``formats/gltf/_into.py``, ``retarget --to CHARACTER``,
``convert --into``): the file kept whole, the new animation's joints where FK puts them (read back by the
independent ``gltf_reference``), the feet by the mesh, and every refusal one error with nothing written."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from cli_run import fails_once, run
from folders import leftovers, snapshot
from gltf_reference import accessor, read, world_matrices, world_matrices_at
from retarget_measures import RIGS, planted, points_from_asf, sole
from samples import character_sample, rig_sample, sample

import ik_viewer
from ik_viewer.edit.retarget import retarget
from ik_viewer.errors import IKViewerError
from ik_viewer.formats.gltf import (
    feet_lowest,
    feet_mesh,
    load_gltf,
    lowest_foot_vertex,
    rest_soles,
    sole_heights,
    write_into,
)
from ik_viewer.model.fk import bone_frames
from ik_viewer.model.humanoid import find_humanoid
from ik_viewer.model.skeleton import Motion

ASF, AMC = "cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc"
KAYKIT = "KayKit_Mannequin/manny_med_mod.gltf"
KEPT = ("nodes", "meshes", "materials", "textures", "images", "samplers", "skins")


def wiggle(skel, frames: int = 6) -> Motion:
    """A motion that turns every rotation DOF and moves the root (a character without an animation of its own)."""
    values = np.zeros((frames, skel.n_dofs))
    t = np.linspace(0.0, 1.0, frames)[:, None]
    rot = skel.rotation_mask()
    values[:, rot] = 20.0 * np.sin(3.0 * t + np.arange(rot.sum())[None, :])  # degrees: glTF skeletons are
    root = skel.bones[0]
    values[:, [root.dof_start + k for k, d in enumerate(root.dofs) if d.startswith("t")]] = 0.1 * t
    if skel.angle_unit == "deg":
        return Motion(values, np.arange(1, frames + 1), frame_time=1 / 30)
    values[:, rot] = np.radians(values[:, rot])
    return Motion(values, np.arange(1, frames + 1), frame_time=1 / 30)


def joints_as_read(path: Path, animation: int, frame_time: float, frames: int) -> dict[int, np.ndarray]:
    """``{node: (frames, 3)}`` every node's world position at each frame's key, by the reference reader."""
    g = read(path)
    out: dict[int, list] = {}
    for f in range(frames):
        W = world_matrices_at(g, f * frame_time, animation)
        assert W is not None
        for n, m in W.items():
            out.setdefault(n, []).append(m[:3, 3])
    return {n: np.array(v) for n, v in out.items()}


def assert_written_whole(character: Path, out: Path) -> None:
    """Every object of the character kept (the same counts and JSON but for where its bytes now are), every
    accessor's and image's bytes identical."""
    a, b = read(character), read(out)
    for key in KEPT:
        assert len(b.doc.get(key, [])) == len(a.doc.get(key, [])), key
    for key in ("meshes", "materials", "textures", "samplers", "skins", "extensionsUsed", "extensionsRequired"):
        assert b.doc.get(key) == a.doc.get(key), key
    for k, (na, nb) in enumerate(zip(a.doc["nodes"], b.doc["nodes"])):
        for field in set(na) | set(nb):
            if field not in ("translation", "rotation", "scale", "matrix"):
                assert na.get(field) == nb.get(field), (k, field)
    for k, acc in enumerate(a.doc.get("accessors", [])):
        assert b.doc["accessors"][k] == acc
        if acc.get("bufferView") is not None:
            np.testing.assert_array_equal(accessor(b, k), accessor(a, k))
            va, vb = a.doc["bufferViews"][acc["bufferView"]], b.doc["bufferViews"][acc["bufferView"]]
            assert va["byteLength"] == vb["byteLength"] and va.get("byteStride") == vb.get("byteStride")
            raw_a = a.buffers[va["buffer"]][va.get("byteOffset", 0) : va.get("byteOffset", 0) + va["byteLength"]]
            raw_b = b.buffers[vb["buffer"]][vb.get("byteOffset", 0) : vb.get("byteOffset", 0) + vb["byteLength"]]
            assert raw_a == raw_b  # vertex data byte for byte
    for k, image in enumerate(a.doc.get("images", [])):
        if "uri" in image and not image["uri"].startswith("data:"):
            view = b.doc["bufferViews"][b.doc["images"][k]["bufferView"]]
            data = b.buffers[0][view["byteOffset"] : view["byteOffset"] + view["byteLength"]]
            assert data == (character.parent / image["uri"]).read_bytes()
            assert b.doc["images"][k]["mimeType"] == "image/png"


@pytest.mark.parametrize(("name", "suffix"), [("CesiumMan.glb", ".glb"), (KAYKIT, ".gltf"), (KAYKIT, ".glb")])
def test_a_motion_goes_into_the_characters_file_with_everything_kept(tmp_path, name, suffix):
    path = character_sample(name)
    skel, own, info = load_gltf(path)
    motion = own if own is not None else wiggle(skel)
    out = tmp_path / f"out{suffix}"
    written = write_into(out, path, skel, motion, name="walk")
    # only the output (and its .bin) is written, and it stands alone: moved elsewhere, it still reads
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([out.name] + (["out.bin"] if suffix == ".gltf" else []))
    assert_written_whole(path, out)
    g = read(out)
    assert [a.get("name", "") for a in g.doc["animations"]] == [*info.animations, "walk"]
    assert written.index == len(info.animations) and written.animation == "walk"
    assert g.doc["animations"][-1]["extras"]["frame_time_s"] == motion.frame_time
    # the new animation's joints, composed by the reference reader, where FK of the motion puts them
    k = len(info.animations)
    at = joints_as_read(out, k, motion.frame_time, len(motion))
    fk = bone_frames(skel, motion.values).start_world
    size = float(np.ptp(fk[0, [skel.index(b) for b in info.bone_nodes]], axis=0).max())
    for bone, node in info.bone_nodes.items():
        np.testing.assert_allclose(at[node], fk[:, skel.index(bone)], rtol=0, atol=1e-6 * size)
    # and our reader reads it back: the same motion at the same rate
    other = tmp_path / "moved"
    other.mkdir()
    for p in tmp_path.iterdir():
        if p.is_file():
            shutil.move(p, other / p.name)
    back, read_motion, back_info = load_gltf(other / out.name, animation="walk")
    assert back_info.rate == "keys" and read_motion.frame_time == motion.frame_time
    got = bone_frames(back, read_motion.values).start_world
    for bone in info.bone_nodes:
        np.testing.assert_allclose(got[:, back.index(bone)], fk[:, skel.index(bone)], rtol=0, atol=1e-6 * size)


def test_the_characters_own_animations_are_kept_and_a_name_is_made_unique(tmp_path):
    path = character_sample("Kenney_platformer_character.glb")  # four animations, no skin
    skel, motion, info = load_gltf(path, animation="walk")
    w = write_into(tmp_path / "a.glb", path, skel, motion, name="walk")
    assert w.animation == "walk 2" and w.kept_animations == 4
    names = [a["name"] for a in read(tmp_path / "a.glb").doc["animations"]]
    assert names == ["static", "idle", "walk", "jump", "walk 2"]
    # the kept ones read as before
    for k in range(4):
        _, m0, _ = load_gltf(path, animation=k)
        _, m1, _ = load_gltf(tmp_path / "a.glb", animation=k)
        np.testing.assert_array_equal(m0.values, m1.values)
    w = write_into(tmp_path / "b.glb", path, skel, motion, name="walk", replace_animations=True)
    assert w.animation == "walk" and [a["name"] for a in read(tmp_path / "b.glb").doc["animations"]] == ["walk"]


def test_properties_other_animations_key_are_held_at_rest(tmp_path):
    # CesiumMan's own walk keys every joint's scale: the new clip holds each at its rest value (one key)
    path = character_sample("CesiumMan.glb")
    skel, motion, _ = load_gltf(path)
    w = write_into(tmp_path / "a.glb", path, skel, motion, name="again")
    g = read(tmp_path / "a.glb")
    anim = g.doc["animations"][-1]
    scales = [c for c in anim["channels"] if c["target"]["path"] == "scale"]
    assert w.held == len(scales) > 0
    for c in scales:
        node = g.doc["nodes"][c["target"]["node"]]
        np.testing.assert_array_equal(
            accessor(g, anim["samplers"][c["sampler"]]["output"])[0], node.get("scale", [1, 1, 1])
        )


def test_refusals_say_one_thing_and_write_nothing(tmp_path):
    folder = tmp_path / "kaykit"
    shutil.copytree(character_sample(KAYKIT).parent, folder)
    character = folder / "manny_med_mod.gltf"
    skel, _, _ = load_gltf(character)
    motion = wiggle(skel)
    before = snapshot(folder)
    with pytest.raises(IKViewerError, match="is the character"):
        write_into(character, character, skel, motion)
    with pytest.raises(IKViewerError, match="a file of the character"):
        write_into(folder / "manny_med_mod.GLTF", character, skel, motion)  # its .bin is the character's
    other, other_motion = ik_viewer.load_bvh(rig_sample("gan_Joe_Walk-In-Circle.bvh"))
    with pytest.raises(IKViewerError, match="has no bone for the character's joints"):
        write_into(folder / "x.glb", character, other, other_motion)
    with pytest.raises(IKViewerError, match="no frames"):
        write_into(folder / "x.glb", character, skel, Motion(np.zeros((0, skel.n_dofs)), np.zeros(0, dtype=int)))
    assert snapshot(folder) == before and not leftovers(folder)


def test_the_soles_are_the_lowest_vertices_of_each_foot_at_rest():
    # KayKit is bound at rest: a vertex's rest place is its POSITION; its foot's vertices are those whose
    # heaviest joint is foot.l/toes.l (left) or foot.r/toes.r (right), read here by the reference reader
    path = character_sample(KAYKIT)
    skel, _, _ = load_gltf(path)
    g = read(path)
    names = [g.doc["nodes"][j]["name"] for j in g.doc["skins"][0]["joints"]]
    lows = {"left": np.inf, "right": np.inf}
    for mesh in g.doc["meshes"]:
        for prim in mesh["primitives"]:
            pos = accessor(g, prim["attributes"]["POSITION"])
            joints = accessor(g, prim["attributes"]["JOINTS_0"]).astype(int)
            heaviest = joints[np.arange(len(joints)), np.argmax(accessor(g, prim["attributes"]["WEIGHTS_0"]), axis=1)]
            for side, s in (("left", "l"), ("right", "r")):
                mine = np.isin([names[j] for j in heaviest], [f"foot.{s}", f"toes.{s}"])
                if mine.any():
                    lows[side] = min(lows[side], float(pos[mine, 1].min()))
    got = sole_heights(path, skel)
    assert got == pytest.approx(lows, abs=1e-6)
    assert all(abs(v) < 0.001 for v in got.values())  # it stands on y = 0
    fk = bone_frames(skel, skel.rest_pose().values)
    assert fk.end_world[skel.index("foot.l"), 1] > got["left"] + 0.02  # 2.6 cm above: the joints are not the sole


def test_each_foots_lowest_vertex_at_each_frame_is_the_skinned_meshs():
    # CesiumMan's own walk, skinned here by the reference reader (each vertex: its weights over the joints'
    # world matrices at the frame's key times their inverse bind matrices); a foot's vertices are those whose
    # heaviest joint is the foot's joint or one below it
    path = character_sample("CesiumMan.glb")
    skel, motion, info = load_gltf(path)
    feet = feet_mesh(path, skel)
    frames = np.arange(0, len(motion), 7)
    got = feet_lowest(feet, motion.values[frames])
    g = read(path)
    skin = g.doc["skins"][0]
    ibm = accessor(g, skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)  # column-major
    names = [g.doc["nodes"][j]["name"] for j in skin["joints"]]
    h = find_humanoid(skel)
    for side in ("left", "right"):
        below = {skel.bones[b].name for b in skel.subtree(h.roles[f"{side}_foot"])}
        want = np.full(len(frames), np.inf)
        for mesh in g.doc["meshes"]:
            for prim in mesh["primitives"]:
                pos = accessor(g, prim["attributes"]["POSITION"])
                pos = np.c_[pos, np.ones(len(pos))]
                joints = accessor(g, prim["attributes"]["JOINTS_0"]).astype(int)
                weights = accessor(g, prim["attributes"]["WEIGHTS_0"])
                heaviest = joints[np.arange(len(joints)), np.argmax(weights, axis=1)]
                mine = np.isin([names[j] for j in heaviest], list(below))
                for k, f in enumerate(frames):
                    W = world_matrices(g, key=int(f))  # frame f is the f-th key (CesiumMan keys at 24 fps)
                    J = np.array([W[j] for j in skin["joints"]]) @ ibm
                    v = np.einsum("nk,nkij,nj->ni", weights[mine], J[joints[mine]], pos[mine])
                    want[k] = min(want[k], float((v[:, 1] / weights[mine].sum(axis=1)).min()))
        assert np.isfinite(want).all()
        assert got[side] == pytest.approx(want, abs=1e-5), side
    assert float(np.ptp(got["left"])) > 0.05  # the walk lifts the foot: the heights move
    assert rest_soles(feet) == sole_heights(path, skel)


# ---- the command line -----------------------------------------------------------------------------------------


def test_retarget_onto_a_character_writes_its_file_with_the_walk(capsys, tmp_path):
    path = character_sample("CesiumMan.glb")
    out = tmp_path / "walk_on_cesium.glb"
    code, stdout, err = run(capsys, "retarget", sample(ASF), sample(AMC), "--to", path, "--out", out, "--json")
    assert code == 0, err
    report = json.loads(stdout)
    assert report["animation"] == "07_05-walk" and report["frames"] == 60
    assert_written_whole(path, out)
    code, stdout, _ = run(capsys, "fk", out, "--animation", "07_05-walk", "--frame", "1", "--json")
    assert code == 0
    said = json.loads(stdout)["animation"]
    assert said["name"] == "07_05-walk" and said["fps"] == pytest.approx(120.0) and said["frames"] == 60
    # the walk's feet stand by the mesh: on the source's planted frames (the independent detector of
    # retarget_measures) the lowest foot vertex is on the source's floor within 2 cm, where by the joints alone
    # (CesiumMan's toe joints 2.1 cm above its mesh's sole) and by the soles at rest alone (a pitched foot's heel
    # and toes below them) it goes more than 3 cm into it
    skel, walk, _ = load_gltf(out, animation="07_05-walk")
    src = ik_viewer.load_asf(sample(ASF))
    src_motion = ik_viewer.load_amc(sample(AMC), src)
    points = points_from_asf(RIGS["cmu_asf"], src, src_motion.values)
    masks = planted(points, 120.0)
    either = masks["l"] | masks["r"]
    floor = float(np.median(np.concatenate([sole(points, p)[masks[p]] for p in "lr"])))
    feet = feet_mesh(path, skel)
    by_mesh = lowest_foot_vertex(feet, walk.values)[either] - floor
    assert np.abs(by_mesh).max() < 0.02, by_mesh
    by_joints = lowest_foot_vertex(feet, retarget(src, src_motion, skel)[0].values)[either] - floor
    at_rest = retarget(src, src_motion, skel, target_soles=rest_soles(feet))[0].values
    assert by_joints.min() < -0.03 and (lowest_foot_vertex(feet, at_rest)[either] - floor).min() < -0.03
    code, _, err = run(capsys, "retarget", sample(ASF), sample(AMC), "--to", path, "--out", tmp_path / "r.glb",
                       "--replace-animations")  # fmt: skip
    assert code == 0 and [a["name"] for a in read(tmp_path / "r.glb").doc["animations"]] == ["07_05-walk"]
    one = fails_once(capsys, "retarget", sample(ASF), sample(AMC), "--to", path, "--out", tmp_path / "x.bvh",
                     "--replace-animations")  # fmt: skip
    assert "--replace-animations applies to a glTF character" in one


@pytest.mark.filterwarnings("ignore::ik_viewer.formats.bvh.PositionRuleWarning")
def test_a_quadruped_character_opens_everywhere_and_retarget_refuses_it(capsys, tmp_path):
    crab = tmp_path / "crab.glb"  # the crab rig as a glTF character (a skin, a mesh, an animation)
    assert run(capsys, "convert", rig_sample("gan_Crabnew_Crab-dance-long.bvh"), "--out", crab)[0] == 0
    assert run(capsys, "fk", crab, "--frame", "1", "--json")[0] == 0
    before = snapshot(tmp_path)
    one = fails_once(capsys, "retarget", sample(ASF), sample(AMC), "--to", crab, "--out", tmp_path / "o.glb")
    assert "retargeting needs two humanoids" in one and "crab.glb is not a humanoid" in one
    assert snapshot(tmp_path) == before


@pytest.mark.filterwarnings("ignore::ik_viewer.formats.bvh.PositionRuleWarning")  # as written: BVH.md's rule
@pytest.mark.parametrize("name", ["CesiumMan.glb", "SimpleSkin.gltf", "Kenney_platformer_character.glb"])
def test_gltf_to_bvh_and_back_into_the_character_keeps_every_joint(capsys, tmp_path, name):
    path = character_sample(name)
    assert run(capsys, "convert", path, "--out", tmp_path / "a.bvh")[0] == 0
    code, _, err = run(capsys, "convert", tmp_path / "a.bvh", "--into", path, "--out", tmp_path / "b.glb")
    assert code == 0, err
    skel, motion, info = load_gltf(path)
    back, back_motion, back_info = load_gltf(tmp_path / "b.glb", animation="a")
    assert back_info.animations[-1] == "a" and len(back_motion) == len(motion)
    at = joints_as_read(tmp_path / "b.glb", len(info.animations), motion.frame_time, len(motion))
    fk = bone_frames(skel, motion.values).start_world
    rest = fk[0, [skel.index(b) for b in info.bone_nodes]]
    size = max(float(np.ptp(rest, axis=0).max()), 1e-3)
    worst = max(float(np.abs(at[n] - fk[:, skel.index(b)]).max()) for b, n in info.bone_nodes.items())
    assert worst <= 1e-6 * size, (worst, size)
    one = fails_once(capsys, "convert", tmp_path / "a.bvh", "--into", path, "--out", tmp_path / "c.bvh")
    assert "--into writes the character's own glTF file" in one
