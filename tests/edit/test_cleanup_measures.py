"""The foot-skate cleanup on whole real clips, judged by issues #14's and #25's own measures
(``tests/skate_measures.py``: a detector and numbers that share nothing with ``ik_viewer.edit``).

The slide is measured on each foot's least-moving planted point in each step (``step_cut``), as #25
defines it, so that a toe rolling on a planted ball is not slide; the slide of every planted point
(``cut``) is printed beside it."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from samples import bvh_sample, rig_sample, sample
from skate_measures import (
    BANDAI_LEGS,
    BIOVISION_LEGS,
    CMU_LEGS,
    DAZ_LEGS,
    MIXAMO7_LEGS,
    MOTIONBUILDER_LEGS,
    Legs,
    Scores,
    metres_of,
    score,
    upper_body,
)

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


def assert_untouched_above_the_legs(skel: Skeleton, before: Motion, after: Motion, legs: Legs) -> None:
    """The upper body's values and the root's (rotation and translation), bit for bit; every frame kept;
    no new limit breaks."""
    keep = np.zeros(skel.n_dofs, dtype=bool)
    for i in upper_body(skel, legs):
        keep[skel.bones[i].dof_slice] = True
    np.testing.assert_array_equal(after.values[:, keep], before.values[:, keep])
    np.testing.assert_array_equal(after.frame_numbers, before.frame_numbers)
    lo, hi = skel.lower_limits(), skel.upper_limits()
    over_in = np.maximum(before.values - hi, 0) + np.maximum(lo - before.values, 0)
    over_out = np.maximum(after.values - hi, 0) + np.maximum(lo - after.values, 0)
    assert np.all(over_out <= over_in + 1e-12)


def assert_issue_25(s: Scores, cut: float) -> None:
    """#25's done-when, on one clip."""
    assert s.step_slide_before_m > 0.02, s  # the clip does skate
    assert s.step_cut >= cut, s
    assert s.acc99 <= 1.3 and s.legs99 <= 1.5 and s.acc999 <= 2.5, s
    assert s.bent_straight <= 0.01 and s.bend_lost <= 0.01, s
    assert s.turn95_deg <= 8.0 and s.turn_max_deg <= 25.0, s
    assert s.new_penetration_m <= 0.01, s
    assert s.upper_moved_m == 0.0 and s.upper99 == 1.0, s


CLIPS_KNOWN: dict[str, str] = {}


def _known(clip: str, why: str) -> pytest.MarkDecorator:
    return pytest.mark.xfail(strict=True, reason=f"{clip}: {why}")


@pytest.mark.parametrize(
    ("clip", "kind", "cut"),
    [pytest.param(*c, marks=_known(c[0], CLIPS_KNOWN[c[0]])) if c[0] in CLIPS_KNOWN else c for c in CLIPS],
    ids=[c[0].split()[-1] for c in CLIPS],
)
def test_cleanup_on_whole_clips_by_the_independent_measures(clip, kind, cut):
    skel, motion, legs = load(clip)
    cleaned, report = clean_foot_skate(skel, motion, fps=FPS)
    s = score(skel, motion, cleaned, legs, CMU_METRES_PER_UNIT, FPS)
    assert s.slide_before_m > 0.05, s  # these clips do skate
    assert s.step_cut >= cut, s  # #25: the least-moving planted point of each step
    assert s.acc99 <= 1.3 and s.acc999 <= 2.5, s
    assert s.upper99 <= 1.05, s
    assert s.straightened < 0.02, s
    assert_untouched_above_the_legs(skel, motion, cleaned, legs)
    assert report.slide_after_mm < report.slide_before_mm
    assert_issue_25(s, cut)


# One real file per rig family of other studios (../shared/rigs, SOURCES.txt); the crab is no humanoid.
RIGS = [
    ("bn1_walk_normal_001.bvh", BANDAI_LEGS, 0.90),  # a ground joint above the hips, 30 fps
    ("bn1_dance-short_normal_001.bvh", BANDAI_LEGS, 0.90),  # 1901 frames, bent knees, stepping feet
    ("xia_neutral_01_000.bvh", MOTIONBUILDER_LEGS, 0.90),  # CMU-type hips, toes of no length
    ("gan_Joe_Walk-In-Circle.bvh", MIXAMO7_LEGS, 0.90),  # a Mixamo prefix, 60 fps
    ("ci_94_01.bvh", BIOVISION_LEGS, 0.90),  # 3602 frames, Biovision names
    ("ci_05_20-daz.bvh", DAZ_LEGS, 0.80),  # DAZ: no toe joint (the ankle and the foot's end are held)
]
KNOWN: dict[str, str] = {}


@pytest.mark.parametrize(
    ("name", "legs", "cut"),
    [pytest.param(*r, marks=_known(r[0], KNOWN[r[0]])) if r[0] in KNOWN else r for r in RIGS],
    ids=[r[0] for r in RIGS],
)
def test_cleanup_on_every_rig_family(name, legs, cut):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the readers' notes on each family's quirks
        skel, motion = load_bvh(rig_sample(name))
    cleaned, _ = clean_foot_skate(skel, motion)  # no fps, no points: the file's own rate, the rig's own feet
    s = score(skel, motion, cleaned, legs, metres_of(skel, legs), motion.fps)
    print(name, s)
    assert_untouched_above_the_legs(skel, motion, cleaned, legs)
    assert_issue_25(s, cut)


def test_frames_far_from_every_contact_are_left_bit_for_bit():
    skel, motion, _ = load(CLIPS[0][0])
    cleaned, report = clean_foot_skate(skel, motion, fps=FPS, blend=0.1)
    near = np.zeros(len(motion), dtype=bool)
    for spans in report.contacts.spans.values():
        for a, b in spans:
            near[max(0, a - 12) : b + 13] = True
    assert (~near).any()
    np.testing.assert_array_equal(cleaned.values[~near], motion.values[~near])


def test_a_rig_without_toes_holds_its_ankle_and_its_foots_end():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        skel, motion = load_bvh(rig_sample("ci_05_20-daz.bvh"))
    _, report = clean_foot_skate(skel, motion)
    assert set(report.contacts.points) == {"lShin", "rShin", "lFoot", "rFoot"}
