"""The retargeting table of issue 25: every pair of the shared rig files, retargeted and measured independently.

A script, not a test::

    PYTHONPATH=. python scripts/retarget_table.py [SOURCES TARGETS] [feet=False] [maxf=600] [root_motion='"hips"']

``SOURCES`` and ``TARGETS`` are comma-separated keys of :data:`FILES` (default: all). Each source is cut to
``maxf`` frames; both motions are read back from the written files by ``tests/retarget_measures.py`` (its
own BVH reader and FK, its own table of which joint is which) and each row says which done-when targets
the pair misses.
"""

from __future__ import annotations

import ast
import itertools
import sys
import tempfile
import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from retarget_measures import FAMILY, RIGS, measure, points_from_asf, points_from_bvh  # noqa: E402

from ik_viewer import Motion, Skeleton, load_amc, load_asf, load_bvh  # noqa: E402
from ik_viewer.edit.retarget import retarget  # noqa: E402
from ik_viewer.formats.inputs import write_motion  # noqa: E402
from ik_viewer.resources import samples_dir  # noqa: E402

R, B, A = samples_dir("rigs"), samples_dir("bvh"), samples_dir()
FILES: dict[str, Path | tuple[Path, Path]] = {
    "bandai": R / "bn1_walk_normal_001.bvh",
    "bandance": R / "bn1_dance-short_normal_001.bvh",
    "xia": R / "xia_neutral_01_000.bvh",
    "mixamo": R / "gan_Joe_Walk-In-Circle.bvh",
    "ci94": R / "ci_94_01.bvh",
    "daz": R / "ci_05_20-daz.bvh",
    "example": B / "bvh_example.bvh",
    "cmu12": B / "cmu_12_01_walk.bvh",
    "asf07": (A / "cmu_07/07-walk.asf", A / "cmu_07/07_05-walk.amc"),
    "asf11": (A / "cmu_11/11.asf", A / "cmu_11/11_01.amc"),
}


def load(key: str) -> tuple[Skeleton, Motion]:
    f = FILES[key]
    if isinstance(f, tuple):
        skel = load_asf(f[0])
        m = load_amc(f[1], skel)
        return skel, Motion(m.values, m.frame_numbers, 1 / 120.0)
    return load_bvh(f)


def points(key: str, skel: Skeleton, motion: Motion, path: Path):
    f = FILES[key]
    if isinstance(f, tuple):
        return points_from_asf(RIGS["cmu_asf"], skel, motion.values)
    write_motion(path, skel, motion)
    return points_from_bvh(RIGS[FAMILY[f.name]], path.read_text())


def main() -> None:
    warnings.simplefilter("ignore")
    args = [a for a in sys.argv[1:] if "=" not in a]
    kw = {k: ast.literal_eval(v) for k, v in (a.split("=", 1) for a in sys.argv[1:] if "=" in a)}
    maxf = int(kw.pop("maxf", 600))
    sources = args[0].split(",") if args else list(FILES)
    targets = args[-1].split(",") if args else [k for k in FILES if k != "bandance"]
    tmp = Path(tempfile.mkdtemp())
    print("source   target    arms  legs spine pelvis shldr | slide mm src->tgt | sole cm src/tgt sink below | fails")
    for s, t in itertools.product(sources, targets):
        src, sm = load(s)
        tgt = load(t)[0]
        n = min(len(sm), maxf)
        sm = Motion(sm.values[:n], sm.frame_numbers[:n], sm.frame_time)
        try:
            out, _ = retarget(src, sm, tgt, **kw)
        except Exception as e:  # noqa: BLE001 (a row of the table, not a crash)
            print(f"{s:9s}{t:9s} ERROR {type(e).__name__}: {str(e)[:150]}")
            continue
        sc = measure(
            points(s, src, sm, tmp / "s.bvh"), points(t, tgt, out, tmp / "t.bvh"), 1 / (sm.frame_time or 1 / 120)
        )
        print(
            f"{s:9s}{t:9s}{sc.arms:5.1f} {sc.legs:5.1f} {sc.spine:5.1f} "
            f"{sc.pelvis_line:6.1f} {sc.shoulder_line:5.1f} | "
            f"{sc.slide_source_mm:6.2f} -> {sc.slide_target_mm:5.2f} | {sc.sole_source_m * 100:6.1f}/"
            f"{sc.sole_target_m * 100:5.1f} {sc.sink_m * 100:5.1f} {sc.below_source_m * 100:5.1f} | "
            f"{'; '.join(sc.failures()) or 'OK'}",
            flush=True,
        )


if __name__ == "__main__":
    main()
