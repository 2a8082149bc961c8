"""glTF write speed: a 3000-frame clip as ``.glb`` and ``.gltf``, beside the BVH write of the same clip.

Target (the glTF issue): writing a 3000-frame clip takes under 1 s. The baseline is
``write_bvh`` of the same skeleton and motion, measured in the same run, calls
alternating so that both see the same machine. Clips: the CMU walk BVH
(``cmu_12_01_walk.bvh``, 31 joints) and the CMU 11 ASF/AMC walk (31 bones, axis
frames that the BVH writer must decompose), each repeated up to 3000 frames.

    python benchmarks/bench_gltf.py [--frames N] [--repeats N]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from functools import partial
from pathlib import Path

import numpy as np
from _common import REPO, SAMPLES, alternating_medians

sys.path.insert(0, str(REPO))
import ik_viewer  # noqa: E402
from ik_viewer.formats.bvh import write_bvh  # noqa: E402
from ik_viewer.formats.gltf import write_gltf  # noqa: E402
from ik_viewer.resources import samples_dir  # noqa: E402

TARGET_S = 1.0


def clips(n_frames: int) -> list[tuple[str, ik_viewer.Skeleton, ik_viewer.Motion]]:
    out = []
    bvh = samples_dir("bvh") / "cmu_12_01_walk.bvh"
    if bvh.exists():
        skel, motion = ik_viewer.load_bvh(bvh)
        values = np.resize(motion.values, (n_frames, skel.n_dofs))
        out.append(("BVH cmu_12_01", skel, ik_viewer.Motion(values, np.arange(1, n_frames + 1), motion.frame_time)))
    asf = SAMPLES / "cmu_11" / "11.asf"
    if asf.exists():
        skel = ik_viewer.load_asf(asf)
        walk = ik_viewer.load_amc(SAMPLES / "cmu_11" / "11_01.amc", skel)
        values = np.resize(walk.values, (n_frames, skel.n_dofs))
        out.append(("ASF/AMC cmu_11", skel, ik_viewer.Motion(values, np.arange(1, n_frames + 1))))
    if not out:
        sys.exit("no samples: set IK_VIEWER_SAMPLES and IK_VIEWER_BVH_SAMPLES")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=9)
    args = ap.parse_args()
    print(f"{'clip, ' + str(args.frames) + ' frames':38s} {'glTF':>9s} {'BVH':>9s} {'glTF/BVH':>9s} {'target':>9s}")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for label, skel, motion in clips(args.frames):
            names = [".glb, with the body", ".gltf + .bin, no body"]
            medians = alternating_medians(
                [
                    partial(write_gltf, folder / "a.glb", skel, motion),
                    partial(write_gltf, folder / "a.gltf", skel, motion, mesh=False),
                    partial(write_bvh, folder / "a.bvh", skel, motion),  # the baseline, same clip, same run
                ],
                args.repeats,
            )
            bvh_s = medians[-1]
            size = (folder / "a.glb").stat().st_size / 1e6
            for name, s in zip(names, medians):
                verdict = "met" if s < TARGET_S else "MISSED"
                row = f"{label} {name}"
                print(f"{row:38s} {s * 1e3:7.1f}ms {bvh_s * 1e3:7.1f}ms {s / bvh_s:8.2f}x {'< 1000ms':>9s}  {verdict}")
            print(f"{'':38s} ({len(skel.bones)} bones; .glb {size:.2f} MB)")


if __name__ == "__main__":
    main()
