"""Motion-editing benchmark: the foot-skate cleanup against the straightforward loop, and a keyed edit.

A script, not a test: ``python benchmarks/bench_edit.py [--tiles N] [--rounds K]``.

The baseline is the straightforward cleanup written here over the public ``solve_ik``: one solve
per leg per planted frame, from the leg's thigh to its points, each frame from its original pose,
towards the same pins as the cleanup's (``FootTargets.pins``), the change of the leg's values
faded out over 0.1 s around each planted run in joint space. Two clips, in the same run: the
bundled skating walk (360 frames) and a long real walk, CMU 11_01 played ``N`` times, forwards and
backwards in turn (default 4: 2388 frames, no seam), when the samples are there. Each round times both back to back
(the machine is shared and its load changes); it prints the medians, the median ratio, the
issue's measures of both results (``tests/skate_measures.py``), and the targets.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np
from _common import REPO, SAMPLES, median_seconds

from ik_viewer import Motion, Skeleton, forward_kinematics, load_amc, load_asf, solve_ik
from ik_viewer.edit import clean_foot_skate, detect_contacts, key_pose
from ik_viewer.edit.contacts import point_positions
from ik_viewer.edit.falloff import falloff_weights
from ik_viewer.edit.feet import feet_of, foot_targets
from ik_viewer.ik import IKSettings
from ik_viewer.model.humanoid import metres_per_unit_of
from ik_viewer.resources import default_skeleton_path, skate_motion_path

sys.path.insert(0, str(REPO / "tests"))
from skate_measures import CMU_LEGS, score  # noqa: E402

FPS = 120.0
BLEND_S = 0.1


def tiled(walk: Motion, tiles: int) -> Motion:
    """``walk`` played ``tiles`` times, forwards and backwards in turn: a long clip with no seam
    (every frame follows on from the one before, as in a real capture)."""
    v = walk.values
    values = np.concatenate([v if k % 2 == 0 else v[::-1] for k in range(tiles)])
    return Motion(values, np.arange(1, len(values) + 1))


def loop_cleanup(skel: Skeleton, motion: Motion, contacts) -> np.ndarray:
    """The straightforward cleanup: ``solve_ik`` per leg per planted frame onto the cleanup's pins,
    the change faded in joint space over :data:`BLEND_S` around each planted run."""
    original = point_positions(skel, motion.values, contacts.points)
    feet = feet_of(skel, contacts.points)
    pins = foot_targets(skel, contacts, feet, original, original, BLEND_S * contacts.fps).pins
    planted = contacts.planted().T  # (F, k)
    settings = IKSettings(epsilon=2e-5 / metres_per_unit_of(skel), max_iterations=40, restarts=0, limit_bias=0.0)
    values = motion.values.copy()
    width = BLEND_S * contacts.fps
    for foot in feet:
        cols = list(foot.columns)
        frames = np.flatnonzero(planted[:, cols].any(axis=1))
        change = np.zeros_like(values)
        for f in frames:
            targets = {contacts.points[c]: pins[f, c] for c in cols if planted[f, c]}
            pose = solve_ik(skel, motion.values[f], targets, start=foot.start, settings=settings).pose.values
            change[f] = pose - motion.values[f]
        # joint-space fade: each unplanted frame takes the nearest planted frame's change, faded
        if frames.size:
            i = np.arange(len(values))
            k = np.clip(np.searchsorted(frames, i), 1, frames.size - 1)
            left, right = frames[k - 1], frames[k]
            nearest = np.where(i - left <= right - i, left, right)
            distance = np.abs(i - nearest)
            values += falloff_weights(distance, width)[:, None] * change[nearest]
    return values


def compare(label: str, skel: Skeleton, motion: Motion, rounds: int) -> float:
    contacts = detect_contacts(skel, motion, fps=FPS)
    times = []
    for _ in range(rounds):
        b = median_seconds(lambda: clean_foot_skate(skel, motion, contacts), 3)
        t0 = time.perf_counter()
        looped = loop_cleanup(skel, motion, contacts)
        times.append((b, time.perf_counter() - t0))
    cleanup = statistics.median(b for b, _ in times)
    loop = statistics.median(p for _, p in times)
    ratio = statistics.median(p / b for b, p in times)
    metres = metres_per_unit_of(skel)
    ours = score(skel, motion, clean_foot_skate(skel, motion, contacts)[0], CMU_LEGS, metres, FPS)
    theirs = score(skel, motion, Motion(looped, motion.frame_numbers), CMU_LEGS, metres, FPS)
    print(f"\n{label}: {len(motion)} frames, {contacts.n_spans} planted spans")
    print(f"  cleanup (clean_foot_skate):        {cleanup * 1e3:9.1f} ms  (median)")
    print(f"  straightforward loop (solve_ik):   {loop * 1e3:9.1f} ms  (median)")
    print(f"  ratio: the cleanup is {ratio:.1f}x faster (median of {rounds} rounds)")
    for name, s in (("cleanup", ours), ("loop", theirs)):
        print(
            f"  {name:8s} slide cut {100 * s.cut:5.1f}%  acceleration p99 {s.acc99:4.2f}x  p99.9 {s.acc999:4.2f}x  "
            f"upper body p99 {s.upper99:4.2f}x  knees straightened {100 * s.straightened:4.1f}% of frames"
        )
    return ratio


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tiles", type=int, default=4, help="copies of CMU 11_01 (597 frames) for the long clip")
    parser.add_argument("--rounds", type=int, default=3, help="rounds of cleanup and loop, back to back")
    args = parser.parse_args()
    skel = load_asf(default_skeleton_path())
    ratios = {"bundled": compare("bundled skating walk", skel, load_amc(skate_motion_path(), skel), args.rounds)}
    asf, amc = SAMPLES / "cmu_11/11.asf", SAMPLES / "cmu_11/11_01.amc"
    if asf.exists() and amc.exists():
        cmu = load_asf(asf)
        long = tiled(load_amc(amc, cmu), args.tiles)
        ratios["long"] = compare(f"CMU 11_01 x{args.tiles}", cmu, long, args.rounds)
    else:
        print(f"\n(no long clip: {asf} not found; set IK_VIEWER_SAMPLES)")

    motion = load_amc(skate_motion_path(), skel)
    i = len(motion) // 2
    target = forward_kinematics(skel, motion[i])[skel.index("rfingers")] + np.array([1.0, 1.5, 0.5])
    key = median_seconds(
        lambda: key_pose(skel, motion, i, {"rfingers": target}, start="lowerback", window=(60, 60)), 20
    )
    print(f"\nkey edit, window +-60 frames: {key * 1e3:.2f} ms  (median of 20)")
    print("\ntargets, measured in this run:")
    for label, value, goal, ok in (
        ("cleanup vs loop, long clip", ratios.get("long", float("nan")), ">= 10x", ratios.get("long", 0) >= 10),
        ("cleanup vs loop, bundled clip", ratios["bundled"], "(reported)", True),
        ("key edit, +-60 window, ms", key * 1e3, "<= 20 ms", key <= 0.020),
    ):
        print(f"  {label:<32s} {value:10.3f}  {goal:<12s} {'met' if ok else 'MISSED'}")


if __name__ == "__main__":
    main()
