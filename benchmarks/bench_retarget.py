"""Retargeting benchmark: a ~3000-frame clip retargeted, beside the same clip's foot-skate cleanup.

A script, not a test: ``python benchmarks/bench_retarget.py [--tiles N] [--repeats R]``. The clip is
CMU 11_01 played ``N`` times forwards and backwards in turn (default 5: 2985 frames, no seam), put on
``bvh_example.bvh``'s skeleton (the feet pinned, as ``retarget`` does by default) and on the
MotionBuilder-named CMU BVH skeleton; the cleanup of the source clip is timed in the same run.
"""

from __future__ import annotations

import argparse

import numpy as np
from _common import SAMPLES, median_seconds

from ik_viewer import Motion, load_amc, load_asf, load_bvh
from ik_viewer.edit import clean_foot_skate
from ik_viewer.edit.retarget import retarget
from ik_viewer.resources import samples_dir


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tiles", type=int, default=5, help="plays of the 597-frame walk (5: 2985 frames)")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs of each")
    args = parser.parse_args()
    asf, amc = SAMPLES / "cmu_11/11.asf", SAMPLES / "cmu_11/11_01.amc"
    if not asf.exists():
        raise SystemExit(f"{asf} not found; set IK_VIEWER_SAMPLES")
    skel = load_asf(asf)
    v = load_amc(amc, skel).values
    values = np.concatenate([v if k % 2 == 0 else v[::-1] for k in range(args.tiles)])
    motion = Motion(values, np.arange(1, len(values) + 1))
    cleanup = median_seconds(lambda: clean_foot_skate(skel, motion, fps=120.0), args.repeats)
    print(f"clip: CMU 11_01 x{args.tiles} = {len(motion)} frames")
    print(f"  foot-skate cleanup of the clip:          {cleanup * 1e3:8.1f} ms  (median of {args.repeats})")
    for name in ("bvh_example.bvh", "cmu_12_01_walk.bvh"):
        target = load_bvh(samples_dir("bvh") / name)[0]
        seconds = median_seconds(lambda t=target: retarget(skel, motion, t, fps=120.0), args.repeats)
        bare = median_seconds(lambda t=target: retarget(skel, motion, t, feet=False, fps=120.0), args.repeats)
        print(
            f"  retarget onto {name:20s} {seconds * 1e3:8.1f} ms  ({seconds / cleanup:.2f}x the cleanup; "
            f"without the feet {bare * 1e3:.1f} ms)  target < 2 s: {'met' if seconds < 2.0 else 'MISSED'}"
        )


if __name__ == "__main__":
    main()
