"""Peak memory and time of file I/O: a long AMC converted to BVH and back, and files with a junk tail.

A script, not a test::

    python benchmarks/bench_files.py [--base REV] [--frames N] [--junk-mb M] [--rounds R]

Each measurement runs in a fresh process (its peak resident memory is its
``VmHWM``; Linux), against the working tree and against ``REV`` (default
``0af49a6``, before the block readers and chunked writers), alternately, so
both see the same machine. ``REV``'s tree is exported with ``git archive``
into a temporary folder (the repository is only read). Printed: the median
over the rounds on each side, and the ratio ``working tree / REV``.

* ``convert``: an N-frame AMC (the bundled walk, repeated) to BVH.
* ``convert back``: that BVH to ASF/AMC.
* ``AMC junk``, ``BVH junk``: 200 good frames followed by M MB of junk lines;
  the time until the error and the memory it took.
"""

from __future__ import annotations

import argparse
import io
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

from _common import REPO

JOB = r"""
import sys, time
sys.path.insert(0, sys.argv[1])
from ik_viewer.cli import main
t0 = time.perf_counter()
code = main(sys.argv[2:])
seconds = time.perf_counter() - t0
# VmHWM: this process's peak resident memory (ru_maxrss would keep the forking parent's across exec)
kb = next(int(s.split()[1]) for s in open("/proc/self/status") if s.startswith("VmHWM:"))
print(f"RESULT {code} {seconds:.3f} {kb / 1024:.0f}")
"""


def export(rev: str, into: Path) -> Path:
    """``rev``'s tree, written into ``into`` by ``git archive`` (the repository is only read)."""
    data = subprocess.run(["git", "-C", str(REPO), "archive", rev], check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(into, filter="data")
    return into


def measure(tree: Path, argv: list[str]) -> tuple[int, float, float]:
    """``(exit status, seconds, peak MB)`` of ``ik-viewer ARGV`` run from ``tree`` in a new process."""
    r = subprocess.run([sys.executable, "-c", JOB, str(tree), *argv], capture_output=True, text=True, check=False)
    line = next((s for s in r.stdout.splitlines() if s.startswith("RESULT ")), None)
    if line is None:
        raise SystemExit(f"{argv}: no result\n{r.stdout}\n{r.stderr}")
    code, seconds, mb = line.split()[1:]
    return int(code), float(seconds), float(mb)


def write_inputs(folder: Path, frames: int, junk_mb: int) -> dict[str, Path]:
    sys.path.insert(0, str(REPO))
    import numpy as np

    from ik_viewer import load_amc, load_asf, write_amc
    from ik_viewer.formats.bvh import write_bvh
    from ik_viewer.model.skeleton import Motion
    from ik_viewer.resources import default_motion_path, default_skeleton_path

    skel = load_asf(default_skeleton_path())
    walk = load_amc(default_motion_path(), skel)
    values = np.tile(walk.values, (-(-frames // len(walk)), 1))[:frames]
    long_amc = folder / "long.amc"
    write_amc(long_amc, skel, Motion(values, np.arange(1, frames + 1)))
    short = Motion(values[:200], np.arange(1, 201))
    junk = ("junk " + " ".join(map(str, range(20))) + "\n") * 20_000
    paths = {"asf": Path(default_skeleton_path()), "long_amc": long_amc}
    for kind in ("amc", "bvh"):
        p = folder / f"junk.{kind}"
        (write_amc if kind == "amc" else write_bvh)(p, skel, short)
        text = p.read_text()
        if kind == "bvh":  # Frames: as many as the file would hold
            text = text.replace("Frames: 200", f"Frames: {200 + junk_mb * 20_000}")
        with open(p, "w") as f:
            f.write(text)
            for _ in range(junk_mb * (1 << 20) // len(junk) + 1):
                f.write(junk)
        paths[f"junk_{kind}"] = p
    return paths


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", default="0af49a6", help="the revision to compare with (0af49a6)")
    ap.add_argument("--frames", type=int, default=50_000, help="frames of the long AMC (50000)")
    ap.add_argument("--junk-mb", type=int, default=50, help="MB of junk after 200 good frames (50)")
    ap.add_argument("--rounds", type=int, default=3, help="alternating rounds (3)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        base = export(args.base, t / "base")
        p = write_inputs(t, args.frames, args.junk_mb)
        mb = p["long_amc"].stat().st_size / 2**20
        print(f"long AMC: {args.frames} frames, {mb:.0f} MB; junk tails: {args.junk_mb} MB")
        cases = {
            "convert AMC->BVH": ["convert", str(p["asf"]), str(p["long_amc"]), "--out", str(t / "out.bvh")],
            "convert BVH->ASF/AMC": ["convert", str(t / "out.bvh"), "--out", str(t / "b.asf")]
            + ["--amc", str(t / "b.amc")],
            "AMC junk tail": ["fk", str(p["asf"]), str(p["junk_amc"])],
            "BVH junk tail": ["fk", str(p["junk_bvh"])],
        }
        rows: dict[str, dict[str, list[tuple[int, float, float]]]] = {c: {"base": [], "tree": []} for c in cases}
        for _ in range(args.rounds):
            for name, argv in cases.items():
                for side, tree in (("base", base), ("tree", REPO)):
                    rows[name][side].append(measure(tree, argv))
        print(f"{'':24s} {'status':>9s} {'seconds ' + args.base:>16s} {'tree':>8s} {'ratio':>6s}"
              f" {'peak MB ' + args.base:>16s} {'tree':>8s} {'ratio':>6s}")  # fmt: skip
        for name, sides in rows.items():
            b, w = sides["base"], sides["tree"]
            bs, ws = statistics.median(r[1] for r in b), statistics.median(r[1] for r in w)
            bm, wm = statistics.median(r[2] for r in b), statistics.median(r[2] for r in w)
            status = f"{b[0][0]}/{w[0][0]}"
            print(f"{name:24s} {status:>9s} {bs:16.2f} {ws:8.2f} {ws / bs:6.2f} {bm:16.0f} {wm:8.0f} {wm / bm:6.2f}")


if __name__ == "__main__":
    main()
