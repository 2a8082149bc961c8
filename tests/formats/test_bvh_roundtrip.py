"""Exact conversions on every sample: ASF/AMC → BVH, BVH → BVH in every order, BVH → ASF/AMC.

"Exact": FK of the converted file, read back, equals FK of the source (every
bone's start and end, every frame) to 1e-9 of the skeleton's size.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from bvh_reference import parse, size_of
from samples import ALL_PAIRS, BVH_FILES, asf_text, bvh_sample, sample

import ik_viewer
from ik_viewer import IKViewerError, SettingsError
from ik_viewer.formats.bvh import (
    MOTIONBUILDER_NAMES,
    ORDERS,
    euler_angles,
    format_bvh,
    load_bvh,
    matrix_from_angles,
    to_acclaim,
    to_bvh,
    write_asf,
    write_bvh,
)
from ik_viewer.model.fk import bone_frames

TOL = 1e-9


def points(skel: ik_viewer.Skeleton, motion: ik_viewer.Motion) -> dict[str, np.ndarray]:
    """``{bone name (lower case): (n_frames, 2, 3)}`` start and end of every bone but the BVH helpers."""
    fr = bone_frames(skel, motion.values)
    return {
        b.name.lower(): np.stack([fr.start_world[:, b.index], fr.end_world[:, b.index]], axis=1)
        for b in skel.bones
        if not b.helper
    }


def assert_same_fk(a: dict[str, np.ndarray], b: dict[str, np.ndarray], rename: dict[str, str] | None = None) -> None:
    rename = rename or {}
    b = {rename.get(k, k): v for k, v in b.items()}
    assert set(a) == set(b)
    size = size_of(np.concatenate(list(a.values()), axis=1))
    worst = max(float(np.abs(a[k] - b[k]).max()) for k in a)
    assert worst <= TOL * size, f"FK differs by {worst / size:.2e} of the size"


def load_pair(asf: str, amc: str) -> tuple[ik_viewer.Skeleton, ik_viewer.Motion]:
    skel = ik_viewer.load_asf(sample(asf))
    return skel, ik_viewer.load_amc(sample(amc), skel)


# --------------------------------------------------------------------------- ASF/AMC -> BVH


@pytest.mark.parametrize("asf,amc", ALL_PAIRS)
def test_asf_amc_to_bvh_is_exact(tmp_path, asf, amc):
    skel, motion = load_pair(asf, amc)
    out = tmp_path / "out.bvh"
    write_bvh(out, skel, motion)
    again, back = load_bvh(out)
    assert_same_fk(points(skel, motion), points(again, back))
    assert not any(b.helper for b in again.bones)  # an ASF's children all start at the bone's end
    assert back.frame_time == 1 / 120
    text = out.read_text()
    assert "CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n" in text
    assert text.count("JOINT ") == len(skel.bones) - 1
    assert text.count("End Site") == sum(1 for b in skel.bones if not skel.children(b.index))


@pytest.mark.slow
@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("asf,amc", ALL_PAIRS)
def test_asf_amc_to_bvh_is_exact_in_every_order(tmp_path, asf, amc, order):
    skel, motion = load_pair(asf, amc)
    write_bvh(tmp_path / "out.bvh", skel, motion, order=order)
    again, back = load_bvh(tmp_path / "out.bvh")
    assert_same_fk(points(skel, motion), points(again, back))


def nearest_triple_ok(angles: np.ndarray) -> None:
    """Each frame's triple is the equivalent one nearest the frame before: no 2π jump, no branch flip."""
    a = np.radians(angles)
    other = a + np.stack([np.full(len(a), math.pi), math.pi - 2 * a[:, 1], np.full(len(a), math.pi)], axis=-1)
    wrap = lambda x: (x + math.pi) % (2 * math.pi) - math.pi  # noqa: E731
    step = np.abs(a[1:] - a[:-1])
    assert (step < math.pi).all()
    chosen = (step**2).sum(axis=-1)
    alternative = (wrap(other[1:] - a[:-1]) ** 2).sum(axis=-1)
    assert (chosen <= alternative + 1e-9).all()


@pytest.mark.parametrize("order", ["ZYX", "XZY", "YZX"])
@pytest.mark.parametrize("asf,amc", [p for p in ALL_PAIRS if "IK.amc" not in p[1]])
def test_euler_angles_are_continuous(asf, amc, order):
    skel, motion = load_pair(asf, amc)
    joints, values, _ = parse(format_bvh(skel, motion, order=order))
    k = 0
    for j in joints:
        n = len(j.channels)
        rot = [i for i, c in enumerate(j.channels) if c.endswith("rotation")]
        if len(rot) == 3 and not np.array_equal(skel.bone(j.name).C_world_axis, np.eye(3)):
            nearest_triple_ok(values[:, [k + i for i in rot]])
        k += n


def test_gimbal_lock_is_stable_and_exact():
    t = np.linspace(0.0, 1.0, 201)[:, None]
    # The middle angle crosses 90° (exactly at t = 0.5) while the others turn smoothly.
    path = np.hstack([np.sin(3 * t), np.pi / 2 + (t - 0.5) * 0.6, 2 * t - 1])
    for order in ORDERS:
        R = matrix_from_angles(order, path)
        got = euler_angles(R, order)
        np.testing.assert_allclose(matrix_from_angles(order, got), R, atol=1e-12)
        assert np.abs(np.diff(got, axis=0)).max() < 0.05  # no flip: at most a few steps of the path
        np.testing.assert_allclose(got[:95], path[:95], atol=1e-6)  # away from the lock: the angles as made
        np.testing.assert_allclose(got[106:], path[106:], atol=1e-6)
        flat = np.hstack([np.sin(3 * t), np.full_like(t, np.pi / 2), 2 * t - 1])  # locked all the way
        got = euler_angles(matrix_from_angles(order, flat), order)
        np.testing.assert_allclose(matrix_from_angles(order, got), matrix_from_angles(order, flat), atol=1e-12)
        assert np.abs(np.diff(got, axis=0)).max() < 0.05


def test_euler_angles_of_random_rotations_are_exact():
    rng = np.random.default_rng(7)
    q = rng.normal(size=(500, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    R = np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )
    for order in ORDERS:
        got = euler_angles(R, order)
        np.testing.assert_allclose(matrix_from_angles(order, got), R, atol=1e-12)
        nearest_triple_ok(np.degrees(got))


def test_frame_time_from_fps(tmp_path):
    skel, motion = load_pair("cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc")
    assert "Frame Time: 0.008333333333333333\n" in format_bvh(skel, motion)
    assert "Frame Time: 0.016666666666666666\n" in format_bvh(skel, motion, fps=60)
    assert "Frame Time: 0.04\n" in format_bvh(skel, motion, fps=25)
    for bad in (0, -1, float("inf"), float("nan"), "x"):
        with pytest.raises(SettingsError, match="fps"):
            format_bvh(skel, motion, fps=bad)
    with pytest.raises(SettingsError, match="rotation order"):
        format_bvh(skel, motion, order="XYX")
    with pytest.raises(SettingsError, match="decimals"):
        format_bvh(skel, motion, decimals=-1)


def test_six_decimals_when_asked():
    skel, motion = load_pair("cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc")
    text = format_bvh(skel, motion[0], decimals=6)
    frame = text.rstrip("\n").rsplit("\n", 1)[1].split()
    assert all(len(v.split(".")[1]) == 6 for v in frame)


def test_motionbuilder_names_match_the_cmu_conversion():
    reference = parse(bvh_sample("cmu_12_01_walk.bvh").read_text().replace("\r", "\n"))[0]
    want = [(j.name, reference[j.parent].name if j.parent >= 0 else None, len(j.end_sites)) for j in reference]
    for asf, amc in (("cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc"), ("cmu_11/11.asf", "cmu_11/11_01.amc")):
        skel, motion = load_pair(asf, amc)
        joints = parse(format_bvh(skel, motion[0], names="motionbuilder"))[0]
        got = [(j.name, joints[j.parent].name if j.parent >= 0 else None, len(j.end_sites)) for j in joints]
        assert got == want
    assert set(MOTIONBUILDER_NAMES) == {b.name for b in skel.bones}


def test_names_as_a_mapping_and_clashes():
    skel, motion = load_pair("cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc")
    text = format_bvh(skel, motion[0], names={"ROOT": "Pelvis", "lfemur": "Thigh_L"})
    assert "ROOT Pelvis\n" in text and "JOINT Thigh_L\n" in text and "JOINT ltibia\n" in text
    with pytest.raises(IKViewerError, match="would both be BVH joint"):
        format_bvh(skel, motion[0], names={"lfemur": "x", "rfemur": "X"})
    with pytest.raises(IKViewerError, match="cannot be written"):
        format_bvh(skel, motion[0], names={"lfemur": "left\tfemur"})
    with pytest.raises(IKViewerError, match="unknown joint name table"):
        format_bvh(skel, motion[0], names="blender")


# --------------------------------------------------------------------------- BVH -> BVH


@pytest.mark.parametrize("order", [None, *ORDERS])
@pytest.mark.parametrize("name", BVH_FILES)
def test_bvh_to_bvh_is_exact_in_every_order(tmp_path, name, order):
    skel, motion = load_bvh(bvh_sample(name))
    write_bvh(tmp_path / "out.bvh", skel, motion, order=order)
    again, back = load_bvh(tmp_path / "out.bvh")
    assert_same_fk(points(skel, motion), points(again, back))
    assert back.frame_time == motion.frame_time
    assert [(b.name, b.parent, b.helper) for b in again.bones] == [(b.name, b.parent, b.helper) for b in skel.bones]


@pytest.mark.parametrize("name", BVH_FILES)
def test_bvh_rewritten_as_it_was(tmp_path, name):
    path = bvh_sample(name)
    skel, motion = load_bvh(path)
    joints, values, frame_time = parse(path.read_text().replace("\r", "\n"))
    joints2, values2, frame_time2 = parse(format_bvh(skel, motion, order=None))
    assert float(frame_time2) == float(frame_time)
    assert [(j.name, j.parent, j.channels) for j in joints] == [(j.name, j.parent, j.channels) for j in joints2]
    for a, b in zip(joints, joints2):
        np.testing.assert_array_equal(a.offset, b.offset)
        np.testing.assert_array_equal(np.array(a.end_sites), np.array(b.end_sites))
    np.testing.assert_array_equal(values2, values)  # every number as it was written


@pytest.mark.parametrize("name", BVH_FILES)
def test_to_bvh_is_what_the_file_reads_back_as(tmp_path, name):
    skel, motion = load_bvh(bvh_sample(name))
    mem_skel, mem_motion = to_bvh(skel, motion, order="YXZ")
    write_bvh(tmp_path / "out.bvh", skel, motion, order="YXZ")
    file_skel, file_motion = load_bvh(tmp_path / "out.bvh")
    assert [(b.name, b.dofs, b.helper) for b in mem_skel.bones] == [(b.name, b.dofs, b.helper) for b in file_skel.bones]
    np.testing.assert_allclose(mem_motion.values, file_motion.values, rtol=1e-14, atol=1e-12)


# --------------------------------------------------------------------------- BVH -> ASF/AMC (and back)


@pytest.mark.parametrize("name", BVH_FILES)
def test_bvh_to_asf_amc_is_exact_and_back(tmp_path, name):
    skel, motion = load_bvh(bvh_sample(name))
    asf_skel = to_acclaim(skel)
    write_asf(tmp_path / "out.asf", asf_skel)
    ik_viewer.write_amc(tmp_path / "out.amc", asf_skel, motion)
    again = ik_viewer.load_asf(tmp_path / "out.asf")
    back = ik_viewer.load_amc(tmp_path / "out.amc", again)
    root = skel.bones[0].name.lower()
    fr, fr2 = bone_frames(skel, motion.values), bone_frames(again, back.values)
    a = {b.name.lower(): np.stack([fr.start_world[:, b.index], fr.end_world[:, b.index]], 1) for b in skel.bones}
    b = {n.name.lower(): np.stack([fr2.start_world[:, n.index], fr2.end_world[:, n.index]], 1) for n in again.bones}
    assert_same_fk(a, b, rename={"root": root})
    # ... and back to BVH, the root named as it was: the same FK again
    write_bvh(tmp_path / "again.bvh", again, back, names={"root": skel.bones[0].name})
    third, third_motion = load_bvh(tmp_path / "again.bvh")
    want = points(skel, motion)  # the helpers are ASF bones now, so BVH joints with no channels
    assert_same_fk(want, {k: v for k, v in points(third, third_motion).items() if k in want})


def test_asf_amc_to_bvh_and_back_to_asf_amc(tmp_path):
    skel, motion = load_pair("cmu_07/07-walk.asf", "cmu_07/07_05-walk.amc")
    bvh_skel, bvh_motion = to_bvh(skel, motion, names="motionbuilder")
    asf_skel = to_acclaim(bvh_skel)
    write_asf(tmp_path / "x.asf", asf_skel)
    ik_viewer.write_amc(tmp_path / "x.amc", asf_skel, bvh_motion)
    again = ik_viewer.load_asf(tmp_path / "x.asf")
    back = ik_viewer.load_amc(tmp_path / "x.amc", again)
    rename = {v.lower(): k for k, v in MOTIONBUILDER_NAMES.items()}
    rename["root"] = "root"
    assert_same_fk(points(skel, motion), points(again, back), rename=rename)


# --------------------------------------------------------------------------- the ASF writer


@pytest.mark.parametrize("asf,amc", ALL_PAIRS)
def test_write_asf_round_trip(tmp_path, asf, amc):
    skel, motion = load_pair(asf, amc)
    write_asf(tmp_path / "out.asf", skel)
    again = ik_viewer.load_asf(tmp_path / "out.asf")
    assert again.bone_names == skel.bone_names
    for a, b in zip(skel.bones, again.bones):
        assert (a.parent, a.dofs) == (b.parent, b.dofs)
        np.testing.assert_allclose(b.direction_world, a.direction_world, atol=1e-15)
        assert b.length == a.length
        np.testing.assert_allclose(b.C_world_axis, a.C_world_axis, atol=1e-15)
        np.testing.assert_allclose(b.limits, a.limits, rtol=1e-15)
    np.testing.assert_array_equal(again.root_position, skel.root_position)
    assert (again.length_unit, again.angle_unit) == (skel.length_unit, "deg")
    back = ik_viewer.load_amc(sample(amc), again)
    assert_same_fk(points(skel, motion), points(again, back))


def test_to_acclaim_names():
    text = """
    ROOT mixamorig:Hips
    {
      OFFSET 0 0 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT root
      {
        OFFSET 0 1 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        JOINT :odd(name),#1
        {
          OFFSET 0 1 0
          CHANNELS 1 Zrotation
          End Site
          {
            OFFSET 0 1 0
          }
        }
      }
    }"""
    from samples import bvh_text

    path_text = bvh_text(text, ["1 2 3 4 5 6 7"])
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "t.bvh"
        p.write_text(path_text)
        skel, _ = load_bvh(p)
        with pytest.raises(IKViewerError, match="to_acclaim"):
            write_asf(Path(d) / "t.asf", skel)
        asf = to_acclaim(skel)
        assert asf.bone_names == ("root", "root_offset", "root_2", "_odd_name___1")
        write_asf(Path(d) / "t.asf", asf)
        assert ik_viewer.load_asf(Path(d) / "t.asf").bone_names == asf.bone_names


# --------------------------------------------------------------------------- translation and stretch DOFs


STRETCHY = asf_text(
    """
    begin
      name a
      direction 0 1 0
      length 2
      axis 10 20 30 XYZ
      dof tx ty tz rx ry rz l
    end
    begin
      name b
      direction 1 1 0
      length 1
      axis 0 0 45 ZYX
      dof rz rx
    end
    """,
    ["root a", "a b"],
    orientation="5 10 15",
    position="1 2 3",
)


def test_bone_translation_and_stretch_dofs_to_bvh(write, tmp_path):
    skel = ik_viewer.load_asf(write("s.asf", STRETCHY))
    rng = np.random.default_rng(3)
    values = rng.uniform(-1, 1, (5, skel.n_dofs))
    motion = ik_viewer.Motion(values, np.arange(1, 6))
    write_bvh(tmp_path / "s.bvh", skel, motion)
    again, back = load_bvh(tmp_path / "s.bvh")
    assert_same_fk(
        {k: v[:, 0] for k, v in points(skel, motion).items()}, {k: v[:, 0] for k, v in points(again, back).items()}
    )
    ends = bone_frames(skel, values).end_world[:, 2]
    np.testing.assert_allclose(bone_frames(again, back.values).end_world[:, 2], ends, atol=1e-12)
    text = (tmp_path / "s.bvh").read_text()
    assert "JOINT b\n\t\t{\n\t\t\tOFFSET 0 2 0\n\t\t\tCHANNELS 6 Xposition" in text  # a's stretch moves b


def test_a_stretching_leaf_cannot_be_written(write):
    skel = ik_viewer.load_asf(write("s.asf", STRETCHY.replace("dof rz rx", "dof rz rx l")))
    with pytest.raises(IKViewerError, match="End Site cannot"):
        format_bvh(skel, skel.rest_pose())


def test_euler_angles_of_many_sequences_at_once_equal_one_by_one():
    rng = np.random.default_rng(2)
    t = np.linspace(0.0, 1.0, 60)[:, None]
    paths = [
        np.hstack([np.sin(3 * t), np.pi / 2 + (t - 0.5) * 0.6, 2 * t - 1]),  # through gimbal lock
        np.hstack([4 * np.sin(t), 1.2 * np.pi * np.sin(2 * t), 7 * t]),  # past it, and round and round
        rng.uniform(-np.pi, np.pi, (60, 3)),
    ]
    for order in ORDERS:
        R = np.stack([matrix_from_angles(order, p) for p in paths], axis=1)  # (frames, sequences, 3, 3)
        together = euler_angles(R, order)
        for q in range(len(paths)):
            np.testing.assert_array_equal(together[:, q], euler_angles(R[:, q], order))
