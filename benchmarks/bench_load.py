"""Load and FK speed on a CMU-sized motion, against a straightforward baseline.

Target (issue #2): load the 3261-frame CMU motion 135_06 (about 2.5 MB) in
60 ms or less and compute FK for all its frames in 30 ms or less. That file is
not among the samples, so this script writes a synthetic AMC of the same shape
(3261 frames for the CMU 07 skeleton, CMU number formatting) unless
``--amc`` names a real one.

The baseline, implemented here in the same run, is the straightforward
approach: a per-line parser, then FK with per-frame, per-bone 3x3 matrix
products in Python.

Skeleton size (issue: loading was quadratic in the joints): a BVH chain, a BVH
joint with that many End Sites and an ASF chain, of ``--joints`` and of 4x as
many, loaded (``load_inputs``) and then what the commands do first (every
bone's children, FK of the rest pose, the viewer's default effector), in the
same run. Target: the 4x larger skeleton costs at most about 4x.

    python benchmarks/bench_load.py [--amc FILE --asf FILE] [--repeats N] [--joints N] [--scale-only]
"""

from __future__ import annotations

import argparse
import gc
import math
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from _common import REPO, SAMPLES, median_seconds

sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))
from samples import chain_asf, chain_bvh, end_sites_bvh  # noqa: E402

import ik_viewer  # noqa: E402
from ik_viewer.formats.inputs import load_inputs  # noqa: E402
from ik_viewer.resources import default_skeleton_path  # noqa: E402
from ik_viewer.viewer.controller import default_effector  # noqa: E402

N_FRAMES = 3261


def synthetic_amc(skel: ik_viewer.Skeleton, path: Path, n_frames: int = N_FRAMES) -> None:
    """A CMU-shaped AMC: header, then per frame its number and one line per bone."""
    rng = np.random.default_rng(135)
    bones = [b for b in skel.bones if b.dofs]
    lines = ["#!OML:ASF H:", ":FULLY-SPECIFIED", ":DEGREES"]
    t = np.arange(n_frames) / 120.0
    for f in range(n_frames):
        lines.append(str(f + 1))
        for b in bones:
            vals = 20 * np.sin(t[f] * (1 + rng.random(len(b.dofs)))) + rng.normal(0, 1, len(b.dofs))
            lines.append(b.name + " " + " ".join(f"{v:.6f}" for v in vals))
    path.write_text("\n".join(lines) + "\n")


# ---- the baseline ------------------------------------------------------------


def baseline_load(path: Path, skel: ik_viewer.Skeleton) -> list[dict[str, list[float]]]:
    frames: list[dict[str, list[float]]] = []
    with open(path) as f:
        for line in f:
            toks = line.split()
            if not toks or toks[0].startswith(("#", ":")):
                continue
            if len(toks) == 1 and toks[0].isdigit():
                frames.append({})
            else:
                frames[-1][toks[0]] = [float(v) for v in toks[1:]]
    return frames


def _rot(axis: str, deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return {
        "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


def baseline_fk(skel: ik_viewer.Skeleton, frames: list[dict[str, list[float]]]) -> np.ndarray:
    out = np.zeros((len(frames), len(skel.bones), 3))
    for f, frame in enumerate(frames):
        G: dict[int, np.ndarray] = {}
        for i in skel.fk_order:
            b = skel.bones[i]
            M = np.eye(3)
            for tok, v in zip(b.dofs, frame.get(b.name, [])):
                if tok[0] == "r":
                    M = _rot(tok[1], v) @ M
            C = b.C_world_axis
            if b.parent < 0:
                G[i] = C @ M @ C.T
                tr = dict(zip(b.dofs, frame.get("root", [0.0] * 6)))
                out[f, i] = skel.root_position + [tr.get("tx", 0), tr.get("ty", 0), tr.get("tz", 0)]
            else:
                G[i] = G[b.parent] @ C @ M @ C.T
                out[f, i] = out[f, b.parent] + G[i] @ b.offset_world
    return out


def after_load(skel: ik_viewer.Skeleton) -> None:
    """What the commands do first with a loaded skeleton."""
    for i in range(len(skel.bones)):
        skel.children(i)
    ik_viewer.forward_kinematics(skel, skel.rest_pose())
    default_effector(skel)


def median_cpu_seconds(fn: Callable[[], object], repeats: int) -> float:
    """Median CPU time of this process over ``repeats`` calls of ``fn`` after a warm-up and a
    collection: on a shared machine, wall time moves with the other processes' load."""
    fn()
    times = []
    for _ in range(repeats):
        gc.collect()
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return statistics.median(times)


def scale(joints: int, repeats: int) -> None:
    """Load and first-pose CPU times of skeletons of ``joints`` and ``4 * joints``, and their ratios."""
    makers = (("BVH chain", chain_bvh, "bvh"), ("BVH End Sites", end_sites_bvh, "bvh"), ("ASF chain", chain_asf, "asf"))
    print(f"\nskeleton size: {joints} and {4 * joints} joints, median CPU seconds of {repeats}")
    head = ("load 1x", "load 4x", "ratio", "then 1x", "then 4x", "ratio")
    print(f"{'':14s} " + " ".join(f"{h:>{6 if h == 'ratio' else 9}s}" for h in head) + "  target")
    with tempfile.TemporaryDirectory() as tmp:
        for label, make, ext in makers:
            load, then = [], []
            for n in (joints, 4 * joints):
                path = Path(tmp) / f"{n}.{ext}"
                path.write_text(make(n))
                load.append(median_cpu_seconds(lambda p=path: load_inputs(str(p), None), repeats))
                skel = load_inputs(str(path), None).skeleton
                then.append(median_cpu_seconds(lambda s=skel: after_load(s), repeats))
            r_load, r_then = load[1] / load[0], then[1] / then[0]
            verdict = "met" if max(r_load, r_then) <= 4.4 else "MISSED"
            print(
                f"{label:14s} {load[0]:8.3f}s {load[1]:8.3f}s {r_load:5.2f}x "
                f"{then[0]:8.3f}s {then[1]:8.3f}s {r_then:5.2f}x  <= ~4x {verdict}"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--asf", type=Path, help="skeleton (default: CMU 07 sample, else the bundled humanoid)")
    ap.add_argument("--amc", type=Path, help="motion (default: a synthetic 3261-frame AMC)")
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--joints", type=int, default=5000, help="skeleton size of the scale test (and 4x as many)")
    ap.add_argument("--scale-repeats", type=int, default=5)
    ap.add_argument("--scale-only", action="store_true", help="only the skeleton-size test")
    args = ap.parse_args()
    if not args.scale_only:
        motion_benchmark(args)
    gc.collect()  # the motion benchmark's objects are gone: the collector's passes do not walk them
    scale(args.joints, args.scale_repeats)


def motion_benchmark(args: argparse.Namespace) -> None:
    """Load and FK of a CMU-sized motion against the baseline."""
    asf = args.asf or (SAMPLES / "cmu_07" / "07-walk.asf")
    if not asf.exists():
        asf = default_skeleton_path()
    skel = ik_viewer.load_asf(asf)
    with tempfile.TemporaryDirectory() as tmp:
        amc = args.amc
        if amc is None:
            amc = Path(tmp) / "synthetic_135_06.amc"
            synthetic_amc(skel, amc)
        size_mb = amc.stat().st_size / 1e6
        motion = ik_viewer.load_amc(amc, skel)
        print(f"skeleton {asf.name}: {len(skel.bones)} bones, {skel.n_dofs} dofs")
        print(f"motion   {amc.name}: {len(motion)} frames, {size_mb:.2f} MB")

        load_ours = median_seconds(lambda: ik_viewer.load_amc(amc, skel), args.repeats)
        load_base = median_seconds(lambda: baseline_load(amc, skel), max(3, args.repeats // 3))
        fk_ours = median_seconds(lambda: ik_viewer.forward_kinematics(skel, motion), args.repeats)
        frames = baseline_load(amc, skel)
        fk_base = median_seconds(lambda: baseline_fk(skel, frames), 3)

        ours = ik_viewer.forward_kinematics(skel, motion)
        base = baseline_fk(skel, frames)
        assert np.allclose(ours, base, atol=1e-9), "FK disagrees with the baseline"

    print(f"{'':10s} {'ik-viewer':>12s} {'baseline':>12s} {'speed-up':>9s} {'target':>8s}")
    for name, o, b, target in (("load", load_ours, load_base, 0.060), ("fk", fk_ours, fk_base, 0.030)):
        verdict = "met" if o <= target else "MISSED"
        print(f"{name:10s} {o * 1e3:10.1f}ms {b * 1e3:10.1f}ms {b / o:8.1f}x {target * 1e3:6.0f}ms {verdict}")


if __name__ == "__main__":
    main()
