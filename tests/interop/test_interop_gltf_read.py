"""Interop of glTF *in* with Blender 4.5's own glTF importer (``bpy.ops.import_scene.gltf``), nobody's code here.

Every character of ``../shared/characters`` is imported by Blender in a subprocess under
``$IK_VIEWER_BLENDER_PYTHON`` (``tests/interop/blender_gltf_read_client.py``): at rest (a copy
of the file without its animations, where the importer poses each bone by its node's TRS)
and, for each animation, at up to twelve of its keys (times at which every channel has a
key, or is past its keys). Every joint :func:`~ik_viewer.formats.gltf.load_gltf` reads (a
pose bone's head in Blender, or an object for a file without a skin) is where Blender puts
it, to 1e-5 of the character's size, in Blender's frame (Z up: its ``(x, y, z)`` is the
file's ``(x, -z, y)``).

Without Blender the module skips with its install command; under ``IK_VIEWER_NO_SKIPS=1``
(CI) it fails instead.
"""

from __future__ import annotations

import base64
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from gltf_reference import accessor, read, world_matrices_at
from samples import character_sample
from test_interop_blender import TO_BLENDER
from test_interop_gltf import need_blender

from ik_viewer.formats.gltf import load_gltf
from ik_viewer.model.fk import bone_frames

pytestmark = pytest.mark.interop

HERE = Path(__file__).parent
CLIENT = HERE / "blender_gltf_read_client.py"
TOLERANCE = 1e-5  # of the character's size
FPS = 24  # the scene's rate in Blender: any whole rate, since key times are read at sub-frames
CHARACTERS = [
    "CesiumMan.glb",
    "Kenney_platformer_character.glb",
    "SimpleSkin.gltf",
    "KayKit_Mannequin/manny_med_mod.gltf",
    "VRoid_AnimeBoy/scene.gltf",
]


def without_animations(path: Path, folder: Path) -> Path:
    """A ``.gltf`` copy of ``path`` without its animations: buffers as data URIs, images by absolute path."""
    g = read(path)
    doc = json.loads(json.dumps(g.doc))
    doc.pop("animations", None)
    doc["buffers"] = [
        {"byteLength": b["byteLength"], "uri": "data:application/octet-stream;base64," + base64.b64encode(d).decode()}
        for b, d in zip(doc.get("buffers", []), g.buffers)
    ]
    for image in doc.get("images", []):
        if "uri" in image and not image["uri"].startswith("data:"):
            image["uri"] = str((path.parent / image["uri"]).resolve())
    out = folder / (path.stem + "_rest.gltf")
    out.write_text(json.dumps(doc))
    return out


def key_times(path: Path, animation: int, frame_time: float, start: float) -> list[float]:
    """Up to twelve times at which every channel of the animation is at a key (or past its keys), on the frames."""
    g = read(path)
    anim = g.doc["animations"][animation]
    keys = np.unique(np.concatenate([accessor(g, s["input"]) for s in anim["samplers"]]))
    good = [float(t) for t in keys if world_matrices_at(g, float(t), animation) is not None]
    good = [t for t in good if abs(round((t - start) / frame_time) * frame_time + start - t) <= 1e-6]
    pick = sorted({int(round(x)) for x in np.linspace(0, len(good) - 1, min(12, len(good)))})
    return [good[k] for k in pick]


def first_key(path: Path, animation: int) -> float:
    """The time of the animation's first key (its frame 0)."""
    g = read(path)
    return float(min(accessor(g, s["input"])[0] for s in g.doc["animations"][animation]["samplers"]))


@pytest.fixture(scope="module")
def imported(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, int | None], tuple[dict, list[float]]]:
    """``{(character, animation or None): (Blender's result, the times)}`` of every character."""
    python = need_blender()
    folder = tmp_path_factory.mktemp("blender_gltf_read")
    jobs, keys = [], []
    for name in CHARACTERS:
        path = character_sample(name)
        _, _, info = load_gltf(path)
        rest = without_animations(path, folder) if info.animations else path
        jobs.append({"gltf": str(rest), "fps": FPS, "track": None, "times": [0.0]})
        keys.append((name, None))
        for k, anim_name in enumerate(info.animations):
            _, motion, _ = load_gltf(path, k)
            times = key_times(path, k, motion.frame_time, first_key(path, k))
            track = anim_name or f"Anim_{k}"
            jobs.append({"gltf": str(path), "fps": FPS, "track": track, "times": times})
            keys.append((name, k))
    (folder / "jobs.json").write_text(json.dumps(jobs))
    done = subprocess.run(
        [python, str(CLIENT), str(folder / "jobs.json"), str(folder / "out.json")],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    results = json.loads((folder / "out.json").read_text())
    return {key: (result, job["times"]) for key, result, job in zip(keys, results, jobs)}


@pytest.mark.parametrize("name", CHARACTERS)
def test_blender_puts_every_joint_where_load_gltf_does_at_rest_and_at_the_keys(imported, name):
    path = character_sample(name)
    runs = {k: v for k, v in imported.items() if k[0] == name}
    _, _, info = load_gltf(path)
    assert len(runs) == 1 + len(info.animations)
    for (_, animation), (result, times) in runs.items():
        skel, motion, info = load_gltf(path, animation)
        if animation is not None:
            assert (info.animations[animation] or f"Anim_{animation}") in result["tracks"]  # the animation was used
            first = first_key(path, animation)
            frames = [int(round((t - first) / motion.frame_time)) for t in times]
            values = motion.values[frames]
        else:
            frames, values = [0], skel.rest_pose().values[None]
        starts = bone_frames(skel, values).start_world  # (times, bones, 3)
        joints = {b.name: b.index for b in skel.bones if b.name in info.bone_nodes}
        skin_joints = {j for s in info.skins for j in s.joints} or set(joints)
        rest = starts[0, list(joints.values())]
        size = max(float(np.ptp(rest, axis=0).max()), 1e-3)
        worst, checked = 0.0, 0
        for k in range(len(frames)):
            heads = result["at"][str(k)]
            assert skin_joints <= set(heads), (name, animation, sorted(skin_joints - set(heads))[:5])
            for bone, i in joints.items():
                if bone in heads:
                    checked += 1
                    worst = max(worst, float(np.abs(np.array(heads[bone]) - TO_BLENDER @ starts[k, i]).max()))
        assert checked >= len(skin_joints) * len(frames)
        assert worst <= TOLERANCE * size, f"{name} {animation}: a joint is {worst:.3g} from Blender's (size {size:.3g})"
