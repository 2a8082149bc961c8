"""Motion-editing benchmark: the foot-skate cleanup against the straightforward loop, and a keyed edit.

A script, not a test: ``python benchmarks/bench_edit.py [--tiles N] [--rounds K]``.

The baseline is the straightforward cleanup written here over the public ``solve_ik``: one solve
per leg per frame in which its foot is held, from the leg's thigh to its points, each frame from its
original pose, towards the same targets as the cleanup's (``FootTargets.targets``: the foot moved as one
body), the change of the leg's values faded out over 0.1 s around each held run in joint space. The
clips, in the same run: the bundled skating walk (360 frames), CMU 11_01 played ``N`` times forwards and
backwards in turn (default 4: 2388 frames, no seam), and the two long real clips of ``../shared/rigs``
(CMU 94_01, 3602 frames at 120 fps; the Bandai Namco dance, 1901 frames at 30 fps), when the samples are
there. Each round times both back to back (the machine is shared and its load changes); it prints the
medians, the median ratio, the issues' measures of both results (``tests/skate_measures.py``), and the
targets.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings

import numpy as np
from _common import REPO, SAMPLES, median_seconds

from ik_viewer import Motion, Skeleton, forward_kinematics, load_amc, load_asf, load_bvh, solve_ik
from ik_viewer.edit import clean_foot_skate, detect_contacts, key_pose
from ik_viewer.edit.contacts import point_positions
from ik_viewer.edit.falloff import falloff_weights
from ik_viewer.edit.feet import feet_of, foot_targets
from ik_viewer.ik import IKSettings
from ik_viewer.model.humanoid import metres_per_unit
from ik_viewer.resources import default_skeleton_path, samples_dir, skate_motion_path

sys.path.insert(0, str(REPO / "tests"))
from skate_measures import BANDAI_LEGS, BIOVISION_LEGS, CMU_LEGS, Legs, metres_of, score  # noqa: E402

BLEND_S = 0.1
RIGS = samples_dir("rigs")
LONG_RIGS = (("ci_94_01.bvh", BIOVISION_LEGS), ("bn1_dance-short_normal_001.bvh", BANDAI_LEGS))


def tiled(walk: Motion, tiles: int) -> Motion:
    """``walk`` played ``tiles`` times, forwards and backwards in turn: a long clip with no seam
    (every frame follows on from the one before, as in a real capture)."""
    v = walk.values
    values = np.concatenate([v if k % 2 == 0 else v[::-1] for k in range(tiles)])
    return Motion(values, np.arange(1, len(values) + 1), walk.frame_time)


def loop_cleanup(skel: Skeleton, motion: Motion, contacts) -> np.ndarray:
    """The straightforward cleanup: ``solve_ik`` per leg per held frame onto the cleanup's targets,
    the change faded in joint space over :data:`BLEND_S` around each held run."""
    original = point_positions(skel, motion.values, contacts.points)
    feet = feet_of(skel, contacts.points)
    goal = foot_targets(skel, contacts, feet, original, original, BLEND_S * contacts.fps)
    held = goal.holds > 0.0  # (F, k)
    settings = IKSettings(epsilon=2e-5 / metres_per_unit(skel), max_iterations=40, restarts=0, limit_bias=0.0)
    values = motion.values.copy()
    width = BLEND_S * contacts.fps
    for foot in feet:
        cols = list(foot.columns)
        frames = np.flatnonzero(held[:, cols].any(axis=1))
        change = np.zeros_like(values)
        for f in frames:
            targets = {contacts.points[c]: goal.targets[f, c] for c in cols}
            pose = solve_ik(skel, motion.values[f], targets, start=foot.start, settings=settings).pose.values
            change[f] = pose - motion.values[f]
        # joint-space fade: each frame not held takes the nearest held frame's change, faded
        if frames.size:
            i = np.arange(len(values))
            k = np.clip(np.searchsorted(frames, i), 1, frames.size - 1) if frames.size > 1 else np.zeros_like(i)
            left, right = frames[np.maximum(k - 1, 0)], frames[k]
            nearest = np.where(i - left <= right - i, left, right)
            distance = np.abs(i - nearest)
            values += falloff_weights(distance, width)[:, None] * change[nearest]
    return values


def compare(label: str, skel: Skeleton, motion: Motion, rounds: int, legs: Legs, metres: float) -> float:
    contacts = detect_contacts(skel, motion)  # the motion's own rate
    fps = contacts.fps
    times = []
    for _ in range(rounds):
        b = median_seconds(lambda: clean_foot_skate(skel, motion, contacts), 3)
        t0 = time.perf_counter()
        looped = loop_cleanup(skel, motion, contacts)
        times.append((b, time.perf_counter() - t0))
    cleanup = statistics.median(b for b, _ in times)
    loop = statistics.median(p for _, p in times)
    ratio = statistics.median(p / b for b, p in times)
    ours = score(skel, motion, clean_foot_skate(skel, motion, contacts)[0], legs, metres, fps)
    theirs = score(skel, motion, Motion(looped, motion.frame_numbers), legs, metres, fps)
    print(f"\n{label}: {len(motion)} frames at {fps:.0f} fps, {contacts.n_spans} planted spans")
    print(f"  cleanup (clean_foot_skate):        {cleanup * 1e3:9.1f} ms  (median)")
    print(f"  straightforward loop (solve_ik):   {loop * 1e3:9.1f} ms  (median)")
    print(f"  ratio: the cleanup is {ratio:.1f}x faster (median of {rounds} rounds)")
    for name, s in (("cleanup", ours), ("loop", theirs)):
        print(
            f"  {name:8s} step slide cut {100 * s.step_cut:5.1f}%  acc p99 {s.acc99:4.2f}x  p99.9 {s.acc999:4.2f}x  "
            f"legs p99 {s.legs99:4.2f}x  knees bent>=10 straightened {100 * s.bent_straight:4.1f}%  "
            f"lost >10deg {100 * s.bend_lost:4.1f}%  "
            f"foot/toe turn p95 {s.turn95_deg:4.1f} max {s.turn_max_deg:4.1f} deg"
        )
    return ratio


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tiles", type=int, default=4, help="copies of CMU 11_01 (597 frames) for the long clip")
    parser.add_argument("--rounds", type=int, default=3, help="rounds of cleanup and loop, back to back")
    args = parser.parse_args()
    skel = load_asf(default_skeleton_path())
    cmu_m = metres_per_unit(skel)
    ratios = {
        "bundled": compare(
            "bundled skating walk", skel, load_amc(skate_motion_path(), skel), args.rounds, CMU_LEGS, cmu_m
        )
    }
    asf, amc = SAMPLES / "cmu_11/11.asf", SAMPLES / "cmu_11/11_01.amc"
    if asf.exists() and amc.exists():
        cmu = load_asf(asf)
        long = tiled(load_amc(amc, cmu), args.tiles)
        ratios["tiled"] = compare(f"CMU 11_01 x{args.tiles}", cmu, long, args.rounds, CMU_LEGS, cmu_m)
    else:
        print(f"\n(no tiled clip: {asf} not found; set IK_VIEWER_SAMPLES)")
    for name, legs in LONG_RIGS:
        if not (RIGS / name).exists():
            print(f"\n(no {name}: {RIGS} not found; set IK_VIEWER_RIGS)")
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rig, clip = load_bvh(RIGS / name)
        ratios[name] = compare(name, rig, clip, args.rounds, legs, metres_of(rig, legs))

    motion = load_amc(skate_motion_path(), skel)
    i = len(motion) // 2
    target = forward_kinematics(skel, motion[i])[skel.index("rfingers")] + np.array([1.0, 1.5, 0.5])
    key = median_seconds(
        lambda: key_pose(skel, motion, i, {"rfingers": target}, start="lowerback", window=(60, 60)), 20
    )
    print(f"\nkey edit, window +-60 frames: {key * 1e3:.2f} ms  (median of 20)")
    print("\ntargets, measured in this run:")
    rows = [
        (f"cleanup vs loop, {name}", ratios.get(name, float("nan")), ">= 10x", ratios.get(name, 0) >= 10)
        for name, _ in LONG_RIGS
    ]
    rows += [
        ("cleanup vs loop, tiled 11_01", ratios.get("tiled", float("nan")), ">= 10x", ratios.get("tiled", 0) >= 10),
        ("cleanup vs loop, bundled clip", ratios["bundled"], "(reported)", True),
        ("key edit, +-60 window, ms", key * 1e3, "<= 20 ms", key <= 0.020),
    ]
    for label, value, goal, ok in rows:
        print(f"  {label:<44s} {value:10.3f}  {goal:<12s} {'met' if ok else 'MISSED'}")


if __name__ == "__main__":
    main()
