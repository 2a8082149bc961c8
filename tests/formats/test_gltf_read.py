"""glTF 2.0 and VRM in (``ik_viewer.formats.gltf.load_gltf``).

Every joint the reader places is checked against the world matrices that the plain
reader of ``tests/gltf_reference.py`` (straight from the specification, no code shared)
composes from the file alone: at rest, and at every key of the animation read. Small
files built here cover each feature (sampler kinds, keys at different times, sparse and
normalized accessors, matrices, nodes between joints, several skins, data URIs, VRM 0.x
and 1.0); the real characters of ``../shared/characters`` open, and the project's own
export reads back exactly. Each hostile file is one ParseError whose place is its JSON
Pointer, and through the command line one ``error:`` line and status 2.
"""

from __future__ import annotations

import base64
import json
import math
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from gltf_reference import accessor, read, world_matrices, world_matrices_at
from samples import CHARACTER_FILES, bvh_sample, character_sample

import ik_viewer
from ik_viewer.cli import main
from ik_viewer.errors import IKViewerError, ParseError
from ik_viewer.formats.gltf import load_gltf, write_gltf
from ik_viewer.formats.inputs import load_inputs
from ik_viewer.model.fk import bone_frames
from ik_viewer.resources import default_motion_path, default_skeleton_path

# ---- building small files ---------------------------------------------------------------------------------


class Builder:
    """A glTF document with one buffer, built array by array (float32 unless told)."""

    def __init__(self) -> None:
        self.blob = bytearray()
        self.doc: dict = {"asset": {"version": "2.0"}, "nodes": [], "accessors": [], "bufferViews": []}

    def view(self, data: bytes) -> int:
        self.blob += b"\0" * (-len(self.blob) % 4)
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)})
        self.blob += data
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, values, kind: str, dtype: str = "<f4", component: int = 5126, **extra) -> int:
        arr = np.ascontiguousarray(values, dtype=dtype)
        acc = {"bufferView": self.view(arr.tobytes()), "componentType": component, "count": len(arr), "type": kind}
        acc.update(extra)
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def node(self, **fields) -> int:
        self.doc["nodes"].append(fields)
        return len(self.doc["nodes"]) - 1

    def animate(self, channels: list[tuple[int, str, list[float], list, str]], name: str = "") -> None:
        """channels: (node, path, times, values, interpolation)."""
        anim: dict = {"name": name, "samplers": [], "channels": []}
        for node, path, times, values, interp in channels:
            kind = {"translation": "VEC3", "rotation": "VEC4", "scale": "VEC3"}[path]
            t = self.accessor(times, "SCALAR", min=[min(times)], max=[max(times)])
            v = self.accessor(values, kind)
            anim["channels"].append({"sampler": len(anim["samplers"]), "target": {"node": node, "path": path}})
            anim["samplers"].append({"input": t, "output": v, "interpolation": interp})
        self.doc.setdefault("animations", []).append(anim)

    def write(self, path: Path, how: str = "gltf") -> Path:
        """``gltf``: a .bin beside; ``data``: a data URI; ``glb``: one binary file."""
        doc = json.loads(json.dumps(self.doc))
        blob = bytes(self.blob) + b"\0" * (-len(self.blob) % 4)
        if how == "glb":
            doc["buffers"] = [{"byteLength": len(blob)}]
            text = json.dumps(doc).encode()
            text += b" " * (-len(text) % 4)
            data = struct.pack("<III", 0x46546C67, 2, 28 + len(text) + len(blob))
            data += struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(blob), 0x004E4942) + blob
            path.write_bytes(data)
            return path
        if how == "data":
            uri = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
        else:
            uri = path.with_suffix(".bin").name
            path.with_suffix(".bin").write_bytes(blob)
        doc["buffers"] = [{"byteLength": len(blob), "uri": uri}]
        path.write_text(json.dumps(doc))
        return path


def quat(axis: str, angle: float) -> list[float]:
    q = [0.0, 0.0, 0.0, math.cos(angle / 2)]
    q["xyz".index(axis)] = math.sin(angle / 2)
    return q


def arm(b: Builder) -> tuple[int, int, int]:
    """root (1 up) -> elbow (1 along x) -> hand (1 along x), a skin over the three."""
    hand = b.node(name="hand", translation=[1.0, 0.0, 0.0])
    elbow = b.node(name="elbow", translation=[1.0, 0.0, 0.0], children=[hand])
    root = b.node(name="root", translation=[0.0, 1.0, 0.0], children=[elbow])
    b.doc["skins"] = [{"joints": [root, elbow, hand]}]
    b.doc["scenes"] = [{"nodes": [root]}]
    return root, elbow, hand


def starts(skel, values) -> dict[str, np.ndarray]:
    """``{bone: (frames, 3)}`` FK joint positions of the bones that are not helpers."""
    fr = bone_frames(skel, np.atleast_2d(values))
    return {b.name: fr.start_world[:, b.index] for b in skel.bones if not b.helper}


def check_against_reference(path: Path, animation: int | None = None, tol: float = 1e-9) -> float:
    """Every joint at rest and at every key of the animation (one time grid) where the reference reader
    puts its node; the worst distance over the rest height (1 when there is none)."""
    skel, motion, info = load_gltf(path, animation)
    g = read(path)
    rest = starts(skel, skel.rest_pose().values)
    W = world_matrices(g, unit=True)
    size = max(float(np.ptp(np.array([W[n][:3, 3] for n in info.bone_nodes.values()]), axis=0).max()), 1e-3)
    worst = max(float(np.abs(rest[b][0] - W[n][:3, 3]).max()) for b, n in info.bone_nodes.items())
    if motion is not None and info.rate == "keys":
        fr = starts(skel, motion.values)
        anim = g.doc["animations"][info.animation]
        keys = np.unique(np.concatenate([accessor(g, s["input"]) for s in anim["samplers"]]))
        checked = 0
        for t in keys:
            W = world_matrices_at(g, float(t), info.animation)
            if W is None:
                continue
            f = int(round((t - keys[0]) / motion.frame_time))
            assert abs(keys[0] + f * motion.frame_time - t) <= 1e-6  # every key on the frames' grid
            checked += 1
            for b, n in info.bone_nodes.items():
                worst = max(worst, float(np.abs(fr[b][f] - W[n][:3, 3]).max()))
        assert checked >= 2
    assert worst <= tol * size, (path.name, worst, size)
    return worst / size


# ---- the reader on small files ---------------------------------------------------------------------------------


@pytest.mark.parametrize("how", ["gltf", "data", "glb"])
def test_a_skinned_arm_reads_as_bones_with_their_rest_frames_and_a_motion(tmp_path, how):
    b = Builder()
    root, elbow, hand = arm(b)
    b.doc["nodes"][elbow]["rotation"] = quat("z", 0.5)
    times = [0.0, 0.5, 1.0]
    b.animate(
        [
            (elbow, "rotation", times, [quat("z", 0.5), quat("z", 1.0), quat("z", 1.5)], "LINEAR"),
            (root, "translation", times, [[0, 1, 0], [0.5, 1, 0], [1, 1, 0]], "LINEAR"),
        ]
    )
    path = b.write(tmp_path / ("arm.glb" if how == "glb" else "arm.gltf"), how)
    skel, motion, info = load_gltf(path)
    assert [x.name for x in skel.bones if not x.helper] == ["root", "elbow", "hand"]
    assert motion is not None and len(motion) == 3 and motion.frame_time == pytest.approx(0.5)
    assert info.rate == "keys" and info.animation == 0 and len(info.skins) == 1
    np.testing.assert_array_equal(info.skins[0].inverse_bind_matrices, np.tile(np.eye(4), (3, 1, 1)))
    # the elbow's axis frame is its rest world rotation, and its DOFs turn it about its own axes
    c, s = math.cos(0.5), math.sin(0.5)
    np.testing.assert_allclose(skel.bone("elbow").C_world_axis[:2, :2], [[c, -s], [s, c]], atol=1e-7)
    assert check_against_reference(path) < 1e-12
    # hand at frame 2 (t = 1): root moved 1 in x, elbow turned to 1.5 rad
    hand_at = starts(skel, motion.values)["hand"][2]
    np.testing.assert_allclose(hand_at, [1 + 1 + math.cos(1.5), 1 + math.sin(1.5), 0], atol=1e-6)


def test_step_and_cubicspline_samplers_and_keys_at_different_times(tmp_path):
    b = Builder()
    root, elbow, hand = arm(b)
    # STEP on the elbow at 0, 1/2, 1; CUBICSPLINE on the root at 0, 1 (tangents: in, value, out per key);
    # keys at different times on one grid of 1/4 s
    b.animate(
        [
            (elbow, "rotation", [0.0, 0.5, 1.0], [quat("z", 0.0), quat("z", 1.0), quat("z", 0.2)], "STEP"),
            (root, "translation", [0.0, 1.0], [[0, 0, 0], [0, 1, 0], [2, 0, 0], [0, 0, 0], [1, 1, 0], [0, 0, 0]],
             "CUBICSPLINE"),
            (hand, "translation", [0.0, 0.25, 1.0], [[1, 0, 0], [1, 0, 0], [1, 0, 0]], "LINEAR"),
        ]
    )  # fmt: skip
    path = b.write(tmp_path / "s.gltf")
    skel, motion, info = load_gltf(path)
    assert info.rate == "keys" and len(motion) == 5 and motion.frame_time == pytest.approx(0.25)
    at = starts(skel, motion.values)
    for k, t in enumerate(np.arange(5) * 0.25):
        angle = 0.0 if t < 0.5 else (1.0 if t < 1.0 else 0.2)
        # Hermite: p0 (0,1,0), out-tangent (2,0,0); p1 (1,1,0), in-tangent 0; dt = 1
        h00, h10, h01 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t, -2 * t**3 + 3 * t**2
        root_at = h00 * np.array([0, 1, 0]) + h10 * np.array([2, 0, 0]) + h01 * np.array([1, 1, 0])
        np.testing.assert_allclose(at["root"][k], root_at, atol=1e-6)
        np.testing.assert_allclose(at["hand"][k], root_at + [1 + math.cos(angle), math.sin(angle), 0], atol=1e-6)


def test_keys_on_no_one_grid_are_sampled_at_fps_else_120(tmp_path):
    b = Builder()
    root, elbow, _ = arm(b)
    b.animate([(elbow, "rotation", [0.0, 0.3, 1.0], [quat("z", 0.0), quat("z", 0.3), quat("z", 1.0)], "LINEAR")])
    path = b.write(tmp_path / "odd.gltf")
    _, motion, info = load_gltf(path)
    assert info.rate == "default" and len(motion) == 121 and motion.frame_time == pytest.approx(1 / 120)
    skel, motion, info = load_gltf(path, fps=10)
    assert info.rate == "fps" and len(motion) == 11
    hand = starts(skel, motion.values)["hand"]
    for k in range(11):  # the angle is linear in time between keys (slerp about one axis)
        angle = k / 10
        np.testing.assert_allclose(hand[k], [1 + math.cos(angle), 1 + math.sin(angle), 0], atol=1e-6)


def test_sparse_and_normalized_accessors(tmp_path):
    b = Builder()
    root, elbow, hand = arm(b)
    # rotations as normalized int16 (a quantized animation), the root's translation as a sparse accessor
    q = np.array([quat("z", 0.0), quat("z", 0.8)])
    rot = b.accessor(np.round(q * 32767), "VEC4", "<i2", 5122, normalized=True)
    t = b.accessor([0.0, 1.0], "SCALAR", min=[0.0], max=[1.0])
    dense = b.accessor([[0, 1, 0], [0, 1, 0]], "VEC3")
    idx = b.view(np.array([1], "<u2").tobytes())
    val = b.view(np.array([[0, 3, 0]], "<f4").tobytes())
    b.doc["accessors"][dense]["sparse"] = {
        "count": 1,
        "indices": {"bufferView": idx, "componentType": 5123},
        "values": {"bufferView": val},
    }
    b.doc["animations"] = [
        {
            "samplers": [{"input": t, "output": rot}, {"input": t, "output": dense}],
            "channels": [
                {"sampler": 0, "target": {"node": elbow, "path": "rotation"}},
                {"sampler": 1, "target": {"node": root, "path": "translation"}},
            ],
        }
    ]
    path = b.write(tmp_path / "q.gltf")
    skel, motion, _ = load_gltf(path)
    at = starts(skel, motion.values)
    np.testing.assert_allclose(at["root"][1], [0, 3, 0], atol=1e-9)
    np.testing.assert_allclose(at["hand"][1], [1 + math.cos(0.8), 3 + math.sin(0.8), 0], atol=1e-4)


def test_nodes_between_joints_matrices_and_several_skins(tmp_path):
    b = Builder()
    toe = b.node(name="toe", translation=[0.0, 0.0, 0.5])
    between = b.node(name="between", rotation=quat("y", 0.7), scale=[2.0, 2.0, 2.0], children=[toe])
    knee = b.node(name="knee", translation=[0.0, -1.0, 0.0], children=[between])
    hip = b.node(name="hip", matrix=[0, 1, 0, 0, -1, 0, 0, 0, 0, 0, 1, 0, 0.1, 2.0, 0.3, 1], children=[knee])
    spine = b.node(name="spine", translation=[0.0, 1.0, 0.0])
    top = b.node(name="Armature", translation=[5.0, 0.0, 0.0], children=[hip, spine])
    mesh_a, mesh_b = b.node(name="a", skin=0), b.node(name="b", skin=1)
    b.doc["skins"] = [{"joints": [hip, knee]}, {"joints": [spine, toe]}]
    b.doc["scenes"] = [{"nodes": [top, mesh_a, mesh_b]}]
    b.animate([(between, "rotation", [0.0, 1.0], [quat("y", 0.7), quat("x", 0.4)], "LINEAR")])
    path = b.write(tmp_path / "tree.gltf")
    skel, motion, info = load_gltf(path)
    # the union of the skins; the node above both tops becomes the root; "between" is folded in
    assert set(info.bone_nodes) == {"Armature", "hip", "knee", "toe", "spine"}
    assert skel.bones[0].name == "Armature"
    assert skel.bone("toe").dofs[:3] == ("rx", "ry", "rz") and "tx" in skel.bone("toe").dofs  # "between" turns
    assert [s.joints for s in info.skins] == [("hip", "knee"), ("spine", "toe")]
    check_against_reference(path)


def test_a_file_without_a_skin_has_its_nodes_as_bones_and_several_tops_get_a_root(tmp_path):
    b = Builder()
    a = b.node(name="root", translation=[1.0, 0.0, 0.0])
    c = b.node(translation=[0.0, 2.0, 0.0])
    b.doc["scenes"] = [{"nodes": [a, c]}]
    path = b.write(tmp_path / "noskin.gltf")
    skel, motion, info = load_gltf(path)
    assert motion is None and info.animation is None and info.rate is None
    # the added root at the origin takes a name the nodes leave free
    assert skel.bones[0].name == "root_2" and info.bone_nodes == {"root": 0, "Node_1": 1}
    np.testing.assert_array_equal(skel.root_position, [0, 0, 0])
    check_against_reference(path)


def test_vrm_humanoid_maps_0x_and_1_0(tmp_path):
    for version, ext in (
        ("0.x", {"VRM": {"humanoid": {"humanBones": [{"bone": "hips", "node": 2}, {"bone": "rightHand", "node": 0}]}}}),
        ("1.0", {"VRMC_vrm": {"humanoid": {"humanBones": {"hips": {"node": 2}, "rightHand": {"node": 0}}}}}),
    ):
        b = Builder()
        arm(b)
        b.doc["extensions"] = ext
        skel, _, info = load_gltf(b.write(tmp_path / "a.vrm", "glb"))
        assert info.vrm == version and info.humanoid == {"hips": "root", "rightHand": "hand"}


def test_animation_by_name_or_index_and_errors(tmp_path):
    b = Builder()
    _, elbow, _ = arm(b)
    b.animate([(elbow, "rotation", [0.0, 1.0], [quat("z", 0), quat("z", 1)], "LINEAR")], name="wave")
    b.animate([(elbow, "rotation", [0.0, 0.5, 1.0], [quat("z", 0)] * 3, "LINEAR")], name="idle")
    path = b.write(tmp_path / "two.gltf")
    assert load_gltf(path)[2].animation == 0
    assert load_gltf(path, "idle")[2].animation == 1 and len(load_gltf(path, "idle")[1]) == 3
    assert load_gltf(path, "1")[2].animation_name == "idle"
    assert load_gltf(path, 0)[2].animations == ("wave", "idle")
    for bad in ("run", "2", 5):
        with pytest.raises(IKViewerError, match="no animation"):
            load_gltf(path, bad)
    inputs = load_inputs(str(path), None, animation="idle")
    assert inputs.gltf is not None and inputs.gltf.animation == 1 and inputs.motion is not None


# ---- real characters and round trips -----------------------------------------------------------------------------


@pytest.mark.parametrize("name", CHARACTER_FILES)
def test_every_shared_character_opens_and_its_joints_are_where_the_file_puts_them(name):
    path = character_sample(name)
    skel, motion, info = load_gltf(path)
    assert len(info.bone_nodes) >= 2
    if info.skins:
        assert set(info.bone_nodes) >= {j for s in info.skins for j in s.joints}
        assert all(s.inverse_bind_matrices.shape == (len(s.joints), 4, 4) for s in info.skins)
    # a joint's move under STILL (1e-7) of the height is float32's rounding of its rest place, not a DOF
    check_against_reference(path, tol=2e-7)
    for k in range(len(info.animations)):  # every animation reads
        check_against_reference(path, k, tol=2e-7)


def test_cesium_man_reads_its_walk_at_its_own_rate():
    skel, motion, info = load_gltf(character_sample("CesiumMan.glb"))
    assert len([b for b in skel.bones if not b.helper]) == 19
    assert info.rate == "keys" and motion is not None and len(motion) == 48
    assert 1.0 / motion.frame_time == pytest.approx(24.0, rel=1e-9)


def _sources():
    skel = ik_viewer.load_asf(default_skeleton_path())
    yield "humanoid", skel, ik_viewer.load_amc(default_motion_path(), skel)
    yield ("bvh", *ik_viewer.load_bvh(bvh_sample("cmu_12_01_walk.bvh")))


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_the_projects_own_export_reads_back_exactly(tmp_path, suffix):
    for key, skel, motion in _sources():
        path = tmp_path / f"{key}{suffix}"
        write_gltf(path, skel, motion)
        back, read_motion, info = load_gltf(path)
        assert info.rate == "keys" and len(read_motion) == len(motion)
        assert read_motion.frame_time == pytest.approx(1 / 120 if motion.frame_time is None else motion.frame_time)
        # exactly what the file holds, every joint at every frame
        check_against_reference(path, tol=1e-9)
        # and the source's joints, to float32 in the file
        scale = read(path).doc["scenes"][0]["extras"]["metres_per_unit"]
        src = bone_frames(skel, motion.values)
        got = starts(back, read_motion.values)
        height = float(np.ptp(src.start_world[0, :, 1])) * scale
        for b in skel.bones:
            if b.name in got:
                np.testing.assert_allclose(got[b.name], src.start_world[:, b.index] * scale, rtol=0, atol=2e-6 * height)


@pytest.mark.filterwarnings("ignore::ik_viewer.formats.bvh.PositionRuleWarning")  # as written: BVH.md's rule
@pytest.mark.parametrize("name", ["CesiumMan.glb", "SimpleSkin.gltf", "Kenney_platformer_character.glb"])
def test_gltf_to_bvh_to_gltf_keeps_every_joint(tmp_path, name):
    path = character_sample(name)
    skel, motion, info = load_gltf(path)
    ik_viewer.write_bvh(tmp_path / "a.bvh", skel, motion)
    bskel, bmotion = ik_viewer.load_bvh(tmp_path / "a.bvh")
    write_gltf(tmp_path / "b.glb", bskel, bmotion)
    scale = read(tmp_path / "b.glb").doc["scenes"][0]["extras"]["metres_per_unit"]
    cskel, cmotion, _ = load_gltf(tmp_path / "b.glb")
    before, after = starts(skel, motion.values), starts(cskel, cmotion.values)
    all_before = np.concatenate(list(before.values()), axis=0)
    size = max(float(np.ptp(all_before, axis=0).max()), 1e-3)
    assert set(before) <= set(after)
    worst = max(float(np.abs(after[n] / scale - p).max()) for n, p in before.items())
    assert worst <= 1e-6 * size, (worst, size)


# ---- hostile files ------------------------------------------------------------------------------------------


def hostile(tmp_path: Path) -> dict[str, tuple[Path, str, str]]:
    """``{case: (file, the JSON Pointer or "" the error names, text in its message)}``."""
    out = {}

    def case(name: str, change, pointer: str, text: str, how: str = "gltf") -> None:
        b = Builder()
        _, elbow, _ = arm(b)
        b.animate([(elbow, "rotation", [0.0, 1.0], [quat("z", 0), quat("z", 1)], "LINEAR")])
        change(b)
        folder = tmp_path / name
        folder.mkdir()
        out[name] = (b.write(folder / ("f.glb" if how == "glb" else "f.gltf"), how), pointer, text)

    case("bad index", lambda b: b.doc["nodes"][1].update(children=[2, 12]), "/nodes/1/children/1", "out of range")
    case("cycle", lambda b: b.doc["nodes"][0].update(children=[2]), "/nodes/0", "cycle")
    case("own child", lambda b: b.doc["nodes"][0].update(children=[0]), "/nodes/0/children/0", "cycle")
    case("two parents", lambda b: b.doc["nodes"][2].update(children=[0, 1]), "/nodes/2/children/0", "two parents")
    case("huge count", lambda b: b.doc["accessors"][1].update(count=2**40), "/accessors/1", "need")
    case("too many nodes", lambda b: b.doc["nodes"].extend([{}] * 200_000), "/nodes", "more than")
    case(
        "past the buffer",
        lambda b: b.doc["bufferViews"][1].update(byteOffset=10**6),
        "/bufferViews/1",
        "run past",
    )
    case(
        "bad sampler",
        lambda b: b.doc["animations"][0]["channels"][0].update(sampler=7),
        "/animations/0/channels/0/sampler",
        "",
    )
    case("bad joint", lambda b: b.doc["skins"][0]["joints"].append(-1), "/skins/0/joints/3", "out of range")
    case(
        "required extension",
        lambda b: b.doc.update(extensionsRequired=["KHR_texture_transform", "EXT_meshopt_compression"]),
        "/extensionsRequired/1",
        "EXT_meshopt_compression",
    )
    case(
        "keys over an aeon",
        lambda b: (
            b.doc["animations"].insert(0, b.doc["animations"][0])
            or b.animate([(1, "rotation", [0.0, 1.0, 1e12], [quat("z", 0)] * 3, "LINEAR")])
            or b.doc["animations"].__setitem__(0, b.doc["animations"].pop())
        ),
        "/animations/0",
        "too many",
    )

    def outside(b: Builder) -> None:
        b.doc["images"] = [{"uri": "../../secret.png"}]

    case("image outside", outside, "/images/0/uri", "refusing")
    for name, uri in (
        ("buffer outside", "../secret.bin"),
        ("absolute", "/etc/passwd"),
        ("scheme", "file:///etc/passwd"),
    ):
        folder = tmp_path / name
        folder.mkdir()
        (tmp_path / "secret.bin").write_bytes(b"\0" * 4096)
        b = Builder()
        arm(b)
        b.doc["nodes"][0]["translation"] = [1.0, 0, 0]
        b.accessor(np.eye(4)[None].repeat(3, 0).reshape(3, 16), "MAT4")
        b.doc["skins"][0]["inverseBindMatrices"] = 0
        b.write(folder / "f.gltf")
        doc = json.loads((folder / "f.gltf").read_text())
        doc["buffers"][0]["uri"] = uri
        (folder / "f.gltf").write_text(json.dumps(doc))
        out[name] = (folder / "f.gltf", "/buffers/0/uri", "refusing")
    bomb = tmp_path / "bomb"
    bomb.mkdir()
    (bomb / "f.gltf").write_text('{"asset": {"version": "2.0"}, "extras": ' + "[" * 200_000 + "]" * 200_000 + "}")
    out["JSON bomb"] = (bomb / "f.gltf", "", "nested too deeply")
    trunc = tmp_path / "truncated"
    trunc.mkdir()
    skel = ik_viewer.load_asf(default_skeleton_path())
    write_gltf(trunc / "whole.glb", skel, ik_viewer.load_amc(default_motion_path(), skel))
    data = (trunc / "whole.glb").read_bytes()
    (trunc / "f.glb").write_bytes(data[: len(data) // 2])
    out["truncated .glb"] = (trunc / "f.glb", "", "truncated")
    garbage = tmp_path / "garbage"
    garbage.mkdir()
    (garbage / "f.glb").write_bytes(b"glTF" + b"\xff" * 30)
    out["bad header"] = (garbage / "f.glb", "", "version")
    return out


def test_each_hostile_file_is_one_parse_error_at_its_json_pointer(tmp_path):
    cases = hostile(tmp_path)
    assert len(cases) == 18
    for name, (path, pointer, text) in cases.items():
        with pytest.raises(ParseError) as e:
            load_gltf(path)
        assert e.value.pointer == pointer, (name, str(e.value))
        assert str(e.value).startswith(f"{path}:{pointer or '/'}: "), (name, str(e.value))  # "" is the whole
        assert text in e.value.message, (name, str(e.value))


def test_each_hostile_file_through_the_command_line_is_one_error_line_and_status_2(tmp_path, capsys):
    for name, (path, pointer, _) in hostile(tmp_path).items():
        for argv in (["fk", str(path)], ["convert", str(path), "--out", str(tmp_path / "x.bvh")]):
            code = main(argv)
            err = capsys.readouterr().err.splitlines()
            assert code == 2 and len(err) == 1 and err[0].startswith(f"error: {path}:{pointer or '/'}: "), (name, err)
    assert not (tmp_path / "x.bvh").exists()


# ---- every character through the command line -------------------------------------------------------------


@pytest.mark.parametrize("name", CHARACTER_FILES)
def test_every_shared_character_opens_in_fk(name, capsys):
    path = character_sample(name)
    skel, motion, info = load_gltf(path)
    assert main(["fk", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["bones"]) == {b.name for b in skel.bones if not b.helper}
    expected = {
        "index": info.animation,
        "name": info.animation_name,
        "fps": None if motion is None else pytest.approx(1.0 / motion.frame_time),
        "rate": info.rate,
        "frames": None if motion is None else len(motion),
    }
    assert out["animation"] == expected


def _render(*args: str) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    cmd = [sys.executable, "-m", "ik_viewer", "render", *args, "--size", "160x100"]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)


@pytest.mark.gl
@pytest.mark.slow
def test_every_shared_character_renders_and_an_animation_moves_it(tmp_path):
    from ik_viewer.viewer.render.png import read_png

    for k, name in enumerate(CHARACTER_FILES):
        path = character_sample(name)
        skel, motion, _ = load_gltf(path)
        r = _render(str(path), "--out", str(tmp_path / f"{k}.png"))
        if r.returncode != 0 and "EGL" in r.stderr:
            pytest.skip(f"no EGL OpenGL context: {r.stderr.strip()}")
        assert r.returncode == 0, (name, r.stderr)
        first = read_png(tmp_path / f"{k}.png")
        assert first.shape[:2] == (100, 160)
        if motion is not None and len(motion) > 2:
            at = bone_frames(skel, motion.values[[0, len(motion) // 2]]).end_world
            if np.abs(at[1] - at[0]).max() < 0.01 * max(float(np.ptp(at[0], axis=0).max()), 1e-3):
                continue  # nothing drawn moves (SimpleSkin: both joints at one point)
            later = tmp_path / f"{k}_later.png"
            r = _render(str(path), "--frame", str(len(motion) // 2 + 1), "--out", str(later))
            assert r.returncode == 0, (name, r.stderr)
            assert (read_png(later) != first).any(), name  # the figure moved


# ---- meshes -----------------------------------------------------------------------------------------------------


def test_quantized_and_normalized_mesh_attributes_and_strips(tmp_path):
    b = Builder()
    root, elbow, hand = arm(b)
    b.doc["extensionsUsed"] = b.doc["extensionsRequired"] = ["KHR_mesh_quantization"]
    xyz = np.array([[0, 0, 0], [32767, 0, 0], [0, 32767, 0], [32767, 32767, -32767]])
    attributes = {
        "POSITION": b.accessor(xyz, "VEC3", "<i2", 5122, normalized=True),  # KHR_mesh_quantization
        "NORMAL": b.accessor([[0, 0, 127, 0]] * 4, "VEC4", "<i1", 5120, normalized=True),
        "JOINTS_0": b.accessor([[0, 1, 0, 0], [1, 2, 0, 0], [2, 0, 0, 0], [1, 0, 0, 0]], "VEC4", "u1", 5121),
        "WEIGHTS_0": b.accessor([[255, 0, 0, 0], [128, 127, 0, 0], [255, 0, 0, 0], [255, 0, 0, 0]], "VEC4", "u1", 5121,
                                normalized=True),
    }  # fmt: skip
    b.doc["accessors"][attributes["NORMAL"]]["type"] = "VEC3"  # 3 of 4 bytes per element: stride 4
    b.doc["bufferViews"][b.doc["accessors"][attributes["NORMAL"]]["bufferView"]]["byteStride"] = 4
    indices = b.accessor([0, 1, 2, 3], "SCALAR", "u1", 5121)
    b.doc["meshes"] = [{"primitives": [{"attributes": attributes, "indices": indices, "mode": 5, "material": 0}]}]
    b.doc["materials"] = [{"pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.25, 1.0, 1.0]}}]
    mesh_node = b.node(name="body", mesh=0, skin=0)
    b.doc["scenes"][0]["nodes"].append(mesh_node)
    skel, _, info = load_gltf(b.write(tmp_path / "q.glb", "glb"), meshes=True)
    (prim,) = info.meshes
    np.testing.assert_allclose(prim.positions, xyz / 32767)
    np.testing.assert_allclose(prim.normals, [[0, 0, 1]] * 4)
    np.testing.assert_array_equal(prim.joints[:, :2], [[0, 1], [1, 2], [2, 0], [1, 0]])
    np.testing.assert_allclose(prim.weights[1, :2], [128 / 255, 127 / 255])
    np.testing.assert_array_equal(prim.triangles, [[0, 1, 2], [1, 3, 2]])  # a strip, one winding
    np.testing.assert_allclose(prim.base_colour, [0.5, 0.25, 1.0, 1.0])
    assert prim.skin == 0 and [info.skins[0].joints[j] for j in (0, 1, 2)] == ["root", "elbow", "hand"]
    # a joint index past the skin's three joints is an error at its attribute
    b.doc["accessors"][attributes["JOINTS_0"]]["bufferView"] = b.view(np.full((4, 4), 3, "u1").tobytes())
    with pytest.raises(ParseError) as e:
        load_gltf(b.write(tmp_path / "bad.glb", "glb"), meshes=True)
    assert e.value.pointer == "/meshes/0/primitives/0/attributes/JOINTS_0"
    # a Draco-compressed primitive (its accessors without data) is refused by name; the skeleton still reads
    b.doc["accessors"][attributes["POSITION"]].pop("bufferView")
    b.doc["meshes"][0]["primitives"][0]["extensions"] = {"KHR_draco_mesh_compression": {"bufferView": 0}}
    b.doc["extensionsRequired"] = ["KHR_mesh_quantization", "KHR_draco_mesh_compression", "EXT_texture_webp"]
    draco = b.write(tmp_path / "draco.glb", "glb")
    with pytest.raises(ParseError, match="KHR_draco_mesh_compression") as e:
        load_gltf(draco, meshes=True)
    assert e.value.pointer == "/meshes/0/primitives/0/extensions/KHR_draco_mesh_compression"
    assert load_gltf(draco)[0].bone_names == skel.bone_names


def test_the_exported_body_reads_back_and_skins_to_itself_at_rest(tmp_path):
    skel = ik_viewer.load_asf(default_skeleton_path())
    motion = ik_viewer.load_amc(default_motion_path(), skel)
    write_gltf(tmp_path / "w.glb", skel, motion)
    _, _, info = load_gltf(tmp_path / "w.glb", meshes=True)
    g = read(tmp_path / "w.glb")
    (prim,) = info.meshes
    attrs = g.doc["meshes"][0]["primitives"][0]["attributes"]
    np.testing.assert_array_equal(prim.positions, accessor(g, attrs["POSITION"]))
    np.testing.assert_array_equal(prim.joints, accessor(g, attrs["JOINTS_0"]))
    assert prim.triangles.shape[0] * 3 == len(accessor(g, g.doc["meshes"][0]["primitives"][0]["indices"]))
    # linear blend skinning at rest, by the reference reader's joint matrices: the bind pose is the rest pose
    W = world_matrices(g)
    skin = info.skins[0]
    joint_m = np.array([W[n] @ ibm for n, ibm in zip(skin.nodes, skin.inverse_bind_matrices)])
    v = np.c_[prim.positions, np.ones(len(prim.positions))]
    skinned = np.einsum("vk,vkij,vj->vi", prim.weights, joint_m[prim.joints], v)[:, :3]
    np.testing.assert_allclose(skinned, prim.positions, atol=1e-6)


@pytest.mark.parametrize("name", CHARACTER_FILES)
def test_every_shared_characters_meshes_read(name):
    path = character_sample(name)
    _, _, info = load_gltf(path, meshes=True)
    g = read(path)
    n_prims = sum(
        len(g.doc["meshes"][n["mesh"]]["primitives"]) for n in g.doc["nodes"] if "mesh" in n
    )  # every mesh node here is in the scene and draws triangles
    assert len(info.meshes) == n_prims >= 1
    for p in info.meshes:
        assert p.triangles.max() < len(p.positions) and np.isfinite(p.positions).all()
        if p.weights is not None:
            np.testing.assert_allclose(p.weights.sum(axis=1), 1.0, atol=2e-2)  # normalized weights


# ---- fuzz -------------------------------------------------------------------------------------------------------

ODD_VALUES = [None, -1, 0, 1, 2, 3, 7, 2**31, 2**40, -(2**40), 1.5, 1e308, "x", [], {}, [0] * 16, [1, 2], True]


def _paths(o, p=()):
    yield p
    if isinstance(o, dict):
        for k, v in o.items():
            yield from _paths(v, (*p, k))
    elif isinstance(o, list):
        for i, v in enumerate(o[:6]):
            yield from _paths(v, (*p, i))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["CesiumMan.glb", "Kenney_platformer_character.glb"])
def test_a_character_with_any_value_changed_loads_or_is_one_error_never_a_crash_or_a_warning(tmp_path, name):
    import random
    import warnings

    g = read(character_sample(name))
    for image in g.doc.get("images", []):  # an image file beside the character goes beside the changed copies
        if "uri" in image and not image["uri"].startswith("data:"):
            (tmp_path / image["uri"]).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(character_sample(name).parent / image["uri"], tmp_path / image["uri"])
    paths = [p for p in _paths(g.doc) if p]
    rng = random.Random(26)
    outcomes = {"read": 0, "error": 0}
    for k in range(300):
        b = Builder()
        b.doc = json.loads(json.dumps(g.doc))
        b.blob = bytearray(g.buffers[0])
        for _ in range(rng.randint(1, 3)):
            *head, last = rng.choice(paths)
            o = b.doc
            try:
                for key in head:
                    o = o[key]
                o[last] = json.loads(json.dumps(rng.choice(ODD_VALUES)))
            except (KeyError, IndexError, TypeError):
                pass  # an earlier change removed the way there
        path = b.write(tmp_path / f"{k}.glb", "glb")
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            try:
                load_gltf(path, meshes=True)
                outcomes["read"] += 1
            except IKViewerError:
                outcomes["error"] += 1
    assert outcomes["read"] > 0 and outcomes["error"] > 0, outcomes


def test_every_command_that_reads_a_motion_takes_animation(tmp_path, capsys):
    b = Builder()
    _, elbow, _ = arm(b)
    b.animate([(elbow, "rotation", [0.0, 1.0], [quat("z", 0), quat("z", 1)], "LINEAR")], name="wave")
    b.animate([(elbow, "rotation", [0.0, 0.5, 1.0], [quat("z", 0), quat("z", 2), quat("z", 0)], "LINEAR")], name="idle")
    path = str(b.write(tmp_path / "two.gltf"))
    out = str(tmp_path / "o.bvh")
    commands = {
        "fk": [path],
        "solve": [path, "--target", "hand", "1", "1", "0"],
        "render": [path, "--out", str(tmp_path / "o.png")],
        "convert": [path, "--out", out],
        "contacts": [path],
        "clean-feet": [path, "--out", out],
        "edit": [path, "--frame", "1", "--target", "hand", "1", "1", "0", "--out", out],
        "retarget": [path, "--to", path, "--out", out],
        "view": [path],
    }
    for command, argv in commands.items():
        code = main([command, *argv, "--animation", "run"])
        err = capsys.readouterr().err.splitlines()
        assert code == 2 and len(err) == 1 and "no animation named 'run'" in err[0], (command, err)
    assert not (tmp_path / "o.bvh").exists() and not (tmp_path / "o.png").exists()
    assert main(["fk", path, "--animation", "idle", "--frame", "2", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["animation"]["name"] == "idle" and got["animation"]["frames"] == 3
    np.testing.assert_allclose(got["bones"]["hand"]["start"], [1 + math.cos(2), 1 + math.sin(2), 0], atol=1e-6)
    assert main(["convert", path, "--animation", "1", "--out", out]) == 0
    _, bvh = ik_viewer.load_bvh(out)
    assert len(bvh) == 3


def test_convert_gltf_to_asf_amc_keeps_every_joint(tmp_path, capsys):
    path = character_sample("CesiumMan.glb")
    skel, motion, _ = load_gltf(path)
    asf, amc = tmp_path / "c.asf", tmp_path / "c.amc"
    assert main(["convert", str(path), "--out", str(asf), "--amc", str(amc)]) == 0
    askel = ik_viewer.load_asf(asf)
    amotion = ik_viewer.load_amc(amc, askel)
    assert len(amotion) == len(motion)
    before = bone_frames(skel, motion.values).start_world
    after = bone_frames(askel, amotion.values).start_world  # to_acclaim renames, keeps the bones in order
    size = float(np.ptp(before[0], axis=0).max())
    assert np.abs(after - before).max() <= 1e-6 * size


def test_no_output_overwrites_a_buffer_the_gltf_input_reads(tmp_path, capsys):
    b = Builder()
    _, elbow, _ = arm(b)
    b.animate([(elbow, "rotation", [0.0, 1.0], [quat("z", 0), quat("z", 1)], "LINEAR")])
    path = b.write(tmp_path / "a.gltf")
    doc = json.loads(path.read_text())
    (tmp_path / "a.bin").rename(tmp_path / "shared.bin")
    doc["buffers"][0]["uri"] = "shared.bin"
    path.write_text(json.dumps(doc))
    before = (tmp_path / "shared.bin").read_bytes()
    assert load_gltf(path)[2].files == (str(tmp_path / "shared.bin"),)
    out = tmp_path / "shared.gltf"  # would write shared.bin beside it
    for argv in (
        ["convert", path, "--out", out],
        ["clean-feet", path, "--out", out],
        ["edit", path, "--frame", "1", "--target", "hand", "1", "1", "0", "--out", out],
        ["solve", path, "--target", "hand", "1", "1", "0", "--out", out],
        ["retarget", path, "--to", path, "--out", out],
    ):
        code = main([str(a) for a in argv])
        err = capsys.readouterr().err.splitlines()
        assert code == 2 and len(err) == 1 and "shared.bin" in err[0] and "input" in err[0], (argv[0], err)
    assert (tmp_path / "shared.bin").read_bytes() == before and not out.exists()
