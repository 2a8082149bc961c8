"""Solver workloads counted in machine instructions (callgrind), on an earlier revision and the tree.

A script, not a test::

    python benchmarks/count_instructions.py REV [--repeats 3]

Wall-clock medians on a shared two-core machine move by tens of percent from
run to run; an instruction count does not depend on what else the machine is
doing. Each workload runs under ``valgrind --tool=callgrind`` once with one
pass and once with ``1 + repeats`` passes; the difference divided by
``repeats`` is the cost of one pass without start-up. The workloads are those
of ``bench_ik.py`` (CMU ``07-walk.asf``, else the bundled humanoid):

* ``drag``: lowerback -> rfingers, 300 warm-started solves along a smooth path;
* ``reach``: the same chain from the rest pose to 100 random reachable targets;
* ``body``: 5 effectors from the root to 30 random whole-body poses.

Prints instructions per pass on each side and the ratio ``tree / REV``.
Needs valgrind (Debian package ``valgrind``).
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from compare_revisions import REPO, worktree

ONE_THREAD = {v: "1" for v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}

WORKLOAD = r"""
import math, sys
import numpy as np
from ik_viewer import Pose, build_chain, forward_kinematics, load_asf, solve_ik
from ik_viewer.resources import default_skeleton_path
path = {samples!r}
skel = load_asf(path if __import__("os").path.exists(path) else default_skeleton_path())
rng = np.random.default_rng(0)

def random_pose(chain, spread=None):
    lo, hi = np.array(chain.lower), np.array(chain.upper)
    v = skel.rest_pose().values.copy()
    v[chain.dofs] = rng.uniform(np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi))
    return v

kind, passes = sys.argv[1], int(sys.argv[2])
if kind in ("drag", "reach"):
    chain = build_chain(skel, ["rfingers"], "lowerback")
    eff = skel.index("rfingers")
    if kind == "drag":
        a, b = random_pose(chain), random_pose(chain)
        s = [0.5 - 0.5 * math.cos(math.pi * k / 299) for k in range(300)]
        goals = [forward_kinematics(skel, Pose((1 - x) * a + x * b))[eff] for x in s]
    else:
        goals = [forward_kinematics(skel, Pose(random_pose(chain)))[eff] for _ in range(100)]
    for _ in range(passes):
        pose = Pose(a) if kind == "drag" else skel.rest_pose()
        for t in goals:
            r = solve_ik(skel, pose, {{"rfingers": t}}, start="lowerback")
            if kind == "drag":
                pose = r.pose
else:
    names = ["lhand", "rhand", "lfoot", "rfoot", "head"]
    chain = build_chain(skel, names, None)
    idx = [skel.index(x) for x in names]
    problems = []
    for _ in range(30):
        p = forward_kinematics(skel, Pose(random_pose(chain)))
        problems.append({{x: p[i] for x, i in zip(names, idx)}})
    for _ in range(passes):
        for targets in problems:
            solve_ik(skel, skel.rest_pose(), targets)
"""


def instructions(tree: Path, script: Path, kind: str, passes: int) -> int:
    """Instructions callgrind counts for the whole process."""
    out = subprocess.run(
        [
            "valgrind",
            "--tool=callgrind",
            "--callgrind-out-file=/dev/null",
            sys.executable,
            str(script),
            kind,
            str(passes),
        ],
        cwd=tempfile.gettempdir(),
        # One BLAS thread and a fixed hash seed: idle BLAS threads spin, and their
        # instructions would depend on scheduling.
        env={"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin", "PYTHONHASHSEED": "0", **ONE_THREAD},
        capture_output=True,
        text=True,
        check=True,
    ).stderr
    m = re.search(r"Collected : (\d+)", out)
    if m is None:
        raise RuntimeError(f"no instruction count from callgrind:\n{out}")
    return int(m[1])


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rev", help="the earlier git revision")
    ap.add_argument("--repeats", type=int, default=2, help="extra passes that are counted (default 2)")
    ap.add_argument("--only", choices=("drag", "reach", "body"), action="append", help="some workloads only")
    opts = ap.parse_args(argv)
    from ik_viewer.resources import samples_dir

    with tempfile.TemporaryDirectory() as tmp, worktree(opts.rev) as old:
        script = Path(tmp) / "workload.py"
        script.write_text(WORKLOAD.format(samples=str(samples_dir() / "cmu_07" / "07-walk.asf")))
        print(f"instructions per pass (callgrind), {opts.rev} against the working tree")
        print(f"  {'workload':<8s} {opts.rev[:12]:>16s} {'tree':>16s} {'tree/rev':>9s}")
        for kind in opts.only or ("drag", "reach", "body"):
            per = []
            for tree in (old, REPO):
                one = instructions(tree, script, kind, 1)
                more = instructions(tree, script, kind, 1 + opts.repeats)
                per.append((more - one) / opts.repeats)
            print(f"  {kind:<8s} {per[0]:>16,.0f} {per[1]:>16,.0f} {per[1] / per[0]:>9.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
