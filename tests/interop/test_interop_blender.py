"""Interop with the real client: Blender 4.5's own BVH importer and exporter.

Blender runs in its own subprocess (``tests/blender_client.py``), once for every
file here and once more for the files it exported, under the Python that has
``bpy``: ``$IK_VIEWER_BLENDER_PYTHON``, else this one if it has it (``pip install
bpy==4.5.18``, Python 3.11). Without it the module skips with that reason; CI
installs it and fails on any skip.

Every comparison is in Blender's frame, a fixed signed permutation of the file's
axes (Blender is Z up: its ``(x, y, z)`` is the file's ``(x, -z, y)``), and
holds to 1e-5 of the skeleton's size:

* each pose bone's head in Blender sits where ik-viewer's FK puts the joint, for
  ik-viewer's ASF/AMC to BVH conversions (and where the source ASF bone starts)
  and for every shared BVH sample;
* a motion that ik-viewer retargets onto a BVH rig, written with that rig's hierarchy, reads in
  Blender with its joints where ik-viewer's retarget put them;
* a BVH that Blender exports (6 channels on its disconnected bones, positions
  that repeat OFFSET at rest) reads back with the positions Blender had.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from bvh_reference import parse
from samples import BVH_FILES, bvh_sample, sample

import ik_viewer
from ik_viewer.edit.retarget import retarget
from ik_viewer.formats.bvh import MOTIONBUILDER_NAMES, PositionRuleWarning, load_bvh, write_bvh
from ik_viewer.formats.inputs import write_motion
from ik_viewer.model.fk import bone_frames
from ik_viewer.resources import default_motion_path, default_skeleton_path

pytestmark = pytest.mark.interop

CLIENT = Path(__file__).with_name("blender_client.py")
#: Blender's (x, y, z) from the file's (x, y, z).
TO_BLENDER = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
TOLERANCE = 1e-5  # of the skeleton's size
# (ASF, AMC, joint names, rotation order) converted by ik-viewer; None: the bundled humanoid and walk.
CONVERSIONS = [
    ("cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc", None, "ZYX"),
    ("cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc", "motionbuilder", "XYZ"),
    ("endorphin/skeleton.asf", "endorphin/walking.amc", None, "YZX"),
    ("nctu_hw3/skeleton.asf", "nctu_hw3/IK.amc", None, "ZXY"),
    (None, None, None, "ZYX"),
]
EXPORTED = ["bvh_example.bvh", "cmu_12_01_walk.bvh", "conversion 1"]  # files that Blender exports again
# (ASF, AMC, target BVH) retargeted by ik-viewer, written as BVH with the target's hierarchy.
RETARGETS = [
    ("cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc", "bvh_example.bvh"),
    ("cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc", "bvh_test2.bvh"),
]


def missing(reason: str) -> None:
    """Skip with the reason, or fail under ``IK_VIEWER_NO_SKIPS=1`` (CI has every client)."""
    if os.environ.get("IK_VIEWER_NO_SKIPS") == "1":
        pytest.fail(f"IK_VIEWER_NO_SKIPS=1: {reason}")
    pytest.skip(reason)


def blender_python() -> str:
    """A Python with ``bpy``; without one the test is :func:`missing` it, with how to install it."""
    env = os.environ.get("IK_VIEWER_BLENDER_PYTHON")
    if env:
        return env
    if importlib.util.find_spec("bpy") is None:
        missing(
            "Blender's bpy is not installed: pip install bpy==4.5.18 (Python 3.11), "
            "or set IK_VIEWER_BLENDER_PYTHON to a Python that has it"
        )
    return sys.executable


def run_blender(python: str, jobs: list[dict], folder: Path, client: Path = CLIENT, timeout: int = 900) -> list[dict]:
    """What Blender's ``client`` script reports of each job (for this module's client: its import, and
    export, of each job's file), in one subprocess; the jobs and the results pass through ``folder``."""
    jobs_file, out_file = folder / "jobs.json", folder / "out.json"
    jobs_file.write_text(json.dumps(jobs))
    done = subprocess.run(
        [python, str(client), str(jobs_file), str(out_file)], capture_output=True, text=True, timeout=timeout
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(out_file.read_text())


def frames_to_check(n_frames: int) -> list[int]:
    """First, last and ten in between (1-based, as Blender's frames from 1)."""
    return sorted({int(round(f)) for f in np.linspace(1, n_frames, 12)})


def joint_positions(skel: ik_viewer.Skeleton, motion: ik_viewer.Motion, frames: list[int]) -> dict[str, np.ndarray]:
    """``{joint: (len(frames), 3)}``: where ik-viewer's FK puts each joint (a bone's start; never a helper)."""
    fr = bone_frames(skel, motion.values[np.array(frames) - 1])
    return {b.name: fr.start_world[:, b.index] for b in skel.bones if not b.helper}


def assert_same_heads(
    blender: dict, ours: dict[str, np.ndarray], frames: list[int], what: str, axes: np.ndarray = TO_BLENDER
) -> None:
    """Blender's heads against file-frame positions (``axes`` takes them to Blender's), by name, within 1e-5
    of the size."""
    heads = {
        name: np.array([blender["heads"][str(f)][name] for f in frames]) for name in blender["heads"][str(frames[0])]
    }
    assert set(heads) == set(ours), f"{what}: Blender's bones {sorted(set(heads) ^ set(ours))} differ"
    points = np.concatenate(list(ours.values()))
    size = float(np.ptp(points, axis=0).max())
    worst = max(float(np.abs(heads[n] - ours[n] @ axes.T).max()) for n in ours)
    assert worst <= TOLERANCE * size, f"{what}: a head is {worst:.3g} from ik-viewer's joint (size {size:.4g})"


@pytest.fixture(scope="module")
def blender(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """Every file of this module through Blender: the conversions, the samples, and Blender's own exports."""
    python = blender_python()
    folder = tmp_path_factory.mktemp("blender")
    files: dict[str, Path] = {}
    for k, (asf, amc, names, order) in enumerate(CONVERSIONS):
        skel = ik_viewer.load_asf(sample(asf) if asf else default_skeleton_path())
        motion = ik_viewer.load_amc(sample(amc) if amc else default_motion_path(), skel)
        files[f"conversion {k}"] = folder / f"conversion{k}.bvh"
        write_bvh(files[f"conversion {k}"], skel, motion, order=order, names=names)
    for name in BVH_FILES:
        files[name] = bvh_sample(name)
    for k, (asf, amc, target) in enumerate(RETARGETS):
        skel = ik_viewer.load_asf(sample(asf))
        out, _ = retarget(skel, ik_viewer.load_amc(sample(amc), skel), load_bvh(bvh_sample(target))[0])
        files[f"retarget {k}"] = folder / f"retarget{k}.bvh"
        write_motion(files[f"retarget {k}"], load_bvh(bvh_sample(target))[0], out)
    jobs = []
    for key, path in files.items():
        n_frames = parse(path.read_text().replace("\r", "\n"))[1].shape[0]
        export = str(folder / f"exported_{path.name}") if key in EXPORTED else None
        jobs.append({"bvh": str(path), "frames": frames_to_check(n_frames), "export": export})
    results = dict(zip(files, run_blender(python, jobs, folder)))
    exports = [Path(j["export"]) for j in jobs if j["export"]]
    again = run_blender(python, [{"bvh": str(p), "frames": [1], "export": None} for p in exports], folder)
    return {"files": files, "jobs": dict(zip(files, jobs)), "results": results, "exports": dict(zip(exports, again))}


@pytest.mark.parametrize("k", range(len(CONVERSIONS)))
def test_blender_places_converted_joints_where_ik_viewer_and_the_asf_do(blender, k):
    key = f"conversion {k}"
    path, frames, result = blender["files"][key], blender["jobs"][key]["frames"], blender["results"][key]
    assert result["range"] == [1, len(load_bvh(path)[1])]
    skel, motion = load_bvh(path)
    assert_same_heads(result, joint_positions(skel, motion, frames), frames, f"{key} read by ik-viewer")
    asf, amc, names, _ = CONVERSIONS[k]
    source = ik_viewer.load_asf(sample(asf) if asf else default_skeleton_path())
    source_motion = ik_viewer.load_amc(sample(amc) if amc else default_motion_path(), source)
    rename = {a: b for a, b in MOTIONBUILDER_NAMES.items()} if names else {}
    starts = bone_frames(source, source_motion.values[np.array(frames) - 1]).start_world
    want = {rename.get(b.name, b.name): starts[:, b.index] for b in source.bones}
    assert_same_heads(result, want, frames, f"{key}, the source ASF/AMC")


@pytest.mark.parametrize("k", range(len(RETARGETS)))
def test_blender_places_retargeted_joints_where_ik_viewer_does(blender, k):
    key = f"retarget {k}"
    path, frames, result = blender["files"][key], blender["jobs"][key]["frames"], blender["results"][key]
    skel, motion = load_bvh(path)
    assert result["range"] == [1, len(motion)]
    assert_same_heads(result, joint_positions(skel, motion, frames), frames, f"{key} read by ik-viewer")
    asf, amc, target = RETARGETS[k]
    source = ik_viewer.load_asf(sample(asf))
    target_skel = load_bvh(bvh_sample(target))[0]
    ours, _ = retarget(source, ik_viewer.load_amc(sample(amc), source), target_skel)
    assert_same_heads(result, joint_positions(target_skel, ours, frames), frames, f"{key}, the retarget in memory")


@pytest.mark.parametrize("name", BVH_FILES)
def test_blender_places_sample_joints_where_ik_viewer_does(blender, name):
    path, frames, result = blender["files"][name], blender["jobs"][name]["frames"], blender["results"][name]
    skel, motion = load_bvh(path)
    assert result["range"][0] == 1 and result["range"][1] == max(len(motion), 1)
    assert_same_heads(result, joint_positions(skel, motion, frames), frames, name)


@pytest.mark.parametrize("name", EXPORTED)
def test_a_bvh_that_blender_exports_reads_back_with_blenders_positions(blender, name):
    frames, result = blender["jobs"][name]["frames"], blender["results"][name]
    exported = Path(blender["jobs"][name]["export"])
    joints, values, _ = parse(exported.read_text())
    # Blender's own way: 6 channels on disconnected bones whose positions repeat OFFSET at rest, so the two
    # position rules disagree and the reader must say which it took.
    assert any(len(j.channels) == 6 and j.parent >= 0 and j.offset.any() for j in joints), name
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        skel, motion = load_bvh(exported)
    said = [str(w.message) for w in caught if issubclass(w.category, PositionRuleWarning)]
    assert len(said) == 1 and "replacing OFFSET, as Blender does" in said[0], said
    # Blender's exporter writes its own world axes (Z up): the export's frame is Blender's.
    assert_same_heads(result, joint_positions(skel, motion, frames), frames, f"{name} exported", np.eye(3))
    # and Blender reads its own export as it had it
    assert_same_heads(blender["exports"][exported], joint_positions(skel, motion, [1]), [1], f"{name} re-imported")
