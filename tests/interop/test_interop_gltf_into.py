"""Interop of a motion written into a character's own file (``retarget --to CHARACTER.glb``, ``write_into``)
with the Khronos glTF validator and Blender 4.5's glTF importer, nobody's code here.

* The validator (``tests/interop/gltf_validator.js`` under Node): every written file has no error, and no
  issue code the character itself did not have (0 errors on a clean character).
* Blender (``tests/interop/blender_gltf_into_client.py`` in a subprocess under ``$IK_VIEWER_BLENDER_PYTHON``):
  it imports the written file with as many meshes, materials, images, armatures and skinned meshes as the
  character's own; on the new animation, at sampled frames, every joint (a pose bone's head) is where FK of
  the written motion puts it, to 1e-5 of the character's size; and in the evaluated mesh (the armature
  applied) the lowest vertex is within 2 cm of the floor on frames where the source has a foot planted
  (the floor: the source's planted soles, measured by ``retarget_measures`` from the source's joints).

A CMU walk (subject 11, 597 frames) goes onto each humanoid character of ``../shared/characters``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from cli_run import run
from retarget_measures import RIGS, planted, points_from_asf, sole
from samples import character_sample, sample
from test_interop_blender import TO_BLENDER, blender_python, run_blender
from test_interop_gltf import validate

import ik_viewer
import ik_viewer.cli
from ik_viewer.formats.gltf import load_gltf, write_into
from ik_viewer.model.fk import bone_frames

pytestmark = [pytest.mark.interop, pytest.mark.slow]

HERE = Path(__file__).parent
CLIENT = HERE / "blender_gltf_into_client.py"
ASF, AMC = "cmu_11/11.asf", "cmu_11/11_01.amc"
FPS = 120
HUMANOIDS = {
    "CesiumMan.glb": ".glb",
    "KayKit_Mannequin/manny_med_mod.gltf": ".gltf",
    "VRoid_AnimeBoy/scene.gltf": ".glb",
}
OWN = ["Kenney_platformer_character.glb", "SimpleSkin.gltf"]  # their own first animation written back in
TOLERANCE = 1e-5  # of the character's size
FLOOR_M = 0.02
SAMPLED = 16  # planted frames sampled in Blender


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """``{character: the file written}``: the walk retargeted onto each humanoid, each other character's own
    first animation written into it."""
    folder = tmp_path_factory.mktemp("into")
    out = {}
    for name, suffix in HUMANOIDS.items():
        path = folder / (Path(name).stem + "_walk" + suffix)
        code = ik_viewer.cli.main(
            ["retarget", str(sample(ASF)), str(sample(AMC)), "--to", str(character_sample(name)), "--out", str(path)]
        )
        assert code == 0
        out[name] = path
    for name in OWN:
        skel, motion, _ = load_gltf(character_sample(name))
        path = folder / (Path(name).stem + "_again.glb")
        write_into(path, character_sample(name), skel, motion, name="again")
        out[name] = path
    return out


def _codes(report: dict) -> set[str]:
    return {m.split()[1] for m in report["messages"]}


def test_the_validator_finds_no_error_the_character_did_not_have(written, tmp_path):
    names = list(written)
    inputs = [character_sample(n) for n in names]
    reports = validate(inputs + [written[n] for n in names], tmp_path)
    for name, src in zip(names, inputs):
        before, after = reports[str(src)], reports[str(written[name])]
        assert after["numErrors"] <= before["numErrors"] and (before["numErrors"] or not after["numErrors"]), (
            name,
            after["messages"][:5],
        )
        errors_and_warnings = {m.split()[1] for m in after["messages"] if m.split()[0] in ("0", "1")}
        assert errors_and_warnings <= _codes(before), (name, errors_and_warnings - _codes(before))


@pytest.fixture(scope="module")
def blender(written, tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[dict, dict, list[int]]]:
    """``{character: (Blender on the character, Blender on the written file, the frames sampled)}``."""
    python = blender_python()
    src_skel = ik_viewer.load_asf(sample(ASF))
    src_points = points_from_asf(RIGS["cmu_asf"], src_skel, ik_viewer.load_amc(sample(AMC), src_skel).values)
    masks = planted(src_points, FPS)
    either = np.flatnonzero(masks["l"] | masks["r"])
    frames = sorted({int(either[k]) for k in np.linspace(0, len(either) - 1, SAMPLED).round().astype(int)})
    jobs, keys = [], []
    for name in HUMANOIDS:
        jobs.append({"gltf": str(character_sample(name)), "fps": FPS, "track": None, "frames": []})
        jobs.append({"gltf": str(written[name]), "fps": FPS, "track": "11_01", "frames": frames})
        keys.append(name)
    results = run_blender(python, jobs, tmp_path_factory.mktemp("blender_into"), CLIENT, timeout=1800)
    return {name: (results[2 * k], results[2 * k + 1], frames) for k, name in enumerate(keys)}


@pytest.mark.parametrize("name", list(HUMANOIDS))
def test_blender_imports_the_characters_file_whole_with_the_walk_where_fk_puts_it(blender, written, name):
    before, after, frames = blender[name]
    for what in ("meshes", "materials", "images", "armatures", "skinned"):
        assert after[what] == before[what], (name, what, after[what], before[what])
    skel, motion, info = load_gltf(written[name], animation="11_01")
    assert 1.0 / motion.frame_time == pytest.approx(FPS)
    starts = bone_frames(skel, motion.values[frames]).start_world
    size = float(np.ptp(starts[0, [skel.index(b) for b in info.bone_nodes]], axis=0).max())
    worst = 0.0
    for k, f in enumerate(frames):
        heads = after["heads"][str(f)]
        for bone in {j for s in info.skins for j in s.joints}:
            worst = max(worst, float(np.abs(np.array(heads[bone]) - TO_BLENDER @ starts[k, skel.index(bone)]).max()))
    assert worst <= TOLERANCE * size, f"{name}: a joint is {worst:.3g} from ik-viewer's FK (size {size:.3g})"


@pytest.mark.parametrize("name", list(HUMANOIDS))
def test_the_meshs_lowest_vertex_stands_on_the_floor_where_the_source_has_a_foot_planted(blender, name):
    _, after, frames = blender[name]
    src_skel = ik_viewer.load_asf(sample(ASF))
    src = points_from_asf(RIGS["cmu_asf"], src_skel, ik_viewer.load_amc(sample(AMC), src_skel).values)
    masks = planted(src, FPS)
    floor = float(np.median(np.concatenate([sole(src, p)[masks[p]] for p in "lr"])))
    lowest = np.array([after["lowest"][str(f)] for f in frames])
    off = lowest - floor
    print(f"{name}: lowest vertex minus the floor ({floor * 100:.1f} cm) on planted frames: "
          f"{off.min() * 100:+.2f} .. {off.max() * 100:+.2f} cm")  # fmt: skip
    assert np.abs(off).max() <= FLOOR_M, f"{name}: {off.min() * 100:+.2f} .. {off.max() * 100:+.2f} cm off the floor"


def test_the_command_line_writes_what_blender_read(capsys, written):
    # (the fixture ran the command line; here its output is named as it said)
    code, out, _ = run(capsys, "fk", written["CesiumMan.glb"], "--animation", "11_01", "--frame", "1", "--json")
    assert code == 0 and json.loads(out)["animation"]["frames"] == 597
