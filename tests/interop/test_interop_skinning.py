"""The project's linear-blend skinning against Blender 4.5's evaluated meshes (the depsgraph with the armature applied).

Every skinned character of ``../shared/characters`` is imported by Blender's own glTF importer in a
subprocess (``tests/interop/blender_skin_client.py``), its animation chosen, and at sampled times
its meshes are evaluated with their Armature modifiers. :func:`~ik_viewer.formats.gltf.skin_positions`
of the same frame must put every vertex where Blender does, to :data:`TOLERANCE` of the character's
height, in Blender's frame (Z up). A character without an animation of its own (the mannequin, the
VRoid character) gets one here: each joint turned from its rest rotation by 25 degrees about an axis
that changes from joint to joint over one second, written into a copy of the file; both readers read
that copy. Vertices are matched to Blender's once, at the first time (the nearest), then followed.

Without Blender the module skips with its install command; under ``IK_VIEWER_NO_SKIPS=1`` (CI) it fails.
"""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path

import numpy as np
import pytest
from gltf_reference import read
from samples import character_sample
from test_interop_blender import TO_BLENDER, blender_python, run_blender
from test_interop_gltf_read import first_key, key_times

from ik_viewer.formats.gltf import (
    bind_meshes,
    joint_matrices,
    load_gltf,
    mesh_matrices,
    node_matrices,
    skin_matrices,
    skin_positions,
)
from ik_viewer.model.fk import bone_frames

pytestmark = [pytest.mark.interop, pytest.mark.slow]

HERE = Path(__file__).parent
CLIENT = HERE / "blender_skin_client.py"
FPS = 24
TOLERANCE = 1e-4  # of the character's height: float32 vertex data, skinned in float32 by Blender
ANIMATED = ["CesiumMan.glb", "SimpleSkin.gltf"]
POSED_HERE = ["KayKit_Mannequin/manny_med_mod.gltf", "VRoid_AnimeBoy/scene.gltf"]
TURN_DEG = 25.0
TURN_KEYS_S = (0.0, 0.5, 1.0)  # the added animation's keys (every one compared) ...
TURN_SHARES = (0.4, 1.0, -0.6)  # ... and how much of TURN_DEG each turns


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def with_turns(path: Path, folder: Path) -> Path:
    """A ``.gltf`` copy of ``path`` with one animation "turns": every joint of every skin turned from
    its rest rotation about an axis of its own, by :data:`TURN_SHARES` of :data:`TURN_DEG` at :data:`TURN_KEYS_S`."""
    g = read(path)
    doc = json.loads(json.dumps(g.doc))
    joints = sorted({j for s in doc["skins"] for j in s["joints"]})
    times = np.array(TURN_KEYS_S, dtype=np.float32)
    blobs = [times.tobytes()]
    for k, j in enumerate(joints):
        rest = np.array(doc["nodes"][j].get("rotation", [0.0, 0.0, 0.0, 1.0]), dtype=np.float64)
        axis = np.array([math.cos(1.3 * k), math.sin(0.7 * k), math.sin(1.9 * k + 0.5)])
        axis /= np.linalg.norm(axis)
        keys = []
        for share in TURN_SHARES:
            half = math.radians(TURN_DEG * share) / 2
            keys.append(_quat_mul(rest, np.array([*(axis * math.sin(half)), math.cos(half)])))
        blobs.append(np.array(keys, dtype=np.float32).tobytes())
    data = b"".join(blobs)
    buffers = [
        {"byteLength": b["byteLength"], "uri": "data:application/octet-stream;base64," + base64.b64encode(d).decode()}
        for b, d in zip(doc.get("buffers", []), g.buffers)
    ]
    new = len(buffers)
    buffers.append(
        {"byteLength": len(data), "uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode()}
    )
    doc["buffers"] = buffers
    views, accessors = doc.setdefault("bufferViews", []), doc.setdefault("accessors", [])
    n = len(TURN_KEYS_S)
    views.append({"buffer": new, "byteOffset": 0, "byteLength": 4 * n})
    accessors.append(
        {"bufferView": len(views) - 1, "componentType": 5126, "count": n, "type": "SCALAR",
         "min": [min(TURN_KEYS_S)], "max": [max(TURN_KEYS_S)]}
    )  # fmt: skip
    t_accessor = len(accessors) - 1
    samplers, channels = [], []
    for k, j in enumerate(joints):
        views.append({"buffer": new, "byteOffset": 4 * n + 16 * n * k, "byteLength": 16 * n})
        accessors.append({"bufferView": len(views) - 1, "componentType": 5126, "count": n, "type": "VEC4"})
        samplers.append({"input": t_accessor, "output": len(accessors) - 1, "interpolation": "LINEAR"})
        channels.append({"sampler": k, "target": {"node": j, "path": "rotation"}})
    doc["animations"] = [{"name": "turns", "samplers": samplers, "channels": channels}]
    for key in ("images", "textures", "samplers"):  # no texture: the copy reads nothing beside itself
        doc.pop(key, None)
    for material in doc.get("materials", []):
        for key in ("normalTexture", "occlusionTexture", "emissiveTexture"):
            material.pop(key, None)
        for key in ("baseColorTexture", "metallicRoughnessTexture"):
            material.get("pbrMetallicRoughness", {}).pop(key, None)
    out = folder / (path.stem + "_turns.gltf")
    out.write_text(json.dumps(doc))
    return out


def ours_at(path: Path, times: list[float]) -> np.ndarray:
    """``(len(times), n, 3)`` every skinned vertex of the file at each time, in Blender's frame."""
    skel, motion, info = load_gltf(path, 0, meshes=True)
    assert motion is not None
    binding = bind_meshes(skel, info)
    first = first_key(path, 0)
    out = []
    for t in times:
        frames = bone_frames(skel, motion.values[int(round((t - first) / motion.frame_time))])
        nodes = node_matrices(binding, frames)
        joints, meshes = joint_matrices(binding, nodes), mesh_matrices(binding, nodes)
        parts = [
            skin_positions(p, skin_matrices(p, joints[p.skin], meshes[k]))
            for k, p in enumerate(info.meshes)
            if p.skin is not None
        ]
        out.append(np.concatenate(parts) @ TO_BLENDER.T)
    return np.array(out)


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[np.ndarray, np.ndarray, dict]]:
    """``{character: (ours (t, n, 3), Blender's matched (t, n, 3), Blender's counts)}``."""
    python = blender_python()
    folder = tmp_path_factory.mktemp("blender_skin")
    jobs, ours = [], {}
    for name in ANIMATED + POSED_HERE:
        path = character_sample(name)
        if name in POSED_HERE:
            path = with_turns(path, folder)
            times = list(TURN_KEYS_S)
            track = "turns"
        else:
            _, motion, info = load_gltf(path, 0)
            assert motion is not None
            times = key_times(path, 0, motion.frame_time, first_key(path, 0))[::3]
            track = info.animations[0] or "Anim_0"
        mine = ours_at(path, times)
        stem = name.replace("/", "_")
        np.save(folder / f"{stem}_ours.npy", mine[0])
        ours[name] = mine
        jobs.append(
            {"gltf": str(path), "fps": FPS, "track": track, "times": times,
             "ours": str(folder / f"{stem}_ours.npy"), "out": str(folder / f"{stem}_blender.npy")}
        )  # fmt: skip
    results = run_blender(python, jobs, folder, CLIENT)
    return {
        name: (ours[name], np.load(job["out"]), result)
        for name, job, result in zip(ANIMATED + POSED_HERE, jobs, results)
    }


@pytest.mark.parametrize("name", ANIMATED + POSED_HERE)
def test_skinned_vertices_are_where_blenders_evaluated_mesh_puts_them(evaluated, name):
    ours, blender, counts = evaluated[name]
    height = float(np.ptp(ours[0][:, 2]))
    assert counts["vertices"] > 0
    assert counts["first_gap"] <= TOLERANCE * height, counts  # each of ours is one of Blender's ...
    assert counts["back_gap"] <= TOLERANCE * height, counts  # ... and each of Blender's one of ours: every mesh
    moved = float(np.abs(ours - ours[:1]).max())
    assert moved > 0.01 * height, "the sampled frames do not move the mesh: nothing is compared"
    worst = float(np.abs(ours - blender).max())
    assert worst <= TOLERANCE * height, f"{name}: a vertex is {worst:.3g} from Blender's (height {height:.3g})"
