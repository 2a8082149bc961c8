"""Large skeletons: loading grows linearly with the joints, and deep chains need no recursion.

Not timed (the machine is shared): the cost is counted as the Python lines run
plus the C functions called (``sys.settrace`` and ``sys.setprofile``), which a
loop over every bone for every bone multiplies by the bones, and compared
between a skeleton and one four times larger. ``benchmarks/bench_load.py``
times the same files.
"""

from __future__ import annotations

import gc
import sys
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import pytest
from samples import chain_asf, chain_bvh, end_sites_bvh

from ik_viewer import forward_kinematics, load_asf
from ik_viewer.cli import fk_json, main
from ik_viewer.formats.bvh import load_bvh
from ik_viewer.formats.bvh._hierarchy import unique_name
from ik_viewer.formats.inputs import load_inputs
from ik_viewer.model.skeleton import Skeleton
from ik_viewer.viewer.controller import default_effector

pytestmark = pytest.mark.slow  # seconds each: skeletons of tens of thousands of joints

SMALL, LARGE = 400, 1600  # LARGE is 4 x SMALL
MAX_RATIO = 4.4  # "a 4x larger skeleton costs at most about 4x"


def _steps(fn: Callable[[], object]) -> int:
    """Python lines run and C functions called by ``fn()``."""
    n = 0

    def trace(frame: FrameType, event: str, arg: Any) -> Any:
        nonlocal n
        n += 1
        return trace

    def profile(frame: FrameType, event: str, arg: Any) -> None:
        nonlocal n
        if event == "c_call":
            n += 1

    sys.settrace(trace)
    sys.setprofile(profile)
    try:
        fn()
    finally:
        sys.setprofile(None)
        sys.settrace(None)
    return n


def _load_path(skel: Skeleton) -> None:
    """What the commands do with a loaded skeleton: children, depths, FK, the fk JSON, the viewer's effector."""
    for i in range(len(skel.bones)):
        skel.children(i)
    fk_json(skel, skel.rest_pose(), None)
    forward_kinematics(skel, skel.rest_pose())
    default_effector(skel)


MAKERS = {
    "bvh chain": (chain_bvh, "chain.bvh"),
    "bvh End Sites": (end_sites_bvh, "sites.bvh"),
    "asf chain": (chain_asf, "chain.asf"),
}


@pytest.mark.parametrize("kind", MAKERS)
def test_loading_a_4x_larger_skeleton_costs_at_most_about_4x(tmp_path: Path, kind: str) -> None:
    make, name = MAKERS[kind]
    steps = []
    for n in (SMALL, LARGE):
        path = tmp_path / f"{n}_{name}"
        path.write_text(make(n))

        def load(path: Path = path) -> None:
            _load_path(load_inputs(str(path), None).skeleton)

        steps.append(_steps(load))
    assert steps[1] / steps[0] <= MAX_RATIO, f"{kind}: {steps[0]} steps for {SMALL}, {steps[1]} for {LARGE}"


def test_unique_names_cost_one_probe_each() -> None:
    class Probed(dict[str, int]):
        probes = 0

        def __contains__(self, key: object) -> bool:
            Probed.probes += 1
            return super().__contains__(key)

    taken = Probed.fromkeys(["hips", "hips_end_3"], 2)
    names = [unique_name("Hips_end", taken) for _ in range(8000)]
    assert names[:4] == ["Hips_end", "Hips_end_2", "Hips_end_4", "Hips_end_5"]  # _3 is a joint's
    assert len({n.lower() for n in names}) == 8000 and not {"hips", "hips_end_3"} & {n.lower() for n in names}
    assert Probed.probes <= 2 * 8000 + 2
    assert unique_name("HIPS", taken) == "HIPS_2"  # names are compared in any case


def test_a_20000_joint_chain_loads_without_recursion(tmp_path: Path) -> None:
    n = 20_000  # twenty times Python's recursion limit
    path = tmp_path / "chain.bvh"
    path.write_text(chain_bvh(n))
    skel, motion = load_bvh(path)
    assert len(skel.bones) == n + 1 and skel.bones[-1].helper == "" and len(motion) == 2  # the last joint: J{n-1}
    assert skel.fk_order == tuple(range(n + 1)) and skel.depths[-1] == n
    assert skel.children(n - 2) == (n - 1,) and skel.children(n) == ()
    ends = forward_kinematics(skel, motion[0])
    np.testing.assert_allclose(ends[-1], [0.0, n, 0.0])
    assert default_effector(skel) == f"J{n - 1}"


def test_a_20000_bone_asf_chain_loads_without_recursion(tmp_path: Path) -> None:
    n = 20_000
    path = tmp_path / "chain.asf"
    path.write_text(chain_asf(n))
    skel = load_asf(path)
    assert len(skel.bones) == n and skel.depths[-1] == n - 1 and skel.fk_order == tuple(range(n))
    np.testing.assert_allclose(forward_kinematics(skel, skel.rest_pose())[-1], [0.0, n - 1, 0.0])


def test_fk_of_8000_end_sites_prints_its_joint(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "sites.bvh"
    path.write_text(end_sites_bvh(8000))
    assert main(["fk", str(path), "--json"]) == 0
    out = capsys.readouterr()
    assert '"Hips"' in out.out and out.err == ""
    skel, _ = load_bvh(path)
    assert len(skel.children(0)) == 8000 and skel.bones[-1].name == "Hips_end_8000"


def _examined_by_full_collections(fn: Callable[[], object]) -> tuple[int, int]:
    """``(objects, heap)``: how many of the objects that ``fn()`` made the garbage collector's full
    (generation 2) collections walked while it ran, summed over them, and the most that were alive.

    A count, not a time: each full collection walks every tracked object. Python starts one
    whenever the heap has grown by a quarter since the last; when a command builds millions of
    objects that stay alive, that is a walk of its whole heap again and again."""
    gc.collect()
    before = len(gc.get_objects())
    examined, heap = 0, 0

    def count(phase: str, info: dict[str, int]) -> None:
        nonlocal examined, heap
        if phase == "start" and info["generation"] == 2:
            own = len(gc.get_objects()) - before
            examined, heap = examined + own, max(heap, own)

    gc.callbacks.append(count)
    try:
        fn()
    finally:
        gc.callbacks.remove(count)
    return examined, heap


@pytest.mark.parametrize("kind", ["bvh chain", "bvh End Sites"])
def test_converting_a_4x_larger_skeleton_to_gltf_costs_the_collector_at_most_about_4x(
    tmp_path: Path, kind: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """``convert --no-mesh`` of 4,000 and 16,000 joints (issue #28: 17,500 -> 70,000 took x4.8-5.3):
    the steps are linear (counted above for the load), and so must be the collector's work: the
    larger one's full collections may walk its objects 4.4x as often as the smaller's, and once more."""
    make, name = MAKERS[kind]
    examined = []
    for n in (4000, 16_000):
        path = tmp_path / f"{n}_{name}"
        path.write_text(make(n))
        argv = ["convert", str(path), "--out", str(tmp_path / f"{n}.glb"), "--no-mesh"]
        examined.append(_examined_by_full_collections(lambda argv=argv: main(argv)))
        assert (tmp_path / f"{n}.glb").exists(), capsys.readouterr().err
    (small, _), (large, large_heap) = examined
    assert large <= MAX_RATIO * small + large_heap, examined
