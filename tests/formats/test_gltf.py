"""glTF 2.0 out (``ik_viewer.formats.gltf``), read back by the plain reader of ``tests/gltf_reference.py``.

Every node's world position, composed by that reader from the file alone, is
checked against an independent FK: ``tests/independent_fk.py`` for ASF/AMC
(a joint node at its bone's start, an end node at a leaf bone's end) and the
BVH.md reference of ``tests/bvh_reference.py`` for BVH (a node at each joint,
End Sites as end nodes), in metres (file units times the skeleton's
``metres_per_unit``), Y up. The container, the skin, the animation's form, the
quaternions' continuity and the body are checked on their own, and so is each
bad input: one error, nothing left behind.
"""

from __future__ import annotations

import json
import math
import os
import struct
from pathlib import Path

import numpy as np
import pytest
from bvh_reference import parse, positions
from gltf_reference import Gltf, accessor, animated, read, world_matrices, world_positions
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from independent_fk import end_points
from samples import MINI_ASF, ROOT6, ZXY, bvh_sample, bvh_text, bvh_tree, random_skeletons, sample

import ik_viewer
import ik_viewer.cli
from ik_viewer.errors import IKViewerError, SettingsError
from ik_viewer.formats.bvh import PositionRuleWarning
from ik_viewer.formats.gltf import bin_path, gltf_document, rig_nodes, write_gltf
from ik_viewer.model.fk import bone_frames
from ik_viewer.model.humanoid import CMU_METRES_PER_UNIT, metres_per_unit
from ik_viewer.model.skeleton import Motion
from ik_viewer.resources import default_motion_path, default_skeleton_path

# (kind, skeleton or BVH file, AMC): sources with plain rotations, non-identity axes and dummy bones,
# odd units, helper joints, fingers, rotations listed before positions.
SOURCES = [
    ("asf", None, None),
    ("asf", "cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc"),
    ("asf", "endorphin/skeleton.asf", "endorphin/walking.amc"),
    ("asf", "tabs/test.asf", "tabs/test.amc"),
    ("bvh", "cmu_12_01_walk.bvh", None),
    ("bvh", "bvh_test3.bvh", None),
    ("bvh", "rotation_first_root.bvh", None),
    ("bvh", "full_precision_frame_time.bvh", None),
]
TOLERANCE = 1e-5  # of the skeleton's size: float32 in the file
ASF_WALK = ("cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc")


def load(kind: str, path: str | None, amc: str | None) -> tuple[ik_viewer.Skeleton, Motion, Path]:
    if kind == "bvh":
        assert path is not None
        source = bvh_sample(path)
        return (*ik_viewer.load_bvh(source), source)
    asf = sample(path) if path else default_skeleton_path()
    skel = ik_viewer.load_asf(asf)
    return skel, ik_viewer.load_amc(sample(amc) if amc else default_motion_path(), skel), asf


def reference(kind: str, skel, motion: Motion, source: Path, frame: int) -> tuple[dict, dict]:
    """The independent FK at 0-based ``frame``: ``{joint: (3,)}`` and ``{joint: [End Site or leaf end (3,)]}``,
    file units."""
    if kind == "bvh":
        joints, values, _ = parse(source.read_text().replace("\r", "\n"))
        p, ends = positions(joints, values[frame])
        has_child = {j.parent for j in joints}
        out_ends = {j.name: list(e) if (e or i in has_child) else [p[i]] for i, (j, e) in enumerate(zip(joints, ends))}
        return {j.name: p[i] for i, j in enumerate(joints)}, out_ends
    ends = end_points(skel, motion.values[frame])
    joints = {b.name: np.array(ends[skel.bones[b.parent].name] if b.parent >= 0 else ends[b.name]) for b in skel.bones}
    leaf = {b.name: [np.array(ends[b.name])] for b in skel.bones if not skel.children(b.index)}
    return joints, leaf


def keys_to_check(n: int) -> list[int]:
    return sorted({int(round(k)) for k in np.linspace(0, n - 1, 6)})


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
@pytest.mark.parametrize("source", SOURCES, ids=lambda s: s[1] or "humanoid")
def test_every_node_sits_where_the_independent_fk_puts_it(tmp_path, source, suffix):
    kind = source[0]
    skel, motion, path = load(*source)
    out = tmp_path / f"clip{suffix}"
    write_gltf(out, skel, motion)
    g = read(out)
    scale = g.doc["scenes"][0]["extras"]["metres_per_unit"]
    assert scale == metres_per_unit(skel)  # the scale the viewer, the solver and the edits use
    nodes = g.doc["nodes"]
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    skin_joints = set(g.doc["skins"][0]["joints"])
    for key in keys_to_check(len(motion)):
        got = world_matrices(g, key)
        joints, ends = reference(kind, skel, motion, path, key)
        size = scale * float(np.ptp(np.array(list(joints.values())), axis=0).max() or 1.0)
        seen = set()
        found_ends: dict[str, list[np.ndarray]] = {}
        for i, node in enumerate(nodes):
            if i not in skin_joints:
                continue
            name = node["name"]
            if name in joints:
                np.testing.assert_allclose(got[i][:3, 3], joints[name] * scale, rtol=0, atol=TOLERANCE * size)
                seen.add(name)
            else:  # an end node, a child of its joint
                found_ends.setdefault(nodes[parent[i]]["name"], []).append(got[i][:3, 3])
        assert seen == set(joints), sorted(set(joints) ^ seen)
        for joint, want in ends.items():
            have = found_ends.get(joint, [])
            assert len(have) == len(want), joint
            for w in want:
                assert min(np.abs(h - w * scale).max() for h in have) <= TOLERANCE * size, joint


@pytest.mark.parametrize("source", [("asf", ASF_WALK[0], ASF_WALK[1]), ("bvh", "cmu_12_01_walk.bvh", None)])
def test_cmu_files_are_scaled_to_metres_and_stay_y_up(tmp_path, source):
    skel, motion, _ = load(*source)
    write_gltf(tmp_path / "w.glb", skel, motion)
    g = read(tmp_path / "w.glb")
    # CMU's unit (inches / 0.45), from the ASF's length 0.45 or from the legs of a CMU-sized BVH conversion
    assert g.doc["scenes"][0]["extras"]["metres_per_unit"] == pytest.approx(CMU_METRES_PER_UNIT)
    rest = np.array(list(world_positions(g).values()))
    height = float(np.ptp(rest[:, 1]))
    assert 1.2 < height < 2.0  # a person, in metres, standing along +Y (a T pose: arms out along x)
    assert height > 3 * float(np.ptp(rest[:, 2]))


def test_nodes_skin_and_animation_follow_the_files_joints(tmp_path):
    skel, motion, path = load("bvh", "cmu_12_01_walk.bvh", None)
    write_gltf(tmp_path / "w.gltf", skel, motion, mesh=False)
    g = read(tmp_path / "w.gltf")
    doc = g.doc
    names = [n["name"] for n in doc["nodes"]]
    joints = [j.name for j in parse(path.read_text().replace("\r", "\n"))[0]]
    assert [n for n in names if not n.endswith("_end")] == joints  # one node per joint, as named, in file order
    assert len(names) == len(joints) + sum(1 for n in names if n.endswith("_end"))
    assert "meshes" not in doc and doc["scenes"][0]["nodes"] == [0]
    # rest: no rotation on any node; the skin holds every node, each bound where it sits at rest
    assert not any("rotation" in n or "scale" in n or "matrix" in n for n in doc["nodes"])
    skin = doc["skins"][0]
    assert skin["joints"] == list(range(len(names))) and skin["skeleton"] == 0
    ibm = accessor(g, skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)
    rest = world_matrices(g)
    for k in skin["joints"]:
        np.testing.assert_allclose(ibm[k] @ rest[k], np.eye(4), rtol=0, atol=1e-6)
    # one animation at the clip's own rate, from 0 s, LINEAR
    (anim,) = doc["animations"]
    channels = animated(g)
    assert {i for _, _, i in channels.values()} == {"LINEAR"}
    times = next(iter(channels.values()))[0]
    np.testing.assert_allclose(times, np.arange(len(motion)) * motion.frame_time, rtol=0, atol=1e-6)
    assert times[0] == 0.0 and len(set(s["input"] for s in anim["samplers"])) == 1
    rotated = {names[n] for n, p in channels if p == "rotation"}
    assert rotated == {b.name for b in skel.bones if any(d[0] == "r" for d in b.dofs)}
    assert {names[n] for n, p in channels if p == "translation"} == {"Hips"}  # only the root has positions


def test_an_amc_is_keyed_at_120_fps_unless_told(tmp_path):
    skel, motion, _ = load("asf", None, None)
    write_gltf(tmp_path / "a.glb", skel, motion[0])  # one pose: one key at 0 s
    for fps, step in ((None, 1 / 120), (30.0, 1 / 30)):
        write_gltf(tmp_path / "b.glb", skel, motion, fps=fps)
        times = next(iter(animated(read(tmp_path / "b.glb")).values()))[0]
        np.testing.assert_allclose(times[:3], [0.0, step, 2 * step], rtol=1e-7)
    one = next(iter(animated(read(tmp_path / "a.glb")).values()))[0]
    assert one.tolist() == [0.0]


def test_quaternions_are_unit_and_never_flip_sign_between_frames(tmp_path, write):
    skel = ik_viewer.load_asf(write("mini.asf", MINI_ASF))
    n = 400
    values = np.zeros((n, skel.n_dofs))
    turn = np.linspace(0.0, 6 * math.pi, n)  # three whole turns: q(θ) and q(θ + 2π) have opposite signs
    values[:, skel.dof_index("upper", "rx")] = turn
    values[:, skel.dof_index("upper", "rz")] = 0.3 * np.sin(turn)
    values[:, skel.dof_index("root", "ry")] = -turn
    motion = Motion(values, np.arange(1, n + 1), frame_time=0.01)
    write_gltf(tmp_path / "m.glb", skel, motion, metres_per_unit=1.0)
    g = read(tmp_path / "m.glb")
    channels = animated(g)
    rotations = [v for (_, p), (_, v, _) in channels.items() if p == "rotation"]
    assert len(rotations) == 3  # root, upper, lower
    for q in rotations:
        np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
        assert q[0, 3] >= 0
        assert (np.sum(q[1:] * q[:-1], axis=1) > 0).all()  # neighbours on one side: no flips
    # and the keys are the motion's rotations: the lower bone's end where FK puts it
    fr = bone_frames(skel, values)
    for key in (0, 133, 399):
        np.testing.assert_allclose(world_positions(g, key)["lower_end"], fr.end_world[key, 2], atol=1e-5)


def test_position_channels_below_the_root_become_translation_channels(tmp_path, write):
    text = bvh_text(
        bvh_tree(("Hips", "0 0 0", ROOT6, [("Slide", "0 5 0", ROOT6, "0 3 0"), ("Still", "2 0 0", ZXY, "1 0 0")])),
        ["0 10 0 0 0 0 0 5 0 0 0 0 10 0 0", "1 10 0 30 0 0 2 6 0 0 45 0 0 0 20", "2 11 0 60 0 0 -1 4 1 0 90 0 0 0 40"],
    )
    path = write("slide.bvh", text)
    with pytest.warns(PositionRuleWarning, match="replacing OFFSET"):  # Slide's channels are whole positions
        skel, motion = ik_viewer.load_bvh(path)
    write_gltf(tmp_path / "s.glb", skel, motion, metres_per_unit=1.0)
    g = read(tmp_path / "s.glb")
    names = [n["name"] for n in g.doc["nodes"]]
    moved = {names[n] for n, p in animated(g) if p == "translation"}
    assert moved == {"Hips", "Slide"}
    joints = parse(text)[0]
    for key in range(3):
        want, ends = positions(joints, parse(text)[1][key])
        got = world_positions(g, key)
        for i, j in enumerate(joints):
            np.testing.assert_allclose(got[j.name], want[i], atol=1e-5)
            if ends[i]:
                np.testing.assert_allclose(got[f"{j.name}_end"], ends[i][0], atol=1e-5)


ROOT_DOFS = st.sampled_from([("tx", "ty", "tz", "rx", "ry", "rz"), ("ry", "tx", "tz"), ()])
BONE_DOFS = st.lists(st.sampled_from(["rx", "ry", "rz", "tx", "ty", "tz", "l"]), max_size=4, unique=True)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(skel=random_skeletons(6, ROOT_DOFS, BONE_DOFS), data=st.data())
def test_any_skeleton_and_pose_reads_back_where_fk_puts_it(tmp_path, skel, data):
    """Axis frames in any order, translations and stretches on any bone: FK's starts and ends, node by node."""
    n = 3
    values = np.array(data.draw(st.lists(st.floats(-2, 2), min_size=n * skel.n_dofs, max_size=n * skel.n_dofs)))
    values = values.reshape(n, skel.n_dofs)
    motion = Motion(values, np.arange(1, n + 1), frame_time=0.5)
    out = tmp_path / "r.glb"
    write_gltf(out, skel, motion, metres_per_unit=1.0)
    g = read(out)
    fr = bone_frames(skel, values)
    nodes = rig_nodes(skel)
    assert [x["name"] for x in g.doc["nodes"][: len(nodes)]] == [x.name for x in nodes]
    size = max(1.0, float(np.ptp(np.concatenate([fr.start_world, fr.end_world], axis=1), axis=1).max()))
    for key in range(n):
        got = world_matrices(g, key)
        for i, node in enumerate(nodes):
            want = fr.end_world[key, node.bone] if node.is_end else fr.start_world[key, node.bone]
            np.testing.assert_allclose(got[i][:3, 3], want, rtol=0, atol=2e-6 * size)
            if not node.is_end:  # and the joint turns as the bone does
                np.testing.assert_allclose(got[i][:3, :3], fr.G_world_bone[key, node.bone], rtol=0, atol=2e-6)


def test_the_body_is_a_closed_box_per_bone_with_outward_normals_weighted_to_its_joint(tmp_path):
    skel, motion, _ = load("asf", None, None)
    write_gltf(tmp_path / "b.glb", skel, motion)
    g = read(tmp_path / "b.glb")
    (mesh,) = g.doc["meshes"]
    (prim,) = mesh["primitives"]
    assert len(g.doc["materials"]) == 1 and prim["material"] == 0 and prim.get("mode", 4) == 4
    body = [i for i, n in enumerate(g.doc["nodes"]) if "mesh" in n]
    assert len(body) == 1 and g.doc["nodes"][body[0]]["skin"] == 0 and body[0] in g.doc["scenes"][0]["nodes"]
    attrs = prim["attributes"]
    pos, nor = accessor(g, attrs["POSITION"]), accessor(g, attrs["NORMAL"])
    joints, weights = accessor(g, attrs["JOINTS_0"]).astype(int), accessor(g, attrs["WEIGHTS_0"])
    tri = accessor(g, prim["indices"]).astype(int).reshape(-1, 3)
    np.testing.assert_allclose(np.linalg.norm(nor, axis=1), 1.0, atol=1e-6)
    a, b, c = pos[tri[:, 0]], pos[tri[:, 1]], pos[tri[:, 2]]
    assert (np.einsum("ij,ij->i", np.cross(b - a, c - a), nor[tri[:, 0]]) > 0).all()  # counter-clockwise outside
    assert (weights[:, 0] == 1).all() and (weights[:, 1:] == 0).all()
    assert len(tri) % 12 == 0 and len(pos) == len(tri) // 12 * 24  # boxes: 12 triangles, 24 vertices each
    # every box hangs from the joint it is weighted to: its bind-pose vertices start there
    nodes = g.doc["nodes"]
    rest = world_positions(g)
    names = [n["name"] for n in nodes]
    boxes = pos.reshape(-1, 24, 3)
    owners = joints[:, 0].reshape(-1, 24)
    assert (owners == owners[:, :1]).all()
    size = float(np.ptp(np.array(list(rest.values())), axis=0).max())
    for box, owner in zip(boxes, owners[:, 0]):
        near = np.sort(np.linalg.norm(box - rest[names[owner]], axis=1))
        # the box's end at the joint: corners (three faces' each) at √2 times its half-width, at most 2.5 % of the size
        assert near[11] - near[0] < 1e-6 and near[0] <= math.sqrt(2) * 0.025 * size + 1e-6
    n_segments = sum(
        1 for i, n in enumerate(nodes) for c in n.get("children", []) if np.any(nodes[c].get("translation", 0))
    )
    assert len(boxes) <= n_segments and len(boxes) >= len(skel.bones) - 5


def test_the_containers(tmp_path):
    skel, motion, _ = load("asf", None, None)
    write_gltf(tmp_path / "a.glb", skel, motion)
    data = (tmp_path / "a.glb").read_bytes()
    magic, version, length = struct.unpack_from("<4sII", data)
    assert (magic, version, length) == (b"glTF", 2, len(data))
    g = read(tmp_path / "a.glb")
    assert "uri" not in g.doc["buffers"][0] and g.doc["asset"]["version"] == "2.0"
    assert g.doc["buffers"][0]["byteLength"] <= len(g.buffers[0])
    out = tmp_path / "my walk.GLTF"
    write_gltf(out, skel, motion)
    doc = json.loads(out.read_text(encoding="utf-8"))
    assert doc["buffers"][0]["uri"] == "my%20walk.bin" and bin_path(out) == tmp_path / "my walk.bin"
    assert doc["buffers"][0]["byteLength"] == (tmp_path / "my walk.bin").stat().st_size
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.glb", "my walk.GLTF", "my walk.bin"]
    # the same document in memory
    mem, pieces = gltf_document(skel, motion, name="my walk", bin_uri="my%20walk.bin")
    assert mem == doc and b"".join(pieces) == (tmp_path / "my walk.bin").read_bytes()
    assert oct((tmp_path / "a.glb").stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@pytest.mark.parametrize(
    "name, make, said",
    [
        ("x.gltf.txt", lambda s, m: m, "expected a .glb or .gltf"),
        ("x.glb", lambda s, m: Motion(np.zeros((0, s.n_dofs)), np.zeros(0, dtype=np.int64)), "no frames"),
        ("x.glb", lambda s, m: Motion(np.zeros((2, 3)), np.arange(2)), "values per frame"),
        ("x.gltf", lambda s, m: Motion(np.full((2, s.n_dofs), np.nan), np.arange(2)), "not finite"),
        ("x.glb", lambda s, m: Motion(m.values[:2] * 1e300, np.arange(2)), "float32"),
    ],
)
def test_bad_input_is_one_error_and_nothing_is_written(tmp_path, name, make, said):
    skel, motion, _ = load("asf", None, None)
    with pytest.raises(IKViewerError, match=said):
        write_gltf(tmp_path / name, skel, make(skel, motion))
    assert not list(tmp_path.iterdir())


def test_bad_settings_and_an_unwritable_folder_leave_nothing(tmp_path):
    skel, motion, _ = load("asf", None, None)
    with pytest.raises(SettingsError, match="fps"):
        write_gltf(tmp_path / "x.glb", skel, motion, fps=0)
    with pytest.raises(SettingsError, match="metres_per_unit"):
        write_gltf(tmp_path / "x.glb", skel, motion, metres_per_unit=-1)
    with pytest.raises(IKViewerError, match="distinct float32 key times"):
        write_gltf(tmp_path / "x.glb", skel, motion, fps=1e46)  # 1/fps is a float64, but every key would be at 0 s
    with pytest.raises(IKViewerError, match="cannot write"):
        write_gltf(tmp_path / "missing" / "x.gltf", skel, motion)
    assert not list(tmp_path.iterdir())


def test_a_gltf_and_its_bin_are_written_both_or_neither(tmp_path):
    skel, motion, _ = load("asf", None, None)
    out = tmp_path / "w.gltf"
    out.write_text("old")
    (tmp_path / "w.bin").mkdir()  # the .bin cannot be replaced: the .gltf must stay as it was
    with pytest.raises(IKViewerError, match="w.bin"):
        write_gltf(out, skel, motion)
    assert out.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w.bin", "w.gltf"]  # no temporary files left


NOT_UTF8 = os.fsdecode(b"walk \xff\xfe\\1")  # a file name's bytes that are not UTF-8, and a backslash


def test_a_file_name_that_is_not_utf8_is_kept_in_the_json_visibly_and_losslessly(tmp_path):
    import codecs

    source = tmp_path / f"{NOT_UTF8}.bvh"  # the BVH's skeleton is named after its file
    source.write_bytes(bvh_sample("bvh_example.bvh").read_bytes())
    skel, motion = ik_viewer.load_bvh(source)
    out = tmp_path / f"{NOT_UTF8}.glb"
    write_gltf(out, skel, motion)
    g = read(out)  # valid UTF-8 JSON
    want = "walk \\xff\\xfe\\\\1"
    assert g.doc["animations"][0]["name"] == want and g.doc["scenes"][0]["name"] == want
    assert g.doc["skins"][0]["name"] == want
    assert codecs.escape_decode(want.encode("utf-8"))[0] == os.fsencode(NOT_UTF8)  # reads back to the bytes
    plain = tmp_path / "plain walk é.glb"
    write_gltf(plain, skel, motion)
    assert read(plain).doc["animations"][0]["name"] == "plain walk é"  # Unicode names stay as they are


def test_a_gltf_whose_bin_name_is_not_utf8_is_refused_in_one_line(tmp_path, capsys):
    skel, motion, _ = load("asf", None, None)
    with pytest.raises(IKViewerError, match="not UTF-8"):
        write_gltf(tmp_path / f"{NOT_UTF8}.gltf", skel, motion)
    assert not list(tmp_path.iterdir())
    code = ik_viewer.cli.main(
        ["convert", str(default_skeleton_path()), str(default_motion_path()), "--out"]
        + [str(tmp_path / f"{NOT_UTF8}.gltf")]
    )
    err = capsys.readouterr().err.splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("error: ") and "not UTF-8" in err[0]
    assert not list(tmp_path.iterdir())


def _long_walk(n_frames: int) -> tuple[ik_viewer.Skeleton, Motion]:
    """The 24-joint BVH sample, its frames repeated to ``n_frames``."""
    skel, motion = ik_viewer.load_bvh(bvh_sample("bvh_example.bvh"))
    values = np.resize(motion.values, (n_frames, skel.n_dofs))
    return skel, Motion(values, np.arange(1, n_frames + 1), motion.frame_time)


def test_a_long_clip_is_written_within_twice_its_size_in_memory(tmp_path):
    """The animation goes a block of frames at a time into the arrays the file holds: the writer's
    peak (tracemalloc, the motion already in memory) is within 2x the output's size."""
    import tracemalloc

    skel, motion = _long_walk(30_000)
    out = tmp_path / "long.glb"
    tracemalloc.start()
    try:
        write_gltf(out, skel, motion, mesh=False)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    size = out.stat().st_size
    assert size > 10e6 and peak <= 2 * size, f"peak {peak / 1e6:.1f} MB for a {size / 1e6:.1f} MB file"
    g = read(out)
    assert accessor(g, g.doc["animations"][0]["samplers"][0]["input"]).shape[0] == 30_000


def test_blocks_of_frames_join_exactly(tmp_path, monkeypatch):
    """Computed in blocks (quaternions kept on one side across a block's edge) or whole: the same bytes."""
    from ik_viewer.formats.gltf import _rig

    skel, motion = _long_walk(1000)
    whole_doc, whole = gltf_document(skel, motion)
    monkeypatch.setattr(_rig, "BLOCK_BONE_FRAMES", 7 * len(skel.bones))  # blocks of 7 frames
    doc, pieces = gltf_document(skel, motion)
    assert doc == whole_doc and b"".join(pieces) == b"".join(whole)
    g = Gltf(doc, [b"".join(pieces)])
    for sampler in doc["animations"][0]["samplers"]:
        q = accessor(g, sampler["output"])
        if q.shape[1] == 4:  # a rotation: never a sign flip, at the blocks' edges either
            assert (np.sum(q[1:] * q[:-1], axis=-1) >= 0).all()


def test_the_skinned_joint_limit_is_checked_before_any_heavy_work(tmp_path, monkeypatch):
    from ik_viewer.formats.gltf import _rig, _write

    def heavy(*args, **kwargs):
        raise AssertionError("heavy work ran before the joint limit was checked")

    for module, name in ((_write.humanoid, "metres_per_unit"), (_write, "build_rig"), (_rig, "bone_frames")):
        monkeypatch.setattr(module, name, heavy)
    skel, motion, _ = load("asf", None, None)
    n_nodes = len(rig_nodes(skel))
    monkeypatch.setattr(_write, "MAX_SKINNED_JOINTS", n_nodes - 1)
    with pytest.raises(IKViewerError, match=f"can address {n_nodes - 1} joints and this skeleton has {n_nodes} nodes"):
        write_gltf(tmp_path / "x.glb", skel, motion)
    assert not list(tmp_path.iterdir())


def test_65537_nodes_with_a_mesh_are_refused_in_one_line_before_the_work(tmp_path, monkeypatch, capsys):
    from samples import end_sites_bvh

    from ik_viewer.formats.gltf import _write

    source = tmp_path / "sites.bvh"
    source.write_text(end_sites_bvh(65_536))  # the root and 65,536 End Sites: 65,537 nodes

    def heavy(*args, **kwargs):
        raise AssertionError("heavy work ran before the joint limit was checked")

    monkeypatch.setattr(_write.humanoid, "metres_per_unit", heavy)
    monkeypatch.setattr(_write, "build_rig", heavy)
    code = ik_viewer.cli.main(["convert", str(source), "--out", str(tmp_path / "x.glb")])
    err = capsys.readouterr().err.splitlines()
    assert code == 2 and err == [
        "error: a skinned mesh can address 65536 joints and this skeleton has 65537 nodes; "
        "write it without the mesh (--no-mesh, mesh=False)"
    ]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sites.bvh"]
