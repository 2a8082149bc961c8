"""BVH load, FK and write speed, against straightforward baselines measured in the same run.

Targets (the BVH issue), on a BVH of about 2750 frames and 2 MB (the CMU walk
``cmu_12_01_walk.bvh`` tiled into a temporary file):

* load at least 5x faster than a straightforward reader implemented here: split
  each line into tokens, ``float()`` each value;
* FK of every frame at least 50x faster than per-frame, per-joint 4x4 matrix
  products (``G_j = G_parent·T(OFFSET + t)·R_j``, also implemented here);
* write a 3000-frame BVH in under 0.5 s: re-writing the BVH as it is (ZYX), in
  another order (XYZ: every joint through the Euler decomposition), and
  converting an ASF/AMC motion (CMU 11 tiled, which needs it too).

Loads of ours and of the baseline alternate, so both see the same machine.

    python benchmarks/bench_bvh.py [--bvh FILE] [--frames N] [--repeats N]
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

import numpy as np
from _common import REPO, SAMPLES, alternating_medians, median_seconds

sys.path.insert(0, str(REPO))
import ik_viewer  # noqa: E402
from ik_viewer.formats.bvh import load_bvh, write_bvh  # noqa: E402
from ik_viewer.resources import samples_dir  # noqa: E402

N_FRAMES = 2750
WRITE_FRAMES = 3000


def tiled_bvh(source: Path, path: Path, n_frames: int) -> None:
    """``source``'s hierarchy, then its frame lines repeated up to ``n_frames`` (line endings as they were)."""
    data = source.read_bytes()
    head, _, rest = data.partition(b"MOTION")
    lines = rest.splitlines(keepends=True)
    frames = [s for s in lines[3:] if s.strip()]
    body = b"".join(frames[i % len(frames)] for i in range(n_frames))
    path.write_bytes(head + b"MOTION\r\nFrames: %d\r\n" % n_frames + lines[2] + body)


# ---- the baselines -------------------------------------------------------------


def baseline_load(path: Path) -> tuple[list[dict], np.ndarray]:
    """Tokens of the hierarchy, then every frame line split and converted with float()."""
    text = path.read_text()
    lines = text.splitlines()
    joints: list[dict] = []
    stack: list[int] = []
    k = 0
    while not lines[k].strip().startswith("MOTION"):
        toks = lines[k].split()
        k += 1
        if not toks:
            continue
        if toks[0] in ("ROOT", "JOINT"):
            joints.append({"name": toks[1], "parent": stack[-1] if stack else -1, "channels": [], "ends": []})
            stack.append(len(joints) - 1)
        elif toks[0] == "End":
            joints.append({"name": None, "parent": stack[-1], "channels": [], "ends": []})
            stack.append(len(joints) - 1)
        elif toks[0] == "OFFSET":
            joints[stack[-1]]["offset"] = np.array([float(v) for v in toks[1:4]])
        elif toks[0] == "CHANNELS":
            joints[stack[-1]]["channels"] = toks[2:]
        elif toks[0] == "}":
            stack.pop()
    frames = []
    for line in lines[k + 3 :]:
        toks = line.split()
        if toks:
            frames.append([float(v) for v in toks])
    return joints, np.array(frames)


def _rot(axis: str, deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    m = np.eye(4)
    i, j = {"X": (1, 2), "Y": (2, 0), "Z": (0, 1)}[axis]
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return m


def baseline_fk(joints: list[dict], frames: np.ndarray) -> np.ndarray:
    """``(n_frames, n_joints, 3)``: per frame, per joint, G = G_parent · T(OFFSET + t) · R."""
    out = np.zeros((len(frames), len(joints), 3))
    for f, values in enumerate(frames):
        G: list[np.ndarray] = []
        k = 0
        for j in joints:
            T = np.eye(4)
            T[:3, 3] = j["offset"]
            R = np.eye(4)
            for ch in j["channels"]:
                if ch.endswith("position"):
                    T[:3, 3] += np.eye(3)["XYZ".index(ch[0])] * values[k]
                else:
                    R = R @ _rot(ch[0], values[k])
                k += 1
            g = (G[j["parent"]] if j["parent"] >= 0 else np.eye(4)) @ T @ R
            G.append(g)
            out[f, len(G) - 1] = g[:3, 3]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bvh", type=Path, help="source BVH to tile (default: the samples' cmu_12_01_walk.bvh)")
    ap.add_argument("--frames", type=int, default=N_FRAMES)
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args()
    source = args.bvh or samples_dir("bvh") / "cmu_12_01_walk.bvh"
    if not source.exists():
        sys.exit(f"no BVH at {source}: pass --bvh FILE or set IK_VIEWER_BVH_SAMPLES")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "tiled.bvh"
        tiled_bvh(source, path, args.frames)
        skel, motion = load_bvh(path)
        print(
            f"bvh {source.name} tiled: {len(motion)} frames, {path.stat().st_size / 1e6:.2f} MB, "
            f"{len(skel.bones)} bones, {skel.n_dofs} dofs"
        )

        # ours and the baseline alternate, so that both see the same machine (a shared one is noisy)
        load_ours, load_base = alternating_medians(
            [lambda: load_bvh(path), lambda: baseline_load(path)], max(5, args.repeats // 2)
        )
        fk_ours = median_seconds(lambda: ik_viewer.forward_kinematics(skel, motion), args.repeats)
        joints, frames = baseline_load(path)
        fk_base = median_seconds(lambda: baseline_fk(joints, frames), 1)

        ours = ik_viewer.bone_frames(skel, motion.values).start_world
        base = baseline_fk(joints, frames)
        named = [i for i, j in enumerate(joints) if j["name"]]
        index = [skel.index(joints[i]["name"]) for i in named]
        assert np.allclose(ours[:, index], base[:, named], atol=1e-9), "FK disagrees with the baseline"

        long = ik_viewer.Motion(np.resize(motion.values, (WRITE_FRAMES, skel.n_dofs)), np.arange(1, WRITE_FRAMES + 1))
        out = Path(tmp) / "out.bvh"
        write_bvh_s = median_seconds(lambda: write_bvh(out, skel, long), max(3, args.repeats // 3))
        write_xyz_s = median_seconds(lambda: write_bvh(out, skel, long, order="XYZ"), max(3, args.repeats // 3))
        asf = SAMPLES / "cmu_11" / "11.asf"
        write_amc_s = None
        if asf.exists():
            cmu = ik_viewer.load_asf(asf)
            walk = ik_viewer.load_amc(SAMPLES / "cmu_11" / "11_01.amc", cmu)
            amc = ik_viewer.Motion(np.resize(walk.values, (WRITE_FRAMES, cmu.n_dofs)), np.arange(1, WRITE_FRAMES + 1))
            write_amc_s = median_seconds(lambda: write_bvh(out, cmu, amc), max(3, args.repeats // 3))

    print(f"{'':28s} {'ik-viewer':>10s} {'baseline':>10s} {'ratio':>8s} {'target':>9s}")
    for name, o, b, target in (("load", load_ours, load_base, 5.0), ("fk, every frame", fk_ours, fk_base, 50.0)):
        verdict = "met" if b / o >= target else "MISSED"
        print(f"{name:28s} {o * 1e3:8.1f}ms {b * 1e3:8.1f}ms {b / o:7.1f}x {target:7.0f}x  {verdict}")
    rows = [("write 3000 frames (BVH, ZYX)", write_bvh_s), ("write 3000 frames (BVH, XYZ)", write_xyz_s)]
    if write_amc_s is not None:
        rows.append(("write 3000 frames (ASF/AMC)", write_amc_s))
    for name, o in rows:
        verdict = "met" if o < 0.5 else "MISSED"
        print(f"{name:28s} {o * 1e3:8.1f}ms {'':10s} {'':8s} {'< 500ms':>9s}  {verdict}")


if __name__ == "__main__":
    main()
