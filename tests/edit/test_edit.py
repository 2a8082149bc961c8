"""Motion editing: contacts, foot-skate cleanup, keyed edits, MotionEdit, whole-clip save."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest
from samples import ALL_PAIRS, humanoid, sample

from ik_viewer import IKViewerError, Motion, forward_kinematics, load_amc, load_asf, write_amc
from ik_viewer.edit import (
    CleanFeet,
    KeyPose,
    MotionEdit,
    clean_foot_skate,
    detect_contacts,
    edits_path,
    falloff_weights,
    key_pose,
    solve_key,
)
from ik_viewer.edit.keys import wrap_angles
from ik_viewer.errors import BoneNameError, ParseError, SettingsError
from ik_viewer.resources import default_motion_path, skate_motion_path

SKEL = humanoid()
LEG_BONES = ("lfemur", "ltibia", "lfoot", "ltoes", "rfemur", "rtibia", "rfoot", "rtoes")


@cache
def skate() -> Motion:
    return load_amc(skate_motion_path(), SKEL)


@cache
def cleaned_skate():
    return clean_foot_skate(SKEL, skate())


def leg_mask(skel) -> np.ndarray:
    mask = np.zeros(skel.n_dofs, dtype=bool)
    for name in LEG_BONES:
        mask[skel.bone(name).dof_slice] = True
    root = skel.bones[0]
    mask[[root.dof_start + k for k, d in enumerate(root.dofs) if d.startswith("t")]] = True
    return mask


# --------------------------------------------------------------------------- falloff


@pytest.mark.parametrize("falloff", ["smooth", "smoother"])
def test_falloff_is_one_to_zero_monotone_and_flat_at_both_ends(falloff):
    d = np.linspace(0.0, 12.0, 1201)
    w = falloff_weights(d, 10.0, falloff)
    assert w[0] == 1.0 and np.all(w[d >= 10.0] == 0.0)
    assert np.all(np.diff(w) <= 0.0)
    slope = np.diff(w) / np.diff(d)
    assert abs(slope[0]) < 1e-2 and abs(slope[999]) < 1e-2  # C1: zero slope at both ends
    with pytest.raises(SettingsError, match="smooth"):
        falloff_weights(d, 10.0, "linear")


# --------------------------------------------------------------------------- contacts


def test_contacts_on_the_bundled_clips_alternate_feet():
    # The bundled walk plants each foot as a walk does, about 60 % of each gait cycle (it was
    # about 8 frames in 120 before the clip was rebuilt): one step per foot per second of the
    # 3 s walk, the right foot also down as the clip starts (half a cycle later than the left).
    for path in (default_motion_path(), skate_motion_path()):
        c = detect_contacts(SKEL, load_amc(path, SKEL))
        assert c.points == ("lfoot", "rfoot", "ltoes", "rtoes")
        for p in c.points:
            spans = c.spans[p]
            assert len(spans) == (4 if p.startswith("r") else 3)
            for a, b in spans:
                assert 0 <= a <= b < c.n_frames
            whole = [(a, b) for a, b in spans if a > 0 and b < c.n_frames - 1]
            assert len(whole) >= 2 and all(0.45 * 120 <= b - a + 1 <= 0.65 * 120 for a, b in whole)
            assert 0.5 < c.planted()[c.points.index(p)].mean() < 0.66
        left, right = c.spans["ltoes"][1][0], c.spans["rtoes"][1][0]
        assert right - left == pytest.approx(-60, abs=3)  # half a gait cycle apart


@pytest.mark.parametrize(("asf", "amc"), [p for p in ALL_PAIRS if p[0].startswith(("cmu", "charleston", "nctu"))])
def test_contacts_on_the_samples(asf, amc):
    skel = load_asf(sample(asf))
    motion = load_amc(sample(amc), skel)
    c = detect_contacts(skel, motion)
    planted = c.planted()
    assert planted.shape == (4, len(motion))
    for p in c.points:
        spans = c.spans[p]
        assert all(b1 < a2 for (_, b1), (a2, _) in zip(spans, spans[1:]))  # ordered, apart
    if len(motion) > 100:  # whole clips: the feet are planted a good part of the time
        assert 0.1 < planted.mean() < 0.95  # a run has flight phases


def test_contacts_errors():
    motion = skate()
    with pytest.raises(BoneNameError):
        detect_contacts(SKEL, motion, ["nosuchbone"])
    with pytest.raises(SettingsError, match="height"):
        detect_contacts(SKEL, motion, height=-1.0)
    with pytest.raises(SettingsError, match="up"):
        detect_contacts(SKEL, motion, up="w")
    with pytest.raises(IKViewerError, match="no frames"):
        detect_contacts(SKEL, Motion(np.zeros((0, SKEL.n_dofs)), np.zeros(0)))
    # No span: not an error (the skating feet slide at 0.13 m/s: none is ever this slow; a tiny
    # height would not do, the planted points rest exactly on their ground level)
    empty = detect_contacts(SKEL, motion, speed=1e-9)
    assert empty.n_spans == 0
    out, report = clean_foot_skate(SKEL, motion, empty)
    np.testing.assert_array_equal(out.values, motion.values)
    assert report.changed_frames == 0 and report.slide_before_mm == 0.0


# --------------------------------------------------------------------------- cleanup


def test_cleanup_cuts_the_slide_of_the_skating_clip():
    out, report = cleaned_skate()
    assert report.slide_before_mm > 1.0
    assert report.slide_after_mm < 0.1 * report.slide_before_mm
    assert report.max_drift_mm < 5.0
    # A walk always has a foot down: nearly every frame is in a span or its blend and changes
    # (the old clip's short spans left most frames alone).
    assert 0.9 * len(out) < report.changed_frames <= len(out) and report.seconds > 0
    np.testing.assert_array_equal(out.frame_numbers, skate().frame_numbers)


def test_cleanup_leaves_frames_outside_the_spans_and_blend_and_the_upper_body_bit_identical():
    motion = skate()
    out, report = cleaned_skate()
    blend_frames = math.ceil(0.1 * 120)
    near = np.zeros(len(motion), dtype=bool)
    for spans in report.contacts.spans.values():
        for a, b in spans:
            near[max(0, a - blend_frames) : b + blend_frames + 1] = True
    np.testing.assert_array_equal(out.values[~near], motion.values[~near])
    legs = leg_mask(SKEL)
    np.testing.assert_array_equal(out.values[:, ~legs], motion.values[:, ~legs])


def test_cleanup_holds_limits_never_flips_and_stays_smooth():
    motion = skate()
    out, _ = cleaned_skate()
    lo, hi = SKEL.lower_limits(), SKEL.upper_limits()
    over_in = np.maximum(motion.values - hi, 0) + np.maximum(lo - motion.values, 0)
    over_out = np.maximum(out.values - hi, 0) + np.maximum(lo - out.values, 0)
    assert np.all(over_out <= over_in + 1e-12)
    rot = SKEL.rotation_mask()
    assert np.abs(out.values - motion.values)[:, rot].max() < math.radians(60)
    # no pop: a jump of the change would give a second difference as large as the
    # change itself (the synthetic input is too smooth for the acceleration ratio of
    # tests/test_edit_cmu.py, which checks real walks)
    change = (out.values - motion.values)[:, rot]
    assert np.abs(np.diff(change, 2, axis=0)).max() <= 0.5 * np.abs(change).max()


def test_cleanup_without_root_keeps_the_root():
    motion = skate()
    out, report = clean_foot_skate(SKEL, motion, root=False)
    root = SKEL.bones[0].dof_slice
    np.testing.assert_array_equal(out.values[:, root], motion.values[:, root])
    assert report.slide_after_mm < 0.5 * report.slide_before_mm
    with pytest.raises(SettingsError, match="blend"):
        clean_foot_skate(SKEL, motion, blend=-0.1)


# --------------------------------------------------------------------------- keys


def reachable_target(motion: Motion, index: int, bone: str, offset=(1.0, 1.5, 0.5)) -> tuple[float, float, float]:
    p = forward_kinematics(SKEL, motion[index])[SKEL.index(bone)]
    return tuple(float(c) for c in p + np.array(offset))  # type: ignore[return-value]


def test_key_meets_its_target_and_leaves_frames_outside_the_window_identical():
    motion = skate()
    i = 150
    target = reachable_target(motion, i, "rfingers")
    key = solve_key(SKEL, motion, i, {"rfingers": target}, start="lowerback", window=(40, 25))
    assert key.ik.converged and (key.first, key.last) == (111, 174)
    p = forward_kinematics(SKEL, key.motion[i])[SKEL.index("rfingers")]
    assert np.linalg.norm(p - target) < 1e-3 + 1e-9
    outside = np.ones(len(motion), dtype=bool)
    outside[key.first : key.last + 1] = False
    np.testing.assert_array_equal(key.motion.values[outside], motion.values[outside])
    # the change falls monotonically away from the key on both sides
    change = np.abs(key.motion.values - motion.values).max(axis=1)
    assert np.all(np.diff(change[key.first : i + 1]) >= -1e-15)
    assert np.all(np.diff(change[i : key.last + 1]) <= 1e-15)


def test_key_angles_take_the_short_way():
    rot = np.array([True, True, False])
    wrapped = wrap_angles(np.array([math.radians(350), math.radians(-190), 400.0]), rot)
    np.testing.assert_allclose(wrapped, [math.radians(-10), math.radians(170), 400.0])


def test_key_errors():
    motion = skate()
    with pytest.raises(IKViewerError, match="frame index"):
        key_pose(SKEL, motion, len(motion), {"rfingers": (0, 0, 0)})
    with pytest.raises(IKViewerError, match="window"):
        key_pose(SKEL, motion, 3, {"rfingers": (0, 0, 0)}, window=(-1, 3))
    with pytest.raises(BoneNameError):
        key_pose(SKEL, motion, 3, {"nosuch": (0, 0, 0)})


# --------------------------------------------------------------------------- MotionEdit


def two_keys(motion: Motion) -> tuple[KeyPose, KeyPose]:
    n = motion.frame_numbers
    a = KeyPose.make(int(n[100]), {"rfingers": reachable_target(motion, 100, "rfingers")}, start="lowerback")
    b = KeyPose.make(
        int(n[110]), {"rfingers": reachable_target(motion, 110, "rfingers", (-1.0, 2.0, 0.0))}, start="lowerback"
    )
    return a, b


def test_layered_keys_the_last_meets_its_target_and_removing_one_restores():
    motion = skate()
    a, b = two_keys(motion)
    edit = MotionEdit(SKEL, motion).add(CleanFeet()).add(a).add(b)
    result = edit.run()
    p = forward_kinematics(SKEL, result.motion[110])[SKEL.index("rfingers")]
    assert np.linalg.norm(p - np.array(b.targets[0][1])) < 1e-3 + 1e-9
    without_a = edit.remove(1).apply()
    fresh = MotionEdit(SKEL, motion, (CleanFeet(), b)).apply()
    np.testing.assert_array_equal(without_a.values, fresh.values)
    np.testing.assert_array_equal(edit.remove(2).remove(1).remove(0).apply().values, motion.values)
    np.testing.assert_array_equal(motion.values, skate().values)  # the original is never changed


def test_motion_edit_json_round_trip(tmp_path):
    motion = skate()
    a, b = two_keys(motion)
    edit = MotionEdit(SKEL, motion, (CleanFeet(blend=0.2, root=False, points=("ltoes", "rtoes")), a, b), fps=100.0)
    path = edits_path(tmp_path / "walk.amc")
    assert path.name == "walk.edits.json"
    edit.save(path, "walk.amc")
    back = MotionEdit.load(path, SKEL, motion)
    assert back.ops == edit.ops and back.fps == 100.0
    np.testing.assert_array_equal(back.apply().values, edit.apply().values)
    path.write_text('{"format": "ik-viewer-edits", "version": 1, "ops": [{"op": "twist"}]}')
    with pytest.raises(ParseError, match="unknown edit"):
        MotionEdit.load(path, SKEL, motion)
    path.write_text("{\n  nope")
    with pytest.raises(ParseError, match=r"walk\.edits\.json:2"):
        MotionEdit.load(path, SKEL, motion)


def test_whole_clip_save_keeps_frame_numbers_and_values(tmp_path):
    motion = skate()
    shifted = Motion(motion.values, motion.frame_numbers + 40)
    out, _ = clean_foot_skate(SKEL, shifted)
    write_amc(tmp_path / "out.amc", SKEL, out)
    back = load_amc(tmp_path / "out.amc", SKEL)
    np.testing.assert_array_equal(back.frame_numbers, shifted.frame_numbers)
    np.testing.assert_allclose(back.values, out.values, rtol=0, atol=1e-9)
    untouched = np.all(out.values == shifted.values, axis=1)
    np.testing.assert_allclose(back.values[untouched], shifted.values[untouched], rtol=0, atol=1e-9)


def test_key_pose_is_solve_keys_motion_with_the_same_options():
    motion = skate()
    options = {"start": "lowerback", "window": (10, 5), "falloff": "smoother"}
    target = {"rfingers": reachable_target(motion, 50, "rfingers")}
    keyed = solve_key(SKEL, motion, 50, target, **options).motion
    np.testing.assert_array_equal(key_pose(SKEL, motion, 50, target, **options).values, keyed.values)
    with pytest.raises(TypeError):  # the options are keywords, and only solve_key's
        key_pose(SKEL, motion, 50, target, windows=(1, 1))


def test_the_cleanup_names_stay_where_they_were():
    from ik_viewer import edit
    from ik_viewer.edit import feet
    from ik_viewer.edit.feet import report, solve, targets

    assert edit.clean_foot_skate is feet.clean_foot_skate and edit.CleanupReport is report.CleanupReport
    assert feet.foot_targets is targets.foot_targets and feet.solve_legs is solve.solve_legs
    assert feet.slide_mm is report.slide_mm


# --------------------------------------------------------------------------- frame rate (#29)


def test_a_motion_knows_its_rate():
    from ik_viewer.model.skeleton import DEFAULT_FPS

    motion = skate()
    assert motion.frame_time is None and motion.fps == DEFAULT_FPS  # an AMC read without a rate
    at_30 = load_amc(skate_motion_path(), SKEL, fps=30.0)
    assert at_30.fps == pytest.approx(30.0) and at_30.frame_time == pytest.approx(1 / 30)
    np.testing.assert_array_equal(at_30.values, motion.values)
    with pytest.raises(SettingsError, match="fps"):
        load_amc(skate_motion_path(), SKEL, fps=0.0)
    # fps=None everywhere is the motion's own: the contacts, the cleanup and MotionEdit
    assert detect_contacts(SKEL, at_30).fps == pytest.approx(30.0)
    assert clean_foot_skate(SKEL, at_30)[1].contacts.fps == pytest.approx(30.0)
    assert MotionEdit(SKEL, at_30).rate == pytest.approx(30.0) and MotionEdit(SKEL, at_30, fps=50.0).rate == 50.0


def _resampled(motion: Motion, skel, factor: int) -> Motion:
    """``motion`` at ``factor`` times its rate: each DOF linearly between the frames (angles unwrapped)."""
    rot = skel.rotation_mask()
    values = motion.values.copy()
    values[:, rot] = np.unwrap(values[:, rot], axis=0)
    n = len(motion)
    t = np.arange((n - 1) * factor + 1) / factor
    out = np.stack([np.interp(t, np.arange(n), values[:, j]) for j in range(values.shape[1])], axis=1)
    return Motion(out, np.arange(1, len(t) + 1), frame_time=motion.frame_time / factor)


def test_contacts_default_to_the_motions_own_rate_on_a_30_fps_clip():
    from samples import rig_sample

    from ik_viewer import load_bvh

    skel, motion = load_bvh(rig_sample("bn1_walk_normal_001.bvh"))
    assert motion.fps == pytest.approx(30.0, rel=1e-4)
    own = detect_contacts(skel, motion)  # no fps given
    given = detect_contacts(skel, motion, fps=1.0 / motion.frame_time)
    assert own.spans == given.spans and own.fps == given.fps and own.n_spans > 4
    assert own.spans != detect_contacts(skel, motion, fps=120.0).spans  # the old default read it 4x too fast
    fast = _resampled(motion, skel, 4)
    assert fast.fps == pytest.approx(120.0, rel=1e-4)
    spans_120 = detect_contacts(skel, fast).spans
    for point in own.points:
        slow, quick = own.spans[point], spans_120[point]
        assert len(slow) == len(quick), (point, slow, quick)
        for (a, b), (c, d) in zip(slow, quick):
            assert abs(c / 4 - a) <= 2 and abs(d / 4 - b) <= 2, (point, (a, b), (c / 4, d / 4))


def test_the_defaults_live_on_the_op_types():
    import inspect

    from ik_viewer.edit.ops import CleanFeet as Ops

    contacts = inspect.signature(detect_contacts).parameters
    cleanup = inspect.signature(clean_foot_skate).parameters
    keyed = inspect.signature(solve_key).parameters
    assert CleanFeet is Ops
    for name in ("height", "speed", "min_frames", "up", "points"):
        assert contacts[name].default == getattr(CleanFeet, name)
    assert cleanup["blend"].default == CleanFeet.blend and cleanup["root"].default is CleanFeet.root is False
    assert keyed["window"].default == KeyPose.window and keyed["falloff"].default == KeyPose.falloff
    assert contacts["fps"].default is None and cleanup["fps"].default is None
    # an edits file without a rate (or null) runs at the motion's own
    at_30 = load_amc(skate_motion_path(), SKEL, fps=30.0)
    edit = MotionEdit(SKEL, at_30, (CleanFeet(),))
    back = MotionEdit.from_json(edit.to_json("walk.amc"), SKEL, at_30)
    assert edit.to_json()["fps"] is None and back.fps is None and back.rate == pytest.approx(30.0)
    assert back.run().reports[0].contacts.fps == pytest.approx(30.0)


def test_cleanup_with_root_moves_only_the_roots_translation_above_the_legs():
    motion = skate()
    out, _ = clean_foot_skate(SKEL, motion, root=True)
    legs = leg_mask(SKEL)
    root = SKEL.bones[0]
    translation = np.zeros(SKEL.n_dofs, dtype=bool)
    translation[[root.dof_start + k for k, d in enumerate(root.dofs) if d.startswith("t")]] = True
    np.testing.assert_array_equal(out.values[:, ~legs & ~translation], motion.values[:, ~legs & ~translation])
