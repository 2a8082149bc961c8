"""ASF ``axis ax ay az ORDER`` and the root's ``orientation`` under every axis order.

The rule: the three numbers are always the angles about x, y and z; ORDER only
says in which order they apply (first letter first, fixed axes, column vectors).
So ``axis 10 20 30 ZYX`` is ``C = Rx(10)·Ry(20)·Rz(30)`` and ``axis 10 20 30 XYZ``
is ``C = Rz(30)·Ry(20)·Rx(10)``. The root's ``orientation x y z`` follows the
same rule with the root's ``axis ORDER``.

Expected values are worked out here from elementary rotations written in this
file, never through ``ik_viewer.model.rotations``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from independent_fk import end_points
from samples import asf_text

from ik_viewer import forward_kinematics, load_asf

ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


def Rx(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def Ry(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def Rz(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


ROT = {"x": Rx, "y": Ry, "z": Rz}


def axis_frame(order: str, ax: float, ay: float, az: float) -> np.ndarray:
    """``C`` of ``axis ax ay az ORDER``, written out for each order (the first letter is the rightmost factor)."""
    return {
        "XYZ": lambda: Rz(az) @ Ry(ay) @ Rx(ax),
        "XZY": lambda: Ry(ay) @ Rz(az) @ Rx(ax),
        "YXZ": lambda: Rz(az) @ Rx(ax) @ Ry(ay),
        "YZX": lambda: Rx(ax) @ Rz(az) @ Ry(ay),
        "ZXY": lambda: Ry(ay) @ Rx(ax) @ Rz(az),
        "ZYX": lambda: Rx(ax) @ Ry(ay) @ Rz(az),
    }[order.upper()]()


def paired_reading(order: str, a1: float, a2: float, a3: float) -> np.ndarray:
    """The wrong reading: the i-th number taken as the angle about the i-th letter of ORDER."""
    out = np.eye(3)
    for letter, angle in zip(order.lower(), (a1, a2, a3)):
        out = ROT[letter](angle) @ out
    return out


# ``axis 90 180 -90 ORDER`` by hand: follow e_x, e_y, e_z through the three
# quarter/half turns; the images are the columns. E.g. for ZYX, e_x -Rz(-90)->
# -e_y -Ry(180)-> -e_y -Rx(90)-> -e_z, so the first column is (0, 0, -1).
QUARTER_TURNS = {
    "XYZ": [[0, 0, -1], [1, 0, 0], [0, -1, 0]],
    "XZY": [[0, 0, 1], [-1, 0, 0], [0, -1, 0]],
    "YXZ": [[0, 0, 1], [1, 0, 0], [0, 1, 0]],
    "YZX": [[0, 1, 0], [0, 0, 1], [1, 0, 0]],
    "ZXY": [[0, -1, 0], [0, 0, -1], [1, 0, 0]],
    "ZYX": [[0, -1, 0], [0, 0, 1], [-1, 0, 0]],
}
# End of a bone along +x, length 2, ``axis 90 180 -90 ORDER``, ``dof rz`` at 90°:
# a quarter turn of (2, 0, 0) about the frame's z axis (the third column above).
QUARTER_TURN_ENDS = {
    "XYZ": [2, 0, 0],  # about -x: unchanged
    "XZY": [2, 0, 0],  # about +x
    "YXZ": [2, 0, 0],  # about +x
    "YZX": [0, 0, -2],  # about +y: x -> -z
    "ZXY": [0, 0, 2],  # about -y: x -> +z
    "ZYX": [0, 0, -2],  # about +y
}


def two_bones(order: str, axis_a: str = "10 20 30", axis_b: str = "-15 25 40") -> str:
    return asf_text(
        f"""\
        begin
          name a
          direction 0 1 0
          length 2
          axis {axis_a} {order}
          dof rx ry rz
        end
        begin
          name b
          direction 1 0 0
          length 1
          axis {axis_b} {order}
          dof rz rx
        end
        """,
        ["root a", "a b"],
        f"axis_{order}",
    )


def root_only(order: str, orientation: str = "10 20 30") -> str:
    return asf_text(
        """\
        begin
          name c
          direction 0 1 0
          length 2
          axis 0 0 0 XYZ
        end
        """,
        ["root c"],
        f"root_{order}",
        root_axis=order,
        position="1 2 3",
        orientation=orientation,
    )


@pytest.mark.parametrize("order", ORDERS)
def test_bone_axis_values_are_x_y_z_angles(write, order):
    skel = load_asf(write("a.asf", two_bones(order)))
    np.testing.assert_allclose(skel.bone("a").C_world_axis, axis_frame(order, 10, 20, 30), atol=1e-12)
    np.testing.assert_allclose(skel.bone("b").C_world_axis, axis_frame(order, -15, 25, 40), atol=1e-12)
    if order != "XYZ":  # the expectation really tells the two readings apart
        assert not np.allclose(axis_frame(order, 10, 20, 30), paired_reading(order, 10, 20, 30), atol=1e-3)


@pytest.mark.parametrize("order", ORDERS)
def test_bone_axis_quarter_turns_by_hand(write, order):
    text = asf_text(
        f"""\
        begin
          name q
          direction 1 0 0
          length 2
          axis 90 180 -90 {order}
          dof rz
        end
        """,
        ["root q"],
    )
    skel = load_asf(write("q.asf", text))
    np.testing.assert_allclose(skel.bone("q").C_world_axis, QUARTER_TURNS[order], atol=1e-12)
    pose = skel.pose_from_dict({"q": {"rz": 90}})
    np.testing.assert_allclose(forward_kinematics(skel, pose)[skel.index("q")], QUARTER_TURN_ENDS[order], atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
def test_posed_child_end_point(write, order):
    skel = load_asf(write("a.asf", two_bones(order)))
    pose = skel.pose_from_dict({"a": {"rx": 30, "ry": -20, "rz": 45}, "b": {"rz": 50, "rx": 10}})
    Ca, Cb = axis_frame(order, 10, 20, 30), axis_frame(order, -15, 25, 40)
    G_a = Ca @ (Rz(45) @ Ry(-20) @ Rx(30)) @ Ca.T
    end_a = G_a @ [0, 2, 0]
    G_b = G_a @ Cb @ (Rx(10) @ Rz(50)) @ Cb.T  # dof rz rx: rz first
    end_b = end_a + G_b @ [1, 0, 0]
    fk = forward_kinematics(skel, pose)
    np.testing.assert_allclose(fk[skel.index("a")], end_a, atol=1e-12)
    np.testing.assert_allclose(fk[skel.index("b")], end_b, atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
def test_root_orientation_follows_root_axis_order(write, order):
    skel = load_asf(write("r.asf", root_only(order)))
    C = axis_frame(order, 10, 20, 30)
    np.testing.assert_allclose(skel.bones[0].C_world_axis, C, atol=1e-12)
    pose = skel.pose_from_dict({"root": {"tx": 0.5, "ty": -1, "tz": 2, "rx": 30, "ry": -20, "rz": 45}})
    G_root = C @ (Rz(45) @ Ry(-20) @ Rx(30)) @ C.T
    root = np.array([1.5, 1.0, 5.0])
    fk = forward_kinematics(skel, pose)
    np.testing.assert_allclose(fk[0], root, atol=1e-12)
    np.testing.assert_allclose(fk[skel.index("c")], root + G_root @ [0, 2, 0], atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
def test_root_orientation_quarter_turns_by_hand(write, order):
    skel = load_asf(write("r.asf", root_only(order, "90 180 -90")))
    np.testing.assert_allclose(skel.bones[0].C_world_axis, QUARTER_TURNS[order], atol=1e-12)


def test_axis_order_in_lower_case_and_radians(write):
    rad = " ".join(repr(math.radians(v)) for v in (10, 20, 30))
    text = two_bones("zyx", axis_a=rad).replace("angle deg", "angle rad")
    skel = load_asf(write("rad.asf", text))
    np.testing.assert_allclose(skel.bone("a").C_world_axis, axis_frame("ZYX", 10, 20, 30), atol=1e-12)


# --- random skeletons against an FK written here ---------------------------

angle = st.floats(-360, 360, allow_nan=False)
coord = st.floats(-5, 5, allow_nan=False)
direction = st.tuples(coord, coord, coord).filter(lambda d: math.hypot(*d) > 1e-2)


@st.composite
def random_skeletons(draw):
    """ASF text with random axis orders and angles, plus a random pose in degrees."""
    root = {
        "order": draw(st.permutations(["TX", "TY", "TZ", "RX", "RY", "RZ"])),
        "axis": draw(st.sampled_from(ORDERS)),
        "orientation": draw(st.tuples(angle, angle, angle)),
        "position": draw(st.tuples(coord, coord, coord)),
    }
    bones = []
    for i in range(1, draw(st.integers(1, 8)) + 1):
        bones.append(
            {
                "name": f"b{i}",
                "parent": draw(st.integers(0, i - 1)),
                "direction": draw(direction),
                "length": draw(st.floats(0.1, 10)),
                "axis": draw(st.tuples(angle, angle, angle)),
                "order": draw(st.sampled_from(ORDERS)),
                "dofs": draw(st.lists(st.sampled_from(["rx", "ry", "rz"]), unique=True, max_size=3)),
            }
        )
    blocks = []
    for b in bones:
        block = [
            "begin",
            f"  name {b['name']}",
            "  direction " + " ".join(map(repr, b["direction"])),
            f"  length {b['length']!r}",
            "  axis " + " ".join(map(repr, b["axis"])) + f" {b['order']}",
        ]
        if b["dofs"]:
            block.append("  dof " + " ".join(b["dofs"]))
        blocks.append("\n".join(block + ["end"]))
    names = ["root"] + [b["name"] for b in bones]
    text = asf_text(
        "\n".join(blocks),
        [f"{names[b['parent']]} {b['name']}" for b in bones],
        "random",
        root_order=" ".join(root["order"]),
        root_axis=root["axis"],
        position=" ".join(map(repr, root["position"])),
        orientation=" ".join(map(repr, root["orientation"])),
    )
    pose = {"root": {t.lower(): draw(angle if t[0] == "R" else coord) for t in root["order"]}}
    for b in bones:
        pose[b["name"]] = {t: draw(angle) for t in b["dofs"]}
    return text, root, bones, pose


def dof_rotation(tokens, values: dict[str, float]) -> np.ndarray:
    """``M = R_k ... R_1`` for rotation tokens in order, first token first."""
    out = np.eye(3)
    for t in tokens:
        if t[0] == "r":
            out = ROT[t[1]](values[t]) @ out
    return out


def expected_end_points(root, bones, pose) -> dict[str, np.ndarray]:
    r = pose["root"]
    C_root = axis_frame(root["axis"], *root["orientation"])
    G = {"root": C_root @ dof_rotation([t.lower() for t in root["order"]], r) @ C_root.T}
    end = {"root": np.array(root["position"]) + [r["tx"], r["ty"], r["tz"]]}
    names = ["root"] + [b["name"] for b in bones]
    for b in bones:  # parents come first in file order
        parent = names[b["parent"]]
        C = axis_frame(b["order"], *b["axis"])
        G[b["name"]] = G[parent] @ C @ dof_rotation(b["dofs"], pose[b["name"]]) @ C.T
        d = np.array(b["direction"]) / np.linalg.norm(b["direction"])
        end[b["name"]] = end[parent] + G[b["name"]] @ d * b["length"]
    return end


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(random_skeletons())
def test_random_axis_orders_match_independent_fk(tmp_path_factory, case):
    text, root, bones, pose_deg = case
    path = tmp_path_factory.mktemp("axis") / "random.asf"
    path.write_text(text, encoding="utf-8")
    skel = load_asf(path)
    for b in bones:
        np.testing.assert_allclose(skel.bone(b["name"]).C_world_axis, axis_frame(b["order"], *b["axis"]), atol=1e-12)
    pose = skel.pose_from_dict(pose_deg)
    expected = expected_end_points(root, bones, pose_deg)
    size = sum(b["length"] for b in bones) + np.linalg.norm(expected["root"]) + 1.0
    fk = forward_kinematics(skel, pose)
    framework = end_points(skel, pose.values)  # the C++ framework's form of the same FK
    for name, want in expected.items():
        np.testing.assert_allclose(fk[skel.index(name)], want, atol=1e-6 * size, err_msg=name)
        np.testing.assert_allclose(framework[name], want, atol=1e-6 * size, err_msg=name)
