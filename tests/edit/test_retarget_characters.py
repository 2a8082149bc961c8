"""A CMU walk retargeted onto each humanoid glTF character of ``../shared/characters`` (``retarget --to
CHARACTER.glb``), judged from the written file alone by ``retarget_measures`` (the reference glTF reader's
node composition, which joint is which from a hand-written table): arms p95 at most 3 degrees, legs 6, the
pelvis line 8."""

from __future__ import annotations

from pathlib import Path

import pytest
from cli_run import run
from retarget_measures import CHARACTERS, RIGS, measure, points_from_asf, points_from_gltf
from samples import character_sample, sample

import ik_viewer
from ik_viewer.formats.gltf import load_gltf

ASF, AMC = "cmu_11/11.asf", "cmu_11/11_01.amc"


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "feet"),
    [
        ("CesiumMan.glb", True),
        ("VRoid_AnimeBoy/scene.gltf", True),
        ("KayKit_Mannequin/manny_med_mod.gltf", True),
        ("KayKit_Mannequin/manny_med_mod.gltf", False),
    ],
)
def test_a_cmu_walk_onto_each_humanoid_character(capsys, tmp_path, name, feet):
    out = tmp_path / "walk.glb"
    argv = ["retarget", sample(ASF), sample(AMC), "--to", character_sample(name), "--out", out]
    code, _, err = run(capsys, *argv, *([] if feet else ["--no-feet"]))
    assert code == 0, err
    skel = ik_viewer.load_asf(sample(ASF))
    src = points_from_asf(RIGS["cmu_asf"], skel, ik_viewer.load_amc(sample(AMC), skel).values)
    _, _, info = load_gltf(out)
    tgt = points_from_gltf(CHARACTERS[name], Path(out), info.animations.index("11_01"))
    scores = measure(src, tgt, 120.0)
    assert scores.frames_target == scores.frames_source == 597
    assert scores.arms <= 3.0 and scores.pelvis_line <= 8.0, scores
    assert scores.legs <= 6.0, scores
    print(f"{name} feet={feet}: arms {scores.arms:.1f}, legs {scores.legs:.1f}, pelvis {scores.pelvis_line:.1f}")
