"""The core stays numpy-only; the bundled data is what the script writes."""

from __future__ import annotations

import filecmp
import subprocess
import sys

import numpy as np
import pytest
from samples import REPO

import ik_viewer
from ik_viewer.resources import default_motion_path, default_skeleton_path


def test_core_imports_no_gl_or_ui():
    code = (
        "import sys, ik_viewer, ik_viewer.cli, ik_viewer.model.fk, ik_viewer.formats.asf, ik_viewer.formats.amc;"
        "bad = [m for m in ('moderngl', 'glfw', 'imgui_bundle', 'OpenGL') if m in sys.modules];"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


@pytest.mark.slow
def test_bundled_data_is_reproduced_by_its_script(tmp_path):
    subprocess.run([sys.executable, str(REPO / "scripts" / "make_default_data.py"), str(tmp_path)], check=True)
    for name in ("humanoid.asf", "humanoid_walk.amc", "humanoid_skate.amc"):
        assert filecmp.cmp(tmp_path / name, REPO / "data" / "asf_amc" / name, shallow=False), name


def test_bundled_humanoid_has_cmu_names_real_height_and_motion_in_limits():
    skel = ik_viewer.load_asf(default_skeleton_path())
    cmu = {
        "root", "lhipjoint", "lfemur", "ltibia", "lfoot", "ltoes", "rhipjoint", "rfemur", "rtibia",
        "rfoot", "rtoes", "lowerback", "upperback", "thorax", "lowerneck", "upperneck", "head",
        "lclavicle", "lhumerus", "lradius", "lwrist", "lhand", "lfingers", "lthumb", "rclavicle",
        "rhumerus", "rradius", "rwrist", "rhand", "rfingers", "rthumb",
    }  # fmt: skip
    assert set(skel.bone_names) == cmu
    assert skel.bones[skel.bone("rthumb").parent].name == "rhand"
    assert skel.bones[skel.bone("lclavicle").parent].name == "thorax"
    rest = ik_viewer.forward_kinematics(skel, skel.rest_pose())
    height_m = np.ptp(rest[:, 1]) * ik_viewer.metres_per_unit(skel)
    assert 1.5 < height_m < 1.9
    motion = ik_viewer.load_amc(default_motion_path(), skel)
    assert len(motion) >= 240  # a few seconds at 120 fps
    assert np.all(motion.values >= skel.lower_limits() - 1e-9)
    assert np.all(motion.values <= skel.upper_limits() + 1e-9)
    feet = ik_viewer.forward_kinematics(skel, motion)[:, [skel.index("ltoes"), skel.index("rtoes")], 1]
    assert feet.min() > -0.5  # the walk stays above the ground


def test_cli_fk_default_skeleton_rest_pose():
    out = subprocess.run([sys.executable, "-m", "ik_viewer", "fk", "--json"], capture_output=True, text=True)
    import json

    data = json.loads(out.stdout)
    assert data["frame"] is None
    skel = ik_viewer.load_asf(default_skeleton_path())
    rest = ik_viewer.forward_kinematics(skel, skel.rest_pose())
    np.testing.assert_allclose([data["bones"][n]["end"] for n in skel.bone_names], rest)


def test_readme_quick_start_is_two_commands_and_ci_runs_the_test_one():
    readme = (REPO / "README.md").read_text()
    block = readme.split("## Quick start", 1)[1].split("```bash\n", 1)[1].split("```", 1)[0]
    commands = [line for line in block.splitlines() if line.strip()]
    assert commands == ["pip install . && ik-viewer", "pip install -e '.[test,cluster]' && pytest"]
    ci = (REPO / ".ci" / "run").read_text()
    install, run = commands[1].split(" && ")
    assert install in ci and "\npytest\n" in ci
