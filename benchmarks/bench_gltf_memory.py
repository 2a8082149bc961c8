"""Peak memory and time of ``convert`` to ``.glb`` for long clips, beside the BVH write of the same clip.

Issue #28: a 100,000-frame, 24-joint BVH converted to ``.glb`` peaked at 1.8 GB (25,000
frames: 487 MB; time x5.1 for 4x the frames). Targets: the animation streamed into the
buffer, peak memory within 2x the output's size, cost linear in the frames.

Each measurement is one ``ik-viewer convert IN.bvh --out OUT`` in a fresh process (the
BVH sample ``bvh_example.bvh``, 24 joints, its frame lines repeated to N frames), which
reports its own peak resident size (``getrusage``, which includes the interpreter and numpy,
about 40 MB), the peak of Python's allocations (``tracemalloc``: numpy's arrays included), its
wall time, and then, the file loaded again, the peak of the write alone (what the target is
about: the loaded motion itself is the input's size). The BVH write (``--out OUT.bvh``) is the baseline of the same
run; rounds alternate between the outputs. Printed: medians, and the ratios 100k / 25k.

    python benchmarks/bench_gltf_memory.py [--frames 25000 100000] [--rounds 3] [--no-tracemalloc]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from _common import REPO

sys.path.insert(0, str(REPO))
from ik_viewer.resources import samples_dir  # noqa: E402

CHILD = r"""
import json, resource, sys, time, tracemalloc
trace = sys.argv[1] == "1"
if trace:
    tracemalloc.start()
from ik_viewer.cli import main
t0 = time.perf_counter()
code = main(sys.argv[2:])
seconds = time.perf_counter() - t0
peak = tracemalloc.get_traced_memory()[1] if trace else 0
write = 0
if trace:  # the writer's own peak: the file loaded first, then only the write traced
    tracemalloc.stop()
    from ik_viewer.formats.inputs import load_inputs, write_motion
    inputs = load_inputs(sys.argv[3], None)
    tracemalloc.start()
    write_motion(sys.argv[5], inputs.skeleton, inputs.motion)
    write = tracemalloc.get_traced_memory()[1]
print(json.dumps({"code": code, "seconds": seconds, "traced": peak, "write": write,
                  "rss": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}))
"""


def long_bvh(source: Path, n_frames: int, out: Path) -> None:
    """``source`` with its frame lines repeated to ``n_frames`` frames."""
    text = source.read_text()
    head, _, rest = text.partition("MOTION")
    lines = rest.strip().splitlines()
    frame_time = next(s for s in lines if s.lower().startswith("frame time"))
    frames = [s for s in lines[lines.index(frame_time) + 1 :] if s.strip()]
    body = "\n".join(frames[k % len(frames)] for k in range(n_frames))
    out.write_text(f"{head}MOTION\nFrames: {n_frames}\n{frame_time}\n{body}\n")


def measure(bvh: Path, out: Path, trace: bool) -> dict[str, float]:
    """One conversion in a fresh process: its peak RSS, traced peak, wall time, and the output's size."""
    r = subprocess.run(
        [sys.executable, "-c", CHILD, "1" if trace else "0", "convert", str(bvh), "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=REPO,
        env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"},
        check=False,
    )
    if r.returncode != 0:
        sys.exit(f"convert failed: {r.stderr}")
    got = json.loads(r.stdout.strip().splitlines()[-1])
    if got["code"] != 0:
        sys.exit(f"convert failed: {r.stderr}")
    got["size"] = out.stat().st_size
    out.unlink()
    return got


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, nargs="+", default=[25_000, 100_000])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--no-tracemalloc", action="store_true", help="time without tracemalloc's overhead")
    args = ap.parse_args()
    source = samples_dir("bvh") / "bvh_example.bvh"
    if not source.exists():
        sys.exit(f"no {source}: set IK_VIEWER_BVH_SAMPLES")
    trace = not args.no_tracemalloc
    results: dict[tuple[int, str], list[dict[str, float]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for n in args.frames:
            bvh = folder / f"long_{n}.bvh"
            long_bvh(source, n, bvh)
            for k in range(args.rounds):
                for ext in (".glb", ".bvh") if k % 2 == 0 else (".bvh", ".glb"):
                    results.setdefault((n, ext), []).append(measure(bvh, folder / f"out{ext}", trace))
            bvh.unlink()
    mb = 1e6
    print(f"convert bvh_example.bvh (24 joints) repeated; medians of {args.rounds} fresh processes each")
    print("  traced: the whole command's Python allocations; write: the writer's alone (the input already loaded)")
    head = ("frames", "out", "size", "peak RSS", "traced", "write", "write/size", "time")
    print(" ".join(f"{h:>{w}s}" for h, w in zip(head, (8, 5, 9, 10, 10, 11, 14, 8))))
    med: dict[tuple[int, str], dict[str, float]] = {}
    for (n, ext), runs in results.items():
        m = {key: statistics.median(r[key] for r in runs) for key in ("size", "rss", "traced", "write", "seconds")}
        med[(n, ext)] = m
        ratio = f"{m['write'] / m['size']:13.2f}x" if trace else f"{'-':>14s}"
        print(
            f"{n:8d} {ext:>5s} {m['size'] / mb:7.1f}MB {m['rss'] / mb:8.1f}MB {m['traced'] / mb:8.1f}MB"
            f" {m['write'] / mb:9.1f}MB {ratio} {m['seconds']:7.2f}s"
        )
    if len(args.frames) >= 2:
        a, b = args.frames[0], args.frames[-1]
        print(f"ratios {b} / {a} frames (x{b / a:g} the frames; linear: x{b / a:g})")
        for ext in (".glb", ".bvh"):
            x, y = med[(a, ext)], med[(b, ext)]
            print(
                f"  {ext:5s} time x{y['seconds'] / x['seconds']:.2f}  peak RSS x{y['rss'] / x['rss']:.2f}"
                + (f"  traced x{y['traced'] / x['traced']:.2f}" if trace else "")
            )
        g, v = med[(b, ".glb")], med[(b, ".bvh")]
        print(f"  {b} frames: .glb peak RSS / .bvh peak RSS x{g['rss'] / v['rss']:.2f}; target write/size <= 2x")


if __name__ == "__main__":
    main()
