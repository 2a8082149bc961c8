"""Retargeting benchmark: a ~3000-frame clip retargeted, beside the same clip's foot-skate cleanup.

A script, not a test: ``python benchmarks/bench_retarget.py [--tiles N] [--repeats R]``. The clip is
CMU 11_01 played ``N`` times forwards and backwards in turn (default 5: 2985 frames, no seam), put on
``bvh_example.bvh``'s skeleton (the feet pinned, as ``retarget`` does by default) and on the
MotionBuilder-named CMU BVH skeleton; the cleanup of the source clip is timed in the same run.
Then the viewer's Retarget... (the intent through the controller: the retarget, the target's state,
the source kept) and a map row changed in its table, against the bare ``retarget`` call, alternated.
Last, onto a glTF character (the VRoid one of ``../shared/characters``: 22k vertices, 13 textures): the
retarget with its feet by the mesh (the soles at rest alone, and with the floor lift by the
lowest foot vertex of every frame, alternated), and the write of the character's own ``.glb`` with the walk
(``write_into``) beside the BVH write of the retarget onto ``bvh_example.bvh``, alternated.
"""

from __future__ import annotations

import argparse
import itertools
import tempfile
from functools import partial
from pathlib import Path

import numpy as np
from _common import SAMPLES, alternating_medians, median_seconds

from ik_viewer import Motion, Skeleton, load_amc, load_asf, load_bvh, write_bvh
from ik_viewer.edit import clean_foot_skate
from ik_viewer.edit.retarget import retarget
from ik_viewer.formats.gltf import feet_mesh, load_gltf, lowest_foot_vertex, rest_soles, write_into
from ik_viewer.resources import samples_dir
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.camera import Viewport
from ik_viewer.viewer.controller import Controller, build_state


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
    viewer(skel, str(asf), motion, args.repeats)
    character(skel, motion, args.repeats)


def character(skel: Skeleton, motion: Motion, repeats: int) -> None:
    """Onto a glTF character: the retarget, and its file written (``write_into``) beside a BVH write."""
    path = samples_dir("characters") / "VRoid_AnimeBoy" / "scene.gltf"
    if not path.exists():
        print(f"  (no {path}: the character benchmark is left out)")
        return
    target, _, info = load_gltf(path, meshes=True)
    vertices = sum(len(p.positions) for p in info.meshes)
    feet = feet_mesh(path, target)
    soles, lowest = rest_soles(feet), partial(lowest_foot_vertex, feet)
    at_rest, seconds = alternating_medians(
        [
            lambda: retarget(skel, motion, target, fps=120.0, target_soles=soles),
            lambda: retarget(skel, motion, target, fps=120.0, target_soles=soles, target_lowest=lowest),
        ],
        repeats,
    )
    result, _ = retarget(skel, motion, target, fps=120.0, target_soles=soles, target_lowest=lowest)
    bvh_target = load_bvh(samples_dir("bvh") / "bvh_example.bvh")[0]
    bvh_result, _ = retarget(skel, motion, bvh_target, fps=120.0)
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder)
        glb, bvh = alternating_medians(
            [
                lambda: write_into(out / "walk.glb", path, target, result, name="walk"),
                lambda: write_bvh(out / "walk.bvh", bvh_target, bvh_result),
            ],
            repeats,
        )
        size = (out / "walk.glb").stat().st_size
    print(
        f"onto a glTF character: {path.name} of {path.parent.name}, {vertices} vertices, {len(info.bone_nodes)} joints"
    )
    print(
        f"  retarget (feet by the mesh):             {seconds * 1e3:8.1f} ms  "
        f"(the soles at rest alone, no floor lift: {at_rest * 1e3:.1f} ms, {seconds / at_rest:.2f}x)"
    )
    print(
        f"  write the character's .glb with the walk: {glb * 1e3:7.1f} ms ({size / 1e6:.1f} MB)  "
        f"beside the BVH write onto bvh_example.bvh: {bvh * 1e3:.1f} ms ({glb / bvh:.2f}x)"
    )


def viewer(skel: Skeleton, asf: str, motion: Motion, repeats: int) -> None:
    """The viewer's Retarget... and a map row edit, against the core's ``retarget``, in turn."""
    path = samples_dir("bvh") / "bvh_example.bvh"
    target = load_bvh(path)[0]
    vp = Viewport(360, 0, 920, 540)
    source = build_state(skel, asf, motion, None, viewport=vp)
    editing = Controller(build_state(skel, asf, motion, None, viewport=vp), vp)
    editing.apply(it.RetargetTo(str(path)), strict=True)
    rows = itertools.count()

    def edit_row() -> None:
        editing.apply(it.SetRetargetBone("Head", None if next(rows) % 2 == 0 else "head"), strict=True)

    core, opened, edited = alternating_medians(
        [
            lambda: retarget(skel, motion, target, fps=120.0),
            lambda: Controller(source, vp).apply(it.RetargetTo(str(path)), strict=True),
            edit_row,
        ],
        repeats,
    )
    print(f"viewer, onto bvh_example.bvh (alternated with the bare retarget, {core * 1e3:.1f} ms):")
    print(f"  Retarget... (the intent, the state)     {opened * 1e3:8.1f} ms  ({opened / core:.2f}x)")
    print(f"  a map row changed (retarget again)      {edited * 1e3:8.1f} ms  ({edited / core:.2f}x)")


if __name__ == "__main__":
    main()
