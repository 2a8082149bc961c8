"""The foot-skate cleanup on whole real clips, judged by issue #14's own measures
(``tests/skate_measures.py``: a detector and numbers that share nothing with ``ik_viewer.edit``)."""

from __future__ import annotations

import numpy as np
import pytest
from samples import bvh_sample, sample
from skate_measures import CMU_LEGS, MOTIONBUILDER_LEGS, Legs, score, upper_body

from ik_viewer import Motion, Skeleton, load_amc, load_asf, load_bvh
from ik_viewer.edit import clean_foot_skate
from ik_viewer.model.humanoid import CMU_METRES_PER_UNIT

FPS = 120.0

# (clip, kind, slide cut needed): walks and dances >= 95 %, runs >= 85 %.
CLIPS = [
    ("cmu_11/11.asf cmu_11/11_01.amc", "walk", 0.95),  # 597 frames: shuffling, standing and turning
    ("cmu_07/07-walk.asf cmu_07/07_05-walk.amc", "walk", 0.95),
    ("charleston/charleston.asf charleston/charleston1.amc", "dance", 0.95),  # 506 frames
    ("nctu_hw3/skeleton.asf nctu_hw2/running.amc", "run", 0.85),
    ("cmu_12_01_walk.bvh", "walk", 0.95),  # the CMU BVH conversion, MotionBuilder names
]


def load(clip: str) -> tuple[Skeleton, Motion, Legs]:
    if clip.endswith(".bvh"):
        skel, motion = load_bvh(bvh_sample(clip))
        return skel, motion, MOTIONBUILDER_LEGS
    asf, amc = clip.split()
    skel = load_asf(sample(asf))
    return skel, load_amc(sample(amc), skel), CMU_LEGS


@pytest.mark.parametrize(("clip", "kind", "cut"), CLIPS, ids=[c[0].split()[-1] for c in CLIPS])
def test_cleanup_on_whole_clips_by_the_independent_measures(clip, kind, cut):
    skel, motion, legs = load(clip)
    cleaned, report = clean_foot_skate(skel, motion, fps=FPS)
    s = score(skel, motion, cleaned, legs, CMU_METRES_PER_UNIT, FPS)
    assert s.slide_before_m > 0.05, s  # these clips do skate
    assert s.cut >= cut, s
    assert s.acc99 <= 1.3 and s.acc999 <= 2.5, s
    assert s.upper99 <= 1.05, s
    assert s.straightened < 0.02, s
    # untouched: the upper body's and the root rotation's values, bit for bit
    keep = np.zeros(skel.n_dofs, dtype=bool)
    for i in upper_body(skel, legs):
        keep[skel.bones[i].dof_slice] = True
    root = skel.bones[0]
    keep[[root.dof_start + k for k, d in enumerate(root.dofs) if d.startswith("t")]] = False
    np.testing.assert_array_equal(cleaned.values[:, keep], motion.values[:, keep])
    # no new limit breaks, every frame kept
    lo, hi = skel.lower_limits(), skel.upper_limits()
    over_in = np.maximum(motion.values - hi, 0) + np.maximum(lo - motion.values, 0)
    over_out = np.maximum(cleaned.values - hi, 0) + np.maximum(lo - cleaned.values, 0)
    assert np.all(over_out <= over_in + 1e-12)
    np.testing.assert_array_equal(cleaned.frame_numbers, motion.frame_numbers)
    assert report.slide_after_mm < report.slide_before_mm


def test_frames_far_from_every_contact_are_left_bit_for_bit():
    skel, motion, _ = load(CLIPS[0][0])
    cleaned, report = clean_foot_skate(skel, motion, fps=FPS, blend=0.1)
    near = np.zeros(len(motion), dtype=bool)
    for spans in report.contacts.spans.values():
        for a, b in spans:
            near[max(0, a - 12) : b + 13] = True
    assert (~near).any()
    np.testing.assert_array_equal(cleaned.values[~near], motion.values[~near])
