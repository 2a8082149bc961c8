"""Interop of glTF 2.0 out with two real clients nobody here wrote.

* **The Khronos glTF validator** (``npm install gltf-validator``, run by Node in a
  subprocess, ``tests/interop/gltf_validator.js``) reports no error and no warning
  on every file written: ASF/AMC and BVH sources, ``.glb`` and ``.gltf``, with and
  without the body, and a one-pose file. It is found in
  ``$IK_VIEWER_GLTF_VALIDATOR`` (a ``node_modules`` folder holding
  ``gltf-validator``), else in the repository's ``.gltf-validator/node_modules``
  (what ``.ci/run`` installs).
* **Blender 4.5's own glTF importer** (``bpy.ops.import_scene.gltf``, in a subprocess
  under ``$IK_VIEWER_BLENDER_PYTHON``: ``tests/interop/blender_gltf_client.py``), with the
  scene's frame rate set to the clip's, places every bone head (a joint node, or an
  end node) where the independent FK puts the joint, End Site or leaf end:
  ``tests/independent_fk.py`` for ASF/AMC, ``tests/bvh_reference.py`` for BVH, in
  metres, in Blender's frame (Z up: its ``(x, y, z)`` is the file's ``(x, -z, y)``),
  to 1e-4 of the skeleton's size, at twelve frames of each clip.

Without a client the module skips with its install command; under
``IK_VIEWER_NO_SKIPS=1`` (CI) it fails instead.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from bvh_reference import parse, positions
from independent_fk import end_points
from samples import BVH_FILES, REPO, bvh_sample, sample
from test_interop_blender import TO_BLENDER, blender_python, missing, run_blender

import ik_viewer
from ik_viewer.formats.gltf import write_gltf
from ik_viewer.model.humanoid import metres_per_unit
from ik_viewer.resources import default_motion_path, default_skeleton_path

pytestmark = pytest.mark.interop

HERE = Path(__file__).parent
VALIDATOR_JS = HERE / "gltf_validator.js"
BLENDER_CLIENT = HERE / "blender_gltf_client.py"
VALIDATOR_VERSION = "2.0.0-dev.3.10"
TOLERANCE = 1e-4  # of the skeleton's size
# ASF/AMC sources (None: the bundled humanoid and walk); the BVH sources are every shared BVH sample.
ACCLAIM = [
    (None, None),
    ("cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc"),
    ("cmu_11/11.asf", "cmu_11/11_01.amc"),
    ("charleston/charleston.asf", "charleston/charleston1.amc"),
    ("endorphin/skeleton.asf", "endorphin/walking.amc"),
    ("tabs/test.asf", "tabs/test.amc"),
    ("nctu_hw3/skeleton.asf", "nctu_hw3/IK.amc"),
]


def validator_modules() -> Path | None:
    """The ``node_modules`` folder that holds ``gltf-validator``, or None."""
    env = os.environ.get("IK_VIEWER_GLTF_VALIDATOR")
    for folder in [Path(env)] if env else [REPO / ".gltf-validator" / "node_modules"]:
        if (folder / "gltf-validator" / "package.json").is_file():
            return folder
    return None


class Source:
    """One clip: its skeleton and motion, and the independent FK of its joints and ends."""

    def __init__(self, key: str, kind: str, skel: ik_viewer.Skeleton, motion: ik_viewer.Motion, path: Path) -> None:
        self.key, self.kind, self.skel, self.motion, self.path = key, kind, skel, motion, path
        self.scale = metres_per_unit(skel)

    def frames(self) -> list[int]:
        """First, last and ten in between (0-based)."""
        return sorted({int(round(f)) for f in np.linspace(0, len(self.motion) - 1, 12)})

    def reference(self, frame: int) -> tuple[dict[str, np.ndarray], dict[str, list[np.ndarray]]]:
        """``{joint: (3,)}`` and ``{joint: [its End Sites, or a leaf's end]}`` at ``frame``, in metres."""
        s = self.scale
        if self.kind == "bvh":
            joints, values, _ = parse(self.path.read_text().replace("\r", "\n"))
            p, ends = positions(joints, values[frame])
            has_child = {j.parent for j in joints}
            at = {j.name: p[i] * s for i, j in enumerate(joints)}
            tips = {
                j.name: [e * s for e in ends[i]] or ([] if i in has_child else [p[i] * s]) for i, j in enumerate(joints)
            }
            return at, tips
        ends = end_points(self.skel, self.motion.values[frame])
        bones = self.skel.bones
        at = {b.name: np.array(ends[bones[b.parent].name if b.parent >= 0 else b.name]) * s for b in bones}
        tips = {b.name: [np.array(ends[b.name]) * s] for b in bones if not self.skel.children(b.index)}
        return at, tips


def load_sources() -> list[Source]:
    out = []
    for asf, amc in ACCLAIM:
        skel = ik_viewer.load_asf(sample(asf) if asf else default_skeleton_path())
        motion = ik_viewer.load_amc(sample(amc) if amc else default_motion_path(), skel)
        out.append(Source(asf or "humanoid", "asf", skel, motion, Path(skel.path)))
    for name in BVH_FILES:
        path = bvh_sample(name)
        skel, motion = ik_viewer.load_bvh(path)
        out.append(Source(name, "bvh", skel, motion, path))
    return out


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Source, Path]]:
    """Every source as ``.glb`` and ``.gltf``, with and without the body, and one pose of the first."""
    folder = tmp_path_factory.mktemp("gltf")
    files: dict[str, tuple[Source, Path]] = {}
    for k, src in enumerate(load_sources()):
        for suffix in (".glb", ".gltf"):
            for mesh in (True, False):
                path = folder / f"clip{k}{'' if mesh else '_bare'}{suffix}"
                write_gltf(path, src.skel, src.motion, mesh=mesh)
                files[f"{src.key} {suffix}{'' if mesh else ' no mesh'}"] = (src, path)
    first = files[next(iter(files))][0]
    write_gltf(folder / "pose.glb", first.skel, first.motion[0])
    one = ik_viewer.Motion(first.motion.values[:1], first.motion.frame_numbers[:1])
    files["one pose .glb"] = (Source("one pose", first.kind, first.skel, one, first.path), folder / "pose.glb")
    return files


def validate(paths: list[Path], folder: Path) -> dict[str, dict]:
    """``{path: its report}`` of the Khronos validator on each file, in one Node run (skips without it)."""
    modules, node = validator_modules(), shutil.which("node")
    if node is None or modules is None:
        missing(
            "the Khronos glTF validator is not installed: "
            f"npm install --prefix .gltf-validator gltf-validator@{VALIDATOR_VERSION} (Node 20), "
            "or set IK_VIEWER_GLTF_VALIDATOR to a node_modules folder that holds it"
        )
    assert node is not None and modules is not None
    out = folder / "reports.json"
    done = subprocess.run(
        [node, str(VALIDATOR_JS), str(modules), str(out), *map(str, paths)], capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(out.read_text())


@pytest.fixture(scope="module")
def validated(written: dict[str, tuple[Source, Path]], tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    reports = validate([p for _, p in written.values()], tmp_path_factory.mktemp("validator"))
    return {key: reports[str(p)] for key, (_, p) in written.items()}


def test_the_khronos_validator_finds_no_error_or_warning_in_any_file(validated):
    assert len(validated) == 4 * (len(ACCLAIM) + len(BVH_FILES)) + 1
    for key, report in validated.items():
        assert report["numErrors"] == 0 and report["numWarnings"] == 0, (key, report["messages"])
        # the validator read what was written: the joints, the animation, and (with it) the body
        info = report["info"]
        assert info["animationCount"] == 1 and info["hasSkins"], (key, info)
        assert info["drawCallCount"] == (0 if "no mesh" in key else 1), (key, info)


@pytest.fixture(scope="module")
def blender(written: dict[str, tuple[Source, Path]], tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    """Blender's import of every clip with its body as ``.glb``, and without it as ``.gltf``."""
    python = blender_python()
    chosen = {k: v for k, v in written.items() if k.endswith(" .glb") or k.endswith(".gltf no mesh")}
    jobs = [{"gltf": str(p), "fps": 1.0 / _frame_time(src), "frames": src.frames()} for src, p in chosen.values()]
    results = run_blender(python, jobs, tmp_path_factory.mktemp("blender_gltf"), BLENDER_CLIENT)
    return dict(zip(chosen, results))


def _frame_time(src: Source) -> float:
    return src.motion.frame_time or 1.0 / 120.0  # an AMC is keyed at 120 fps (write_gltf's default)


def test_blender_places_every_joint_where_the_independent_fk_does(blender, written):
    assert len(blender) == 2 * (len(ACCLAIM) + len(BVH_FILES)) + 1  # and the one pose
    for key, result in blender.items():
        src, _ = written[key]
        n = len(src.motion)
        rate = result["fps"] / result["fps_base"]
        assert abs(rate - 1.0 / _frame_time(src)) < 1e-6 * rate, key  # the scene runs at the clip's rate
        # a key per frame, frame 0 at 0 s; Blender's importer puts time t at frame t·fps·fps_base, which is
        # frame k·fps_base² for the clip's frame k (whole frames at a whole rate)
        keys = np.array(result["keys"])
        assert len(keys) == n and keys[0] == 0, key
        np.testing.assert_allclose(keys, np.arange(n) * result["fps_base"] ** 2, rtol=0, atol=1e-3, err_msg=key)
        assert result["meshes"] == ([] if "no mesh" in key else ["body"]), key
        worst, size = 0.0, 0.0
        for k in src.frames():
            heads = {name: np.array(p) for name, p in result["heads"][str(k)].items()}
            joints, tips = src.reference(k)
            size = max(size, float(np.ptp(np.array(list(joints.values())), axis=0).max()))
            assert set(joints) <= set(heads), (key, sorted(set(joints) - set(heads)))
            for name, p in joints.items():
                worst = max(worst, float(np.abs(heads[name] - TO_BLENDER @ p).max()))
            others = [heads[b] for b in set(heads) - set(joints)]  # the end nodes
            assert len(others) == sum(len(t) for t in tips.values()), key
            for ends in tips.values():
                for e in ends:
                    worst = max(worst, min(float(np.abs(h - TO_BLENDER @ e).max()) for h in others))
        assert worst <= TOLERANCE * size, f"{key}: a bone head is {worst:.3g} m from the joint (size {size:.4g} m)"
