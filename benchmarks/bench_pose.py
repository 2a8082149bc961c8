"""Posing benchmark: a drag step with an orientation target against a position-only step.

A script, not a test: ``python benchmarks/bench_pose.py [--frames N] [--repeats R]``.
Both drags follow the same smooth path of reachable goals on the same chain
(``lowerback -> rhand`` of ``cmu_07/07-walk.asf``, else the bundled humanoid),
warm-started from the previous solve, in the same process; it prints the
median time per step of each and their ratio (issue #9: at most 2x).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from collections.abc import Sequence

import numpy as np
from _common import SAMPLES

from ik_viewer import IKSettings, Pose, Skeleton, build_chain, load_asf, solve_ik
from ik_viewer.model.fk import bone_frames
from ik_viewer.resources import default_skeleton_path

EFFECTOR, START, POLE_BONE = "rhand", "lowerback", "rradius"


def drag_path(skel: Skeleton, n: int, rng: np.random.Generator) -> tuple[list[np.ndarray], list[np.ndarray], Pose]:
    """``(positions, frames, start pose)``: the effector's end point and frame ``G_b·C_b``
    along a smooth interpolation between two random poses within the limits."""
    chain = build_chain(skel, [EFFECTOR], START)
    lo = np.maximum(skel.lower_limits()[chain.dofs], -math.pi)
    hi = np.minimum(skel.upper_limits()[chain.dofs], math.pi)
    a, b = skel.rest_pose().values.copy(), skel.rest_pose().values.copy()
    mid = 0.5 * (lo + hi)
    a[chain.dofs] = mid + 0.3 * (rng.uniform(lo, hi) - mid)
    b[chain.dofs] = mid + 0.3 * (rng.uniform(lo, hi) - mid)
    i = skel.index(EFFECTOR)
    C = skel.bones[i].C_world_axis
    positions, frames = [], []
    for k in range(n):
        s = 0.5 - 0.5 * math.cos(math.pi * k / (n - 1))
        fr = bone_frames(skel, (1 - s) * a + s * b)
        positions.append(fr.end_world[i])
        frames.append(fr.G_world_bone[i] @ C)
    return positions, frames, Pose(a)


def drag(skel: Skeleton, start: Pose, positions: Sequence[np.ndarray], frames: Sequence[np.ndarray] | None) -> dict:
    settings = IKSettings()
    pose, times, ok, iters, angles = start, [], 0, [], []
    for k, t in enumerate(positions):
        orient = None if frames is None else {EFFECTOR: frames[k]}
        t0 = time.perf_counter()
        r = solve_ik(skel, pose, {EFFECTOR: t}, orientations=orient, start=START, settings=settings)
        times.append(time.perf_counter() - t0)
        pose = r.pose
        ok += r.converged
        iters.append(r.iterations)
        angles.extend(r.orientation_errors.values())
    return {
        "ms": statistics.median(times) * 1e3,
        "ok": ok,
        "iters": float(np.mean(iters)),
        "deg": math.degrees(max(angles)) if angles else 0.0,
    }


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300, help="steps of the drag path (default 300)")
    ap.add_argument("--repeats", type=int, default=3, help="alternating runs of each drag (default 3)")
    args = ap.parse_args(argv)
    path = SAMPLES / "cmu_07" / "07-walk.asf"
    skel = load_asf(path if path.exists() else default_skeleton_path())
    print(f"skeleton: {skel.path}  (python {sys.version.split()[0]}, numpy {np.__version__}; medians)")
    positions, frames, start = drag_path(skel, args.frames, np.random.default_rng(3))
    steps = np.linalg.norm(np.diff(np.array(positions), axis=0), axis=1)
    print(f"drag {START} -> {EFFECTOR}: {args.frames} steps, the target moves {np.median(steps):.3f} units per step")
    runs: dict[str, list[dict]] = {"position": [], "position+orientation": []}
    drag(skel, start, positions[:20], frames[:20])  # warm-up: compile both kernels
    drag(skel, start, positions[:20], None)
    for _ in range(args.repeats):  # alternate, so a load change hits both alike
        runs["position"].append(drag(skel, start, positions, None))
        runs["position+orientation"].append(drag(skel, start, positions, frames))
    med = {}
    for name, rs in runs.items():
        med[name] = statistics.median(r["ms"] for r in rs)
        last = rs[-1]
        extra = f", largest orientation error {last['deg']:.2g} deg" if name != "position" else ""
        print(
            f"  {name:<22s} median {med[name]:.3f} ms per step, converged {last['ok']}/{args.frames}, "
            f"mean {last['iters']:.2f} iterations{extra}"
        )
    ratio = med["position+orientation"] / med["position"]
    print(f"  ratio orientation / position: {ratio:.2f}x (target <= 2x: {'met' if ratio <= 2.0 else 'MISSED'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
