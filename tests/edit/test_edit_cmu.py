"""The done-when check of motion editing on real CMU walks, with its own measures.

Contacts here come from a detector written for this test alone (lowest few cm
of the clip, slow horizontally), not from ``ik_viewer.edit``, so the cleanup is
judged by a measure it was not tuned to.
"""

from __future__ import annotations

import numpy as np
import pytest
from samples import sample

from ik_viewer import Motion, forward_kinematics, load_amc, load_asf
from ik_viewer.edit import clean_foot_skate

WALKS = [
    ("cmu_11/11.asf", "cmu_11/11_01.amc"),  # standing, shuffling and turning on planted feet
    ("cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc"),
]
FPS = 120.0
M_PER_UNIT = 0.0254 / 0.45
LEGS = ("lfemur", "ltibia", "lfoot", "ltoes", "rfemur", "rtibia", "rfoot", "rtoes")


def planted_frames(p_world: np.ndarray) -> np.ndarray:
    """``(F,)`` True where a point (``(F, 3)``, file units) is within 3 cm of its lowest
    2 % height and slower than 0.3 m/s horizontally (central differences)."""
    y = p_world[:, 1] * M_PER_UNIT
    xz = p_world[:, [0, 2]] * M_PER_UNIT
    v = np.zeros(len(y))
    v[1:-1] = np.linalg.norm(xz[2:] - xz[:-2], axis=1) * FPS / 2
    v[0], v[-1] = v[1], v[-2]
    return (y < np.percentile(y, 2) + 0.03) & (v < 0.3)


def slide_mm_per_frame(p_world: np.ndarray, planted: np.ndarray) -> float:
    """Horizontal travel between consecutive planted frames, mm per planted frame."""
    both = planted[1:] & planted[:-1]
    step = np.linalg.norm(np.diff(p_world[:, [0, 2]], axis=0), axis=1)[both] * M_PER_UNIT * 1000
    return float(step.sum() / max(planted.sum(), 1))


def p99_acceleration(values: np.ndarray, columns: np.ndarray) -> float:
    """99th percentile of |second difference| × fps² over the given DOF columns (rad/s²)."""
    return float(np.percentile(np.abs(np.diff(values[:, columns], n=2, axis=0)) * FPS * FPS, 99))


@pytest.mark.slow
@pytest.mark.parametrize(("asf", "amc"), WALKS)
def test_clean_feet_on_real_walks(asf, amc):
    skel = load_asf(sample(asf))
    motion = load_amc(sample(amc), skel)
    cleaned, report = clean_foot_skate(skel, motion, fps=FPS)
    before = forward_kinematics(skel, motion)
    after = forward_kinematics(skel, cleaned)
    # slide of planted toes and balls, by the test's own detector on the input
    cut = []
    for bone in ("lfoot", "rfoot", "ltoes", "rtoes"):
        i = skel.index(bone)
        planted = planted_frames(before[:, i])
        s0, s1 = slide_mm_per_frame(before[:, i], planted), slide_mm_per_frame(after[:, i], planted)
        cut.append((s0, s1))
    total_before, total_after = sum(a for a, _ in cut), sum(b for _, b in cut)
    assert total_after <= 0.15 * total_before, cut
    # the upper body and the root rotation are untouched, bit for bit
    legs = np.zeros(skel.n_dofs, dtype=bool)
    for name in LEGS:
        legs[skel.bone(name).dof_slice] = True
    root = skel.bones[0]
    translation = [root.dof_start + k for k, d in enumerate(root.dofs) if d in ("tx", "ty", "tz")]
    legs[translation] = True
    np.testing.assert_array_equal(cleaned.values[:, ~legs], motion.values[:, ~legs])
    # no new limit breaks, no 360-degree flips
    lo, hi = skel.lower_limits(), skel.upper_limits()
    over_in = np.maximum(motion.values - hi, 0) + np.maximum(lo - motion.values, 0)
    over_out = np.maximum(cleaned.values - hi, 0) + np.maximum(lo - cleaned.values, 0)
    assert np.all(over_out <= over_in + 1e-12)
    rot = skel.rotation_mask()
    assert np.abs(cleaned.values - motion.values)[:, rot].max() < np.pi
    # smooth in time: the 99th-percentile joint acceleration of the legs at most 1.5x the input's
    cols = np.flatnonzero(legs & rot)
    assert p99_acceleration(cleaned.values, cols) <= 1.5 * p99_acceleration(motion.values, cols)
    assert isinstance(cleaned, Motion) and report.changed_frames > 0
