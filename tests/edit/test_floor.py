"""The floor lift (``edit/floor.py``): the body's lowest point stood on the floor on planted frames, eased in
and out, with no jump in its acceleration; measured here on made-up ``(F,)`` signals."""

from __future__ import annotations

import numpy as np
import pytest
from retarget_measures import RIGS, planted, points_from_asf
from samples import bvh_sample, sample

from ik_viewer import load_amc, load_asf, load_bvh
from ik_viewer.edit.floor import EASE_S, SMOOTH_S, floor_lift
from ik_viewer.edit.retarget import retarget
from ik_viewer.errors import SettingsError
from ik_viewer.model.fk import bone_frames
from ik_viewer.model.humanoid import find_humanoid, metres_per_unit

FPS = 120.0


def _mask(F: int, *runs: tuple[int, int]) -> np.ndarray:
    m = np.zeros(F, dtype=bool)
    for a, b in runs:
        m[a : b + 1] = True
    return m


def test_on_planted_frames_the_lowest_point_comes_to_the_floor():
    F = 600
    t = np.arange(F) / FPS
    lowest = 0.03 + 0.02 * np.sin(2.0 * np.pi * 0.8 * t)  # a slow roll, 1..5 cm above a floor at 0
    planted = _mask(F, (100, 220), (260, 400))
    lift = floor_lift(lowest, planted, 0.0, FPS)
    inner = _mask(F, (100 + 10, 220 - 10), (260 + 10, 400 - 10))
    assert np.abs((lowest + lift)[inner]).max() < 0.002  # within 2 mm of the floor (the smoothing's cost)
    # far from the planted frames (past the fade and the Gaussian's reach, and the frames just after the last
    # span that the fading lift would put under the floor, held on it) the lift is exactly 0
    reach = int(np.ceil(EASE_S * FPS + 3 * SMOOTH_S * FPS)) + 20
    assert np.all(lift[: 100 - reach] == 0.0) and np.all(lift[400 + reach + 1 :] == 0.0)
    # the 40-frame gap between the spans (1/3 s < twice the fade) is bridged: no dip back towards 0
    gap = lift[221:260]
    assert gap.min() >= min(lift[215], lift[265]) - 1e-3


def test_a_step_in_the_lowest_point_makes_no_pop():
    # the lowest point jumps 3 cm from one frame to the next (the heel's vertex gives way to the toes'), and the
    # lift starts at full height at the first planted frame: the lift's acceleration has no jump
    F = 400
    lowest = np.where(np.arange(F) < 200, 0.03, 0.0)
    planted = _mask(F, (100, 300))
    lift = floor_lift(lowest, planted, 0.0, FPS)
    acc = np.diff(lift, 2) * FPS**2  # m/s²
    jerk_per_frame = np.abs(np.diff(acc)).max()
    raw = np.where(planted, -lowest, 0.0)
    raw_jerk = np.abs(np.diff(np.diff(raw, 2) * FPS**2)).max()
    assert jerk_per_frame < 0.05 * raw_jerk  # 20 times smaller than the raw correction's
    # the 3 cm spread over more than 4 frames, all before the step (after it the lowest point would go under)
    assert np.abs(np.diff(lift)).max() < 0.03 / 4 and (lowest + lift).min() > -2e-3
    # it eases in before the span over EASE_S and reaches the full lift inside it
    ease = int(EASE_S * FPS)
    assert lift[100 - ease - 10] == 0.0 and lift[100 + 10] == pytest.approx(-0.03, abs=1e-4)


def test_the_lift_puts_nothing_into_the_floor():
    # planted with the lowest point 3 cm above the floor (the lift lowers the body), and just after the span the
    # other foot swings 1 cm above the floor: lowered with the span's lift as it fades, it would go 2 cm into
    # the floor; those frames are held on it instead
    F = 300
    lowest = np.full(F, 0.10)
    lowest[100:200] = 0.03
    lowest[200:230] = 0.01
    planted = _mask(F, (100, 199))
    slack = 0.003
    lift = floor_lift(lowest, planted, 0.0, FPS, slack=slack)
    assert (lowest + lift).min() > -slack - 0.002  # (the Gaussian's rounding of the held frames' edges)
    assert np.abs((lowest + lift)[110:190]).max() < 1e-3  # the planted frames still on the floor
    unguarded = floor_lift(lowest, planted, 0.0, FPS, slack=np.inf)
    assert (lowest + unguarded).min() < -0.015  # what the guard prevents
    assert np.abs(np.diff(lift, 3)).max() * FPS**3 < np.abs(np.diff(np.where(planted, -lowest, 0.0), 3)).max() * FPS**3


def test_nothing_planted_is_no_lift_and_bad_input_is_refused():
    assert np.all(floor_lift(np.ones(50), np.zeros(50, dtype=bool), 0.0, FPS) == 0.0)
    with pytest.raises(SettingsError, match="alike"):
        floor_lift(np.ones(50), np.zeros(49, dtype=bool), 0.0, FPS)
    with pytest.raises(SettingsError, match="finite"):
        floor_lift(np.full(50, np.nan), np.ones(50, dtype=bool), 0.0, FPS)
    with pytest.raises(SettingsError, match="fps"):
        floor_lift(np.ones(50), np.ones(50, dtype=bool), 0.0, 0.0)


def test_retarget_with_a_lowest_point_moves_the_body_rigidly_onto_the_floor():
    # a CMU walk onto the CMU BVH rig, its made-up "mesh" a point under the lower ankle that sinks and rises by
    # 3 cm every 0.8 s (a sole that rolls): on the source's planted frames (the independent detector) that
    # point comes to one height, every joint moved by one vertical lift
    src = load_asf(sample("cmu_07/07-walk.asf"))
    motion = load_amc(sample("cmu_07/07_05-walk.amc"), src)
    target, _ = load_bvh(bvh_sample("cmu_12_01_walk.bvh"))
    h = find_humanoid(target)
    ankles = [h.roles[f"{side}_foot"] for side in ("left", "right")]
    m = metres_per_unit(target)

    def lowest(values: np.ndarray) -> np.ndarray:
        roll = 0.015 * (1.0 - np.cos(2.0 * np.pi * np.arange(len(values)) / (0.8 * FPS)))
        return bone_frames(target, values).start_world[:, ankles, 1].min(axis=1) - roll / m

    plain, _ = retarget(src, motion, target)
    lifted, _ = retarget(src, motion, target, target_lowest=lowest)
    a, b = bone_frames(target, plain.values).start_world, bone_frames(target, lifted.values).start_world
    move = b - a
    assert np.abs(move - move[:, :1]).max() < 1e-9 and np.abs(move[:, :, [0, 2]]).max() < 1e-9  # rigid, vertical
    points = points_from_asf(RIGS["cmu_asf"], src, motion.values)
    masks = planted(points, FPS)
    either = masks["l"] | masks["r"]
    after, before = lowest(lifted.values)[either] * m, lowest(plain.values)[either] * m
    assert np.ptp(after) < 0.005 and np.ptp(before) > 0.02  # metres: on one floor within 5 mm, where it was not
