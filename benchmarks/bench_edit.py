"""Motion-editing benchmark: the batched foot-skate cleanup against the same cleanup
done by calling ``solve_ik`` frame by frame, and a keyed edit, in the same run.

A script, not a test: ``python benchmarks/bench_edit.py [--tiles N] [--repeats R] [--rounds K]``.
The clip is the bundled skating walk (``data/asf_amc/humanoid_skate.amc``, 360
frames) tiled ``N`` times (default 8: 2880 frames, the root carried on so the
walk continues). Both cleanups solve the same frames towards the same targets
with the same settings, weights, locks, passes and smoothing
(:func:`ik_viewer.edit.feet.solve_cleanup`); the baseline calls ``solve_ik`` once per
frame in each pass (``restarts=0``, as a batch never re-seeds). Each round times both
back to back (the machine is shared and its load changes); it prints each round, the
medians, the median ratio, and the issue's targets.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from _common import median_seconds

from ik_viewer import Motion, forward_kinematics, load_amc, load_asf, solve_ik
from ik_viewer.edit import clean_foot_skate, detect_contacts, key_pose
from ik_viewer.edit.contacts import point_positions
from ik_viewer.edit.feet import foot_targets, solve_cleanup
from ik_viewer.resources import default_skeleton_path, skate_motion_path


def tiled_clip(tiles: int) -> tuple[object, Motion]:
    """The skating walk repeated ``tiles`` times, each copy's root translation carried on."""
    skel = load_asf(default_skeleton_path())
    walk = load_amc(skate_motion_path(), skel)
    v = walk.values
    step = v[-1, :3] - v[-2, :3]  # the root's move per frame at the end
    travel = v[-1, :3] - v[0, :3] + step
    travel[1] = 0.0  # height repeats; only the horizontal travel carries on
    parts = []
    for k in range(tiles):
        part = v.copy()
        part[:, :3] += k * travel
        parts.append(part)
    values = np.concatenate(parts)
    return skel, Motion(values, np.arange(1, len(values) + 1))


def solve_per_frame(skel, poses, targets, locked, weights, cfg) -> np.ndarray:
    """The cleanup's pass solved by ``solve_ik`` once per frame (a :data:`~ik_viewer.edit.feet.Solver`)."""
    out = poses.copy()
    for i in range(len(poses)):
        frame = {p: t[i] for p, t in targets.items()}
        out[i] = solve_ik(skel, poses[i], frame, locked=locked, weights=weights, settings=cfg).pose.values
    return out


def per_frame_cleanup(skel, motion: Motion, contacts, blend: float = 0.1) -> np.ndarray:
    """The same cleanup as :func:`clean_foot_skate` (same targets, passes, smoothing and
    settings), each pass by ``solve_ik`` frame by frame."""
    original = point_positions(skel, motion.values, contacts.points)
    goal = foot_targets(skel, contacts, original, blend * contacts.fps)
    lanes = np.flatnonzero(goal.weights.max(axis=1) > 0.0)
    values = motion.values.copy()
    values[lanes] = solve_cleanup(
        skel, motion.values, lanes, contacts.points, goal.targets[lanes], True, contacts.fps, solve=solve_per_frame
    )
    return values


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tiles", type=int, default=8, help="copies of the 360-frame walk (8: 2880 frames)")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs of the batched cleanup per round")
    parser.add_argument("--rounds", type=int, default=2, help="rounds of batched and per-frame cleanups")
    args = parser.parse_args()
    skel, motion = tiled_clip(args.tiles)
    contacts = detect_contacts(skel, motion)
    print(f"clip: bundled skating walk x{args.tiles} = {len(motion)} frames, {contacts.n_spans} planted spans")

    # Rounds: the batched cleanup (median of --repeats) and the per-frame one (one run) back
    # to back, so that each ratio compares runs under the same load of the shared machine.
    rounds = []
    for _ in range(args.rounds):
        b = median_seconds(lambda: clean_foot_skate(skel, motion, contacts), args.repeats)
        t0 = time.perf_counter()
        baseline_values = per_frame_cleanup(skel, motion, contacts)
        rounds.append((b, time.perf_counter() - t0))
    batched = statistics.median(b for b, _ in rounds)
    per_frame = statistics.median(p for _, p in rounds)
    ratio = statistics.median(p / b for b, p in rounds)
    cleaned, report = clean_foot_skate(skel, motion, contacts)
    gap = np.abs(baseline_values - cleaned.values).max()
    pts = [skel.index(p) for p in contacts.points]
    p_gap = np.abs(forward_kinematics(skel, Motion(baseline_values, motion.frame_numbers))[:, pts]
                   - forward_kinematics(skel, cleaned)[:, pts]).max()  # fmt: skip
    for k, (b, p) in enumerate(rounds):
        print(f"round {k + 1}: batched {b * 1e3:7.1f} ms (median of {args.repeats}), per frame {p * 1e3:8.1f} ms, "
              f"{p / b:5.1f}x")  # fmt: skip
    print(f"cleanup, batched (solve_ik_lanes):   {batched * 1e3:9.1f} ms  (median over rounds)")
    print(f"cleanup, solve_ik frame by frame:    {per_frame * 1e3:9.1f} ms  (median over rounds)")
    print(f"ratio: batched is {ratio:.1f}x faster (median of the rounds' ratios)")
    print(
        f"slide {report.slide_before_mm:.3f} -> {report.slide_after_mm:.3f} mm per planted frame; "
        f"{report.changed_frames} frames changed; largest difference batched vs per frame: "
        f"{np.degrees(gap):.2g} deg-or-unit, foot points {p_gap:.2g} file units"
    )

    i = len(motion) // 2
    target = forward_kinematics(skel, motion[i])[skel.index("rfingers")] + np.array([1.0, 1.5, 0.5])
    key = median_seconds(
        lambda: key_pose(skel, motion, i, {"rfingers": target}, start="lowerback", window=(60, 60)), 20
    )
    print(f"key edit, window +-60 frames:        {key * 1e3:9.2f} ms  (median of 20)")

    print("\ntargets (issue #6), measured in this run:")
    for label, value, target_value, ok in (
        ("cleanup speed-up vs per-frame solve_ik", ratio, ">= 10x", ratio >= 10),
        (f"cleanup of {len(motion)} frames", batched, "<= 0.5 s (guide)", batched <= 0.5),
        ("key edit, +-60 window", key, "<= 0.020 s", key <= 0.020),
    ):
        print(f"  {label:<42s} {value:10.3f}  {target_value:<18s} {'met' if ok else 'MISSED'}")


if __name__ == "__main__":
    main()
