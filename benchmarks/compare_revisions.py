"""Run a benchmark on an earlier revision and on the working tree, alternately, in one run.

A script, not a test::

    python benchmarks/compare_revisions.py REV [--bench bench_ik.py] [--rounds 5] [-- ARGS...]

The earlier revision is checked out into a temporary git worktree. Rounds
alternate between the two trees (each in a fresh process, importing its own
``ik_viewer``), so a machine that gets busier or quieter during the run slows
both alike. Both sides read the same sample files, the working tree's
(``$IK_VIEWER_SAMPLES`` and ``$IK_VIEWER_BVH_SAMPLES``, else ``../shared``
next to it): the temporary worktree has no ``../shared``, and would otherwise
time the bundled skeleton instead. The benchmark's summary table (the
``targets ... measured in this run`` rows that ``bench_ik.py`` prints) is
parsed from every round; the script prints, per row, the median over the
rounds on each side and the ratio ``working tree / REV`` (above 1: the working
tree is slower).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from ik_viewer.resources import SAMPLES_ENV, samples_dir  # noqa: E402

# The earlier revision's worktree sits in a temporary folder, where the samples'
# default (``../shared`` next to the checkout) does not exist: without this, that
# side would quietly fall back to the bundled skeleton and time other solves.
SAMPLES = {var: str(samples_dir(kind)) for kind, var in SAMPLES_ENV.items()}
ROW = re.compile(r"^\s{2}(\(\w\)\s.{0,10}?)\s{2,}(.+?)\s{2,}([-\d.]+)(ms|%|x|)\s+(<=|>=)")


@contextlib.contextmanager
def worktree(rev: str) -> Iterator[Path]:
    """A temporary git worktree of ``rev`` (detached), removed afterwards."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "rev"
        subprocess.run(
            ["git", "-C", str(REPO), "worktree", "add", "--detach", str(path), rev], check=True, capture_output=True
        )
        try:
            yield path
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(path)], check=False)


def run_once(tree: Path, bench: str, args: Sequence[str]) -> dict[tuple[str, str], tuple[float, str]]:
    """One run of the benchmark in ``tree``: ``{(part, quantity): (value, unit)}``."""
    env = dict(os.environ, PYTHONPATH=str(tree), **SAMPLES)  # both sides read the same sample files
    out = subprocess.run(
        [sys.executable, str(tree / "benchmarks" / bench), *args],
        cwd=tempfile.gettempdir(),  # so that the tree on PYTHONPATH, not the editable install, is imported
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    rows = {}
    for line in out.splitlines():
        m = ROW.match(line)
        if m:
            rows[(m[1].strip(), m[2].strip())] = (float(m[3]), m[4])
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rev", help="the earlier git revision, for example HEAD~3 or a commit id")
    ap.add_argument("--bench", default="bench_ik.py", help="benchmark script in benchmarks/ (default bench_ik.py)")
    ap.add_argument("--rounds", type=int, default=5, help="runs on each side, alternating (default 5)")
    argv = list(sys.argv[1:] if argv is None else argv)
    bench_args: list[str] = []
    if "--" in argv:  # what follows goes to the benchmark
        cut = argv.index("--")
        argv, bench_args = argv[:cut], argv[cut + 1 :]
    opts = ap.parse_args(argv)
    sides: dict[str, list[dict[tuple[str, str], tuple[float, str]]]] = {"rev": [], "tree": []}
    with worktree(opts.rev) as old:
        for k in range(opts.rounds):
            for side, tree in (("rev", old), ("tree", REPO)) if k % 2 == 0 else (("tree", REPO), ("rev", old)):
                sides[side].append(run_once(tree, opts.bench, bench_args))
            print(f"round {k + 1}/{opts.rounds} done", file=sys.stderr)
    print(
        f"{opts.bench} {' '.join(bench_args)}: {opts.rev} against the working tree, "
        f"{opts.rounds} alternating rounds each, medians over rounds"
    )
    print(f"  {'part':<12s} {'quantity':<44s} {opts.rev[:12]:>12s} {'tree':>12s} {'tree/rev':>9s}")
    for key in sides["tree"][0]:
        old_v = [r[key][0] for r in sides["rev"] if key in r]
        new_v = [r[key][0] for r in sides["tree"] if key in r]
        if not old_v:
            continue
        unit = sides["tree"][0][key][1]
        a, b = statistics.median(old_v), statistics.median(new_v)
        ratio = f"{b / a:9.3f}" if a else "        -"
        print(f"  {key[0]:<12s} {key[1]:<44s} {a:>10.4g}{unit:<2s} {b:>10.4g}{unit:<2s} {ratio}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
