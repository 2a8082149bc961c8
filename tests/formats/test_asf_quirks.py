"""Each reader quirk of ACCLAIM.md as a small inline file."""

from __future__ import annotations

import math

import numpy as np
import pytest
from samples import MINI_ASF, asf_text

import ik_viewer

FRAME = "1\nroot 1 2 3 10 20 30\nupper 5 6 7\nlower 40\n"


def chain_links(n: int) -> list[str]:
    """The hierarchy lines of a chain of bones ``b0`` (under the root) to ``b{n-1}``."""
    return ["root b0"] + [f"b{i} b{i + 1}" for i in range(n - 1)]


def _fk(skel, pose=None):
    return ik_viewer.forward_kinematics(skel, pose or skel.rest_pose())


@pytest.fixture
def mini(write):
    return ik_viewer.load_asf(write("mini.asf", MINI_ASF))


def test_mini_rest_pose_is_sum_of_offsets(mini):
    np.testing.assert_allclose(_fk(mini), [[0, 0, 0], [0, 2, 0], [1, 2, 0]], atol=1e-12)


def test_crlf_tabs_trailing_blanks_and_indentation(write, mini):
    text = "\r\n".join("\t  " + line.replace(" ", "\t") + " \t" for line in MINI_ASF.splitlines())
    skel = ik_viewer.load_asf(write("crlf.asf", text))
    assert skel.bone_names == mini.bone_names
    np.testing.assert_allclose(_fk(skel), _fk(mini))
    motion = ik_viewer.load_amc(write("crlf.amc", FRAME.replace("\n", "\r\n").replace(" ", "\t ")), skel)
    np.testing.assert_allclose(motion.values, ik_viewer.load_amc(write("lf.amc", FRAME), mini).values)


def test_bare_cr_line_endings(write, mini):
    skel = ik_viewer.load_asf(write("cr.asf", MINI_ASF.replace("\n", "\r")))
    np.testing.assert_allclose(_fk(skel), _fk(mini))


def test_bare_cr_line_endings_in_files_larger_than_a_line_buffer(write, mini):
    bones = "".join(f"begin\n  name b{i}\n  direction 0 1 0\n  length 1\n  dof rx\nend\n" for i in range(2000))
    text = asf_text(bones, chain_links(2000))
    assert len(text) > 1 << 16
    skel = ik_viewer.load_asf(write("cr.asf", text.replace("\n", "\r")))
    assert len(skel.bones) == 2001
    frames = "".join(f"{n}\nroot 0 0 0 0 0 0\n" + "".join(f"b{i}  {n}\n" for i in range(2000)) for n in (1, 2))
    motion = ik_viewer.load_amc(write("cr.amc", frames.replace("\n", "\r")), skel)
    assert motion.values[1, -1] == pytest.approx(math.radians(2))


def test_deep_hierarchy_loads_and_chains_offsets(write):
    n = 3000
    bones = "".join(f"begin\n  name b{i}\n  direction 1 0 0\n  length 1\nend\n" for i in reversed(range(n)))
    skel = ik_viewer.load_asf(write("deep.asf", asf_text(bones, chain_links(n))))
    np.testing.assert_allclose(_fk(skel)[skel.index(f"b{n - 1}")], [n, 0, 0])


def test_tiny_and_huge_direction_components_normalise(write):
    for d in ("1e-200 1e-200 0", "1e200 1e200 0"):
        skel = ik_viewer.load_asf(write("d.asf", MINI_ASF.replace("direction 0 1 0", f"direction {d}")))
        np.testing.assert_allclose(skel.bone("upper").direction_world, [2**-0.5, 2**-0.5, 0])


def test_skeleton_without_any_dof(write):
    text = MINI_ASF.replace("  order TX TY TZ RX RY RZ\n", "  order\n").replace("    dof rx\n    limits (0 150)\n", "")
    text = text.replace("    dof rx ry rz\n    limits (-90 90)\n           (-90 90)\n           (-90 90)\n", "")
    skel = ik_viewer.load_asf(write("z.asf", text))
    assert skel.n_dofs == 0
    np.testing.assert_allclose(_fk(skel), [[0, 0, 0], [0, 2, 0], [1, 2, 0]], atol=1e-12)


def test_comments_everywhere_and_amc_without_header(write, mini):
    text = "# header comment\n" + MINI_ASF.replace("  begin\n", "  begin # trailing\n# full line\n", 1)
    skel = ik_viewer.load_asf(write("c.asf", text))
    assert skel.bone_names == mini.bone_names
    no_header = ik_viewer.load_amc(write("h.amc", FRAME), skel)
    commented = ik_viewer.load_amc(write("c.amc", "#a\n# b\n:FULLY-SPECIFIED\n:DEGREES\n" + FRAME), skel)
    np.testing.assert_array_equal(no_header.values, commented.values)


def test_blank_lines_anywhere(write, mini):
    text = "\n\n" + MINI_ASF.replace("\n", "\n\n")
    skel = ik_viewer.load_asf(write("b.asf", text))
    np.testing.assert_allclose(_fk(skel), _fk(mini))
    two = FRAME + "\n\n2\n\nroot 0 0 0 0 0 0\n\nupper 0 0 0\nlower 1\n\n"
    motion = ik_viewer.load_amc(write("b.amc", two), skel)
    assert len(motion) == 2 and list(motion.frame_numbers) == [1, 2]
    assert motion.values[1, -1] == pytest.approx(math.radians(1))


def test_keywords_and_tokens_in_any_case(write, mini):
    text = MINI_ASF.replace(":root", ":ROOT").replace("order TX TY TZ RX RY RZ", "ORDER tx ty tz rx ry rz")
    text = text.replace("dof rx ry rz", "DOF RX RY RZ").replace("XYZ", "xyz").replace("begin", "BEGIN")
    text = text.replace("name upper", "NAME Upper").replace("upper lower", "UPPER lower")
    skel = ik_viewer.load_asf(write("case.asf", text))
    assert skel.bone_names[1] == "Upper"  # kept as written, looked up in any case
    assert skel.index("UPPER") == 1
    amc = ":fully-specified\n:degrees\n" + FRAME.replace("upper", "uPPer")
    a = ik_viewer.load_amc(write("case.amc", amc), skel)
    b = ik_viewer.load_amc(write("mini.amc", FRAME), mini)
    np.testing.assert_array_equal(a.values, b.values)


def test_bone_without_id_dof_or_limits_and_inf_limits(write):
    text = (
        MINI_ASF.replace("    id 1\n", "")
        .replace("    dof rx\n    limits (0 150)\n", "")
        .replace("(-90 90)\n           (-90 90)", "(-inf inf)\n           (-INF 90)")
    )
    skel = ik_viewer.load_asf(write("x.asf", text))
    assert skel.bone("lower").dofs == () and skel.bone("lower").limits.shape == (0, 2)
    lim = skel.bone("upper").limits
    assert lim[1, 0] == -np.inf and lim[0, 1] == np.inf and lim[2, 1] == pytest.approx(math.pi / 2)


def test_limits_on_one_line_or_split_and_glued_parentheses(write):
    a = MINI_ASF.replace("(-90 90)\n           (-90 90)\n           (-90 90)", "(-160.0 20)(-70 70) (-60,70)")
    b = MINI_ASF.replace("(-90 90)\n           (-90 90)\n           (-90 90)", "(-160.0 20)\n(-70 70)\n\t(-60 70)")
    la, lb = (ik_viewer.load_asf(write(n, t)).bone("upper").limits for n, t in (("a.asf", a), ("b.asf", b)))
    np.testing.assert_array_equal(la, lb)
    np.testing.assert_allclose(np.degrees(la), [[-160, 20], [-70, 70], [-60, 70]])


def test_dof_subsets_map_by_token_not_position(write):
    text = MINI_ASF.replace("dof rx ry rz", "dof rz").replace(
        "limits (-90 90)\n           (-90 90)\n           (-90 90)", "limits (-10 90)"
    )
    skel = ik_viewer.load_asf(write("s.asf", text))
    assert skel.bone("upper").dofs == ("rz",)
    motion = ik_viewer.load_amc(write("s.amc", "1\nroot 0 0 0 0 0 0\nupper 90\nlower 0\n"), skel)
    # rz of 90 degrees turns the upper bone (along +y) to -x
    np.testing.assert_allclose(_fk(skel, motion[0])[1], [-2, 0, 0], atol=1e-12)
    assert np.degrees(skel.bone("upper").limits[0, 0]) == pytest.approx(-10)


def test_dof_order_other_than_rx_ry_rz_composes_in_token_order(write):
    xyz = ik_viewer.load_asf(write("a.asf", MINI_ASF))
    zyx = ik_viewer.load_asf(write("b.asf", MINI_ASF.replace("dof rx ry rz", "dof rz ry rx")))
    pa = ik_viewer.load_amc(write("a.amc", "1\nroot 0 0 0 0 0 0\nupper 30 40 50\nlower 0\n"), xyz)[0]
    pb = ik_viewer.load_amc(write("b.amc", "1\nroot 0 0 0 0 0 0\nupper 30 40 50\nlower 0\n"), zyx)[0]

    # a: Rz(50) Ry(40) Rx(30); b: Rx(50) Ry(40) Rz(30) — compute both by hand
    def R(axis, deg):
        from ik_viewer.model.rotations import axis_rotation

        return axis_rotation(axis, math.radians(deg))

    up = np.array([0, 2.0, 0])
    np.testing.assert_allclose(_fk(xyz, pa)[1], R("z", 50) @ R("y", 40) @ R("x", 30) @ up, atol=1e-12)
    np.testing.assert_allclose(_fk(zyx, pb)[1], R("x", 50) @ R("y", 40) @ R("z", 30) @ up, atol=1e-12)


def test_l_dof_stretches_and_translation_dofs_on_bones(write):
    text = MINI_ASF.replace("dof rx\n    limits (0 150)", "dof rx l tx\n    limits (0 150)\n (-1 1)\n (-5 5)")
    skel = ik_viewer.load_asf(write("l.asf", text))
    assert skel.bone("lower").dofs == ("rx", "l", "tx")
    motion = ik_viewer.load_amc(write("l.amc", "1\nroot 0 0 0 0 0 0\nupper 0 0 0\nlower 0 0.5 0.25\n"), skel)
    # lower's axis frame is rotated 90 degrees about z, so its local x is world +y
    start, end = (
        ik_viewer.bone_frames(skel, motion[0].values).start_world[2],
        ik_viewer.bone_frames(skel, motion[0].values).end_world[2],
    )
    np.testing.assert_allclose(start, [0, 2.25, 0], atol=1e-12)
    np.testing.assert_allclose(end - start, [1.5, 0, 0], atol=1e-12)
    assert skel.bone("lower").limits[1].tolist() == [-1, 1]  # not converted as an angle


def test_angle_rad_in_asf_and_amc_without_degrees(write):
    text = MINI_ASF.replace("angle deg", "angle rad").replace("axis 0 0 90 XYZ", f"axis 0 0 {math.pi / 2} XYZ")
    text = text.replace("(0 150)", "(0 2.5)")
    rad = ik_viewer.load_asf(write("r.asf", text))
    deg = ik_viewer.load_asf(write("d.asf", MINI_ASF))
    np.testing.assert_allclose(_fk(rad), _fk(deg), atol=1e-12)
    assert rad.bone("lower").limits[0, 1] == pytest.approx(2.5)
    no_unit = ik_viewer.load_amc(write("r.amc", "1\nroot 0 0 0 0.1 0.2 0.3\nupper 0 0 0\nlower 1\n"), rad)
    assert no_unit.values[0, 3] == pytest.approx(0.1) and no_unit.values[0, -1] == pytest.approx(1.0)
    degrees = ik_viewer.load_amc(write("d.amc", ":DEGREES\n1\nroot 0 0 0 90 0 0\nupper 0 0 0\nlower 0\n"), rad)
    assert degrees.values[0, 3] == pytest.approx(math.pi / 2)
    radians = ik_viewer.load_amc(write("x.amc", ":RADIANS\n1\nroot 0 0 0 1 0 0\nupper 0 0 0\nlower 0\n"), deg)
    assert radians.values[0, 3] == pytest.approx(1.0)


def test_hierarchy_several_lines_per_parent_out_of_order_root_not_first(write):
    text = MINI_ASF.replace("    root upper\n    upper lower\n", "    upper lower\n    root upper\n")
    extra = text.replace(
        ":hierarchy",
        "  begin\n    name side\n    direction 0 0 1\n    length 1\n  end\n:hierarchy",
    ).replace("    root upper\n", "    root upper\n    root side\n")
    skel = ik_viewer.load_asf(write("h.asf", extra))
    assert skel.bone("side").parent == 0 and skel.bone("lower").parent == skel.index("upper")
    np.testing.assert_allclose(_fk(skel)[skel.index("lower")], [1, 2, 0], atol=1e-12)


def test_non_unit_direction_is_normalised(write):
    skel = ik_viewer.load_asf(write("n.asf", MINI_ASF.replace("direction 0 1 0", "direction 0 2 0")))
    np.testing.assert_allclose(_fk(skel)[1], [0, 2, 0], atol=1e-12)


def test_amc_bone_lines_any_order_exponents_and_big_angles(write, mini):
    a = "1\nlower 400\nupper -6.12195e-015 190 -200\nroot 1 2 3 10 20 30\n2\nlower 400\nupper 0 0 0\nroot 0 0 0 0 0 0\n"
    motion = ik_viewer.load_amc(write("o.amc", a), mini)
    assert motion.values[0, 0:3].tolist() == [1, 2, 3]
    assert motion.values[0, 6] == pytest.approx(math.radians(-6.12195e-15))
    assert motion.values[0, 7] == pytest.approx(math.radians(190))
    assert motion.values[0, 9] == pytest.approx(math.radians(400))


def test_non_numeric_units_and_documentation_that_looks_like_keys(write, mini):
    text = (
        MINI_ASF.replace("length 1.0", "length m")
        .replace("mass 1.0", "mass kg")
        .replace(":root", ":documentation\n  fps:30\n  order: not a key\n  begin end\n:root")
    )
    skel = ik_viewer.load_asf(write("u.asf", text))
    assert skel.length_unit is None
    np.testing.assert_allclose(_fk(skel), _fk(mini))


def test_root_axis_before_order_and_root_order_drives_amc(write):
    text = MINI_ASF.replace("  order TX TY TZ RX RY RZ\n  axis XYZ\n", "  axis XYZ\n  order rz ry rx tz ty tx\n")
    skel = ik_viewer.load_asf(write("r.asf", text))
    assert skel.bones[0].dofs == ("rz", "ry", "rx", "tz", "ty", "tx")
    motion = ik_viewer.load_amc(write("r.amc", "1\nroot 0 0 0 3 2 1\nupper 0 0 0\nlower 0\n"), skel)
    np.testing.assert_allclose(_fk(skel, motion[0])[0], [1, 2, 3])


def test_root_position_and_orientation(write):
    text = MINI_ASF.replace("position 0 0 0", "position 1 0 0").replace("orientation 0 0 0", "orientation 0 0 90")
    skel = ik_viewer.load_asf(write("p.asf", text))
    np.testing.assert_allclose(_fk(skel)[:2], [[1, 0, 0], [1, 2, 0]], atol=1e-12)  # rest: C M C^T = I
    motion = ik_viewer.load_amc(write("p.amc", "1\nroot 0 0 0 0 90 0\nupper 0 0 0\nlower 0\n"), skel)
    # G = Rz(90) Ry(90) Rz(-90): 90 degrees about C's y axis, which is world -x,
    # so the upper bone (0, 2, 0) turns to (0, 0, -2).
    np.testing.assert_allclose(_fk(skel, motion[0])[1], [1, 0, -2], atol=1e-12)


def test_non_utf8_bytes_in_a_comment_still_load(write, mini):
    data = b"# caf\xe9 \xff\xfe\n" + MINI_ASF.encode()
    skel = ik_viewer.load_asf(write("latin.asf", data))
    assert skel.bone_names == mini.bone_names
